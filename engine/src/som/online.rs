//! The paper's online SOM: every epoch visits all samples in a seeded shuffled order, finds
//! each one's best node and moves the nodes around it. Each update reads and writes most of
//! the map (the paper's σ is wide), so the map's node blocks are dealt to two [`Part`]s
//! trained by two threads in lockstep: each updates its nodes and scores the next sample on
//! them, then the two parts' best nodes are exchanged (one barrier per sample). Every node
//! sees the same operations in the same order as with one thread, so the result is
//! bit-identical whatever the number of threads.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use super::{SomError, SplitMix64, TrainConfig, alpha, gaussian_table};
use crate::bmu::{Blocked, LANES, kernels};

/// Blocks below which the map is trained by one thread: the barrier would cost more than
/// the half of the work it saves.
const SPLIT_MIN_BLOCKS: usize = 4;

/// A part's best node for a sample: (score ‖m‖² − 2x·m, global node id), `None` when no
/// score of the part is comparable.
type Best = (f32, Option<u32>);

/// The lexicographic minimum of (score, node id), as one scan over the whole map finds it.
fn better(a: Best, b: Best) -> Best {
    match (a.1, b.1) {
        (None, _) => b,
        (_, None) => a,
        (Some(ia), Some(ib)) => {
            if b.0 < a.0 || (b.0 == a.0 && ib < ia) {
                b
            } else {
                a
            }
        }
    }
}

/// What every part needs to know of an epoch: α, the Gaussian table and the rows in reach.
struct Epoch {
    a: f32,
    g: Vec<f32>,
    reach: usize,
}

impl Epoch {
    fn new(t: usize, cfg: &TrainConfig, cutoff: f32) -> Epoch {
        let a = alpha(t, cfg.epochs);
        let g: Vec<f32> = gaussian_table(
            cfg.cooling.sigma(t, cfg.epochs, cfg.nx, cfg.ny),
            cfg.nx.max(cfg.ny),
        )
        .into_iter()
        .map(|v| v as f32)
        .collect();
        // Rows farther than `reach` from the best node get factors below the cutoff.
        let reach = g.iter().rposition(|&v| a * v >= cutoff).unwrap_or(0);
        Epoch { a, g, reach }
    }
}

/// Every `stride`-th node block of the map from block `me`, trained by one thread. Blocks
/// are dealt out in turn rather than in halves, so that each thread holds about half of the
/// blocks near any best node: a narrow neighbourhood is then split between the threads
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
    /// Update factors of the current sample per node of the whole map (padded to whole
    /// blocks); zero between samples.
    h: Vec<f32>,
    /// g(|i − column of the best node|) for every column i of the map (scratch).
    g_col: Vec<f32>,
    /// x·m of the current sample with every node of the part.
    dots: Vec<f32>,
    dots_next: Vec<f32>,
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
        let mut own = Vec::new();
        for b in (me..n_map.div_ceil(LANES)).step_by(stride) {
            own.extend_from_slice(&nodes[b * LANES * dim..((b + 1) * LANES).min(n_map) * dim]);
        }
        // Only the map's last block can be partial, and it is its part's last block.
        let bl = Blocked::from_node_major(&own, dim, &vec![0f32; dim]);
        let padded = bl.n_blocks * LANES;
        Part {
            xs,
            xx,
            nx: cfg.nx,
            ny: cfg.ny,
            cutoff,
            bl,
            me,
            stride,
            h: vec![0f32; n_map.div_ceil(LANES) * LANES],
            g_col: vec![0f32; cfg.nx],
            dots: vec![0f32; padded],
            dots_next: vec![0f32; padded],
        }
    }

    fn sample(&self, s: u32) -> &'a [f32] {
        let dim = self.bl.dim;
        &self.xs[s as usize * dim..(s as usize + 1) * dim]
    }

    /// The map's id of the part's node `i`.
    fn global(&self, i: usize) -> usize {
        ((i / LANES) * self.stride + self.me) * LANES + i % LANES
    }

    /// The first of the part's blocks that is the map's block `b` or after it.
    fn local_block(&self, b: usize) -> usize {
        b.saturating_sub(self.me)
            .div_ceil(self.stride)
            .min(self.bl.n_blocks)
    }

    fn best(&self, dots: &[f32]) -> Best {
        let (score, id) = self.bl.best_from_dots(dots);
        (score, id.map(|i| self.global(i as usize) as u32))
    }

    /// The first sample of an epoch: its dot products with every node of the part, and the
    /// part's best node.
    fn start(&mut self, s: u32) -> Best {
        let x = self.sample(s);
        self.bl.dots_range(x, 0, self.bl.n_blocks, &mut self.dots);
        self.best(&self.dots)
    }

    /// Moves the part's nodes towards sample `s` around best node `bmu`, scoring `next` on
    /// the moved vectors while they are in registers (the map does not fit in L1: this saves
    /// a third of the traffic); returns `next`'s best node in the part.
    fn step(&mut self, s: u32, next: Option<u32>, bmu: usize, e: &Epoch) -> Best {
        let x = self.sample(s);
        let xn = next.map(|n| self.sample(n));
        let nx = self.nx;
        let (p, q) = (bmu % nx, bmu / nx);
        let (j_lo, j_hi) = (q.saturating_sub(e.reach), (q + e.reach + 1).min(self.ny));
        // The map's nodes in reach, and the part's blocks holding them.
        let (lo, hi) = (j_lo * nx, j_hi * nx);
        let (b_lo, b_hi) = (
            self.local_block(lo / LANES),
            self.local_block(hi.div_ceil(LANES)),
        );
        // h = α·g(row distance)·g(column distance) over the rows in reach of the whole map
        // (a few hundred products, row by row: cheaper than finding each node's row).
        for (i, g) in self.g_col.iter_mut().enumerate() {
            *g = e.g[i.abs_diff(p)];
        }
        for (j, row) in (j_lo..j_hi).zip(self.h[lo..hi].chunks_exact_mut(nx)) {
            let g_row = e.a * e.g[j.abs_diff(q)];
            for (h, &g) in row.iter_mut().zip(&self.g_col) {
                let v = g_row * g;
                *h = if v >= self.cutoff { v } else { 0.0 };
            }
        }
        if let Some(xn) = xn {
            self.bl.dots_range(xn, 0, b_lo, &mut self.dots_next);
        }
        for b in b_lo..b_hi {
            let g = self.global(b * LANES);
            let hb: &[f32; LANES] = self.h[g..g + LANES].try_into().unwrap();
            if hb.iter().any(|&v| v > 0.0) {
                update_norms(&mut self.bl, b, hb, &self.dots, self.xx[s as usize]);
                match xn {
                    Some(xn) => {
                        let o = &mut self.dots_next.as_chunks_mut::<LANES>().0[b];
                        update_dots(&mut self.bl, b, hb, x, xn, o);
                    }
                    None => update_block(&mut self.bl, b, hb, x),
                }
            } else if let Some(xn) = xn {
                self.bl.dots_range(xn, b, b + 1, &mut self.dots_next);
            }
        }
        if let Some(xn) = xn {
            self.bl
                .dots_range(xn, b_hi, self.bl.n_blocks, &mut self.dots_next);
        }
        self.h[lo..hi].fill(0.0);
        std::mem::swap(&mut self.dots, &mut self.dots_next);
        match next {
            Some(_) => self.best(&self.dots),
            None => (f32::INFINITY, None),
        }
    }

    /// Recomputes the norms, whose formula updates drift by rounding.
    fn end_epoch(&mut self) {
        for b in 0..self.bl.n_blocks {
            self.bl.refresh_norms(b);
        }
    }
}

