//! Cluster levels: the paper's map-driven clustering ([`crate::cluster`]) is the finest
//! level; coarser levels merge neighbouring clusters down to an overview of 8 to 24 regions,
//! so that a map of hundreds of clusters still opens on a picture a person can read and aim
//! at (issue 17).
//!
//! Exactly:
//! 1. Start from the finest clustering. Two clusters are neighbours when a node of one is a
//!    4-neighbour of a node of the other. Two 4-connected regions that touch make a
//!    4-connected region, so every cluster of every level is 4-connected.
//! 2. Repeatedly merge the pair of neighbouring clusters with the smallest cost
//!    `‖μ_a − μ_b‖² · min(1, min(n_a, n_b) / n_small)²` (μ the mean of the posture part,
//!    the first [`POSTURE_DIM`] floats, of a cluster's model vectors: the travel velocity is
//!    left out because an icon cannot show it, and regions told apart only by it look the
//!    same; n its node count, `n_small` = nodes / ([`SMALL`] · clusters left);
//!    ties: the smaller pair of current ids), down to one cluster. Between clusters of a fair
//!    size this is the distance of their mean postures, so regions of near-identical
//!    postures merge first however large they are (Ward's cost, weighted by size, kept
//!    splitting a dominant standing posture into several look-alike regions). A cluster
//!    smaller than `n_small` costs less with the square of its shortfall: a sliver or a
//!    corner of a few nodes joins its nearest neighbour before distinct regions merge, even
//!    when its posture is far off (it shows again one level finer), so the overview has few
//!    slivers whose icons would be tiny.
//! 3. The overview's count comes from the data ([`overview_count`]): the largest jump in
//!    the cost of merging fair-sized clusters (kept monotone by a running maximum; a
//!    small cluster's merge, however far, is no sign of structure) among the counts
//!    [`MIN_OVERVIEW`]..=[`most_overview`] (24, or fewer on a small map: at least
//!    [`NODES_PER_REGION`] nodes per region on average), where merging on would join regions clearly
//!    more different than every merge before, discounted by the square root of how far the
//!    count is from [`PREFERRED`] (a count twice or half a dozen needs a 1.41× larger jump:
//!    maps without one clear jump open on about a dozen regions, not on 24 small ones).
//!    A finest level of at most that many clusters is its own overview.
//! 4. Levels are kept at the counts [`level_counts`] gives: the overview, then about 2.5×
//!    more at each step, and the finest level last.
//! 5. Labels of a level are renumbered 0..k in raster order of their first node; a
//!    cluster's icon is chosen by [`icons`]: among its nodes that frames map to, those with
//!    the most room around them (a square centred on the node that stays inside the
//!    cluster), the one nearest in model space to the cluster's mean posture. So the icon lies inside its region, where a
//!    large icon fits, and shows the region's typical posture. The finest level keeps the
//!    paper's own icons.

use std::collections::BTreeMap;

use crate::cluster::Clustering;
use crate::map::Map;
use crate::pose::POSTURE_DIM;

/// Fewest clusters of an overview (unless the finest level has fewer).
pub const MIN_OVERVIEW: usize = 8;

/// Most clusters of an overview; a finest level of at most this many is its own overview.
pub const MAX_OVERVIEW: usize = 24;

/// An overview keeps at least this many nodes per region on average (so at most
/// `nodes / 30` regions, within 8..=24): a small map's regions stay large enough for
/// large icons.
pub const NODES_PER_REGION: usize = 30;

/// The most regions an overview of a map of `nodes` nodes may have: `nodes /`
/// [`NODES_PER_REGION`], within [`MIN_OVERVIEW`]..=[`MAX_OVERVIEW`].
pub fn most_overview(nodes: usize) -> usize {
    (nodes / NODES_PER_REGION).clamp(MIN_OVERVIEW, MAX_OVERVIEW)
}

/// The overview count a jump in merge cost is measured against (module doc, step 3).
pub const PREFERRED: usize = 12;

/// Growth of the cluster count from one level to the next finer one.
const STEP: f64 = 2.5;

/// A cluster of fewer than 1/SMALL of the mean cluster size merges as by Ward's cost.
const SMALL: f64 = 4.0;

