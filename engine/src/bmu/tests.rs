//! Tests of the BMU search: brute force, ties, the kernels against the portable ones.

use super::*;
use proptest::prelude::*;

fn brute(map: &Map, x: &[f32]) -> Vec<f64> {
    (0..map.len())
        .map(|n| {
            x.iter()
                .zip(map.node(n))
                .map(|(&a, &b)| (a as f64 - b as f64).powi(2))
                .sum()
        })
        .collect()
}

/// The returned node must be a minimiser up to rounding of the ranking formula.
fn assert_near_min(map: &Map, x: &[f32], got: u32) {
    let d = brute(map, x);
    let min = d.iter().cloned().fold(f64::INFINITY, f64::min);
    let scale: f64 = x.iter().map(|&v| (v as f64).powi(2)).sum::<f64>()
        + map
            .node(got as usize)
            .iter()
            .map(|&v| (v as f64).powi(2))
            .sum::<f64>();
    let tol = 1e-4 * min + 1e-5 * scale;
    assert!(
        d[got as usize] - min <= tol,
        "node {got}: {} vs min {min}",
        d[got as usize]
    );
}

pub(super) fn lcg_map(nx: usize, ny: usize, dim: usize, seed: u64) -> Map {
    let mut s = seed;
    let nodes = (0..nx * ny * dim)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect();
    Map { nx, ny, dim, nodes }
}

fn arb_case() -> impl Strategy<Value = (Map, Vec<f32>)> {
    (1usize..12, 1usize..12, 1usize..70, 0usize..40).prop_flat_map(|(nx, ny, dim, nf)| {
        (
            proptest::collection::vec(-3.0f32..3.0, nx * ny * dim),
            proptest::collection::vec(-3.0f32..3.0, nf * dim),
        )
            .prop_map(move |(nodes, frames)| (Map { nx, ny, dim, nodes }, frames))
    })
}

proptest! {
    #[test]
    fn matches_brute_force((map, frames) in arb_case()) {
        let s = BmuSearcher::new(&map);
        let got = s.bmus(&frames);
        let (got2, dist) = s.bmus_with_dist(&frames);
        prop_assert_eq!(&got, &got2);
        for (f, x) in frames.chunks_exact(map.dim).enumerate() {
            assert_near_min(&map, x, got[f]);
            prop_assert_eq!(s.bmu(x), got[f]);
            let (b1, b2) = s.two_best(x);
            prop_assert_eq!(b1, got[f]);
            if map.len() > 1 {
                prop_assert!(b1 != b2);
                // b2 is the best of the others.
                let d = brute(&map, x);
                let min2 = (0..map.len()).filter(|&n| n as u32 != b1)
                    .map(|n| d[n]).fold(f64::INFINITY, f64::min);
                prop_assert!(d[b2 as usize] - min2 <= 1e-4 * min2 + 1e-4);
            }
            let exact = d_exact(&map, x, got[f]);
            prop_assert!((dist[f] - exact).abs() <= 1e-5 * (1.0 + exact));
            assert_near_min(&map, x, nearest(&map, x));
        }
    }
}

fn d_exact(map: &Map, x: &[f32], n: u32) -> f32 {
    sq_dist(x, map.node(n as usize)).sqrt()
}

#[test]
fn ties_go_to_the_smallest_id() {
    // Nodes 3, 40 and 70 hold the same vector, the rest are far away.
    let mut map = lcg_map(9, 9, 16, 7);
    for v in map.nodes.iter_mut() {
        *v += 10.0;
    }
    let target: Vec<f32> = (0..16).map(|d| d as f32 * 0.1).collect();
    for n in [70usize, 40, 3] {
        map.nodes[n * 16..(n + 1) * 16].copy_from_slice(&target);
    }
    let s = BmuSearcher::new(&map);
    assert_eq!(s.bmu(&target), 3);
    assert_eq!(s.two_best(&target), (3, 40));
    assert_eq!(s.bmus(&target.repeat(9)), vec![3; 9]);
    assert_eq!(nearest(&map, &target), 3);
    // The running minimum is kept per lane of a block: ties in one lane of two blocks
    // (8 and 40), and a later block's lower lane against an earlier block's higher one
    // (33 against 9), on a map whose other nodes are far.
    for (nodes, want) in [([40usize, 8], 8u32), ([33, 9], 9)] {
        let mut map = lcg_map(9, 9, 16, 7);
        map.nodes.iter_mut().for_each(|v| *v += 10.0);
        for n in nodes {
            map.nodes[n * 16..(n + 1) * 16].copy_from_slice(&target);
        }
        let s = BmuSearcher::new(&map);
        assert_eq!(s.bmu(&target), want);
        assert_eq!(s.bmus(&target.repeat(7)), vec![want; 7]);
    }
}

