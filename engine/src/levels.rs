//! Cluster levels: the paper's map-driven clustering ([`crate::cluster`]) is the finest
//! level; coarser levels merge neighbouring clusters until an overview of about a dozen
//! regions remains, so that a map of hundreds of clusters still opens on a picture a person
//! can read and aim at (issue 17).
//!
//! Exactly:
//! 1. Start from the finest clustering. Two clusters are neighbours when a node of one is a
//!    4-neighbour of a node of the other.
//! 2. Repeatedly merge the pair of neighbouring clusters with the smallest Ward cost
//!    `n_a n_b / (n_a + n_b) · ‖μ_a − μ_b‖²` (μ the mean model vector of a cluster's nodes,
//!    n its node count; ties: the smaller pair of current ids). Ward's cost keeps regions of
//!    similar size: a one-node sliver joins its nearest neighbour long before two large,
//!    distinct regions merge. Two 4-connected regions that touch make a 4-connected region,
//!    so every cluster of every level is 4-connected.
//! 3. Levels are kept at the counts [`level_counts`] gives: the overview ([`OVERVIEW`]
//!    clusters, or fewer when the finest level has fewer), then about 2.5× more at each step,
//!    and the finest level last.
//! 4. Labels of a level are renumbered 0..k in raster order of their first node; a
//!    cluster's icon is its node nearest (in grid distance) the centroid of its nodes
//!    among its interior nodes (all four 4-neighbours exist and are in the cluster) when it
//!    has any, else among all its nodes, ties to the smallest id: so it lies inside its
//!    region and away from its edge, where a large icon still reads.

use std::collections::BTreeMap;

use crate::cluster::Clustering;
use crate::map::Map;

/// Clusters of the overview, the coarsest level (or the finest level's count when smaller).
pub const OVERVIEW: usize = 12;

/// Growth of the cluster count from one level to the next finer one.
const STEP: f64 = 2.5;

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

/// The cluster counts kept for a finest level of `finest` clusters, coarsest first: the
/// overview, then ×2.5 per level while that stays below 1/1.6 of `finest`, then `finest`.
pub fn level_counts(finest: usize) -> Vec<usize> {
    if finest <= OVERVIEW {
        return vec![finest];
    }
    let mut counts = vec![OVERVIEW];
    let mut c = OVERVIEW as f64;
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

/// The levels of `map` over its paper's clustering `finest`, overview first, `finest`'s own
/// labels and icons last (see the module doc).
pub fn levels(map: &Map, finest: &Clustering) -> Vec<Level> {
    let k0 = finest.n_clusters();
    let counts = level_counts(k0);
    let finest_level = Level {
        labels: finest.labels.clone(),
        icons: finest.icons.clone(),
    };
    if counts.len() == 1 || map.is_empty() {
        return vec![finest_level];
    }
    let mut out = Vec::with_capacity(counts.len());

    // Per cluster: node count and the sum of its model vectors (f64).
    let dim = map.dim;
    let mut size = vec![0usize; k0];
    let mut sum = vec![0.0f64; k0 * dim];
    for (id, &l) in finest.labels.iter().enumerate() {
        let l = l as usize;
        size[l] += 1;
        for (s, &v) in sum[l * dim..(l + 1) * dim].iter_mut().zip(map.node(id)) {
            *s += v as f64;
        }
    }
    let ward = |size: &[usize], sum: &[f64], a: usize, b: usize| -> f64 {
        let (na, nb) = (size[a] as f64, size[b] as f64);
        let d2: f64 = (0..dim)
            .map(|k| (sum[a * dim + k] / na - sum[b * dim + k] / nb).powi(2))
            .sum();
        na * nb / (na + nb) * d2
    };
    // Neighbouring pairs (a < b) with their cost.
    let mut edges: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for id in 0..map.len() {
        let a = finest.labels[id] as usize;
        for k in map.neighbours4(id) {
            let b = finest.labels[k] as usize;
            if a < b {
                edges
                    .entry((a, b))
                    .or_insert_with(|| ward(&size, &sum, a, b));
            }
        }
    }
    // Union of finest clusters: `owner[l]` is the current cluster of finest cluster l.
    let mut owner: Vec<usize> = (0..k0).collect();
    let mut alive = k0;
    let mut wanted = counts[..counts.len() - 1].to_vec();
    while let Some(&target) = wanted.last() {
        if alive == target {
            out.push(level_of(map, finest, &owner));
            wanted.pop();
            continue;
        }
        // The cheapest pair; the map is connected, so while two clusters remain one exists.
        let Some((&(a, b), _)) = edges
            .iter()
            .min_by(|x, y| x.1.total_cmp(y.1).then(x.0.cmp(y.0)))
        else {
            break;
        };
        // Merge b into a.
        size[a] += size[b];
        for k in 0..dim {
            sum[a * dim + k] += sum[b * dim + k];
        }
        for o in owner.iter_mut().filter(|o| **o == b) {
            *o = a;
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
                edges.insert(key, ward(&size, &sum, key.0, key.1));
            }
        }
    }
    // Reached finest-first: the overview goes first, the finest last.
    out.reverse();
    out.push(finest_level);
    out
}

/// A level from the current owner of every finest cluster: renumbered labels and icons.
fn level_of(map: &Map, finest: &Clustering, owner: &[usize]) -> Level {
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
    let icons = icons(map, &labels, next as usize);
    Level { labels, icons }
}

