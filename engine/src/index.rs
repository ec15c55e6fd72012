//! The run index (node → runs of consecutive frames) and the key-posture search of paper §4.

use std::collections::BTreeMap;

use crate::map::Map;

/// Identifier of an archive file inside the index.
pub type FileId = u32;

/// Most key nodes one query may name (before consecutive equal keys collapse).
pub const MAX_KEYS: usize = 64;

/// Consecutive frames of one file that all map to the same node; `start..=end` inclusive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Run {
    pub file: FileId,
    pub start: u32,
    pub end: u32,
}

/// Splits a file's per-frame best-matching units into runs, in frame order: consecutive
/// frames on the same node form one run. Returns `(node, run)` pairs.
pub fn runs(file: FileId, bmus: &[u32]) -> Vec<(u32, Run)> {
    let mut out = Vec::new();
    let mut iter = bmus.iter().copied().enumerate();
    let Some((_, mut node)) = iter.next() else {
        return out;
    };
    let mut start = 0u32;
    for (frame, bmu) in iter {
        if bmu != node {
            out.push((
                node,
                Run {
                    file,
                    start,
                    end: frame as u32 - 1,
                },
            ));
            node = bmu;
            start = frame as u32;
        }
    }
    out.push((
        node,
        Run {
            file,
            start,
            end: bmus.len() as u32 - 1,
        },
    ));
    out
}

/// The paper's hash table: for every node, the runs of frames that map to it.
///
/// Each node's runs are kept sorted by `(file, end)` (which, for the non-overlapping runs of
/// one file, is also frame order), so a file's runs on a node are contiguous.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Index {
    nodes: Vec<Vec<Run>>,
    /// Per node, aligned with its runs: the running path length of the run's take at the
    /// run ([`Index::add_track`]; 0 where none was given). A found segment carries those of
    /// its first and last run ([`Found`]), so a ranking can measure its path without reading
    /// the take.
    paths: Vec<Vec<f32>>,
    // Every file with at least one run → the sorted, distinct nodes it has runs on.
    files: BTreeMap<FileId, Vec<u32>>,
    n_runs: usize,
}

impl Index {
    /// An empty index over a map of `n_nodes` nodes.
    pub fn new(n_nodes: usize) -> Self {
        Self {
            nodes: vec![Vec::new(); n_nodes],
            paths: vec![Vec::new(); n_nodes],
            files: BTreeMap::new(),
            n_runs: 0,
        }
    }

    /// Builds an index from stored `(node, run)` pairs, in any order (e.g. loaded from a store).
    /// Exact duplicate pairs are kept once.
    ///
    /// # Panics
    /// If a node is `>= n_nodes` or a run has `start > end`.
    pub fn from_runs(n_nodes: usize, runs: impl IntoIterator<Item = (u32, Run)>) -> Self {
        let mut index = Self::new(n_nodes);
        for (node, run) in runs {
            index.check(node, &run);
            index.nodes[node as usize].push(run);
            index.files.entry(run.file).or_default().push(node);
        }
        for (list, paths) in index.nodes.iter_mut().zip(&mut index.paths) {
            list.sort_unstable_by_key(|r| (r.file, r.end, r.start));
            list.dedup();
            index.n_runs += list.len();
            *paths = vec![0.0; list.len()];
        }
        for nodes in index.files.values_mut() {
            nodes.sort_unstable();
            nodes.dedup();
        }
        index
    }

    fn check(&self, node: u32, run: &Run) {
        assert!(
            (node as usize) < self.nodes.len(),
            "node {node} out of range for an index of {} nodes",
            self.nodes.len()
        );
        assert!(run.start <= run.end, "run {run:?} has start > end");
    }

    /// Indexes a file from its per-frame best-matching units, replacing the file's runs if it
    /// is already present. A file without frames ends up absent. Its runs' paths are 0.
    ///
    /// # Panics
    /// If a BMU is `>= n_nodes()`.
    pub fn add_file(&mut self, file: FileId, bmus: &[u32]) {
        self.add_track(file, bmus, &[]);
    }

