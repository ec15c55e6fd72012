//! The serving generation: one trained map with everything its queries read (cluster levels,
//! the BMU searcher, every take's nodes, the run index, the ranking's paths). [`build`] makes
//! one from takes, [`Generation::add_take`] and [`Generation::remove_take`] keep it current as
//! takes land and leave, and it answers queries: [`keys`] (the key search, ranked on the
//! segments' own frames), [`like`] (search by clip) and [`query`] (locate, expand).
//! The daemon serves one; the evaluation harness and the examples build theirs by the same
//! functions, so a figure measured on one measures the product.

pub mod build;
pub mod keys;
pub mod like;
pub mod query;

use crate::bmu::BmuSearcher;
use crate::cluster::Clustering;
use crate::index::{self, FileId, Index, SearchError};
use crate::levels::{self, Level};
use crate::map::Map;
use crate::rank::{self, Track};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::Arc;

pub use keys::{FrameFits, KeyCandidates, Planned};
pub use like::{Clip, LikeCandidates, LikePlan};
pub use query::{Answer, FitOn, Hit, Located, RERANK_POOL, Ranking};

/// A trained map generation with its clustering and training figures (what a store keeps).
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationRecord {
    pub id: u64,
    pub map: Map,
    pub clustering: Clustering,
    pub quantization_error: f32,
    pub topographic_error: f32,
    pub samples: u64,
    pub seconds: f64,
    pub epochs: u32,
    pub trainer: String,
}

/// Why a query on a generation cannot be answered. Takes are named by id: the caller, who
/// knows their paths, names them in its own messages.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QueryError {
    /// A node id outside the map.
    #[error("unknown node {node}: the map has nodes 0..={last} ({nx}×{ny})", last = nx * ny - 1)]
    UnknownNode { node: u32, nx: usize, ny: usize },
    /// The take has no nodes on this generation (not indexed, or failed).
    #[error("take {0} has no nodes on this map")]
    NotMapped(FileId),
    /// A frame past the take's end.
    #[error("frame {frame} is out of range: the take has frames 0..={}", frames.saturating_sub(1))]
    FrameOutOfRange { frame: u32, frames: u32 },
    /// A clip that is not inside its take.
    #[error("clip {start}..={end}: the take has {frames} frames")]
    ClipOutOfRange { start: u32, end: u32, frames: u32 },
    /// The stored vectors lack the clip's frames (the take changed since it was indexed).
    #[error("the stored posture vectors lack the clip's frames")]
    ClipVectorsMissing,
    /// A key's posture is not a vector of the map's dimension.
    #[error("a key's posture has {len} values, the map's vectors {dim}")]
    BadPosture { len: usize, dim: usize },
    #[error(transparent)]
    Search(#[from] SearchError),
}

/// Stored posture vectors a query reads after its candidates are known (the daemon's store;
/// memory for the harness). Vectors are frame-major, [`Map::dim`] floats per frame. `Sync`:
/// a large re-ranking reads from two threads.
pub trait StoredVectors: Sync {
    /// Calls `f` with each of the takes `ids` (ascending, no repeats) that has vectors. A
    /// reader that fails stops early and reports its error itself.
    fn visit(&self, ids: &[FileId], f: &mut dyn FnMut(FileId, &[f32]));

    /// Calls `f(i, frames)` for each span `spans[i]` (sorted by take) whose frames
    /// `start..=end` are all stored, with those frames only (`dim` floats each). The default
    /// reads whole takes through [`StoredVectors::visit`]; a store overrides it to decode only
    /// the frames asked for.
    fn visit_spans(&self, spans: &[Span], dim: usize, f: &mut dyn FnMut(usize, &[f32])) {
        let mut ids: Vec<FileId> = spans.iter().map(|s| s.file).collect();
        ids.dedup();
        self.visit(&ids, &mut |id, v| {
            let from = spans.partition_point(|s| s.file < id);
            for (i, s) in spans.iter().enumerate().skip(from) {
                if s.file != id {
                    break;
                }
                if let Some(frames) = s.slice(v, dim) {
                    f(i, frames);
                }
            }
        });
    }
}

/// Frames `start..=end` of take `file`, as a query asks a store for them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Span {
    pub file: FileId,
    pub start: u32,
    pub end: u32,
}

impl From<index::Segment> for Span {
    fn from(s: index::Segment) -> Span {
        Span {
            file: s.file,
            start: s.start,
            end: s.end,
        }
    }
}

impl Span {
    /// The span's frames of a take's frame-major `vectors`, if they are all there.
    pub fn slice<T>(self, vectors: &[T], dim: usize) -> Option<&[T]> {
        vectors.get(self.start as usize * dim..(self.end as usize + 1) * dim)
    }
}

/// Takes in memory, sorted by id: `(id, vectors)`.
impl StoredVectors for &[(FileId, &[f32])] {
    fn visit(&self, ids: &[FileId], f: &mut dyn FnMut(FileId, &[f32])) {
        for &id in ids {
            if let Ok(i) = self.binary_search_by_key(&id, |t| t.0) {
                f(id, self[i].1);
            }
        }
    }
}

/// A generation that serves queries.
#[derive(Debug, Clone)]
pub struct Generation {
    /// The trained map with its clustering (shared: pictures render outside a lock).
    record: Arc<GenerationRecord>,
    /// Cluster levels over the record's clustering, overview first (derived, not stored).
    levels: Arc<Vec<Level>>,
    searcher: Arc<BmuSearcher>,
    index: Index,
    /// Per take, what the ranking reads of it: one lookup a candidate (a key search scores
    /// every segment of its answer, thousands on a large archive).
    takes: HashMap<FileId, Frames, BuildHasherDefault<IdHasher>>,
    /// The map's unit of scores ([`rank::unit`]).
    unit: f32,
    /// The map's step of T ([`index::t_step`]).
    t_step: f32,
}