/// Runs every epoch on `part`. `combine` turns the part's best node into the whole map's
/// (the identity for a single part); `epoch_done(t)` is asked after every epoch whether to
/// go on.
fn run(
    part: &mut Part,
    cfg: &TrainConfig,
    cutoff: f32,
    combine: &mut dyn FnMut(Best) -> Best,
    epoch_done: &mut dyn FnMut(usize) -> bool,
) -> Result<(), SomError> {
    let mut order: Vec<u32> = (0..part.xx.len() as u32).collect();
    let mut rng = SplitMix64::new(cfg.seed);
    for t in 0..cfg.epochs {
        for i in (1..order.len()).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let e = Epoch::new(t, cfg, cutoff);
        let mut best = combine(part.start(order[0]));
        for (pos, &s) in order.iter().enumerate() {
            let next = order.get(pos + 1).copied();
            let bmu = best.1.unwrap_or(0) as usize;
            let found = part.step(s, next, bmu, &e);
            if next.is_some() {
                best = combine(found);
            }
        }
        part.end_epoch();
        if !epoch_done(t) {
            return Err(SomError::Cancelled);
        }
    }
    Ok(())
}

/// Two threads' meeting point: each publishes its part's best node for step k and waits for
/// the other's. Slots alternate by step parity, so a thread that runs ahead cannot overwrite
/// a value its partner has not read yet.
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

fn encode(b: Best) -> u64 {
    (u64::from(b.0.to_bits()) << 32) | u64::from(b.1.unwrap_or(u32::MAX))
}