    /// [`Index::add_file`] with the running path length of every frame (`path[i]` for frame
    /// `i`, as [`crate::rank::path_lengths`] gives it; frames past its end count 0): each run
    /// keeps its first frame's.
    ///
    /// # Panics
    /// If a BMU is `>= n_nodes()`.
    pub fn add_track(&mut self, file: FileId, bmus: &[u32], path: &[f32]) {
        let file_runs = runs(file, bmus);
        let mut touched: Vec<u32> = Vec::with_capacity(file_runs.len());
        for &(node, ref run) in &file_runs {
            self.check(node, run);
            touched.push(node);
        }
        touched.sort_unstable();
        touched.dedup();
        self.remove_file(file);
        if file_runs.is_empty() {
            return;
        }
        for &(node, run) in &file_runs {
            let list = &mut self.nodes[node as usize];
            // The file is absent, and its runs come in frame order: each one goes right
            // after every run of files <= `file` already on the node.
            let at = list.partition_point(|r| r.file <= file);
            list.insert(at, run);
            let at_path = path.get(run.start as usize).copied().unwrap_or(0.0);
            self.paths[node as usize].insert(at, at_path);
        }
        self.n_runs += file_runs.len();
        self.files.insert(file, touched);
    }

    /// Removes every run of `file`; returns whether the file was present.
    pub fn remove_file(&mut self, file: FileId) -> bool {
        let Some(touched) = self.files.remove(&file) else {
            return false;
        };
        for node in touched {
            let list = &mut self.nodes[node as usize];
            let lo = list.partition_point(|r| r.file < file);
            let hi = list.partition_point(|r| r.file <= file);
            self.n_runs -= hi - lo;
            list.drain(lo..hi);
            self.paths[node as usize].drain(lo..hi);
        }
        true
    }

    /// The runs of `node`, sorted by `(file, end)`; empty for a node out of range.
    pub fn runs_of(&self, node: u32) -> &[Run] {
        self.nodes.get(node as usize).map_or(&[], Vec::as_slice)
    }

    /// Sets every run's path from its take's running path length (`path_of(file)[i]` for
    /// frame `i`, as for [`Index::add_track`]; 0 for a take without one): for an index built
    /// by [`Index::from_runs`].
    pub fn set_paths<'a>(&mut self, path_of: impl Fn(FileId) -> Option<&'a [f32]>) {
        for (list, paths) in self.nodes.iter().zip(&mut self.paths) {
            paths.clear();
            paths.extend(list.iter().map(|r| {
                path_of(r.file)
                    .and_then(|p| p.get(r.start as usize).copied())
                    .unwrap_or(0.0)
            }));
        }
    }

    /// The paths of `node`'s runs, aligned with [`Index::runs_of`].
    pub fn paths_of(&self, node: u32) -> &[f32] {
        self.paths.get(node as usize).map_or(&[], Vec::as_slice)
    }

    /// Number of nodes (the map size this index belongs to).
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Total number of runs over all nodes.
    pub fn n_runs(&self) -> usize {
        self.n_runs
    }

    /// Number of files with at least one run.
    pub fn files(&self) -> usize {
        self.files.len()
    }

    /// Whether `file` has runs in the index.
    pub fn contains_file(&self, file: FileId) -> bool {
        self.files.contains_key(&file)
    }

    /// Every `(node, run)` pair, by node then `(file, end)` (e.g. to save to a store).
    pub fn iter(&self) -> impl Iterator<Item = (u32, Run)> + '_ {
        self.nodes
            .iter()
            .enumerate()
            .flat_map(|(node, list)| list.iter().map(move |&r| (node as u32, r)))
    }
}

/// Every node whose model vector is within Euclidean distance `threshold` (≤) of node `key`'s,
/// `key` itself always included; sorted ids.
///
/// # Panics
/// If `key` is not a node of `map`.
pub fn expand(map: &Map, key: u32, threshold: f32) -> Vec<u32> {
    let mut out = Vec::new();
    let k = map.node(key as usize);
    // `sqrt(sum) <= threshold` implies `sum <= bound`, so a node whose partial sum passes
    // `bound` is out without changing any decision.
    let bound = threshold * threshold * (1.0 + 1e-5);
    for id in 0..map.len() {
        let near = || {
            squared_distance_within(k, map.node(id), bound).is_some_and(|s| s.sqrt() <= threshold)
        };
        if id == key as usize || near() {
            out.push(id as u32);
        }
    }
    out
}

const LANES: usize = 8;

