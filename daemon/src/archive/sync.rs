//! Bringing the index in line with the folder: reconciling everything, syncing the takes a
//! watcher reported, detecting renames, and recording the takes' outcomes (indexed, failed,
//! removed). A sync looks at the next batch of takes (read, hash, parse, posture vectors:
//! on every core) while it commits the current batch in one store transaction, followed by
//! the in-memory apply.

use super::disk::{Look, Prepared, content_hash, mtime_ns, same_stat, still_being_written};
use super::{Archive, Event, Outcome};
use crate::error::{Error, Result};
use crate::store::{Change, FileRecord, FileState, IndexedTake};
use motionmap_engine::pose;
use motionmap_engine::samples::Source;
use motionmap_engine::take;
use rayon::prelude::*;
use std::time::SystemTime;

/// Takes committed together in one store transaction during a sync, and looked at
/// together (in parallel) while the batch before them commits.
const BATCH: usize = 64;

/// A take's new content, to be recorded: its record (id not yet given) and its vectors
/// (`None` for a take that failed, whose record carries the error).
struct NewContent {
    record: FileRecord,
    known: Option<FileRecord>,
    vectors: Option<Vec<f32>>,
}

/// What recording a take adds: its new samples and its nodes on the current map.
type Derived = (Vec<(Source, Vec<f32>)>, Option<Vec<u32>>);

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

