//! The pipeline benchmark: every stage's throughput on the shared takes and on a synthetic
//! archive of a million frames (four rigs), the real daemon's cold index until settled with
//! its peak memory and database size, search latency by key count, and the sample-selection
//! curve.
//!
//! `cargo bench --bench pipeline` (builds the release `motionmapd` first; the synthetic
//! archive is written once to `target/bench-archive-1m`). `-- --quick` skips the 1 M part.
//! `-- --daemon-1m` runs only the daemon on the 1 M archive (the search and clip latency tables).
//! `-- --scale` runs only the real daemon's cold start on growing archives (a mixed 80 k
//! one of 600 takes, then 100 k to 5 M frames: `motionmap_testkit::scale_archive`) and prints
//! how time and memory grow, stage by stage from the daemon's log (`MM_SCALE_FRAMES=100000`
//! for one size; `MM_SCALE_EPOCHS=1000` adds the shared and 80 k rows at that many epochs;
//! then archives of short distinct takes, `MM_SCALE_SHORT=5000000` for one size). After each
//! cold start it restarts the settled daemon three ways (`pipeline/restart.rs`). Each archive of
//! short takes is also started with the page cache dropped, where the bench may (root).

use motionmap_client::Client;
use motionmap_daemon::store::{FileRecord, FileState, IndexedTake, Store};
use motionmap_engine::bmu::BmuSearcher;
use motionmap_engine::generation::build::{self, TrainSpec};
use motionmap_engine::{bvh, pose, samples, synth};
use motionmap_proto as pb;
use motionmap_testkit::{Daemon, mixed_archive, scale_archive, shared_takes, temp_dir};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[path = "pipeline/restart.rs"]
mod restart;

fn rate(n: usize, d: Duration) -> String {
    let r = n as f64 / d.as_secs_f64();
    if r > 1e6 {
        format!("{:.2} M/s", r / 1e6)
    } else {
        format!("{:.0} k/s", r / 1e3)
    }
}