/// `‖a − b‖²`, or `None` once a partial sum exceeds `bound`. Partial sums are checked with the
/// same lane reduction as the final one, and rounding is monotone, so they never exceed it.
fn squared_distance_within(a: &[f32], b: &[f32], bound: f32) -> Option<f32> {
    fn reduce(acc: &[f32; LANES]) -> f32 {
        ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
    }
    let mut acc = [0.0f32; LANES];
    let mut ac = a.chunks_exact(LANES);
    let mut bc = b.chunks_exact(LANES);
    for (i, (x, y)) in (&mut ac).zip(&mut bc).enumerate() {
        for l in 0..LANES {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
        // After the first chunk (small T rules most nodes out there), then every fourth:
        // partial sums only grow, so checking less often changes no decision, and a
        // reduction costs as much as a chunk.
        if (i == 0 || i % 4 == 3) && reduce(&acc) > bound {
            return None;
        }
    }
    for (l, (x, y)) in ac.remainder().iter().zip(bc.remainder()).enumerate() {
        let d = x - y;
        acc[l] += d * d;
    }
    Some(reduce(&acc))
}

/// A search request: ordered key nodes, the expansion threshold T and an optional span limit.
/// Built only through [`Query::new`], so every query holds 1..=[`MAX_KEYS`] keys and a valid
/// threshold; whether the keys are nodes of the map is checked by [`search`].
#[derive(Clone, Debug, PartialEq)]
pub struct Query {
    keys: Vec<u32>,
    threshold: f32,
    max_frames: Option<u32>,
}

impl Query {
    /// A query of `keys` in order, each widened by `threshold` ([`check_threshold`]), keeping
    /// segments of at most `max_frames` frames when given.
    pub fn new(
        keys: Vec<u32>,
        threshold: f32,
        max_frames: Option<u32>,
    ) -> Result<Query, SearchError> {
        if keys.is_empty() {
            return Err(SearchError::NoKeys);
        }
        if keys.len() > MAX_KEYS {
            return Err(SearchError::TooManyKeys {
                count: keys.len(),
                max: MAX_KEYS,
            });
        }
        Ok(Query {
            keys,
            threshold: check_threshold(threshold)?,
            max_frames,
        })
    }

    /// The key nodes, in order.
    pub fn keys(&self) -> &[u32] {
        &self.keys
    }

    /// The expansion threshold T.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The longest segment kept, in frames.
    pub fn max_frames(&self) -> Option<u32> {
        self.max_frames
    }
}

/// The step by which a person widens T (the web page's "Widen T"), as a share of the map's
/// median neighbour distance d̃: with 0.5 d̃ about half the keys widen at the first step and
/// every further step multiplies the nodes per key by 4–6 (`cargo bench --bench eval`).
pub const T_STEP_SHARE: f32 = 0.5;

/// The T step of `map`: [`T_STEP_SHARE`] × d̃ ([`Map::median_neighbour_distance`]); a map
/// whose neighbours are all identical still gets a usable step.
pub fn t_step(map: &Map) -> f32 {
    let d = map.median_neighbour_distance();
    if d > 0.0 { d * T_STEP_SHARE } else { 0.025 }
}

/// The one rule for a threshold T (of a search or a key expansion): a finite number ≥ 0.
pub fn check_threshold(t: f32) -> Result<f32, SearchError> {
    if t.is_finite() && t >= 0.0 {
        Ok(t)
    } else {
        Err(SearchError::BadThreshold(t))
    }
}

/// A found motion segment: frames `start..=end` of `file`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Segment {
    pub file: FileId,
    pub start: u32,
    pub end: u32,
}

/// The answer to a [`Query`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SearchResult {
    /// Found segments, sorted by `(file, start, end)`.
    pub segments: Vec<Segment>,
    /// Number of distinct files among the segments (the paper's "Choice").
    pub files: usize,
    /// The expanded node set of each key, after consecutive equal keys collapsed.
    pub expanded: Vec<Vec<u32>>,
}

/// Why a query cannot be answered.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SearchError {
    #[error("a search needs at least one key node")]
    NoKeys,
    #[error("{count} keys given, at most {max} are allowed")]
    TooManyKeys { count: usize, max: usize },
    #[error("unknown node {node}: the map has {nodes} nodes (ids 0..{nodes})")]
    UnknownNode { node: u32, nodes: usize },
    #[error("threshold must be a finite number ≥ 0, got {0}")]
    BadThreshold(f32),
    #[error("the map has {map} nodes but the index has {index}")]
    NodeCountMismatch { map: usize, index: usize },
}

/// A checked query with its keys' expanded node sets (consecutive equal keys collapsed):
/// what [`run`] visits, worked out once so a server can weigh a search ([`Plan::work`])
/// before running it.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    query: Query,
    nodes: usize,
    expanded: Vec<Vec<u32>>,
}

impl Plan {
    /// Expands `query`'s keys on `map`; every key must be a node of it.
    pub fn new(map: &Map, query: Query) -> Result<Plan, SearchError> {
        if let Some(&node) = query.keys.iter().find(|&&k| k as usize >= map.len()) {
            return Err(SearchError::UnknownNode {
                node,
                nodes: map.len(),
            });
        }
        let mut expanded: Vec<Vec<u32>> = Vec::new();
        let mut prev = None;
        for &k in &query.keys {
            if prev != Some(k) {
                expanded.push(expand(map, k, query.threshold));
                prev = Some(k);
            }
        }
        Ok(Plan {
            query,
            nodes: map.len(),
            expanded,
        })
    }

