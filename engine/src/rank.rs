//! Ranking of found segments (issue 13): every segment of a key search gets a score, lower is
//! closer, and answers come best first.
//!
//! The score of a segment found for the collapsed keys k₁..k_m, in units of the map's median
//! neighbour distance d̃ (so that it means the same on every map):
//!
//! - **key fit**: the mean over the keys of the distance between the key's model vector and the
//!   nearest model vector the segment visits for it: the start frame's node for k₁, the end
//!   frame's node for k_m, the nearest node of any frame of the segment for a middle key. 0 at
//!   T = 0 for the first and last key; it grows as T widens the keys;
//! - **detour**: how much longer the segment's path over the map is than the direct path
//!   through the keys: `max(0, P − D) / (D + d̃)`, where P sums the model vector distances of
//!   consecutive frames' nodes from start to end and D sums those of consecutive keys. A
//!   segment that goes from one key posture to the next the way the query's motion does
//!   scores near 0; one that wanders through unrelated postures between them scores high.
//!
//! `score = key fit + DETOUR_WEIGHT × detour`. Ties (a one-key search at T = 0 gives every
//! run the same score) keep the file order.
//!
//! The per-frame nodes of every file, and the running length of the path they trace
//! ([`path_lengths`], computed once per file and map), come from the caller as a [`Track`] (the
//! daemon keeps them in memory, the eval harness has them), so the detour costs two lookups and
//! only a middle key's nearest frame needs a pass over the segment's frames. The unit d̃ is
//! computed once per map too ([`unit`]).

use crate::fit::distance;
use crate::index::{FileId, Found, Segment};
use crate::map::Map;

/// The weight of the detour in the score ([`Scorer`]); chosen with `cargo bench --bench eval`.
pub const DETOUR_WEIGHT: f32 = 1.0;

/// The order of an answer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Order {
    /// Best score first (ties by file, start, end).
    #[default]
    Rank,
    /// By (file, start, end), the paper's unranked set (scores still given).
    File,
}

/// A segment with its score (lower is closer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    pub segment: Segment,
    pub score: f32,
}

/// A file's frames as ranking reads them.
#[derive(Clone, Copy, Debug)]
pub struct Track<'a> {
    /// Node of every frame.
    pub nodes: &'a [u32],
    /// Per frame, the length of the path over the model vectors from frame 0 to it
    /// ([`path_lengths`] of `nodes`).
    pub path: &'a [f32],
}

/// The running length of the path `nodes` trace over `map`'s model vectors: entry i sums the
/// distances of consecutive frames' nodes up to frame i (0 for frame 0).
pub fn path_lengths(map: &Map, nodes: &[u32]) -> Vec<f32> {
    let mut out = Vec::with_capacity(nodes.len());
    let mut total = 0.0f64;
    let mut prev = None;
    for &n in nodes {
        if let Some(p) = prev
            && p != n
        {
            total += distance(map.node(p as usize), map.node(n as usize)) as f64;
        }
        out.push(total as f32);
        prev = Some(n);
    }
    out
}

/// The unit of scores on `map`: its median neighbour distance d̃ (1 on a map without one).
pub fn unit(map: &Map) -> f32 {
    let d = map.median_neighbour_distance();
    if d > 0.0 { d } else { 1.0 }
}

/// Scores segments found for one sequence of keys on one map.
#[derive(Clone, Debug)]
pub struct Scorer {
    /// Per collapsed key, its distance to every node, in units of d̃.
    tables: Vec<Vec<f32>>,
    /// d̃ (never 0).
    unit: f32,
    /// D / d̃: the path through the keys.
    direct: f32,
    detour_weight: f32,
}

impl Scorer {
    /// A scorer for `keys` (consecutive equal keys collapse, as in the search) on `map`, whose
    /// [`unit`] is `unit`.
    ///
    /// # Panics
    /// If a key is not a node of `map` (the search refuses those first).
    pub fn new(map: &Map, unit: f32, keys: &[u32]) -> Scorer {
        Self::with_weight(map, unit, keys, DETOUR_WEIGHT)
    }

