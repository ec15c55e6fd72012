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

/// m += h·(x − m) for the nodes of one block (`block.len() == x.len() * LANES`; h = 0 leaves a
/// node bit-for-bit unchanged).
pub(crate) fn update_block(block: &mut [f32], h: &[f32; LANES], x: &[f32]) {
    for (col, &xd) in block.chunks_exact_mut(LANES).zip(x) {
        let col: &mut [f32; LANES] = col.try_into().unwrap();
        for k in 0..LANES {
            col[k] = fmadd(h[k], xd - col[k], col[k]);
        }
    }
}

/// [`update_block`], writing to `out` the dot products of the next sample `xn` with the
/// updated vectors, in four partial sums over d mod 4 added as (s0 + s1) + (s2 + s3).
pub(crate) fn update_dots(
    block: &mut [f32],
    h: &[f32; LANES],
    x: &[f32],
    xn: &[f32],
    out: &mut [f32; LANES],
) {
    let mut acc = [[0f32; LANES]; 4];
    let full = x.len() / 4 * 4;
    for (d, col) in block.chunks_exact_mut(LANES).enumerate() {
        let r = if d < full { d % 4 } else { 0 };
        let col: &mut [f32; LANES] = col.try_into().unwrap();
        for k in 0..LANES {
            let m = fmadd(h[k], x[d] - col[k], col[k]);
            col[k] = m;
            acc[r][k] = fmadd(xn[d], m, acc[r][k]);
        }
    }
    *out = std::array::from_fn(|k| (acc[0][k] + acc[1][k]) + (acc[2][k] + acc[3][k]));
}
