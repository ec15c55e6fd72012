//! The paper's online SOM: every epoch visits all samples in a seeded shuffled order, finds
//! each one's best node on the map as the samples before it left it, and moves the nodes
//! around that node: m ← m + h·(x − m). With the paper's wide σ one update reads and writes
//! most of the map, so updates are deferred and applied [`BATCH`] samples at a time in one
//! pass over the map, as m ← a·m + Σᵢ cᵢ·xᵢ. The best nodes of a batch's samples are still
//! those of the sequential algorithm: each sample's dot products with the map, scored before
//! the batch, are carried through the updates of the samples before it ([`Part::choose`]).
//! The map's node blocks are dealt to two threads: both choose a batch's best nodes from the
//! dot products both scored, then each applies the batch to its own blocks and scores the
//! next batch on them (one barrier per batch). Every node sees the same operations in the
//! same order whatever the number of threads, so the result is bit-identical.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

#[cfg(test)]
use super::ONLINE_CUTOFF;
use super::{SomError, SplitMix64, TrainConfig, alpha, gaussian_table};
use crate::bmu::{Blocked, LANES, TILE, best_of, block_norms, fmadd, kernels};

/// Tiles of [`TILE`] samples (the BMU kernel's register tile) in a batch.
const BATCH_TILES: usize = 1;

/// Samples whose updates are applied in one pass over the map. More save passes over the
/// map, but each sample's dot products are carried through the earlier samples' updates, a
/// cost that grows as the square of the batch.
const BATCH: usize = BATCH_TILES * TILE;

/// Blocks below which the map is trained by one thread: the barrier would cost more than
/// the half of the work it saves.
const SPLIT_MIN_BLOCKS: usize = 4;

/// What every part needs to know of an epoch: the rows in reach and the factors of every
/// node around every row and column.
struct Epoch {
    reach: usize,
    /// α·g(|row of n − q|) for every padded node n (zero for padding), around each row q
    /// (`ny` rows of the padded node count).
    rows: Vec<f32>,
    /// g(|column of n − p|) for every padded node n (zero for padding), around each column p.
    cols: Vec<f32>,
}

impl Epoch {
    fn new(t: usize, cfg: &TrainConfig, cutoff: f32, n_pad: usize) -> Epoch {
        let (nx, ny) = (cfg.nx, cfg.ny);
        let a = alpha(t, cfg.epochs);
        let g: Vec<f32> = gaussian_table(cfg.cooling.sigma(t, cfg.epochs, nx, ny), nx.max(ny))
            .into_iter()
            .map(|v| v as f32)
            .collect();
        // Rows farther than `reach` from the best node get factors below the cutoff.
        let reach = g.iter().rposition(|&v| a * v >= cutoff).unwrap_or(0);
        let mut rows = vec![0f32; ny * n_pad];
        for (q, image) in rows.chunks_exact_mut(n_pad).enumerate() {
            for (j, row) in image[..nx * ny].chunks_exact_mut(nx).enumerate() {
                row.fill(a * g[j.abs_diff(q)]);
            }
        }
        let mut cols = vec![0f32; nx * n_pad];
        for (p, image) in cols.chunks_exact_mut(n_pad).enumerate() {
            for row in image[..nx * ny].chunks_exact_mut(nx) {
                for (c, v) in row.iter_mut().enumerate() {
                    *v = g[c.abs_diff(p)];
                }
            }
        }
        Epoch { reach, rows, cols }
    }
}

/// What the threads show each other: the dot products of a batch's samples with every
/// node of the map (two sets, by the batch's parity) and the map's norms after an epoch.
/// Each thread writes the values of its own blocks to a region of its own (no cache line
/// is written by both), and both read all of them after the barrier that follows.
struct Board {
    cells: Box<[UnsafeCell<f32>]>,
    /// Where the cache-line-aligned values start in `cells`.
    start: usize,
    /// Threads, and blocks of each thread's region.
    stride: usize,
    per: usize,
}

// SAFETY: the cells are only reached through `put` and `read`, whose callers keep to the
// barrier protocol of `run`: no cell is written while another thread reads or writes it.
unsafe impl Sync for Board {}

impl Board {
    /// The row of the norms.
    const NORMS: usize = 2 * BATCH;