impl Generation {
    /// A generation from its record and every take's nodes on it (the run index is built
    /// from them). The levels' icons are nodes frames map to at this point: levels are not
    /// redone as takes land on the same map.
    pub fn new(record: GenerationRecord, nodes: HashMap<FileId, Arc<[u32]>>) -> Generation {
        let mut index = Index::new(record.map.len());
        for (&file, n) in &nodes {
            index.add_file(file, n);
        }
        Generation::with_index(record, nodes, index)
    }

    /// [`Generation::new`] with the run index already built (a store keeps it).
    pub fn with_index(
        record: GenerationRecord,
        nodes: HashMap<FileId, Arc<[u32]>>,
        mut index: Index,
    ) -> Generation {
        let frames = frame_counts(record.map.len(), nodes.values());
        let takes: HashMap<FileId, Frames, BuildHasherDefault<IdHasher>> = nodes
            .into_iter()
            .map(|(f, nodes)| (f, Frames::of(&record.map, nodes)))
            .collect();
        index.set_paths(|f| takes.get(&f).map(|t| &*t.path));
        Generation {
            searcher: Arc::new(BmuSearcher::new(&record.map)),
            levels: Arc::new(levels::levels(&record.map, &record.clustering, &frames)),
            unit: rank::unit(&record.map),
            t_step: index::t_step(&record.map),
            record: Arc::new(record),
            index,
            takes,
        }
    }

    /// Adds (or replaces) a take's nodes and runs.
    pub fn add_take(&mut self, file: FileId, nodes: Arc<[u32]>) {
        self.remove_take(file);
        let frames = Frames::of(&self.record.map, nodes);
        self.index.add_track(file, &frames.nodes, &frames.path);
        self.takes.insert(file, frames);
    }

    /// Drops a take's nodes and runs.
    pub fn remove_take(&mut self, file: FileId) {
        self.index.remove_file(file);
        self.takes.remove(&file);
    }

    /// The generation's id.
    pub fn id(&self) -> u64 {
        self.record.id
    }

    /// The generation's record (map, clustering, training figures).
    pub fn record(&self) -> &Arc<GenerationRecord> {
        &self.record
    }

    /// The generation's map.
    pub fn map(&self) -> &Map {
        &self.record.map
    }

    /// Cluster levels, overview first, the record's clustering last.
    pub fn levels(&self) -> &Arc<Vec<Level>> {
        &self.levels
    }

    /// The map's best-matching-unit search (for takes landing on it).
    pub fn searcher(&self) -> &Arc<BmuSearcher> {
        &self.searcher
    }

    /// The run index.
    pub fn index(&self) -> &Index {
        &self.index
    }

    /// The node of every frame of take `file`.
    pub fn nodes_of(&self, file: FileId) -> Option<&Arc<[u32]>> {
        self.takes.get(&file).map(|t| &t.nodes)
    }

    /// A take's frames as ranking reads them.
    pub fn track(&self, file: FileId) -> Option<Track<'_>> {
        let t = self.takes.get(&file)?;
        Some(Track {
            nodes: &t.nodes,
            path: &t.path,
        })
    }

    /// The map's unit of scores, d̃ ([`rank::unit`]).
    pub fn unit(&self) -> f32 {
        self.unit
    }

    /// The map's step of T ([`index::t_step`]).
    pub fn t_step(&self) -> f32 {
        self.t_step
    }

    /// Frames mapped to every node.
    pub fn frame_counts(&self) -> Vec<u64> {
        frame_counts(self.record.map.len(), self.takes.values().map(|t| &t.nodes))
    }

    /// Refuses node ids outside the map.
    pub fn check_node(&self, node: u32) -> Result<(), QueryError> {
        let map = self.map();
        if (node as usize) < map.len() {
            Ok(())
        } else {
            Err(QueryError::UnknownNode {
                node,
                nx: map.nx,
                ny: map.ny,
            })
        }
    }
}

/// A take's nodes and the running length of its frames' path over the map (the ranking's
/// detour).
#[derive(Debug, Clone)]
struct Frames {
    nodes: Arc<[u32]>,
    path: Arc<[f32]>,
}

impl Frames {
    fn of(map: &Map, nodes: Arc<[u32]>) -> Frames {
        let path = rank::path_lengths(map, &nodes).into();
        Frames { nodes, path }
    }
}

/// A hasher for take ids (small integers the daemon hands out): one multiplication, where
/// the default hasher costs more than the lookup it serves.
#[derive(Default)]
struct IdHasher(u64);

impl Hasher for IdHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(b)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
    }

    fn write_u32(&mut self, id: u32) {
        self.0 = u64::from(id).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

/// Frames mapped to every node of a map of `nodes` nodes (nodes past the map are ignored).
fn frame_counts<'a>(nodes: usize, takes: impl Iterator<Item = &'a Arc<[u32]>>) -> Vec<u64> {
    let mut counts = vec![0u64; nodes];
    for take in takes {
        for &n in take.iter() {
            if let Some(c) = counts.get_mut(n as usize) {
                *c += 1;
            }
        }
    }
    counts
}

#[cfg(test)]
mod tests;
