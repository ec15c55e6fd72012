//! Self-organizing map: the grid of model vectors, its trainers and its quality figures.
//!
//! Two trainers share the paper's neighbourhood schedule σ(t) = max(0.5, 0.25·(nx+ny)·(1 −
//! t/n_t)):
//! - [`Trainer::Online`], the paper's: every epoch visits all samples in a seeded shuffled
//!   order, moves the nodes around each sample's best-matching unit (p, q) by
//!   α(t)·exp(−((i−p)² + (j−q)²) / 2σ(t)²)·(x − m_ij), α(t) = max(0.01, 0.8·(1 − t/n_t)).
//! - [`Trainer::Batch`], the batch SOM: every epoch assigns all samples to their BMUs (in
//!   parallel) and sets each node to the Gaussian-weighted mean of the samples around it.
//!
//! Both work in coordinates centred on the sample mean (the updates are translation
//! invariant; it keeps the BMU ranking formula ‖m‖² − 2x·m accurate) and are deterministic
//! for a given seed, whatever the number of threads.

use rayon::prelude::*;
use thiserror::Error;

use crate::bmu::BmuSearcher;
use crate::map::Map;

mod batch;
mod online;
mod schedule;

use batch::train_batch;
use online::train_online;
pub use schedule::Cooling;

/// Which training algorithm to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Trainer {
    /// The paper's sequential SOM (one update per sample).
    Online,
    /// The batch SOM (one update per epoch), parallel over samples: the default (see
    /// [`TrainConfig::for_samples`]).
    #[default]
    Batch,
}

impl Trainer {
    /// Both trainers, the default first.
    pub const ALL: [Trainer; 2] = [Trainer::Batch, Trainer::Online];

    /// Epochs of a training with this trainer unless asked otherwise: [`ONLINE_EPOCHS`] or
    /// [`BATCH_EPOCHS`].
    pub fn default_epochs(self) -> usize {
        match self {
            Trainer::Online => ONLINE_EPOCHS,
            Trainer::Batch => BATCH_EPOCHS,
        }
    }

    /// The σ schedule of this trainer: the paper's linear one for the online trainer,
    /// [`Cooling::Geometric`] for the batch one.
    pub fn default_cooling(self) -> Cooling {
        match self {
            Trainer::Online => Cooling::Linear,
            Trainer::Batch => Cooling::Geometric,
        }
    }

    /// The one name of a trainer, in flags, config files, generation records and messages:
    /// `online` or `batch`.
    pub fn name(self) -> &'static str {
        match self {
            Trainer::Online => "online",
            Trainer::Batch => "batch",
        }
    }
}

impl std::fmt::Display for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Trainer {
    type Err = String;

    /// Parses a [`Trainer::name`].
    fn from_str(s: &str) -> Result<Trainer, String> {
        Trainer::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| format!("unknown trainer `{s}`: expected batch or online"))
    }
}

/// Epochs (n_t) of an online training unless asked otherwise: the paper's 1000.
pub const ONLINE_EPOCHS: usize = 1000;

/// Epochs of a batch training unless asked otherwise. With [`Cooling::Geometric`], 60 epochs
/// gave held-out retrieval figures within the folds' noise of 1000 linear epochs (the
/// previous default; no figure lower by more than 0.005, no worst fold lower) on the shared
/// takes and on two labelled synthetic archives, and a quantisation error within 1 % on the
/// 80 k-frame mixed archive, at 1/16 of the time; 40 epochs were as good on average but with
/// a worse worst fold (`cargo bench --bench eval -- --heldout --epochs ...`,
/// docs/notes/issue-14.md).
pub const BATCH_EPOCHS: usize = 60;

/// The model vectors a training starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Init {
    /// All zero, as in the paper. Online trainer only: a batch update keeps identical
    /// nodes identical, so the batch trainer refuses it ([`SomError::ZeroInitBatch`]).
    Zero,
    /// The sample mean plus a regular grid in the plane of the first two principal
    /// components: node (i, j) = μ + a_i·√λ₁·v₁ + b_j·√λ₂·v₂ with a_i running linearly from
    /// −2 to +2 over i = 0..nx−1 and b_j likewise over j, i.e. the grid spans ±2 standard
    /// deviations along PC1 (x) and PC2 (y). The components come from deterministic power
    /// iteration on the covariance, with their sign fixed (largest component positive).
    #[default]
    Pca,
}

