//! The exact BMU search that skips blocks: a cheap lower bound on every node's distance
//! first, then the full dot products only for the blocks where some node could still win.
//!
//! The bound: with `P` the projection onto `K` orthonormal directions (the node set's
//! principal ones, where the bound is tightest) and `Q = I − P`, Cauchy–Schwarz gives
//! x·m = Px·Pm + Qx·Qm ≤ Px·Pm + ‖Qx‖‖Qm‖ = x̃·m̃, with x̃ = (Px, ‖Qx‖) and m̃ = (Pm, ‖Qm‖)
//! in `K + 1` dimensions. So ‖m‖² − 2x̃·m̃ is at most every node's score ‖m‖² − 2x·m, and
//! it costs `(K + 1) / dim` of it with the same register tile.
//!
//! Per tile of frames: each block's smallest bound for each frame (one fused kernel over all
//! blocks); each frame's block of the smallest bound searched exactly first, its best score
//! there plus a rounding margin being the frame's threshold; then the exhaustive search's own
//! kernel and [`LaneMin`] over the blocks, in increasing order, where some frame's bound is
//! within its threshold. The winner of the exhaustive search is in one of those blocks, so
//! the answer is the same node, bit for bit, whatever the data; only the time depends on it
//! (on the shared takes 2.8 of the paper map's 14 blocks per tile of 6 frames are searched).
//! Frames where the bound does not help (far from every node) cost the exhaustive search plus
//! the bound, so a call whose first tiles search most blocks goes on without it; frames that
//! are not finite get the exhaustive search.

use super::{Blocked, LANES, LaneMin, TILE, fmadd};

/// Principal directions in the bound (at most 16: [`Bound::lift`] projects on the first 16
/// lanes of a block). Measured on the shared takes' map (57 dimensions,
/// 441 nodes): blocks searched per tile of 6 frames 5.6 (6 directions), 3.9 (8), 3.1 (10),
/// 2.4 (12), 1.8 (16) of 14; 12 makes the fewest multiply-adds, bound included.
const K: usize = 12;
const _: () = assert!(K <= 16);

/// The smallest `dim` that gets a bound: below it the bound's `K + 1` dimensions cost more
/// than a third of the exhaustive search.
const MIN_DIM: usize = 3 * (K + 1);

/// The smallest map (in blocks) that gets a bound.
const MIN_BLOCKS: usize = 4;

/// Rounding margin of the thresholds, relative to ‖m‖²_max + ‖x‖·‖m‖_max: the f32 dot
/// products of a score and of a bound err by at most `dim · 2⁻²⁴` of that each, and the
/// rounded Px by √K·dim·2⁻²⁴ (together 2.8e-5 at 57 dimensions; the norms, shared by the
/// score and the bound, cancel). Four times that, and at least 1e-4.
fn margin(dim: usize) -> f64 {
    (4.0 * (2.0 + (K as f64).sqrt()) * dim as f64 * U).max(1e-4)
}

/// The unit roundoff of f32, 2⁻²⁴.
const U: f64 = f32::EPSILON as f64 / 2.0;

/// How far below ‖x‖² − ‖Px‖² the true ‖Qx‖² can be, relative to ‖x‖², when Px and ‖x‖² are
/// f32 dot products over the dimensions: 2·√K·dim·2⁻²⁴ for Px, dim·2⁻²⁴ for ‖x‖² (together
/// 2.7e-5 at 57 dimensions). ‖Qx‖ is taken as √(‖x‖² − ‖Px‖² + tol·‖x‖²) with twice that, so
/// that it is never below the true one.
fn tol(dim: usize) -> f64 {
    2.0 * (2.0 * (K as f64).sqrt() + 1.0) * dim as f64 * U
}

/// Tiles searched before the call checks whether the bound pays, and the share of blocks
/// above which it does not (the search then goes on without it, as fast as without).
const PROBE_TILES: usize = 16;
const GIVE_UP_SHARE: f64 = 0.7;

/// The lower bound of a map's node scores; see the module doc.
#[derive(Debug, Clone)]
pub(crate) struct Bound {
    /// `K` orthonormal directions as the nodes of a blocked layout (lanes 0..K of a block).
    basis: Blocked,
    /// (Pm, ‖Qm‖) of every node in the blocked layout (`K + 1` dimensions).
    proj: Blocked,
    /// The largest ‖m‖ (the model vectors as centred in the search).
    max_norm: f64,
}

