//! Bringing the index in line with the folder: reconciling everything, syncing the takes a
//! watcher reported, detecting renames, and deciding each take's outcome (indexed, failed,
//! removed, unchanged) for [`super::record`]. A sync looks at the next batch of takes (read,
//! hash, parse, posture vectors: on every core) while it commits the current batch in one
//! store transaction, followed by the in-memory apply.

use super::disk::{Look, Prepared, same_stat, still_being_written};
use super::indexer::{Indexer, Outcome};
use super::prefetch;
use super::record::NewContent;
use crate::archive::shared::Event;
use crate::archive::skeletons;
use crate::archive::status::ScanProgress;
use crate::error::{Error, Result};
use crate::store::{FileRecord, FileState};
use motionmap_engine::take;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::SystemTime;

/// Takes committed together in one store transaction during a sync, and looked at
/// together (in parallel) while the batch before them commits.
const BATCH: usize = 64;

/// Sets its flag when dropped: a sync's end, on every way out of it.
struct SetOnDrop<'a>(&'a AtomicBool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// What looking at one take file decided.
enum Decision {
    /// Nothing to record, or already recorded (a removal, a refreshed mtime).
    Done(Outcome),
    /// New content to record with the rest of the batch: the file's takes, and the takes it
    /// no longer has (stacks gone, or a file that failed and now parses).
    Record(Vec<NewContent>, Vec<FileRecord>),
}

/// Whether nothing is at `path` (an unreadable parent is not "nothing": its takes stay).
fn not_found(path: &std::path::Path) -> bool {
    matches!(std::fs::symlink_metadata(path), Err(e) if e.kind() == std::io::ErrorKind::NotFound)
}

impl Indexer {
    /// Brings the store in line with the archive on disk: every take on disk and every take
    /// the store knows goes through [`Indexer::sync`].
    /// Nothing is done while the archive folder is unavailable ([`Indexer::check_root`]).
    pub fn reconcile(&self) -> Result<Vec<(String, Outcome)>> {
        if !self.check_root().available {
            return Ok(Vec::new());
        }
        let mut all = self.walk();
        all.extend(
            self.shared
                .serving()
                .files
                .keys()
                .map(|k| take::file_of(k).to_string()),
        );
        all.sort();
        all.dedup();
        self.set_scan(Some(ScanProgress {
            done: 0,
            total: all.len() as u64,
        }));
        let result = self.sync_tracked(&all, true);
        self.set_scan(None);
        result
    }

    /// Looks at the given take files (relative paths): new and changed ones are indexed,
    /// vanished ones removed — or renamed, when a new path holds a vanished file's exact
    /// content (a file of one take; the takes of a file with several are removed and added).
    pub fn sync(&self, rels: &[String]) -> Result<Vec<(String, Outcome)>> {
        self.sync_tracked(rels, false)
    }