/// Everything a training needs besides the samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainConfig {
    pub nx: usize,
    pub ny: usize,
    /// n_t, the number of epochs (passes over the samples). 0 returns the initial map.
    pub epochs: usize,
    pub trainer: Trainer,
    /// How σ cools over the epochs.
    pub cooling: Cooling,
    pub init: Init,
    /// Seeds the online trainer's shuffles.
    pub seed: u64,
}

impl TrainConfig {
    /// The defaults for `n_samples` samples: [`default_grid`], the batch trainer with its
    /// epochs and cooling, PCA initialisation, seed 0 (chosen with `cargo bench --bench
    /// eval`: the batch trainer on about two nodes per sample gave the best content precision
    /// on the labelled takes).
    pub fn for_samples(n_samples: usize) -> TrainConfig {
        TrainConfig::for_trainer(n_samples, Trainer::default())
    }

    /// [`TrainConfig::for_samples`] with `trainer` and its default epochs and cooling.
    pub fn for_trainer(n_samples: usize, trainer: Trainer) -> TrainConfig {
        let (nx, ny) = default_grid(n_samples);
        TrainConfig {
            nx,
            ny,
            epochs: trainer.default_epochs(),
            trainer,
            cooling: trainer.default_cooling(),
            init: Init::Pca,
            seed: 0,
        }
    }
}

/// Nodes per sample of [`default_grid`]: the paper used one; two gave higher content
/// precision and fewer candidate files on the labelled takes (`cargo bench --bench eval`).
pub const NODES_PER_SAMPLE: f64 = 2.0;

/// The default grid for `n` samples: [`grid_for`] with [`NODES_PER_SAMPLE`] (436 → 30 × 29).
pub fn default_grid(n: usize) -> (usize, usize) {
    grid_for(n, NODES_PER_SAMPLE)
}

/// A near-square grid of about `per_sample` nodes per sample, at least 2×2:
/// nx = round(√(n·per_sample)), ny = round(n·per_sample / nx) (436, 1 → 21 × 21, the paper's).
pub fn grid_for(n: usize, per_sample: f64) -> (usize, usize) {
    let nodes = n as f64 * per_sample;
    let nx = (nodes.sqrt().round() as usize).max(2);
    let ny = ((nodes / nx as f64).round() as usize).max(2);
    (nx, ny)
}

/// Why a training could not produce a map.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SomError {
    #[error("no samples to train on")]
    NoSamples,
    #[error("{len} floats are not a whole number of samples of dimension {dim}")]
    DimMismatch { len: usize, dim: usize },
    #[error("bad grid {nx}×{ny}: both sides must be at least 1 and nx·ny must fit in u32")]
    BadGrid { nx: usize, ny: usize },
    #[error("sample {index} has a non-finite component")]
    NonFinite { index: usize },
    #[error(
        "the batch trainer cannot start from a zero map (it would stay collapsed); use PCA initialisation"
    )]
    ZeroInitBatch,
    #[error("training cancelled")]
    Cancelled,
}

/// The learning rate α(t) = max(0.01, 0.8·(1 − t/n_t)) of epoch `t` out of `n_t`.
pub fn alpha(t: usize, n_t: usize) -> f32 {
    (0.8 * (1.0 - t as f64 / n_t as f64)).max(0.01) as f32
}

/// The neighbourhood width σ(t) = max(0.5, 0.25·(nx+ny)·(1 − t/n_t)) of epoch `t` out of
/// `n_t`.
pub fn sigma(t: usize, n_t: usize, nx: usize, ny: usize) -> f32 {
    (0.25 * (nx + ny) as f64 * (1.0 - t as f64 / n_t as f64)).max(0.5) as f32
}

