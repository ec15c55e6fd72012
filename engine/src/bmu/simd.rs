//! Explicit SIMD kernels for the blocked layout of [`super::Blocked`] (LLVM's
//! auto-vectoriser does not reliably keep these register tiles in registers): the BMU dot
//! products (AVX-512 and AVX2 + FMA) and the online trainer's deferred updates (AVX2 + FMA).

// Register tiles read best as index loops.
#![allow(clippy::needless_range_loop)]
use super::LANES;
use std::arch::x86_64::*;

/// Accumulators the AVX2 tile keeps in registers: 16 ymm registers hold these, the
/// columns of one pass and a broadcast frame component.
#[cfg(not(target_feature = "avx512f"))]
const AVX2_ACCS: usize = 12;

/// Vectors of a block scored per pass over the dimensions by [`dots_avx2`]: the whole
/// block when its accumulators fit in [`AVX2_ACCS`], else the widest divisor that fits.
#[cfg(not(target_feature = "avx512f"))]
const fn avx2_pass(frames: usize, blocks: usize) -> usize {
    let mut p = LANES / 8;
    while p > 1 && (frames * blocks * p > AVX2_ACCS || !(LANES / 8).is_multiple_of(p)) {
        p -= 1;
    }
    p
}

/// The register tile of [`Blocked::dots`] with AVX2 + FMA: `F × NB × P` ymm accumulators,
/// in `LANES / 8 / P` passes over the dimensions, so that a wide tile of frames does not
/// spill (16 ymm registers against AVX-512's 32). Only the first `vecs` 8-lane vectors of
/// each block when `vecs < LANES / 8` (the rest of `out` is left as it was). Same operations in the same order as
/// [`super::portable::dots`] with FMA: one chain over d per node and frame.
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
pub(crate) fn dots_avx2<const F: usize, const NB: usize>(
    blk: &[f32],
    dim: usize,
    xt: &[f32],
    out: &mut [[[f32; LANES]; NB]; F],
    vecs: usize,
) {
    const V: usize = LANES / 8;
    let pass = const { avx2_pass(F, NB) };
    let stride = dim * LANES;
    assert!(blk.len() >= NB * stride && xt.len() >= dim * F);
    let mut v0 = 0;
    while v0 < vecs.min(V) {
        // Only `pass` of the V entries are used: the rest are optimised away.
        let mut acc = [[[_mm256_setzero_ps(); V]; NB]; F];
        for d in 0..dim {
            // SAFETY: d * F + F <= dim * F <= xt.len() (asserted). Unchecked: the bounds
            // check in this loop cost 15 % of the BMU search (2.0 k against 1.65 k cycles
            // per frame for the dot products alone, 441 nodes × 57 dimensions).
            let xs: &[f32; F] = unsafe { &*xt.as_ptr().add(d * F).cast::<[f32; F]>() };
            for j in 0..NB {
                let mut cols = [_mm256_setzero_ps(); V];
                for v in 0..pass {
                    // SAFETY: j * stride + d * LANES + 8 * (v0 + v) + 8 <= NB * stride
                    // <= blk.len() (asserted), as v0 + v < V = LANES / 8.
                    cols[v] = unsafe {
                        _mm256_loadu_ps(blk.as_ptr().add(j * stride + d * LANES + 8 * (v0 + v)))
                    };
                }
                for f in 0..F {
                    let xv = _mm256_set1_ps(xs[f]);
                    for v in 0..pass {
                        acc[f][j][v] = _mm256_fmadd_ps(xv, cols[v], acc[f][j][v]);
                    }
                }
            }
        }
        for f in 0..F {
            for j in 0..NB {
                for v in 0..pass {
                    // SAFETY: out[f][j] has LANES = 8 * V floats and v0 + v < V.
                    unsafe {
                        _mm256_storeu_ps(out[f][j].as_mut_ptr().add(8 * (v0 + v)), acc[f][j][v])
                    };
                }
            }
        }
        v0 += pass;
    }
}

