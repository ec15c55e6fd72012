//! The live archive: what the daemon serves (files, the current map generation and its
//! index) and every change to it, each applied to the store in one transaction and then to
//! memory. [`disk`] reads takes, [`sync`] indexes and removes them, [`retrain`] trains and
//! swaps generations, [`pictures`] renders; the queries are here.
//!
//! Locking: `serving` (read by every query) is write-locked only for the brief in-memory
//! apply; `writer` serialises changes (the sample set, file ids, the store's write side), so
//! a retrain trains without blocking indexing and swaps its generation in atomically.

mod budget;
mod disk;
mod pictures;
mod query;
mod retrain;
mod root;
mod state;
mod sync;

pub use budget::{DEFAULT_SEARCH_BUDGET, HEAVY_AT_ONCE, HEAVY_WORK};
pub use disk::{WRITE_GRACE, content_hash};
pub use query::{Found, FoundSegment};
pub use retrain::Progress;
pub use root::{DEFAULT_EMPTY_GRACE, ROOT_CHECK, RootCheck};
pub use state::{Generation, Serving};

use crate::error::{Error, Result};
use crate::metrics::Metrics;
use crate::request::{Export, Page};
use crate::store::{FileRecord, FileState, GenerationRecord, Store};
use motionmap_engine::index::{self, Index};
use motionmap_engine::levels::Level;
use motionmap_engine::rig::Aliases;
use motionmap_engine::samples::{SampleSet, Source};
use motionmap_engine::som::Trainer;
use motionmap_engine::{pose, take};
use state::Writer;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use tokio::sync::broadcast;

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
#[derive(Debug, Clone, Default)]
pub struct TrainDefaults {
    /// `None`: the trainer's own ([`Trainer::default_epochs`]).
    pub epochs: Option<usize>,
    pub trainer: Trainer,
    /// Samples wanted for the first map; `None` picks [`motionmap_engine::samples::default_target`].
    pub target_samples: Option<usize>,
    pub seed: u64,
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
    /// The running full scan, if any.
    pub scan: Option<ScanProgress>,
    /// The watcher has nothing left to do and no retrain runs ([`Archive::set_settled`]).
    pub settled: bool,
    /// Why the archive folder is unavailable (`None`: it is there).
    pub archive_error: Option<String>,
    /// The last failed write to the index database, while it has not succeeded since.
    pub store_error: Option<String>,
}

/// Progress of a full scan (a reconcile): takes looked at of those found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScanProgress {
    pub done: u64,
    pub total: u64,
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

/// The node of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Located {
    pub generation: u64,
    pub node: u32,
    pub x: usize,
    pub y: usize,
}

/// A take's nodes, frame by frame, on one generation.
#[derive(Debug, Clone)]
pub struct FileNodes {
    pub generation: u64,
    pub record: FileRecord,
    pub nodes: Arc<[u32]>,
}

/// The current map as queries see it: the generation's record, the frames on every node and
/// the map's threshold units.
#[derive(Debug, Clone)]
pub struct MapView {
    pub record: Arc<GenerationRecord>,
    /// Cluster levels, overview first, the record's clustering last.
    pub levels: Arc<Vec<Level>>,
    pub frame_counts: Vec<u64>,
    /// d̃, the median distance between 4-neighbouring model vectors.
    pub neighbour_distance: f32,
    /// The "widen T" step, [`index::t_step`].
    pub t_step: f32,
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
    /// The studio's joint names for canonical points (`[aliases]` in the config).
    aliases: Aliases,
    events: broadcast::Sender<Event>,
    stop: AtomicBool,
    scan: Mutex<Option<ScanProgress>>,
    settled: AtomicBool,
    metrics: Metrics,
    /// Parses of recently seen contents, for copies.
    contents: Mutex<disk::ContentCache>,
    root_state: Mutex<root::RootState>,
    search_budget: std::sync::atomic::AtomicU64,
    heavy: budget::Heavy,
}

impl Archive {
    /// Opens the store and loads what it holds; `ignore` lists files never to index (the db).
    pub fn open(
        root: &Path,
        store: Store,
        ignore: Vec<PathBuf>,
        defaults: TrainDefaults,
    ) -> Result<Arc<Archive>> {
        Archive::open_with_aliases(root, store, ignore, defaults, Aliases::none())
    }