/// Online updates whose factor α·exp(…) is below this are skipped (whole rows of the grid
/// when the row factor α·exp(−(j−q)²/2σ²) already is). A skipped update moves its node by
/// less than 1e-6 of its distance to the sample, a few ulps of an f32 coordinate of order 1.
/// Training is chaotic, so single runs with and without the cutoff can end in different
/// (equally good) maps, but the mean QE over seeds moves by well under the seed-to-seed
/// spread (`cutoff_does_not_change_qe`; measured: 0.2 % against a 3 % spread). It saves
/// little with the paper's wide σ schedule (87 % of the updates remain for 21 × 21).
const ONLINE_CUTOFF: f32 = 1e-6;

/// The batch smoothing kernel is truncated where one axis' factor exp(−d²/2σ²) drops below
/// this.
const BATCH_CUTOFF: f64 = 1e-6;

/// A batch node keeps its vector when its kernel-weighted sample count is below this (no
/// sample lies within the truncated kernel).
const BATCH_MIN_WEIGHT: f64 = 1e-12;

/// Trains a map on `samples` (row-major, `dim` floats each) as `cfg` says. `progress` is
/// called after every epoch with (epochs done, total epochs); returning false cancels the
/// training ([`SomError::Cancelled`]).
pub fn train(
    samples: &[f32],
    dim: usize,
    cfg: &TrainConfig,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Map, SomError> {
    let n = check_samples(samples, dim)?;
    check_grid(cfg.nx, cfg.ny)?;
    if cfg.trainer == Trainer::Batch && cfg.init == Init::Zero {
        return Err(SomError::ZeroInitBatch);
    }
    let mean = mean(samples, dim, n);
    let centered: Vec<f32> = samples
        .chunks_exact(dim)
        .flat_map(|x| x.iter().zip(&mean).map(|(v, m)| v - m))
        .collect();
    let init = initial_centered(&centered, dim, cfg.nx, cfg.ny, cfg.init, &mean);
    let nodes = match cfg.trainer {
        Trainer::Online => {
            train_online(&centered, dim, cfg, &init, &mean, ONLINE_CUTOFF, progress)?
        }
        Trainer::Batch => train_batch(&centered, dim, cfg, init, &mean, progress)?,
    };
    Ok(Map {
        nx: cfg.nx,
        ny: cfg.ny,
        dim,
        nodes,
    })
}

/// The map a training with `init` starts from (what [`train`] with 0 epochs returns).
pub fn initial_map(
    samples: &[f32],
    dim: usize,
    nx: usize,
    ny: usize,
    init: Init,
) -> Result<Map, SomError> {
    let n = check_samples(samples, dim)?;
    check_grid(nx, ny)?;
    let mean = mean(samples, dim, n);
    let centered: Vec<f32> = samples
        .chunks_exact(dim)
        .flat_map(|x| x.iter().zip(&mean).map(|(v, m)| v - m))
        .collect();
    let mut nodes = initial_centered(&centered, dim, nx, ny, init, &mean);
    for v in nodes.chunks_exact_mut(dim) {
        for (c, m) in v.iter_mut().zip(&mean) {
            *c += m;
        }
    }
    Ok(Map { nx, ny, dim, nodes })
}

fn check_samples(samples: &[f32], dim: usize) -> Result<usize, SomError> {
    if dim == 0 || !samples.len().is_multiple_of(dim) {
        return Err(SomError::DimMismatch {
            len: samples.len(),
            dim,
        });
    }
    if samples.is_empty() {
        return Err(SomError::NoSamples);
    }
    if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
        return Err(SomError::NonFinite { index: i / dim });
    }
    Ok(samples.len() / dim)
}

fn check_grid(nx: usize, ny: usize) -> Result<(), SomError> {
    match nx.checked_mul(ny) {
        Some(n) if nx > 0 && ny > 0 && n <= u32::MAX as usize => Ok(()),
        _ => Err(SomError::BadGrid { nx, ny }),
    }
}

fn mean(samples: &[f32], dim: usize, n: usize) -> Vec<f32> {
    let mut acc = vec![0f64; dim];
    for x in samples.chunks_exact(dim) {
        for (a, &v) in acc.iter_mut().zip(x) {
            *a += v as f64;
        }
    }
    acc.iter().map(|a| (a / n as f64) as f32).collect()
}

