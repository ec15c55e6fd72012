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
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Index {
    nodes: Vec<Vec<Run>>,
    // Every file with at least one run → the sorted, distinct nodes it has runs on.
    files: BTreeMap<FileId, Vec<u32>>,
    n_runs: usize,
}

impl Index {
    /// An empty index over a map of `n_nodes` nodes.
    pub fn new(n_nodes: usize) -> Self {
        Self {
            nodes: vec![Vec::new(); n_nodes],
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
        for list in &mut index.nodes {
            list.sort_unstable_by_key(|r| (r.file, r.end, r.start));
            list.dedup();
            index.n_runs += list.len();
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
    /// is already present. A file without frames ends up absent.
    ///
    /// # Panics
    /// If a BMU is `>= n_nodes()`.
    pub fn add_file(&mut self, file: FileId, bmus: &[u32]) {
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
        }
        true
    }

    /// The runs of `node`, sorted by `(file, end)`; empty for a node out of range.
    pub fn runs_of(&self, node: u32) -> &[Run] {
        self.nodes.get(node as usize).map_or(&[], Vec::as_slice)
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
    if plan.nodes != index.n_nodes() {
        return Err(SearchError::NodeCountMismatch {
            map: plan.nodes,
            index: index.n_nodes(),
        });
    }
    let query = &plan.query;
    let expanded = plan.expanded.clone();

    // Step 1. Invariant from here on: `list` is sorted by (file, end).
    let mut list: Vec<Segment> = Vec::new();
    for &node in &expanded[0] {
        list.extend(index.runs_of(node).iter().map(|r| Segment {
            file: r.file,
            start: r.start,
            end: r.end,
        }));
    }
    if expanded[0].len() > 1 {
        // Runs of one file on different nodes never share an end frame.
        radix_sort_by_key(&mut list, |s| pack(s.file, s.end));
    }

    // Steps 2–4. Each step maps an end to the next larger end in the same file, which is
    // monotone within a file, so the list stays sorted without re-sorting.
    let mut ends: Vec<u64> = Vec::new();
    for set in &expanded[1..] {
        if list.is_empty() {
            break;
        }
        if let [node] = set[..] {
            advance(&mut list, index.runs_of(node), |r| pack(r.file, r.end));
        } else {
            ends.clear();
            for &node in set {
                ends.extend(index.runs_of(node).iter().map(|r| pack(r.file, r.end)));
            }
            radix_sort_by_key(&mut ends, |&e| e);
            advance(&mut list, &ends, |&e| e);
        }
    }

    // Step 5: of segments sharing (file, end) keep the largest start (the shortest); the
    // list sorted by (file, end) puts them side by side.
    let mut segments: Vec<Segment> = Vec::with_capacity(list.len());
    for s in list {
        match segments.last_mut() {
            Some(last) if last.file == s.file && last.end == s.end => {
                last.start = last.start.max(s.start);
            }
            _ => segments.push(s),
        }
    }
    if let Some(max) = query.max_frames {
        segments.retain(|s| s.end - s.start < max);
    }
    // For non-overlapping runs the (file, end) order already is the (file, start, end) order
    // (ends are distinct and the end mapping is monotone), which this sort only verifies.
    segments.sort_unstable();
    Ok(SearchResult {
        files: distinct_files(&segments),
        segments,
        expanded,
    })
}

/// Distinct files of segments grouped by file (as every search returns them).
pub fn distinct_files(segments: &[Segment]) -> usize {
    segments.chunk_by(|a, b| a.file == b.file).count()
}

/// Keeps the segments of the files `allow` passes, asking once per file (segments come
/// grouped by file).
pub fn retain_files(segments: &mut Vec<Segment>, allow: impl Fn(FileId) -> bool) {
    let mut last: Option<(FileId, bool)> = None;
    segments.retain(|seg| match last {
        Some((f, keep)) if f == seg.file => keep,
        _ => {
            let keep = allow(seg.file);
            last = Some((seg.file, keep));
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

/// Steps 2–3 for one key: `entries` is E_i sorted by packed `(file, end)` (as given by `key`);
/// every element of `list` (sorted likewise) takes the smallest end of its file that is larger
/// than its own, or is dropped.
fn advance<T>(list: &mut Vec<Segment>, entries: &[T], key: impl Fn(&T) -> u64) {
    let mut j = 0;
    list.retain_mut(|s| {
        let own = pack(s.file, s.end);
        while j < entries.len() && key(&entries[j]) <= own {
            j += 1;
        }
        match entries.get(j).map(&key) {
            Some(next) if next >> 32 == u64::from(s.file) => {
                s.end = next as u32;
                true
            }
            _ => false,
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn line_map(values: &[f32]) -> Map {
        Map {
            nx: values.len(),
            ny: 1,
            dim: 1,
            nodes: values.to_vec(),
        }
    }

    #[test]
    fn radix_sort_matches_the_standard_sort() {
        let mut state = 7u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            state >> 11
        };
        for (n, bits) in [(10, 64), (600, 12), (5000, 40), (20_000, 53), (3000, 1)] {
            let mask = if bits == 64 {
                u64::MAX
            } else {
                (1u64 << bits) - 1
            };
            // Pairs with duplicate keys check that the sort is stable.
            let mut v: Vec<(u64, u32)> = (0..n).map(|i| (next() & mask, i as u32)).collect();
            let mut want = v.clone();
            want.sort_by_key(|p| p.0);
            radix_sort_by_key(&mut v, |p| p.0);
            assert_eq!(v, want, "{n} keys of {bits} bits");
        }
    }

    fn seg(file: FileId, start: u32, end: u32) -> Segment {
        Segment { file, start, end }
    }

    fn run(file: FileId, start: u32, end: u32) -> Run {
        Run { file, start, end }
    }

    fn query(keys: &[u32], threshold: f32) -> Query {
        Query::new(keys.to_vec(), threshold, None).unwrap()
    }

    #[test]
    fn files_are_counted_and_filtered_once_per_file() {
        let seg = |file, start| Segment {
            file,
            start,
            end: start + 1,
        };
        let mut segments = vec![seg(1, 0), seg(1, 5), seg(2, 0), seg(3, 0), seg(3, 4)];
        assert_eq!(distinct_files(&segments), 3);
        let asked = std::cell::RefCell::new(Vec::new());
        retain_files(&mut segments, |f| {
            asked.borrow_mut().push(f);
            f != 2
        });
        assert_eq!(asked.into_inner(), vec![1, 2, 3]);
        assert_eq!(segments, vec![seg(1, 0), seg(1, 5), seg(3, 0), seg(3, 4)]);
        assert_eq!(distinct_files(&segments), 2);
        assert_eq!(distinct_files(&[]), 0);
    }

    #[test]
    fn a_plan_counts_the_runs_its_expanded_keys_visit() {
        // Nodes 0 and 1 are close (0.1), node 2 is far; equal consecutive keys collapse.
        let map = line_map(&[0.0, 0.1, 5.0]);
        let mut index = Index::new(3);
        index.add_file(1, &[0, 0, 1, 2, 0]);
        index.add_file(2, &[1, 2, 2, 1]);
        let plan = Plan::new(&map, query(&[0, 0, 2], 0.2)).unwrap();
        assert_eq!(plan.expanded(), &[vec![0, 1], vec![2]]);
        // Node 0: 2 runs, node 1: 3, node 2: 2.
        assert_eq!(plan.work(&index), 2 + 3 + 2);
        assert_eq!(
            super::run(&index, &plan),
            search(&index, &map, &query(&[0, 0, 2], 0.2))
        );
        assert_eq!(
            Plan::new(&map, query(&[7], 0.0)),
            Err(SearchError::UnknownNode { node: 7, nodes: 3 })
        );
        assert_eq!(
            super::run(&Index::new(2), &plan),
            Err(SearchError::NodeCountMismatch { map: 3, index: 2 })
        );
    }

    #[test]
    fn runs_split_on_node_change() {
        assert!(runs(3, &[]).is_empty());
        assert_eq!(runs(3, &[4]), vec![(4, run(3, 0, 0))]);
        assert_eq!(
            runs(3, &[1, 1, 2, 1, 1, 1]),
            vec![(1, run(3, 0, 1)), (2, run(3, 2, 2)), (1, run(3, 3, 5))]
        );
    }

    #[test]
    fn index_add_replace_remove() {
        let mut index = Index::new(4);
        index.add_file(2, &[0, 0, 1, 1, 0]);
        index.add_file(1, &[0, 3, 3]);
        assert_eq!(index.files(), 2);
        assert_eq!(index.n_runs(), 5);
        assert_eq!(
            index.runs_of(0),
            &[run(1, 0, 0), run(2, 0, 1), run(2, 4, 4)]
        );
        assert!(index.runs_of(99).is_empty());

        index.add_file(2, &[3, 3]);
        assert_eq!(index.files(), 2);
        assert_eq!(index.n_runs(), 3);
        assert_eq!(index.runs_of(0), &[run(1, 0, 0)]);
        assert_eq!(index.runs_of(3), &[run(1, 1, 2), run(2, 0, 1)]);

        assert!(index.remove_file(1));
        assert!(!index.remove_file(1));
        assert!(!index.contains_file(1));
        assert_eq!(index.files(), 1);
        assert_eq!(index.n_runs(), 1);
        assert!(index.runs_of(0).is_empty());

        index.add_file(2, &[]);
        assert_eq!(index, Index::new(4));
    }

    #[test]
    fn from_runs_matches_add_file() {
        let mut index = Index::new(5);
        index.add_file(9, &[4, 4, 0, 1, 0, 0, 4]);
        index.add_file(3, &[0, 2, 2, 2]);
        let mut pairs: Vec<_> = index.iter().collect();
        pairs.reverse();
        pairs.push(pairs[0]);
        assert_eq!(Index::from_runs(5, pairs), index);
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn add_file_rejects_unknown_node() {
        Index::new(2).add_file(0, &[0, 2]);
    }

    /// Paper Figure 7, reconstructed: key-node[1] and key-node[2] entries and the surviving
    /// retrieval list.
    #[test]
    fn paper_figure_7() {
        let map = line_map(&[0.0, 10.0, 20.0]);
        let key1 = [
            run(1, 223, 236),
            run(1, 430, 431),
            run(3, 163, 175),
            run(5, 120, 135),
        ];
        let key2 = [
            run(1, 247, 259),
            run(1, 320, 336),
            run(3, 142, 148),
            run(3, 180, 195),
            run(5, 100, 110),
        ];
        let index = Index::from_runs(
            3,
            key1.iter()
                .map(|&r| (1, r))
                .chain(key2.iter().map(|&r| (2, r))),
        );
        let result = search(&index, &map, &query(&[1, 2], 0.0)).unwrap();
        assert_eq!(result.segments, vec![seg(1, 223, 259), seg(3, 163, 195)]);
        assert_eq!(result.files, 2);
        assert_eq!(result.expanded, vec![vec![1], vec![2]]);

        let single = search(&index, &map, &query(&[1], 0.0)).unwrap();
        assert_eq!(single.segments.len(), 4);
        assert_eq!(single.files, 3);
    }

    #[test]
    fn shortest_segment_per_file_and_end() {
        let map = line_map(&[0.0, 10.0, 20.0]);
        let mut index = Index::new(3);
        // Node 1 at 0..=1 and 3..=3, node 2 at 5..=6: both end at 6, keep 3..=6.
        index.add_file(4, &[1, 1, 0, 1, 0, 2, 2, 0, 2]);
        let result = search(&index, &map, &query(&[1, 2], 0.0)).unwrap();
        assert_eq!(result.segments, vec![seg(4, 3, 6)]);
        assert_eq!(result.files, 1);
    }

    #[test]
    fn consecutive_equal_keys_collapse() {
        let map = line_map(&[0.0, 10.0, 20.0]);
        let mut index = Index::new(3);
        index.add_file(0, &[0, 0, 1, 1, 1, 1, 2]);
        let held = search(&index, &map, &query(&[1, 1], 0.0)).unwrap();
        assert_eq!(held.segments, vec![seg(0, 2, 5)]);
        assert_eq!(held.expanded, vec![vec![1]]);
        let then = search(&index, &map, &query(&[1, 1, 2, 2], 0.0)).unwrap();
        assert_eq!(then.segments, vec![seg(0, 2, 6)]);
        assert_eq!(then.expanded.len(), 2);
        // Not consecutive: the second 1 needs a later run on node 1.
        let back = search(&index, &map, &query(&[1, 2, 1], 0.0)).unwrap();
        assert!(back.segments.is_empty());
        assert_eq!(back.files, 0);
    }

    #[test]
    fn threshold_expands_to_nearby_nodes() {
        let map = Map {
            nx: 2,
            ny: 2,
            dim: 2,
            nodes: vec![0.0, 0.0, 0.5, 0.0, 3.0, 4.0, 10.0, 0.0],
        };
        assert_eq!(expand(&map, 0, 0.0), vec![0]);
        assert_eq!(expand(&map, 0, 1.0), vec![0, 1]);
        assert_eq!(expand(&map, 0, 5.0), vec![0, 1, 2]);
        assert_eq!(expand(&map, 3, 0.0), vec![3]);
        assert_eq!(expand(&map, 3, f32::INFINITY), vec![0, 1, 2, 3]);

        let mut index = Index::new(4);
        index.add_file(0, &[1, 1, 3, 3]);
        index.add_file(1, &[2, 2, 3]);
        assert!(
            search(&index, &map, &query(&[0, 3], 0.0))
                .unwrap()
                .segments
                .is_empty()
        );
        let near = search(&index, &map, &query(&[0, 3], 1.0)).unwrap();
        assert_eq!(near.segments, vec![seg(0, 0, 3)]);
        assert_eq!(near.expanded, vec![vec![0, 1], vec![3]]);
        let wide = search(&index, &map, &query(&[0, 3], 5.0)).unwrap();
        assert_eq!(wide.segments, vec![seg(0, 0, 3), seg(1, 0, 2)]);
        assert_eq!(wide.files, 2);
    }

    #[test]
    fn max_frames_drops_long_segments() {
        let map = line_map(&[0.0, 10.0, 20.0]);
        let mut index = Index::new(3);
        index.add_file(0, &[1, 2, 2]); // 0..=2: 3 frames
        index.add_file(1, &[1, 0, 0, 0, 2]); // 0..=4: 5 frames
        let mut q = query(&[1, 2], 0.0);
        q.max_frames = Some(3);
        let result = search(&index, &map, &q).unwrap();
        assert_eq!(result.segments, vec![seg(0, 0, 2)]);
        assert_eq!(result.files, 1);
        q.max_frames = Some(2);
        assert!(search(&index, &map, &q).unwrap().segments.is_empty());
        q.max_frames = Some(0);
        assert!(search(&index, &map, &q).unwrap().segments.is_empty());
    }

    #[test]
    fn planted_sequence_is_found_at_its_frames() {
        let map = Map {
            nx: 21,
            ny: 21,
            dim: 2,
            nodes: (0..441)
                .flat_map(|i| [(i % 21) as f32, (i / 21) as f32])
                .collect(),
        };
        let mut index = Index::new(441);
        let mut state = 0x9e37_79b9_u32;
        let mut noise = |n: usize| -> Vec<u32> {
            let mut out = Vec::with_capacity(n);
            while out.len() < n {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                let node = state % 441;
                if node != 90 && node != 91 {
                    let len = 1 + (state >> 20) as usize % 12;
                    out.extend(std::iter::repeat_n(node, len));
                }
            }
            out.truncate(n);
            out
        };
        for file in 0..20 {
            let mut bmus = noise(1000);
            if file == 7 {
                bmus[500..=510].fill(90);
                bmus[511..=520].fill(91);
            }
            index.add_file(file, &bmus);
        }
        let result = search(&index, &map, &query(&[90, 91], 0.0)).unwrap();
        assert_eq!(result.segments, vec![seg(7, 500, 520)]);
        assert_eq!(result.files, 1);
    }

    #[test]
    fn errors() {
        let map = line_map(&[0.0, 1.0, 2.0]);
        let index = Index::new(3);
        let err = |q: Query| search(&index, &map, &q).unwrap_err();
        let bad = |keys: &[u32], t: f32| Query::new(keys.to_vec(), t, None).unwrap_err();
        assert_eq!(bad(&[], 0.0), SearchError::NoKeys);
        assert_eq!(
            bad(&[0; MAX_KEYS + 1], 0.0),
            SearchError::TooManyKeys {
                count: MAX_KEYS + 1,
                max: MAX_KEYS
            }
        );
        assert!(search(&index, &map, &query(&[0; MAX_KEYS], 0.0)).is_ok());
        assert!(matches!(bad(&[0], -0.5), SearchError::BadThreshold(t) if t == -0.5));
        assert!(matches!(bad(&[0], f32::NAN), SearchError::BadThreshold(t) if t.is_nan()));
        assert!(matches!(
            bad(&[0], f32::INFINITY),
            SearchError::BadThreshold(_)
        ));
        assert_eq!(check_threshold(1e30), Ok(1e30));
        let unknown = err(query(&[1, 3], 0.0));
        assert_eq!(unknown, SearchError::UnknownNode { node: 3, nodes: 3 });
        let text = unknown.to_string();
        assert!(text.contains('3') && text.contains("3 nodes"), "{text}");
        assert_eq!(
            search(&Index::new(4), &map, &query(&[0], 0.0)).unwrap_err(),
            SearchError::NodeCountMismatch { map: 3, index: 4 }
        );
    }

    /// Steps 1–5 read literally: every run checked against every run, no shared helpers.
    fn brute_force(
        files: &[(FileId, Vec<u32>)],
        map: &Map,
        keys: &[u32],
        threshold: f32,
        max_frames: Option<u32>,
    ) -> (Vec<Segment>, usize) {
        let mut table: Vec<(u32, FileId, u32, u32)> = Vec::new(); // (node, file, start, end)
        for (file, bmus) in files {
            let mut f = 0;
            while f < bmus.len() {
                let mut g = f;
                while g + 1 < bmus.len() && bmus[g + 1] == bmus[f] {
                    g += 1;
                }
                table.push((bmus[f], *file, f as u32, g as u32));
                f = g + 1;
            }
        }
        let mut collapsed: Vec<u32> = Vec::new();
        for &k in keys {
            if collapsed.last() != Some(&k) {
                collapsed.push(k);
            }
        }
        let in_set = |key: u32, node: u32| {
            let a = &map.nodes[key as usize * map.dim..(key as usize + 1) * map.dim];
            let b = &map.nodes[node as usize * map.dim..(node as usize + 1) * map.dim];
            let d: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
            node == key || d.sqrt() <= threshold
        };
        let entries = |key: u32| -> Vec<(FileId, u32, u32)> {
            table
                .iter()
                .filter(|e| in_set(key, e.0))
                .map(|e| (e.1, e.2, e.3))
                .collect()
        };
        let mut list = entries(collapsed[0]);
        for &key in &collapsed[1..] {
            let e_i = entries(key);
            let mut next = Vec::new();
            for &(file, start, end) in &list {
                let mut best: Option<u32> = None;
                for &(f2, _, e2) in &e_i {
                    if f2 == file && e2 > end && best.is_none_or(|b| e2 < b) {
                        best = Some(e2);
                    }
                }
                if let Some(e2) = best {
                    next.push((file, start, e2));
                }
            }
            list = next;
        }
        let mut out: Vec<Segment> = Vec::new();
        for &(file, start, end) in &list {
            let shortest = list
                .iter()
                .all(|&(f2, s2, e2)| !(f2 == file && e2 == end && s2 > start));
            let fits = max_frames.is_none_or(|m| (end - start + 1) as u64 <= m as u64);
            if shortest && fits && !out.contains(&seg(file, start, end)) {
                out.push(seg(file, start, end));
            }
        }
        out.sort();
        let mut names: Vec<FileId> = out.iter().map(|s| s.file).collect();
        names.sort();
        names.dedup();
        (out, names.len())
    }

    type Case = (Map, Vec<(FileId, Vec<u32>)>, Vec<u32>, f32, Option<u32>);

    fn case() -> impl Strategy<Value = Case> {
        (1usize..5, 1usize..5, 1usize..3).prop_flat_map(|(nx, ny, dim)| {
            let n = nx * ny;
            (
                prop::collection::vec(0u8..4, n * dim).prop_map(move |v| Map {
                    nx,
                    ny,
                    dim,
                    nodes: v.into_iter().map(f32::from).collect(),
                }),
                prop::collection::vec((0u32..8, prop::collection::vec(0..n as u32, 0..40)), 0..6),
                prop::collection::vec(0..n as u32, 1..5),
                prop::sample::select(vec![0.0f32, 0.5, 1.0, 1.5, 2.0, 3.0]),
                prop::option::of(1u32..30),
            )
        })
    }

    proptest! {
        #[test]
        fn search_matches_brute_force((map, files, keys, t, max_frames) in case()) {
            let mut index = Index::new(map.len());
            // Junk that must be replaced or removed before searching.
            index.add_file(100, &[0; 7]);
            for (file, _) in &files {
                index.add_file(*file, &[0, 0, 0]);
            }
            let mut kept: BTreeMap<FileId, Vec<u32>> = BTreeMap::new();
            for (file, bmus) in &files {
                index.add_file(*file, bmus);
                kept.insert(*file, bmus.clone());
            }
            prop_assert!(index.remove_file(100));
            let kept: Vec<(FileId, Vec<u32>)> = kept.into_iter().collect();
            prop_assert_eq!(index.files(), kept.iter().filter(|f| !f.1.is_empty()).count());
            prop_assert_eq!(&Index::from_runs(map.len(), index.iter()), &index);

            let q = Query::new(keys.clone(), t, max_frames).unwrap();
            let got = search(&index, &map, &q).unwrap();
            let (segments, n_files) = brute_force(&kept, &map, &keys, t, max_frames);
            prop_assert_eq!(got.segments, segments);
            prop_assert_eq!(got.files, n_files);
        }
    }
}
