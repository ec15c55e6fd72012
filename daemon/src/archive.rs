//! The live archive: what the daemon serves (files, the current map generation and its
//! index) and every change to it (indexing a take, removing one, retraining), each applied to
//! the store in one transaction and then to memory.
//!
//! Locking: `serving` (read by every query) is write-locked only for the brief in-memory
//! apply; `writer` serialises changes (the sample set, file ids, the store's write side), so
//! a retrain trains without blocking indexing and swaps its generation in atomically.

use crate::bmu::BmuSearcher;
use crate::cluster::{self, Clustering};
use crate::index::{self, Index, Query, SearchError};
use crate::samples::{self, SampleSet, Source};
use crate::som::{self, Map, TrainConfig, Trainer};
use crate::store::{
    FileRecord, FileState, GenerationRecord, IndexedTake, NewGeneration, Store, StoreError,
};
use crate::{bvh, pose};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Instant, SystemTime, UNIX_EPOCH};
use tokio::sync::broadcast;

/// Most segments a search returns (the total is still reported).
pub const MAX_SEGMENTS: usize = 10_000;

/// Errors of archive operations; the service maps each variant to one status code.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    #[error("{0}")]
    NotFound(String),
    #[error("{0}")]
    InvalidArgument(String),
    #[error("{0}")]
    FailedPrecondition(String),
    #[error("{0}")]
    Io(String),
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl From<SearchError> for ArchiveError {
    fn from(e: SearchError) -> Self {
        ArchiveError::InvalidArgument(e.to_string())
    }
}

type Result<T> = std::result::Result<T, ArchiveError>;

/// Something that happened to the archive, for watchers.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    FileIndexed { path: String, frames: u32 },
    FileFailed { path: String, error: String },
    FileRemoved { path: String },
    Generation { id: u64 },
    ScanSettled,
}

/// Defaults for training, from the daemon's configuration.
#[derive(Debug, Clone)]
pub struct TrainDefaults {
    pub epochs: usize,
    pub trainer: Trainer,
    /// Samples wanted for the first map; `None` picks about one per 75 frames.
    pub target_samples: Option<usize>,
    pub seed: u64,
}

impl Default for TrainDefaults {
    fn default() -> Self {
        TrainDefaults {
            epochs: 1000,
            trainer: Trainer::default(),
            target_samples: None,
            seed: 0,
        }
    }
}

/// What a retrain request may change.
#[derive(Debug, Clone, Default)]
pub struct RetrainOptions {
    pub grid: Option<(usize, usize)>,
    pub epochs: Option<usize>,
    pub trainer: Option<Trainer>,
    pub target_samples: Option<usize>,
}

/// Progress of a retrain.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub stage: &'static str,
    pub epoch: usize,
    pub epochs: usize,
}

/// A generation that serves searches.
#[derive(Debug, Clone)]
pub struct Generation {
    pub record: GenerationRecord,
    pub searcher: Arc<BmuSearcher>,
    pub index: Index,
    /// Node of every frame, per file id.
    pub bmus: HashMap<u32, Arc<[u32]>>,
}

impl Generation {
    fn new(record: GenerationRecord, bmus: HashMap<u32, Arc<[u32]>>, index: Index) -> Self {
        Generation {
            searcher: Arc::new(BmuSearcher::new(&record.map)),
            record,
            index,
            bmus,
        }
    }

    /// Frames mapped to every node.
    pub fn frame_counts(&self) -> Vec<u64> {
        let mut counts = vec![0u64; self.record.map.len()];
        for nodes in self.bmus.values() {
            for &n in nodes.iter() {
                counts[n as usize] += 1;
            }
        }
        counts
    }
}

/// What queries read.
#[derive(Debug, Default)]
pub struct Serving {
    pub files: BTreeMap<String, FileRecord>,
    pub paths: HashMap<u32, String>,
    pub generation: Option<Generation>,
    /// Takes seen but still being written (not in the store yet).
    pub pending: std::collections::BTreeSet<String>,
}

impl Serving {
    fn current(&self) -> Result<&Generation> {
        self.generation.as_ref().ok_or_else(|| {
            ArchiveError::FailedPrecondition(
                "no map has been trained yet (it is trained once the first scan settles)".into(),
            )
        })
    }

    /// The current generation, checked against the one the caller's keys came from
    /// (0 = whatever is current).
    pub fn generation_checked(&self, wanted: u64) -> Result<&Generation> {
        let g = self.current()?;
        if wanted != 0 && wanted != g.record.id {
            return Err(ArchiveError::FailedPrecondition(format!(
                "generation {wanted} is not current: the map is at generation {}",
                g.record.id
            )));
        }
        Ok(g)
    }

    fn file(&self, path: &str) -> Result<&FileRecord> {
        self.files
            .get(path)
            .ok_or_else(|| ArchiveError::NotFound(format!("no file named {path} in the archive")))
    }
}

/// The sample set and everything else only one writer may change at a time.
struct Writer {
    samples: Option<SampleSet>,
    next_id: u32,
    /// Samples added since the current generation was trained.
    staleness: u64,
    /// Files indexed or removed while a retrain runs (replayed into a re-selected set).
    during_training: Option<Vec<(u32, bool)>>,
}