/// The build's `offer` kernel keeps the same scores and blocks as the portable one, bit
/// for bit, over blocks with NaN, ±∞, ties and equal-score runs.
#[test]
fn the_offer_kernel_matches_the_portable_one() {
    // Values in [-2, 2) from `lcg_map`, a scattered few NaN, ±∞ or rounded (ties).
    let raw = lcg_map(1, 400, LANES, 5).nodes;
    let mut values = raw.iter().enumerate().map(|(i, &v)| match i * 7919 % 23 {
        0 => f32::NAN,
        1 => f32::INFINITY,
        2 => f32::NEG_INFINITY,
        3..=6 => (2.0 * v).round(),
        _ => 2.0 * v,
    });
    let mut next = || values.next().unwrap();
    let (mut gs, mut gb) = ([f32::INFINITY; LANES], [0u32; LANES]);
    let (mut ws, mut wb) = (gs, gb);
    for b in 0..200u32 {
        let norms: [f32; LANES] = std::array::from_fn(|_| next().abs());
        let dots: [f32; LANES] = std::array::from_fn(|_| next());
        kernels::offer(&mut gs, &mut gb, b, &norms, &dots);
        portable::offer(&mut ws, &mut wb, b, &norms, &dots);
        assert_eq!(gb, wb, "block {b}");
        assert!(gs.iter().zip(&ws).all(|(g, w)| g.to_bits() == w.to_bits()));
    }
    assert!(gs.iter().all(|v| !v.is_nan()));
}

#[test]
fn tile_and_single_paths_agree_bitwise() {
    let map = lcg_map(21, 21, 48, 1);
    let frames = lcg_map(1, 1003, 48, 2).nodes;
    let s = BmuSearcher::new(&map);
    let all = s.bmus(&frames);
    for (x, &b) in frames.chunks_exact(48).zip(&all) {
        assert_eq!(s.bmu(x), b);
        assert_near_min(&map, x, b);
    }
}

#[test]
fn nan_frames_do_not_panic() {
    let map = lcg_map(5, 5, 8, 3);
    let s = BmuSearcher::new(&map);
    let x = [f32::NAN; 8];
    assert!(s.bmu(&x) < 25);
    let (a, b) = s.two_best(&x);
    assert!(a < 25 && b < 25 && a != b);
}

/// Throughput on the paper's map size; run with
/// `cargo test --release -p motionmap-engine --lib bmu::tests::throughput -- --ignored --nocapture`.
#[test]
#[ignore]
fn throughput() {
    let map = lcg_map(21, 21, 48, 1);
    let frames = lcg_map(1, 400_000, 48, 2).nodes;
    let s = BmuSearcher::new(&map);
    let mut out = vec![0u32; 400_000];
    for _ in 0..2 {
        let t = std::time::Instant::now();
        s.bmus_into(&frames, &mut out);
        let dt = t.elapsed().as_secs_f64();
        eprintln!("1 thread: {:.2} M frames/s", 0.4 / dt);
        let t = std::time::Instant::now();
        let par = s.bmus(&frames);
        let dt = t.elapsed().as_secs_f64();
        eprintln!(
            "{} threads: {:.2} M frames/s",
            rayon::current_num_threads(),
            0.4 / dt
        );
        assert_eq!(par, out);
    }
}
