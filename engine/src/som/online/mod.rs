//! The paper's online SOM: every epoch visits all samples in a seeded shuffled order, finds
//! each one's best node on the map as the samples before it left it, and moves the nodes
//! around that node: m ← m + h·(x − m). With the paper's wide σ one update reads and writes
//! most of the map, so updates are deferred and applied [`BATCH`] samples at a time in one
//! pass over the map, as m ← a·m + Σᵢ cᵢ·xᵢ. The best nodes are still those of the
//! sequential algorithm: each sample's dot products with the map, scored ahead, are carried
//! through the updates of the samples before it ([`Chooser::choose`]).
//!
//! The work is split between two threads without one waiting for the other within a batch:
//! the lead chooses the best nodes of batch k + 1 while both apply batch k to their own node
//! blocks and score batch k + 2 on them (one barrier per batch). Every node sees the same
//! operations in the same order whatever the number of threads, so the result is
//! bit-identical.

mod share;

#[cfg(test)]
use super::ONLINE_CUTOFF;
use super::{SomError, SplitMix64, TrainConfig, alpha, gaussian_table};
use crate::bmu::{Blocked, LANES, TILE, best_of, fmadd, kernels};
use share::{Board, Exchange, Side};

/// Samples whose updates are applied in one pass over the map: the BMU kernel's register
/// tile. More save passes over the map, but each sample's dot products are carried through
/// the updates of the batch before and of the samples before it in its own, a cost that
/// grows with the batch (12 were no faster than 6 on a Zen 3).
const BATCH: usize = TILE;

/// Blocks below which the map is trained by one thread: the barrier would cost more than
/// the half of the work it saves.
const SPLIT_MIN_BLOCKS: usize = 4;

/// The lead thread, which also chooses the best nodes, applies every `LEAD_EVERY`-th block
/// of the map, the other thread the rest.
const LEAD_EVERY: usize = 4;

/// What both threads need to know of an epoch: the rows in reach and the factors of every
/// node around every row and column ((nx + ny) × the padded node count floats per thread,
/// rebuilt each epoch: 75 KB for the paper's 21 × 21 map, 1.3 MB for 55 × 55).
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

    /// The update factors of the padded nodes `nodes` (whole vectors of 8) for best node
    /// (`p`, `q`), zero below the cutoff, written to `out`.
    #[inline(always)]
    fn factors(
        &self,
        n_pad: usize,
        (p, q): (usize, usize),
        nodes: std::ops::Range<usize>,
        cutoff: f32,
        out: &mut [f32],
    ) {
        let rows = self.rows[q * n_pad..][nodes.clone()].as_chunks::<8>().0;
        let cols = self.cols[p * n_pad..][nodes].as_chunks::<8>().0;
        for ((h, r), c) in out.as_chunks_mut::<8>().0.iter_mut().zip(rows).zip(cols) {
            *h = cut(std::array::from_fn(|k| r[k] * c[k]), cutoff);
        }
    }
}

/// The map's blocks one thread applies the batches to, and scores samples on.
struct Part<'a> {
    xs: &'a [f32],
    nx: usize,
    cutoff: f32,
    /// The padded node count of the whole map.
    n_pad: usize,
    /// The thread's blocks (local block `i` is the map's block `own[i]`).
    bl: Blocked,
    own: Vec<usize>,
    /// The thread's index on the board.
    me: usize,
    /// Batch k's samples, dimension-major ([`transpose`]), in `tiles[k % 3]`: written when
    /// the batch is scored (two steps ahead), read by [`kernels::dots`] then, and by
    /// [`kernels::apply`] when it is applied.
    tiles: [Vec<f32>; 3],
    /// a of each block (the factor of m in the batch's update).
    keep: Vec<[f32; LANES]>,
    /// c₀ … c_BATCH of each block (the factors of the samples).
    coef: Vec<[f32; LANES]>,
    /// Whether any node of the block moves in this batch.
    moved: Vec<bool>,
}

