//! Best-matching units (the paper's equation 1): for a posture vector x, the node whose model
//! vector is nearest in Euclidean distance.
//!
//! This is the hot path of indexing (every frame of every take), so [`BmuSearcher`] keeps the
//! model vectors in a layout made for the vector units: nodes in blocks of [`LANES`], each
//! block stored dimension-major, so that one pass over the dimensions scores a whole block
//! of nodes for a few frames at once in registers. Squared distances are ranked through
//! ‖m‖² − 2x·m (‖x‖² is the same for every node of a frame), after subtracting the mean of
//! the model vectors from both sides, which keeps the cancellation in that formula small.
//!
//! Ties: of nodes with equal scores the smallest node id wins, everywhere in this module.
//! Every score is computed by the same sequence of floating-point operations whatever the
//! number of frames in a tile or of threads, so results are bit-for-bit reproducible.

use rayon::prelude::*;

use crate::map::Map;

/// Nodes per block of the blocked layout (a multiple of every vector width in use).
pub(crate) const LANES: usize = 32;

/// Frames scored together by [`BmuSearcher::bmus`]. AVX-512: a register tile of
/// `TILE × LANES` = 16 zmm accumulators. Elsewhere 6 frames × half a block at a time = 12 ymm
/// accumulators (measured on a Zen 3 with AVX2: 6 beat 3, 4 and 12 frames by 25–55 %).
#[cfg(target_feature = "avx512f")]
pub(crate) const TILE: usize = 8;
#[cfg(not(target_feature = "avx512f"))]
pub(crate) const TILE: usize = 6;

/// Blocks scored together for a single frame (8 independent accumulator chains). The
/// portable version stays at 2: with more, LLVM vectorises across blocks with gathers.
#[cfg(target_feature = "avx512f")]
const SINGLE_BLOCKS: usize = 4;
#[cfg(not(target_feature = "avx512f"))]
const SINGLE_BLOCKS: usize = 2;

/// Frames per rayon task in the parallel searches.
const CHUNK: usize = 512;

/// `a * b + c`, fused when the target has FMA, so that it stays fast without it.
#[inline(always)]
pub(crate) fn fmadd(a: f32, b: f32, c: f32) -> f32 {
    #[cfg(target_feature = "fma")]
    {
        a.mul_add(b, c)
    }
    #[cfg(not(target_feature = "fma"))]
    {
        a * b + c
    }
}

/// Model vectors in blocks of [`LANES`] nodes: component `d` of node `b * LANES + k` is at
/// `data[(b * dim + d) * LANES + k]`. Padding nodes (ids ≥ `n_nodes`) are zero vectors with
/// an infinite norm, so they never win.
#[derive(Debug, Clone)]
pub(crate) struct Blocked {
    pub(crate) dim: usize,
    pub(crate) n_nodes: usize,
    pub(crate) n_blocks: usize,
    pub(crate) data: Aligned,
    /// ‖m‖² per padded node (+∞ for padding): [`block_norms`] of `data` as of the last
    /// [`refresh_norms`](Self::refresh_norms) of each block.
    pub(crate) norms: Vec<f32>,
}

/// A cache line of floats.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Line([f32; 16]);

/// Floats in a buffer aligned to cache lines, so that no vector access to a block's columns
/// (`LANES` floats each) straddles two lines: with the allocator's 16-byte alignment half of
/// them did, and the online trainer's time moved by 30 % from one allocation to the next.
#[derive(Clone, Debug)]
pub(crate) struct Aligned {
    lines: Vec<Line>,
    len: usize,
}

impl Aligned {
    /// `len` zeros.
    pub(crate) fn zeroed(len: usize) -> Aligned {
        Aligned {
            lines: vec![Line([0.0; 16]); len.div_ceil(16)],
            len,
        }
    }
}

impl std::ops::Deref for Aligned {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        // SAFETY: `Line` is `repr(C)` over 16 f32 with no padding (size 64 = align), so the
        // lines are `16 * lines.len() >= len` contiguous, initialised f32.
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast::<f32>(), self.len) }
    }
}