/// The deferred online updates of a block with AVX2 + FMA, m ← a·m + Σᵢ cᵢ·xᵢ: the same
/// operations in the same order per node and dimension as [`super::portable::apply`]. Two
/// dimensions of the block at a time, so that 8 accumulator chains hide the FMA latency
/// (one column alone, 4 chains, ran at half the FMA rate).
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn apply_avx2(
    block: &mut [f32],
    a: &[f32; LANES],
    coef: &[[f32; LANES]],
    xt: &[f32],
    x_stride: usize,
) {
    const V: usize = LANES / 8;
    let (r, dim) = (coef.len(), block.len() / LANES);
    assert!(r <= x_stride && (dim == 0 || xt.len() >= (dim - 1) * x_stride + r));
    let mut av = [_mm256_setzero_ps(); V];
    for (v, av) in av.iter_mut().enumerate() {
        // SAFETY: a has LANES = 8 * V floats.
        *av = unsafe { _mm256_loadu_ps(a.as_ptr().add(8 * v)) };
    }
    let (base, xp) = (block.as_mut_ptr(), xt.as_ptr());
    // SAFETY of the accesses in `cols!`: column d + e < dim lies in the block
    // (dim * LANES <= block.len()), each row of `coef` has LANES = 8 * V floats, and sample
    // i < r of dimension d + e < dim is at (d + e) * x_stride + i < xt.len() (asserted).
    macro_rules! cols {
        ($d:expr, $nd:expr) => {{
            let mut acc = [[_mm256_setzero_ps(); V]; $nd];
            for e in 0..$nd {
                for v in 0..V {
                    let m = unsafe { _mm256_loadu_ps(base.add(($d + e) * LANES + 8 * v)) };
                    acc[e][v] = _mm256_mul_ps(av[v], m);
                }
            }
            for (i, c) in coef.iter().enumerate() {
                for e in 0..$nd {
                    let xv = _mm256_set1_ps(unsafe { *xp.add(($d + e) * x_stride + i) });
                    for v in 0..V {
                        let cv = unsafe { _mm256_loadu_ps(c.as_ptr().add(8 * v)) };
                        acc[e][v] = _mm256_fmadd_ps(cv, xv, acc[e][v]);
                    }
                }
            }
            for e in 0..$nd {
                for v in 0..V {
                    unsafe { _mm256_storeu_ps(base.add(($d + e) * LANES + 8 * v), acc[e][v]) };
                }
            }
        }};
    }
    let mut d = 0;
    while d + 2 <= dim {
        cols!(d, 2);
        d += 2;
    }
    if d < dim {
        cols!(d, 1);
    }
}

/// [`super::portable::offer`] with AVX2: the same operations per lane (2·x·m as x·m + x·m,
/// exact either way), written out because LLVM turns the portable select-and-store into
/// masked stores, which are microcoded on AMD cores (measured: 2.4 k cycles per frame for
/// the whole search, 4 k with them).
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn offer_avx2(
    scores: &mut [f32; LANES],
    blocks: &mut [u32; LANES],
    b: u32,
    norms: &[f32; LANES],
    dots: &[f32; LANES],
) {
    let bv = _mm256_set1_epi32(b as i32);
    for v in 0..LANES / 8 {
        // SAFETY: every array has LANES = 8 * (LANES / 8) elements of 4 bytes.
        unsafe {
            let n = _mm256_loadu_ps(norms.as_ptr().add(8 * v));
            let d = _mm256_loadu_ps(dots.as_ptr().add(8 * v));
            let s = _mm256_sub_ps(n, _mm256_add_ps(d, d));
            let ps = scores.as_mut_ptr().add(8 * v);
            let pb = blocks.as_mut_ptr().add(8 * v).cast::<__m256i>();
            let old = _mm256_loadu_ps(ps);
            let less = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(s, old));
            // min(s, old) is s where s < old and old elsewhere (NaN s included); the max
            // keeps b where less, as portable's does.
            _mm256_storeu_ps(ps, _mm256_min_ps(s, old));
            let kept = _mm256_loadu_si256(pb);
            _mm256_storeu_si256(pb, _mm256_max_epu32(kept, _mm256_and_si256(less, bv)));
        }
    }
}

/// [`super::portable::min_score`] with AVX2: the same minima (min is exact, so the order of
/// the halving does not matter; NaN scores are passed over the same way, as `vminps` keeps
/// its second operand, the running minimum, when the first is NaN).
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn min_score_avx2(norms: &[f32; LANES], dots: &[f32; LANES]) -> f32 {
    // SAFETY: both arrays have LANES = 8 * (LANES / 8) floats.
    unsafe {
        let mut m = _mm256_set1_ps(f32::INFINITY);
        for v in 0..LANES / 8 {
            let n = _mm256_loadu_ps(norms.as_ptr().add(8 * v));
            let d = _mm256_loadu_ps(dots.as_ptr().add(8 * v));
            m = _mm256_min_ps(_mm256_sub_ps(n, _mm256_add_ps(d, d)), m);
        }
        let h = _mm_min_ps(_mm256_extractf128_ps::<1>(m), _mm256_castps256_ps128(m));
        let h = _mm_min_ps(_mm_movehl_ps(h, h), h);
        let h = _mm_min_ss(_mm_movehdup_ps(h), h);
        _mm_cvtss_f32(h)
    }
}