/// Counts for `status`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Status {
    pub files_indexed: u64,
    pub files_pending: u64,
    pub files_failed: u64,
    pub frames: u64,
    pub samples: u64,
    pub generation: u64,
    pub grid: (usize, usize),
    pub staleness: u64,
    pub training: Option<Progress>,
}

/// Outcome of looking at one file.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Indexed,
    Failed(String),
    Unchanged,
    /// Still being written: try again later.
    Unsettled,
    Removed,
    Ignored,
}

/// A search answer with file paths.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub generation: u64,
    pub files: usize,
    pub total: usize,
    pub segments: Vec<(String, u32, u32)>,
    pub expanded: Vec<Vec<u32>>,
}

/// The archive the daemon serves.
pub struct Archive {
    root: PathBuf,
    ignore: Vec<PathBuf>,
    store: Store,
    serving: RwLock<Serving>,
    writer: Mutex<Writer>,
    training: Mutex<Option<Progress>>,
    defaults: TrainDefaults,
    events: broadcast::Sender<Event>,
    stop: std::sync::atomic::AtomicBool,
}

fn io_err(path: &Path, e: std::io::Error) -> ArchiveError {
    ArchiveError::Io(format!("{}: {e}", path.display()))
}

/// A fast 64-bit content hash (not cryptographic: it detects changed takes).
/// Takes looked at ahead of the one being committed during a sync.
const PREFETCH: usize = 2;

/// What [`Archive::look`] found on disk for a take.
enum Look {
    /// Not a take of the archive: outside it (through a symlinked folder), a folder, a symlink.
    Ignored,
    /// Not on disk.
    Gone,
    /// The size and mtime it was indexed with.
    Unchanged,
    /// Unreadable, or changed while it was read: still being written.
    Unsettled,
    /// New or changed (or only touched) content.
    Read(Prepared),
}

/// A take read and hashed, and parsed unless its content is the indexed one.
struct Prepared {
    size: u64,
    mtime: i64,
    hash: u64,
    /// `None` for a take whose content the index already has (only its mtime changed).
    parsed: Option<Parsed>,
}

/// A parsed take: (frames, frame time, posture vectors), or the error naming the file.
type Parsed = std::result::Result<(usize, f32, Vec<f32>), String>;

/// Whether the file at `abs` still has this size and mtime.
fn same_stat(abs: &Path, size: u64, mtime: i64) -> bool {
    std::fs::metadata(abs).is_ok_and(|m| (m.len(), mtime_ns(&m)) == (size, mtime))
}

/// Parses a take and computes its posture vectors.
fn parse_take(rel: &str, bytes: &[u8]) -> Parsed {
    bvh::parse(bytes)
        .map_err(|e| e.in_file(rel).to_string())
        .and_then(|m| {
            pose::posture_vectors(&m)
                .map(|v| (m.frames, m.frame_time, v))
                .map_err(|e| format!("{rel}: {e}"))
        })
}

pub fn content_hash(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0x9E37_79B9_7F4A_7C15 ^ bytes.len() as u64;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let w = u64::from_le_bytes(c.try_into().unwrap());
        h = (h ^ w).wrapping_mul(0xFF51_AFD7_ED55_8CCD).rotate_left(29);
    }
    for &b in chunks.remainder() {
        h = (h ^ b as u64).wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    }
    h ^ (h >> 32)
}

fn mtime_ns(meta: &std::fs::Metadata) -> i64 {
    meta.modified()
        .ok()
        .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos() as i64)
}

impl Archive {
    /// Opens the store and loads what it holds; `ignore` lists files never to index (the db).
    pub fn open(
        root: &Path,
        store: Store,
        ignore: Vec<PathBuf>,
        defaults: TrainDefaults,
    ) -> Result<Arc<Archive>> {
        let root = root.canonicalize().map_err(|e| io_err(root, e))?;
        let snap = store.load()?;
        let mut serving = Serving::default();
        for f in snap.files {
            serving.paths.insert(f.id, f.path.clone());
            serving.files.insert(f.path.clone(), f);
        }
        let samples = snap.eps.map(|eps| {
            let (src, vecs): (Vec<Source>, Vec<Vec<f32>>) = snap.samples.into_iter().unzip();
            SampleSet::from_parts(pose::DIM, eps, vecs.concat(), src)
        });
        let mut staleness = 0;
        if let Some(rec) = snap.generation {
            let index = Index::from_runs(rec.map.len(), snap.runs);
            let bmus = snap.bmus.into_iter().map(|(f, b)| (f, b.into())).collect();
            staleness = samples
                .as_ref()
                .map_or(0, |s| (s.len() as u64).saturating_sub(rec.samples));
            serving.generation = Some(Generation::new(rec, bmus, index));
        }
        let (events, _) = broadcast::channel(4096);
        Ok(Arc::new(Archive {
            root,
            ignore: ignore
                .into_iter()
                .filter_map(|p| p.canonicalize().ok().or(Some(p)))
                .collect(),
            store,
            serving: RwLock::new(serving),
            writer: Mutex::new(Writer {
                samples,
                next_id: snap.next_file_id,
                staleness,
                during_training: None,
            }),
            training: Mutex::new(None),
            defaults,
            events,
            stop: Default::default(),
        }))
    }