    /// [`Archive::open`] with the studio's joint-name `aliases` for mapping rigs.
    pub fn open_with_aliases(
        root: &Path,
        store: Store,
        ignore: Vec<PathBuf>,
        defaults: TrainDefaults,
        aliases: Aliases,
    ) -> Result<Arc<Archive>> {
        let root = root
            .canonicalize()
            .map_err(|e| Error::Unavailable(format!("archive {}: {e}", root.display())))?;
        let snap = store.load()?;
        let mut serving = Serving::default();
        for f in snap.files {
            serving.put_file(f);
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
                .map(|p| p.canonicalize().unwrap_or(p))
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
            aliases,
            events,
            stop: AtomicBool::new(false),
            scan: Mutex::new(None),
            settled: AtomicBool::new(false),
            metrics: Metrics::new(),
            contents: Mutex::default(),
            root_state: Mutex::new(root::RootState::default()),
            search_budget: std::sync::atomic::AtomicU64::new(DEFAULT_SEARCH_BUDGET),
            heavy: budget::Heavy::default(),
        }))
    }

    /// Asks long operations (a reconciliation) to stop at the next take.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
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

    /// Tells watchers that the archive has settled (the first scan, or a burst of changes).
    pub fn settled(&self) {
        self.emit(Event::ScanSettled);
    }

    /// Whether the watcher has nothing left to do (set by the watcher: false when changes
    /// arrive, true once they are applied and a first map due is trained). `status` reports
    /// it as `settled` while no retrain runs.
    pub fn set_settled(&self, settled: bool) {
        self.settled.store(settled, Ordering::SeqCst);
    }

    /// The daemon's metrics.
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// The Prometheus text exposition of the metrics, with the current state.
    pub fn metrics_text(&self) -> String {
        self.metrics.render(&self.status())
    }

    fn set_scan(&self, scan: Option<ScanProgress>) {
        *self.scan.lock().unwrap_or_else(|e| e.into_inner()) = scan;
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
        // Settled and training first: a retrain commits before it ends, so a status that
        // reads "settled, not training" here sees that commit below (read the other way
        // round, a retrain ending in between gave "settled" with the old generation).
        let settled = self.settled.load(Ordering::SeqCst);
        let training = self.training.lock().ok().and_then(|t| t.clone());
        let s = self.serving();
        let mut st = Status {
            files_pending: s.pending.len() as u64,
            ..Status::default()
        };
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
            st.generation = g.id();
            st.grid = (g.map().nx, g.map().ny);
        }
        drop(s);
        let w = self.writer();
        st.samples = w.samples.as_ref().map_or(0, |s| s.len() as u64);
        st.staleness = w.staleness;
        drop(w);
        st.training = training;
        st.scan = *self.scan.lock().unwrap_or_else(|e| e.into_inner());
        st.settled = settled && st.training.is_none();
        st.archive_error = self.root_error();
        st.store_error = self.store.last_error();
        st
    }

    /// A page of the archive's takes (indexed, failed and pending) whose path contains the
    /// page's filter, in path order, with the number of matching takes.
    pub fn list(&self, page: &Page) -> (Vec<FileRecord>, usize) {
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
            .cloned()
            .chain(pending)
            .filter(|f| f.path.contains(&page.filter))
            .collect();
        all.sort_by(|a, b| a.path.cmp(&b.path));
        let total = all.len();
        let page = all.into_iter().skip(page.offset).take(page.limit).collect();
        (page, total)
    }

    /// Node of a file's frame on the current generation (query by example).
    pub fn locate(&self, rel: &str, frame: u32) -> Result<Located> {
        let s = self.serving();
        let (g, nodes) = s.nodes_of(rel, 0)?;
        let node = *nodes.get(frame as usize).ok_or_else(|| {
            Error::BadArgument(format!(
                "frame {frame} is out of range: {rel} has frames 0..={}",
                nodes.len().saturating_sub(1)
            ))
        })?;
        let (x, y) = g.map().coords(node as usize);
        Ok(Located {
            generation: g.id(),
            node,
            x,
            y,
        })
    }

    /// Nodes of every frame of a take on generation `generation` (0 = current).
    pub fn file_nodes(&self, rel: &str, generation: u64) -> Result<FileNodes> {
        let s = self.serving();
        let (g, nodes) = s.nodes_of(rel, generation)?;
        Ok(FileNodes {
            generation: g.id(),
            record: s.file(rel)?.clone(),
            nodes: nodes.clone(),
        })
    }

    /// Nodes within `threshold` (validated by [`crate::request::threshold`]) of `node`.
    pub fn expand(&self, generation: u64, node: u32, threshold: f32) -> Result<Vec<u32>> {
        let s = self.serving();
        let g = s.generation_checked(generation)?;
        g.check_node(node)?;
        Ok(index::expand(g.map(), node, threshold))
    }

    /// The map of generation `generation` (0 = current) as queries see it.
    pub fn map_view(&self, generation: u64) -> Result<MapView> {
        let s = self.serving();
        let g = s.generation_checked(generation)?;
        let neighbour_distance = g.map().median_neighbour_distance();
        Ok(MapView {
            record: g.record.clone(),
            levels: g.levels.clone(),
            frame_counts: g.frame_counts(),
            neighbour_distance,
            t_step: g.t_step,
        })
    }

    /// A segment of a take as a standalone BVH (an FBX take's written from its skeleton, at
    /// its rate).
    pub fn export(&self, export: &Export) -> Result<Vec<u8>> {
        let Export { file, start, end } = export;
        let record = self.serving().file(file)?.clone();
        if record.state != FileState::Indexed {
            return Err(Error::NotIndexed {
                file: file.clone(),
                why: record.error.unwrap_or_else(|| "pending".into()),
            });
        }
        if *end >= record.frames {
            return Err(Error::BadArgument(format!(
                "segment {start}..={end} is out of range: {file} has frames 0..={}",
                record.frames.saturating_sub(1)
            )));
        }
        let abs = self.root.join(take::file_of(file));
        let bytes = std::fs::read(&abs)
            .map_err(|e| Error::Unavailable(format!("{}: {e}", abs.display())))?;
        if content_hash(&bytes) != record.hash {
            return Err(Error::Changed(file.clone()));
        }
        take::cut(file, &bytes, *start as usize, *end as usize)
            .map_err(|e| Error::Unavailable(e.to_string()))
    }

    /// The stored posture vectors of a take.
    pub fn vectors(&self, rel: &str) -> Result<Vec<f32>> {
        let id = self.serving().file(rel)?.id;
        Ok(self.store.vectors(id)?)
    }
}

