//! The team's tags under load (issue 29), against a real `motionmapd`: 20 clients tagging while
//! 8 search and retrains run back to back. No tag may be lost or doubled. The searches' p99 is measured
//! against the same run's quiet figure (8 searchers alone) and must stay within 2× of it
//! when `MOTIONMAP_STRICT_LATENCY=1` (a machine of its own); otherwise it is printed.

use motionmap_client::Client;
use motionmap_engine::synth;
use motionmap_proto as pb;
use motionmap_testkit::{Daemon, temp_dir};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const TAGGERS: usize = 20;
const TAGS_EACH: usize = 25;
const SEARCHERS: usize = 8;
/// Set to `1` to enforce the p99 bound (see the end of the test).
const STRICT: &str = "MOTIONMAP_STRICT_LATENCY";

/// Retrains (3000 epochs each) one after another while `go` holds; says when the first one
/// started; returns how many finished.
async fn retrain_while(
    url: String,
    go: Arc<AtomicBool>,
    started: tokio::sync::oneshot::Sender<()>,
) -> usize {
    let client = Client::connect(&url).await.unwrap();
    let mut started = Some(started);
    let mut finished = 0;
    while go.load(Ordering::Relaxed) {
        let mut retrain = client
            .retrain(pb::RetrainRequest {
                epochs: 3000,
                ..Default::default()
            })
            .await
            .expect("a retrain under load");
        retrain.message().await.unwrap();
        if let Some(s) = started.take() {
            let _ = s.send(());
        }
        while let Some(p) = retrain.message().await.unwrap() {
            if p.done {
                finished += 1;
                break;
            }
        }
    }
    finished
}

/// `searches` searches per searcher over `keys` (every other one narrowed by a tag), while
/// `stop` is unset; all latencies.
async fn search_load(
    url: String,
    keys: Arc<Vec<u32>>,
    searches: usize,
    stop: Arc<AtomicBool>,
) -> Vec<Duration> {
    let mut tasks = Vec::new();
    for c in 0..SEARCHERS {
        let (url, keys, stop) = (url.clone(), keys.clone(), stop.clone());
        tasks.push(tokio::spawn(async move {
            let client = Client::connect(&url).await.unwrap();
            let mut out = Vec::new();
            for i in 0..searches {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let k = keys[(c * 7 + i * 3) % keys.len()];
                let tags = if i % 2 == 0 {
                    vec![]
                } else {
                    vec!["load".to_string()]
                };
                let t = Instant::now();
                client
                    .search(pb::SearchRequest {
                        keys: vec![k],
                        threshold: 0.3,
                        limit: 50,
                        tags,
                        ..Default::default()
                    })
                    .await
                    .expect("a search under load");
                out.push(t.elapsed());
            }
            out
        }));
    }
    let mut all = Vec::new();
    for t in tasks {
        all.extend(t.await.unwrap());
    }
    all
}

