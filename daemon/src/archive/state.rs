//! What the archive holds in memory: the [`Serving`] state every query reads (files, the
//! current generation and its run index) and the [`Writer`] state only one change at a time
//! may touch (the sample set, file ids, staleness).

use crate::error::{Error, Result};
use crate::store::{FileRecord, FileState, GenerationRecord};
use motionmap_engine::bmu::BmuSearcher;
use motionmap_engine::index::{self, Index};
use motionmap_engine::levels::{self, Level};
use motionmap_engine::map::Map;
use motionmap_engine::rank::{self, Track};
use motionmap_engine::samples::SampleSet;
use motionmap_engine::take;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::Arc;

/// A generation that serves searches.
#[derive(Debug, Clone)]
pub struct Generation {
    /// The trained map with its clustering and figures (shared: pictures render outside the
    /// lock).
    pub record: Arc<GenerationRecord>,
    /// Cluster levels over the record's clustering, overview first (derived, not stored).
    pub levels: Arc<Vec<Level>>,
    pub searcher: Arc<BmuSearcher>,
    pub index: Index,
    /// Node of every frame, per file id.
    pub bmus: HashMap<u32, Arc<[u32]>>,
    /// Per file id, the running length of its frames' path over the map (ranking's detour).
    paths: HashMap<u32, Arc<[f32]>>,
    /// The map's unit of scores ([`rank::unit`]).
    pub unit: f32,
    /// The map's step of T ([`index::t_step`]).
    pub t_step: f32,
}

impl Generation {
    /// A generation from its record and every file's nodes on it.
    /// The levels' icons are nodes frames map to at this point (levels are not redone as
    /// takes land on the same map).
    pub fn new(record: GenerationRecord, bmus: HashMap<u32, Arc<[u32]>>, index: Index) -> Self {
        let frames = frame_counts(record.map.len(), &bmus);
        let paths = bmus
            .iter()
            .map(|(&f, n)| (f, rank::path_lengths(&record.map, n).into()))
            .collect();
        Generation {
            searcher: Arc::new(BmuSearcher::new(&record.map)),
            levels: Arc::new(levels::levels(&record.map, &record.clustering, &frames)),
            unit: rank::unit(&record.map),
            t_step: index::t_step(&record.map),
            record: Arc::new(record),
            index,
            bmus,
            paths,
        }
    }

    /// A file's frames as ranking reads them.
    pub fn track(&self, id: u32) -> Option<Track<'_>> {
        Some(Track {
            nodes: self.bmus.get(&id)?,
            path: self.paths.get(&id)?,
        })
    }

    /// Adds (or replaces) a file's nodes and runs.
    pub fn add_file(&mut self, id: u32, nodes: Arc<[u32]>) {
        self.remove_file(id);
        self.index.add_file(id, &nodes);
        self.paths
            .insert(id, rank::path_lengths(&self.record.map, &nodes).into());
        self.bmus.insert(id, nodes);
    }

    /// The generation's id.
    pub fn id(&self) -> u64 {
        self.record.id
    }

    /// The generation's map.
    pub fn map(&self) -> &Map {
        &self.record.map
    }

    /// Frames mapped to every node.
    pub fn frame_counts(&self) -> Vec<u64> {
        frame_counts(self.record.map.len(), &self.bmus)
    }

    /// Refuses node ids outside the map.
    pub fn check_node(&self, node: u32) -> Result<()> {
        let map = self.map();
        if (node as usize) < map.len() {
            Ok(())
        } else {
            Err(Error::UnknownNode {
                node,
                nx: map.nx,
                ny: map.ny,
            })
        }
    }

    /// Drops a file's nodes and runs.
    pub fn remove_file(&mut self, id: u32) {
        self.index.remove_file(id);
        self.bmus.remove(&id);
        self.paths.remove(&id);
    }
}

/// What queries read.
#[derive(Debug, Default)]
pub struct Serving {
    pub files: BTreeMap<String, FileRecord>,
    pub paths: HashMap<u32, String>,
    pub generation: Option<Generation>,
    /// Takes seen but still being written (not in the store yet).
    pub pending: BTreeSet<String>,
}

impl Serving {
    /// The current generation.
    pub fn current(&self) -> Result<&Generation> {
        self.generation.as_ref().ok_or(Error::NoMap)
    }

    /// The current generation, checked against the one the caller's keys came from
    /// (0 = whatever is current).
    pub fn generation_checked(&self, wanted: u64) -> Result<&Generation> {
        let g = self.current()?;
        if wanted != 0 && wanted != g.id() {
            return Err(Error::StaleGeneration {
                wanted,
                current: g.id(),
            });
        }
        Ok(g)
    }

    /// The record of a take.
    pub fn file(&self, path: &str) -> Result<&FileRecord> {
        self.files
            .get(path)
            .ok_or_else(|| Error::UnknownFile(path.to_string()))
    }

    /// A take's nodes on generation `wanted` (0 = current).
    pub fn nodes_of(&self, path: &str, wanted: u64) -> Result<(&Generation, &Arc<[u32]>)> {
        let f = self.file(path)?;
        let g = self.generation_checked(wanted)?;
        let nodes = g.bmus.get(&f.id).ok_or_else(|| Error::NotIndexed {
            file: path.to_string(),
            why: f.error.clone().unwrap_or_else(|| "pending".into()),
        })?;
        Ok((g, nodes))
    }

