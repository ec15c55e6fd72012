//! motionmapd: watches an archive of BVH takes, keeps its motion-map index in redb and
//! serves gRPC (and the web UI) until SIGINT or SIGTERM.

use anyhow::Context;
use motionmap_daemon::archive::{Archive, Readers, TrainDefaults};
use motionmap_daemon::auth::{self, Access, GrpcAuth, Peer, Tls};
use motionmap_daemon::config::Config;
use motionmap_daemon::idle::TimedListener;
use motionmap_daemon::metrics::layer::{CountLayer, Surface};
use motionmap_daemon::service::Service;
use motionmap_daemon::store::Store;
use motionmap_daemon::{http, watch};
use motionmap_engine::synth;
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;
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
            } else if motionmap_engine::take::format_of(&p.to_string_lossy()).is_some() {
                return true;
            }
        }
    }
    false
}

/// Catches SIGINT and SIGTERM from now on; the future ends at the first of them. Installed
/// before the daemon reports its addresses, so a signal sent as soon as it is listening stops
/// it cleanly rather than by the default action.
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut int = signal(SignalKind::interrupt()).context("installing the SIGINT handler")?;
    let mut term = signal(SignalKind::terminate()).context("installing the SIGTERM handler")?;
    Ok(async move {
        tokio::select! {
            _ = int.recv() => {}
            _ = term.recv() => {}
        }
        tracing::info!("shutting down");
    })
}

/// Re-reads the token file on SIGHUP and when it changes (looked at every 2 s); a file
/// that no longer parses keeps the tokens read before.
fn reload_tokens(access: Arc<Access>) -> anyhow::Result<()> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut hup = signal(SignalKind::hangup()).context("installing the SIGHUP handler")?;
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_secs(2));
        loop {
            tokio::select! {
                _ = hup.recv() => {
                    tracing::info!("SIGHUP: re-reading the token file");
                    access.reload();
                }
                _ = tick.tick() => access.reload_if_changed(),
            }
        }
    });
    Ok(())
}

/// Writes the demo archive if asked, opens the db (rebuilding an old schema) and loads the
/// archive's state from it.
fn open_archive(cfg: &Config, db_path: &Path) -> anyhow::Result<Arc<Archive>> {
    let dir = cfg.archive.clone().expect("validated");
    if cfg.demo && !has_takes(&dir) {
        let files = synth::archive(&dir, 24, 600, 7)
            .with_context(|| format!("writing the demo archive into {}", dir.display()))?;
        tracing::info!(files = files.len(), dir = %dir.display(), "wrote a synthetic demo archive");
    }
    anyhow::ensure!(dir.is_dir(), "archive {} is not a folder", dir.display());
    if let Some(from) = &cfg.restore {
        let aside = motionmap_daemon::store::restore(from, db_path)
            .with_context(|| format!("restoring {} from {}", db_path.display(), from.display()))?;
        tracing::warn!(
            db = %db_path.display(),
            backup = %from.display(),
            kept = %aside.as_ref().map_or("-".into(), |p| p.display().to_string()),
            "restored the database from a backup (the one it replaced is kept)"
        );
    }
    let (store, backup) = Store::open_or_rebuild(db_path)
        .with_context(|| format!("opening {}", db_path.display()))?;
    if let Some(backup) = backup {
        tracing::warn!(
            db = %db_path.display(),
            backup = %backup.display(),
            "the index was written by an older motionmapd: kept it as the backup and rebuilding from the archive"
        );
    }
    let defaults = TrainDefaults {
        epochs: cfg.epochs,
        trainer: cfg.trainer.unwrap_or_default(),
        target_samples: cfg.target_samples,
        seed: cfg.seed.unwrap_or(0),
    };
    let readers = Readers {
        aliases: cfg.rig_aliases().map_err(|e| anyhow::anyhow!(e))?,
        amc_fps: cfg.amc.fps,
    };
    let pid_file = motionmap_daemon::store::pid_file(db_path);
    let archive = Archive::open_with(
        &dir,
        store,
        vec![db_path.to_path_buf(), pid_file],
        defaults,
        readers,
    )?;
    archive.indexer().set_empty_grace(cfg.empty_grace());
    archive.queries().set_search_budget(cfg.search_budget());
    Ok(archive)
}

/// Logging to stderr with the configured filter.
fn init_logging(cfg: &Config) -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_new(cfg.log.as_deref().unwrap_or("info"))
                .context("--log")?,
        )
        .init();
    Ok(())
}

/// The token file and the TLS certificate, read first: a bad one stops the daemon before it
/// touches the db. Without tokens, a non-loopback address is warned about.
fn access(cfg: &Config) -> anyhow::Result<(Option<Arc<Access>>, Option<Tls>)> {
    let token = match &cfg.token_file {
        Some(path) => Some(Access::load(path)?),
        None => None,
    };
    let tls = match cfg.tls_files() {
        Some((cert, key)) => Some(Tls::from_files(cert, key)?),
        None => None,
    };
    if token.is_none() {
        for addr in [cfg.listen_addr(), cfg.http_addr()] {
            if !addr.ip().is_loopback() {
                tracing::warn!(%addr, "--insecure: serving a non-loopback address without a token");
            }
        }
    }
    Ok((token, tls))
}