impl<'a> Part<'a> {
    /// Thread `me`'s part: the map's blocks `own` of the centred node-major `nodes`.
    fn new(
        xs: &'a [f32],
        dim: usize,
        cfg: &TrainConfig,
        cutoff: f32,
        nodes: &[f32],
        (me, own): (usize, Vec<usize>),
    ) -> Part<'a> {
        let n_map = cfg.nx * cfg.ny;
        let mut vectors = Vec::new();
        for &b in &own {
            vectors.extend_from_slice(&nodes[b * LANES * dim..((b + 1) * LANES).min(n_map) * dim]);
        }
        // Only the map's last block can be partial, and it is its part's last block.
        let bl = Blocked::from_node_major(&vectors, dim, &vec![0f32; dim]);
        let n_own = own.len();
        Part {
            xs,
            nx: cfg.nx,
            cutoff,
            n_pad: n_map.div_ceil(LANES) * LANES,
            bl,
            own,
            me,
            tiles: std::array::from_fn(|_| vec![0f32; dim * BATCH]),
            keep: vec![[1.0; LANES]; n_own],
            coef: vec![[0.0; LANES]; n_own * BATCH],
            moved: vec![false; n_own],
        }
    }

    /// Puts the exact norms of the part's blocks on the board (the chooser's formula drifts
    /// by rounding).
    fn publish_norms(&mut self, board: &Board) {
        for lb in 0..self.own.len() {
            self.bl.refresh_norms(lb);
            // SAFETY: the norms row is read only after the next barrier, and was last read
            // before the one before (`run`); each thread writes its own blocks.
            unsafe { board.put(Board::NORMS, self.me, lb, self.bl.block_norm(lb)) };
        }
    }

    /// Scores the `n` samples of batch `k` (in `tiles`) on the part's block `lb`: their dot
    /// products go to set k mod 2 of the board.
    fn score_block(&self, lb: usize, k: usize, n: usize, board: &Board) {
        let (set, mut out) = (k % 2, [[[0f32; LANES]; 1]; BATCH]);
        self.bl.dots::<BATCH, 1>(lb, &self.tiles[k % 3], &mut out);
        for (j, o) in out.iter().enumerate().take(n) {
            // SAFETY: the set is read only after the next barrier, and was last read before
            // the one before (`run`); each thread writes its own blocks.
            unsafe { board.put(Board::dots_row(set, j), self.me, lb, &o[0]) };
        }
    }

    /// Scores `batch`, the epoch's batch `k`, on all of the part's blocks, to set k mod 2 of
    /// the board.
    fn score(&mut self, k: usize, batch: &[u32], board: &Board) {
        transpose(self.xs, batch, &mut self.tiles[k % 3]);
        for lb in 0..self.own.len() {
            self.score_block(lb, k, batch.len(), board);
        }
    }

    /// Each block's update for a batch whose samples' best nodes are `bmus`: after
    /// m ← (1 − hᵢ)·m + hᵢ·xᵢ for i = 0 … r − 1, m = a·m + Σᵢ cᵢ·xᵢ with a = Πᵢ(1 − hᵢ) and
    /// cᵢ = hᵢ·Π_{l>i}(1 − h_l). The factors h are the chooser's, from the same images.
    fn coefficients(&mut self, bmus: &[u32], e: &Epoch) {
        let (nx, n_pad, cutoff) = (self.nx, self.n_pad, self.cutoff);
        for (lb, &b) in self.own.iter().enumerate() {
            let mut p = [1f32; LANES];
            let mut moved = false;
            for (i, &bmu) in bmus.iter().enumerate().rev() {
                let at = (bmu as usize % nx, bmu as usize / nx);
                let mut h = [0f32; LANES];
                e.factors(n_pad, at, b * LANES..(b + 1) * LANES, cutoff, &mut h);
                moved |= h.iter().any(|&v| v > 0.0);
                self.coef[lb * BATCH + i] = std::array::from_fn(|k| h[k] * p[k]);
                p = std::array::from_fn(|k| p[k] * (1.0 - h[k]));
            }
            self.keep[lb] = p;
            self.moved[lb] = moved;
        }
    }

    /// Applies batch `k` (`r` samples, transposed when it was scored) to the part's blocks;
    /// with `ahead`, batch k + 2's samples, scores those on each block once it is updated.
    fn apply(&mut self, k: usize, r: usize, ahead: Option<&[u32]>, board: &Board) {
        if let Some(samples) = ahead {
            transpose(self.xs, samples, &mut self.tiles[(k + 2) % 3]);
            let first = Board::dots_row(k % 2, 0);
            board.prepare(first..first + samples.len(), self.me, self.own.len());
        }
        for lb in 0..self.own.len() {
            if self.moved[lb] {
                let block = self.bl.block_mut(lb);
                let coef = &self.coef[lb * BATCH..lb * BATCH + r];
                kernels::apply(block, &self.keep[lb], coef, &self.tiles[k % 3], BATCH);
            }
            if let Some(samples) = ahead {
                self.score_block(lb, k + 2, samples.len(), board);
            }
        }
    }
}