    /// The records of every take of the file `file` (its own path, or `file#STACK`), in key
    /// order.
    pub fn records_of(&self, file: &str) -> Vec<FileRecord> {
        let mut out: Vec<FileRecord> = self.files.get(file).into_iter().cloned().collect();
        let prefix = format!("{file}#");
        out.extend(
            self.files
                .range(prefix.clone()..)
                .take_while(|(k, _)| k.starts_with(&prefix))
                .filter(|(k, _)| take::file_of(k) == file)
                .map(|(_, r)| r.clone()),
        );
        out
    }

    /// Whether the store knows any take of the file `file`.
    pub fn has_file(&self, file: &str) -> bool {
        !self.records_of(file).is_empty()
    }

    /// Puts a take's record in place (new, changed or renamed).
    pub fn put_file(&mut self, record: FileRecord) {
        self.pending.remove(&record.path);
        self.paths.insert(record.id, record.path.clone());
        self.files.insert(record.path.clone(), record);
    }

    /// Forgets a take and its nodes.
    pub fn remove_file(&mut self, record: &FileRecord) {
        self.pending.remove(&record.path);
        self.files.remove(&record.path);
        self.paths.remove(&record.id);
        if let Some(g) = self.generation.as_mut() {
            g.remove_file(record.id);
        }
    }

    /// Ids of the indexed takes, in path order (the paper scans files in path order).
    pub fn indexed_ids(&self) -> Vec<u32> {
        self.files
            .values()
            .filter(|f| f.state == FileState::Indexed)
            .map(|f| f.id)
            .collect()
    }

    /// The indexed takes by content: real archives repeat themselves (copies, re-exports),
    /// and takes of equal content have equal posture vectors, so they add no samples after
    /// the first (every frame of a copy is within ε of what its original left) and land on
    /// the same nodes.
    pub fn distinct_indexed(&self) -> Distinct {
        // The stacks of one file share its hash and size: the stack tells them apart.
        let mut first: HashMap<(u64, u64, u32, Option<&str>), u32> = HashMap::new();
        let mut d = Distinct::default();
        for f in self
            .files
            .values()
            .filter(|f| f.state == FileState::Indexed)
        {
            let stack = take::split_key(&f.path).1;
            let rep = *first
                .entry((f.hash, f.size, f.frames, stack))
                .or_insert_with(|| {
                    d.firsts.push(f.id);
                    d.frames += f.frames as usize;
                    f.id
                });
            d.all.push((f.id, rep));
        }
        d
    }
}

/// The indexed takes, in path order, grouped by content ([`Serving::distinct_indexed`]).
#[derive(Debug, Default)]
pub struct Distinct {
    /// The first take of every distinct content, in path order.
    pub firsts: Vec<u32>,
    /// Frames of those takes.
    pub frames: usize,
    /// Every indexed take with the first take of its content.
    pub all: Vec<(u32, u32)>,
}

/// The sample set and everything else only one writer may change at a time.
#[derive(Debug)]
pub struct Writer {
    pub samples: Option<SampleSet>,
    pub next_id: u32,
    /// Samples added since the current generation was trained.
    pub staleness: u64,
    /// Files indexed (true) or dropped (false) while a retrain runs, replayed into the
    /// re-selected sample set it commits.
    pub during_training: Option<Vec<(u32, bool)>>,
}

impl Writer {
    /// The id of a known take, or a fresh one.
    pub fn id_for(&mut self, known: Option<&FileRecord>) -> u32 {
        known.map_or_else(
            || {
                self.next_id += 1;
                self.next_id - 1
            },
            |k| k.id,
        )
    }

    /// Notes a take dropped from the samples (failed or removed).
    pub fn drop_take(&mut self, id: u32) {
        if let Some(s) = self.samples.as_mut() {
            s.remove_file(id);
        }
        if let Some(t) = self.during_training.as_mut() {
            t.push((id, false));
        }
    }
}

/// Frames mapped to every node of a map of `nodes` nodes (nodes past the map are ignored).
fn frame_counts(nodes: usize, bmus: &HashMap<u32, Arc<[u32]>>) -> Vec<u64> {
    let mut counts = vec![0u64; nodes];
    for file in bmus.values() {
        for &n in file.iter() {
            if let Some(c) = counts.get_mut(n as usize) {
                *c += 1;
            }
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(id: u32, path: &str, hash: u64, frames: u32, state: FileState) -> FileRecord {
        FileRecord {
            id,
            path: path.into(),
            size: 100,
            mtime_ns: 0,
            hash,
            state,
            frames,
            frame_time: 1.0 / 30.0,
            error: None,
        }
    }

    #[test]
    fn copies_are_grouped_under_the_first_take_of_their_content() {
        let mut s = Serving::default();
        s.put_file(record(7, "b/walk.bvh", 1, 40, FileState::Indexed));
        s.put_file(record(3, "a/walk.bvh", 1, 40, FileState::Indexed));
        s.put_file(record(5, "a/run.bvh", 2, 30, FileState::Indexed));
        // Same bytes' hash but another length: not a copy.
        s.put_file(record(9, "c/walk.bvh", 1, 41, FileState::Indexed));
        s.put_file(record(4, "a/bad.bvh", 1, 40, FileState::Failed));
        let d = s.distinct_indexed();
        assert_eq!(d.firsts, vec![5, 3, 9]);
        assert_eq!(d.frames, 30 + 40 + 41);
        assert_eq!(d.all, vec![(5, 5), (3, 3), (7, 3), (9, 9)]);
    }
}