    /// Asks long operations (a reconciliation) to stop at the next take.
    pub fn request_stop(&self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    fn stopping(&self) -> bool {
        self.stop.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The archive root (canonical).
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Subscribes to archive events.
    pub fn subscribe(&self) -> broadcast::Receiver<Event> {
        self.events.subscribe()
    }

    fn emit(&self, e: Event) {
        let _ = self.events.send(e);
    }

    /// Read access to what queries see.
    pub fn serving(&self) -> std::sync::RwLockReadGuard<'_, Serving> {
        self.serving.read().unwrap_or_else(|e| e.into_inner())
    }

    fn serving_mut(&self) -> std::sync::RwLockWriteGuard<'_, Serving> {
        self.serving.write().unwrap_or_else(|e| e.into_inner())
    }

    fn writer(&self) -> std::sync::MutexGuard<'_, Writer> {
        self.writer.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The path of `abs` relative to the root, `/`-separated, if it is a take this archive
    /// indexes (inside the root, a `.bvh` file, not an ignored file).
    pub fn relative(&self, abs: &Path) -> Option<String> {
        if self.ignore.iter().any(|i| i == abs) {
            return None;
        }
        let rel = abs.strip_prefix(&self.root).ok()?;
        if !rel
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
        {
            return None;
        }
        let parts: Option<Vec<&str>> = rel
            .components()
            .map(|c| match c {
                std::path::Component::Normal(s) => s.to_str(),
                _ => None,
            })
            .collect();
        Some(parts?.join("/"))
    }

