//! Times in-process searches on a daemon's index database, to see where a slow query's time
//! goes (issue 5), search and ranking apart (issue 13). `cargo run --release --example search_profile -- DB [T ...]`.

use motionmap_daemon::store::Store;
use motionmap_engine::index::{self, Index, Query};
use motionmap_engine::rank::{self, Order, Scorer, Track};
use std::collections::HashMap;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let db = args.next().expect("usage: search_profile DB [T ...]");
    let ts: Vec<f32> = args.map(|a| a.parse().expect("T")).collect();
    let snap = Store::open(db.as_ref())
        .expect("open")
        .load()
        .expect("load");
    let g = snap.generation.expect("a trained map");
    let index = Index::from_runs(g.map.len(), snap.runs);
    println!(
        "{} files, {} runs, {} nodes",
        index.files(),
        index.n_runs(),
        g.map.len()
    );
    let bmus = snap.bmus;
    let paths: HashMap<u32, Vec<f32>> = bmus
        .iter()
        .map(|(f, b)| (*f, rank::path_lengths(&g.map, b)))
        .collect();
    let by_file: HashMap<u32, Track> = bmus
        .iter()
        .map(|(f, b)| {
            let path = &paths[f];
            (*f, Track { nodes: b, path })
        })
        .collect();
    let unit = rank::unit(&g.map);
    for &t in if ts.is_empty() {
        &[0.0, 0.12, 0.25, 0.5][..]
    } else {
        &ts[..]
    } {
        for n in [1usize, 2, 4] {
            let mut lat = Vec::new();
            let mut expand_s = 0.0;
            let mut segs = 0;
            let mut rank_lat = Vec::new();
            for (_, b) in bmus.iter().take(200) {
                let keys: Vec<u32> = (0..n).map(|k| b[(2 * k + 1) * b.len() / (2 * n)]).collect();
                let t0 = Instant::now();
                for &k in &keys {
                    std::hint::black_box(index::expand(&g.map, k, t));
                }
                expand_s += t0.elapsed().as_secs_f64();
                let q = Query::new(keys, t, None).unwrap();
                let t0 = Instant::now();
                let r = index::search(&index, &g.map, &q).unwrap();
                lat.push(t0.elapsed());
                segs += r.segments.len();
                let t0 = Instant::now();
                let mut scored = Scorer::new(&g.map, unit, q.keys())
                    .score_all(&r.segments, |f| by_file.get(&f).copied());
                rank::best(&mut scored, Order::Rank, 100);
                std::hint::black_box(&scored);
                rank_lat.push(t0.elapsed());
            }
            lat.sort();
            rank_lat.sort();
            println!(
                "T {t} keys {n}: search p50 {:?} p99 {:?} max {:?}; rank best 100 p50 {:?} p99 {:?}; expand alone {:.0} µs/query; {} segments/query",
                lat[lat.len() / 2],
                lat[lat.len() * 99 / 100],
                lat.last().unwrap(),
                rank_lat[rank_lat.len() / 2],
                rank_lat[rank_lat.len() * 99 / 100],
                expand_s * 1e6 / lat.len() as f64,
                segs / lat.len()
            );
        }
    }
}
