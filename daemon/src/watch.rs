//! Watching the archive folder: start-up reconciliation, a debounced recursive watch, retries
//! for takes still being written (the archive decides which those are:
//! [`crate::archive::WRITE_GRACE`]), and the first map trained once the first scan settles.
//!
//! One worker thread owns every change to the archive (takes are applied in the order the
//! watcher reports them); retrains run on their own thread and never block it.

use crate::archive::{Archive, Outcome, ROOT_CHECK};
use crate::request::Retrain;
use notify_debouncer_full::{DebounceEventResult, new_debouncer, notify::RecursiveMode};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

/// Watch settings.
#[derive(Debug, Clone)]
pub struct WatchConfig {
    /// Quiet time after the last change before a take counts as settled, and the first
    /// retry's delay for a take still being written.
    pub settle: Duration,
    /// Longest delay between retries of a take that stays unsettled (the delay doubles from
    /// `settle` up to this).
    pub max_retry: Duration,
    /// Train the first map by itself when none exists.
    pub auto_train: bool,
}

impl Default for WatchConfig {
    fn default() -> Self {
        WatchConfig {
            settle: Duration::from_millis(250),
            max_retry: Duration::from_secs(30),
            auto_train: true,
        }
    }
}

enum Msg {
    Paths(Vec<PathBuf>),
    Rescan,
    Stop,
}

/// Watches the archive folder (again): after it came back or was replaced, the old watch
/// follows the old folder or nothing.
type Rewatch = Box<dyn Fn() + Send>;

