//! The batch SOM: every epoch assigns all samples to their best nodes (in parallel) and
//! sets each node to the Gaussian-weighted mean of the samples around it; deterministic for
//! a seed whatever the number of threads.

use rayon::prelude::*;

use super::{BATCH_CUTOFF, BATCH_MIN_WEIGHT, SomError, TrainConfig, gaussian_table};
use crate::bmu::Blocked;

pub(super) fn train_batch(
    xs: &[f32],
    dim: usize,
    cfg: &TrainConfig,
    mut nodes: Vec<f32>,
    mean: &[f32],
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Vec<f32>, SomError> {
    let (nx, ny) = (cfg.nx, cfg.ny);
    let n_nodes = nx * ny;
    let n = xs.len() / dim;
    let zero = vec![0f32; dim];
    // Per node: dim sums then the count, for the Gaussian passes.
    let w = dim + 1;
    let mut acc = vec![0f64; n_nodes * w];
    let mut rows = vec![0f64; n_nodes * w];
    let mut smooth = vec![0f64; n_nodes * w];
    let mut bmus = vec![0u32; n];
    for t in 0..cfg.epochs {
        let bl = Blocked::from_node_major(&nodes, dim, &zero);
        // Every BMU depends on its sample and the map only: the split does not matter.
        bmus.par_chunks_mut(256)
            .zip(xs.par_chunks(256 * dim))
            .for_each(|(o, fr)| bl.bmus_into(fr, &zero, o));
        acc.fill(0.0);
        for (x, &b) in xs.chunks_exact(dim).zip(&bmus) {
            let a = &mut acc[b as usize * w..(b as usize + 1) * w];
            for (s, &v) in a.iter_mut().zip(x) {
                *s += v as f64;
            }
            a[dim] += 1.0;
        }
        let g = gaussian_table(cfg.cooling.sigma(t, cfg.epochs, nx, ny), nx.max(ny));
        let reach = g.iter().rposition(|&v| v >= BATCH_CUTOFF).unwrap_or(0);
        // Rows: rows[j][i] = Σ_i' g(|i − i'|)·acc[j][i'] (nodes without samples add nothing).
        rows.par_chunks_mut(nx * w)
            .zip(acc.par_chunks(nx * w))
            .for_each(|(out, src)| {
                out.fill(0.0);
                for i2 in 0..nx {
                    let s = &src[i2 * w..(i2 + 1) * w];
                    if s[dim] == 0.0 {
                        continue;
                    }
                    for i in i2.saturating_sub(reach)..(i2 + reach + 1).min(nx) {
                        let gi = g[i.abs_diff(i2)];
                        for (o, &v) in out[i * w..(i + 1) * w].iter_mut().zip(s) {
                            *o += gi * v;
                        }
                    }
                }
            });
        // Columns: smooth[j] = Σ_j' g(|j − j'|)·rows[j'], one output row per task.
        smooth
            .par_chunks_mut(nx * w)
            .enumerate()
            .for_each(|(j, out)| {
                out.fill(0.0);
                for j2 in j.saturating_sub(reach)..(j + reach + 1).min(ny) {
                    let gj = g[j.abs_diff(j2)];
                    for (o, &v) in out.iter_mut().zip(&rows[j2 * nx * w..(j2 + 1) * nx * w]) {
                        *o += gj * v;
                    }
                }
            });
        for (v, s) in nodes.chunks_exact_mut(dim).zip(smooth.chunks_exact(w)) {
            if s[dim] > BATCH_MIN_WEIGHT {
                for (m, &num) in v.iter_mut().zip(s) {
                    *m = (num / s[dim]) as f32;
                }
            }
        }
        if !progress(t + 1, cfg.epochs) {
            return Err(SomError::Cancelled);
        }
    }
    for v in nodes.chunks_exact_mut(dim) {
        for (c, m) in v.iter_mut().zip(mean) {
            *c += m;
        }
    }
    Ok(nodes)
}
