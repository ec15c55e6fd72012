//! Restarts of a settled daemon on an unchanged archive (issue 31): a SIGTERM, a kill -9 while
//! searches are in flight, and a kill -9 during a retrain. Each row gives the time from the
//! new process's start to its first answered search and to settled, the database's size, and
//! which generation serves afterwards (a retrain killed before its commit is rolled back: the
//! old generation serves, and nothing of the new one is in the file).

use motionmap_client::Client;
use motionmap_proto as pb;
use motionmap_testkit::Daemon;
use std::path::Path;
use std::time::{Duration, Instant};

/// How the running daemon is stopped before the restart.
#[derive(Clone, Copy)]
enum Stop {
    Term,
    KillServing,
    KillRetraining,
}

impl Stop {
    fn label(self) -> &'static str {
        match self {
            Stop::Term => "SIGTERM",
            Stop::KillServing => "kill -9 while searching",
            Stop::KillRetraining => "kill -9 during a retrain",
        }
    }
}

/// The header of [`restart_rows`]' table.
pub const HEADER: &str = "## restarts of the settled daemon\n| archive | stopped by | generation before → after | first answer s | settled s | db MB | load |\n| --- | --- | --- | --- | --- | --- | --- |";

/// The three restarts of the settled `daemon` on `archive` and `db` (holding `files` takes),
/// as rows of [`HEADER`]'s table, for the archive `label`.
pub async fn restart_rows(
    label: &str,
    archive: &Path,
    db: &Path,
    files: u64,
    daemon: Daemon,
) -> String {
    let mut rows = String::new();
    let mut daemon = daemon;
    {
        // The cold start's landed take was removed again: settled on the archive as it is.
        let client = Client::connect(&daemon.url).await.unwrap();
        daemon
            .wait_status(&client, 120, "the landed take's removal", |s| {
                s.settled && s.files_indexed == files
            })
            .await;
    }
    for stop in [Stop::Term, Stop::KillServing, Stop::KillRetraining] {
        let client = Client::connect(&daemon.url).await.unwrap();
        let before = client.status().await.unwrap().generation;
        let key = a_key(&client).await;
        stop_daemon(daemon, &client, stop, &key).await;
        let size = super::dir_size(db) as f64 / 1e6;
        let t0 = Instant::now();
        daemon = Daemon::start(archive, db, &[]);
        let client = Client::connect(&daemon.url).await.unwrap();
        let first = loop {
            if let Ok(r) = client.search(key.clone()).await
                && !r.segments.is_empty()
            {
                break t0.elapsed();
            }
            assert!(
                t0.elapsed() < Duration::from_secs(600),
                "no answer after restart"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        };
        let s = loop {
            let s = client.status().await.unwrap();
            if s.settled && s.files_indexed == files {
                break s;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(600),
                "not settled: {s:?}"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        };
        let settled = t0.elapsed();
        rows += &format!(
            "| {label} | {} | {before} → {} | **{:.2}** | **{:.2}** | {size:.0} | {} |\n",
            stop.label(),
            s.generation,
            first.as_secs_f64(),
            settled.as_secs_f64(),
            super::load(),
        );
    }
    drop(daemon);
    rows
}

/// A one-key search that has answers on this archive (the node of its first take's middle).
async fn a_key(client: &Client) -> pb::SearchRequest {
    let take = client.list_files("", 0, 1).await.unwrap().files.remove(0);
    let node = client
        .locate(&take.path, (take.frames / 2) as u32)
        .await
        .unwrap()
        .node;
    pb::SearchRequest {
        keys: vec![node],
        limit: 100,
        ..Default::default()
    }
}

/// Stops `daemon` as `stop` says: for a kill while searching, searches are in flight; for a
/// kill during a retrain, once the retrain is past its samples (training or mapping takes).
async fn stop_daemon(daemon: Daemon, client: &Client, stop: Stop, key: &pb::SearchRequest) {
    match stop {
        Stop::Term => {
            assert!(daemon.terminate().success(), "motionmapd failed on SIGTERM");
        }
        Stop::KillServing => {
            let searcher = {
                let (client, key) = (client.clone(), key.clone());
                tokio::spawn(async move { while client.search(key.clone()).await.is_ok() {} })
            };
            tokio::time::sleep(Duration::from_millis(300)).await;
            daemon.kill9();
            let _ = searcher.await;
        }
        Stop::KillRetraining => {
            let mut progress = client.retrain(pb::RetrainRequest::default()).await.unwrap();
            while let Ok(Some(p)) = progress.message().await {
                if p.stage == "training" || p.stage == "indexing" {
                    break;
                }
            }
            daemon.kill9();
        }
    }
}