/// Per-call buffers of the pruned search.
pub(crate) struct Scratch {
    /// Each block's smallest bound per frame of the tile.
    lb: Vec<[f32; TILE]>,
    /// The exact dot products of the blocks searched first (the frames' candidates').
    first: Vec<(usize, [[[f32; LANES]; 1]; TILE])>,
    tiles: usize,
    searched: usize,
    on: bool,
}

impl Bound {
    /// The bound of `blocked`'s nodes, or `None` where it would not pay (few dimensions or
    /// blocks) or the nodes are not finite.
    pub(crate) fn new(blocked: &Blocked) -> Option<Bound> {
        let dim = blocked.dim;
        if dim < MIN_DIM || blocked.n_blocks < MIN_BLOCKS {
            return None;
        }
        // The real nodes' vectors, centred as in the search, in f64.
        let nodes: Vec<f64> = blocked
            .to_node_major(&vec![0.0; dim])
            .into_iter()
            .map(f64::from)
            .collect();
        if nodes.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let basis = principal_basis(&nodes, dim);
        let mut proj = vec![0f32; blocked.n_nodes * (K + 1)];
        for (m, out) in nodes.chunks_exact(dim).zip(proj.chunks_exact_mut(K + 1)) {
            let p: Vec<f64> = basis
                .chunks_exact(dim)
                .map(|w| w.iter().zip(m).map(|(a, b)| a * b).sum())
                .collect();
            // ‖Qm‖ from the residual itself (exact to rounding, unlike ‖m‖² − ‖Pm‖²).
            let mut q2 = 0f64;
            for (d, &md) in m.iter().enumerate() {
                let back: f64 = (0..K).map(|j| basis[j * dim + d] * p[j]).sum();
                q2 += (md - back) * (md - back);
            }
            for j in 0..K {
                out[j] = p[j] as f32;
            }
            out[K] = q2.sqrt() as f32;
        }
        // The norms the search ranks by (padding's +∞ left out).
        let max_norm = blocked.norms[..blocked.n_nodes]
            .iter()
            .fold(0f64, |a, &n| a.max(f64::from(n)))
            .sqrt();
        let basis: Vec<f32> = basis.iter().map(|&v| v as f32).collect();
        Some(Bound {
            basis: Blocked::from_node_major(&basis, dim, &vec![0.0; dim]),
            proj: Blocked::from_node_major(&proj, K + 1, &[0.0; K + 1]),
            max_norm,
        })
    }

    /// Fresh buffers for one search call on `blocked`.
    pub(crate) fn scratch(&self, blocked: &Blocked) -> Scratch {
        Scratch {
            lb: vec![[0.0; TILE]; blocked.n_blocks],
            first: Vec::with_capacity(TILE),
            tiles: 0,
            searched: 0,
            on: true,
        }
    }

    /// x̃ = (Px, ‖Qx‖) of the tile's frames, dimension-major for the tile kernel, and each
    /// frame's threshold margin. Px by the tile kernel in f32; ‖Qx‖² = ‖x‖² − ‖Px‖² then errs
    /// by up to a part of ‖x‖² (the dot products' rounding), which is added ([`tol`]) so that
    /// ‖Qx‖ is never under-estimated.
    fn lift(&self, dim: usize, xt: &[f32]) -> ([f32; (K + 1) * TILE], [f64; TILE]) {
        let mut px = [[[0f32; LANES]; 1]; TILE];
        super::kernels::dots_head::<TILE>(self.basis.block(0), dim, &xt[..dim * TILE], &mut px);
        let mut x2 = [0f32; TILE];
        for col in xt[..dim * TILE].chunks_exact(TILE) {
            for f in 0..TILE {
                x2[f] = fmadd(col[f], col[f], x2[f]);
            }
        }
        let (tol, rel) = (tol(dim), margin(dim));
        let mut xp = [0f32; (K + 1) * TILE];
        let mut margin = [0f64; TILE];
        for f in 0..TILE {
            let x2 = x2[f] as f64;
            let p2: f64 = px[f][0][..K].iter().map(|&v| v as f64 * v as f64).sum();
            for j in 0..K {
                xp[j * TILE + f] = px[f][0][j];
            }
            xp[K * TILE + f] = ((x2 - p2).max(0.0) + tol * x2).sqrt() as f32;
            margin[f] = rel * self.max_norm * (self.max_norm + x2.sqrt());
        }
        (xp, margin)
    }