    /// The query planned.
    pub fn query(&self) -> &Query {
        &self.query
    }

    /// The expanded node set of each key.
    pub fn expanded(&self) -> &[Vec<u32>] {
        &self.expanded
    }

    /// The index runs the search visits: those on every expanded node, summed over the keys.
    pub fn work(&self, index: &Index) -> u64 {
        self.expanded
            .iter()
            .flatten()
            .filter(|&&n| (n as usize) < index.n_nodes())
            .map(|&n| index.runs_of(n).len() as u64)
            .sum()
    }
}

/// Finds the segments that pass through the query's key postures in order (paper §4,
/// steps 1–5, as made exact in SPEC §2): [`Plan::new`] then [`run`].
pub fn search(index: &Index, map: &Map, query: &Query) -> Result<SearchResult, SearchError> {
    run(index, &Plan::new(map, query.clone())?)
}

/// The search of a [`Plan`] on `index` (of the plan's map).
pub fn run(index: &Index, plan: &Plan) -> Result<SearchResult, SearchError> {
    let found = run_found(index, plan)?;
    let segments: Vec<Segment> = found.found.iter().map(|f| f.segment).collect();
    Ok(SearchResult {
        files: found.files,
        segments,
        expanded: found.expanded,
    })
}

/// One end of a found segment: the node of its run and the run's path ([`Index::paths_of`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct End {
    pub node: u32,
    pub path: f32,
}

/// A found segment with the runs it starts and ends on: what a ranking needs of a one- or
/// two-key segment (its end nodes and the path between them) without reading its take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Found {
    pub segment: Segment,
    /// The run of its first frame.
    pub first: End,
    /// The run of its last frame.
    pub last: End,
}

impl AsRef<Segment> for Found {
    fn as_ref(&self) -> &Segment {
        &self.segment
    }
}

impl AsRef<Segment> for Segment {
    fn as_ref(&self) -> &Segment {
        self
    }
}

/// [`run`]'s answer with each segment's ends ([`run_found`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FoundResult {
    /// Found segments, sorted by `(file, start, end)`.
    pub found: Vec<Found>,
    /// Number of distinct files among them.
    pub files: usize,
    /// The expanded node set of each key, after consecutive equal keys collapsed.
    pub expanded: Vec<Vec<u32>>,
}

/// [`run`] keeping each segment's [`Found::first`] and [`Found::last`] run.
pub fn run_found(index: &Index, plan: &Plan) -> Result<FoundResult, SearchError> {
    if plan.nodes != index.n_nodes() {
        return Err(SearchError::NodeCountMismatch {
            map: plan.nodes,
            index: index.n_nodes(),
        });
    }
    let query = &plan.query;
    let expanded = plan.expanded.clone();
    let end = |node: u32, j: usize| End {
        node,
        path: index.paths_of(node).get(j).copied().unwrap_or(0.0),
    };

    // Step 1. Invariant from here on: `list` is sorted by (file, end).
    let mut list: Vec<Found> = Vec::new();
    for &node in &expanded[0] {
        list.extend(index.runs_of(node).iter().enumerate().map(|(j, r)| {
            let at = end(node, j);
            Found {
                segment: Segment {
                    file: r.file,
                    start: r.start,
                    end: r.end,
                },
                first: at,
                last: at,
            }
        }));
    }
    if expanded[0].len() > 1 {
        // Runs of one file on different nodes never share an end frame.
        radix_sort_by_key(&mut list, |f| pack(f.segment.file, f.segment.end));
    }

    // Steps 2–4. Each step maps an end to the next larger end in the same file, which is
    // monotone within a file, so the list stays sorted without re-sorting.
    let mut ends: Vec<(u64, End)> = Vec::new();
    for set in &expanded[1..] {
        if list.is_empty() {
            break;
        }
        if let [node] = set[..] {
            let runs = index.runs_of(node);
            advance(
                &mut list,
                runs.len(),
                |j| pack(runs[j].file, runs[j].end),
                |j| end(node, j),
            );
        } else {
            ends.clear();
            for &node in set {
                let runs = index.runs_of(node).iter().enumerate();
                ends.extend(runs.map(|(j, r)| (pack(r.file, r.end), end(node, j))));
            }
            radix_sort_by_key(&mut ends, |e| e.0);
            advance(&mut list, ends.len(), |j| ends[j].0, |j| ends[j].1);
        }
    }

    // Step 5: of segments sharing (file, end) keep the largest start (the shortest); the
    // list sorted by (file, end) puts them side by side.
    let mut found = list;
    found.dedup_by(|f, kept| {
        let same = kept.segment.file == f.segment.file && kept.segment.end == f.segment.end;
        if same && f.segment.start > kept.segment.start {
            kept.segment.start = f.segment.start;
            kept.first = f.first;
        }
        same
    });
    if let Some(max) = query.max_frames {
        found.retain(|f| f.segment.end - f.segment.start < max);
    }
    // For non-overlapping runs the (file, end) order already is the (file, start, end) order
    // (ends are distinct and the end mapping is monotone): sorted only if it is not.
    if !found.is_sorted_by_key(|f| f.segment) {
        found.sort_unstable_by_key(|f| f.segment);
    }
    Ok(FoundResult {
        files: distinct_files(&found),
        found,
        expanded,
    })
}