fn p99(mut v: Vec<Duration>) -> Duration {
    v.sort_unstable();
    v[(v.len() * 99).div_ceil(100).saturating_sub(1)]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn twenty_taggers_eight_searchers_and_a_retrain() {
    let dir = temp_dir("tags-load");
    let archive = dir.join("takes");
    synth::archive(&archive, 24, 300, 9).expect("write the archive");
    let daemon = Daemon::start(&archive, &dir.join("db.redb"), &["--epochs", "30"]);
    let client = Client::connect(&daemon.url).await.unwrap();
    daemon
        .wait_status(&client, 180, "the takes and a map", |s| {
            s.files_indexed == 24 && s.generation >= 1 && !s.training
        })
        .await;
    let files = client.list_all_files("").await.unwrap();
    let mut keys = Vec::new();
    for f in &files {
        keys.push(client.locate(&f.path, 150).await.unwrap().node);
    }
    let keys = Arc::new(keys);
    // A tag every searcher narrows by, on the first take.
    client
        .add_tag(pb::AddTagRequest {
            file: files[0].path.clone(),
            tags: vec!["load".into()],
            ..Default::default()
        })
        .await
        .unwrap();

    // Quiet: the searchers alone (after a warm-up).
    let never = Arc::new(AtomicBool::new(false));
    search_load(daemon.url.clone(), keys.clone(), 10, never.clone()).await;
    let quiet = search_load(daemon.url.clone(), keys.clone(), 60, never.clone()).await;
    let quiet_p99 = p99(quiet.clone());

    // Loaded: retrains back to back for as long as the taggers run (however fast a retrain or
    // a tag write is on this machine), 20 taggers, the searchers.
    let retraining = Arc::new(AtomicBool::new(true));
    let (started_tx, started_rx) = tokio::sync::oneshot::channel();
    let retrains = tokio::spawn(retrain_while(
        daemon.url.clone(),
        retraining.clone(),
        started_tx,
    ));
    started_rx.await.unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let searchers = tokio::spawn(search_load(
        daemon.url.clone(),
        keys.clone(),
        100_000,
        stop.clone(),
    ));
    let mut taggers = Vec::new();
    for c in 0..TAGGERS {
        let url = daemon.url.clone();
        let files: Vec<String> = files.iter().map(|f| f.path.clone()).collect();
        taggers.push(tokio::spawn(async move {
            let client = Client::connect(&url).await.unwrap();
            let mut acked = Vec::new();
            for i in 0..TAGS_EACH {
                let file = &files[(c + i) % files.len()];
                let range = (i % 3 == 0).then_some((i as u32, i as u32 + 30));
                let t = client
                    .add_tag(pb::AddTagRequest {
                        file: file.clone(),
                        start: range.map(|r| r.0),
                        end: range.map(|r| r.1),
                        tags: vec![format!("c{c}-{i}")],
                        note: format!("client {c}"),
                    })
                    .await
                    .expect("a tag write under load");
                acked.push(t);
            }
            acked
        }));
    }
    let mut acked = Vec::new();
    for t in taggers {
        acked.extend(t.await.unwrap());
    }
    stop.store(true, Ordering::Relaxed);
    let loaded = searchers.await.unwrap();
    let loaded_p99 = p99(loaded.clone());
    retraining.store(false, Ordering::Relaxed);
    let retrained = retrains.await.unwrap();

    // Every acknowledged tag once, as acknowledged; nothing else.
    let listed = client.list_tags("", &[], false).await.unwrap();
    assert_eq!(acked.len(), TAGGERS * TAGS_EACH);
    assert_eq!(listed.len(), acked.len() + 1, "tags lost or doubled");
    let by_id: BTreeMap<u64, &pb::Tag> = listed.iter().map(|t| (t.id, t)).collect();
    assert_eq!(by_id.len(), listed.len(), "two tags share an id");
    for a in &acked {
        assert_eq!(by_id.get(&a.id), Some(&a), "tag {} as acknowledged", a.id);
    }
    for c in 0..TAGGERS {
        for i in 0..TAGS_EACH {
            let name = format!("c{c}-{i}");
            assert_eq!(
                client
                    .list_tags("", std::slice::from_ref(&name), false)
                    .await
                    .unwrap()
                    .len(),
                1,
                "{name}"
            );
        }
    }
    println!(
        "search p99: quiet {quiet_p99:?} ({} searches), loaded {loaded_p99:?} ({} searches, {retrained} retrains back to back)",
        quiet.len(),
        loaded.len()
    );
    assert!(retrained >= 1, "no retrain finished under the load");
    // The latency bound is only meaningful on a machine of its own: on a shared one (CI, a
    // laptop building something else) the quiet figure itself moves by 2×. It is printed
    // always and enforced with MOTIONMAP_STRICT_LATENCY=1.
    if std::env::var(STRICT).is_ok_and(|v| v == "1") {
        assert!(
            loaded_p99 <= quiet_p99 * 2,
            "search p99 under load {loaded_p99:?} is over twice the quiet {quiet_p99:?}"
        );
    }
    drop(daemon);
    let _ = std::fs::remove_dir_all(&dir);
}
