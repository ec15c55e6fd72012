//! The online trainer's tests: its kernel against the portable one, its carried dot products
//! and its whole training against the sequential algorithm in f64.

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

/// What the lead chooses from carried dot products is what it would find on the updated
/// map: after batch 0 is applied and batch 1 chosen, each of batch 1's dot products (carried
/// through batch 0's updates and the earlier samples of batch 1) and each best node match
/// those of the map updated one sample at a time in f64.
#[test]
fn carried_dot_products_are_those_of_the_updated_map() {
    let (dim, nx, ny) = (5, 8, 5);
    let cfg = TrainConfig {
        nx,
        ny,
        epochs: 4,
        trainer: Trainer::Online,
        cooling: Cooling::Linear,
        init: Init::Pca,
        seed: 0,
    };
    let xs = values(2 * BATCH * dim, 1);
    let xx: Vec<f32> = xs.chunks_exact(dim).map(|x| dot(x, x)).collect();
    let init = values(nx * ny * dim, 2);
    let n_pad = (nx * ny).div_ceil(LANES) * LANES;
    let owners = vec![(0..n_pad / LANES).collect::<Vec<_>>()];
    let board = Board::new(&owners);
    let mut part = Part::new(&xs, dim, &cfg, 0.0, &init, (0, owners[0].clone()));
    let mut lead = Chooser::new(&xs, &xx, dim, &cfg, 0.0);
    part.publish_norms(&board);
    lead.read_norms(&board);
    let e = Epoch::new(1, &cfg, 0.0, n_pad);
    let (b0, b1): (Vec<u32>, Vec<u32>) = (
        (0..BATCH as u32).collect(),
        (BATCH as u32..2 * BATCH as u32).collect(),
    );
    part.score(0, &b0, &board);
    part.score(1, &b1, &board);
    let bmus0 = lead.choose(0, &b0, None, &board, &e);
    part.coefficients(&bmus0[..BATCH], &e);
    part.apply(0, BATCH, None, &board);
    let bmus1 = lead.choose(1, &b1, Some(&b0), &board, &e);

    let mut m: Vec<f64> = init.iter().map(|&v| f64::from(v)).collect();
    let update = |m: &mut Vec<f64>, s: u32, bmu: u32| {
        let x = &xs[s as usize * dim..][..dim];
        let at = (bmu as usize % nx, bmu as usize / nx);
        for (b, block) in m.chunks_mut(LANES * dim).enumerate() {
            let mut h = [0f32; LANES];
            e.factors(n_pad, at, b * LANES..(b + 1) * LANES, 0.0, &mut h);
            for (k, v) in block.chunks_exact_mut(dim).enumerate() {
                for (v, &x) in v.iter_mut().zip(x) {
                    *v += f64::from(h[k]) * (f64::from(x) - *v);
                }
            }
        }
    };
    for (&s, &bmu) in b0.iter().zip(&bmus0) {
        update(&mut m, s, bmu);
    }
    for (j, (&s, &bmu)) in b1.iter().zip(&bmus1).enumerate() {
        let x = &xs[s as usize * dim..][..dim];
        let d2 = |n: usize| -> f64 {
            m[n * dim..][..dim]
                .iter()
                .zip(x)
                .map(|(m, &x)| (m - f64::from(x)).powi(2))
                .sum()
        };
        let best = (0..nx * ny)
            .min_by(|&a, &b| d2(a).total_cmp(&d2(b)))
            .unwrap();
        assert_eq!(bmu as usize, best, "sample {j} of batch 1");
        for n in 0..nx * ny {
            let want: f64 = m[n * dim..][..dim]
                .iter()
                .zip(x)
                .map(|(m, &x)| m * f64::from(x))
                .sum();
            let got = f64::from(lead.dots[j * n_pad + n]);
            assert!(
                (got - want).abs() < 1e-4 * (1.0 + want.abs()),
                "sample {j}, node {n}: {got} against {want}"
            );
        }
        update(&mut m, s, bmu);
    }
}

/// The paper's online SOM as written, one sample at a time in f64, with the trainer's
/// order, schedule and cutoff.
fn sequential(xs: &[f32], dim: usize, cfg: &TrainConfig, init: &[f32], cutoff: f32) -> Vec<f64> {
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