/// Each cluster's icon (module doc, step 4).
pub fn icons(map: &Map, labels: &[u32], k: usize) -> Vec<u32> {
    let mut sums = vec![(0.0f64, 0.0f64, 0usize); k];
    for (id, &l) in labels.iter().enumerate() {
        let (x, y) = map.coords(id);
        let s = &mut sums[l as usize];
        s.0 += x as f64;
        s.1 += y as f64;
        s.2 += 1;
    }
    // (interior?, squared distance to the centroid, id): the best is interior first.
    let mut best = vec![(true, f64::INFINITY, u32::MAX); k];
    for (id, &l) in labels.iter().enumerate() {
        let (x, y) = map.coords(id);
        let (sx, sy, c) = sums[l as usize];
        let d = (x as f64 - sx / c as f64).powi(2) + (y as f64 - sy / c as f64).powi(2);
        let interior =
            map.neighbours4(id).count() == 4 && map.neighbours4(id).all(|n| labels[n] == l);
        let cand = (!interior, d, id as u32);
        let b = &mut best[l as usize];
        if (cand.0, cand.1) < (b.0, b.1) {
            *b = cand;
        }
    }
    best.into_iter().map(|(_, _, id)| id).collect()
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

    #[test]
    fn counts_step_from_the_overview_to_the_finest() {
        assert_eq!(level_counts(1), vec![1]);
        assert_eq!(level_counts(12), vec![12]);
        assert_eq!(level_counts(13), vec![12, 13]);
        assert_eq!(level_counts(28), vec![12, 28]);
        assert_eq!(level_counts(41), vec![12, 41]);
        assert_eq!(level_counts(48), vec![12, 30, 48]);
        assert_eq!(level_counts(299), vec![12, 30, 75, 299]);
        for k in 1..2000 {
            let c = level_counts(k);
            assert!(c.windows(2).all(|w| w[0] < w[1]), "{k}: {c:?}");
            assert_eq!(*c.last().unwrap(), k);
            assert!(c[0] <= 24);
        }
    }

    #[test]
    fn a_noisy_map_of_many_clusters_gets_an_overview() {
        // Noise makes hundreds of paper clusters; the levels must hold every invariant.
        for (nx, ny, seed) in [(49, 49, 1), (20, 20, 2), (30, 29, 3), (7, 40, 4)] {
            let map = noise_map(nx, ny, 5, seed);
            let finest = cluster(&map);
            let lv = levels(&map, &finest);
            check(&map, &lv, &finest);
            let want = level_counts(finest.n_clusters());
            let got: Vec<usize> = lv.iter().map(Level::n_clusters).collect();
            assert_eq!(got, want, "{nx}x{ny}");
            if finest.n_clusters() > OVERVIEW {
                assert_eq!(lv[0].n_clusters(), OVERVIEW);
            }
        }
    }

    #[test]
    fn ward_merges_slivers_before_distinct_regions() {
        // Four quadrants far apart in model space, each cut into stripes of nearly equal
        // vectors: the overview must not mix quadrants before their stripes merged.
        let (nx, ny, dim) = (24, 24, 6);
        let mut nodes = Vec::new();
        for y in 0..ny {
            for x in 0..nx {
                let q = (x >= 12) as usize + 2 * (y >= 12) as usize;
                let mut v = vec![0.0f32; dim];
                v[q] = 10.0;
                v[4] = 0.05 * (x % 12) as f32;
                v[5] = 0.05 * (y % 12) as f32;
                nodes.extend(v);
            }
        }
        let map = Map { nx, ny, dim, nodes };
        // A finest clustering of 36 4 × 4 blocks (as if the map had ridges every 4 nodes).
        let labels: Vec<u32> = (0..nx * ny)
            .map(|id| ((id / nx / 4) * 6 + (id % nx) / 4) as u32)
            .collect();
        let icons = icons(&map, &labels, 36);
        let finest = Clustering {
            labels,
            borders: vec![false; nx * ny],
            icons,
        };
        let lv = levels(&map, &finest);
        check(&map, &lv, &finest);
        assert_eq!(lv.len(), 2);
        let overview = &lv[0];
        assert_eq!(overview.n_clusters(), 12);
        // No overview cluster spans two quadrants.
        let mut quadrant = vec![usize::MAX; 12];
        for id in 0..nx * ny {
            let (x, y) = map.coords(id);
            let q = (x >= 12) as usize + 2 * (y >= 12) as usize;
            let c = &mut quadrant[overview.labels[id] as usize];
            if *c == usize::MAX {
                *c = q;
            }
            assert_eq!(*c, q, "an overview cluster spans two quadrants");
        }
        // Each quadrant keeps exactly three of the 12 (Ward balances sizes).
        for q in 0..4 {
            assert_eq!(
                quadrant.iter().filter(|&&c| c == q).count(),
                3,
                "{quadrant:?}"
            );
        }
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
        let ic = icons(&map, &labels, 2);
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
    fn small_maps_have_one_level() {
        let map = noise_map(3, 3, 2, 9);
        let finest = cluster(&map);
        let lv = levels(&map, &finest);
        assert_eq!(lv.len(), 1);
        check(&map, &lv, &finest);
        let empty = Map::zeros(0, 0, 2);
        let lv = levels(&empty, &cluster(&empty));
        assert_eq!(lv.len(), 1);
        assert!(lv[0].labels.is_empty());
    }
}
