//! Watching the archive folder: start-up reconciliation, a debounced recursive watch, retries
//! for takes still being written, and the first map trained once the first scan settles.
//!
//! One worker thread owns every change to the archive (takes are applied in the order the
//! watcher reports them); retrains run on their own thread and never block it.

use crate::archive::{Archive, Outcome, RetrainOptions};
use notify_debouncer_full::{DebounceEventResult, new_debouncer, notify::RecursiveMode};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

/// Watch settings.
#[derive(Debug, Clone)]
pub struct WatchConfig {
    /// Quiet time after the last change before a take counts as settled.
    pub settle: Duration,
    /// How long a take may keep failing while it is still being written.
    pub give_up_after: Duration,
    /// Train the first map by itself when none exists.
    pub auto_train: bool,
}

impl Default for WatchConfig {
    fn default() -> Self {
        WatchConfig {
            settle: Duration::from_millis(250),
            give_up_after: Duration::from_secs(10),
            auto_train: true,
        }
    }
}

enum Msg {
    Paths(Vec<PathBuf>),
    Rescan,
    Stop,
}

/// The running watcher; dropping it stops the worker.
pub struct Watcher {
    tx: mpsc::Sender<Msg>,
    worker: Option<std::thread::JoinHandle<()>>,
    _debouncer: Box<dyn std::any::Any + Send>,
}

impl Watcher {
    /// Asks for a full reconciliation (e.g. after the watch reported an overflow).
    pub fn rescan(&self) {
        let _ = self.tx.send(Msg::Rescan);
    }
}

impl Drop for Watcher {
    fn drop(&mut self) {
        let _ = self.tx.send(Msg::Stop);
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// Starts watching `archive`'s root: reconciles first, then follows changes.
pub fn start(
    archive: Arc<Archive>,
    cfg: WatchConfig,
) -> notify_debouncer_full::notify::Result<Watcher> {
    let (tx, rx) = mpsc::channel::<Msg>();
    let events_tx = tx.clone();
    let mut debouncer = new_debouncer(
        cfg.settle,
        None,
        move |res: DebounceEventResult| match res {
            Ok(events) => {
                let paths: Vec<PathBuf> = events.into_iter().flat_map(|e| e.event.paths).collect();
                if !paths.is_empty() {
                    let _ = events_tx.send(Msg::Paths(paths));
                }
            }
            Err(errors) => {
                for e in errors {
                    tracing::warn!("watch error: {e}");
                }
                let _ = events_tx.send(Msg::Rescan);
            }
        },
    )?;
    debouncer.watch(archive.root(), RecursiveMode::Recursive)?;
    let worker = std::thread::Builder::new()
        .name("motionmap-indexer".into())
        .spawn(move || worker(archive, cfg, rx))
        .expect("spawn the indexer thread");
    Ok(Watcher {
        tx,
        worker: Some(worker),
        _debouncer: Box::new(debouncer),
    })
}

fn log_outcomes(results: &[(String, Outcome)]) {
    for (rel, o) in results {
        match o {
            Outcome::Indexed => tracing::info!(file = %rel, "indexed"),
            Outcome::Failed(e) => tracing::warn!(file = %rel, "failed: {e}"),
            Outcome::Removed => tracing::info!(file = %rel, "removed"),
            Outcome::Unsettled => tracing::debug!(file = %rel, "still being written"),
            Outcome::Unchanged | Outcome::Ignored => {}
        }
    }
}

fn worker(archive: Arc<Archive>, cfg: WatchConfig, rx: mpsc::Receiver<Msg>) {
    // Takes still being written: path → (first seen unsettled, next try).
    let mut retry: BTreeMap<String, (Instant, Instant)> = BTreeMap::new();
    let handle = |results: Vec<(String, Outcome)>,
                  retry: &mut BTreeMap<String, (Instant, Instant)>| {
        log_outcomes(&results);
        let now = Instant::now();
        for (rel, o) in results {
            if o == Outcome::Unsettled {
                let first = retry.get(&rel).map_or(now, |r| r.0);
                retry.insert(rel, (first, now + cfg.settle));
            } else {
                retry.remove(&rel);
            }
        }
    };
    let started = Instant::now();
    match archive.reconcile() {
        Ok(results) => {
            tracing::info!(
                files = results.len(),
                seconds = started.elapsed().as_secs_f64(),
                "archive reconciled"
            );
            handle(results, &mut retry);
        }
        Err(e) => tracing::error!("reconciling the archive failed: {e}"),
    }
    let mut dirty = true;
    loop {
        if dirty && retry.is_empty() {
            archive.settled();
            if cfg.auto_train && archive.needs_first_map() {
                let a = archive.clone();
                std::thread::spawn(move || {
                    tracing::info!("training the first map");
                    match a.retrain(&RetrainOptions::default(), &mut |_| {}) {
                        Ok(g) => tracing::info!(
                            generation = g.id,
                            samples = g.samples,
                            qe = g.quantization_error,
                            te = g.topographic_error,
                            seconds = g.seconds,
                            "first map trained"
                        ),
                        Err(e) => tracing::warn!("training the first map failed: {e}"),
                    }
                });
            }
            dirty = false;
        }
        let timeout = retry
            .values()
            .map(|r| r.1)
            .min()
            .map_or(Duration::from_secs(3600), |t| {
                t.saturating_duration_since(Instant::now())
            });
        let msg = match rx.recv_timeout(timeout) {
            Ok(m) => Some(m),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => return,
        };
        let result = match msg {
            Some(Msg::Stop) => return,
            Some(Msg::Rescan) => archive.reconcile(),
            Some(Msg::Paths(paths)) => {
                let mut rels: Vec<String> = Vec::new();
                let mut rescan = false;
                for p in paths {
                    match archive.relative(&p) {
                        Some(rel) => rels.push(rel),
                        // A folder moved in or out, or something odd: look at everything.
                        None if p.is_dir() || p.extension().is_none() => rescan = true,
                        None => {}
                    }
                }
                if rescan {
                    archive.reconcile()
                } else {
                    rels.sort();
                    rels.dedup();
                    archive.sync(&rels)
                }
            }
            None => {
                let now = Instant::now();
                let due: Vec<String> = retry
                    .iter()
                    .filter(|(_, r)| r.1 <= now)
                    .map(|(k, _)| k.clone())
                    .collect();
                let mut results = Vec::new();
                for rel in due {
                    let first = retry[&rel].0;
                    let outcome = if now.duration_since(first) >= cfg.give_up_after {
                        archive.fail_unsettled(&rel)
                    } else {
                        archive.index_path(&rel)
                    };
                    match outcome {
                        Ok(o) => results.push((rel, o)),
                        Err(e) => tracing::error!(file = %rel, "indexing failed: {e}"),
                    }
                }
                Ok(results)
            }
        };
        match result {
            Ok(results) => {
                handle(results, &mut retry);
                dirty = true;
            }
            Err(e) => tracing::error!("applying archive changes failed: {e}"),
        }
    }
}