async fn run() -> anyhow::Result<()> {
    motionmap_daemon::background::init().context("starting the background threads")?;
    let cfg = Config::load()?;
    let shutdown = shutdown_signal()?;
    init_logging(&cfg)?;
    let (token, tls) = access(&cfg)?;
    let db_path = cfg.db_path();
    let archive = open_archive(&cfg, &db_path)?;
    let grpc = TcpListener::bind(cfg.listen_addr())
        .await
        .with_context(|| format!("binding gRPC to {}", cfg.listen_addr()))?;
    let grpc_addr = grpc.local_addr()?;
    let http = TcpListener::bind(cfg.http_addr())
        .await
        .with_context(|| format!("binding the web UI to {}", cfg.http_addr()))?;
    let http_addr = http.local_addr()?;
    println!("motionmapd listening grpc={grpc_addr} http={http_addr}");
    tracing::info!(grpc = %grpc_addr, http = %http_addr, tls = tls.is_some(), token = token.is_some(), archive = %archive.root().display(), db = %db_path.display(), "motionmapd started");
    let watch_cfg = watch::WatchConfig {
        settle: cfg.settle(),
        auto_train: !cfg.no_auto_train,
        poll: cfg.poll_interval(),
        rescan: cfg.rescan_interval(),
        ..Default::default()
    };
    let watcher = watch::start(archive.clone(), watch_cfg).context("watching the archive")?;
    let servers = Servers {
        archive: archive.clone(),
        token,
        tls,
        http_timeout: cfg.http_timeout(),
    };
    servers.serve(grpc, http, shutdown).await?;
    archive.indexer().request_stop();
    tokio::task::spawn_blocking(move || drop(watcher)).await?;
    tracing::info!("stopped");
    Ok(())
}

/// The gRPC and web servers over one archive, with their access rules.
struct Servers {
    archive: Arc<Archive>,
    token: Option<Arc<Access>>,
    tls: Option<Tls>,
    http_timeout: Duration,
}

impl Servers {
    /// Serves both until `shutdown`; either failing stops the daemon. One signal stops
    /// both, after ending the open event streams (a graceful shutdown waits for every open
    /// call, and a watch stream never ends by itself).
    async fn serve(
        self,
        grpc: TcpListener,
        http: TcpListener,
        shutdown: impl std::future::Future<Output = ()> + Send + 'static,
    ) -> anyhow::Result<()> {
        let service = Service::new(self.archive.clone());
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let streams = service.clone();
        tokio::spawn(async move {
            shutdown.await;
            streams.stop_streams();
            let _ = stop_tx.send(true);
        });
        tokio::try_join!(
            self.grpc(service, grpc, stop_rx.clone()),
            self.http(http, stop_rx)
        )?;
        Ok(())
    }

    /// The gRPC server: every request counted first (also those the token check refuses),
    /// then the token check, then the service, health and reflection.
    async fn grpc(
        &self,
        service: Service,
        listener: TcpListener,
        stop: tokio::sync::watch::Receiver<bool>,
    ) -> anyhow::Result<()> {
        let mut builder = tonic::transport::Server::builder();
        if let Some(tls) = &self.tls {
            builder = builder
                .tls_config(tls.grpc())
                .context("setting up TLS for gRPC")?;
        }
        let counted = CountLayer::new(self.archive.metrics().clone(), Surface::Grpc);
        let auth = tonic::service::InterceptorLayer::new(GrpcAuth::new(self.token.clone()));
        let health = motionmap_daemon::service::standard::health(&self.archive);
        let reflection_v1 =
            motionmap_daemon::service::standard::reflection_v1().context("gRPC reflection")?;
        let reflection_v1alpha =
            motionmap_daemon::service::standard::reflection_v1alpha().context("gRPC reflection")?;
        builder
            .layer(counted)
            .layer(auth)
            .add_service(service.server())
            .add_service(health)
            .add_service(reflection_v1)
            .add_service(reflection_v1alpha)
            .serve_with_incoming_shutdown(
                tonic::transport::server::TcpIncoming::from(listener).with_nodelay(Some(true)),
                stopped(stop),
            )
            .await
            .context("serving gRPC")
    }

    /// The web UI and its JSON API, behind the token check, every request counted.
    async fn http(
        &self,
        listener: TcpListener,
        stop: tokio::sync::watch::Receiver<bool>,
    ) -> anyhow::Result<()> {
        let mut router = http::router(self.archive.clone());
        if let Some(access) = &self.token {
            router = auth::protect(router, access.clone(), self.tls.is_some());
            reload_tokens(access.clone())?;
        }
        let counted = CountLayer::new(self.archive.metrics().clone(), Surface::Http);
        let app = router
            .layer(counted)
            .into_make_service_with_connect_info::<Peer>();
        match &self.tls {
            Some(tls) => {
                let listener = tls
                    .listener(listener)
                    .context("the web UI's TLS listener")?;
                axum::serve(TimedListener::new(listener, self.http_timeout), app)
                    .with_graceful_shutdown(stopped(stop))
                    .await
            }
            None => {
                axum::serve(TimedListener::new(listener, self.http_timeout), app)
                    .with_graceful_shutdown(stopped(stop))
                    .await
            }
        }
        .context("serving the web UI")
    }
}

/// Ends when the stop flag is raised.
async fn stopped(mut rx: tokio::sync::watch::Receiver<bool>) {
    let _ = rx.wait_for(|&stop| stop).await;
}