/// For each of `out.len()` blocks from the start of `blk` (`dim × LANES` floats each), the
/// smallest score ‖m‖² − 2x·m of each of `F` frames (`xt` dimension-major): the dot products
/// of [`dots_avx2`] and the minima of [`min_score_avx2`], fused (the same floats: each dot
/// is the same FMA chain over d, and min is exact), in 16-lane passes of `F × 2` accumulators.
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
pub(crate) fn block_mins_avx2<const F: usize>(
    blk: &[f32],
    dim: usize,
    xt: &[f32],
    norms: &[f32],
    out: &mut [[f32; F]],
) {
    const { assert!(F * 2 <= AVX2_ACCS) };
    let stride = dim * LANES;
    let n = out.len();
    assert!(blk.len() >= n * stride && norms.len() >= n * LANES && xt.len() >= dim * F);
    let (bp, xp, np) = (blk.as_ptr(), xt.as_ptr(), norms.as_ptr());
    for (b, out) in out.iter_mut().enumerate() {
        let mut mins = [_mm256_set1_ps(f32::INFINITY); F];
        for half in 0..2 {
            let lane0 = b * stride + 16 * half;
            let mut acc = [[_mm256_setzero_ps(); 2]; F];
            for d in 0..dim {
                // SAFETY: lane0 + d * LANES + 16 <= (b + 1) * stride <= blk.len(), and
                // d * F + f < dim * F <= xt.len() (asserted).
                unsafe {
                    let c0 = _mm256_loadu_ps(bp.add(lane0 + d * LANES));
                    let c1 = _mm256_loadu_ps(bp.add(lane0 + d * LANES + 8));
                    for f in 0..F {
                        let xv = _mm256_set1_ps(*xp.add(d * F + f));
                        acc[f][0] = _mm256_fmadd_ps(xv, c0, acc[f][0]);
                        acc[f][1] = _mm256_fmadd_ps(xv, c1, acc[f][1]);
                    }
                }
            }
            // SAFETY: b * LANES + 16 * half + 16 <= n * LANES <= norms.len() (asserted).
            let (n0, n1) = unsafe {
                let p = np.add(b * LANES + 16 * half);
                (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)))
            };
            for f in 0..F {
                let s0 = _mm256_sub_ps(n0, _mm256_add_ps(acc[f][0], acc[f][0]));
                let s1 = _mm256_sub_ps(n1, _mm256_add_ps(acc[f][1], acc[f][1]));
                mins[f] = _mm256_min_ps(s1, _mm256_min_ps(s0, mins[f]));
            }
        }
        for f in 0..F {
            let m = mins[f];
            let h = _mm_min_ps(_mm256_extractf128_ps::<1>(m), _mm256_castps256_ps128(m));
            let h = _mm_min_ps(_mm_movehl_ps(h, h), h);
            out[f] = _mm_cvtss_f32(_mm_min_ss(_mm_movehdup_ps(h), h));
        }
    }
}

#[cfg(target_feature = "avx512f")]
#[inline(always)]
unsafe fn load16(p: *const f32) -> __m512 {
    // SAFETY: the caller's.
    unsafe { _mm512_maskz_loadu_ps(0xffff, p) }
}

/// Unaligned store of 16 floats (masked, see [`load16`]).
///
/// # Safety
/// `p..p + 16` must be writable.
#[cfg(target_feature = "avx512f")]
#[inline(always)]
unsafe fn store16(p: *mut f32, v: __m512) {
    // SAFETY: the caller's.
    unsafe { _mm512_mask_storeu_ps(p, 0xffff, v) }
}

/// The register tile of [`Blocked::dots`] with AVX-512: `F × NB × LANES / 16` zmm
/// accumulators. Same operations in the same order as [`super::portable::dots`] with FMA.
#[cfg(target_feature = "avx512f")]
#[target_feature(enable = "avx512f")]
#[inline(never)]
pub(crate) fn dots_avx512<const F: usize, const NB: usize>(
    blk: &[f32],
    dim: usize,
    xt: &[f32],
    out: &mut [[[f32; LANES]; NB]; F],
) {
    const V: usize = LANES / 16;
    let stride = dim * LANES;
    assert!(blk.len() >= NB * stride && xt.len() >= dim * F);
    let mut acc = [[[_mm512_setzero_ps(); V]; NB]; F];
    for d in 0..dim {
        // SAFETY: d * F + F <= dim * F <= xt.len() (asserted); unchecked, as a bounds check
        // in this loop cost the AVX2 version 15 % of its time.
        let xs: &[f32; F] = unsafe { &*xt.as_ptr().add(d * F).cast::<[f32; F]>() };
        for j in 0..NB {
            // SAFETY: j * stride + d * LANES + LANES <= NB * stride <= blk.len() (asserted).
            let mut cols = [_mm512_setzero_ps(); V];
            for (v, c) in cols.iter_mut().enumerate() {
                // SAFETY: as above.
                *c = unsafe { load16(blk.as_ptr().add(j * stride + d * LANES + 16 * v)) };
            }
            for f in 0..F {
                let xv = _mm512_set1_ps(xs[f]);
                for v in 0..V {
                    acc[f][j][v] = _mm512_fmadd_ps(xv, cols[v], acc[f][j][v]);
                }
            }
        }
    }
    for f in 0..F {
        for j in 0..NB {
            for v in 0..V {
                // SAFETY: out[f][j] has LANES = 16 * V floats.
                unsafe { store16(out[f][j].as_mut_ptr().add(16 * v), acc[f][j][v]) };
            }
        }
    }
}

