//! The store's API of the team's library ([`super::tags`]): putting, removing and importing
//! tags, the in-memory mirror ([`TagBook`]) kept in commit order, and the write that index
//! changes go through so their tags follow them.
//!
//! Tag puts and removals are group-committed ([`TagQueue`]): a caller whose turn it is writes
//! its own and every waiting caller's in one transaction, so twenty people tagging at once
//! cost one commit (two syncs) instead of twenty, and each is answered once it is durable.

use super::tags::{self, NewTag, Tag, TagBook, TagChange};
use super::{Result, Store, StoreError};
use redb::{ReadableDatabase, WriteTransaction};
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::{Condvar, Mutex, MutexGuard, RwLockReadGuard};

/// A tag write waiting in the [`TagQueue`] (owned: another caller's turn may write it).
enum Pending {
    Add(NewTag),
    Remove(u64),
}

impl Pending {
    /// Runs the write in `txn`: the tag put or removed (`None`: no such take, frames or tag).
    fn run(&self, txn: &WriteTransaction, out: &mut Vec<TagChange>) -> Result<Option<Tag>> {
        match self {
            Pending::Add(new) => tags::add(txn, new, out),
            Pending::Remove(id) => tags::remove(txn, *id, out),
        }
    }
}

/// Tag writes waiting for a turn, and the answers of those written.
#[derive(Default)]
pub(super) struct TagQueue {
    state: Mutex<QueueState>,
    answered: Condvar,
}

#[derive(Default)]
struct QueueState {
    next_ticket: u64,
    waiting: Vec<(u64, Pending)>,
    answers: HashMap<u64, Result<Option<Tag>>>,
    /// A caller is writing a batch.
    writing: bool,
}

impl TagQueue {
    fn lock(&self) -> MutexGuard<'_, QueueState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Answers a batch's tickets and hands the turn on, also when the write panicked (then each
/// ticket gets an error instead of waiting for ever).
struct Turn<'a> {
    queue: &'a TagQueue,
    tickets: Vec<u64>,
    answers: Option<Vec<Result<Option<Tag>>>>,
}

impl Drop for Turn<'_> {
    fn drop(&mut self) {
        let answers = self.answers.take();
        let mut q = self.queue.lock();
        q.writing = false;
        match answers {
            Some(answers) => q.answers.extend(self.tickets.iter().copied().zip(answers)),
            None => {
                let failed = || Err(StoreError::Db("a tag write failed unexpectedly".into()));
                q.answers
                    .extend(self.tickets.iter().map(|&t| (t, failed())));
            }
        }
        self.queue.answered.notify_all();
    }
}

impl Store {
    /// The tags as committed. After a failed write that may have been kept they are read
    /// again from the database first (a failed read keeps the mirror and retries next time).
    pub fn tags(&self) -> RwLockReadGuard<'_, TagBook> {
        if self.tags_dirty.swap(false, Ordering::AcqRel) {
            let _turn = self.tag_turn.lock().unwrap_or_else(|e| e.into_inner());
            match self.handle.read(|db| tags::load(&db.begin_read()?)) {
                Ok(book) => *self.book.write().unwrap_or_else(|e| e.into_inner()) = book,
                Err(e) => {
                    tracing::warn!("re-reading the tags after a failed write: {e}");
                    self.tags_dirty.store(true, Ordering::Release);
                }
            }
        }
        self.book.read().unwrap_or_else(|e| e.into_inner())
    }

    /// Runs `f` in one write transaction whose tag changes (pushed to its second argument)
    /// reach the mirror once it committed, in commit order.
    pub(super) fn write_following<T>(
        &self,
        what: &str,
        f: impl FnOnce(&WriteTransaction, &mut Vec<TagChange>) -> Result<T>,
    ) -> Result<T> {
        let _turn = self.tag_turn.lock().unwrap_or_else(|e| e.into_inner());
        let mut changes = Vec::new();
        let result = self.handle.write(what, |txn| f(txn, &mut changes));
        match &result {
            Ok(_) => self
                .book
                .write()
                .unwrap_or_else(|e| e.into_inner())
                .apply(changes),
            Err(_) => self.tags_dirty.store(true, Ordering::Release),
        }
        result
    }

    /// Puts a tag on the take at `new.path`, durably before it returns; `None` when the index
    /// has no such take (or, for a range, not those frames).
    pub fn add_tag(&self, new: NewTag) -> Result<Option<Tag>> {
        self.tag_write(Pending::Add(new))
    }

    /// Removes tag `id`, durably before it returns; `None` when there is none.
    pub fn remove_tag(&self, id: u64) -> Result<Option<Tag>> {
        self.tag_write(Pending::Remove(id))
    }

    /// Queues `write` and waits for its answer. The caller finding no batch being written
    /// writes every waiting one ([`Store::write_batch`]); the others wait for it.
    fn tag_write(&self, write: Pending) -> Result<Option<Tag>> {
        let queue = &self.tag_queue;
        let mut q = queue.lock();
        let ticket = q.next_ticket;
        q.next_ticket += 1;
        q.waiting.push((ticket, write));
        loop {
            if let Some(answer) = q.answers.remove(&ticket) {
                return answer;
            }
            if q.writing {
                q = queue.answered.wait(q).unwrap_or_else(|e| e.into_inner());
                continue;
            }
            q.writing = true;
            let batch = std::mem::take(&mut q.waiting);
            drop(q);
            let mut turn = Turn {
                queue,
                tickets: batch.iter().map(|(t, _)| *t).collect(),
                answers: None,
            };
            let writes: Vec<Pending> = batch.into_iter().map(|(_, w)| w).collect();
            turn.answers = Some(self.write_batch(&writes));
            drop(turn);
            q = queue.lock();
        }
    }

    /// Writes `writes` in one transaction, one answer each in order. A write that fails on
    /// its own (an unreadable record) is answered with its error and the transaction is
    /// dropped and run again without it; a failed commit answers every write with its error
    /// (nothing of them acknowledged).
    fn write_batch(&self, writes: &[Pending]) -> Vec<Result<Option<Tag>>> {
        let mut answers: Vec<Option<Result<Option<Tag>>>> = writes.iter().map(|_| None).collect();
        loop {
            let left: Vec<usize> = (0..writes.len())
                .filter(|&i| answers[i].is_none())
                .collect();
            if left.is_empty() {
                return answers.into_iter().flatten().collect();
            }
            let mut failed = None;
            let what = format!("{} tag change(s)", left.len());
            let written = self.write_following(&what, |txn, out| {
                let mut done = Vec::with_capacity(left.len());
                for &i in &left {
                    match writes[i].run(txn, out) {
                        Ok(tag) => done.push(tag),
                        Err(e) => {
                            failed = Some(i);
                            return Err(e);
                        }
                    }
                }
                Ok(done)
            });
            match (written, failed) {
                (Ok(done), _) => {
                    for (i, tag) in left.into_iter().zip(done) {
                        answers[i] = Some(Ok(tag));
                    }
                }
                (Err(e), Some(i)) => answers[i] = Some(Err(e)),
                (Err(e), None) => {
                    for i in left {
                        answers[i] = Some(Err(e.clone()));
                    }
                }
            }
        }
    }

    /// Merges exported tags in one transaction ([`tags::import`]): the tags added and the
    /// number already here.
    pub fn import_tags(&self, incoming: &[Tag]) -> Result<(Vec<Tag>, usize)> {
        self.write_following("tags imported", |txn, out| tags::import(txn, incoming, out))
    }
}