/// Initial model vectors (node-major) in the centred coordinates of `centered`.
fn initial_centered(
    centered: &[f32],
    dim: usize,
    nx: usize,
    ny: usize,
    init: Init,
    mean: &[f32],
) -> Vec<f32> {
    let n_nodes = nx * ny;
    match init {
        // Zero in the caller's coordinates.
        Init::Zero => (0..n_nodes).flat_map(|_| mean.iter().map(|m| -m)).collect(),
        Init::Pca => {
            let (v1, l1, v2, l2) = principal_plane(centered, dim);
            let span = |i: usize, n: usize| {
                if n < 2 {
                    0.0
                } else {
                    -2.0 + 4.0 * i as f64 / (n - 1) as f64
                }
            };
            let mut nodes = vec![0f32; n_nodes * dim];
            for (id, v) in nodes.chunks_exact_mut(dim).enumerate() {
                let a = span(id % nx, nx) * l1.sqrt();
                let b = span(id / nx, ny) * l2.sqrt();
                for d in 0..dim {
                    v[d] = (a * v1[d] + b * v2[d]) as f32;
                }
            }
            nodes
        }
    }
}

/// The first two principal directions and their variances of centred samples, by power
/// iteration on the covariance (deterministic start, second one kept orthogonal to the
/// first). A direction without variance comes back with λ = 0.
fn principal_plane(centered: &[f32], dim: usize) -> (Vec<f64>, f64, Vec<f64>, f64) {
    let n = (centered.len() / dim) as f64;
    let mut cov = vec![0f64; dim * dim];
    for x in centered.chunks_exact(dim) {
        for a in 0..dim {
            let xa = x[a] as f64;
            let row = &mut cov[a * dim..(a + 1) * dim];
            for (c, &xb) in row.iter_mut().zip(x) {
                *c += xa * xb as f64;
            }
        }
    }
    for c in cov.iter_mut() {
        *c /= n;
    }
    let (v1, l1) = power_iteration(&cov, dim, None);
    let (v2, l2) = power_iteration(&cov, dim, Some(&v1));
    (v1, l1, v2, l2)
}

fn power_iteration(cov: &[f64], dim: usize, ortho: Option<&[f64]>) -> (Vec<f64>, f64) {
    let project = |v: &mut [f64]| {
        if let Some(u) = ortho {
            let p: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
            for (a, b) in v.iter_mut().zip(u) {
                *a -= p * b;
            }
        }
    };
    let normalize = |v: &mut [f64]| -> bool {
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm > 1e-300 {
            v.iter_mut().for_each(|a| *a /= norm);
            true
        } else {
            false
        }
    };
    // A fixed, generic start vector (not orthogonal to anything in particular).
    let mut rng = SplitMix64::new(0x5eed_0f9c);
    let mut v: Vec<f64> = (0..dim).map(|_| rng.unit_f64() + 0.5).collect();
    project(&mut v);
    if !normalize(&mut v) {
        return (vec![0.0; dim], 0.0);
    }
    let mut w = vec![0f64; dim];
    for _ in 0..1000 {
        for (a, wa) in w.iter_mut().enumerate() {
            *wa = cov[a * dim..(a + 1) * dim]
                .iter()
                .zip(&v)
                .map(|(c, x)| c * x)
                .sum();
        }
        project(&mut w);
        if !normalize(&mut w) {
            return (vec![0.0; dim], 0.0);
        }
        let delta: f64 = w.iter().zip(&v).map(|(a, b)| (a - b).abs()).sum();
        std::mem::swap(&mut v, &mut w);
        if delta < 1e-12 {
            break;
        }
    }
    // Rayleigh quotient, and a fixed sign: the largest-magnitude component positive.
    let lambda: f64 = (0..dim)
        .map(|a| {
            v[a] * cov[a * dim..(a + 1) * dim]
                .iter()
                .zip(&v)
                .map(|(c, x)| c * x)
                .sum::<f64>()
        })
        .sum::<f64>()
        .max(0.0);
    let big = v
        .iter()
        .cloned()
        .fold(0.0f64, |m, a| if a.abs() > m.abs() { a } else { m });
    if big < 0.0 {
        v.iter_mut().for_each(|a| *a = -*a);
    }
    (v, lambda)
}