fn decode(v: u64) -> Best {
    let id = v as u32;
    (
        f32::from_bits((v >> 32) as u32),
        (id != u32::MAX).then_some(id),
    )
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
    let xx: Vec<f32> = xs
        .chunks_exact(dim)
        .map(|x| x.iter().fold(0.0, |a, &v| crate::bmu::fmadd(v, v, a)))
        .collect();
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
    let mut done = |t: usize| progress(t + 1, cfg.epochs);
    if let [part] = parts.as_mut_slice() {
        run(part, cfg, cutoff, &mut |b| b, &mut done)?;
    } else {
        let exchange = Exchange::new();
        let (first, second) = parts.split_at_mut(1);
        std::thread::scope(|scope| -> Result<(), SomError> {
            let helper = scope.spawn(|| {
                let side = Side::new(&exchange, 1);
                // The map's odd blocks; `better` breaks ties by the map's node ids.
                let mut combine =
                    |b: Best| side.swap(encode(b)).map_or(b, |v| better(decode(v), b));
                // The epoch's last exchange carries whether the first thread goes on.
                let mut epoch_done = |_| side.swap(0).is_some_and(|go| go == 1);
                run(&mut second[0], cfg, cutoff, &mut combine, &mut epoch_done)
            });
            let side = Side::new(&exchange, 0);
            let mut combine = |b: Best| side.swap(encode(b)).map_or(b, |v| better(b, decode(v)));
            let mut epoch_done = |t| {
                let go = done(t);
                side.swap(u64::from(go)).is_some() && go
            };
            let result = run(&mut first[0], cfg, cutoff, &mut combine, &mut epoch_done);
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
            let n = part.global(i);
            nodes[n * dim..(n + 1) * dim].copy_from_slice(v);
        }
    }
    Ok(nodes)
}

/// m += h·(x − m) for the nodes of block `b` (h = 0 leaves a node bit-for-bit unchanged).
#[inline(never)]
fn update_block(bl: &mut Blocked, b: usize, h: &[f32; LANES], x: &[f32]) {
    let stride = bl.dim * LANES;
    kernels::update_block(&mut bl.data[b * stride..(b + 1) * stride], h, x);
}

/// [`update_block`], writing to `out` the dot products of the next sample `xn` with the
/// updated vectors of block `b` (summed in four partial sums over d mod 4).
#[inline(never)]
fn update_dots(
    bl: &mut Blocked,
    b: usize,
    h: &[f32; LANES],
    x: &[f32],
    xn: &[f32],
    out: &mut [f32; LANES],
) {
    let stride = bl.dim * LANES;
    kernels::update_dots(&mut bl.data[b * stride..(b + 1) * stride], h, x, xn, out);
}

/// The norms of block `b` after [`update_block`], from the norms and dot products x·m
/// before it: ‖m + h(x − m)‖² = (1−h)²‖m‖² + 2h(1−h)·x·m + h²‖x‖². Exact in real
/// arithmetic; the rounding drift is reset by recomputing all norms every epoch.
#[inline]
fn update_norms(bl: &mut Blocked, b: usize, h: &[f32; LANES], dots: &[f32], xx: f32) {
    use crate::bmu::fmadd;
    // In place over the real nodes (padding keeps +∞).
    let real = (bl.n_nodes - b * LANES).min(LANES);
    let norms = &mut bl.norms[b * LANES..b * LANES + real];
    for ((n, &d), &hk) in norms.iter_mut().zip(&dots[b * LANES..]).zip(h) {
        let c = 1.0 - hk;
        *n = fmadd(c * c, *n, fmadd(2.0 * hk * c, d, hk * hk * xx));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values in [-2, 2) from a seeded generator, some factors exactly 0.
    fn values(n: usize, seed: u64) -> Vec<f32> {
        let mut rng = SplitMix64::new(seed);
        (0..n)
            .map(|_| (rng.below(1 << 20) as f32 / (1 << 18) as f32) - 2.0)
            .collect()
    }

    #[test]
    fn update_kernels_match_the_portable_ones_bit_for_bit() {
        for dim in [1usize, 3, 4, 7, 57, 61] {
            let data = values(dim * LANES, dim as u64);
            let x = values(dim, 100 + dim as u64);
            let xn = values(dim, 200 + dim as u64);
            let h: [f32; LANES] = std::array::from_fn(|k| {
                if k % 5 == 0 {
                    0.0
                } else {
                    (k as f32 * 0.37).fract()
                }
            });
            let mut nodes = vec![0f32; dim * LANES];
            // Blocked::from_node_major with a zero centre keeps the values as they are.
            for (n, v) in nodes.chunks_exact_mut(dim).enumerate() {
                for d in 0..dim {
                    v[d] = data[d * LANES + n];
                }
            }
            let fresh = || Blocked::from_node_major(&nodes, dim, &vec![0f32; dim]);

            let mut bl = fresh();
            update_block(&mut bl, 0, &h, &x);
            let mut want = data.clone();
            crate::bmu::portable::update_block(&mut want, &h, &x);
            assert!(
                bl.data
                    .iter()
                    .zip(&want)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );

            let mut bl = fresh();
            let mut out = [0f32; LANES];
            update_dots(&mut bl, 0, &h, &x, &xn, &mut out);
            let mut want = data.clone();
            let mut want_out = [0f32; LANES];
            crate::bmu::portable::update_dots(&mut want, &h, &x, &xn, &mut want_out);
            assert!(
                bl.data
                    .iter()
                    .zip(&want)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
            assert!(
                out.iter()
                    .zip(&want_out)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
            // h = 0 leaves a node as it was.
            for d in 0..dim {
                assert_eq!(bl.data[d * LANES].to_bits(), data[d * LANES].to_bits());
            }
        }
    }
}