impl std::ops::DerefMut for Aligned {
    fn deref_mut(&mut self) -> &mut [f32] {
        // SAFETY: as in `deref`, and `&mut self` makes the borrow unique.
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<f32>(), self.len) }
    }
}

/// Running minimum of (score, node id) for one frame, lane by lane: for each of a block's
/// [`LANES`] positions, the smallest score offered so far and the first block that had it
/// (block 0 while the score is still +∞). Branch-free, so its cost does not depend on the
/// data; keeping the best block instead branched on every block (as fast on the shared
/// takes, slower on frames far from every node, where the best block changes often).
#[derive(Clone, Copy)]
struct LaneMin {
    scores: [f32; LANES],
    blocks: [u32; LANES],
}

impl LaneMin {
    const NEW: LaneMin = LaneMin {
        scores: [f32::INFINITY; LANES],
        blocks: [0; LANES],
    };

    /// Offers the scores ‖m‖² − 2x·m of block `b`. Blocks must come in increasing order:
    /// only a strictly smaller score replaces a lane's, so ties keep the first block, and
    /// NaN never compares below.
    #[inline(always)]
    fn offer(&mut self, b: usize, norms: &[f32; LANES], dots: &[f32; LANES]) {
        kernels::offer(&mut self.scores, &mut self.blocks, b as u32, norms, dots);
    }

    /// The lexicographic minimum of (score, id): of the lanes holding the smallest score,
    /// the smallest node id; node 0 when no score was comparable (e.g. a frame with NaN).
    #[inline(always)]
    fn finish(&self) -> u32 {
        let best = block_min(&self.scores);
        if best == f32::INFINITY {
            return 0;
        }
        // A finite score was offered, so its lane's block is the one that had it.
        let mut id = u32::MAX;
        for k in 0..LANES {
            if self.scores[k] == best {
                id = id.min(self.blocks[k] * LANES as u32 + k as u32);
            }
        }
        id
    }
}

impl Blocked {
    /// Lays out `n_nodes` node-major vectors of `dim` floats, each minus `center`.
    pub(crate) fn from_node_major(nodes: &[f32], dim: usize, center: &[f32]) -> Blocked {
        assert!(dim > 0, "BMU search needs dim > 0");
        assert_eq!(nodes.len() % dim, 0, "node buffer is not a multiple of dim");
        assert_eq!(center.len(), dim);
        let n_nodes = nodes.len() / dim;
        let n_blocks = n_nodes.div_ceil(LANES);
        let mut data = Aligned::zeroed(n_blocks * dim * LANES);
        for (n, v) in nodes.chunks_exact(dim).enumerate() {
            let (b, k) = (n / LANES, n % LANES);
            for d in 0..dim {
                data[(b * dim + d) * LANES + k] = v[d] - center[d];
            }
        }
        let mut blocked = Blocked {
            dim,
            n_nodes,
            n_blocks,
            data,
            norms: vec![f32::INFINITY; n_blocks * LANES],
        };
        for b in 0..n_blocks {
            blocked.refresh_norms(b);
        }
        blocked
    }

    /// Recomputes the norms of block `b` from `data` (padding keeps +∞).
    pub(crate) fn refresh_norms(&mut self, b: usize) {
        let acc = block_norms(self.block(b));
        let real = (self.n_nodes - b * LANES).min(LANES);
        let dst: &mut [f32; LANES] = (&mut self.norms[b * LANES..(b + 1) * LANES])
            .try_into()
            .unwrap();
        if real == LANES {
            // A fixed-size copy: a variable-length one is a libc call (measured: 13 % of the
            // online trainer when it refreshed norms this way per sample).
            *dst = acc;
        } else {
            dst[..real].copy_from_slice(&acc[..real]);
        }
    }

    /// The vectors of block `b` (`dim × LANES` floats, dimension-major).
    #[inline(always)]
    pub(crate) fn block(&self, b: usize) -> &[f32] {
        let stride = self.dim * LANES;
        &self.data[b * stride..(b + 1) * stride]
    }