    /// Best node of each of the [`TILE`] centred frames in `xt` (dimension-major), the same
    /// as [`Blocked::argmin_tile`]'s.
    pub(crate) fn argmin_tile(
        &self,
        blocked: &Blocked,
        xt: &[f32],
        s: &mut Scratch,
    ) -> [u32; TILE] {
        if !s.on {
            return blocked.argmin_tile::<TILE>(xt);
        }
        let (xp, margin) = self.lift(blocked.dim, xt);
        // Each block's smallest bound per frame, and the block of the smallest per frame.
        super::kernels::block_mins::<TILE>(&self.proj.data, K + 1, &xp, &blocked.norms, &mut s.lb);
        let mut one = [[[0f32; LANES]; 1]; TILE];
        let mut cand = [(f32::INFINITY, 0usize); TILE];
        for (b, lb) in s.lb.iter().enumerate() {
            for f in 0..TILE {
                if lb[f] < cand[f].0 {
                    cand[f] = (lb[f], b);
                }
            }
        }
        // The candidates' blocks exactly: each frame's best score there, plus the margin, is
        // its threshold.
        s.first.clear();
        let mut thr = [f32::INFINITY; TILE];
        for &(_, b) in &cand {
            if s.first.iter().all(|(c, _)| *c != b) {
                let mut dots = [[[0f32; LANES]; 1]; TILE];
                blocked.dots::<TILE, 1>(b, xt, &mut dots);
                for (g, t) in thr.iter_mut().enumerate() {
                    *t = t.min(min_score(blocked.block_norm(b), &dots[g][0]));
                }
                s.first.push((b, dots));
            }
        }
        for f in 0..TILE {
            let t = thr[f] as f64 + margin[f];
            if !t.is_finite() {
                return blocked.argmin_tile::<TILE>(xt);
            }
            thr[f] = t as f32;
        }
        // Every block, in order, where some frame's bound is within its threshold.
        let mut mins = [LaneMin::NEW; TILE];
        let mut searched = 0;
        for b in 0..blocked.n_blocks {
            let dots = match s.first.iter().find(|(c, _)| *c == b) {
                Some((_, dots)) => dots,
                None if (0..TILE).any(|f| s.lb[b][f] <= thr[f]) => {
                    searched += 1;
                    blocked.dots::<TILE, 1>(b, xt, &mut one);
                    &one
                }
                None => continue,
            };
            for f in 0..TILE {
                mins[f].offer(b, blocked.block_norm(b), &dots[f][0]);
            }
        }
        s.tiles += 1;
        s.searched += searched + s.first.len();
        if s.tiles == PROBE_TILES {
            let share = s.searched as f64 / (s.tiles * blocked.n_blocks) as f64;
            s.on = share <= GIVE_UP_SHARE;
        }
        std::array::from_fn(|f| mins[f].finish())
    }
}

/// The smallest score ‖m‖² − 2·dot of a block: the build's kernel.
#[inline(always)]
fn min_score(norms: &[f32; LANES], dots: &[f32; LANES]) -> f32 {
    super::kernels::min_score(norms, dots)
}

/// `K` orthonormal directions (`K × dim`, one after the other) spanning about the top principal
/// subspace of node-major `nodes`, by subspace iteration on their scatter matrix. Any
/// orthonormal set keeps the bound valid; this one makes it tight. Directions the nodes do not
/// span (fewer than `K` independent ones) are completed from the unit vectors.
fn principal_basis(nodes: &[f64], dim: usize) -> Vec<f64> {
    let mut scatter = vec![0f64; dim * dim];
    for m in nodes.chunks_exact(dim) {
        for a in 0..dim {
            for b in 0..dim {
                scatter[a * dim + b] += m[a] * m[b];
            }
        }
    }
    // Start from the unit vectors of the K widest coordinates.
    let mut order: Vec<usize> = (0..dim).collect();
    order.sort_by(|&a, &b| scatter[b * dim + b].total_cmp(&scatter[a * dim + a]));
    let mut cols: Vec<Vec<f64>> = order[..K].iter().map(|&a| unit(dim, a)).collect();
    for _ in 0..100 {
        let next: Vec<Vec<f64>> = cols
            .iter()
            .map(|v| {
                (0..dim)
                    .map(|a| (0..dim).map(|b| scatter[a * dim + b] * v[b]).sum())
                    .collect()
            })
            .collect();
        cols = orthonormal(next.into_iter().chain((0..dim).map(|a| unit(dim, a))), dim);
    }
    cols.concat()
}