    /// A board for a map of `n_blocks` blocks dealt to `stride` threads.
    fn new(n_blocks: usize, stride: usize) -> Board {
        let per = n_blocks.div_ceil(stride);
        let len = (2 * BATCH + 1) * stride * per * LANES + 16;
        let cells: Box<[UnsafeCell<f32>]> = (0..len).map(|_| UnsafeCell::new(0.0)).collect();
        let start = (cells.as_ptr() as usize).next_multiple_of(64) - cells.as_ptr() as usize;
        Board {
            cells,
            start: start / 4,
            stride,
            per,
        }
    }

    /// The row of sample `j`'s dot products in set `parity`.
    fn dots_row(parity: usize, j: usize) -> usize {
        parity * BATCH + j
    }

    /// Where block `lb` of thread `me`'s region of row `row` starts.
    fn at(&self, row: usize, me: usize, lb: usize) -> usize {
        self.start + ((row * self.stride + me) * self.per + lb) * LANES
    }

    /// Asks for thread `me`'s lines of rows `rows` for writing: the other core read them
    /// last, and one at a time each write would wait for it to give them up.
    fn prepare(&self, rows: std::ops::Range<usize>, me: usize, blocks: usize) {
        #[cfg(target_arch = "x86_64")]
        for row in rows {
            let at = self.at(row, me, 0);
            for line in 0..blocks * LANES / 16 {
                let p = self.cells[at + 16 * line..].as_ptr().cast::<i8>();
                // SAFETY: a prefetch has no effect on memory; the address is in bounds.
                unsafe {
                    std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_ET0 }>(p)
                };
            }
        }
    }

    /// Writes `v` as thread `me`'s block `lb` of row `row`.
    ///
    /// # Safety
    /// No other thread reads or writes these cells until the next barrier.
    unsafe fn put(&self, row: usize, me: usize, lb: usize, v: &[f32; LANES]) {
        let cells = &self.cells[self.at(row, me, lb)..][..LANES];
        // SAFETY: `UnsafeCell<f32>` has the layout of f32 and the range is in bounds (the
        // slice above); the caller rules out other access to it.
        unsafe {
            std::ptr::copy_nonoverlapping(v.as_ptr(), UnsafeCell::raw_get(cells.as_ptr()), LANES)
        }
    }

    /// Copies row `row` to `out`, in the map's block order.
    ///
    /// # Safety
    /// No thread writes the row meanwhile.
    unsafe fn read(&self, row: usize, out: &mut [f32]) {
        // Ask for every line first: most were written by the other core, and one at a time
        // each is a round trip between the cores.
        #[cfg(target_arch = "x86_64")]
        for b in 0..out.len() / LANES {
            let at = self.at(row, b % self.stride, b / self.stride);
            for line in 0..LANES / 16 {
                let p = self.cells[at + 16 * line..].as_ptr().cast::<i8>();
                // SAFETY: a prefetch has no effect on memory; the address is in bounds.
                unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p) };
            }
        }
        for (b, o) in out.as_chunks_mut::<LANES>().0.iter_mut().enumerate() {
            let cells = &self.cells[self.at(row, b % self.stride, b / self.stride)..][..LANES];
            // SAFETY: as in `put`; the caller rules out writes meanwhile.
            unsafe {
                std::ptr::copy_nonoverlapping(
                    UnsafeCell::raw_get(cells.as_ptr()),
                    o.as_mut_ptr(),
                    LANES,
                )
            }
        }
    }
}

/// Every `stride`-th node block of the map from block `me`, trained by one thread, with that
/// thread's copy of what both threads work out for the whole map. Blocks are dealt out in
/// turn rather than in halves, so that a narrow neighbourhood is split between the threads
/// instead of falling to one of them while the other waits.
struct Part<'a> {
    xs: &'a [f32],
    /// ‖x‖² of every sample.
    xx: &'a [f32],
    nx: usize,
    ny: usize,
    cutoff: f32,
    /// The part's blocks in order (local block `i` is the map's block `i·stride + me`).
    bl: Blocked,
    me: usize,
    stride: usize,
    /// ‖m‖² of every padded node of the map (+∞ for padding), updated by formula between
    /// the exact values the board brings at the start of each epoch.
    norms: Vec<f32>,
    /// x·m of each sample of the batch with every padded node, carried through the updates
    /// of the samples before it (a row per sample).
    dots: Vec<f32>,
    /// The update factors of each sample of the batch per padded node (a row per sample,
    /// zero outside the sample's span).
    h: Vec<f32>,
    /// The nodes of each sample's rows in reach.
    spans: [(usize, usize); BATCH],
    /// The batch's samples, dimension-major (`xt[d * BATCH + i]`), for [`kernels::apply`].
    xt: Vec<f32>,
    /// The next batch's samples in [`BATCH_TILES`] tiles of `dim × TILE` (zero-padded), for
    /// [`kernels::dots`].
    tiles: Vec<f32>,
    /// a of each of the part's blocks (the factor of m in the batch's update).
    keep: Vec<[f32; LANES]>,
    /// c₀ … c_BATCH of each of the part's blocks (the factors of the samples).
    coef: Vec<[f32; LANES]>,
    /// Whether any node of the part's block moves in this batch.
    moved: Vec<bool>,
}