/// The lead thread's choice of each batch's best nodes, over the whole map, without
/// touching the model vectors.
struct Chooser<'a> {
    xs: &'a [f32],
    /// ‖x‖² of every sample.
    xx: &'a [f32],
    dim: usize,
    nx: usize,
    ny: usize,
    cutoff: f32,
    /// ‖m‖² of every padded node (+∞ for padding), updated by formula between the exact
    /// values the board brings at the start of each epoch.
    norms: Vec<f32>,
    /// x·m of each sample of the batch with every padded node (a row per sample).
    dots: Vec<f32>,
    /// The update factors of each sample of the last two batches (by parity) per padded
    /// node (a row per sample, valid over the sample's span).
    h: [Vec<f32>; 2],
    /// The nodes where each row of `h` is valid: the sample's rows in reach.
    spans: [[(usize, usize); BATCH]; 2],
}

impl<'a> Chooser<'a> {
    fn new(
        xs: &'a [f32],
        xx: &'a [f32],
        dim: usize,
        cfg: &TrainConfig,
        cutoff: f32,
    ) -> Chooser<'a> {
        let n_pad = (cfg.nx * cfg.ny).div_ceil(LANES) * LANES;
        Chooser {
            xs,
            xx,
            dim,
            nx: cfg.nx,
            ny: cfg.ny,
            cutoff,
            norms: vec![f32::INFINITY; n_pad],
            dots: vec![0f32; BATCH * n_pad],
            h: [vec![0f32; BATCH * n_pad], vec![0f32; BATCH * n_pad]],
            spans: [[(0, 0); BATCH]; 2],
        }
    }

    /// Takes the norms of the whole map from the board.
    fn read_norms(&mut self, board: &Board) {
        // SAFETY: the row is written again only at the end of the next epoch, after barriers
        // that the other thread passes only once this one is done here (`run`).
        unsafe { board.read(Board::NORMS, &mut self.norms) };
    }

    /// The best node of each sample of batch `k`, and its update factors. The batch's dot
    /// products come from set k mod 2 of the board, scored on the map before batch k − 1
    /// (`prev`; for the epoch's first batch, on the map as it is). Sample i's update
    /// m' = (1 − h)·m + h·xᵢ turns a later sample's dot product into
    /// x·m' = (1 − h)·x·m + h·x·xᵢ and the norm into
    /// ‖m'‖² = (1 − h)²‖m‖² + 2h(1 − h)·xᵢ·m + h²‖xᵢ‖², so that each sample is scored on the
    /// map as the samples before it left it (exact in real arithmetic): the dot products are
    /// carried through batch k − 1's updates, then through those of the samples before it in
    /// batch k.
    fn choose(
        &mut self,
        k: usize,
        batch: &[u32],
        prev: Option<&[u32]>,
        board: &Board,
        e: &Epoch,
    ) -> [u32; LANES] {
        let n_pad = self.norms.len();
        let (cur, old) = (k % 2, 1 - k % 2);
        let r = batch.len();
        for j in 0..r {
            // SAFETY: the set is written again only after the next barrier (`run`).
            unsafe {
                board.read(
                    Board::dots_row(cur, j),
                    &mut self.dots[j * n_pad..(j + 1) * n_pad],
                )
            };
        }
        let (xs, dim) = (self.xs, self.dim);
        let sample = |s: u32| &xs[s as usize * dim..][..dim];
        if let Some(prev) = prev {
            for (j, d) in self.dots.chunks_exact_mut(n_pad).take(r).enumerate() {
                for (i, &s) in prev.iter().enumerate() {
                    let g = dot(sample(batch[j]), sample(s));
                    let (lo, hi) = self.spans[old][i];
                    carry(
                        &mut d[lo..hi],
                        &self.h[old][i * n_pad + lo..i * n_pad + hi],
                        g,
                    );
                }
            }
        }
        let mut gram = [[0f32; BATCH]; BATCH];
        for j in 1..r {
            for i in 0..j {
                gram[j][i] = dot(sample(batch[j]), sample(batch[i]));
            }
        }
        let mut bmus = [0u32; LANES];
        for (i, &s) in batch.iter().enumerate() {
            let bmu = best_of(&self.norms, &self.dots[i * n_pad..(i + 1) * n_pad]);
            bmus[i] = bmu;
            let (lo, hi) = self.factors(cur, i, bmu as usize, e);
            let h = &self.h[cur][i * n_pad + lo..i * n_pad + hi];
            let (done, later) = self.dots.split_at_mut((i + 1) * n_pad);
            let xx = self.xx[s as usize];
            let di = &done[i * n_pad + lo..i * n_pad + hi];
            for ((n, &h), &d) in self.norms[lo..hi].iter_mut().zip(h).zip(di) {
                let c = 1.0 - h;
                *n = fmadd(c * c, *n, fmadd(2.0 * h * c, d, h * h * xx));
            }
            for (dj, g) in later.chunks_exact_mut(n_pad).zip(&gram[i + 1..r]) {
                carry(&mut dj[lo..hi], h, g[i]);
            }
        }
        bmus
    }

    /// Writes the factors h = α·g(row distance)·g(column distance) around `bmu` of sample
    /// `i` of a batch of parity `cur` (zero below the cutoff) to its row of `h`, over the
    /// rows in reach widened to whole vectors of 8 (the nodes added lie in rows out of reach,
    /// so their factors are zero); returns those nodes.
    fn factors(&mut self, cur: usize, i: usize, bmu: usize, e: &Epoch) -> (usize, usize) {
        let (nx, n_pad) = (self.nx, self.norms.len());
        let (p, q) = (bmu % nx, bmu / nx);
        let (j_lo, j_hi) = (q.saturating_sub(e.reach), (q + e.reach + 1).min(self.ny));
        let (lo, hi) = (
            j_lo * nx / 8 * 8,
            (j_hi * nx).next_multiple_of(8).min(n_pad),
        );
        let h = &mut self.h[cur][i * n_pad + lo..i * n_pad + hi];
        e.factors(n_pad, (p, q), lo..hi, self.cutoff, h);
        self.spans[cur][i] = (lo, hi);
        (lo, hi)
    }
}