impl Archive {
    /// Brings the store in line with the archive on disk: every take on disk and every take
    /// the store knows goes through [`Archive::sync`].
    /// Nothing is done while the archive folder is unavailable ([`Archive::check_root`]).
    pub fn reconcile(&self) -> Result<Vec<(String, Outcome)>> {
        if !self.check_root().available {
            return Ok(Vec::new());
        }
        let mut all = self.walk();
        all.extend(
            self.serving()
                .files
                .keys()
                .map(|k| take::file_of(k).to_string()),
        );
        all.sort();
        all.dedup();
        self.set_scan(Some(super::ScanProgress {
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

    /// [`Archive::sync`]; `track`: report the takes looked at as the scan's progress.
    fn sync_tracked(&self, rels: &[String], track: bool) -> Result<Vec<(String, Outcome)>> {
        let (mut vanished, present): (Vec<String>, Vec<String>) = rels
            .iter()
            .cloned()
            .partition(|r| not_found(&self.root.join(r)) && self.serving().has_file(r));
        let mut out = Vec::with_capacity(rels.len());
        // Reading, hashing, parsing and the posture vectors of the next batch run on the
        // other threads while this one commits (a commit mostly waits for the disk).
        std::thread::scope(|scope| -> Result<()> {
            // Both ends live inside the scope: whichever side stops first drops its end and
            // the other is released (the scope joins the thread only after this closure).
            let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<Look>>(1);
            let ahead = &present;
            scope.spawn(move || {
                for chunk in ahead.chunks(BATCH) {
                    if self.stopping() {
                        return;
                    }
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
                        && !self.serving().has_file(rel)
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
                    self.set_scan(Some(super::ScanProgress {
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
        let abs = self.root.join(rel);
        let Ok(meta) = std::fs::metadata(&abs) else {
            return Ok(None);
        };
        let candidates: Vec<FileRecord> = {
            let s = self.serving();
            vanished
                .iter()
                .filter_map(|v| s.files.get(v))
                .filter(|r| r.size == meta.len() && r.state != FileState::Pending)
                .cloned()
                .collect()
        };
        if candidates.is_empty() {
            return Ok(None);
        }
        let bytes = std::fs::read(&abs)
            .map_err(|e| Error::Unavailable(format!("{}: {e}", abs.display())))?;
        let hash = content_hash(&bytes);
        let Some(old) = candidates.into_iter().find(|r| r.hash == hash) else {
            return Ok(None);
        };
        let record = FileRecord {
            path: rel.to_string(),
            mtime_ns: mtime_ns(&meta),
            ..old.clone()
        };
        let _w = self.writer();
        self.store.rename_file(old.id, &old.path, &record)?;
        let mut s = self.serving_mut();
        s.files.remove(&old.path);
        s.put_file(record);
        drop(s);
        self.emit(Event::FileRemoved {
            path: old.path.clone(),
        });
        self.emit(Event::FileIndexed {
            path: rel.to_string(),
            frames: old.frames,
        });
        Ok(Some(old.path))
    }

    /// Looks at one take (relative path): indexes it if new or changed, removes it if gone.
    pub fn index_path(&self, rel: &str) -> Result<Outcome> {
        self.index_path_with(rel, None)
    }

    /// [`Archive::index_path`], acting on `ahead` if it was read from the file as it still is.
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
        let mut s = self.serving_mut();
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
            Some(Look::Read(p)) if same_stat(&self.root.join(rel), p.size, p.mtime) => {
                Look::Read(p)
            }
            _ => self.look(rel),
        };
        let known = self.serving().records_of(rel);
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
                k.hash == prepared.hash && k.size == prepared.size && k.state != FileState::Pending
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
                };
                let vectors = match result {
                    Err(error) => {
                        record.error = Some(error);
                        None
                    }
                    Ok((frames, frame_time, vectors)) => {
                        record.state = FileState::Indexed;
                        record.frames = frames as u32;
                        record.frame_time = frame_time;
                        Some(vectors)
                    }
                };
                let known = known.iter().find(|k| k.path == record.path).cloned();
                NewContent {
                    record,
                    known,
                    vectors,
                }
            })
            .collect();
        let gone = known
            .into_iter()
            .filter(|k| takes.iter().all(|t| t.record.path != k.path))
            .collect();
        Ok(Decision::Record(takes, gone))
    }

    /// A take touched but not changed: only its mtime is refreshed.
    fn refresh_mtime(&self, known: &FileRecord, mtime: i64) -> Result<Outcome> {
        let record = FileRecord {
            mtime_ns: mtime,
            ..known.clone()
        };
        let _w = self.writer();
        self.store.rename_file(known.id, &known.path, &record)?;
        self.serving_mut().put_file(record);
        Ok(Outcome::Unchanged)
    }

    /// Records new contents (indexed or failed takes) and drops the `stale` takes in one
    /// store transaction, then in memory: the one path every take's content goes through.
    /// The sample set is changed on a copy that replaces it only once the transaction
    /// committed.
    fn record(&self, mut contents: Vec<NewContent>, stale: Vec<FileRecord>) -> Result<()> {
        if contents.is_empty() && stale.is_empty() {
            return Ok(());
        }
        let mut w = self.writer();
        let mut samples = w.samples.clone();
        let on_map = self
            .serving()
            .generation
            .as_ref()
            .map(|g| (g.id(), g.searcher.clone()));
        let mut derived: Vec<Derived> = Vec::new();
        for c in &mut contents {
            let id = w.id_for(c.known.as_ref());
            c.record.id = id;
            let Some(vectors) = &c.vectors else {
                if let Some(set) = samples.as_mut() {
                    set.remove_file(id);
                }
                derived.push((Vec::new(), None));
                continue;
            };
            // New samples against the existing ones (none until the first map picks ε).
            let mut added = Vec::new();
            if let Some(set) = samples.as_mut() {
                set.remove_file(id);
                let before = set.len();
                set.add_take(id, vectors);
                added = set.vectors()[before * pose::DIM..]
                    .chunks_exact(pose::DIM)
                    .zip(&set.sources()[before..])
                    .map(|(v, s)| (*s, v.to_vec()))
                    .collect();
            }
            let nodes = on_map.as_ref().map(|(_, searcher)| searcher.bmus(vectors));
            derived.push((added, nodes));
        }
        let refs: Vec<Vec<(Source, &[f32])>> = derived
            .iter()
            .map(|(added, _)| added.iter().map(|(s, v)| (*s, v.as_slice())).collect())
            .collect();
        if let Some(set) = samples.as_mut() {
            for k in &stale {
                set.remove_file(k.id);
            }
        }
        let mut changes: Vec<Change> = contents
            .iter()
            .zip(&derived)
            .zip(&refs)
            .map(|((c, (_, nodes)), new_samples)| match &c.vectors {
                None => Change::Record(&c.record),
                Some(vectors) => Change::Indexed(IndexedTake {
                    record: &c.record,
                    vectors,
                    new_samples,
                    bmus: on_map
                        .as_ref()
                        .zip(nodes.as_ref())
                        .map(|((g, _), b)| (*g, b.as_slice())),
                }),
            })
            .collect();
        changes.extend(stale.iter().map(|k| Change::Removed(k.id)));
        self.store.apply(&changes)?;
        drop(changes);
        w.samples = samples;
        let mut events = Vec::with_capacity(contents.len() + stale.len());
        let mut s = self.serving_mut();
        for k in stale {
            if let Some(t) = w.during_training.as_mut() {
                t.push((k.id, false));
            }
            s.remove_file(&k);
            events.push(Event::FileRemoved { path: k.path });
        }
        for (c, (added, nodes)) in contents.into_iter().zip(derived) {
            let id = c.record.id;
            w.staleness += added.len() as u64;
            if let Some(t) = w.during_training.as_mut() {
                t.push((id, c.vectors.is_some()));
            }
            if let Some(g) = s.generation.as_mut() {
                match nodes {
                    Some(b) => g.add_file(id, b.into()),
                    None => g.remove_file(id),
                }
            }
            let path = c.record.path.clone();
            events.push(match c.record.error.clone() {
                None => Event::FileIndexed {
                    path,
                    frames: c.record.frames,
                },
                Some(error) => Event::FileFailed { path, error },
            });
            s.put_file(c.record);
        }
        drop(s);
        drop(w);
        for e in events {
            self.emit(e);
        }
        Ok(())
    }

    /// Removes every take of a file and everything derived from them, in one transaction.
    pub fn remove_path(&self, rel: &str) -> Result<()> {
        let mut w = self.writer();
        let records = self.serving().records_of(rel);
        if records.is_empty() {
            return Ok(());
        }
        let changes: Vec<Change> = records.iter().map(|r| Change::Removed(r.id)).collect();
        self.store.apply(&changes)?;
        let mut s = self.serving_mut();
        for r in &records {
            w.drop_take(r.id);
            s.remove_file(r);
        }
        drop(s);
        drop(w);
        for r in records {
            self.emit(Event::FileRemoved { path: r.path });
        }
        Ok(())
    }
}