impl<'a> Part<'a> {
    fn new(
        xs: &'a [f32],
        xx: &'a [f32],
        cfg: &TrainConfig,
        cutoff: f32,
        nodes: &[f32],
        (me, stride): (usize, usize),
    ) -> Part<'a> {
        let dim = xs.len() / xx.len().max(1);
        let n_map = cfg.nx * cfg.ny;
        let n_pad = n_map.div_ceil(LANES) * LANES;
        let mut own = Vec::new();
        for b in (me..n_map.div_ceil(LANES)).step_by(stride) {
            own.extend_from_slice(&nodes[b * LANES * dim..((b + 1) * LANES).min(n_map) * dim]);
        }
        // Only the map's last block can be partial, and it is its part's last block.
        let bl = Blocked::from_node_major(&own, dim, &vec![0f32; dim]);
        let n_own = bl.n_blocks;
        Part {
            xs,
            xx,
            nx: cfg.nx,
            ny: cfg.ny,
            cutoff,
            bl,
            me,
            stride,
            norms: vec![f32::INFINITY; n_pad],
            dots: vec![0f32; BATCH * n_pad],
            h: vec![0f32; BATCH * n_pad],
            spans: [(0, 0); BATCH],
            xt: vec![0f32; dim * BATCH],
            tiles: vec![0f32; dim * BATCH],
            keep: vec![[1.0; LANES]; n_own],
            coef: vec![[0.0; LANES]; n_own * BATCH],
            moved: vec![false; n_own],
        }
    }

    fn sample(&self, s: u32) -> &'a [f32] {
        let dim = self.bl.dim;
        &self.xs[s as usize * dim..(s as usize + 1) * dim]
    }

    /// The map's block of the part's block `lb`.
    fn global_block(&self, lb: usize) -> usize {
        lb * self.stride + self.me
    }

    /// The part's block `lb`.
    fn block(&self, lb: usize) -> &[f32] {
        let stride = self.bl.dim * LANES;
        &self.bl.data[lb * stride..(lb + 1) * stride]
    }

    /// Puts the exact norms of the part's blocks on the board (the formula drifts by
    /// rounding). Between two barriers of `run`, after every thread has read the last norms.
    fn publish_norms(&self, board: &Board) {
        for lb in 0..self.bl.n_blocks {
            let mut n = block_norms(self.block(lb));
            let real = (self.bl.n_nodes - lb * LANES).min(LANES);
            n[real..].fill(f32::INFINITY);
            // SAFETY: the norms row is read only after the next barrier (`run`), and each
            // thread writes its own blocks.
            unsafe { board.put(Board::NORMS, self.me, lb, &n) };
        }
    }

    /// Takes the norms of the whole map from the board, after the barrier that follows
    /// [`publish_norms`](Self::publish_norms).
    fn read_norms(&mut self, board: &Board) {
        // SAFETY: the row is written again only at the end of the next epoch, after barriers
        // that this thread passes only once it is done here (`run`).
        unsafe { board.read(Board::NORMS, &mut self.norms) };
    }

    /// Lays out the samples of the next batch for [`kernels::dots`].
    fn load_tiles(&mut self, batch: &[u32]) {
        let dim = self.bl.dim;
        self.tiles.fill(0.0);
        for (i, &s) in batch.iter().enumerate() {
            let tile = &mut self.tiles[(i / TILE) * dim * TILE..];
            for (d, &v) in self.xs[s as usize * dim..][..dim].iter().enumerate() {
                tile[d * TILE + i % TILE] = v;
            }
        }
    }

    /// Scores the `n` samples in `tiles` on the part's block `lb`: their dot products go to
    /// set `parity` of the board (read by both threads after the next barrier).
    fn score_block(&self, lb: usize, n: usize, board: &Board, parity: usize) {
        let dim = self.bl.dim;
        let mut out = [[[0f32; LANES]; 1]; TILE];
        for t in 0..n.div_ceil(TILE) {
            let xt = &self.tiles[t * dim * TILE..(t + 1) * dim * TILE];
            kernels::dots::<TILE, 1>(self.block(lb), dim, xt, &mut out);
            for (f, o) in out.iter().enumerate().take(n - t * TILE) {
                // SAFETY: this set is read only after the next barrier, and was last read
                // before the previous one (`run`); each thread writes its own blocks.
                let row = Board::dots_row(parity, t * TILE + f);
                unsafe { board.put(row, self.me, lb, &o[0]) };
            }
        }
    }

    /// Finds the best node of each sample of `batch` in turn, and its update factors, from
    /// the batch's dot products with the map before the batch (set `parity` of the board).
    /// Sample i's update m' = (1 − h)·m + h·xᵢ turns a later sample j's dot product into
    /// xⱼ·m' = (1 − h)·xⱼ·m + h·xⱼ·xᵢ and the norm into ‖m'‖² = (1 − h)²‖m‖² +
    /// 2h(1 − h)·xᵢ·m + h²‖xᵢ‖², so that each sample is scored on the map as the samples
    /// before it left it (exact in real arithmetic) without the map being touched.
    fn choose(&mut self, batch: &[u32], board: &Board, parity: usize, e: &Epoch) {
        let n_pad = self.norms.len();
        let r = batch.len();
        for j in 0..r {
            // SAFETY: this set is written again only after the next barrier (`run`).
            let row = Board::dots_row(parity, j);
            unsafe { board.read(row, &mut self.dots[j * n_pad..(j + 1) * n_pad]) };
        }
        let mut gram = [[0f32; BATCH]; BATCH];
        for j in 1..r {
            for i in 0..j {
                gram[j][i] = dot(self.sample(batch[j]), self.sample(batch[i]));
            }
        }
        for (i, &s) in batch.iter().enumerate() {
            let bmu = best_of(&self.norms, &self.dots[i * n_pad..(i + 1) * n_pad]);
            let (lo, hi) = self.factors(i, bmu as usize, e);
            let h = &self.h[i * n_pad + lo..i * n_pad + hi];
            let (done, later) = self.dots.split_at_mut((i + 1) * n_pad);
            let xx = self.xx[s as usize];
            let di = &done[i * n_pad + lo..i * n_pad + hi];
            for ((n, &h), &d) in self.norms[lo..hi].iter_mut().zip(h).zip(di) {
                let c = 1.0 - h;
                *n = fmadd(c * c, *n, fmadd(2.0 * h * c, d, h * h * xx));
            }
            for (dj, g) in later.chunks_exact_mut(n_pad).zip(&gram[i + 1..r]) {
                let g = g[i];
                for (v, &h) in dj[lo..hi].iter_mut().zip(h) {
                    *v = fmadd(1.0 - h, *v, h * g);
                }
            }
        }
    }

    /// Writes sample `i`'s factors h = α·g(row distance)·g(column distance) around `bmu`
    /// (zero below the cutoff) to its row of `h`, over the rows in reach widened to whole
    /// vectors of 8 (the nodes added lie in rows out of reach, so their factors are zero);
    /// returns those nodes.
    fn factors(&mut self, i: usize, bmu: usize, e: &Epoch) -> (usize, usize) {
        let (nx, n_pad) = (self.nx, self.norms.len());
        let (p, q) = (bmu % nx, bmu / nx);
        let (j_lo, j_hi) = (q.saturating_sub(e.reach), (q + e.reach + 1).min(self.ny));
        let (lo, hi) = (
            j_lo * nx / 8 * 8,
            (j_hi * nx).next_multiple_of(8).min(n_pad),
        );
        let rows = e.rows[q * n_pad + lo..q * n_pad + hi].as_chunks::<8>().0;
        let cols = e.cols[p * n_pad + lo..p * n_pad + hi].as_chunks::<8>().0;
        let h = self.h[i * n_pad + lo..i * n_pad + hi]
            .as_chunks_mut::<8>()
            .0;
        for ((h, r), c) in h.iter_mut().zip(rows).zip(cols) {
            *h = cut(std::array::from_fn(|k| r[k] * c[k]), self.cutoff);
        }
        self.spans[i] = (lo, hi);
        (lo, hi)
    }

    /// The batch's update of each of the part's blocks from the factors of its `r` samples:
    /// after m ← (1 − hᵢ)·m + hᵢ·xᵢ for i = 0 … r − 1, m = a·m + Σᵢ cᵢ·xᵢ with
    /// a = Πᵢ(1 − hᵢ) and cᵢ = hᵢ·Π_{l>i}(1 − h_l). Clears the factors.
    fn coefficients(&mut self, r: usize) {
        let n_pad = self.norms.len();
        for lb in 0..self.bl.n_blocks {
            let base = self.global_block(lb) * LANES;
            let mut p = [1f32; LANES];
            let mut moved = false;
            for i in (0..r).rev() {
                let h: &[f32; LANES] = self.h[i * n_pad + base..][..LANES].try_into().unwrap();
                moved |= h.iter().any(|&v| v > 0.0);
                self.coef[lb * BATCH + i] = std::array::from_fn(|k| h[k] * p[k]);
                p = std::array::from_fn(|k| p[k] * (1.0 - h[k]));
            }
            self.keep[lb] = p;
            self.moved[lb] = moved;
        }
        for (i, &(lo, hi)) in self.spans[..r].iter().enumerate() {
            self.h[i * n_pad + lo..i * n_pad + hi].fill(0.0);
        }
    }

    /// Applies the batch `batch` to the part's blocks; with `next` (its size and set), scores
    /// the next batch, already in `tiles`, on each block once it is updated.
    fn apply(&mut self, batch: &[u32], next: Option<(usize, usize)>, board: &Board) {
        let dim = self.bl.dim;
        for (i, &s) in batch.iter().enumerate() {
            for (d, &v) in self.xs[s as usize * dim..][..dim].iter().enumerate() {
                self.xt[d * BATCH + i] = v;
            }
        }
        let (r, stride) = (batch.len(), dim * LANES);
        if let Some((n, parity)) = next {
            let first = Board::dots_row(parity, 0);
            board.prepare(first..first + n, self.me, self.bl.n_blocks);
        }
        for lb in 0..self.bl.n_blocks {
            if self.moved[lb] {
                let block = &mut self.bl.data[lb * stride..(lb + 1) * stride];
                let coef = &self.coef[lb * BATCH..lb * BATCH + r];
                kernels::apply(block, &self.keep[lb], coef, &self.xt, BATCH);
            }
            if let Some((n, parity)) = next {
                self.score_block(lb, n, board, parity);
            }
        }
    }
}