/// One level of clusters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Level {
    /// Cluster of each node (0..clusters), by node id.
    pub labels: Vec<u32>,
    /// The icon node of each cluster, by cluster.
    pub icons: Vec<u32>,
}

impl Level {
    /// Number of clusters.
    pub fn n_clusters(&self) -> usize {
        self.icons.len()
    }

    /// Nodes on the border of their cluster (a 4-neighbour in another cluster).
    pub fn edges(&self, map: &Map) -> Vec<bool> {
        (0..map.len())
            .map(|id| {
                map.neighbours4(id)
                    .any(|k| self.labels[k] != self.labels[id])
            })
            .collect()
    }
}

/// The cluster counts kept for an overview of `overview` clusters over a finest level of
/// `finest`, coarsest first: the overview, then ×2.5 per level while that stays below
/// 1/1.6 of `finest`, then `finest` (just `[finest]` when `overview >= finest`).
pub fn level_counts(overview: usize, finest: usize) -> Vec<usize> {
    if overview >= finest {
        return vec![finest];
    }
    let mut counts = vec![overview];
    let mut c = overview as f64;
    loop {
        c *= STEP;
        if c * 1.6 > finest as f64 {
            break;
        }
        counts.push(c.round() as usize);
    }
    counts.push(finest);
    counts
}

/// The overview's cluster count from the merge costs (module doc, step 3). `costs[i]` is the
/// cost of the merge that takes `finest - i` clusters to `finest - i - 1`. With `H(K)` the
/// largest cost of the merges down to `K - 1` clusters, the overview is the `K` in
/// `MIN_OVERVIEW..=most` with the largest jump `H(K) / H(K + 1)`, divided by
/// `sqrt(max(K, 12) / min(K, 12))` ([`PREFERRED`]; ties: the smaller `K`, fewer and larger
/// regions); `finest` itself when it is at most `most`. `most` is clamped to
/// `MIN_OVERVIEW..=MAX_OVERVIEW` ([`most_overview`] gives it for a map).
pub fn overview_count(costs: &[f64], finest: usize, most: usize) -> usize {
    let most = most.clamp(MIN_OVERVIEW, MAX_OVERVIEW);
    if finest <= most {
        return finest;
    }
    // heights[K] = H(K) for K in 1..finest (merges from finest down to K - 1).
    let mut heights = vec![0.0f64; finest + 1];
    let mut h = 0.0f64;
    for (i, &c) in costs.iter().enumerate().take(finest - 1) {
        h = h.max(if c.is_finite() { c } else { f64::MAX });
        heights[finest - i] = h;
    }
    let eps = 1e-12 * h.max(f64::MIN_POSITIVE);
    let mut best = (MIN_OVERVIEW, f64::NEG_INFINITY);
    for k in MIN_OVERVIEW..=most {
        let off = k.max(PREFERRED) as f64 / k.min(PREFERRED) as f64;
        let jump = (heights[k] + eps) / (heights[k + 1] + eps) / off.sqrt();
        if jump > best.1 {
            best = (k, jump);
        }
    }
    best.0
}