/// Samples `batch` of `xs` dimension-major for the kernels, `out[d * BATCH + i]` (zero past
/// the batch's samples; [`BATCH`] is the BMU kernel's tile).
fn transpose(xs: &[f32], batch: &[u32], out: &mut [f32]) {
    let dim = out.len() / BATCH;
    if batch.len() < BATCH {
        out.fill(0.0);
    }
    for (i, &s) in batch.iter().enumerate() {
        for (d, &v) in xs[s as usize * dim..][..dim].iter().enumerate() {
            out[d * BATCH + i] = v;
        }
    }
}

/// Carries dot products `d` with the map through one update with factors `h` by a sample
/// whose dot product with theirs is `g`: d ← (1 − h)·d + h·g.
#[inline(always)]
fn carry(d: &mut [f32], h: &[f32], g: f32) {
    for (v, &h) in d.iter_mut().zip(h) {
        *v = fmadd(1.0 - h, *v, h * g);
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

/// Runs every epoch on `part`, choosing the best nodes too if it has the `chooser` (the
/// lead thread). `sync` is the barrier between the threads (true alone; false when the
/// other has left); `epoch_done(t)` is asked after every epoch, in place of the barrier,
/// whether to go on.
///
/// Step k of an epoch: the lead chooses batch k + 1 (from the dot products scored on the
/// map before batch k, and batch k's factors), while both threads apply batch k (whose best
/// nodes the lead put on the board in step k − 1) to their blocks and score batch k + 2 on
/// them; then the barrier. The board's protocol: each value is written by one thread, read
/// only after the barrier that follows, and written again only after the next barrier, which
/// the readers pass only once they are done with it (sets and best nodes alternate by the
/// batch's parity).
fn run(
    part: &mut Part,
    mut chooser: Option<&mut Chooser>,
    board: &Board,
    cfg: &TrainConfig,
    sync: &mut dyn FnMut() -> bool,
    epoch_done: &mut dyn FnMut(usize) -> bool,
) -> Result<(), SomError> {
    let n = part.xs.len() / part.bl.dim;
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = SplitMix64::new(cfg.seed);
    let n_batches = n.div_ceil(BATCH);
    // The positions in `order` of the epoch's batch k.
    let batch = |k: usize| k * BATCH..((k + 1) * BATCH).min(n);
    let mut barrier = || {
        if sync() {
            Ok(())
        } else {
            Err(SomError::Cancelled)
        }
    };
    part.publish_norms(board);
    barrier()?;
    if let Some(c) = chooser.as_deref_mut() {
        c.read_norms(board);
    }
    for t in 0..cfg.epochs {
        for i in (1..n).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let e = Epoch::new(t, cfg, part.cutoff, part.n_pad);
        for k in 0..n_batches.min(2) {
            part.score(k, &order[batch(k)], board);
        }
        barrier()?;
        if let Some(c) = chooser.as_deref_mut() {
            let bmus = c.choose(0, &order[batch(0)], None, board, &e);
            // SAFETY: read by the other thread only after the next barrier.
            unsafe { board.put(Board::bmus_row(0), 0, 0, &bmus.map(f32::from_bits)) };
        }
        for k in 0..n_batches {
            barrier()?;
            if let Some(c) = chooser.as_deref_mut().filter(|_| k + 1 < n_batches) {
                let prev = &order[batch(k)];
                let bmus = c.choose(k + 1, &order[batch(k + 1)], Some(prev), board, &e);
                // SAFETY: read only after the next barrier; the other thread read the
                // previous values of this row before the last one.
                unsafe {
                    board.put(
                        Board::bmus_row((k + 1) % 2),
                        0,
                        0,
                        &bmus.map(f32::from_bits),
                    )
                };
            }
            let range = batch(k);
            // SAFETY: written again only after the next barrier.
            let bmus = unsafe { board.get(Board::bmus_row(k % 2), 0, 0) }.map(f32::to_bits);
            part.coefficients(&bmus[..range.len()], &e);
            let ahead = (k + 2 < n_batches).then(|| &order[batch(k + 2)]);
            part.apply(k, range.len(), ahead, board);
        }
        part.publish_norms(board);
        if !epoch_done(t) {
            return Err(SomError::Cancelled);
        }
        if let Some(c) = chooser.as_deref_mut() {
            c.read_norms(board);
        }
    }
    Ok(())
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
    let owners: Vec<Vec<usize>> = if two {
        let (lead, rest) = (0..n_blocks).partition(|b| b % LEAD_EVERY == 0);
        vec![lead, rest]
    } else {
        vec![(0..n_blocks).collect()]
    };
    let board = Board::new(&owners);
    let mut parts: Vec<Part> = owners
        .into_iter()
        .enumerate()
        .map(|(me, own)| Part::new(xs, dim, cfg, cutoff, init, (me, own)))
        .collect();
    let mut chooser = Chooser::new(xs, &xx, dim, cfg, cutoff);
    let mut done = |t: usize| progress(t + 1, cfg.epochs);
    if let [part] = parts.as_mut_slice() {
        run(
            part,
            Some(&mut chooser),
            &board,
            cfg,
            &mut || true,
            &mut done,
        )?;
    } else {
        let exchange = Exchange::new();
        let (first, second) = parts.split_at_mut(1);
        std::thread::scope(|scope| -> Result<(), SomError> {
            let board = &board;
            let helper = scope.spawn(|| {
                let side = Side::new(&exchange, 1);
                let mut sync = || side.swap(0).is_some();
                // The epoch's last barrier carries whether the lead goes on.
                let mut epoch_done = |_| side.swap(0).is_some_and(|go| go == 1);
                run(&mut second[0], None, board, cfg, &mut sync, &mut epoch_done)
            });
            let side = Side::new(&exchange, 0);
            let mut sync = || side.swap(0).is_some();
            let mut epoch_done = |t| {
                let go = done(t);
                side.swap(u64::from(go)).is_some() && go
            };
            let result = run(
                &mut first[0],
                Some(&mut chooser),
                board,
                cfg,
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
            let n = part.own[i / LANES] * LANES + i % LANES;
            nodes[n * dim..(n + 1) * dim].copy_from_slice(v);
        }
    }
    Ok(nodes)
}

#[cfg(test)]
mod tests;
