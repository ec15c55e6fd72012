//! Times in-process searches on a daemon's index database, to see where a slow query's time
//! goes: the serving generation loaded as the daemon loads it, then its own `search` (the
//! paper's steps, scoring, and the re-ranking on the stored frames the daemon reads through
//! [`StoredTakes`]), each phase apart, beside the expansion alone.
//! `cargo run --release --example search_profile -- DB [T ...]`.

use motionmap_daemon::archive::StoredTakes;
use motionmap_daemon::store::Store;
use motionmap_engine::generation::{Generation, Ranking};
use motionmap_engine::index::{self, Index, Query};
use motionmap_engine::narrow::Narrow;
use motionmap_engine::rank::Order;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let db = args.next().expect("usage: search_profile DB [T ...]");
    let ts: Vec<f32> = args.map(|a| a.parse().expect("T")).collect();
    let store = Store::open(db.as_ref()).expect("open");
    let snap = store.load().expect("load");
    let stored = StoredTakes::new(&store, Vec::new());
    let record = snap.generation.expect("a trained map");
    let index = Index::from_runs(record.map.len(), snap.runs);
    let firsts: Vec<(u32, Vec<u32>)> = snap.bmus.iter().take(200).cloned().collect();
    let nodes = snap.bmus.into_iter().map(|(f, b)| (f, b.into())).collect();
    let g = Generation::with_index(record, nodes, index);
    println!(
        "{} files, {} runs, {} nodes",
        g.index().files(),
        g.index().n_runs(),
        g.map().len()
    );
    let ranking = Ranking::new(Order::Rank, 100);
    for &t in if ts.is_empty() {
        &[0.0, 0.12, 0.25, 0.5][..]
    } else {
        &ts[..]
    } {
        for n in [1usize, 2, 4] {
            let (mut lat, mut expand_s, mut segs) = (Vec::new(), 0.0, 0);
            let (mut first, mut reread, mut frames) = (Vec::new(), Vec::new(), Vec::new());
            for (_, b) in &firsts {
                let keys: Vec<u32> = (0..n).map(|k| b[(2 * k + 1) * b.len() / (2 * n)]).collect();
                let t0 = Instant::now();
                for &k in &keys {
                    std::hint::black_box(index::expand(g.map(), k, t));
                }
                expand_s += t0.elapsed().as_secs_f64();
                let q = Query::new(keys, t, None).unwrap();
                let t0 = Instant::now();
                let planned = g.plan(q, false).unwrap();
                let candidates = g.search(&planned, &ranking, &Narrow::all()).unwrap();
                let t1 = Instant::now();
                let answer = candidates.rerank(&stored);
                let t2 = Instant::now();
                lat.push(t2 - t0);
                first.push(t1 - t0);
                reread.push(t2 - t1);
                segs += answer.total;
                frames.push(
                    answer
                        .hits
                        .iter()
                        .map(|h| (h.end - h.start + 1) as u64)
                        .sum::<u64>(),
                );
            }
            for v in [&mut lat, &mut first, &mut reread] {
                v.sort();
            }
            frames.sort();
            let q = |v: &[std::time::Duration], p: usize| v[v.len() * p / 100];
            println!(
                "T {t} keys {n}: search and rank on the stored frames (best 100) p50 {:?} p99 {:?} max {:?} (first phase p50 {:?} p99 {:?}, re-ranking p50 {:?} p99 {:?}); expand alone {:.0} µs/query; {} segments/query; frames of the hits p50 {} p99 {}",
                q(&lat, 50),
                q(&lat, 99),
                lat.last().unwrap(),
                q(&first, 50),
                q(&first, 99),
                q(&reread, 50),
                q(&reread, 99),
                expand_s * 1e6 / lat.len() as f64,
                segs / lat.len(),
                frames[frames.len() / 2],
                frames[frames.len() * 99 / 100]
            );
        }
    }
    stored.check().expect("stored vectors");
}