/// The AVX2 + FMA kernels under the names [`super::kernels`] gives them.
#[cfg(all(
    not(target_feature = "avx512f"),
    target_feature = "avx2",
    target_feature = "fma"
))]
pub(crate) mod avx2 {
    use super::LANES;

    /// [`super::apply_avx2`].
    #[inline]
    pub(crate) fn apply(
        block: &mut [f32],
        a: &[f32; LANES],
        coef: &[[f32; LANES]],
        xt: &[f32],
        x_stride: usize,
    ) {
        // SAFETY: as in `dots`.
        unsafe { super::apply_avx2(block, a, coef, xt, x_stride) }
    }

    /// [`super::offer_avx2`].
    #[inline(always)]
    pub(crate) fn offer(
        scores: &mut [f32; LANES],
        blocks: &mut [u32; LANES],
        b: u32,
        norms: &[f32; LANES],
        dots: &[f32; LANES],
    ) {
        // SAFETY: as in `dots`.
        unsafe { super::offer_avx2(scores, blocks, b, norms, dots) }
    }

    /// [`super::min_score_avx2`].
    #[inline(always)]
    pub(crate) fn min_score(norms: &[f32; LANES], dots: &[f32; LANES]) -> f32 {
        // SAFETY: as in `dots`.
        unsafe { super::min_score_avx2(norms, dots) }
    }

    /// [`super::block_mins_avx2`].
    #[inline]
    pub(crate) fn block_mins<const F: usize>(
        blk: &[f32],
        dim: usize,
        xt: &[f32],
        norms: &[f32],
        out: &mut [[f32; F]],
    ) {
        // SAFETY: as in `dots`.
        unsafe { super::block_mins_avx2::<F>(blk, dim, xt, norms, out) }
    }

    /// [`super::dots_avx2`].
    #[inline]
    pub(crate) fn dots<const F: usize, const NB: usize>(
        blk: &[f32],
        dim: usize,
        xt: &[f32],
        out: &mut [[[f32; LANES]; NB]; F],
    ) {
        // SAFETY: this module exists only in builds that target avx2 + fma (its cfg), so
        // every CPU running them has both.
        unsafe { super::dots_avx2::<F, NB>(blk, dim, xt, out, LANES / 8) }
    }

    /// [`dots`] of the first 16 lanes of one block only (the rest of `out` as it was).
    #[inline]
    pub(crate) fn dots_head<const F: usize>(
        blk: &[f32],
        dim: usize,
        xt: &[f32],
        out: &mut [[[f32; LANES]; 1]; F],
    ) {
        // SAFETY: as in `dots`.
        unsafe { super::dots_avx2::<F, 1>(blk, dim, xt, out, 2) }
    }
}

/// The AVX-512 kernels under the names [`super::kernels`] gives them.
#[cfg(target_feature = "avx512f")]
pub(crate) mod avx512 {
    use super::LANES;

    /// The portable [`apply`](crate::bmu::portable::apply), vectorised by the compiler: no
    /// AVX-512 version is written, as there was no AVX-512 CPU to measure one on.
    pub(crate) use crate::bmu::portable::apply;

    /// The portable [`offer`](crate::bmu::portable::offer): its select-and-store becomes
    /// AVX-512 masked stores, which are native there.
    pub(crate) use crate::bmu::portable::offer;

    /// The portable [`min_score`](crate::bmu::portable::min_score),
    /// [`block_mins`](crate::bmu::portable::block_mins) and
    /// [`dots_head`](crate::bmu::portable::dots_head) (over the AVX-512 `dots`).
    pub(crate) use crate::bmu::portable::{block_mins, dots_head, min_score};

    /// [`super::dots_avx512`].
    #[inline]
    pub(crate) fn dots<const F: usize, const NB: usize>(
        blk: &[f32],
        dim: usize,
        xt: &[f32],
        out: &mut [[[f32; LANES]; NB]; F],
    ) {
        // SAFETY: this module exists only in builds that target avx512f (its cfg), so every
        // CPU running them has it.
        unsafe { super::dots_avx512::<F, NB>(blk, dim, xt, out) }
    }
}