    /// [`block`](Self::block), to write.
    #[inline(always)]
    pub(crate) fn block_mut(&mut self, b: usize) -> &mut [f32] {
        let stride = self.dim * LANES;
        &mut self.data[b * stride..(b + 1) * stride]
    }

    /// The model vectors back in node-major order, each plus `center`.
    pub(crate) fn to_node_major(&self, center: &[f32]) -> Vec<f32> {
        let dim = self.dim;
        let mut nodes = vec![0f32; self.n_nodes * dim];
        for (n, v) in nodes.chunks_exact_mut(dim).enumerate() {
            let (b, k) = (n / LANES, n % LANES);
            for d in 0..dim {
                v[d] = self.data[(b * dim + d) * LANES + k] + center[d];
            }
        }
        nodes
    }

    /// Dot products x·m of the `NB` blocks from `b0` with `F` frames given dimension-major
    /// in `xt` (`xt[d * F + f]`). Each is one fused multiply-add chain over d in increasing
    /// order, whatever `F` and `NB` are, so every path gives bit-identical scores.
    #[inline(always)]
    pub(crate) fn dots<const F: usize, const NB: usize>(
        &self,
        b0: usize,
        xt: &[f32],
        out: &mut [[[f32; LANES]; NB]; F],
    ) {
        let stride = self.dim * LANES;
        let blk = &self.data[b0 * stride..(b0 + NB) * stride];
        let xt = &xt[..self.dim * F];
        kernels::dots::<F, NB>(blk, self.dim, xt, out);
    }

    /// The norms of block `b`.
    #[inline(always)]
    pub(crate) fn block_norm(&self, b: usize) -> &[f32; LANES] {
        self.norms[b * LANES..(b + 1) * LANES].try_into().unwrap()
    }

    /// Best node of each of `F` frames (`xt` dimension-major, centered).
    #[inline(always)]
    fn argmin_tile<const F: usize>(&self, xt: &[f32]) -> [u32; F] {
        let mut mins = [LaneMin::NEW; F];
        let mut b = 0;
        // Scratch tiles, zeroed once per call rather than once per block.
        let mut one = [[[0f32; LANES]; 1]; F];
        // With one frame, score several blocks at once so that enough independent FMA
        // chains are in flight; a tile of frames already gives enough.
        if F == 1 {
            let mut four = [[[0f32; LANES]; 4]; F];
            while SINGLE_BLOCKS == 4 && b + 4 <= self.n_blocks {
                self.offer_blocks::<F, 4>(b, xt, &mut four, &mut mins);
                b += 4;
            }
            let mut two = [[[0f32; LANES]; 2]; F];
            while b + 2 <= self.n_blocks {
                self.offer_blocks::<F, 2>(b, xt, &mut two, &mut mins);
                b += 2;
            }
        }
        while b < self.n_blocks {
            self.offer_blocks::<F, 1>(b, xt, &mut one, &mut mins);
            b += 1;
        }
        std::array::from_fn(|f| mins[f].finish())
    }

    #[inline(always)]
    fn offer_blocks<const F: usize, const NB: usize>(
        &self,
        b0: usize,
        xt: &[f32],
        dots: &mut [[[f32; LANES]; NB]; F],
        mins: &mut [LaneMin; F],
    ) {
        self.dots::<F, NB>(b0, xt, dots);
        for f in 0..F {
            for (j, dj) in dots[f].iter().enumerate() {
                mins[f].offer(b0 + j, self.block_norm(b0 + j), dj);
            }
        }
    }

    /// Best node of one centered frame.
    #[inline]
    pub(crate) fn argmin1(&self, x: &[f32]) -> u32 {
        self.argmin_tile::<1>(x)[0]
    }

    /// Best nodes of row-major `frames`, each minus `center`, written to `out`, in tiles of
    /// [`TILE`] frames.
    pub(crate) fn bmus_into(&self, frames: &[f32], center: &[f32], out: &mut [u32]) {
        self.search_into(frames, center, None, out);
    }