/// The merges of step 2, from the finest clustering down to one cluster (or until no two
/// clusters touch): the pair `(a, b)` of finest-cluster ids (b merged into a; an id stands
/// for the cluster that holds it) and its cost, 0 for the merge of a cluster smaller than
/// `n_small`, in merge order.
fn merges(map: &Map, finest: &Clustering) -> Vec<((usize, usize), f64)> {
    let k0 = finest.n_clusters();
    let dim = map.dim;
    let n_nodes = map.len() as f64;
    // Per cluster: node count and the sum of its model vectors (f64).
    let mut size = vec![0usize; k0];
    let mut sum = vec![0.0f64; k0 * dim];
    for (id, &l) in finest.labels.iter().enumerate() {
        let l = l as usize;
        size[l] += 1;
        for (s, &v) in sum[l * dim..(l + 1) * dim].iter_mut().zip(map.node(id)) {
            *s += v as f64;
        }
    }
    // The posture part of the vectors (not the travel velocity): what an icon shows.
    let shown = dim.min(POSTURE_DIM);
    let d2 = |size: &[usize], sum: &[f64], a: usize, b: usize| -> f64 {
        let (na, nb) = (size[a] as f64, size[b] as f64);
        (0..shown)
            .map(|k| (sum[a * dim + k] / na - sum[b * dim + k] / nb).powi(2))
            .sum()
    };
    // Neighbouring pairs (a < b) with the squared distance of their means.
    let mut edges: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for id in 0..map.len() {
        let a = finest.labels[id] as usize;
        for k in map.neighbours4(id) {
            let b = finest.labels[k] as usize;
            if a < b {
                edges.entry((a, b)).or_insert_with(|| d2(&size, &sum, a, b));
            }
        }
    }
    let mut out = Vec::with_capacity(k0.saturating_sub(1));
    let mut alive = k0;
    while alive > 1 {
        let n_small = n_nodes / (SMALL * alive as f64);
        let cost = |&(a, b): &(usize, usize), d: f64| -> f64 {
            d * (size[a].min(size[b]) as f64 / n_small).min(1.0).powi(2)
        };
        let Some((a, b, c)) = edges
            .iter()
            .map(|(e, &d)| (e.0, e.1, cost(e, d)))
            .min_by(|x, y| x.2.total_cmp(&y.2).then((x.0, x.1).cmp(&(y.0, y.1))))
        else {
            break;
        };
        // A merge of a small cluster says nothing of how distinct the regions are: it
        // counts as 0 for the overview's jump.
        let fair = size[a].min(size[b]) as f64 >= n_small;
        out.push(((a, b), if fair { c } else { 0.0 }));
        // Merge b into a.
        size[a] += size[b];
        for k in 0..dim {
            sum[a * dim + k] += sum[b * dim + k];
        }
        alive -= 1;
        let touching: Vec<(usize, usize)> = edges
            .keys()
            .filter(|&&(p, q)| p == a || q == a || p == b || q == b)
            .copied()
            .collect();
        for e in touching {
            edges.remove(&e);
            let other = if e.0 == a || e.0 == b { e.1 } else { e.0 };
            if other != a && other != b {
                let key = (a.min(other), a.max(other));
                edges.insert(key, d2(&size, &sum, key.0, key.1));
            }
        }
    }
    out
}

/// The cost of every merge of step 2, in merge order (`[i]` takes `finest - i` clusters to
/// `finest - i - 1`), 0 for the merge of a small cluster: what [`overview_count`] chooses
/// from.
pub fn merge_costs(map: &Map, finest: &Clustering) -> Vec<f64> {
    merges(map, finest).into_iter().map(|m| m.1).collect()
}

/// The levels of `map` over its paper's clustering `finest`, overview first, `finest`'s own
/// labels and icons last (see the module doc).
pub fn levels(map: &Map, finest: &Clustering, frames: &[u64]) -> Vec<Level> {
    let k0 = finest.n_clusters();
    let finest_level = Level {
        labels: finest.labels.clone(),
        icons: finest.icons.clone(),
    };
    let most = most_overview(map.len());
    if map.is_empty() || k0 <= most {
        return vec![finest_level];
    }
    let merges = merges(map, finest);
    let costs: Vec<f64> = merges.iter().map(|m| m.1).collect();
    let counts = level_counts(overview_count(&costs, k0, most), k0);
    // Replay the merges, keeping a level at each wanted count (finest-first).
    let mut owner: Vec<usize> = (0..k0).collect();
    let mut out = Vec::with_capacity(counts.len());
    let mut wanted = counts[..counts.len() - 1].iter().rev().peekable();
    for (i, &((a, b), _)) in merges.iter().enumerate() {
        let (oa, ob) = (owner[a], owner[b]);
        for o in owner.iter_mut().filter(|o| **o == ob) {
            *o = oa;
        }
        let alive = k0 - i - 1;
        if wanted.peek() == Some(&&alive) {
            wanted.next();
            out.push(level_of(map, finest, &owner, frames));
        }
        if wanted.peek().is_none() {
            break;
        }
    }
    out.reverse();
    out.push(finest_level);
    out
}

