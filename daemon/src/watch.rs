//! Watching the archive folder: start-up reconciliation, a debounced recursive watch, retries
//! for takes still being written (the archive decides which those are:
//! [`crate::archive::WRITE_GRACE`]), and the first map trained once the first scan settles.
//!
//! One worker thread owns every change to the archive (takes are applied in the order the
//! watcher reports them); retrains run on their own thread and never block it.

use crate::archive::{Archive, Outcome};
use crate::request::Retrain;
use notify_debouncer_full::notify::{self, RecursiveMode};
use notify_debouncer_full::{DebounceEventResult, new_debouncer, new_debouncer_opt};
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
    /// Watch by polling the folder every this often (notify's `PollWatcher`) instead of
    /// inotify: for network shares, where inotify sees no writes made by other machines.
    pub poll: Option<Duration>,
    /// A full reconciliation this often, as a safety net for missed events.
    pub rescan: Option<Duration>,
}

impl Default for WatchConfig {
    fn default() -> Self {
        WatchConfig {
            settle: Duration::from_millis(250),
            max_retry: Duration::from_secs(30),
            auto_train: true,
            poll: None,
            rescan: None,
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
    let counted = archive.clone();
    let handler = move |res: DebounceEventResult| match res {
        Ok(events) => {
            for e in &events {
                counted.metrics().watch_events(event_kind(&e.event.kind), 1);
            }
            let paths: Vec<PathBuf> = events.into_iter().flat_map(|e| e.event.paths).collect();
            if !paths.is_empty() {
                let _ = events_tx.send(Msg::Paths(paths));
            }
        }
        Err(errors) => {
            counted.metrics().watch_events("error", errors.len() as u64);
            for e in errors {
                tracing::warn!("watch error: {e}");
            }
            let _ = events_tx.send(Msg::Rescan);
        }
    };
    let debouncer: Box<dyn std::any::Any + Send> = match cfg.poll {
        None => {
            let mut d = new_debouncer(cfg.settle, None, handler)?;
            d.watch(archive.root(), RecursiveMode::Recursive)?;
            Box::new(d)
        }
        Some(interval) => {
            let config = notify_debouncer_full::Config::default()
                .with_timeout(cfg.settle)
                .with_notify_config(
                    notify::Config::default()
                        .with_poll_interval(interval)
                        .with_event_kinds(notify::EventKindMask::CORE),
                );
            let mut d = new_debouncer_opt::<_, notify::PollWatcher, _>(
                config,
                handler,
                notify_debouncer_full::NoCache::new(),
            )?;
            d.watch(archive.root(), RecursiveMode::Recursive)?;
            tracing::info!(
                seconds = interval.as_secs_f64(),
                "watching the archive by polling"
            );
            Box::new(d)
        }
    };
    let worker = std::thread::Builder::new()
        .name("motionmap-indexer".into())
        .spawn(move || worker(archive, cfg, rx))
        .expect("spawn the indexer thread");
    Ok(Watcher {
        tx,
        worker: Some(worker),
        _debouncer: debouncer,
    })
}

/// The metrics' name of a file-system event's kind.
fn event_kind(kind: &notify::EventKind) -> &'static str {
    match kind {
        notify::EventKind::Create(_) => "create",
        notify::EventKind::Modify(_) => "modify",
        notify::EventKind::Remove(_) => "remove",
        _ => "other",
    }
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
    /// Schedules a retry for every unsettled take (the delay doubling from `settle` up to
    /// `max`) and forgets the others.
    fn note(&mut self, results: &[(String, Outcome)], settle: Duration, max: Duration) {
        let now = Instant::now();
        for (rel, o) in results {
            if *o == Outcome::Unsettled {
                let delay = self.0.get(rel).map_or(settle, |r| (r.0 * 2).min(max));
                self.0.insert(rel.clone(), (delay, now + delay));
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

/// Trains the first map on its own thread; the archive counts as settled once it is done
/// (or failed).
fn train_first_map(archive: &Arc<Archive>) {
    let a = archive.clone();
    std::thread::spawn(move || {
        tracing::info!("training the first map");
        let result = a.retrain(&Retrain::default(), &mut |_| {});
        a.set_settled(true);
        match result {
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

/// Looks again at the takes whose retry is due.
fn retry_due(archive: &Archive, retry: &Retries) -> Vec<(String, Outcome)> {
    let mut results = Vec::new();
    for rel in retry.due() {
        match archive.index_path(&rel) {
            Ok(o) => results.push((rel, o)),
            Err(e) => tracing::error!(file = %rel, "indexing failed: {e}"),
        }
    }
    results
}

fn worker(archive: Arc<Archive>, cfg: WatchConfig, rx: mpsc::Receiver<Msg>) {
    let mut retry = Retries::default();
    let started = Instant::now();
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
        Err(e) => tracing::error!("reconciling the archive failed: {e}"),
    }
    let mut dirty = true;
    let mut next_rescan = cfg.rescan.map(|every| Instant::now() + every);
    loop {
        if dirty && retry.only_stuck() {
            archive.settled();
            if cfg.auto_train && archive.needs_first_map() {
                // Settled once the map is trained (train_first_map).
                train_first_map(&archive);
            } else {
                archive.set_settled(true);
            }
            dirty = false;
        }
        let mut wait = retry.next_in();
        if let Some(at) = next_rescan {
            wait = wait.min(at.saturating_duration_since(Instant::now()));
        }
        let msg = match rx.recv_timeout(wait) {
            Ok(Msg::Stop) | Err(RecvTimeoutError::Disconnected) => return,
            Err(RecvTimeoutError::Timeout)
                if next_rescan.is_some_and(|at| at <= Instant::now()) =>
            {
                next_rescan = cfg.rescan.map(|every| Instant::now() + every);
                archive.metrics().watch_events("rescan", 1);
                Msg::Rescan
            }
            Err(RecvTimeoutError::Timeout) => {
                let results = retry_due(&archive, &retry);
                // A retry that finds its take still unsettled changes nothing to announce.
                if results.iter().any(|(_, o)| *o != Outcome::Unsettled) {
                    dirty = true;
                    archive.set_settled(false);
                }
                log_outcomes(&results);
                retry.note(&results, cfg.settle, cfg.max_retry);
                continue;
            }
            Ok(msg) => msg,
        };
        archive.set_settled(false);
        let result = match msg {
            Msg::Rescan => archive.reconcile(),
            Msg::Paths(paths) => sync_paths(&archive, paths),
            Msg::Stop => return,
        };
        match result {
            Ok(results) => {
                dirty = true;
                log_outcomes(&results);
                retry.note(&results, cfg.settle, cfg.max_retry);
            }
            Err(e) => {
                dirty = true;
                tracing::error!("applying archive changes failed: {e}");
            }
        }
    }
}