    /// [`Scorer::new`] with another detour weight (the eval harness sweeps it).
    pub fn with_weight(map: &Map, unit: f32, keys: &[u32], detour_weight: f32) -> Scorer {
        let mut collapsed: Vec<u32> = Vec::with_capacity(keys.len());
        for &k in keys {
            if collapsed.last() != Some(&k) {
                collapsed.push(k);
            }
        }
        let unit = if unit > 0.0 { unit } else { 1.0 };
        let tables = collapsed
            .iter()
            .map(|&k| {
                let key = map.node(k as usize);
                (0..map.len())
                    .map(|n| distance(key, map.node(n)) / unit)
                    .collect()
            })
            .collect();
        let direct = collapsed
            .windows(2)
            .map(|w| distance(map.node(w[0] as usize), map.node(w[1] as usize)) / unit)
            .sum();
        Scorer {
            tables,
            unit,
            direct,
            detour_weight,
        }
    }

    /// The number of collapsed keys it scores for.
    pub fn keys(&self) -> usize {
        self.tables.len()
    }

    /// The score of frames `start..=end` of a file whose frames are `track`; a segment
    /// outside it (a file that changed under the caller) scores `f32::INFINITY`.
    pub fn score(&self, track: Track, start: u32, end: u32) -> f32 {
        self.score_with(track, start, end, &mut Vec::new())
    }

    /// [`Scorer::score`] with `fit` as scratch for the key fits (no allocation a segment).
    pub fn score_with(&self, track: Track, start: u32, end: u32, fit: &mut Vec<f32>) -> f32 {
        self.parts_into(track, start, end, fit)
            .map_or(f32::INFINITY, |detour| {
                total(fit, detour, self.detour_weight)
            })
    }

    /// The parts of a segment's score: each collapsed key's fit on the model vectors of
    /// the nodes the segment visits, and the detour (both in units of d̃); `None` for a
    /// segment outside the track.
    pub fn parts(&self, track: Track, start: u32, end: u32) -> Option<Parts> {
        let mut fit = Vec::with_capacity(self.tables.len());
        let detour = self.parts_into(track, start, end, &mut fit)?;
        Some(Parts { fit, detour })
    }

    /// [`Scorer::parts`] into `fit` (cleared first); returns the detour.
    fn parts_into(&self, track: Track, start: u32, end: u32, fit: &mut Vec<f32>) -> Option<f32> {
        fit.clear();
        let (s, e) = (start as usize, end as usize);
        let (frames, &from, &to) = (
            track.nodes.get(s..=e)?,
            track.path.get(s)?,
            track.path.get(e)?,
        );
        let m = self.tables.len();
        fit.push(self.tables[0][frames[0] as usize]);
        for table in self.tables.get(1..m.saturating_sub(1)).unwrap_or(&[]) {
            let best = frames
                .iter()
                .map(|&n| table[n as usize])
                .fold(f32::INFINITY, f32::min);
            fit.push(best);
        }
        if m > 1 {
            fit.push(self.tables[m - 1][frames[frames.len() - 1] as usize]);
        }
        Some(self.detour((to - from).max(0.0)))
    }

    /// [`Scorer::score`] of a found segment from its ends alone (no take read): the same
    /// score for one or two collapsed keys, whose fit is measured at the segment's first and
    /// last frame; `None` with a middle key, whose fit needs every frame.
    pub fn score_found(&self, found: &Found) -> Option<f32> {
        let m = self.tables.len();
        if m == 0 || m > 2 {
            return None;
        }
        let (a, b) = (found.first, found.last);
        let fit = [
            *self.tables[0].get(a.node as usize)?,
            *self.tables[m - 1].get(b.node as usize)?,
        ];
        let detour = self.detour((b.path - a.path).max(0.0));
        Some(total(&fit[..m], detour, self.detour_weight))
    }

    /// The detour of a path of length `path` (the model vectors' units).
    fn detour(&self, path: f32) -> f32 {
        let path = path / self.unit;
        (path - self.direct).max(0.0) / (self.direct + 1.0)
    }

    /// The score of its parts: the mean key fit plus the weighted detour.
    pub fn total(&self, parts: &Parts) -> f32 {
        total(&parts.fit, parts.detour, self.detour_weight)
    }

