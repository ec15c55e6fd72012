//! The team's tags under load (issue 29), against a real `motionmapd`: 20 clients tagging while
//! 8 search and retrains run back to back, for [`PHASE`] at least, first at a team's pace
//! ([`THINK`] between a tagger's tags) and then as a flood (none). No tag may be lost or
//! doubled. The searches' p99 is measured against the same run's quiet figure (8 searchers
//! alone for as long); at the team's pace it must stay within 2× of it when
//! `MOTIONMAP_STRICT_LATENCY=1` (a machine of its own). Every figure is printed.

use motionmap_client::Client;
use motionmap_engine::synth;
use motionmap_proto as pb;
use motionmap_testkit::{Daemon, temp_dir};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const TAGGERS: usize = 20;
/// Tags each tagger writes at least (it goes on until [`PHASE`] is over).
const TAGS_EACH: usize = 25;
/// How long the quiet and the loaded phase each last at least: long enough for a p99 of
/// thousands of searches, not of the first burst of connections.
const PHASE: Duration = Duration::from_secs(2);
/// A tagger's pause between tags in the team's phase.
const THINK: Duration = Duration::from_millis(50);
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

/// Searches over `keys` (every other one narrowed by a tag) until `stop` is set; all
/// latencies.
async fn search_load(url: String, keys: Arc<Vec<u32>>, stop: Arc<AtomicBool>) -> Vec<Duration> {
    let mut tasks = Vec::new();
    for c in 0..SEARCHERS {
        let (url, keys, stop) = (url.clone(), keys.clone(), stop.clone());
        tasks.push(tokio::spawn(async move {
            let client = Client::connect(&url).await.unwrap();
            let mut out = Vec::new();
            for i in 0.. {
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

/// What a loaded phase measured.
struct Loaded {
    searches: Vec<Duration>,
    acked: Vec<pb::Tag>,
    retrains: usize,
}

/// Retrains back to back for as long as the taggers run (however fast a retrain or a tag
/// write is on this machine), [`TAGGERS`] taggers pausing `think` between tags (for
/// [`PHASE`] and [`TAGS_EACH`] tags at least; `tag` names their tags), the searchers.
async fn loaded(
    url: &str,
    keys: &Arc<Vec<u32>>,
    files: &[String],
    think: Duration,
    tag: &str,
) -> Loaded {
    let retraining = Arc::new(AtomicBool::new(true));
    let (started_tx, started_rx) = tokio::sync::oneshot::channel();
    let retrains = tokio::spawn(retrain_while(
        url.to_string(),
        retraining.clone(),
        started_tx,
    ));
    started_rx.await.unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let searchers = tokio::spawn(search_load(url.to_string(), keys.clone(), stop.clone()));
    let until = Instant::now() + PHASE;
    let mut taggers = Vec::new();
    for c in 0..TAGGERS {
        let (url, files, tag) = (url.to_string(), files.to_vec(), tag.to_string());
        taggers.push(tokio::spawn(async move {
            let client = Client::connect(&url).await.unwrap();
            let mut acked = Vec::new();
            for i in (0..).take_while(|&i| i < TAGS_EACH || Instant::now() < until) {
                let file = &files[(c + i) % files.len()];
                let at = (i % 240) as u32;
                let range = (i % 3 == 0).then_some((at, at + 30));
                let t = client
                    .add_tag(pb::AddTagRequest {
                        file: file.clone(),
                        start: range.map(|r| r.0),
                        end: range.map(|r| r.1),
                        tags: vec![format!("{tag}-c{c}-{i}")],
                        note: format!("client {c}"),
                    })
                    .await
                    .expect("a tag write under load");
                acked.push(t);
                if !think.is_zero() {
                    tokio::time::sleep(think).await;
                }
            }
            acked
        }));
    }
    let mut acked = Vec::new();
    for t in taggers {
        acked.extend(t.await.unwrap());
    }
    stop.store(true, Ordering::Relaxed);
    let searches = searchers.await.unwrap();
    retraining.store(false, Ordering::Relaxed);
    let retrains = retrains.await.unwrap();
    Loaded {
        searches,
        acked,
        retrains,
    }
}

/// The searchers alone for `phase`: their latencies.
async fn searches_for(url: &str, keys: &Arc<Vec<u32>>, phase: Duration) -> Vec<Duration> {
    let stop = Arc::new(AtomicBool::new(false));
    let load = tokio::spawn(search_load(url.to_string(), keys.clone(), stop.clone()));
    tokio::time::sleep(phase).await;
    stop.store(true, Ordering::Relaxed);
    load.await.unwrap()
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
    searches_for(&daemon.url, &keys, Duration::from_millis(200)).await;
    let quiet = searches_for(&daemon.url, &keys, PHASE).await;
    let quiet_p99 = p99(quiet.clone());

    // Loaded, twice: as a team tags (each tagger pausing THINK between tags, which is still
    // a tag every 50 ms for each of 20 people), then as fast as 20 clients can (printed).
    let files: Vec<String> = files.iter().map(|f| f.path.clone()).collect();
    let team = loaded(&daemon.url, &keys, &files, THINK, "team").await;
    let flood = loaded(&daemon.url, &keys, &files, Duration::ZERO, "flood").await;
    let acked: Vec<pb::Tag> = team.acked.iter().chain(&flood.acked).cloned().collect();

    // Every acknowledged tag once, as acknowledged; nothing else.
    let listed = client.list_tags("", &[], false).await.unwrap();
    assert!(acked.len() >= 2 * TAGGERS * TAGS_EACH);
    assert_eq!(listed.len(), acked.len() + 1, "tags lost or doubled");
    let by_id: BTreeMap<u64, &pb::Tag> = listed.iter().map(|t| (t.id, t)).collect();
    assert_eq!(by_id.len(), listed.len(), "two tags share an id");
    for a in &acked {
        assert_eq!(by_id.get(&a.id), Some(&a), "tag {} as acknowledged", a.id);
    }
    for a in &acked {
        let name = &a.tags[0];
        let named = client
            .list_tags("", std::slice::from_ref(name), false)
            .await
            .unwrap();
        assert_eq!(named.len(), 1, "{name}");
    }
    let (team_p99, flood_p99) = (p99(team.searches.clone()), p99(flood.searches.clone()));
    println!(
        "search p99: quiet {quiet_p99:?} ({} searches); as a team tags {team_p99:?} ({} searches, {} tags, {} retrains); a flood of tags {flood_p99:?} ({} searches, {} tags, {} retrains)",
        quiet.len(),
        team.searches.len(),
        team.acked.len(),
        team.retrains,
        flood.searches.len(),
        flood.acked.len(),
        flood.retrains,
    );
    assert!(
        team.retrains >= 1 && flood.retrains >= 1,
        "no retrain finished under the load"
    );
    // The latency bound is only meaningful on a machine of its own: on a shared one (CI, a
    // laptop building something else) the quiet figure itself moves by 2×. It is printed
    // always and enforced with MOTIONMAP_STRICT_LATENCY=1, for the team's pace; the flood
    // (each tagger's next tag sent the moment the last is answered) is printed only.
    if std::env::var(STRICT).is_ok_and(|v| v == "1") {
        assert!(
            team_p99 <= quiet_p99 * 2,
            "search p99 under load {team_p99:?} is over twice the quiet {quiet_p99:?}"
        );
    }
    drop(daemon);
    let _ = std::fs::remove_dir_all(&dir);
}