/// The running watcher; dropping it stops the worker.
pub struct Watcher {
    tx: mpsc::Sender<Msg>,
    worker: Option<std::thread::JoinHandle<()>>,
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
    let debouncer = std::sync::Mutex::new(debouncer);
    let root = archive.root().to_path_buf();
    // The worker owns the watch: it is dropped (and stops) with the worker.
    let rewatch: Rewatch = Box::new(move || {
        let mut d = debouncer.lock().unwrap_or_else(|e| e.into_inner());
        let _ = d.unwatch(&root);
        if let Err(e) = d.watch(&root, RecursiveMode::Recursive) {
            tracing::warn!(archive = %root.display(), "watching the archive folder again failed: {e}");
        }
    });
    let worker = std::thread::Builder::new()
        .name("motionmap-indexer".into())
        .spawn(move || worker(archive, cfg, rx, rewatch))
        .expect("spawn the indexer thread");
    Ok(Watcher {
        tx,
        worker: Some(worker),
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

/// A take retried with this delay or more has been unsettled for several seconds: stuck
/// rather than being written.
const STUCK: Duration = Duration::from_secs(4);

/// Takes still being written: path → (current delay, next try).
#[derive(Default)]
struct Retries(BTreeMap<String, (Duration, Instant)>);

impl Retries {
    /// Schedules a retry for every unsettled take file (the delay doubling from `settle` up to
    /// `max`) and forgets the others.
    fn note(&mut self, results: &[(String, Outcome)], settle: Duration, max: Duration) {
        let now = Instant::now();
        for (key, o) in results {
            // Retries are per file; an FBX file's takes report under their keys.
            let rel = motionmap_engine::take::file_of(key);
            if *o == Outcome::Unsettled {
                let delay = self.0.get(rel).map_or(settle, |r| (r.0 * 2).min(max));
                self.0.insert(rel.to_string(), (delay, now + delay));
            } else {
                self.0.remove(rel);
            }
        }
    }

    /// Takes that stay unsettled for long (unreadable, rewritten all the time) do not hold
    /// the archive unsettled: they are retried, but the first map need not wait.
    fn only_stuck(&self) -> bool {
        self.0.values().all(|r| r.0 >= STUCK)
    }

    /// Time until the next retry is due.
    fn next_in(&self) -> Duration {
        self.0
            .values()
            .map(|r| r.1)
            .min()
            .map_or(Duration::from_secs(3600), |t| {
                t.saturating_duration_since(Instant::now())
            })
    }

    /// The takes whose retry is due.
    fn due(&self) -> Vec<String> {
        let now = Instant::now();
        self.0
            .iter()
            .filter(|(_, r)| r.1 <= now)
            .map(|(k, _)| k.clone())
            .collect()
    }
}

/// Trains the first map on its own thread.
fn train_first_map(archive: &Arc<Archive>) {
    let a = archive.clone();
    std::thread::spawn(move || {
        tracing::info!("training the first map");
        match a.retrain(&Retrain::default(), &mut |_| {}) {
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

/// Syncs the takes among `paths`, or reconciles everything when a folder moved.
fn sync_paths(
    archive: &Archive,
    paths: Vec<PathBuf>,
) -> crate::error::Result<Vec<(String, Outcome)>> {
    let mut rels: Vec<String> = Vec::new();
    for p in paths {
        match archive.relative(&p) {
            Some(rel) => rels.push(rel),
            // A folder moved in or out, or something odd: look at everything.
            None if p.is_dir() || p.extension().is_none() => return archive.reconcile(),
            None => {}
        }
    }
    rels.sort();
    rels.dedup();
    archive.sync(&rels)
}

/// Looks again at the takes whose retry is due. A take that could not be recorded (the
/// index database failed) is retried later, as if still unsettled.
fn retry_due(archive: &Archive, retry: &Retries) -> Vec<(String, Outcome)> {
    let mut results = Vec::new();
    for rel in retry.due() {
        match archive.index_path(&rel) {
            Ok(o) => results.push((rel, o)),
            Err(e) => {
                tracing::error!(file = %rel, "indexing failed (retried): {e}");
                results.push((rel, Outcome::Unsettled));
            }
        }
    }
    results
}

/// A full reconciliation to come after a failed one (a failed write to the index): its
/// delay doubles from [`FIRST_REDO`] up to [`MAX_REDO`].
const FIRST_REDO: Duration = Duration::from_millis(500);
const MAX_REDO: Duration = Duration::from_secs(30);

fn worker(archive: Arc<Archive>, cfg: WatchConfig, rx: mpsc::Receiver<Msg>, rewatch: Rewatch) {
    let mut retry = Retries::default();
    let started = Instant::now();
    // After a failed reconciliation: (delay, when to reconcile again).
    let mut redo: Option<(Duration, Instant)> = None;
    let failed = |redo: &Option<(Duration, Instant)>| {
        let delay = redo.map_or(FIRST_REDO, |(d, _)| (d * 2).min(MAX_REDO));
        Some((delay, Instant::now() + delay))
    };
    match archive.reconcile() {
        Ok(results) => {
            tracing::info!(
                files = results.len(),
                seconds = started.elapsed().as_secs_f64(),
                "archive reconciled"
            );
            log_outcomes(&results);
            retry.note(&results, cfg.settle, cfg.max_retry);
        }
        Err(e) => {
            tracing::error!("reconciling the archive failed (retried): {e}");
            redo = failed(&redo);
        }
    }
    let mut dirty = true;
    let mut checked = Instant::now();
    loop {
        if dirty && retry.only_stuck() {
            archive.settled();
            if cfg.auto_train && archive.needs_first_map() {
                train_first_map(&archive);
            }
            dirty = false;
        }
        let mut wait = retry.next_in().min(ROOT_CHECK);
        if let Some((_, at)) = redo {
            wait = wait.min(at.saturating_duration_since(Instant::now()));
        }
        let msg = rx.recv_timeout(wait);
        // The archive folder, looked at every second whatever else happens: when it comes
        // back (or another folder stands in its place) it is watched anew and reconciled.
        let mut returned = false;
        if checked.elapsed() >= ROOT_CHECK {
            checked = Instant::now();
            returned = archive.check_root().returned;
            if returned {
                rewatch();
            }
        }
        let redo_due = redo.is_some_and(|(_, at)| at <= Instant::now());
        let result = match msg {
            Ok(Msg::Stop) | Err(RecvTimeoutError::Disconnected) => return,
            _ if returned || redo_due => archive.reconcile(),
            Ok(Msg::Rescan) => archive.reconcile(),
            Ok(Msg::Paths(paths)) => sync_paths(&archive, paths),
            Err(RecvTimeoutError::Timeout) => {
                let results = retry_due(&archive, &retry);
                // A retry that finds its take still unsettled changes nothing to announce.
                dirty |= results.iter().any(|(_, o)| *o != Outcome::Unsettled);
                log_outcomes(&results);
                retry.note(&results, cfg.settle, cfg.max_retry);
                continue;
            }
        };
        match result {
            Ok(results) => {
                if returned || redo_due {
                    redo = None;
                }
                dirty = true;
                log_outcomes(&results);
                retry.note(&results, cfg.settle, cfg.max_retry);
            }
            Err(e) => {
                // Nothing of the failed change was kept (store first, memory after): the
                // whole archive is looked at again, which finds what is left to do.
                redo = failed(&redo);
                tracing::error!(
                    retry_in_s = redo.map_or(0.0, |(d, _)| d.as_secs_f64()),
                    "applying archive changes failed (retried): {e}"
                );
            }
        }
    }
}