/// Distinct files of segments grouped by file (as every search returns them).
pub fn distinct_files<S: AsRef<Segment>>(segments: &[S]) -> usize {
    segments
        .chunk_by(|a, b| a.as_ref().file == b.as_ref().file)
        .count()
}

/// Keeps the segments of the files `allow` passes, asking once per file (segments come
/// grouped by file).
pub fn retain_files<S: AsRef<Segment>>(segments: &mut Vec<S>, allow: impl Fn(FileId) -> bool) {
    let mut last: Option<(FileId, bool)> = None;
    segments.retain(|seg| match last {
        Some((f, keep)) if f == seg.as_ref().file => keep,
        _ => {
            let file = seg.as_ref().file;
            let keep = allow(file);
            last = Some((file, keep));
            keep
        }
    });
}

/// `(file, end)` as one integer with the same order.
fn pack(file: FileId, end: u32) -> u64 {
    (u64::from(file) << 32) | u64::from(end)
}

/// Sorts `v` by `key` (stable): an LSD radix sort over 11-bit digits for long lists, skipping
/// digits every key shares (packed `(file, end)` keys of a few thousand files and takes below
/// 2²¹ frames need two or three passes); the comparison sort below 512 elements. Widened keys
/// gather tens of thousands of runs, where this is about five times faster than sorting.
fn radix_sort_by_key<T: Copy>(v: &mut Vec<T>, key: impl Fn(&T) -> u64) {
    const BITS: u32 = 11;
    const BUCKETS: usize = 1 << BITS;
    if v.len() < 512 {
        v.sort_by_key(&key);
        return;
    }
    let (mut all_or, mut all_and) = (0u64, u64::MAX);
    for x in v.iter() {
        let k = key(x);
        all_or |= k;
        all_and &= k;
    }
    // Bits where keys differ; digits without any are already in order.
    let varying = all_or ^ all_and;
    let mut buf = v.clone();
    let mut shift = 0;
    while shift < 64 {
        if (varying >> shift) & (BUCKETS as u64 - 1) != 0 {
            let digit = |x: &T| ((key(x) >> shift) as usize) & (BUCKETS - 1);
            let mut at = [0usize; BUCKETS];
            for x in v.iter() {
                at[digit(x)] += 1;
            }
            let mut sum = 0;
            for c in at.iter_mut() {
                (*c, sum) = (sum, sum + *c);
            }
            for x in v.iter() {
                let d = digit(x);
                buf[at[d]] = *x;
                at[d] += 1;
            }
            std::mem::swap(v, &mut buf);
        }
        shift += BITS;
    }
}

/// Steps 2–3 for one key: its `n` entries E_i, sorted by packed `(file, end)` (entry `j`'s
/// is `key(j)`, its run `last(j)`); every element of `list` (sorted likewise) takes the
/// smallest end of its file that is larger than its own, with that entry's run, or is
/// dropped.
fn advance(
    list: &mut Vec<Found>,
    n: usize,
    key: impl Fn(usize) -> u64,
    last: impl Fn(usize) -> End,
) {
    let mut j = 0;
    list.retain_mut(|f| {
        let own = pack(f.segment.file, f.segment.end);
        while j < n && key(j) <= own {
            j += 1;
        }
        match (j < n).then(|| key(j)) {
            Some(next) if next >> 32 == u64::from(f.segment.file) => {
                f.segment.end = next as u32;
                f.last = last(j);
                true
            }
            _ => false,
        }
    });
}

#[cfg(test)]
mod tests;