    /// [`Indexer::sync`]; `track`: report the takes looked at as the scan's progress.
    fn sync_tracked(&self, rels: &[String], track: bool) -> Result<Vec<(String, Outcome)>> {
        let (mut vanished, present): (Vec<String>, Vec<String>) =
            rels.iter().cloned().partition(|r| {
                not_found(&self.shared.root.join(r)) && self.shared.serving().has_file(r)
            });
        let mut out = Vec::with_capacity(rels.len());
        // Reading, hashing, parsing and the posture vectors of the next batch run on the
        // other threads while this one commits (a commit mostly waits for the disk).
        // A large sync reads ahead of its parsers ([`prefetch`]) until it ends.
        let progress = prefetch::Progress::default();
        let finished = AtomicBool::new(false);
        let paths: Vec<PathBuf> = if present.len() > BATCH {
            present.iter().map(|r| self.shared.root.join(r)).collect()
        } else {
            Vec::new()
        };
        std::thread::scope(|scope| -> Result<()> {
            let _end = SetOnDrop(&finished);
            if !paths.is_empty() {
                let (progress, finished) = (&progress, &finished);
                scope.spawn(move || {
                    let paths: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
                    let stop = || finished.load(Ordering::Relaxed) || self.stopping();
                    prefetch::run(&paths, progress, &stop);
                });
            }
            // Both ends live inside the scope: whichever side stops first drops its end and
            // the other is released (the scope joins the thread only after this closure).
            let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<Look>>(1);
            let ahead = &present;
            let progress = &progress;
            scope.spawn(move || {
                for (k, chunk) in ahead.chunks(BATCH).enumerate() {
                    if self.stopping() {
                        return;
                    }
                    progress.reached(k * BATCH);
                    let looks: Vec<Look> = chunk.par_iter().map(|rel| self.look(rel)).collect();
                    if tx.send(looks).is_err() {
                        return;
                    }
                }
            });
            for chunk in present.chunks(BATCH) {
                let looks = rx.recv().ok();
                if self.stopping() {
                    return Ok(());
                }
                let mut batch = Vec::with_capacity(chunk.len());
                let mut ahead = looks.into_iter().flatten();
                for rel in chunk {
                    let look = ahead.next();
                    if !vanished.is_empty()
                        && !self.shared.serving().has_file(rel)
                        && let Some(old) = self.try_rename(rel, &vanished)?
                    {
                        vanished.retain(|v| v != &old);
                        out.push((rel.clone(), Outcome::Indexed));
                        continue;
                    }
                    batch.push((rel.as_str(), look));
                }
                out.extend(self.index_batch(batch)?);
                if track {
                    self.set_scan(Some(ScanProgress {
                        done: out.len() as u64,
                        total: rels.len() as u64,
                    }));
                }
            }
            Ok(())
        })?;
        if self.stopping() {
            return Ok(out);
        }
        // Takes missing because the whole folder is (a share unmounted, a parent renamed)
        // are not deleted: they are looked at again once it is back.
        if !vanished.is_empty() && !self.check_root().available {
            return Ok(out);
        }
        for rel in vanished {
            self.remove_path(&rel)?;
            out.push((rel, Outcome::Removed));
        }
        Ok(out)
    }

    /// If `rel` holds exactly the content of one of the `vanished` takes, moves that take's
    /// record to `rel` and returns the old path.
    fn try_rename(&self, rel: &str, vanished: &[String]) -> Result<Option<String>> {
        let root = &self.shared.root;
        let Ok(skeleton) = skeletons::skeleton_of(root, rel, None) else {
            return Ok(None);
        };
        let Some((size, mtime)) = skeletons::stat(root, rel, skeleton.as_deref()) else {
            return Ok(None);
        };
        let candidates: Vec<FileRecord> = {
            let s = self.shared.serving();
            vanished
                .iter()
                .filter_map(|v| s.files.get(v))
                .filter(|r| r.size == size && r.state != FileState::Pending)
                .cloned()
                .collect()
        };
        if candidates.is_empty() {
            return Ok(None);
        }
        let hash = skeletons::read(root, rel, skeleton.as_deref())
            .map_err(|e| Error::Unavailable(format!("{}: {e}", root.join(rel).display())))?
            .hash();
        let Some(old) = candidates.into_iter().find(|r| r.hash == hash) else {
            return Ok(None);
        };
        let record = FileRecord {
            path: rel.to_string(),
            mtime_ns: mtime,
            skeleton,
            ..old.clone()
        };
        let _w = self.writer();
        self.shared.store.rename_file(old.id, &old.path, &record)?;
        let mut s = self.shared.serving_mut();
        s.files.remove(&old.path);
        s.put_file(record);
        drop(s);
        self.shared.emit(Event::FileRemoved {
            path: old.path.clone(),
        });
        self.shared.emit(Event::FileIndexed {
            path: rel.to_string(),
            frames: old.frames,
        });
        Ok(Some(old.path))
    }

    /// Looks at one take (relative path): indexes it if new or changed, removes it if gone.
    pub fn index_path(&self, rel: &str) -> Result<Outcome> {
        self.index_path_with(rel, None)
    }

    /// [`Indexer::index_path`], acting on `ahead` if it was read from the file as it still is.
    pub(super) fn index_path_with(&self, rel: &str, ahead: Option<Look>) -> Result<Outcome> {
        let mut out = self.index_batch(vec![(rel, ahead)])?;
        Ok(out.pop().map_or(Outcome::Ignored, |(_, o)| o))
    }