/// A level from the current owner of every finest cluster: renumbered labels and icons.
fn level_of(map: &Map, finest: &Clustering, owner: &[usize], frames: &[u64]) -> Level {
    let mut renum = vec![u32::MAX; owner.len()];
    let mut next = 0u32;
    let labels: Vec<u32> = finest
        .labels
        .iter()
        .map(|&l| {
            let o = owner[l as usize];
            if renum[o] == u32::MAX {
                renum[o] = next;
                next += 1;
            }
            renum[o]
        })
        .collect();
    let icons = icons(map, &labels, next as usize, frames);
    Level { labels, icons }
}

/// Room of every node: the largest `r` such that the `(2r + 1)`-node square centred on the
/// node lies on the map and in the node's cluster (0 on a cluster's or the map's edge).
/// This is the chessboard distance to the nearest node outside the cluster or the map, less
/// one, found by a breadth-first search over 8-neighbours from the nodes of room 0.
pub fn room(map: &Map, labels: &[u32]) -> Vec<u32> {
    let (nx, ny) = (map.nx as isize, map.ny as isize);
    let inside = |id: usize, dx: isize, dy: isize| -> Option<usize> {
        let (x, y) = map.coords(id);
        let (x, y) = (x as isize + dx, y as isize + dy);
        if x < 0 || y < 0 || x >= nx || y >= ny {
            return None;
        }
        let k = (y * nx + x) as usize;
        (labels[k] == labels[id]).then_some(k)
    };
    const AROUND: [(isize, isize); 8] = [
        (-1, -1),
        (0, -1),
        (1, -1),
        (-1, 0),
        (1, 0),
        (-1, 1),
        (0, 1),
        (1, 1),
    ];
    let mut room = vec![u32::MAX; map.len()];
    let mut frontier: Vec<usize> = (0..map.len())
        .filter(|&id| AROUND.iter().any(|&(dx, dy)| inside(id, dx, dy).is_none()))
        .collect();
    for &id in &frontier {
        room[id] = 0;
    }
    let mut r = 0;
    while !frontier.is_empty() {
        r += 1;
        let mut next = Vec::new();
        for &id in &frontier {
            for &(dx, dy) in &AROUND {
                if let Some(k) = inside(id, dx, dy)
                    && room[k] == u32::MAX
                {
                    room[k] = r;
                    next.push(k);
                }
            }
        }
        frontier = next;
    }
    room
}