/// Every stage in-process over `files`; returns the posture vectors.
fn stages(label: &str, files: &[PathBuf]) -> Vec<Vec<f32>> {
    let t = Instant::now();
    let bytes: Vec<Vec<u8>> = files.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let read = t.elapsed();
    let mb: usize = bytes.iter().map(Vec::len).sum();
    let t = Instant::now();
    let motions: Vec<motionmap_engine::motion::Motion> =
        bytes.par_iter().map(|b| bvh::parse(b).unwrap()).collect();
    let parse = t.elapsed();
    drop(bytes);
    let frames: usize = motions.iter().map(|m| m.frames).sum();
    let t = Instant::now();
    let vectors: Vec<Vec<f32>> = motions
        .iter()
        .map(|m| pose::posture_vectors(m).unwrap())
        .collect();
    let posture = t.elapsed();
    drop(motions);
    let input: Vec<(u32, &[f32])> = vectors
        .iter()
        .enumerate()
        .map(|(i, v)| (i as u32, v.as_slice()))
        .collect();
    // The daemon's own steps (`generation::build`): samples, the map, every take's nodes.
    let target = samples::default_target(frames);
    let t = Instant::now();
    let set = build::select_samples(pose::DIM, frames, &input.as_slice(), target);
    let select = t.elapsed();
    let spec = TrainSpec::default();
    let cfg = spec.config(set.len());
    let t = Instant::now();
    let map = build::train(&set, &spec, &mut |_, _| true).unwrap().map;
    let train = t.elapsed();
    let searcher = BmuSearcher::new(&map);
    let t = Instant::now();
    let nodes = build::map_takes(&searcher, &input.as_slice());
    let bmu = t.elapsed();
    let bmus: Vec<Vec<u32>> = (0..vectors.len())
        .map(|i| nodes[&(i as u32)].to_vec())
        .collect();
    drop(nodes);
    // The same nodes without the bound that skips blocks: the same-run baseline, on this
    // archive's own map (the bound's 12 directions were chosen on the shared takes' map).
    let t = Instant::now();
    let exhaustive: Vec<Vec<u32>> = vectors
        .iter()
        .map(|v| searcher.bmus_exhaustive(v))
        .collect();
    let bmu_exhaustive = t.elapsed();
    assert_eq!(
        bmus, exhaustive,
        "{label}: the pruned and exhaustive searches differ"
    );
    drop(exhaustive);
    let dir = temp_dir("bench-store");
    let store = Store::open(&dir.join("s.redb")).unwrap();
    let t = Instant::now();
    for (i, (v, b)) in vectors.iter().zip(&bmus).enumerate() {
        let record = FileRecord {
            id: i as u32,
            path: format!("f{i}.bvh"),
            size: 0,
            mtime_ns: 0,
            hash: 0,
            state: FileState::Indexed,
            frames: (v.len() / pose::DIM) as u32,
            frame_time: 0.03,
            error: None,
            skeleton: None,
        };
        store
            .put_indexed(&IndexedTake {
                record: &record,
                vectors: v,
                new_samples: &[],
                bmus: Some((1, b)),
                facts: None,
            })
            .unwrap();
    }
    let store_t = t.elapsed();
    drop(store);
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "## stages, {label}: {} files, {frames} frames, {:.0} MB",
        files.len(),
        mb as f64 / 1e6
    );
    println!("| stage | time | throughput |\n| --- | --- | --- |");
    println!(
        "| read files | {read:.2?} | {:.0} MB/s |",
        mb as f64 / 1e6 / read.as_secs_f64()
    );
    println!(
        "| parse (2 threads) | {parse:.2?} | {:.0} MB/s, {} frames |",
        mb as f64 / 1e6 / parse.as_secs_f64(),
        rate(frames, parse)
    );
    println!(
        "| posture vectors | {posture:.2?} | {} frames |",
        rate(frames, posture)
    );
    println!(
        "| samples: ε for {target}, then the selection ({} samples) | {select:.2?} | {} frames |",
        set.len(),
        rate(frames, select)
    );
    println!(
        "| SOM {}x{} {}, {} epochs | {train:.2?} | |",
        cfg.nx,
        cfg.ny,
        cfg.trainer.name(),
        cfg.epochs
    );
    println!(
        "| BMU ({} nodes, the daemon's batches) | {bmu:.2?} | {} frames |",
        map.len(),
        rate(frames, bmu)
    );
    println!(
        "| BMU, exhaustive (every node scored) | {bmu_exhaustive:.2?} | {} frames |",
        rate(frames, bmu_exhaustive)
    );
    println!(
        "| store (one transaction per take) | {store_t:.2?} | {} frames |",
        rate(frames, store_t)
    );
    vectors
}

/// The selection curve: time of ε bisection + selection on growing prefixes.
fn selection_curve(vectors: &[Vec<f32>]) {
    println!(
        "## sample selection scaling\n| frames | samples | bisection | selection |\n| --- | --- | --- | --- |"
    );
    for want in [100_000usize, 300_000, 1_000_000] {
        let mut input = Vec::new();
        let mut frames = 0;
        for (i, v) in vectors.iter().enumerate() {
            if frames >= want {
                break;
            }
            frames += v.len() / pose::DIM;
            input.push((i as u32, v.as_slice()));
        }
        if frames < want {
            break;
        }
        let target = samples::default_target(frames);
        let t = Instant::now();
        let eps = samples::eps_for_target(pose::DIM, &input, target);
        let bisect = t.elapsed();
        let t = Instant::now();
        let n = samples::select(pose::DIM, eps, &input).len();
        println!("| {frames} | {n} | {bisect:.2?} | {:.2?} |", t.elapsed());
    }
}