    /// Every take under the root (symlinks are not followed), in path order.
    pub fn walk(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut stack = vec![self.root.clone()];
        while let Some(dir) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in entries.flatten() {
                let Ok(ft) = e.file_type() else { continue };
                let p = e.path();
                if ft.is_dir() {
                    stack.push(p);
                } else if ft.is_file()
                    && let Some(rel) = self.relative(&p)
                {
                    out.push(rel);
                }
            }
        }
        out.sort();
        out
    }

    /// Brings the store in line with the archive on disk: every take on disk and every take
    /// the store knows goes through [`Archive::sync`].
    pub fn reconcile(&self) -> Result<Vec<(String, Outcome)>> {
        let mut all = self.walk();
        all.extend(self.serving().files.keys().cloned());
        all.sort();
        all.dedup();
        self.sync(&all)
    }

    /// Looks at the given takes (relative paths): new and changed ones are indexed, vanished
    /// ones removed — or renamed, when a new path holds a vanished take's exact content.
    pub fn sync(&self, rels: &[String]) -> Result<Vec<(String, Outcome)>> {
        let (mut vanished, present): (Vec<String>, Vec<String>) = rels
            .iter()
            .cloned()
            .partition(|r| !self.root.join(r).exists() && self.serving().files.contains_key(r));
        let mut out = Vec::with_capacity(rels.len());
        // Reading, hashing, parsing and the posture vectors of the next takes run on a
        // second thread while this one commits (a commit mostly waits for the disk).
        std::thread::scope(|scope| -> Result<()> {
            // Both ends live inside the scope: whichever side stops first drops its end and
            // the other is released (the scope joins the thread only after this closure).
            let (tx, rx) = std::sync::mpsc::sync_channel::<Look>(PREFETCH);
            let ahead = &present;
            scope.spawn(move || {
                for rel in ahead {
                    if self.stopping() || tx.send(self.look(rel)).is_err() {
                        return;
                    }
                }
            });
            for rel in &present {
                let ahead = rx.recv().ok();
                if self.stopping() {
                    return Ok(());
                }
                if !vanished.is_empty()
                    && !self.serving().files.contains_key(rel)
                    && let Some(old) = self.try_rename(rel, &vanished)?
                {
                    vanished.retain(|v| v != &old);
                    out.push((rel.clone(), Outcome::Indexed));
                    continue;
                }
                let outcome = self.index_path_with(rel, ahead)?;
                out.push((rel.clone(), outcome));
            }
            Ok(())
        })?;
        if self.stopping() {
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
        let bytes = std::fs::read(&abs).map_err(|e| io_err(&abs, e))?;
        let hash = content_hash(&bytes);
        let Some(old) = candidates.into_iter().find(|r| r.hash == hash) else {
            return Ok(None);
        };
        let _w = self.writer();
        let record = FileRecord {
            path: rel.to_string(),
            mtime_ns: mtime_ns(&meta),
            ..old.clone()
        };
        self.store.rename_file(old.id, &old.path, &record)?;
        let mut s = self.serving_mut();
        s.files.remove(&old.path);
        s.paths.insert(record.id, record.path.clone());
        s.files.insert(record.path.clone(), record);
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

    /// What is on disk for `rel`, read without changing anything: the take's bytes hashed
    /// and, unless they are the indexed content, parsed into posture vectors. The sync runs
    /// this ahead on a second thread; [`Archive::index_path_with`] acts on it.
    fn look(&self, rel: &str) -> Look {
        let abs = self.root.join(rel);
        if self.relative(&abs).as_deref() != Some(rel) {
            return Look::Ignored;
        }
        let meta = match std::fs::symlink_metadata(&abs) {
            Ok(m) if m.is_file() => m,
            Ok(_) => return Look::Ignored,
            Err(_) => return Look::Gone,
        };
        let (size, mtime) = (meta.len(), mtime_ns(&meta));
        let indexed = |k: &FileRecord| k.size == size && k.state != FileState::Pending;
        if self
            .serving()
            .files
            .get(rel)
            .is_some_and(|k| indexed(k) && k.mtime_ns == mtime)
        {
            return Look::Unchanged;
        }
        let Ok(bytes) = std::fs::read(&abs) else {
            return Look::Unsettled;
        };
        // A take still being written changes under us: leave it for when it settles.
        if !same_stat(&abs, size, mtime) {
            return Look::Unsettled;
        }
        let hash = content_hash(&bytes);
        // A take only touched (the indexed content) is not parsed again.
        let touched = self
            .serving()
            .files
            .get(rel)
            .is_some_and(|k| indexed(k) && k.hash == hash);
        Look::Read(Prepared {
            size,
            mtime,
            hash,
            parsed: (!touched).then(|| parse_take(rel, &bytes)),
        })
    }

    /// [`Archive::index_path`], acting on `ahead` if it was read from the file as it still is.
    fn index_path_with(&self, rel: &str, ahead: Option<Look>) -> Result<Outcome> {
        let outcome = self.index_path_inner(rel, ahead)?;
        let mut s = self.serving_mut();
        if outcome == Outcome::Unsettled && !s.files.contains_key(rel) {
            s.pending.insert(rel.to_string());
        } else if outcome != Outcome::Unsettled {
            s.pending.remove(rel);
        }
        Ok(outcome)
    }

    fn index_path_inner(&self, rel: &str, ahead: Option<Look>) -> Result<Outcome> {
        // Only a read take is worth keeping from ahead, and only while the file has the size
        // and mtime it was read with; anything else is looked at again (a stat).
        let look = match ahead {
            Some(Look::Read(p)) if same_stat(&self.root.join(rel), p.size, p.mtime) => {
                Look::Read(p)
            }
            _ => self.look(rel),
        };
        let known = self.serving().files.get(rel).cloned();
        let Prepared {
            size,
            mtime,
            hash,
            parsed,
        } = match look {
            Look::Ignored => return Ok(Outcome::Ignored),
            Look::Gone if known.is_some() => {
                self.remove_path(rel)?;
                return Ok(Outcome::Removed);
            }
            Look::Gone => return Ok(Outcome::Ignored),
            Look::Unchanged => return Ok(Outcome::Unchanged),
            Look::Unsettled => return Ok(Outcome::Unsettled),
            Look::Read(p) => p,
        };
        if let Some(k) = &known
            && k.hash == hash
            && k.size == size
            && k.state != FileState::Pending
        {
            // Touched but not changed: refresh the mtime only.
            let record = FileRecord {
                mtime_ns: mtime,
                ..k.clone()
            };
            let _w = self.writer();
            self.store.rename_file(k.id, &k.path, &record)?;
            self.serving_mut().files.insert(rel.to_string(), record);
            return Ok(Outcome::Unchanged);
        }
        let Some(parsed) = parsed else {
            // Read ahead as the indexed content, but the record changed since (a rename
            // moved another take's here): look again.
            return self.index_path_inner(rel, None);
        };
        let recent = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64)
            - mtime
            < 2_000_000_000;
        match parsed {
            Err(error) if recent => {
                // Possibly half-written; the watcher retries it after it settles.
                let _ = error;
                Ok(Outcome::Unsettled)
            }
            Err(error) => {
                self.record_failure(rel, known.as_ref(), size, mtime, hash, error.clone())?;
                Ok(Outcome::Failed(error))
            }
            Ok((frames, frame_time, vectors)) => {
                self.record_indexed(
                    rel,
                    known.as_ref(),
                    size,
                    mtime,
                    hash,
                    frames as u32,
                    frame_time,
                    &vectors,
                )?;
                Ok(Outcome::Indexed)
            }
        }
    }

    /// Records a take that failed after its retries (the watcher gives up waiting).
    pub fn fail_unsettled(&self, rel: &str) -> Result<Outcome> {
        let abs = self.root.join(rel);
        let Ok(bytes) = std::fs::read(&abs) else {
            return self.index_path(rel);
        };
        let meta = std::fs::metadata(&abs).map_err(|e| io_err(&abs, e))?;
        let error = match bvh::parse(&bytes) {
            Err(e) => e.in_file(rel).to_string(),
            Ok(m) => match pose::posture_vectors(&m) {
                Err(e) => format!("{rel}: {e}"),
                Ok(_) => return self.index_path(rel),
            },
        };
        let known = self.serving().files.get(rel).cloned();
        self.record_failure(
            rel,
            known.as_ref(),
            meta.len(),
            mtime_ns(&meta),
            content_hash(&bytes),
            error.clone(),
        )?;
        Ok(Outcome::Failed(error))
    }

    fn new_id(&self, w: &mut Writer, known: Option<&FileRecord>) -> u32 {
        known.map_or_else(
            || {
                let id = w.next_id;
                w.next_id += 1;
                id
            },
            |k| k.id,
        )
    }

    fn record_failure(
        &self,
        rel: &str,
        known: Option<&FileRecord>,
        size: u64,
        mtime: i64,
        hash: u64,
        error: String,
    ) -> Result<()> {
        let mut w = self.writer();
        let id = self.new_id(&mut w, known);
        let record = FileRecord {
            id,
            path: rel.to_string(),
            size,
            mtime_ns: mtime,
            hash,
            state: FileState::Failed,
            frames: 0,
            frame_time: 0.0,
            error: Some(error.clone()),
        };
        self.store.put_file_record(&record)?;
        if let Some(s) = w.samples.as_mut() {
            s.remove_file(id);
        }
        if let Some(t) = w.during_training.as_mut() {
            t.push((id, false));
        }
        let mut s = self.serving_mut();
        s.pending.remove(rel);
        if let Some(g) = s.generation.as_mut() {
            g.index.remove_file(id);
            g.bmus.remove(&id);
        }
        s.paths.insert(id, rel.to_string());
        s.files.insert(rel.to_string(), record);
        drop(s);
        drop(w);
        self.emit(Event::FileFailed {
            path: rel.to_string(),
            error,
        });
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn record_indexed(
        &self,
        rel: &str,
        known: Option<&FileRecord>,
        size: u64,
        mtime: i64,
        hash: u64,
        frames: u32,
        frame_time: f32,
        vectors: &[f32],
    ) -> Result<()> {
        let mut w = self.writer();
        let id = self.new_id(&mut w, known);
        let record = FileRecord {
            id,
            path: rel.to_string(),
            size,
            mtime_ns: mtime,
            hash,
            state: FileState::Indexed,
            frames,
            frame_time,
            error: None,
        };
        // New samples against the existing ones (none until the first map picks ε).
        let mut new_samples = Vec::new();
        if let Some(set) = w.samples.as_mut() {
            set.remove_file(id);
            let before = set.len();
            set.add_take(id, vectors);
            new_samples = set.vectors()[before * pose::DIM..]
                .chunks_exact(pose::DIM)
                .zip(&set.sources()[before..])
                .map(|(v, s)| (*s, v.to_vec()))
                .collect();
        }
        w.staleness += new_samples.len() as u64;
        let searcher = self
            .serving()
            .generation
            .as_ref()
            .map(|g| (g.record.id, g.searcher.clone()));
        let bmus = searcher.map(|(gid, s)| (gid, s.bmus(vectors)));
        let refs: Vec<(Source, &[f32])> = new_samples
            .iter()
            .map(|(s, v)| (*s, v.as_slice()))
            .collect();
        self.store.put_indexed(&IndexedTake {
            record: &record,
            vectors,
            new_samples: &refs,
            bmus: bmus.as_ref().map(|(g, b)| (*g, b.as_slice())),
        })?;
        if let Some(t) = w.during_training.as_mut() {
            t.push((id, true));
        }
        let mut s = self.serving_mut();
        s.pending.remove(rel);
        if let (Some(g), Some((gid, b))) = (s.generation.as_mut(), bmus) {
            debug_assert_eq!(g.record.id, gid);
            g.index.add_file(id, &b);
            g.bmus.insert(id, b.into());
        }
        s.paths.insert(id, rel.to_string());
        s.files.insert(rel.to_string(), record);
        drop(s);
        drop(w);
        self.emit(Event::FileIndexed {
            path: rel.to_string(),
            frames,
        });
        Ok(())
    }

    /// Removes a take and everything derived from it.
    pub fn remove_path(&self, rel: &str) -> Result<()> {
        let mut w = self.writer();
        let Some(record) = self.serving().files.get(rel).cloned() else {
            return Ok(());
        };
        self.store.remove_file(record.id)?;
        if let Some(s) = w.samples.as_mut() {
            s.remove_file(record.id);
        }
        if let Some(t) = w.during_training.as_mut() {
            t.push((record.id, false));
        }
        let mut s = self.serving_mut();
        s.pending.remove(rel);
        s.files.remove(rel);
        s.paths.remove(&record.id);
        if let Some(g) = s.generation.as_mut() {
            g.index.remove_file(record.id);
            g.bmus.remove(&record.id);
        }
        drop(s);
        drop(w);
        self.emit(Event::FileRemoved {
            path: rel.to_string(),
        });
        Ok(())
    }

    /// Tells watchers that the archive has settled (the first scan, or a burst of changes).
    pub fn settled(&self) {
        self.emit(Event::ScanSettled);
    }

    /// True when indexed takes exist but no map does (the daemon then trains the first one).
    pub fn needs_first_map(&self) -> bool {
        let s = self.serving();
        s.generation.is_none()
            && s.files.values().any(|f| f.state == FileState::Indexed)
            && self.training.lock().map(|t| t.is_none()).unwrap_or(false)
    }

    /// The state counters.
    pub fn status(&self) -> Status {
        let s = self.serving();
        let mut st = Status::default();
        st.files_pending += s.pending.len() as u64;
        for f in s.files.values() {
            match f.state {
                FileState::Indexed => {
                    st.files_indexed += 1;
                    st.frames += f.frames as u64;
                }
                FileState::Pending => st.files_pending += 1,
                FileState::Failed => st.files_failed += 1,
            }
        }
        if let Some(g) = &s.generation {
            st.generation = g.record.id;
            st.grid = (g.record.map.nx, g.record.map.ny);
        }
        drop(s);
        let w = self.writer();
        st.samples = w.samples.as_ref().map_or(0, |s| s.len() as u64);
        st.staleness = w.staleness;
        drop(w);
        st.training = self.training.lock().ok().and_then(|t| t.clone());
        st
    }

    /// A page of the archive's takes (indexed, failed and pending) whose path contains
    /// `filter`, in path order, with the number of matching takes.
    pub fn list(&self, filter: &str, offset: usize, limit: usize) -> (Vec<FileRecord>, usize) {
        let s = self.serving();
        let pending = s.pending.iter().map(|p| FileRecord {
            id: u32::MAX,
            path: p.clone(),
            size: 0,
            mtime_ns: 0,
            hash: 0,
            state: FileState::Pending,
            frames: 0,
            frame_time: 0.0,
            error: None,
        });
        let mut all: Vec<FileRecord> = s
            .files
            .values()
            .filter(|f| f.path.contains(filter))
            .cloned()
            .chain(pending.filter(|f| f.path.contains(filter)))
            .collect();
        all.sort_by(|a, b| a.path.cmp(&b.path));
        let total = all.len();
        (all.into_iter().skip(offset).take(limit).collect(), total)
    }

    /// Node of a file's frame on the current generation (query by example).
    pub fn locate(&self, rel: &str, frame: u32) -> Result<(u64, u32, (usize, usize))> {
        let s = self.serving();
        let f = s.file(rel)?;
        let g = s.current()?;
        let nodes = g.bmus.get(&f.id).ok_or_else(|| {
            ArchiveError::FailedPrecondition(format!(
                "{rel} is not indexed ({})",
                f.error.as_deref().unwrap_or("pending")
            ))
        })?;
        let node = *nodes.get(frame as usize).ok_or_else(|| {
            ArchiveError::InvalidArgument(format!(
                "frame {frame} is out of range: {rel} has frames 0..={}",
                nodes.len().saturating_sub(1)
            ))
        })?;
        let nx = g.record.map.nx;
        Ok((g.record.id, node, (node as usize % nx, node as usize / nx)))
    }

    /// The paper's search on generation `generation` (0 = current), with file paths.
    pub fn search(&self, generation: u64, query: &Query, limit: usize) -> Result<Found> {
        let s = self.serving();
        let g = s.generation_checked(generation)?;
        let r = index::search(&g.index, &g.record.map, query)?;
        let total = r.segments.len();
        let segments = r
            .segments
            .iter()
            .take(limit.clamp(1, MAX_SEGMENTS))
            .map(|seg| {
                let path = s.paths.get(&seg.file).cloned().unwrap_or_default();
                (path, seg.start, seg.end)
            })
            .collect();
        Ok(Found {
            generation: g.record.id,
            files: r.files,
            total,
            segments,
            expanded: r.expanded,
        })
    }

    /// Nodes within `threshold` of `node`.
    pub fn expand(&self, generation: u64, node: u32, threshold: f32) -> Result<Vec<u32>> {
        let s = self.serving();
        let g = s.generation_checked(generation)?;
        check_node(&g.record.map, node)?;
        check_threshold(threshold)?;
        Ok(index::expand(&g.record.map, node, threshold))
    }

    /// A segment of a take as a standalone BVH.
    pub fn export(&self, rel: &str, start: u32, end: u32) -> Result<Vec<u8>> {
        let record = self.serving().file(rel)?.clone();
        if record.state != FileState::Indexed {
            return Err(ArchiveError::FailedPrecondition(format!(
                "{rel} is not indexed"
            )));
        }
        if start > end || end >= record.frames {
            return Err(ArchiveError::InvalidArgument(format!(
                "segment {start}..={end} is out of range: {rel} has frames 0..={}",
                record.frames.saturating_sub(1)
            )));
        }
        let abs = self.root.join(rel);
        let bytes = std::fs::read(&abs).map_err(|e| io_err(&abs, e))?;
        if content_hash(&bytes) != record.hash {
            return Err(ArchiveError::FailedPrecondition(format!(
                "{rel} changed on disk since it was indexed; it is being re-indexed"
            )));
        }
        bvh::cut(&bytes, start as usize, end as usize)
            .map_err(|e| ArchiveError::Io(e.in_file(rel).to_string()))
    }

    /// The stored posture vectors of a take (for rendering its trajectory).
    pub fn vectors(&self, rel: &str) -> Result<Vec<f32>> {
        let id = self.serving().file(rel)?.id;
        Ok(self.store.vectors(id)?)
    }

    /// Trains a new generation and swaps it in. Blocks; `progress` is called per epoch.
    pub fn retrain(
        &self,
        opts: &RetrainOptions,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<GenerationRecord> {
        {
            let mut t = self.training.lock().unwrap_or_else(|e| e.into_inner());
            if t.is_some() {
                return Err(ArchiveError::FailedPrecondition(
                    "a retrain is already running".into(),
                ));
            }
            *t = Some(Progress {
                stage: "samples",
                epoch: 0,
                epochs: 0,
            });
        }
        let result = self.retrain_inner(opts, progress);
        *self.training.lock().unwrap_or_else(|e| e.into_inner()) = None;
        let mut w = self.writer();
        w.during_training = None;
        drop(w);
        result
    }

    fn set_progress(&self, p: &Progress, progress: &mut dyn FnMut(&Progress)) {
        *self.training.lock().unwrap_or_else(|e| e.into_inner()) = Some(p.clone());
        progress(p);
    }

    fn indexed_ids(&self) -> Vec<u32> {
        // Path order: the paper scans files in path order.
        self.serving()
            .files
            .values()
            .filter(|f| f.state == FileState::Indexed)
            .map(|f| f.id)
            .collect()
    }

    fn retrain_inner(
        &self,
        opts: &RetrainOptions,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<GenerationRecord> {
        let started = Instant::now();
        // 1. Samples: the current set, or a re-selection over every indexed take.
        let (current_set, ids) = {
            let mut w = self.writer();
            w.during_training = Some(Vec::new());
            (w.samples.clone(), self.indexed_ids())
        };
        if ids.is_empty() {
            return Err(ArchiveError::FailedPrecondition(
                "no indexed takes to train on".into(),
            ));
        }
        let target = opts.target_samples.or(if current_set.is_none() {
            Some(self.defaults.target_samples.unwrap_or(0))
        } else {
            None
        });
        let reselected = match target {
            None => None,
            Some(t) => {
                let vectors: Vec<(u32, Vec<f32>)> = ids
                    .iter()
                    .map(|&id| Ok((id, self.store.vectors(id)?)))
                    .collect::<Result<_>>()?;
                let frames: usize = vectors.iter().map(|(_, v)| v.len() / pose::DIM).sum();
                let t = if t == 0 {
                    (frames / 75).clamp(8, 1500)
                } else {
                    t
                };
                let refs: Vec<(u32, &[f32])> =
                    vectors.iter().map(|(id, v)| (*id, v.as_slice())).collect();
                let eps = samples::eps_for_target(pose::DIM, &refs, t);
                Some(samples::select(pose::DIM, eps, &refs))
            }
        };
        let set = reselected
            .as_ref()
            .or(current_set.as_ref())
            .ok_or_else(|| ArchiveError::FailedPrecondition("no samples".into()))?;
        if set.is_empty() {
            return Err(ArchiveError::FailedPrecondition(
                "no samples to train on".into(),
            ));
        }
        let selected_at = started.elapsed();
        // 2. Train.
        let mut cfg = TrainConfig::for_samples(set.len());
        if let Some((nx, ny)) = opts.grid {
            cfg.nx = nx;
            cfg.ny = ny;
        }
        cfg.epochs = opts.epochs.unwrap_or(self.defaults.epochs);
        cfg.trainer = opts.trainer.unwrap_or(self.defaults.trainer);
        cfg.seed = self.defaults.seed;
        let epochs = cfg.epochs;
        let mut last = Instant::now();
        let map = som::train(set.vectors(), pose::DIM, &cfg, &mut |epoch, total| {
            if last.elapsed().as_millis() >= 100 || epoch == total {
                last = Instant::now();
                self.set_progress(
                    &Progress {
                        stage: "training",
                        epoch,
                        epochs: total,
                    },
                    progress,
                );
            }
            true
        })
        .map_err(|e| ArchiveError::InvalidArgument(e.to_string()))?;
        let trained_at = started.elapsed();
        let qe = som::quantization_error(&map, set.vectors());
        let te = som::topographic_error(&map, set.vectors());
        let clustering = cluster::cluster(&map);
        let trained_samples = set.len() as u64;
        self.set_progress(
            &Progress {
                stage: "indexing",
                epoch: epochs,
                epochs,
            },
            progress,
        );
        // 3. Commit: every indexed take's nodes on the new map, in one transaction.
        let mut w = self.writer();
        let mut new_set = reselected;
        let mut staleness = 0u64;
        let landed = w.during_training.take().unwrap_or_default();
        if let Some(set) = new_set.as_mut() {
            for (id, added) in landed {
                set.remove_file(id);
                if added {
                    let before = set.len();
                    set.add_take(id, &self.store.vectors(id)?);
                    staleness += (set.len() - before) as u64;
                }
            }
        } else {
            // Samples that landed while training are what the new map has not seen.
            staleness = w
                .samples
                .as_ref()
                .map_or(0, |s| (s.len() as u64).saturating_sub(trained_samples));
        }
        let searcher = BmuSearcher::new(&map);
        let mut bmus: Vec<(u32, Vec<u32>)> = Vec::new();
        for id in self.indexed_ids() {
            bmus.push((id, searcher.bmus(&self.store.vectors(id)?)));
        }
        let nodes_at = started.elapsed();
        let gen_id = self
            .serving()
            .generation
            .as_ref()
            .map_or(1, |g| g.record.id + 1);
        let record = GenerationRecord {
            id: gen_id,
            map,
            clustering,
            quantization_error: qe,
            topographic_error: te,
            samples: trained_samples,
            seconds: started.elapsed().as_secs_f64(),
            epochs: epochs as u32,
            trainer: cfg.trainer.name().into(),
        };
        let sample_rows: Option<Vec<(Source, &[f32])>> = new_set.as_ref().map(|s| {
            s.sources()
                .iter()
                .copied()
                .zip(s.vectors().chunks_exact(pose::DIM))
                .collect()
        });
        self.store.commit_generation(&NewGeneration {
            record: &record,
            bmus: &bmus,
            samples: new_set
                .as_ref()
                .zip(sample_rows.as_deref())
                .map(|(s, rows)| (s.eps(), rows)),
        })?;
        let mut index = Index::new(record.map.len());
        for (id, b) in &bmus {
            index.add_file(*id, b);
        }
        let bmus = bmus.into_iter().map(|(f, b)| (f, b.into())).collect();
        let generation = Generation::new(record.clone(), bmus, index);
        if let Some(set) = new_set {
            w.samples = Some(set);
        }
        w.staleness = staleness;
        self.serving_mut().generation = Some(generation);
        drop(w);
        let done = started.elapsed().as_secs_f64();
        tracing::info!(
            generation = gen_id,
            samples_s = selected_at.as_secs_f64(),
            train_s = (trained_at - selected_at).as_secs_f64(),
            nodes_s = (nodes_at - trained_at).as_secs_f64(),
            commit_s = done - nodes_at.as_secs_f64(),
            "retrain stages"
        );
        self.emit(Event::Generation { id: gen_id });
        Ok(record)
    }

    /// The current map and clustering (cloned: rendering works outside the lock).
    pub fn map_of(&self, generation: u64) -> Result<(GenerationRecord, Vec<u64>)> {
        let s = self.serving();
        let g = s.generation_checked(generation)?;
        Ok((g.record.clone(), g.frame_counts()))
    }

    /// Nodes of every frame of a take on the current generation.
    pub fn nodes_of(&self, rel: &str) -> Result<(u64, Arc<[u32]>)> {
        let s = self.serving();
        let f = s.file(rel)?;
        let g = s.current()?;
        let nodes = g
            .bmus
            .get(&f.id)
            .cloned()
            .ok_or_else(|| ArchiveError::FailedPrecondition(format!("{rel} is not indexed")))?;
        Ok((g.record.id, nodes))
    }
}

/// Refuses node ids outside the map.
pub fn check_node(map: &Map, node: u32) -> Result<()> {
    if (node as usize) < map.len() {
        Ok(())
    } else {
        Err(ArchiveError::InvalidArgument(format!(
            "unknown node {node}: the map has nodes 0..={} ({}×{})",
            map.len() - 1,
            map.nx,
            map.ny
        )))
    }
}

/// Refuses negative and NaN thresholds.
pub fn check_threshold(t: f32) -> Result<()> {
    if t >= 0.0 && t.is_finite() {
        Ok(())
    } else {
        Err(ArchiveError::InvalidArgument(format!(
            "threshold must be a finite number ≥ 0, got {t}"
        )))
    }
}

/// The clustering of a map (kept for callers that only have a map).
pub fn clustering_of(map: &Map) -> Clustering {
    cluster::cluster(map)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{self, Action, Clip, Rig, TakeSpec};

    fn take_text(frames: usize) -> String {
        synth::take(&TakeSpec::new(
            Rig::Cmu,
            vec![Clip {
                action: Action::Walk,
                frames,
            }],
        ))
    }

    fn temp_archive(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("mm-archive-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A take prepared ahead and rewritten before its turn is indexed from what is on disk
    /// then, never from the stale preparation.
    #[test]
    fn a_take_rewritten_after_it_was_prepared_is_indexed_as_it_is_now() {
        let dir = temp_archive("prefetch");
        let path = dir.join("a.bvh");
        std::fs::write(&path, take_text(40)).unwrap();
        let archive = Archive::open(
            &dir,
            Store::in_memory().unwrap(),
            Vec::new(),
            TrainDefaults::default(),
        )
        .unwrap();
        let Look::Read(prepared) = archive.look("a.bvh") else {
            panic!("a new take is read")
        };
        assert!(matches!(prepared.parsed, Some(Ok((40, _, _)))));
        // Rewritten (other length, later mtime) after the preparation.
        std::fs::write(&path, take_text(70)).unwrap();
        let f = std::fs::File::options().write(true).open(&path).unwrap();
        f.set_modified(SystemTime::now() + std::time::Duration::from_secs(5))
            .unwrap();
        drop(f);
        let outcome = archive
            .index_path_with("a.bvh", Some(Look::Read(prepared)))
            .unwrap();
        assert_eq!(outcome, Outcome::Indexed);
        let (files, _) = archive.list("", 0, 10);
        assert_eq!(files.len(), 1);
        assert_eq!(files[0].frames, 70, "indexed from the file as it is now");
        // Unchanged since: nothing to read, and the sync leaves it alone.
        assert!(matches!(archive.look("a.bvh"), Look::Unchanged));
        assert_eq!(
            archive.sync(&["a.bvh".to_string()]).unwrap(),
            vec![("a.bvh".to_string(), Outcome::Unchanged)]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
