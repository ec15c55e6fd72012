//! How the neighbourhood width σ cools over a training.

use super::sigma;

/// The widest σ of a grid, the paper's 0.25·(nx + ny), and the narrowest, 0.5.
fn widest(nx: usize, ny: usize) -> f64 {
    0.25 * (nx + ny) as f64
}
const NARROWEST: f64 = 0.5;

/// How σ(t) goes from the grid's widest, 0.25·(nx + ny), down to 0.5 over n_t epochs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Cooling {
    /// The paper's σ(t) = max(0.5, 0.25·(nx+ny)·(1 − t/n_t)) ([`sigma`]): most epochs at a
    /// wide σ, which the online trainer's many epochs afford.
    #[default]
    Linear,
    /// σ(t) = σ₀·(0.5/σ₀)^(t/(n_t − 1)), σ₀ = 0.25·(nx + ny): the same ratio every epoch, from
    /// σ₀ at the first epoch to exactly 0.5 at the last, so half the epochs are spent at
    /// σ ≤ √(σ₀/2), where a batch map settles its detail. The batch trainer's default: its
    /// quantisation error converges in tens of epochs with it (see [`super::BATCH_EPOCHS`]), against hundreds with
    /// [`Cooling::Linear`] (`cargo bench --bench eval -- --heldout --epochs ...`).
    Geometric,
}

impl Cooling {
    /// Both coolings, the paper's first.
    pub const ALL: [Cooling; 2] = [Cooling::Linear, Cooling::Geometric];

    /// The one name of a cooling: `linear` or `geometric`.
    pub fn name(self) -> &'static str {
        match self {
            Cooling::Linear => "linear",
            Cooling::Geometric => "geometric",
        }
    }

    /// σ of epoch `t` (0-based) of `n_t` on an `nx` × `ny` grid.
    pub fn sigma(self, t: usize, n_t: usize, nx: usize, ny: usize) -> f32 {
        match self {
            Cooling::Linear => sigma(t, n_t, nx, ny),
            Cooling::Geometric => {
                let s0 = widest(nx, ny).max(NARROWEST);
                if n_t < 2 {
                    return s0 as f32;
                }
                let f = t.min(n_t - 1) as f64 / (n_t - 1) as f64;
                (s0 * (NARROWEST / s0).powf(f)).max(NARROWEST) as f32
            }
        }
    }
}

impl std::str::FromStr for Cooling {
    type Err = String;

    /// Parses a [`Cooling::name`].
    fn from_str(s: &str) -> Result<Cooling, String> {
        Cooling::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| format!("unknown cooling `{s}`: expected linear or geometric"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::som::{BATCH_EPOCHS, Init, SplitMix64, TrainConfig, Trainer, quantization_error};

    /// 600 samples in 16-D along 20 random paths of 30 steps (like frames of takes: smooth
    /// runs through a few regions of posture space).
    fn sheet() -> Vec<f32> {
        let dim = 16;
        let mut rng = SplitMix64::new(3);
        let mut out = Vec::new();
        for _ in 0..20 {
            let mut p: Vec<f32> = (0..dim)
                .map(|_| 2.0 * rng.unit_f64() as f32 - 1.0)
                .collect();
            let v: Vec<f32> = (0..dim)
                .map(|_| 0.1 * (rng.unit_f64() as f32 - 0.5))
                .collect();
            for s in 0..30 {
                for d in 0..dim {
                    p[d] += v[d] * (s as f32 * 0.3 + d as f32).cos();
                }
                out.extend(&p);
            }
        }
        out
    }

    /// The batch default (geometric, [`BATCH_EPOCHS`]) quantises nearly as well as the
    /// paper's 1000 linear epochs (here +9 %; +1 % on the 80 k mixed archive), and clearly
    /// better than as many linear epochs (here +29 % against 1000).
    #[test]
    fn batch_default_converges_like_a_thousand_linear_epochs() {
        let xs = sheet();
        let qe = |epochs, cooling| {
            let c = TrainConfig {
                epochs,
                cooling,
                nx: 24,
                ny: 24,
                ..TrainConfig::for_trainer(600, Trainer::Batch)
            };
            assert_eq!(c.init, Init::Pca);
            let m = crate::som::train(&xs, 16, &c, &mut |_, _| true).unwrap();
            quantization_error(&m, &xs)
        };
        let reference = qe(1000, Cooling::Linear);
        let fast = qe(BATCH_EPOCHS, Cooling::Geometric);
        let linear = qe(BATCH_EPOCHS, Cooling::Linear);
        assert!(fast <= 1.12 * reference, "QE {fast} against {reference}");
        assert!(linear > 1.15 * fast, "linear {linear}, geometric {fast}");
    }

    #[test]
    fn geometric_runs_from_the_widest_to_half_with_a_constant_ratio() {
        let (nx, ny, n) = (46, 46, 40);
        let g = |t| Cooling::Geometric.sigma(t, n, nx, ny) as f64;
        assert!((g(0) - 23.0).abs() < 1e-5);
        assert!((g(n - 1) - 0.5).abs() < 1e-6);
        assert!((g(n + 5) - 0.5).abs() < 1e-6, "past the end stays at 0.5");
        let r = g(1) / g(0);
        for t in 1..n - 1 {
            assert!((g(t + 1) / g(t) - r).abs() < 1e-5, "epoch {t}");
            assert!(g(t + 1) < g(t));
        }
        // Half the epochs at σ ≤ √(σ₀/2) (the geometric middle of 23 and 0.5).
        let mid = (23.0f64 * 0.5).sqrt();
        let narrow = (0..n).filter(|&t| g(t) <= mid + 1e-6).count();
        assert!(narrow >= n / 2, "{narrow} of {n}");
        // The paper's linear schedule spends far fewer epochs there.
        let lin = (0..n)
            .filter(|&t| Cooling::Linear.sigma(t, n, nx, ny) as f64 <= mid)
            .count();
        assert!(lin <= n / 6, "{lin}");
    }

    #[test]
    fn linear_is_the_papers_and_tiny_runs_are_safe() {
        for t in [0, 10, 999] {
            assert_eq!(
                Cooling::Linear.sigma(t, 1000, 21, 21),
                sigma(t, 1000, 21, 21)
            );
        }
        assert_eq!(Cooling::Geometric.sigma(0, 1, 21, 21), 10.5);
        assert_eq!(Cooling::Geometric.sigma(0, 0, 1, 1), 0.5);
        assert_eq!(Cooling::Geometric.sigma(1, 2, 1, 1), 0.5);
        assert_eq!("geometric".parse(), Ok(Cooling::Geometric));
        assert!("cubic".parse::<Cooling>().is_err());
    }
}