/// Each cluster's icon (module doc, step 5): among the cluster's nodes that frames map to
/// (all its nodes when none does, or when `frames` is empty), those whose [`room`] is at
/// least 3/4 of the largest room among them; of these, the node nearest in model space to
/// the cluster's mean model vector; ties to the smallest id. `frames` is the number of
/// frames on each node (by node id), or empty when unknown: an icon is a key a user
/// clicks, so it should be a posture the archive holds.
pub fn icons(map: &Map, labels: &[u32], k: usize, frames: &[u64]) -> Vec<u32> {
    let dim = map.dim;
    let room = room(map, labels);
    let held = |id: usize| frames.get(id).is_some_and(|&f| f > 0);
    let mut any_held = vec![false; k];
    for (id, &l) in labels.iter().enumerate() {
        any_held[l as usize] |= held(id);
    }
    let eligible = |id: usize, l: usize| !any_held[l] || held(id);
    let mut best_room = vec![0u32; k];
    let mut size = vec![0usize; k];
    let mut sum = vec![0.0f64; k * dim];
    for (id, &l) in labels.iter().enumerate() {
        let l = l as usize;
        if eligible(id, l) {
            best_room[l] = best_room[l].max(room[id]);
        }
        size[l] += 1;
        for (s, &v) in sum[l * dim..(l + 1) * dim].iter_mut().zip(map.node(id)) {
            *s += v as f64;
        }
    }
    let mut best = vec![(f64::INFINITY, u32::MAX); k];
    for (id, &l) in labels.iter().enumerate() {
        let l = l as usize;
        if !eligible(id, l) || room[id] * 4 < best_room[l] * 3 {
            continue;
        }
        let n = size[l] as f64;
        let d: f64 = map
            .node(id)
            .iter()
            .zip(&sum[l * dim..(l + 1) * dim])
            .map(|(&v, &s)| (v as f64 - s / n).powi(2))
            .sum();
        // NaN vectors sort last.
        let d = if d.is_nan() { f64::INFINITY } else { d };
        if d < best[l].0 || best[l].1 == u32::MAX {
            best[l] = (d, id as u32);
        }
    }
    best.into_iter().map(|(_, id)| id).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::cluster;

    /// Invariants every level must hold: labels 0..k in raster order, icons inside their
    /// clusters, every cluster 4-connected, and each level a coarsening of the next finer.
    pub(crate) fn check(map: &Map, levels: &[Level], finest: &Clustering) {
        assert_eq!(levels.last().unwrap().labels, finest.labels);
        assert_eq!(levels.last().unwrap().icons, finest.icons);
        for (i, level) in levels.iter().enumerate() {
            assert_eq!(level.labels.len(), map.len());
            let k = level.n_clusters() as u32;
            let mut seen = 0;
            for &l in &level.labels {
                assert!(l <= seen, "level {i}: labels not in raster order");
                seen += (l == seen) as u32;
            }
            assert_eq!(seen, k);
            for (c, &icon) in level.icons.iter().enumerate() {
                assert_eq!(
                    level.labels[icon as usize], c as u32,
                    "level {i}: icon outside"
                );
            }
            for c in 0..k {
                assert!(
                    crate::cluster::is_connected(map, &level.labels, c),
                    "level {i}: cluster {c} not connected"
                );
            }
            if i + 1 < levels.len() {
                let finer = &levels[i + 1];
                assert!(finer.n_clusters() > level.n_clusters());
                // Every finer cluster lies in one coarser cluster.
                let mut parent = vec![u32::MAX; finer.n_clusters()];
                for n in 0..map.len() {
                    let p = &mut parent[finer.labels[n] as usize];
                    if *p == u32::MAX {
                        *p = level.labels[n];
                    }
                    assert_eq!(*p, level.labels[n], "level {i} splits a finer cluster");
                }
            }
        }
    }

    fn noise_map(nx: usize, ny: usize, dim: usize, seed: u64) -> Map {
        let mut s = seed;
        let mut nodes = Vec::with_capacity(nx * ny * dim);
        for _ in 0..nx * ny * dim {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            nodes.push((s >> 40) as f32 / (1u64 << 24) as f32);
        }
        Map { nx, ny, dim, nodes }
    }

    /// A clustering given by its labels, with the levels' own icons.
    fn given(map: &Map, labels: Vec<u32>) -> Clustering {
        let k = labels.iter().max().map_or(0, |&l| l as usize + 1);
        let icons = icons(map, &labels, k, &[]);
        Clustering {
            borders: vec![false; labels.len()],
            labels,
            icons,
        }
    }

    #[test]
    fn counts_step_from_the_overview_to_the_finest() {
        assert_eq!(level_counts(12, 12), vec![12]);
        assert_eq!(level_counts(20, 12), vec![12]);
        assert_eq!(level_counts(12, 13), vec![12, 13]);
        assert_eq!(level_counts(12, 41), vec![12, 41]);
        assert_eq!(level_counts(12, 48), vec![12, 30, 48]);
        assert_eq!(level_counts(12, 299), vec![12, 30, 75, 299]);
        assert_eq!(level_counts(16, 290), vec![16, 40, 100, 290]);
        for k in 25..2000 {
            for o in MIN_OVERVIEW..=MAX_OVERVIEW {
                let c = level_counts(o, k);
                assert!(c.windows(2).all(|w| w[0] < w[1]), "{o}, {k}: {c:?}");
                assert_eq!((c[0], *c.last().unwrap()), (o, k));
            }
        }
    }

    #[test]
    fn the_overview_stops_before_the_largest_jump() {
        // 100 clusters; merges cost 1 until 15 clusters are left, the merge from 15 to 14
        // costs 10, then 11, 12, ...: the overview keeps 15.
        let k0 = 100;
        let costs: Vec<f64> = (0..k0 - 1)
            .map(|i| {
                let from = k0 - i;
                if from > 15 {
                    1.0
                } else {
                    10.0 + (15 - from) as f64
                }
            })
            .collect();
        assert_eq!(overview_count(&costs, k0, MAX_OVERVIEW), 15);
        // A jump outside 8..=24 does not count: the largest one inside does.
        let costs: Vec<f64> = (0..k0 - 1)
            .map(|i| match k0 - i {
                from if from > 40 => 1.0,
                from if from > 20 => 100.0,
                from if from > 9 => 130.0,
                _ => 400.0,
            })
            .collect();
        assert_eq!(overview_count(&costs, k0, MAX_OVERVIEW), 9);
        // A cheap merge after a dear one (centroid costs are not monotone) is no jump.
        let mut costs = vec![1.0; k0 - 1];
        costs[k0 - 30] = 50.0; // 30 → 29
        costs[k0 - 12] = 0.5; // 12 → 11
        costs[k0 - 11] = 60.0; // 11 → 10
        assert_eq!(overview_count(&costs, k0, MAX_OVERVIEW), 11);
        // Evenly growing costs (the same jump everywhere): about a dozen.
        let costs: Vec<f64> = (0..k0 - 1).map(|i| 1.05f64.powi(i as i32)).collect();
        assert_eq!(overview_count(&costs, k0, MAX_OVERVIEW), PREFERRED);
        // A jump far from a dozen must be larger to win: 1.3× at 24 loses to 1.2× at 12.
        let costs: Vec<f64> = (0..k0 - 1)
            .map(|i| match k0 - i {
                from if from > 24 => 1.0,
                from if from > 12 => 1.3,
                _ => 1.56,
            })
            .collect();
        assert_eq!(overview_count(&costs, k0, MAX_OVERVIEW), 12);
        // Flat or zero costs still give a count in range; small finest levels are their own.
        assert!((MIN_OVERVIEW..=MAX_OVERVIEW).contains(&overview_count(
            &vec![0.0; 99],
            100,
            MAX_OVERVIEW
        )));
        assert!((MIN_OVERVIEW..=MAX_OVERVIEW).contains(&overview_count(
            &vec![f64::INFINITY; 99],
            100,
            MAX_OVERVIEW
        )));
        assert_eq!(overview_count(&[1.0; 23], 24, MAX_OVERVIEW), 24);
        assert_eq!(overview_count(&[], 3, MAX_OVERVIEW), 3);
        // A smaller `most` bounds the choice: the clear jump at 15 is out of reach.
        let costs: Vec<f64> = (0..k0 - 1)
            .map(|i| if k0 - i > 15 { 1.0 } else { 10.0 })
            .collect();
        assert!(overview_count(&costs, k0, 13) <= 13);
        assert_eq!(overview_count(&[1.0; 12], 13, 13), 13);
        assert_eq!(
            (most_overview(400), most_overview(100), most_overview(3192)),
            (13, 8, 24)
        );
    }

    #[test]
    fn a_noisy_map_of_many_clusters_gets_an_overview() {
        // Noise makes hundreds of paper clusters; the levels must hold every invariant.
        for (nx, ny, seed) in [(49, 49, 1), (20, 20, 2), (30, 29, 3), (7, 40, 4)] {
            let map = noise_map(nx, ny, 5, seed);
            let finest = cluster(&map);
            let lv = levels(&map, &finest, &[]);
            check(&map, &lv, &finest);
            let k0 = finest.n_clusters();
            assert!(k0 > MAX_OVERVIEW, "{nx}x{ny}: only {k0} clusters");
            let got: Vec<usize> = lv.iter().map(Level::n_clusters).collect();
            assert_eq!(got, level_counts(got[0], k0), "{nx}x{ny}");
            let most = most_overview(nx * ny);
            assert!(
                (MIN_OVERVIEW..=most).contains(&got[0]),
                "{nx}x{ny}: {got:?}"
            );
            let costs = merge_costs(&map, &finest);
            assert_eq!(costs.len(), k0 - 1);
            assert_eq!(got[0], overview_count(&costs, k0, most));
        }
    }

    /// A 36 × 24 map of 4 × 4 blocks (54 finest clusters): the 36 blocks of the left 24
    /// columns hold "standing" postures that drift slowly from block to block, each of the
    /// 18 blocks of the right 12 columns a distinct posture of its own, far from every other
    /// (and from the standing ones).
    fn standing_and_distinct() -> (Map, Clustering, impl Fn(usize, usize) -> Option<usize>) {
        let (nx, ny, dim) = (36, 24, 12);
        let block = |x: usize, y: usize| (y / 4) * 9 + x / 4;
        // The distinct blocks: x ≥ 24, 3 × 6 of them, numbered 0..18.
        let distinct = move |x: usize, y: usize| (x >= 24).then(|| (y / 4) * 3 + (x - 24) / 4);
        let mut nodes = Vec::new();
        for y in 0..ny {
            for x in 0..nx {
                let mut v = vec![0.0f32; dim];
                match distinct(x, y) {
                    Some(d) => {
                        v[2 + d % 10] = 5.0;
                        v[2 + (d / 10 + 5) % 10] += 3.0;
                    }
                    None => {
                        v[0] = 0.7 * (x / 4) as f32;
                        v[1] = 0.7 * (y / 4) as f32;
                    }
                }
                nodes.extend(v);
            }
        }
        let map = Map { nx, ny, dim, nodes };
        let labels = (0..nx * ny)
            .map(|id| block(id % nx, id / nx) as u32)
            .collect();
        let finest = given(&map, renumber(labels));
        (map, finest, distinct)
    }

    fn renumber(labels: Vec<u32>) -> Vec<u32> {
        let mut map = std::collections::HashMap::new();
        labels
            .into_iter()
            .map(|l| {
                let next = map.len() as u32;
                *map.entry(l).or_insert(next)
            })
            .collect()
    }

    #[test]
    fn look_alike_regions_merge_however_large() {
        // Ward's cost, weighted by size, left the large standing area in several regions
        // that look the same; now it becomes one region and every distinct posture keeps
        // its own: 1 + 18 = 19 overview regions.
        let (map, finest, distinct) = standing_and_distinct();
        assert_eq!(finest.n_clusters(), 54);
        let lv = levels(&map, &finest, &[]);
        check(&map, &lv, &finest);
        let overview = &lv[0];
        assert_eq!(overview.n_clusters(), 19);
        let standing = overview.labels[0];
        for id in 0..map.len() {
            let (x, y) = map.coords(id);
            let l = overview.labels[id];
            match distinct(x, y) {
                None => assert_eq!(l, standing, "the standing area is split at {x},{y}"),
                Some(_) => assert_ne!(l, standing, "a distinct block merged at {x},{y}"),
            }
        }
        // The distinct blocks are 18 regions, one each.
        let mut of_block = std::collections::HashMap::new();
        for id in 0..map.len() {
            let (x, y) = map.coords(id);
            if let Some(d) = distinct(x, y) {
                assert_eq!(
                    *of_block.entry(d).or_insert(overview.labels[id]),
                    overview.labels[id]
                );
            }
        }
        let regions: std::collections::HashSet<_> = of_block.values().collect();
        assert_eq!(regions.len(), 18);
    }

    #[test]
    fn slivers_join_a_neighbour_before_distinct_regions_merge() {
        // The same map with three one-node clusters of far-off postures cut out of the
        // standing area: however distinct, they must not survive into the overview.
        let (mut map, finest, _) = standing_and_distinct();
        let mut labels = finest.labels.clone();
        for (i, &(x, y)) in [(2usize, 2usize), (13, 9), (6, 21)].iter().enumerate() {
            let id = map.id(x, y);
            labels[id] = 100 + i as u32;
            let v = &mut map.nodes[id * map.dim..(id + 1) * map.dim];
            v.fill(0.0);
            v[(i + 3) % map.dim] = 9.0;
        }
        let finest = given(&map, renumber(labels));
        assert_eq!(finest.n_clusters(), 57);
        let lv = levels(&map, &finest, &[]);
        check(&map, &lv, &finest);
        let overview = &lv[0];
        for c in 0..overview.n_clusters() as u32 {
            let n = overview.labels.iter().filter(|&&l| l == c).count();
            assert!(n >= 16, "overview region {c} has only {n} nodes");
        }
    }

    #[test]
    fn room_is_the_square_that_fits() {
        // A 7 × 7 map: one 5 × 5 region in the top-left corner, the rest another.
        let (nx, ny) = (7, 7);
        let labels: Vec<u32> = (0..nx * ny)
            .map(|id| u32::from(!(id % nx < 5 && id / nx < 5)))
            .collect();
        let map = Map::zeros(nx, ny, 1);
        let r = room(&map, &labels);
        let at = |x: usize, y: usize| r[map.id(x, y)];
        // The map's edge and the region's edge have no room.
        assert_eq!(
            (at(0, 0), at(4, 2), at(2, 4), at(6, 6), at(5, 0)),
            (0, 0, 0, 0, 0)
        );
        // One in from both edges: a 3 × 3 square fits; the centre of the 5 × 5 has 1 too
        // (a 5 × 5 square would touch the map edge, which is room 0 itself).
        assert_eq!((at(1, 1), at(2, 2), at(3, 3), at(1, 3)), (1, 2, 1, 1));
        assert_eq!(at(6, 3), 0);
        let ic = icons(&map, &labels, 2, &[]);
        assert_eq!(ic[0] as usize, map.id(2, 2), "the icon has the most room");
    }

    #[test]
    fn icons_sit_inside_away_from_the_edge() {
        // An L-shaped region: its centroid lies outside the L; the icon must be an interior
        // node of the L.
        let (nx, ny) = (9, 9);
        let labels: Vec<u32> = (0..nx * ny)
            .map(|id| {
                let (x, y) = (id % nx, id / nx);
                if x < 3 || y >= 6 { 0 } else { 1 }
            })
            .collect();
        let map = Map::zeros(nx, ny, 1);
        let ic = icons(&map, &labels, 2, &[]);
        for (c, &icon) in ic.iter().enumerate() {
            let id = icon as usize;
            assert_eq!(labels[id], c as u32);
            assert!(
                map.neighbours4(id).count() == 4,
                "icon {id} on the map edge"
            );
            assert!(
                map.neighbours4(id).all(|n| labels[n] == c as u32),
                "icon {id} on a border"
            );
        }
    }

    #[test]
    fn icons_show_the_typical_posture_among_the_roomy_nodes() {
        // A 9 × 9 map of one region: the roomy nodes (room ≥ 3, the 3 × 3 centre less the
        // ring: room 4 at the centre, 3 around it) hold one odd posture at the centre; the
        // icon is the roomy node nearest the region's mean, not the odd centre.
        let (nx, ny) = (9, 9);
        let mut map = Map::zeros(nx, ny, 2);
        let centre = map.id(4, 4);
        map.nodes[centre * 2] = 50.0;
        let labels = vec![0u32; nx * ny];
        let r = room(&map, &labels);
        assert_eq!(r[centre], 4);
        let ic = icons(&map, &labels, 1, &[]);
        assert_ne!(ic[0] as usize, centre);
        assert_eq!(r[ic[0] as usize], 3);
    }

    #[test]
    fn icons_are_postures_the_archive_holds() {
        // The same 9 × 9 region: with frames only on two edge nodes, the icon is one of
        // them (a key no frame maps to would find nothing), the roomier one first.
        let (nx, ny) = (9, 9);
        let map = Map::zeros(nx, ny, 2);
        let labels = vec![0u32; nx * ny];
        let mut frames = vec![0u64; nx * ny];
        frames[map.id(0, 4)] = 50;
        frames[map.id(1, 4)] = 3;
        assert_eq!(icons(&map, &labels, 1, &frames), vec![map.id(1, 4) as u32]);
        // No frames anywhere: as without counts.
        let none = vec![0u64; nx * ny];
        assert_eq!(icons(&map, &labels, 1, &none), icons(&map, &labels, 1, &[]));
    }

    #[test]
    fn small_maps_have_one_level() {
        let map = noise_map(3, 3, 2, 9);
        let finest = cluster(&map);
        let lv = levels(&map, &finest, &[]);
        assert_eq!(lv.len(), 1);
        check(&map, &lv, &finest);
        let empty = Map::zeros(0, 0, 2);
        let lv = levels(&empty, &cluster(&empty), &[]);
        assert_eq!(lv.len(), 1);
        assert!(lv[0].labels.is_empty());
    }
}