    /// [`bmus_into`](Self::bmus_into), skipping blocks by `bound` (built for these nodes)
    /// where it has one: the same nodes either way.
    fn search_into(&self, frames: &[f32], center: &[f32], bound: Option<&Bound>, out: &mut [u32]) {
        let dim = self.dim;
        let mut scratch = bound.map(|b| b.scratch(self));
        assert_eq!(
            frames.len(),
            out.len() * dim,
            "frames / output length mismatch"
        );
        let mut xt = vec![0f32; dim * TILE];
        let mut tiles = frames.chunks_exact(dim * TILE);
        let mut outs = out.chunks_exact_mut(TILE);
        for (fr, o) in (&mut tiles).zip(&mut outs) {
            transpose_tile(fr, center, &mut xt);
            let best = match (bound, &mut scratch) {
                (Some(bound), Some(s)) => bound.argmin_tile(self, &xt, s),
                _ => self.argmin_tile::<TILE>(&xt),
            };
            o.copy_from_slice(&best);
        }
        let xc = &mut xt[..dim];
        for (x, o) in tiles
            .remainder()
            .chunks_exact(dim)
            .zip(outs.into_remainder())
        {
            for d in 0..dim {
                xc[d] = x[d] - center[d];
            }
            *o = self.argmin1(xc);
        }
    }

    /// Scores of every node for one centered frame (`out.len() == n_nodes`).
    fn all_scores(&self, x: &[f32], out: &mut [f32]) {
        for b in 0..self.n_blocks {
            let mut dots = [[[0f32; LANES]; 1]; 1];
            self.dots::<1, 1>(b, x, &mut dots);
            let norms = self.block_norm(b);
            let real = (self.n_nodes - b * LANES).min(LANES);
            for k in 0..real {
                out[b * LANES + k] = norms[k] - 2.0 * dots[0][0][k];
            }
        }
    }
}

#[cfg(not(all(
    target_arch = "x86_64",
    any(
        target_feature = "avx512f",
        all(target_feature = "avx2", target_feature = "fma")
    )
)))]
pub(crate) use portable as kernels;
#[cfg(all(
    target_arch = "x86_64",
    not(target_feature = "avx512f"),
    target_feature = "avx2",
    target_feature = "fma"
))]
pub(crate) use simd::avx2 as kernels;
/// The kernels over blocks of this build, chosen once by the target's features: `dots`
/// (the register tile of [`Blocked::dots`]) and `apply` (the online trainer's deferred
/// updates). Every version does the same floating-point operations in the same order as
/// [`portable`]'s.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
pub(crate) use simd::avx512 as kernels;

/// The reference kernels, in plain Rust (the SIMD ones are tested against them bit for bit).
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
pub(crate) mod portable;

/// Explicit SIMD kernels (LLVM's auto-vectoriser does not reliably keep these register
/// tiles in registers).
#[cfg(target_arch = "x86_64")]
pub(crate) mod simd;

/// The exact search that skips blocks by a lower bound.
mod prune;
use prune::Bound;

/// [`TILE`] row-major frames `fr`, each minus `center`, dimension-major into `xt`
/// (`xt[d * TILE + f]`): one contiguous TILE-wide store per dimension. The rows are taken as
/// slices of `dim` floats, so that the loop needs no bounds checks.
#[inline(always)]
fn transpose_tile(fr: &[f32], center: &[f32], xt: &mut [f32]) {
    let dim = center.len();
    let rows: [&[f32]; TILE] = std::array::from_fn(|f| &fr[f * dim..][..dim]);
    for (d, (col, &c)) in xt.chunks_exact_mut(TILE).zip(center).enumerate() {
        for (v, row) in col.iter_mut().zip(&rows) {
            *v = row[d] - c;
        }
    }
}

/// The best node of a frame from the norms and the frame's dot products x·m of every padded
/// node (as many of each, whole blocks): the smallest score ‖m‖² − 2x·m, then the first node
/// with it, by the same [`LaneMin`] as [`Blocked::argmin1`]; node 0 when no score is
/// comparable.
pub(crate) fn best_of(norms: &[f32], dots: &[f32]) -> u32 {
    let mut min = LaneMin::NEW;
    let (norms, dots) = (norms.as_chunks::<LANES>().0, dots.as_chunks::<LANES>().0);
    for (b, (n, d)) in norms.iter().zip(dots).enumerate() {
        min.offer(b, n, d);
    }
    min.finish()
}

