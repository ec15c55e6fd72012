//! motionmapd: watches an archive of BVH takes, keeps its motion-map index in redb and
//! serves gRPC (and the web UI) until SIGINT or SIGTERM.

use anyhow::Context;
use motionmap_daemon::archive::{Archive, TrainDefaults};
use motionmap_daemon::config::Config;
use motionmap_daemon::service::Service;
use motionmap_daemon::som::Trainer;
use motionmap_daemon::store::Store;
use motionmap_daemon::{http, synth, watch};
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;
use tokio::net::TcpListener;

#[tokio::main]
async fn main() -> ExitCode {
    match run().await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("motionmapd: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn has_takes(dir: &Path) -> bool {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("bvh")) {
                return true;
            }
        }
    }
    false
}

async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate()).expect("install the SIGTERM handler");
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
    tracing::info!("shutting down");
}

async fn run() -> anyhow::Result<()> {
    let cfg = Config::load()?;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_new(cfg.log.as_deref().unwrap_or("info"))
                .context("--log")?,
        )
        .init();
    let dir = cfg.archive.clone().expect("validated");
    if cfg.demo && !has_takes(&dir) {
        let files = synth::archive(&dir, 24, 600, 7)
            .with_context(|| format!("writing the demo archive into {}", dir.display()))?;
        tracing::info!(files = files.len(), dir = %dir.display(), "wrote a synthetic demo archive");
    }
    anyhow::ensure!(dir.is_dir(), "archive {} is not a folder", dir.display());
    let db_path = cfg.db_path();
    let store = Store::open(&db_path).with_context(|| format!("opening {}", db_path.display()))?;
    let defaults = TrainDefaults {
        epochs: cfg.epochs.unwrap_or(1000),
        trainer: match cfg.trainer.as_deref() {
            Some("batch") => Trainer::Batch,
            _ => Trainer::Online,
        },
        target_samples: cfg.target_samples,
        seed: cfg.seed.unwrap_or(0),
    };
    let archive = Archive::open(&dir, store, vec![db_path.clone()], defaults)?;
    let grpc = TcpListener::bind(cfg.listen_addr())
        .await
        .with_context(|| format!("binding gRPC to {}", cfg.listen_addr()))?;
    let grpc_addr = grpc.local_addr()?;
    let http = TcpListener::bind(cfg.http_addr())
        .await
        .with_context(|| format!("binding the web UI to {}", cfg.http_addr()))?;
    let http_addr = http.local_addr()?;
    println!("motionmapd listening grpc={grpc_addr} http={http_addr}");
    tracing::info!(grpc = %grpc_addr, http = %http_addr, archive = %archive.root().display(), db = %db_path.display(), "motionmapd started");

    let watch_cfg = watch::WatchConfig {
        settle: Duration::from_millis(cfg.settle_ms.unwrap_or(250)),
        auto_train: !cfg.no_auto_train,
        ..Default::default()
    };
    let watcher = watch::start(archive.clone(), watch_cfg).context("watching the archive")?;
    // One signal stops both servers.
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        shutdown_signal().await;
        let _ = stop_tx.send(true);
    });
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|&stop| stop).await;
    };
    let service = Service::new(archive.clone());
    let grpc_server = async {
        tonic::transport::Server::builder()
            .add_service(service.clone().server())
            .serve_with_incoming_shutdown(
                tonic::transport::server::TcpIncoming::from(grpc).with_nodelay(Some(true)),
                stopped(stop_rx.clone()),
            )
            .await
            .context("serving gRPC")
    };
    let http_server = async {
        axum::serve(http, http::router(service.clone()))
            .with_graceful_shutdown(stopped(stop_rx.clone()))
            .await
            .context("serving the web UI")
    };
    // Either failing stops the daemon; both stop on the signal.
    tokio::try_join!(grpc_server, http_server)?;
    archive.request_stop();
    tokio::task::spawn_blocking(move || drop(watcher)).await?;
    tracing::info!("stopped");
    Ok(())
}