#[cfg(test)]
mod tests {
    use super::disk::Look;
    use super::*;
    use motionmap_engine::synth::{self, Action, Clip, Rig, TakeSpec};
    use std::time::SystemTime;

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
        assert!(matches!(
            &prepared.parsed.as_deref(),
            Some([(_, Ok((40, _, _)))])
        ));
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
        let (files, _) = archive.list(&Page::new("", 0, 10).unwrap());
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

    /// Copies of a take share one cache entry and get the same vectors (two copies looked at
    /// in the same parallel batch may both be parsed; later ones come from the cache).
    #[test]
    fn copies_of_a_take_are_parsed_once_and_indexed_alike() {
        let dir = temp_archive("copies");
        for rel in ["a/walk.bvh", "b/walk.bvh"] {
            std::fs::create_dir_all(dir.join(rel).parent().unwrap()).unwrap();
            std::fs::write(dir.join(rel), take_text(50)).unwrap();
        }
        std::fs::write(dir.join("other.bvh"), take_text(60)).unwrap();
        let archive = Archive::open(
            &dir,
            Store::in_memory().unwrap(),
            Vec::new(),
            TrainDefaults::default(),
        )
        .unwrap();
        let out = archive.reconcile().unwrap();
        assert!(out.iter().all(|(_, o)| *o == Outcome::Indexed), "{out:?}");
        assert_eq!(archive.contents.lock().unwrap().len(), 2, "two contents");
        let a = archive.vectors("a/walk.bvh").unwrap();
        assert_eq!(a.len(), 50 * pose::DIM);
        assert_eq!(a, archive.vectors("b/walk.bvh").unwrap());
        assert_ne!(a.len(), archive.vectors("other.bvh").unwrap().len());
        let d = archive.serving().distinct_indexed();
        assert_eq!((d.firsts.len(), d.frames, d.all.len()), (2, 110, 3));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