/// The smallest of a [`LaneMin`]'s scores (never NaN), by halving (vector min instructions;
/// `f32::min` in a fold is a scalar chain).
#[inline]
fn block_min(s: &[f32; LANES]) -> f32 {
    let mut v = *s;
    let mut n = LANES / 2;
    while n > 0 {
        for k in 0..n {
            v[k] = if v[k + n] < v[k] { v[k + n] } else { v[k] };
        }
        n /= 2;
    }
    v[0]
}

/// ‖m‖² of each node of one block (`block.len() == dim * LANES`), summed over d in order.
#[inline]
pub(crate) fn block_norms(block: &[f32]) -> [f32; LANES] {
    let mut acc = [0f32; LANES];
    for col in block.chunks_exact(LANES) {
        for k in 0..LANES {
            acc[k] = fmadd(col[k], col[k], acc[k]);
        }
    }
    acc
}

/// Finds best-matching units on one map. Build it once per map generation and share it
/// (it is `Sync`); every search is read-only.
#[derive(Debug, Clone)]
pub struct BmuSearcher {
    nx: usize,
    ny: usize,
    /// Mean model vector, subtracted from nodes (at build time) and frames (per search).
    center: Vec<f32>,
    /// The map's own vectors, node-major, for exact distances.
    nodes: Vec<f32>,
    blocked: Blocked,
    /// The lower bound that lets [`bmus`](Self::bmus) skip blocks, where it pays.
    bound: Option<Bound>,
}

impl BmuSearcher {
    /// Precomputes the search layout of `map`.
    ///
    /// # Panics
    /// If the map has no nodes, `dim == 0`, or `nodes.len() != nx * ny * dim`.
    pub fn new(map: &Map) -> BmuSearcher {
        assert!(!map.is_empty(), "BMU search on a map without nodes");
        assert!(map.dim > 0, "BMU search needs dim > 0");
        assert_eq!(map.nodes.len(), map.len() * map.dim, "map buffer size");
        let dim = map.dim;
        let mut mean = vec![0f64; dim];
        for v in map.nodes.chunks_exact(dim) {
            for (m, &x) in mean.iter_mut().zip(v) {
                *m += x as f64;
            }
        }
        let center: Vec<f32> = mean.iter().map(|m| (m / map.len() as f64) as f32).collect();
        let blocked = Blocked::from_node_major(&map.nodes, dim, &center);
        BmuSearcher {
            nx: map.nx,
            ny: map.ny,
            bound: Bound::new(&blocked),
            blocked,
            center,
            nodes: map.nodes.clone(),
        }
    }

    /// Length of the vectors searched for.
    pub fn dim(&self) -> usize {
        self.blocked.dim
    }

    /// Grid size `(nx, ny)` of the map.
    pub fn grid(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.blocked.n_nodes
    }

    /// Always false: a searcher has at least one node.
    pub fn is_empty(&self) -> bool {
        self.blocked.n_nodes == 0
    }

    fn centered(&self, x: &[f32], out: &mut [f32]) {
        assert_eq!(
            x.len(),
            self.dim(),
            "frame length differs from the map's dim"
        );
        for ((o, &v), &c) in out.iter_mut().zip(x).zip(&self.center) {
            *o = v - c;
        }
    }

    /// The best-matching node of `x` (smallest id among ties).
    ///
    /// # Panics
    /// If `x.len() != self.dim()`.
    pub fn bmu(&self, x: &[f32]) -> u32 {
        let mut xc = vec![0f32; self.dim()];
        self.centered(x, &mut xc);
        self.blocked.argmin1(&xc)
    }