/// `v` with the values below `cutoff` set to zero.
#[inline(always)]
fn cut(v: [f32; 8], cutoff: f32) -> [f32; 8] {
    v.map(|v| if v >= cutoff { v } else { 0.0 })
}

/// x·y in eight partial sums (so that it vectorises).
fn dot(x: &[f32], y: &[f32]) -> f32 {
    let (xc, xr) = x.as_chunks::<8>();
    let (yc, yr) = y.as_chunks::<8>();
    let mut acc = [0f32; 8];
    for (a, b) in xc.iter().zip(yc) {
        for k in 0..8 {
            acc[k] = fmadd(a[k], b[k], acc[k]);
        }
    }
    let mut s = acc.iter().sum::<f32>();
    for (a, b) in xr.iter().zip(yr) {
        s = fmadd(*a, *b, s);
    }
    s
}

/// Runs every epoch on `part`. `sync` is the barrier between the threads (true for a single
/// part; false when the partner has left); `epoch_done(t)` is asked after every epoch, in
/// place of the barrier, whether to go on.
///
/// The board's protocol: a thread writes a set of dot products (or the norms) only for its
/// own blocks, and reads it only after the barrier that follows the writes; a set is written
/// again only after the next barrier, which its partner passes only once it has read it.
fn run(
    part: &mut Part,
    board: &Board,
    cfg: &TrainConfig,
    cutoff: f32,
    sync: &mut dyn FnMut() -> bool,
    epoch_done: &mut dyn FnMut(usize) -> bool,
) -> Result<(), SomError> {
    let n = part.xx.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = SplitMix64::new(cfg.seed);
    part.publish_norms(board);
    if !sync() {
        return Err(SomError::Cancelled);
    }
    part.read_norms(board);
    // The samples of the epoch's batch k, by position in `order`.
    let batch_at = |k: usize| (k * BATCH < n).then(|| k * BATCH..((k + 1) * BATCH).min(n));
    for t in 0..cfg.epochs {
        for i in (1..n).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let e = Epoch::new(t, cfg, cutoff, part.norms.len());
        let first = batch_at(0).unwrap_or(0..0);
        part.load_tiles(&order[first.clone()]);
        for lb in 0..part.bl.n_blocks {
            part.score_block(lb, first.len(), board, 0);
        }
        if !sync() {
            return Err(SomError::Cancelled);
        }
        let mut k = 0;
        while let Some(range) = batch_at(k) {
            let batch = &order[range];
            part.choose(batch, board, k % 2, &e);
            part.coefficients(batch.len());
            let next = batch_at(k + 1);
            if let Some(nr) = &next {
                part.load_tiles(&order[nr.clone()]);
            }
            part.apply(
                batch,
                next.as_ref().map(|nr| (nr.len(), (k + 1) % 2)),
                board,
            );
            if next.is_some() && !sync() {
                return Err(SomError::Cancelled);
            }
            k += 1;
        }
        part.publish_norms(board);
        if !epoch_done(t) {
            return Err(SomError::Cancelled);
        }
        part.read_norms(board);
    }
    Ok(())
}