fn unit(dim: usize, a: usize) -> Vec<f64> {
    let mut v = vec![0f64; dim];
    v[a] = 1.0;
    v
}

/// The first `K` vectors of `candidates` that stay independent, made orthonormal (modified
/// Gram–Schmidt, twice per vector).
fn orthonormal(candidates: impl Iterator<Item = Vec<f64>>, dim: usize) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(K);
    for mut v in candidates {
        let before = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        for _ in 0..2 {
            for u in &out {
                let p: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(u).for_each(|(a, b)| *a -= p * b);
            }
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if before > 0.0 && norm > 1e-6 * before {
            v.iter_mut().for_each(|a| *a /= norm);
            out.push(v);
            if out.len() == K {
                break;
            }
        }
    }
    debug_assert_eq!(out.len(), K.min(dim));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bmu::{BmuSearcher, transpose_tile};
    use crate::map::Map;

    /// `n` values in [-1, 1) from the BMU tests' generator.
    fn values(n: usize, seed: u64) -> Vec<f32> {
        crate::bmu::tests::lcg_map(1, n, 1, seed).nodes
    }

    /// A map like a trained one: nodes vary smoothly over the grid in a few directions of a
    /// `dim`-dimensional space, plus a little per-node noise.
    fn smooth_map(nx: usize, ny: usize, dim: usize) -> Map {
        let noise = values(nx * ny * dim, 1);
        let mut nodes = Vec::with_capacity(nx * ny * dim);
        for y in 0..ny {
            for x in 0..nx {
                let (u, v) = (x as f32 / nx as f32, y as f32 / ny as f32);
                for d in 0..dim {
                    let w = d as f32 * 0.37;
                    nodes.push(
                        (3.0 * u + w).sin() * 2.0
                            + (2.0 * v - w).cos() * 1.5
                            + (u * v * 5.0 + w).sin()
                            + 0.05 * noise[nodes.len()],
                    );
                }
            }
        }
        Map { nx, ny, dim, nodes }
    }

    /// Frames near the nodes (a node plus noise), along a path over the grid, as a take's.
    fn frames_near(map: &Map, n: usize, spread: f32) -> Vec<f32> {
        let noise = values(n * map.dim, 2);
        let mut out = Vec::with_capacity(n * map.dim);
        for i in 0..n {
            let node = (i / 3 * 7) % map.len();
            for (d, &m) in map.node(node).iter().enumerate() {
                out.push(m + spread * noise[i * map.dim + d]);
            }
        }
        out
    }

    /// The pruned search against the exhaustive one on the same searcher's layout; returns
    /// the share of blocks the pruned one searched.
    fn check(map: &Map, frames: &[f32]) -> f64 {
        let s = BmuSearcher::new(map);
        let mut want = vec![0u32; frames.len() / map.dim];
        s.blocked.bmus_into(frames, &s.center, &mut want);
        let mut got = vec![0u32; want.len()];
        s.bmus_into(frames, &mut got);
        assert_eq!(got, want);
        assert_eq!(s.bmus(frames), want);
        let Some(bound) = &s.bound else {
            return 1.0;
        };
        // The bound's own statistics over the whole tiles.
        let mut scratch = bound.scratch(&s.blocked);
        let mut xt = vec![0f32; map.dim * TILE];
        for tile in frames.chunks_exact(map.dim * TILE) {
            transpose_tile(tile, &s.center, &mut xt);
            scratch.on = true;
            bound.argmin_tile(&s.blocked, &xt, &mut scratch);
        }
        scratch.searched as f64 / (scratch.tiles * s.blocked.n_blocks) as f64
    }

    #[test]
    fn skips_most_blocks_near_a_smooth_map_and_finds_the_same_nodes() {
        let map = smooth_map(21, 21, 57);
        for spread in [0.0, 0.02, 0.2] {
            let share = check(&map, &frames_near(&map, 3000, spread));
            assert!(
                share < 0.5,
                "spread {spread}: searched {share:.2} of the blocks"
            );
        }
        // Far from every node: the bound helps little, the answers are the same.
        check(&map, &frames_near(&map, 600, 5.0));
        let big = smooth_map(55, 54, 60);
        assert!(check(&big, &frames_near(&big, 1200, 0.05)) < 0.2);
    }

    #[test]
    fn random_maps_and_frames_get_the_same_nodes() {
        for (nx, ny, dim, seed) in [(12, 11, 39, 3), (21, 21, 57, 4), (7, 30, 100, 5)] {
            let map = Map {
                nx,
                ny,
                dim,
                nodes: values(nx * ny * dim, seed),
            };
            let frames: Vec<f32> = values(997 * dim, seed + 9)
                .iter()
                .map(|v| 1.5 * v)
                .collect();
            check(&map, &frames);
            check(&map, &frames_near(&map, 500, 0.01));
        }
    }

    #[test]
    fn ties_and_degenerate_nodes_keep_the_exhaustive_answer() {
        // Nodes in a 2-D plane of a 48-D space: the basis is completed from unit vectors.
        let (nx, ny, dim) = (16, 16, 48);
        let mut nodes = Vec::new();
        for n in 0..nx * ny {
            let (a, b) = ((n % nx) as f32, (n / nx) as f32);
            nodes.extend((0..dim).map(|d| if d % 2 == 0 { a } else { b }));
        }
        let mut map = Map { nx, ny, dim, nodes };
        // Equal nodes in three blocks: the smallest id wins, as exhaustively.
        let target: Vec<f32> = (0..dim).map(|d| 0.5 + d as f32 * 0.01).collect();
        for n in [200usize, 100, 37] {
            map.nodes[n * dim..(n + 1) * dim].copy_from_slice(&target);
        }
        let mut frames = target.repeat(12);
        frames.extend(frames_near(&map, 300, 0.3));
        assert!(BmuSearcher::new(&map).bound.is_some());
        check(&map, &frames);
        assert_eq!(BmuSearcher::new(&map).bmus(&target.repeat(6)), vec![37; 6]);
        // Frames that are not finite: the exhaustive search's answer (node 0 for NaN).
        let mut bad = frames_near(&map, 12, 0.1);
        bad[5] = f32::NAN;
        bad[dim * 7 + 3] = f32::INFINITY;
        bad[dim * 9] = 1e30;
        check(&map, &bad);
    }

    #[test]
    fn the_bound_is_below_every_score() {
        let map = smooth_map(21, 21, 57);
        let s = BmuSearcher::new(&map);
        let bound = s.bound.as_ref().unwrap();
        let frames = frames_near(&map, TILE, 0.5);
        let mut xt = vec![0f32; map.dim * TILE];
        transpose_tile(&frames, &s.center, &mut xt);
        let (xp, _) = bound.lift(map.dim, &xt);
        let (mut exact, mut lbs) = ([[[0f32; LANES]; 1]; TILE], [[[0f32; LANES]; 1]; TILE]);
        let mut below = 0;
        for b in 0..s.blocked.n_blocks {
            s.blocked.dots::<TILE, 1>(b, &xt, &mut exact);
            bound.proj.dots::<TILE, 1>(b, &xp, &mut lbs);
            for f in 0..TILE {
                for k in 0..LANES.min(map.len() - b * LANES) {
                    // x̃·m̃ ≥ x·m, to rounding.
                    let (lb, dot) = (lbs[f][0][k], exact[f][0][k]);
                    assert!(lb >= dot - 1e-4 * (1.0 + dot.abs()), "{lb} < {dot}");
                    below += (lb > dot + 1e-3) as usize;
                }
            }
        }
        // And a real bound, not the same number: most nodes sit outside the 12 directions.
        assert!(below > map.len() * TILE / 2, "{below}");
    }
}