    /// Scores `segments`, looking up each file's track with `track_of` (a file without one
    /// scores `f32::INFINITY`).
    pub fn score_all<'a>(
        &self,
        segments: &[Segment],
        track_of: impl Fn(FileId) -> Option<Track<'a>>,
    ) -> Vec<Scored> {
        let mut out = Vec::with_capacity(segments.len());
        let mut cached: Option<(FileId, Option<Track<'a>>)> = None;
        for &segment in segments {
            let track = match cached {
                Some((f, t)) if f == segment.file => t,
                _ => {
                    let t = track_of(segment.file);
                    cached = Some((segment.file, t));
                    t
                }
            };
            let score = track.map_or(f32::INFINITY, |t| self.score(t, segment.start, segment.end));
            out.push(Scored { segment, score });
        }
        out
    }
}

/// The parts of a segment's score ([`Scorer::parts`]): each key's fit, then the detour, in
/// units of the map's d̃.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Parts {
    pub fit: Vec<f32>,
    pub detour: f32,
}

/// A score from its parts: the mean key fit plus `detour_weight` × the detour.
pub fn total(fit: &[f32], detour: f32, detour_weight: f32) -> f32 {
    if fit.is_empty() {
        return f32::INFINITY;
    }
    fit.iter().sum::<f32>() / fit.len() as f32 + detour_weight * detour
}