/// Two threads' barrier, carrying a value each way: each publishes a value for its k-th
/// meeting and waits for the other's. Slots alternate by parity, so a thread that runs
/// ahead cannot overwrite a value its partner has not read yet.
struct Exchange {
    /// One per thread, written only by it.
    sides: [Published; 2],
    /// Set when a thread leaves early (cancelled, or unwinding), so its partner stops waiting.
    gone: AtomicBool,
}

/// A thread's published values and step count, on cache lines of their own: were both
/// threads' on one line, each write would also take it from the partner spinning on it.
#[derive(Default)]
#[repr(align(128))]
struct Published {
    slots: [AtomicU64; 2],
    step: AtomicU64,
}

impl Exchange {
    fn new() -> Exchange {
        Exchange {
            sides: Default::default(),
            gone: AtomicBool::new(false),
        }
    }

    /// Thread `me`'s `k`-th exchange: publishes `value`, returns the partner's, or `None`
    /// if the partner has left.
    fn swap(&self, me: usize, k: u64, value: u64) -> Option<u64> {
        let (mine, theirs) = (&self.sides[me], &self.sides[1 - me]);
        mine.slots[(k % 2) as usize].store(value, Ordering::Relaxed);
        mine.step.store(k + 1, Ordering::Release);
        let mut spins = 0u32;
        while theirs.step.load(Ordering::Acquire) <= k {
            if self.gone.load(Ordering::Acquire) {
                return None;
            }
            spins += 1;
            if spins < 1 << 14 {
                std::hint::spin_loop();
            } else {
                // The partner is not running (a busy machine): let it.
                std::thread::yield_now();
            }
        }
        Some(theirs.slots[(k % 2) as usize].load(Ordering::Relaxed))
    }
}

