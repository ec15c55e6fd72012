//! Explicit SIMD kernels for the blocked layout of [`super::Blocked`] (LLVM's
//! auto-vectoriser does not reliably keep these register tiles in registers): the BMU dot
//! products and the online trainer's updates, for AVX-512 and for AVX2 + FMA.

// Register tiles read best as index loops.
#![allow(dead_code, clippy::needless_range_loop)]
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
/// spill (16 ymm registers against AVX-512's 32). Same operations in the same order as
/// [`super::portable::dots`] with FMA: one chain over d per node and frame.
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
pub(crate) fn dots_avx2<const F: usize, const NB: usize>(
    blk: &[f32],
    dim: usize,
    xt: &[f32],
    out: &mut [[[f32; LANES]; NB]; F],
) {
    const V: usize = LANES / 8;
    let pass = const { avx2_pass(F, NB) };
    let stride = dim * LANES;
    assert!(blk.len() >= NB * stride && xt.len() >= dim * F);
    let mut v0 = 0;
    while v0 < V {
        // Only `pass` of the V entries are used: the rest are optimised away.
        let mut acc = [[[_mm256_setzero_ps(); V]; NB]; F];
        for d in 0..dim {
            let xs: &[f32; F] = xt[d * F..d * F + F].try_into().unwrap();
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

/// One online-SOM update of a block with AVX2 + FMA: m += h·(x − m) per node (h = 0
/// leaves a node bit-for-bit unchanged). Same operations as the portable version in
/// [`super::portable`].
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn update_block_avx2(block: &mut [f32], h: &[f32; LANES], x: &[f32]) {
    const V: usize = LANES / 8;
    assert!(block.len() >= x.len() * LANES);
    let mut hv = [_mm256_setzero_ps(); V];
    for (v, hv) in hv.iter_mut().enumerate() {
        // SAFETY: h has LANES = 8 * V floats.
        *hv = unsafe { _mm256_loadu_ps(h.as_ptr().add(8 * v)) };
    }
    let base = block.as_mut_ptr();
    for (d, &xd) in x.iter().enumerate() {
        let xv = _mm256_set1_ps(xd);
        for (v, &hv) in hv.iter().enumerate() {
            // SAFETY: d * LANES + 8 * v + 8 <= x.len() * LANES <= block.len() (asserted).
            unsafe {
                let p = base.add(d * LANES + 8 * v);
                let m = _mm256_loadu_ps(p);
                _mm256_storeu_ps(p, _mm256_fmadd_ps(hv, _mm256_sub_ps(xv, m), m));
            }
        }
    }
}

/// [`update_block_avx2`] that also writes to `out` the dot products of the next sample
/// `xn` with the updated vectors, in four partial sums over d mod 4 added as
/// (s0 + s1) + (s2 + s3): the same operations as the portable version in
/// [`super::portable`]. Half a block (16 nodes, one cache line per dimension) at a time, so
/// that the 4 × 2 accumulators, the factors and the broadcasts fit in 16 ymm registers.
#[cfg(not(target_feature = "avx512f"))]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn update_dots_avx2(
    block: &mut [f32],
    h: &[f32; LANES],
    x: &[f32],
    xn: &[f32],
    out: &mut [f32; LANES],
) {
    const HALF: usize = LANES / 16;
    let dim = x.len();
    assert!(block.len() >= dim * LANES && xn.len() == dim);
    let base = block.as_mut_ptr();
    for half in 0..2 {
        let off = half * LANES / 2;
        let mut hv = [_mm256_setzero_ps(); HALF];
        for (v, hv) in hv.iter_mut().enumerate() {
            // SAFETY: off + 8 * v + 8 <= LANES = h.len().
            *hv = unsafe { _mm256_loadu_ps(h.as_ptr().add(off + 8 * v)) };
        }
        let mut acc = [[_mm256_setzero_ps(); HALF]; 4];
        // A macro, not a closure, as in `update_dots_avx512`.
        macro_rules! step {
            ($d:expr, $r:expr) => {{
                let d = $d;
                // SAFETY: d < dim = x.len() = xn.len() (asserted); unchecked, as the
                // bounds checks cost 10 % of this loop.
                let (xv, nv) = unsafe {
                    (
                        _mm256_set1_ps(*x.get_unchecked(d)),
                        _mm256_set1_ps(*xn.get_unchecked(d)),
                    )
                };
                for v in 0..HALF {
                    // SAFETY: d * LANES + off + 8 * v + 8 <= dim * LANES <= block.len().
                    unsafe {
                        let p = base.add(d * LANES + off + 8 * v);
                        let m = _mm256_loadu_ps(p);
                        let m = _mm256_fmadd_ps(hv[v], _mm256_sub_ps(xv, m), m);
                        _mm256_storeu_ps(p, m);
                        acc[$r][v] = _mm256_fmadd_ps(nv, m, acc[$r][v]);
                    }
                }
            }};
        }
        let mut d = 0;
        while d + 4 <= dim {
            step!(d, 0);
            step!(d + 1, 1);
            step!(d + 2, 2);
            step!(d + 3, 3);
            d += 4;
        }
        while d < dim {
            step!(d, 0);
            d += 1;
        }
        for v in 0..HALF {
            let sum = _mm256_add_ps(
                _mm256_add_ps(acc[0][v], acc[1][v]),
                _mm256_add_ps(acc[2][v], acc[3][v]),
            );
            // SAFETY: off + 8 * v + 8 <= LANES = out.len().
            unsafe { _mm256_storeu_ps(out.as_mut_ptr().add(off + 8 * v), sum) };
        }
    }
}

/// Unaligned load of 16 floats. A masked load: `_mm512_loadu_ps` goes through
/// `ptr::read_unaligned`, whose debug checks make test builds 8× slower.
///
/// # Safety
/// `p..p + 16` must be readable.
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
        for j in 0..NB {
            // SAFETY: j * stride + d * LANES + LANES <= NB * stride <= blk.len() (asserted).
            let mut cols = [_mm512_setzero_ps(); V];
            for (v, c) in cols.iter_mut().enumerate() {
                // SAFETY: as above.
                *c = unsafe { load16(blk.as_ptr().add(j * stride + d * LANES + 16 * v)) };
            }
            for f in 0..F {
                let xv = _mm512_set1_ps(xt[d * F + f]);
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

/// One online-SOM update of a block: m += h·(x − m) per node (h = 0 leaves a node
/// bit-for-bit unchanged). Same operations as the version in [`super::portable`].
#[cfg(target_feature = "avx512f")]
#[target_feature(enable = "avx512f")]
pub(crate) fn update_block_avx512(block: &mut [f32], h: &[f32; LANES], x: &[f32]) {
    const V: usize = LANES / 16;
    assert!(block.len() >= x.len() * LANES);
    let mut hv = [_mm512_setzero_ps(); V];
    for (v, hv) in hv.iter_mut().enumerate() {
        // SAFETY: h has LANES = 16 * V floats.
        *hv = unsafe { load16(h.as_ptr().add(16 * v)) };
    }
    let base = block.as_mut_ptr();
    for (d, &xd) in x.iter().enumerate() {
        let xv = _mm512_set1_ps(xd);
        for (v, &hv) in hv.iter().enumerate() {
            // SAFETY: d * LANES + 16 * v + 16 <= x.len() * LANES <= block.len() (asserted).
            unsafe {
                let p = base.add(d * LANES + 16 * v);
                let m = load16(p);
                store16(p, _mm512_fmadd_ps(hv, _mm512_sub_ps(xv, m), m));
            }
        }
    }
}

/// [`update_block_avx512`] that also writes to `out` the dot products of the next sample `xn`
/// with the updated vectors, in four partial sums over d mod 4 (so that the FMA chains
/// do not bound the loop), added as (s0 + s1) + (s2 + s3). Same operations as the
/// version in [`super::portable`].
#[cfg(target_feature = "avx512f")]
#[target_feature(enable = "avx512f")]
pub(crate) fn update_dots_avx512(
    block: &mut [f32],
    h: &[f32; LANES],
    x: &[f32],
    xn: &[f32],
    out: &mut [f32; LANES],
) {
    const V: usize = LANES / 16;
    let dim = x.len();
    assert!(block.len() >= dim * LANES && xn.len() == dim);
    let mut hv = [_mm512_setzero_ps(); V];
    for (v, hv) in hv.iter_mut().enumerate() {
        // SAFETY: h has LANES = 16 * V floats.
        *hv = unsafe { load16(h.as_ptr().add(16 * v)) };
    }
    let base = block.as_mut_ptr();
    let mut acc = [[_mm512_setzero_ps(); V]; 4];
    // A macro, not a closure: a closure would not inherit the target feature, and
    // without inlining (opt-level < 3) every intrinsic in it becomes a call (8× slower).
    // The partial sum index is a constant in each expansion, so `acc` stays in registers.
    macro_rules! step {
        ($d:expr, $r:expr) => {{
            let d = $d;
            let xv = _mm512_set1_ps(x[d]);
            let nv = _mm512_set1_ps(xn[d]);
            for v in 0..V {
                // SAFETY: d * LANES + 16 * v + 16 <= dim * LANES <= block.len().
                unsafe {
                    let p = base.add(d * LANES + 16 * v);
                    let m = load16(p);
                    let m = _mm512_fmadd_ps(hv[v], _mm512_sub_ps(xv, m), m);
                    store16(p, m);
                    acc[$r][v] = _mm512_fmadd_ps(nv, m, acc[$r][v]);
                }
            }
        }};
    }
    let mut d = 0;
    while d + 4 <= dim {
        step!(d, 0);
        step!(d + 1, 1);
        step!(d + 2, 2);
        step!(d + 3, 3);
        d += 4;
    }
    while d < dim {
        step!(d, 0);
        d += 1;
    }
    for v in 0..V {
        let sum = _mm512_add_ps(
            _mm512_add_ps(acc[0][v], acc[1][v]),
            _mm512_add_ps(acc[2][v], acc[3][v]),
        );
        // SAFETY: out has LANES = 16 * V floats.
        unsafe { store16(out.as_mut_ptr().add(16 * v), sum) };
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
        unsafe { super::dots_avx2::<F, NB>(blk, dim, xt, out) }
    }

    /// [`super::update_block_avx2`].
    #[inline]
    pub(crate) fn update_block(block: &mut [f32], h: &[f32; LANES], x: &[f32]) {
        // SAFETY: as in `dots`.
        unsafe { super::update_block_avx2(block, h, x) }
    }

    /// [`super::update_dots_avx2`].
    #[inline]
    pub(crate) fn update_dots(
        block: &mut [f32],
        h: &[f32; LANES],
        x: &[f32],
        xn: &[f32],
        out: &mut [f32; LANES],
    ) {
        // SAFETY: as in `dots`.
        unsafe { super::update_dots_avx2(block, h, x, xn, out) }
    }
}

/// The AVX-512 kernels under the names [`super::kernels`] gives them.
#[cfg(target_feature = "avx512f")]
pub(crate) mod avx512 {
    use super::LANES;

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

    /// [`super::update_block_avx512`].
    #[inline]
    pub(crate) fn update_block(block: &mut [f32], h: &[f32; LANES], x: &[f32]) {
        // SAFETY: as in `dots`.
        unsafe { super::update_block_avx512(block, h, x) }
    }

    /// [`super::update_dots_avx512`].
    #[inline]
    pub(crate) fn update_dots(
        block: &mut [f32],
        h: &[f32; LANES],
        x: &[f32],
        xn: &[f32],
        out: &mut [f32; LANES],
    ) {
        // SAFETY: as in `dots`.
        unsafe { super::update_dots_avx512(block, h, x, xn, out) }
    }
}