fn peak_rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches(" kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

fn dir_size(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
}

async fn daemon_run(label: &str, archive: &Path, files: u64) {
    let dir = temp_dir("bench-pipeline");
    let db = dir.join("index.redb");
    let t0 = Instant::now();
    let daemon = Daemon::start(archive, &db, &[]);
    let client = Client::connect(&daemon.url).await.unwrap();
    let mut indexed_at = None;
    loop {
        let s = client.status().await.unwrap();
        if indexed_at.is_none() && s.files_indexed + s.files_failed == files {
            indexed_at = Some(t0.elapsed());
        }
        if indexed_at.is_some() && s.generation >= 1 && !s.training {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(1800), "timed out: {s:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let settled = t0.elapsed();
    let s = client.status().await.unwrap();
    let rss = peak_rss_kib(daemon.pid());
    println!("## daemon cold index, {label}");
    println!(
        "{} takes, {} frames: indexed after {:.2?}, settled (first map, {} samples, {}x{}) after {settled:.2?}; peak RSS {:.0} MiB; db {:.0} MB",
        s.files_indexed,
        s.frames,
        indexed_at.unwrap(),
        s.samples,
        s.grid.unwrap().nx,
        s.grid.unwrap().ny,
        rss as f64 / 1024.0,
        dir_size(&db) as f64 / 1e6
    );
    // Search latency: keys from the takes' own frames, 1, 2 and 4 keys, T = 0 and widened.
    let listed = client.list_files("", 0, 400).await.unwrap().files;
    let mut keysets: Vec<Vec<u32>> = Vec::new();
    for f in listed.iter().filter(|f| f.frames >= 10).take(200) {
        let mut ks = Vec::new();
        for q in [1, 3, 5, 7] {
            ks.push(
                client
                    .locate(&f.path, f.frames as u32 * q / 8)
                    .await
                    .unwrap()
                    .node,
            );
        }
        keysets.push(ks);
    }
    // T in body lengths: 0.12 widens a key by a few nodes on the 1 M map, 0.5 by hundreds.
    println!("| keys | T | p50 | p99 | mean segments |\n| --- | --- | --- | --- | --- |");
    for n in [1usize, 2, 4] {
        for t in [0.0, 0.12, 0.25, 0.5] {
            let mut lat = Vec::new();
            let mut segs = 0usize;
            for round in 0..5 {
                for ks in &keysets {
                    let keys: Vec<u32> = if n == 4 {
                        ks.clone()
                    } else if n == 2 {
                        vec![ks[1], ks[3]]
                    } else {
                        vec![ks[(round) % 4]]
                    };
                    let t0 = Instant::now();
                    let r = client
                        .search(pb::SearchRequest {
                            keys,
                            threshold: t,
                            limit: 100,
                            ..Default::default()
                        })
                        .await
                        .unwrap();
                    lat.push(t0.elapsed());
                    segs += r.total as usize;
                }
            }
            lat.sort();
            println!(
                "| {n} | {t} | {:.1?} | {:.1?} | {:.0} |",
                lat[lat.len() / 2],
                lat[lat.len() * 99 / 100],
                segs as f64 / lat.len() as f64
            );
        }
    }
    like_latency(&client, &listed).await;
    drop(daemon);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 13: query by example clip over gRPC: clips of 30–70 % of up to 200 takes, best 20.
async fn like_latency(client: &Client, listed: &[pb::FileInfo]) {
    let mut lat = Vec::new();
    let mut candidates = 0u64;
    for round in 0..3 {
        for f in listed.iter().filter(|f| f.frames >= 10).take(200) {
            let frames = f.frames as u32;
            let (start, end) = (frames * (3 + round) / 10, frames * (6 + round) / 10);
            let t0 = Instant::now();
            let r = client
                .search_like(pb::SearchLikeRequest {
                    file: f.path.clone(),
                    start,
                    end,
                    limit: 20,
                    ..Default::default()
                })
                .await
                .unwrap();
            lat.push(t0.elapsed());
            candidates += r.total;
        }
    }
    lat.sort();
    println!(
        "query by example clip (30–60 %, 40–70 %, 50–80 % of each take, best 20): p50 {:.1?}, p99 {:.1?}, mean {:.0} candidate segments",
        lat[lat.len() / 2],
        lat[lat.len() * 99 / 100],
        candidates as f64 / lat.len() as f64
    );
}

/// Writes (once) a synthetic archive of at least `frames` frames.
fn synthetic_archive(frames: usize) -> (PathBuf, Vec<PathBuf>) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-archive-1m");
    let per_file = 500;
    let files = frames.div_ceil(per_file);
    let marker = dir.join(format!(".complete-{files}x{per_file}"));
    if !marker.exists() {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let t = Instant::now();
        let specs = synth::archive_specs(files, per_file, 11);
        specs.par_iter().for_each(|(rel, spec)| {
            let p = dir.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, synth::take(spec)).unwrap();
        });
        std::fs::write(&marker, b"").unwrap();
        eprintln!("wrote {files} synthetic takes in {:.1?}", t.elapsed());
    }
    let mut paths = Vec::new();
    for (rel, _) in synth::archive_specs(files, per_file, 11) {
        paths.push(dir.join(rel));
    }
    paths.sort();
    (dir, paths)
}

/// The number after `key=` in the first log line containing `line` (the cold start's, not
/// the later retrain's).
fn log_figure(log: &str, line: &str, key: &str) -> Option<f64> {
    log.lines()
        .find(|l| l.contains(line))?
        .split_whitespace()
        .find_map(|w| w.strip_prefix(&format!("{key}=")))?
        .trim_matches(|c: char| !c.is_ascii_digit() && c != '.')
        .parse()
        .ok()
}

/// The daemon's cold start on `archive` until settled: one row of the scaling table.
/// The cold start of the release daemon on `archive` (`files` takes) as a row of the scaling
/// table; with `restarts`, its restarts after ([`restart::restart_rows`]) are returned.
async fn cold_start_row(
    label: &str,
    archive: &Path,
    files: usize,
    flags: &[&str],
    restarts: bool,
) -> String {
    let landed = archive.join("landed-by-bench.bvh");
    let _ = std::fs::remove_file(&landed);
    let dir = temp_dir("bench-scale");
    let db = dir.join("index.redb");
    let t0 = Instant::now();
    let daemon = Daemon::start(archive, &db, flags);
    let client = Client::connect(&daemon.url).await.unwrap();
    let s = loop {
        let s = client.status().await.unwrap();
        if s.files_indexed + s.files_failed == files as u64 && s.generation >= 1 && !s.training {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(3600), "timed out: {s:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    let settled = t0.elapsed();
    let rss_settled = peak_rss_kib(daemon.pid());
    let lat = latencies(&client).await;
    let landed_s = landed_searchable(&client, &landed, s.files_indexed).await;
    let retrain_s = retrain_seconds(&client).await;
    let log = daemon.log_text();
    let f = |line: &str, key: &str| {
        log_figure(&log, line, key).map_or("?".to_string(), |v| format!("{v:.2}"))
    };
    println!(
        "| {label} | {} | {} | {} | {} | {} | {} | {} | **{:.2}** | {:.0} | {:.0} | {:.2} | {:.2} | {:.2} | {:.2} | {landed_s:.2} | {retrain_s:.1} | {:.0} | {} |",
        s.files_indexed,
        s.frames,
        f("archive reconciled", "seconds"),
        f("retrain stages", "samples_s"),
        f("retrain stages", "train_s"),
        f("retrain stages", "nodes_s"),
        f("retrain stages", "commit_s"),
        settled.as_secs_f64(),
        rss_settled as f64 / 1024.0,
        dir_size(&db) as f64 / 1e6,
        lat.one,
        lat.nodes,
        lat.frames,
        lat.clip,
        peak_rss_kib(daemon.pid()) as f64 / 1024.0,
        load(),
    );
    let _ = std::fs::remove_file(&landed);
    let rows = match restarts {
        true => restart::restart_rows(label, archive, &db, s.files_indexed, daemon).await,
        false => {
            drop(daemon);
            String::new()
        }
    };
    let _ = std::fs::remove_dir_all(&dir);
    rows
}

/// The 1-minute load average.
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .next()
        .unwrap_or("?")
        .to_string()
}

/// Search latencies over gRPC, p99 in ms, each over up to 200 takes (3 rounds): the T = 0
/// one-key baseline, 2 node keys and 2 frame keys (T = 0, at a third and two thirds of the
/// take), and a clip query (its 30–70 % span); all best 100.
struct Latency {
    one: f64,
    nodes: f64,
    frames: f64,
    clip: f64,
}

fn p99(mut lat: Vec<f64>) -> f64 {
    lat.sort_by(f64::total_cmp);
    lat[(lat.len() * 99 / 100).min(lat.len() - 1)]
}

async fn timed<F: std::future::Future>(lat: &mut Vec<f64>, f: F) -> F::Output {
    let t0 = Instant::now();
    let out = f.await;
    lat.push(t0.elapsed().as_secs_f64() * 1e3);
    out
}

async fn latencies(client: &Client) -> Latency {
    let listed = client.list_files("", 0, 200).await.unwrap().files;
    let takes: Vec<(String, u32)> = listed
        .iter()
        .filter(|f| f.frames >= 10)
        .map(|f| (f.path.clone(), f.frames as u32))
        .collect();
    let mut nodes = Vec::new();
    for (path, n) in &takes {
        let a = client.locate(path, n / 3).await.unwrap().node;
        let b = client.locate(path, n * 2 / 3).await.unwrap().node;
        nodes.push((a, b));
    }
    let (mut one, mut two, mut frames, mut clip) = (vec![], vec![], vec![], vec![]);
    let keys = |keys: Vec<u32>| pb::SearchRequest {
        keys,
        limit: 100,
        ..Default::default()
    };
    for _ in 0..3 {
        for ((path, n), &(a, b)) in takes.iter().zip(&nodes) {
            timed(&mut one, client.search(keys(vec![a]))).await.unwrap();
            timed(&mut two, client.search(keys(vec![a, b])))
                .await
                .unwrap();
            let request = pb::SearchRequest {
                key_list: vec![pb::Key::frame(path, n / 3), pb::Key::frame(path, n * 2 / 3)],
                limit: 100,
                ..Default::default()
            };
            timed(&mut frames, client.search(request)).await.unwrap();
            let like = pb::SearchLikeRequest {
                file: path.clone(),
                start: n * 3 / 10,
                end: n * 7 / 10,
                limit: 100,
                ..Default::default()
            };
            timed(&mut clip, client.search_like(like)).await.unwrap();
        }
    }
    Latency {
        one: p99(one),
        nodes: p99(two),
        frames: p99(frames),
        clip: p99(clip),
    }
}

/// Seconds from a new take's write (atomic rename) to its being indexed on the map.
async fn landed_searchable(client: &Client, landed: &Path, indexed: u64) -> f64 {
    let spec = synth::archive_specs(1, 300, 977).remove(0).1;
    let t0 = Instant::now();
    motionmap_client::write_file_atomically(landed, synth::take(&spec).as_bytes())
        .await
        .unwrap();
    loop {
        if client.status().await.unwrap().files_indexed > indexed {
            let path = landed.file_name().unwrap().to_string_lossy().to_string();
            if client.locate(&path, 10).await.is_ok() {
                return t0.elapsed().as_secs_f64();
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "landed take never indexed"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// Seconds of a retrain with the defaults (sample set kept), until the new generation serves.
async fn retrain_seconds(client: &Client) -> f64 {
    let t0 = Instant::now();
    let mut progress = client.retrain(pb::RetrainRequest::default()).await.unwrap();
    while let Some(p) = progress.message().await.unwrap() {
        if p.done {
            break;
        }
    }
    t0.elapsed().as_secs_f64()
}

/// The `.amc` takes under `dir`.
fn count_amc(dir: &Path) -> usize {
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        if p.is_dir() {
            n += count_amc(&p);
        } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("amc")) {
            n += 1;
        }
    }
    n
}

/// Writes dirty pages out and drops the page cache; false where not allowed.
fn drop_page_cache() -> bool {
    let synced = std::process::Command::new("sync")
        .status()
        .is_ok_and(|s| s.success());
    synced && std::fs::write("/proc/sys/vm/drop_caches", "3\n").is_ok()
}

/// Cold start of the real daemon on growing archives.
async fn scaling() {
    println!(
        "## daemon cold start by archive size\n| archive | takes | frames | reconcile s | samples s | training s | nodes s | commit s | settled s | RSS settled MiB | db MB | 1-key T=0 p99 ms | 2 node keys p99 ms | 2 frame keys p99 ms | clip p99 ms | landed s | retrain s | peak RSS MiB | load |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    let (shared_dir, shared) = {
        let files = shared_takes().expect("the shared takes");
        (files[0].parent().unwrap().to_path_buf(), files.len())
    };
    let mut restarts = cold_start_row("shared Bandai-1", &shared_dir, shared, &[], true).await;
    let hdm05 = motionmap_testkit::shared_hdm05_dir().expect("the shared HDM05 takes");
    let amc = count_amc(&hdm05);
    restarts += &cold_start_row("shared HDM05 (ASF/AMC)", &hdm05, amc, &[], true).await;
    let (dir, files) = mixed_archive();
    restarts += &cold_start_row("mixed 80 k (shared + synthetic)", &dir, files, &[], true).await;
    // MM_SCALE_EPOCHS=1000: the same two archives with that many epochs (the batch default
    // before issue 14 was 1000, linear cooling), for a before/after in one run.
    if let Ok(e) = std::env::var("MM_SCALE_EPOCHS") {
        let flags = ["--epochs", e.as_str()];
        let shared_label = format!("shared Bandai-1, --epochs {e}");
        cold_start_row(&shared_label, &shared_dir, shared, &flags, false).await;
        let mixed_label = format!("mixed 80 k, --epochs {e}");
        cold_start_row(&mixed_label, &dir, files, &flags, false).await;
    }
    let sizes: Vec<usize> = std::env::var("MM_SCALE_FRAMES")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![100_000, 300_000, 1_000_000, 2_000_000, 5_000_000]);
    for &frames in &sizes {
        let (dir, files) = scale_archive(frames);
        let label = format!("{:.1} M", frames as f64 / 1e6);
        restarts += &cold_start_row(&label, &dir, files, &[], true).await;
    }
    // Many short takes, every one's bytes distinct (MM_SCALE_SHORT=5000000 for one size).
    let short: Vec<usize> = std::env::var("MM_SCALE_SHORT")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1_000_000, 5_000_000]);
    for frames in short {
        let (dir, files) = motionmap_testkit::short_takes_archive(frames);
        let label = format!(
            "{:.1} M in short takes of {} frames",
            frames as f64 / 1e6,
            motionmap_testkit::SHORT_TAKE_FRAMES
        );
        restarts += &cold_start_row(&label, &dir, files, &[], true).await;
        // The same cold start with the takes out of the page cache (a daemon started after a
        // reboot), where the kernel lets the bench drop it (root on Linux).
        if drop_page_cache() {
            let label = format!("{label}, page cache dropped");
            cold_start_row(&label, &dir, files, &[], false).await;
        }
    }
    println!("\n{}\n{restarts}", restart::HEADER);
}

#[tokio::main]
async fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let quick = std::env::args().any(|a| a == "--quick");
    motionmap_testkit::build_release_daemon();
    if std::env::args().any(|a| a == "--daemon-1m") {
        // Only the daemon on the 1 M-frame synthetic archive (latency tables).
        let (dir, files) = synthetic_archive(1_000_000);
        daemon_run("synthetic 1M frames", &dir, files.len() as u64).await;
        return;
    }
    if std::env::args().any(|a| a == "--scale") {
        scaling().await;
        return;
    }
    let shared = shared_takes().expect("the shared takes in ../shared/data");
    stages("shared Bandai-1", &shared);
    let archive = shared[0].parent().unwrap().to_path_buf();
    daemon_run("shared Bandai-1", &archive, shared.len() as u64).await;
    if quick {
        return;
    }
    let (dir, files) = synthetic_archive(1_000_000);
    let vectors = stages("synthetic 1M frames", &files);
    selection_curve(&vectors);
    drop(vectors);
    daemon_run("synthetic 1M frames", &dir, files.len() as u64).await;
}