/// One thread's end of an [`Exchange`], counting its exchanges; dropping it (however the
/// thread leaves) marks the exchange as abandoned.
struct Side<'a> {
    exchange: &'a Exchange,
    me: usize,
    k: std::cell::Cell<u64>,
}

impl<'a> Side<'a> {
    fn new(exchange: &'a Exchange, me: usize) -> Side<'a> {
        Side {
            exchange,
            me,
            k: std::cell::Cell::new(0),
        }
    }

    /// The next exchange: publishes `value`, returns the partner's (`None`: it has left).
    fn swap(&self, value: u64) -> Option<u64> {
        let k = self.k.get();
        self.k.set(k + 1);
        self.exchange.swap(self.me, k, value)
    }
}

impl Drop for Side<'_> {
    fn drop(&mut self) {
        self.exchange.gone.store(true, Ordering::Release);
    }
}

/// The paper's online trainer on centred samples `xs` from centred `init` (node-major);
/// returns the trained model vectors, node-major, with `mean` added back.
pub(super) fn train_online(
    xs: &[f32],
    dim: usize,
    cfg: &TrainConfig,
    init: &[f32],
    mean: &[f32],
    cutoff: f32,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Vec<f32>, SomError> {
    let xx: Vec<f32> = xs.chunks_exact(dim).map(|x| dot(x, x)).collect();
    let n_blocks = (cfg.nx * cfg.ny).div_ceil(LANES);
    let two = rayon::current_num_threads() >= 2 && n_blocks >= SPLIT_MIN_BLOCKS;
    let mut parts: Vec<Part> = if two {
        vec![
            Part::new(xs, &xx, cfg, cutoff, init, (0, 2)),
            Part::new(xs, &xx, cfg, cutoff, init, (1, 2)),
        ]
    } else {
        vec![Part::new(xs, &xx, cfg, cutoff, init, (0, 1))]
    };
    let board = Board::new(n_blocks, parts.len());
    let mut done = |t: usize| progress(t + 1, cfg.epochs);
    if let [part] = parts.as_mut_slice() {
        run(part, &board, cfg, cutoff, &mut || true, &mut done)?;
    } else {
        let exchange = Exchange::new();
        let (first, second) = parts.split_at_mut(1);
        std::thread::scope(|scope| -> Result<(), SomError> {
            let board = &board;
            let helper = scope.spawn(|| {
                let side = Side::new(&exchange, 1);
                let mut sync = || side.swap(0).is_some();
                // The epoch's last barrier carries whether the first thread goes on.
                let mut epoch_done = |_| side.swap(0).is_some_and(|go| go == 1);
                run(
                    &mut second[0],
                    board,
                    cfg,
                    cutoff,
                    &mut sync,
                    &mut epoch_done,
                )
            });
            let side = Side::new(&exchange, 0);
            let mut sync = || side.swap(0).is_some();
            let mut epoch_done = |t| {
                let go = done(t);
                side.swap(u64::from(go)).is_some() && go
            };
            let result = run(
                &mut first[0],
                board,
                cfg,
                cutoff,
                &mut sync,
                &mut epoch_done,
            );
            drop(side);
            let other = helper.join().unwrap_or(Err(SomError::Cancelled));
            result.and(other)
        })?;
    }
    let n_map = cfg.nx * cfg.ny;
    let mut nodes = vec![0f32; n_map * dim];
    for part in &parts {
        let own = part.bl.to_node_major(mean);
        for (i, v) in own.chunks_exact(dim).enumerate() {
            let n = (part.global_block(i / LANES)) * LANES + i % LANES;
            nodes[n * dim..(n + 1) * dim].copy_from_slice(v);
        }
    }
    Ok(nodes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::som::{Cooling, Init, Trainer};

    /// Values in [-2, 2) from a seeded generator.
    fn values(n: usize, seed: u64) -> Vec<f32> {
        let mut rng = SplitMix64::new(seed);
        (0..n)
            .map(|_| (rng.below(1 << 20) as f32 / (1 << 18) as f32) - 2.0)
            .collect()
    }

    /// Factors in [0, 0.9), a fifth of them exactly 0.
    fn factors(seed: u64) -> [f32; LANES] {
        let v = values(LANES, seed);
        std::array::from_fn(|k| {
            if k % 5 == 0 {
                0.0
            } else {
                (v[k] + 2.0) * 0.225
            }
        })
    }

    #[test]
    fn the_apply_kernel_matches_the_portable_one_bit_for_bit() {
        for dim in [1usize, 2, 3, 7, 57, 61] {
            for r in [1, 2, BATCH - 1, BATCH] {
                let data = values(dim * LANES, dim as u64);
                let a = factors(1);
                let coef: Vec<[f32; LANES]> = (0..r).map(|i| factors(10 + i as u64)).collect();
                let xt = values(dim * BATCH, 99);
                let mut got = data.clone();
                kernels::apply(&mut got, &a, &coef, &xt, BATCH);
                let mut want = data.clone();
                crate::bmu::portable::apply(&mut want, &a, &coef, &xt, BATCH);
                assert!(
                    got.iter()
                        .zip(&want)
                        .all(|(g, w)| g.to_bits() == w.to_bits()),
                    "dim {dim}, {r} samples"
                );
            }
        }
    }

    /// A batch's coefficients, applied at once, give the map the samples' updates one at a
    /// time give (to rounding); a node no sample moves is left bit for bit.
    #[test]
    fn a_batch_is_its_updates_one_at_a_time() {
        let (dim, r) = (9, BATCH);
        let xs = values(dim * r, 5);
        let cfg = TrainConfig {
            nx: 8,
            ny: 4,
            epochs: 1,
            trainer: Trainer::Online,
            cooling: Cooling::Linear,
            init: Init::Pca,
            seed: 0,
        };
        let nodes = values(32 * dim, 6);
        let xx: Vec<f32> = xs.chunks_exact(dim).map(|x| dot(x, x)).collect();
        let mut part = Part::new(&xs, &xx, &cfg, 0.0, &nodes, (0, 1));
        let mut want: Vec<f64> = nodes.iter().map(|&v| f64::from(v)).collect();
        for i in 0..r {
            let h = factors(20 + i as u64);
            part.h[i * LANES..(i + 1) * LANES].copy_from_slice(&h);
            part.spans[i] = (0, LANES);
            let x = &xs[i * dim..(i + 1) * dim];
            for (n, m) in want.chunks_exact_mut(dim).enumerate() {
                for (m, &x) in m.iter_mut().zip(x) {
                    *m += f64::from(h[n]) * (f64::from(x) - *m);
                }
            }
        }
        let batch: Vec<u32> = (0..r as u32).collect();
        part.coefficients(r);
        part.apply(&batch, None, &Board::new(1, 1));
        let got = part.bl.to_node_major(&vec![0f32; dim]);
        for (n, (g, w)) in got
            .chunks_exact(dim)
            .zip(want.chunks_exact(dim))
            .enumerate()
        {
            for (&g, &w) in g.iter().zip(w) {
                assert!((f64::from(g) - w).abs() < 1e-5, "node {n}: {g} against {w}");
            }
            if n % 5 == 0 && (0..r).all(|i| factors(20 + i as u64)[n] == 0.0) {
                assert_eq!(g, &nodes[n * dim..(n + 1) * dim]);
            }
        }
        assert!(part.h.iter().all(|&v| v == 0.0), "the factors are cleared");
    }

    /// The paper's online SOM as written, one sample at a time in f64, with the trainer's
    /// order, schedule and cutoff.
    fn sequential(
        xs: &[f32],
        dim: usize,
        cfg: &TrainConfig,
        init: &[f32],
        cutoff: f32,
    ) -> Vec<f64> {
        let n = xs.len() / dim;
        let mut m: Vec<f64> = init.iter().map(|&v| f64::from(v)).collect();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut rng = SplitMix64::new(cfg.seed);
        for t in 0..cfg.epochs {
            for i in (1..n).rev() {
                order.swap(i, rng.below(i + 1));
            }
            let a = alpha(t, cfg.epochs);
            let sigma = cfg.cooling.sigma(t, cfg.epochs, cfg.nx, cfg.ny);
            let g: Vec<f32> = gaussian_table(sigma, cfg.nx.max(cfg.ny))
                .into_iter()
                .map(|v| v as f32)
                .collect();
            for &s in &order {
                let x = &xs[s as usize * dim..(s as usize + 1) * dim];
                let d2 = |v: &[f64]| -> f64 {
                    v.iter()
                        .zip(x)
                        .map(|(m, &x)| (m - f64::from(x)).powi(2))
                        .sum()
                };
                let bmu = (0..cfg.nx * cfg.ny)
                    .min_by(|&i, &j| d2(&m[i * dim..][..dim]).total_cmp(&d2(&m[j * dim..][..dim])))
                    .unwrap();
                let (p, q) = (bmu % cfg.nx, bmu / cfg.nx);
                for (node, v) in m.chunks_exact_mut(dim).enumerate() {
                    let h = a * g[(node / cfg.nx).abs_diff(q)] * g[(node % cfg.nx).abs_diff(p)];
                    if h >= cutoff {
                        for (v, &x) in v.iter_mut().zip(x) {
                            *v += f64::from(h) * (f64::from(x) - *v);
                        }
                    }
                }
            }
        }
        m
    }

    /// The trainer, with its deferred updates and carried dot products, on one and two
    /// threads, ends where the plain sequential algorithm does: on a map of 5 blocks split
    /// inside a row, over epochs where the neighbourhood narrows to a few rows.
    #[test]
    fn the_trainer_follows_the_sequential_algorithm() {
        let (dim, n) = (6, 60);
        let xs = values(n * dim, 8);
        let cfg = TrainConfig {
            nx: 13,
            ny: 11,
            epochs: 12,
            trainer: Trainer::Online,
            cooling: Cooling::Linear,
            init: Init::Pca,
            seed: 3,
        };
        let init = values(cfg.nx * cfg.ny * dim, 9);
        let want = sequential(&xs, dim, &cfg, &init, ONLINE_CUTOFF);
        for threads in [1, 2] {
            let got = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    train_online(
                        &xs,
                        dim,
                        &cfg,
                        &init,
                        &vec![0.0; dim],
                        ONLINE_CUTOFF,
                        &mut |_, _| true,
                    )
                })
                .unwrap();
            let worst = got
                .iter()
                .zip(&want)
                .map(|(&g, &w)| (f64::from(g) - w).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-4, "{threads} threads: worst difference {worst}");
        }
    }
}