    /// Decides what each take is (acting on what was read ahead while it is still what is on
    /// disk) and records the new contents of all of them in one store transaction.
    fn index_batch(&self, takes: Vec<(&str, Option<Look>)>) -> Result<Vec<(String, Outcome)>> {
        let mut out = Vec::with_capacity(takes.len());
        let mut contents = Vec::new();
        let mut stale = Vec::new();
        for (rel, ahead) in takes {
            match self.decide(rel, ahead)? {
                Decision::Done(o) => out.push((rel.to_string(), o)),
                Decision::Record(takes, gone) => {
                    for c in takes {
                        let outcome = match &c.record.error {
                            Some(e) => Outcome::Failed(e.clone()),
                            None => Outcome::Indexed,
                        };
                        out.push((c.record.path.clone(), outcome));
                        contents.push(c);
                    }
                    out.extend(gone.iter().map(|r| (r.path.clone(), Outcome::Removed)));
                    stale.extend(gone);
                }
            }
        }
        self.record(contents, stale)?;
        let mut s = self.shared.serving_mut();
        for (key, o) in &out {
            let file = take::file_of(key);
            if *o != Outcome::Unsettled {
                s.pending.remove(file);
            } else if !s.has_file(file) {
                s.pending.insert(file.to_string());
            }
        }
        Ok(out)
    }

    /// What one take file is now: nothing to do, removed, touched, or new content to record.
    fn decide(&self, rel: &str, ahead: Option<Look>) -> Result<Decision> {
        // Only a read take is worth keeping from ahead, and only while the file has the size
        // and mtime it was read with; anything else is looked at again (a stat).
        let look = match ahead {
            Some(Look::Read(p))
                if same_stat(
                    &self.shared.root,
                    rel,
                    p.skeleton.as_deref(),
                    p.size,
                    p.mtime,
                ) =>
            {
                Look::Read(p)
            }
            _ => self.look(rel),
        };
        let known = self.shared.serving().records_of(rel);
        let mtime = match &look {
            Look::Read(p) => p.mtime,
            _ => 0,
        };
        if still_being_written(&look, mtime, SystemTime::now()) {
            return Ok(Decision::Done(Outcome::Unsettled));
        }
        let prepared = match look {
            Look::Ignored => return Ok(Decision::Done(Outcome::Ignored)),
            Look::Gone if !known.is_empty() => {
                if !self.check_root().available {
                    return Ok(Decision::Done(Outcome::Ignored));
                }
                self.remove_path(rel)?;
                return Ok(Decision::Done(Outcome::Removed));
            }
            Look::Gone => return Ok(Decision::Done(Outcome::Ignored)),
            Look::Unchanged => return Ok(Decision::Done(Outcome::Unchanged)),
            Look::Unsettled => return Ok(Decision::Done(Outcome::Unsettled)),
            Look::Read(p) => p,
        };
        if !known.is_empty()
            && known.iter().all(|k| {
                k.hash == prepared.hash
                    && k.size == prepared.size
                    && k.skeleton == prepared.skeleton
                    && k.state != FileState::Pending
            })
        {
            for k in &known {
                self.refresh_mtime(k, prepared.mtime)?;
            }
            return Ok(Decision::Done(Outcome::Unchanged));
        }
        let Prepared {
            size,
            mtime,
            hash,
            skeleton,
            parsed,
        } = prepared;
        let Some(parsed) = parsed else {
            // Read ahead as the indexed content, but the record changed since (a rename
            // moved another take's here): look again.
            return self.decide(rel, None);
        };
        let takes: Vec<NewContent> = parsed
            .into_iter()
            .map(|(key, result)| {
                let mut record = FileRecord {
                    id: 0,
                    path: key,
                    size,
                    mtime_ns: mtime,
                    hash,
                    state: FileState::Failed,
                    frames: 0,
                    frame_time: 0.0,
                    error: None,
                    skeleton: skeleton.clone(),
                };
                let (vectors, facts) = match result {
                    Err(error) => {
                        record.error = Some(error);
                        (None, None)
                    }
                    Ok((frames, frame_time, vectors, facts)) => {
                        record.state = FileState::Indexed;
                        record.frames = frames as u32;
                        record.frame_time = frame_time;
                        (Some(vectors), Some(facts))
                    }
                };
                let known = known.iter().find(|k| k.path == record.path).cloned();
                NewContent {
                    record,
                    known,
                    vectors,
                    facts,
                }
            })
            .collect();
        let gone = known
            .into_iter()
            .filter(|k| takes.iter().all(|t| t.record.path != k.path))
            .collect();
        Ok(Decision::Record(takes, gone))
    }
}
