//! The kernels over node blocks in plain Rust, with [`fmadd`]: the reference that the SIMD
//! versions in `simd` match bit for bit, and the build's kernels where there is no AVX2.

use super::{LANES, fmadd};

/// The register tile of [`super::Blocked::dots`]. Kept out of line: inlined into
/// a larger loop nest LLVM may vectorise it across frames with gathers instead (10× slower).
#[inline(never)]
pub(crate) fn dots<const F: usize, const NB: usize>(
    blk: &[f32],
    dim: usize,
    xt: &[f32],
    out: &mut [[[f32; LANES]; NB]; F],
) {
    let stride = dim * LANES;
    let mut acc = [[[0f32; LANES]; NB]; F];
    for d in 0..dim {
        let xs: &[f32; F] = xt[d * F..d * F + F].try_into().unwrap();
        for j in 0..NB {
            let col: &[f32; LANES] = blk[j * stride + d * LANES..][..LANES].try_into().unwrap();
            for f in 0..F {
                let xv = xs[f];
                for k in 0..LANES {
                    acc[f][j][k] = fmadd(xv, col[k], acc[f][j][k]);
                }
            }
        }
    }
    *out = acc;
}

/// The build's `dots` of one block, of which only the first 16 lanes are wanted: every lane
/// here (the AVX2 kernel computes those 16 only).
#[inline]
pub(crate) fn dots_head<const F: usize>(
    blk: &[f32],
    dim: usize,
    xt: &[f32],
    out: &mut [[[f32; LANES]; 1]; F],
) {
    super::kernels::dots::<F, 1>(blk, dim, xt, out)
}

/// m ← a·m + Σᵢ cᵢ·xᵢ for the nodes of one block: `r = coef.len()` deferred online updates
/// applied at once (`a` and `coef` per node, sample `i`'s component `d` at
/// `xt[d * x_stride + i]`), summed in the order i = 0, 1, … after the product a·m. With
/// a = 1 and every c = 0 a node is left bit-for-bit as it was.
pub(crate) fn apply(
    block: &mut [f32],
    a: &[f32; LANES],
    coef: &[[f32; LANES]],
    xt: &[f32],
    x_stride: usize,
) {
    for (d, col) in block.chunks_exact_mut(LANES).enumerate() {
        let col: &mut [f32; LANES] = col.try_into().unwrap();
        let xd = &xt[d * x_stride..][..coef.len()];
        let mut acc: [f32; LANES] = std::array::from_fn(|k| a[k] * col[k]);
        for (c, &xv) in coef.iter().zip(xd) {
            for k in 0..LANES {
                acc[k] = fmadd(c[k], xv, acc[k]);
            }
        }
        *col = acc;
    }
}

/// One block's step of a lane-wise running minimum (see `LaneMin`): the scores
/// ‖m‖² − 2x·m from `norms` and `dots`, and in each lane where one is strictly below the
/// kept score (NaN never is), that score and block `b`.
#[inline(always)]
pub(crate) fn offer(
    scores: &mut [f32; LANES],
    blocks: &mut [u32; LANES],
    b: u32,
    norms: &[f32; LANES],
    dots: &[f32; LANES],
) {
    for k in 0..LANES {
        let s = norms[k] - 2.0 * dots[k];
        let less = s < scores[k];
        scores[k] = if less { s } else { scores[k] };
        // b is above every block kept so far, so this keeps b where less and the kept block
        // elsewhere; written as a max, not a select, so that it is not a masked store.
        blocks[k] = blocks[k].max(if less { b } else { 0 });
    }
}

/// The smallest score ‖m‖² − 2·dot of a block, never NaN (+∞ when none is comparable):
/// eight running minima over the block, then halving.
#[inline(always)]
pub(crate) fn min_score(norms: &[f32; LANES], dots: &[f32; LANES]) -> f32 {
    let mut m = [f32::INFINITY; 8];
    for (n, d) in norms.as_chunks::<8>().0.iter().zip(dots.as_chunks::<8>().0) {
        for k in 0..8 {
            let s = n[k] - 2.0 * d[k];
            m[k] = if s < m[k] { s } else { m[k] };
        }
    }
    let mut half = 4;
    while half > 0 {
        for k in 0..half {
            m[k] = if m[k + half] < m[k] {
                m[k + half]
            } else {
                m[k]
            };
        }
        half /= 2;
    }
    m[0]
}

/// For each of `out.len()` blocks from the start of `blk`, the smallest score of each of `F`
/// frames: [`dots`] and [`min_score`] per block.
pub(crate) fn block_mins<const F: usize>(
    blk: &[f32],
    dim: usize,
    xt: &[f32],
    norms: &[f32],
    out: &mut [[f32; F]],
) {
    let stride = dim * LANES;
    let mut dots = [[[0f32; LANES]; 1]; F];
    for (b, out) in out.iter_mut().enumerate() {
        super::kernels::dots::<F, 1>(&blk[b * stride..][..stride], dim, xt, &mut dots);
        let norms: &[f32; LANES] = norms[b * LANES..][..LANES].try_into().unwrap();
        for f in 0..F {
            out[f] = min_score(norms, &dots[f][0]);
        }
    }
}