/// Tiny deterministic PRNG (SplitMix64) for the shuffles.
struct SplitMix64(u64);

impl SplitMix64 {
    fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in 0..n (multiply-shift; the bias is below 2⁻³² for any n < 2³²).
    fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    fn unit_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The Gaussian factor per grid distance: `g[d] = exp(−d² / 2σ²)` for d in 0..len.
fn gaussian_table(sigma: f32, len: usize) -> Vec<f64> {
    let s2 = 2.0 * sigma as f64 * sigma as f64;
    (0..len).map(|d| (-((d * d) as f64) / s2).exp()).collect()
}

/// Quantisation error: the mean distance ‖x − m_bmu‖ of `samples` (row-major, `map.dim`
/// floats each) to their best-matching nodes; 0 for no samples.
///
/// # Panics
/// If `samples.len()` is not a multiple of `map.dim`.
pub fn quantization_error(map: &Map, samples: &[f32]) -> f32 {
    if samples.is_empty() {
        return 0.0;
    }
    let (_, dist) = BmuSearcher::new(map).bmus_with_dist(samples);
    (dist.iter().map(|&d| d as f64).sum::<f64>() / dist.len() as f64) as f32
}

/// Topographic error: the share of `samples` whose best and second-best nodes are not
/// 8-neighbours on the grid; 0 for no samples or a map of one node.
///
/// # Panics
/// If `samples.len()` is not a multiple of `map.dim`.
pub fn topographic_error(map: &Map, samples: &[f32]) -> f32 {
    if samples.is_empty() || map.len() < 2 {
        return 0.0;
    }
    let searcher = BmuSearcher::new(map);
    let bad: usize = samples
        .par_chunks(map.dim)
        .filter(|x| {
            let (a, b) = searcher.two_best(x);
            let (ax, ay) = map.coords(a as usize);
            let (bx, by) = map.coords(b as usize);
            ax.abs_diff(bx).max(ay.abs_diff(by)) > 1
        })
        .count();
    bad as f32 / (samples.len() / map.dim) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `k` Gaussian-ish clusters of `per` samples in `dim` dimensions.
    fn clustered(k: usize, per: usize, dim: usize, spread: f32, seed: u64) -> Vec<f32> {
        let mut rng = SplitMix64::new(seed);
        let centers: Vec<f32> = (0..k * dim)
            .map(|_| (rng.unit_f64() as f32 - 0.5) * 4.0)
            .collect();
        let mut out = Vec::with_capacity(k * per * dim);
        for s in 0..k * per {
            let c = &centers[(s % k) * dim..(s % k + 1) * dim];
            for &cd in c {
                let u: f32 = (0..4).map(|_| rng.unit_f64() as f32 - 0.5).sum();
                out.push(cd + spread * u);
            }
        }
        out
    }

    fn cfg(nx: usize, ny: usize, epochs: usize, trainer: Trainer, init: Init) -> TrainConfig {
        TrainConfig {
            nx,
            ny,
            epochs,
            trainer,
            cooling: Cooling::Linear,
            init,
            seed: 7,
        }
    }

    fn no_progress() -> impl FnMut(usize, usize) -> bool {
        |_, _| true
    }

    #[test]
    fn grids_match_the_paper_at_one_node_per_sample() {
        assert_eq!(grid_for(436, 1.0), (21, 21));
        assert_eq!(grid_for(0, 1.0), (2, 2));
        assert_eq!(grid_for(1, 1.0), (2, 2));
        assert_eq!(grid_for(100, 1.0), (10, 10));
        let (nx, ny) = grid_for(1000, 1.0);
        assert!((nx * ny).abs_diff(1000) < 40 && nx.abs_diff(ny) <= 1);
        assert_eq!(default_grid(436), (30, 29));
        assert_eq!(default_grid(1500), (55, 55));
        let c = TrainConfig::for_samples(436);
        assert_eq!((c.nx, c.ny, c.epochs, c.seed), (30, 29, BATCH_EPOCHS, 0));
        assert_eq!((c.trainer, c.init), (Trainer::Batch, Init::Pca));
        assert_eq!(c.cooling, Cooling::Geometric);
        let c = TrainConfig::for_trainer(436, Trainer::Online);
        assert_eq!((c.epochs, c.cooling), (1000, Cooling::Linear));
    }

    #[test]
    fn schedules() {
        assert_eq!(alpha(0, 1000), 0.8);
        assert_eq!(alpha(999, 1000), 0.01);
        assert!((sigma(0, 1000, 21, 21) - 10.5).abs() < 1e-6);
        assert_eq!(sigma(999, 1000, 21, 21), 0.5);
    }

    #[test]
    fn training_halves_the_initial_qe() {
        let dim = 24;
        let xs = clustered(6, 30, dim, 0.2, 1);
        for trainer in [Trainer::Online, Trainer::Batch] {
            for init in [Init::Zero, Init::Pca] {
                if trainer == Trainer::Batch && init == Init::Zero {
                    continue;
                }
                let c = cfg(8, 8, 60, trainer, init);
                let m0 = initial_map(&xs, dim, 8, 8, init).unwrap();
                let m = train(&xs, dim, &c, &mut no_progress()).unwrap();
                let (q0, q) = (quantization_error(&m0, &xs), quantization_error(&m, &xs));
                assert!(q <= 0.5 * q0, "{trainer:?}/{init:?}: QE {q0} -> {q}");
                assert!(m.nodes.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn cutoff_does_not_change_qe() {
        let dim = 48;
        let xs = clustered(8, 25, dim, 0.3, 12);
        let c = cfg(13, 13, 200, Trainer::Online, Init::Pca);
        let n = xs.len() / dim;
        let mean = mean(&xs, dim, n);
        let centered: Vec<f32> = xs
            .chunks_exact(dim)
            .flat_map(|x| x.iter().zip(&mean).map(|(v, m)| v - m))
            .collect();
        let init = initial_centered(&centered, dim, c.nx, c.ny, Init::Pca, &mean);
        // Training is chaotic (one different BMU early on gives another, equally good map),
        // so compare the mean QE over seeds, whose spread is a few %.
        let mean_qe = |cutoff| {
            let runs = (0..4).map(|seed| {
                let c = TrainConfig { seed, ..c };
                let nodes =
                    train_online(&centered, dim, &c, &init, &mean, cutoff, &mut no_progress());
                quantization_error(
                    &Map {
                        nx: c.nx,
                        ny: c.ny,
                        dim,
                        nodes: nodes.unwrap(),
                    },
                    &xs,
                )
            });
            runs.sum::<f32>() / 4.0
        };
        let (exact, cut) = (mean_qe(0.0), mean_qe(ONLINE_CUTOFF));
        assert!(
            (exact - cut).abs() <= 0.01 * exact,
            "QE {exact} exact, {cut} with cutoff"
        );
    }

    #[test]
    fn batch_refuses_a_zero_start() {
        let xs = clustered(2, 5, 3, 0.1, 1);
        let c = cfg(3, 3, 5, Trainer::Batch, Init::Zero);
        assert_eq!(
            train(&xs, 3, &c, &mut no_progress()),
            Err(SomError::ZeroInitBatch)
        );
    }

    #[test]
    fn zero_epochs_give_the_initial_map() {
        let xs = clustered(3, 10, 5, 0.1, 2);
        for init in [Init::Zero, Init::Pca] {
            let m = train(
                &xs,
                5,
                &cfg(4, 3, 0, Trainer::Online, init),
                &mut no_progress(),
            );
            let m0 = initial_map(&xs, 5, 4, 3, init).unwrap();
            let m = m.unwrap();
            for (a, b) in m.nodes.iter().zip(&m0.nodes) {
                assert!((a - b).abs() < 1e-5);
            }
        }
        let z = initial_map(&xs, 5, 4, 3, Init::Zero).unwrap();
        assert!(z.nodes.iter().all(|&v| v.abs() < 1e-6));
    }

    #[test]
    fn pca_init_spans_the_main_axis() {
        // Points on a line along (1, 2, 0) plus a little (0, 0, 1): PC1 is the line.
        let xs: Vec<f32> = (0..50)
            .flat_map(|i| {
                let t = i as f32 / 49.0 - 0.5;
                [1.0 + t, 2.0 * t, 0.05 * ((i % 2) as f32 - 0.5)]
            })
            .collect();
        let m = initial_map(&xs, 3, 5, 2, Init::Pca).unwrap();
        let (first, last) = (m.node(0), m.node(4));
        let dir: Vec<f32> = first.iter().zip(last).map(|(a, b)| b - a).collect();
        // Along x the grid moves along ±(1, 2, 0)/√5, over ±2 std of the line's spread.
        assert!(
            dir[2].abs() < 1e-2 && (dir[1] / dir[0] - 2.0).abs() < 1e-2,
            "{dir:?}"
        );
        let std = (1.0f32 / 12.0 * 5.0).sqrt(); // uniform over a segment of length √5
        let len = dir.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((len - 4.0 * std).abs() < 0.05 * len, "{len}");
        assert!(dir[0] > 0.0);
    }

    #[test]
    fn online_is_deterministic_for_a_seed() {
        let xs = clustered(4, 20, 10, 0.3, 3);
        let c = cfg(6, 5, 30, Trainer::Online, Init::Pca);
        let a = train(&xs, 10, &c, &mut no_progress()).unwrap();
        let b = train(&xs, 10, &c, &mut no_progress()).unwrap();
        assert_eq!(a, b);
        let other = train(&xs, 10, &TrainConfig { seed: 8, ..c }, &mut no_progress()).unwrap();
        assert_ne!(a, other);
    }

    /// The online trainer splits the map between two threads when it has them: the result
    /// must be bit-identical to one thread's, on a map whose split falls inside a row, with
    /// cancellation honoured by both threads.
    #[test]
    fn online_is_bit_identical_on_one_and_two_threads() {
        let xs = clustered(5, 40, 12, 0.3, 5);
        // 13 × 11 = 143 nodes: 5 blocks, split after 2 (node 64, in row 4).
        let c = cfg(13, 11, 40, Trainer::Online, Init::Pca);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| train(&xs, 12, &c, &mut no_progress()).unwrap())
        };
        let bits = |m: &Map| m.nodes.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let one = run(1);
        assert_eq!(bits(&one), bits(&run(2)));
        assert_eq!(bits(&one), bits(&run(3)));
        let cancelled = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(|| train(&xs, 12, &c, &mut |epoch, _| epoch < 7));
        assert_eq!(cancelled, Err(SomError::Cancelled));
    }

    #[test]
    fn batch_is_deterministic_across_thread_counts() {
        let xs = clustered(5, 300, 16, 0.3, 4);
        let c = cfg(9, 7, 25, Trainer::Batch, Init::Pca);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| train(&xs, 16, &c, &mut no_progress()).unwrap())
        };
        let one = run(1);
        let two = run(2);
        let bits = |m: &Map| m.nodes.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&one), bits(&two));
        assert_eq!(bits(&one), bits(&run(3)));
    }

    #[test]
    fn cancel_stops_the_training() {
        let xs = clustered(2, 10, 4, 0.1, 5);
        for trainer in [Trainer::Online, Trainer::Batch] {
            let mut calls = Vec::new();
            let r = train(
                &xs,
                4,
                &cfg(4, 4, 100, trainer, Init::Pca),
                &mut |done, total| {
                    calls.push((done, total));
                    done < 3
                },
            );
            assert_eq!(r, Err(SomError::Cancelled));
            assert_eq!(calls, vec![(1, 100), (2, 100), (3, 100)]);
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let c = cfg(3, 3, 1, Trainer::Online, Init::Pca);
        let mut p = no_progress();
        assert_eq!(train(&[], 3, &c, &mut p), Err(SomError::NoSamples));
        assert_eq!(
            train(&[1.0; 7], 3, &c, &mut p),
            Err(SomError::DimMismatch { len: 7, dim: 3 })
        );
        assert_eq!(
            train(&[1.0; 6], 0, &c, &mut p),
            Err(SomError::DimMismatch { len: 6, dim: 0 })
        );
        assert_eq!(
            train(&[1.0; 6], 3, &TrainConfig { nx: 0, ..c }, &mut p),
            Err(SomError::BadGrid { nx: 0, ny: 3 })
        );
        assert_eq!(
            train(&[1.0, 2.0, f32::NAN, 0.0, 0.0, 0.0], 3, &c, &mut p),
            Err(SomError::NonFinite { index: 0 })
        );
    }

    #[test]
    fn a_single_sample_and_tiny_grids_work() {
        let x = [0.5f32, -1.0, 2.0];
        for trainer in [Trainer::Online, Trainer::Batch] {
            for (nx, ny) in [(1, 1), (1, 5), (2, 2)] {
                let m = train(
                    &x,
                    3,
                    &cfg(nx, ny, 20, trainer, Init::Pca),
                    &mut no_progress(),
                );
                let m = m.unwrap();
                assert!(quantization_error(&m, &x) < 1e-3, "{trainer:?} {nx}x{ny}");
                assert!(topographic_error(&m, &x) <= 1.0);
            }
        }
    }

    /// Points on a 2-D sheet embedded in 12-D, and on a 1-D curve.
    fn sheet_and_curve() -> (Vec<f32>, Vec<f32>) {
        let dim = 12;
        let mut rng = SplitMix64::new(9);
        let basis: Vec<f32> = (0..2 * dim).map(|_| rng.unit_f64() as f32 - 0.5).collect();
        let mut sheet = Vec::new();
        for _ in 0..400 {
            let (u, v) = (rng.unit_f64() as f32, rng.unit_f64() as f32);
            for d in 0..dim {
                sheet.push(3.0 * (u * basis[d] + v * basis[dim + d]));
            }
        }
        // A helix turn and a half (radius 1, rise 0.5 per radian), linearly embedded.
        let basis3: Vec<f32> = (0..3 * dim).map(|_| rng.unit_f64() as f32 - 0.5).collect();
        let mut curve = Vec::new();
        for s in 0..300 {
            let t = s as f32 / 299.0 * 3.0 * std::f32::consts::PI;
            let p = [t.cos(), t.sin(), 0.5 * t];
            for d in 0..dim {
                curve.push((0..3).map(|k| p[k] * basis3[k * dim + d]).sum::<f32>() * 2.0);
            }
        }
        (sheet, curve)
    }

    #[test]
    fn topographic_error_is_low_on_a_sheet_and_a_curve() {
        let (sheet, curve) = sheet_and_curve();
        for trainer in [Trainer::Online, Trainer::Batch] {
            let m = train(
                &sheet,
                12,
                &cfg(10, 10, 100, trainer, Init::Pca),
                &mut no_progress(),
            );
            let te = topographic_error(&m.unwrap(), &sheet);
            assert!(te < 0.1, "sheet {trainer:?}: TE {te}");
            let m = train(
                &curve,
                12,
                &cfg(10, 10, 100, trainer, Init::Pca),
                &mut no_progress(),
            );
            let te = topographic_error(&m.unwrap(), &curve);
            assert!(te < 0.15, "curve {trainer:?}: TE {te}");
        }
    }

    /// The paper workload: 436 samples × 48 dims, 21 × 21 nodes, 1000 epochs. Run with
    /// `cargo test --release -p motionmap-daemon --lib som::tests::paper_workload -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn paper_workload() {
        let xs = clustered(12, 37, 48, 0.3, 11);
        let xs = &xs[..436 * 48];
        for (trainer, init) in [
            (Trainer::Online, Init::Pca),
            (Trainer::Online, Init::Zero),
            (Trainer::Batch, Init::Pca),
        ] {
            let c = TrainConfig {
                init,
                ..TrainConfig::for_trainer(436, trainer)
            };
            let t = std::time::Instant::now();
            let m = train(xs, 48, &c, &mut no_progress()).unwrap();
            let dt = t.elapsed().as_secs_f64();
            eprintln!(
                "{trainer:?}/{init:?}: {dt:.3} s, QE {:.4}, TE {:.4} ({} threads)",
                quantization_error(&m, xs),
                topographic_error(&m, xs),
                rayon::current_num_threads()
            );
        }
    }
}