/// Puts the best `limit` of `scored` first in `order` and drops the rest: for [`Order::Rank`]
/// by score (ties by file, start, end), for [`Order::File`] the first `limit` by
/// (file, start, end). Selects before sorting, so a small limit over many segments is cheap.
pub fn best(scored: &mut Vec<Scored>, order: Order, limit: usize) {
    let by_file = |a: &Scored, b: &Scored| a.segment.cmp(&b.segment);
    let by_rank = |a: &Scored, b: &Scored| {
        a.score
            .total_cmp(&b.score)
            .then_with(|| a.segment.cmp(&b.segment))
    };
    let cmp: &dyn Fn(&Scored, &Scored) -> std::cmp::Ordering = match order {
        Order::Rank => &by_rank,
        Order::File => &by_file,
    };
    if limit == 0 {
        scored.clear();
        return;
    }
    if limit < scored.len() {
        scored.select_nth_unstable_by(limit - 1, cmp);
        scored.truncate(limit);
    }
    scored.sort_unstable_by(cmp);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nodes on a line at 0, 1, 2, ..: d̃ = 1.
    fn line(n: usize) -> Map {
        Map {
            nx: n,
            ny: 1,
            dim: 1,
            nodes: (0..n).map(|i| i as f32).collect(),
        }
    }

    /// Scores frames `start..=end` of `nodes` on `map` with a fresh track.
    fn score(s: &Scorer, map: &Map, nodes: &[u32], start: u32, end: u32) -> f32 {
        let path = path_lengths(map, nodes);
        s.score(Track { nodes, path: &path }, start, end)
    }

    fn seg(file: FileId, start: u32, end: u32) -> Segment {
        Segment { file, start, end }
    }

    #[test]
    fn direct_path_scores_zero_and_detours_cost() {
        let map = line(6);
        let s = Scorer::new(&map, unit(&map), &[1, 1, 3]);
        // 1 → 2 → 3: the direct path, exact keys.
        assert_eq!(score(&s, &map, &[1, 1, 2, 3], 0, 3), 0.0);
        // 1 → 5 → 3: path 4 + 2 = 6 against D = 2: detour (6 − 2) / 3.
        let wander = score(&s, &map, &[1, 5, 3], 0, 2);
        assert!((wander - 4.0 / 3.0).abs() < 1e-6, "{wander}");
        // Starting one node off the key: fit (1 + 0) / 2, path 3 against 2.
        let off = score(&s, &map, &[0, 1, 2, 3], 0, 3);
        assert!((off - (0.5 + 1.0 / 3.0)).abs() < 1e-6, "{off}");
        // Only the segment's own part of the path counts: 5 → 1 → 2 → 3 from frame 1.
        assert_eq!(score(&s, &map, &[5, 1, 2, 3], 1, 3), 0.0);
        assert!(score(&s, &map, &[1, 3], 0, 5).is_infinite());
        // A track whose path is shorter than its nodes (a changed file) scores infinite too.
        let short = Track {
            nodes: &[1, 2, 3],
            path: &[0.0, 1.0],
        };
        assert!(s.score(short, 0, 2).is_infinite());
        // One key: the run's own node, no path.
        let one = Scorer::new(&map, unit(&map), &[2]);
        assert_eq!(score(&one, &map, &[2, 2, 2], 0, 2), 0.0);
        assert_eq!(score(&one, &map, &[3], 0, 0), 1.0);
    }

    #[test]
    fn middle_keys_take_their_nearest_frame() {
        let map = line(8);
        let s = Scorer::with_weight(&map, unit(&map), &[0, 4, 2], 0.0);
        // Middle key 4: nearest frame node 3 → fit (0 + 1 + 0) / 3.
        let got = score(&s, &map, &[0, 3, 2], 0, 2);
        assert!((got - 1.0 / 3.0).abs() < 1e-6, "{got}");
    }

    #[test]
    fn best_ranks_selects_and_keeps_file_order_on_request() {
        let scored = |v: &[(u32, f32)]| -> Vec<Scored> {
            v.iter()
                .map(|&(f, score)| Scored {
                    segment: seg(f, 0, 1),
                    score,
                })
                .collect()
        };
        let all = scored(&[(0, 2.0), (1, 0.5), (2, 1.0), (3, 0.5), (4, 3.0)]);
        let mut v = all.clone();
        best(&mut v, Order::Rank, 3);
        let files: Vec<u32> = v.iter().map(|s| s.segment.file).collect();
        assert_eq!(files, vec![1, 3, 2]);
        let mut v = all.clone();
        best(&mut v, Order::Rank, 99);
        assert_eq!(v.len(), 5);
        assert_eq!(v[4].segment.file, 4);
        let mut v = all.clone();
        v.reverse();
        best(&mut v, Order::File, 2);
        let files: Vec<u32> = v.iter().map(|s| s.segment.file).collect();
        assert_eq!(files, vec![0, 1]);
        let mut v = all;
        best(&mut v, Order::Rank, 0);
        assert!(v.is_empty());
    }

    #[test]
    fn score_all_looks_files_up_once_per_run_of_segments() {
        let map = line(4);
        let s = Scorer::new(&map, unit(&map), &[0, 2]);
        let a: Vec<u32> = vec![0, 1, 2, 3];
        let path = path_lengths(&map, &a);
        let segments = [seg(0, 0, 2), seg(0, 0, 3), seg(7, 0, 1)];
        let calls = std::cell::Cell::new(0);
        let got = s.score_all(&segments, |f| {
            calls.set(calls.get() + 1);
            (f == 0).then_some(Track {
                nodes: &a,
                path: &path,
            })
        });
        assert_eq!(calls.get(), 2);
        assert_eq!(got[0].score, 0.0);
        // Ends on 3, one off key 2: fit 0.5; path 3 against 2: detour 1 / 3.
        assert!((got[1].score - (0.5 + 1.0 / 3.0)).abs() < 1e-6);
        assert!(got[2].score.is_infinite());
    }

    #[test]
    fn path_lengths_sum_the_steps_and_the_lanes_match_a_plain_distance() {
        // A 2-d map of 3 nodes in 11 dimensions (lanes and a tail).
        let dim = 11;
        let nodes: Vec<f32> = (0..3 * dim).map(|i| ((i * 7) % 5) as f32 * 0.3).collect();
        let map = Map {
            nx: 3,
            ny: 1,
            dim,
            nodes,
        };
        let plain = |a: usize, b: usize| -> f32 {
            map.node(a)
                .iter()
                .zip(map.node(b))
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f32>()
                .sqrt()
        };
        assert!((distance(map.node(0), map.node(2)) - plain(0, 2)).abs() < 1e-5);
        let path = path_lengths(&map, &[0, 0, 2, 1, 1, 0]);
        let want = [
            0.0,
            0.0,
            plain(0, 2),
            plain(0, 2) + plain(2, 1),
            plain(0, 2) + plain(2, 1),
            plain(0, 2) + plain(2, 1) + plain(1, 0),
        ];
        for (got, want) in path.iter().zip(want) {
            assert!((got - want).abs() < 1e-5, "{path:?} against {want}");
        }
        assert!(path_lengths(&map, &[]).is_empty());
    }
}