    /// The best and the second-best node of `x`, ordered by (distance, id). On a map of
    /// one node both are node 0.
    ///
    /// # Panics
    /// If `x.len() != self.dim()`.
    pub fn two_best(&self, x: &[f32]) -> (u32, u32) {
        let mut xc = vec![0f32; self.dim()];
        self.centered(x, &mut xc);
        let mut scores = vec![0f32; self.len()];
        self.blocked.all_scores(&xc, &mut scores);
        let key = |i: usize| (scores[i], i);
        let less = |a: (f32, usize), b: (f32, usize)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
        // NaN scores never win; start from the first two ids so the answer is always valid.
        let (mut b1, mut b2) = if self.len() < 2 {
            (0, 0)
        } else if less(key(1), key(0)) {
            (1, 0)
        } else {
            (0, 1)
        };
        for i in 2..self.len() {
            if less(key(i), key(b1)) {
                b2 = b1;
                b1 = i;
            } else if less(key(i), key(b2)) {
                b2 = i;
            }
        }
        (b1 as u32, b2 as u32)
    }

    /// Best-matching nodes of every frame, written to `out` (one per frame), sequentially.
    ///
    /// # Panics
    /// If `frames.len() != out.len() * self.dim()`.
    pub fn bmus_into(&self, frames: &[f32], out: &mut [u32]) {
        self.blocked
            .search_into(frames, &self.center, self.bound.as_ref(), out);
    }

    /// Best-matching nodes of every frame; `frames` is row-major (`dim` floats per frame).
    /// Runs in parallel over chunks of frames on the current rayon pool.
    ///
    /// # Panics
    /// If `frames.len()` is not a multiple of `self.dim()`.
    pub fn bmus(&self, frames: &[f32]) -> Vec<u32> {
        self.map_frames(frames, self.bound.as_ref())
    }

    /// [`bmus`](Self::bmus) without the lower bound that skips blocks: every node scored. The
    /// same nodes, bit for bit; for checks and for the benches' same-run baseline.
    ///
    /// # Panics
    /// If `frames.len()` is not a multiple of `self.dim()`.
    pub fn bmus_exhaustive(&self, frames: &[f32]) -> Vec<u32> {
        self.map_frames(frames, None)
    }

    /// The nodes of row-major `frames`, in parallel chunks, with `bound` where given.
    fn map_frames(&self, frames: &[f32], bound: Option<&Bound>) -> Vec<u32> {
        let dim = self.dim();
        assert_eq!(
            frames.len() % dim,
            0,
            "frames length is not a multiple of dim"
        );
        let mut out = vec![0u32; frames.len() / dim];
        out.par_chunks_mut(CHUNK)
            .zip(frames.par_chunks(CHUNK * dim))
            .for_each(|(o, fr)| self.blocked.search_into(fr, &self.center, bound, o));
        out
    }

    /// Like [`bmus`](Self::bmus), with the Euclidean distance ‖x − m_bmu‖ of each frame to
    /// its node, computed exactly (not through the ranking formula).
    ///
    /// # Panics
    /// If `frames.len()` is not a multiple of `self.dim()`.
    pub fn bmus_with_dist(&self, frames: &[f32]) -> (Vec<u32>, Vec<f32>) {
        let dim = self.dim();
        let nodes = self.bmus(frames);
        let dist = frames
            .par_chunks(dim)
            .zip(nodes.par_iter())
            .map(|(x, &n)| self.distance(x, n))
            .collect();
        (nodes, dist)
    }

    /// Euclidean distance between `x` and the model vector of `node`.
    pub fn distance(&self, x: &[f32], node: u32) -> f32 {
        let dim = self.dim();
        let m = &self.nodes[node as usize * dim..(node as usize + 1) * dim];
        sq_dist(x, m).sqrt()
    }
}

/// ‖a − b‖², summed in f32.
#[inline]
pub(crate) fn sq_dist(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The best-matching node of `x` by a plain scan (for one-off lookups; build a
/// [`BmuSearcher`] for many). Smallest id among ties.
///
/// # Panics
/// If `x.len() != map.dim`.
pub fn nearest(map: &Map, x: &[f32]) -> u32 {
    assert_eq!(x.len(), map.dim, "frame length differs from the map's dim");
    let mut best = (f32::INFINITY, 0u32);
    for n in 0..map.len() {
        let d = sq_dist(x, map.node(n));
        if d < best.0 {
            best = (d, n as u32);
        }
    }
    best.1
}

#[cfg(test)]
mod tests;
