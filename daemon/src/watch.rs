//! Watching the archive folder: start-up reconciliation, a debounced recursive watch, retries
//! for takes still being written (the archive decides which those are:
//! [`crate::archive::WRITE_GRACE`]), and the first map trained once the first scan settles.
//!
//! One worker thread owns every change to the archive (takes are applied in the order the
//! watcher reports them); retrains run on their own thread and never block it.

use crate::archive::{Archive, Outcome, ROOT_CHECK};
use crate::request::Retrain;
use notify_debouncer_full::notify::{self, RecursiveMode};
use notify_debouncer_full::{
    DebounceEventResult, Debouncer, FileIdCache, new_debouncer, new_debouncer_opt,
};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

/// The quiet time after a change before a take counts as settled, when none is configured.
pub const DEFAULT_SETTLE: Duration = Duration::from_millis(250);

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
            settle: DEFAULT_SETTLE,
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
    let root = archive.root().to_path_buf();
    let rewatch = match cfg.poll {
        None => rewatcher(new_debouncer(cfg.settle, None, handler)?, root)?,
        Some(interval) => {
            let config = notify_debouncer_full::Config::default()
                .with_timeout(cfg.settle)
                .with_notify_config(
                    notify::Config::default()
                        .with_poll_interval(interval)
                        .with_event_kinds(notify::EventKindMask::CORE),
                );
            let debouncer = new_debouncer_opt::<_, notify::PollWatcher, _>(
                config,
                handler,
                notify_debouncer_full::NoCache::new(),
            )?;
            tracing::info!(
                seconds = interval.as_secs_f64(),
                "watching the archive by polling"
            );
            rewatcher(debouncer, root)?
        }
    };
    let worker = crate::background::spawn("motionmap-indexer", move || {
        worker(archive, cfg, rx, rewatch)
    })
    .expect("spawn the indexer thread");
    Ok(Watcher {
        tx,
        worker: Some(worker),
    })
}

/// Starts `debouncer` on `root` and returns the closure that watches it anew; the worker
/// owns it, so the watch is dropped (and stops) with the worker.
fn rewatcher<T, C>(
    mut debouncer: Debouncer<T, C>,
    root: PathBuf,
) -> notify_debouncer_full::notify::Result<Rewatch>
where
    T: notify::Watcher + Send + 'static,
    C: FileIdCache + Send + 'static,
{
    debouncer.watch(&root, RecursiveMode::Recursive)?;
    let debouncer = std::sync::Mutex::new(debouncer);
    Ok(Box::new(move || {
        let mut d = debouncer.lock().unwrap_or_else(|e| e.into_inner());
        let _ = d.unwatch(&root);
        if let Err(e) = d.watch(&root, RecursiveMode::Recursive) {
            tracing::warn!(archive = %root.display(), "watching the archive folder again failed: {e}");
        }
    }))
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

/// Trains the first map on its own thread; the archive counts as settled once it is done
/// (or failed).
fn train_first_map(archive: &Arc<Archive>) {
    let a = archive.clone();
    crate::background::spawn("motionmap-first-map", move || {
        tracing::info!("training the first map");
        let result = a.retrain(&Retrain::default(), &mut |_| {});
        a.indexer().set_settled(true);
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
    })
    .expect("spawn the first map's thread");
}

/// Syncs the takes among `paths`, or reconciles everything when a folder moved.
fn sync_paths(
    archive: &Archive,
    paths: Vec<PathBuf>,
) -> crate::error::Result<Vec<(String, Outcome)>> {
    let mut rels: Vec<String> = Vec::new();
    for p in paths {
        if let Some(takes) = archive.indexer().takes_of_skeleton(&p) {
            // A skeleton changed, came or went: the AMC takes it pairs with are looked at
            // again (in the same batches, one transaction each).
            rels.extend(takes);
            continue;
        }
        match archive.indexer().relative(&p) {
            Some(rel) => rels.push(rel),
            // A folder moved in or out, or something odd: look at everything.
            None if p.is_dir() || p.extension().is_none() => return archive.indexer().reconcile(),
            None => {}
        }
    }
    rels.sort();
    rels.dedup();
    archive.indexer().sync(&rels)
}

/// Looks again at the takes whose retry is due. A take that could not be recorded (the
/// index database failed) is retried later, as if still unsettled.
fn retry_due(archive: &Archive, retry: &Retries) -> Vec<(String, Outcome)> {
    let mut results = Vec::new();
    for rel in retry.due() {
        match archive.indexer().index_path(&rel) {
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

/// The indexer thread's state between messages.
struct Worker {
    archive: Arc<Archive>,
    cfg: WatchConfig,
    retry: Retries,
    /// After a failed reconciliation: (delay, when to reconcile again).
    redo: Option<(Duration, Instant)>,
    /// Changes were applied since the archive last counted as settled.
    dirty: bool,
    /// When the archive folder was last looked at.
    checked: Instant,
    next_rescan: Option<Instant>,
}

/// What woke the worker besides a message.
struct Due {
    /// The archive folder came back (or another stands in its place).
    returned: bool,
    redo: bool,
    rescan: bool,
}

impl Due {
    fn any(&self) -> bool {
        self.returned || self.redo || self.rescan
    }
}

fn worker(archive: Arc<Archive>, cfg: WatchConfig, rx: mpsc::Receiver<Msg>, rewatch: Rewatch) {
    let mut w = Worker {
        next_rescan: cfg.rescan.map(|every| Instant::now() + every),
        archive,
        cfg,
        retry: Retries::default(),
        redo: None,
        dirty: true,
        checked: Instant::now(),
    };
    w.first_reconcile();
    loop {
        w.settle_if_quiet();
        let msg = rx.recv_timeout(w.wait());
        let due = w.due(&rewatch);
        if !matches!(msg, Err(RecvTimeoutError::Timeout)) || due.any() {
            w.archive.indexer().set_settled(false);
        }
        let result = match msg {
            Ok(Msg::Stop) | Err(RecvTimeoutError::Disconnected) => return,
            _ if due.any() => w.archive.indexer().reconcile(),
            Ok(Msg::Rescan) => w.archive.indexer().reconcile(),
            Ok(Msg::Paths(paths)) => sync_paths(&w.archive, paths),
            Err(RecvTimeoutError::Timeout) => {
                w.retry_due();
                continue;
            }
        };
        w.applied(result, &due);
    }
}

impl Worker {
    /// The start-up reconciliation.
    fn first_reconcile(&mut self) {
        let started = Instant::now();
        match self.archive.indexer().reconcile() {
            Ok(results) => {
                tracing::info!(
                    files = results.len(),
                    seconds = started.elapsed().as_secs_f64(),
                    "archive reconciled"
                );
                self.noted(&results);
            }
            Err(e) => {
                tracing::error!("reconciling the archive failed (retried): {e}");
                self.redo = self.next_redo();
            }
        }
    }

    /// Once only stuck takes are left: settled (or the first map trained, then settled).
    fn settle_if_quiet(&mut self) {
        if !(self.dirty && self.retry.only_stuck()) {
            return;
        }
        let indexer = self.archive.indexer();
        indexer.settled();
        if self.cfg.auto_train && indexer.needs_first_map() {
            // Settled once the map is trained (train_first_map).
            train_first_map(&self.archive);
        } else if self.redo.is_none() {
            indexer.set_settled(true);
        }
        self.dirty = false;
    }

    /// How long to wait for a message: until the next retry, redo, rescan or folder check.
    fn wait(&self) -> Duration {
        let mut wait = self.retry.next_in().min(ROOT_CHECK);
        for at in [self.redo.map(|(_, at)| at), self.next_rescan]
            .into_iter()
            .flatten()
        {
            wait = wait.min(at.saturating_duration_since(Instant::now()));
        }
        wait
    }

    /// What is due besides the message. The archive folder is looked at every second
    /// whatever else happens: when it comes back (or another folder stands in its place) it
    /// is watched anew and reconciled.
    fn due(&mut self, rewatch: &Rewatch) -> Due {
        let mut returned = false;
        if self.checked.elapsed() >= ROOT_CHECK {
            self.checked = Instant::now();
            returned = self.archive.indexer().check_root().returned;
            if returned {
                rewatch();
            }
        }
        let rescan = self.next_rescan.is_some_and(|at| at <= Instant::now());
        if rescan {
            self.next_rescan = self.cfg.rescan.map(|every| Instant::now() + every);
            self.archive.metrics().watch_events("rescan", 1);
        }
        Due {
            returned,
            redo: self.redo.is_some_and(|(_, at)| at <= Instant::now()),
            rescan,
        }
    }

    /// Looks again at the takes whose retry is due.
    fn retry_due(&mut self) {
        let results = retry_due(&self.archive, &self.retry);
        // A retry that finds its take still unsettled changes nothing to announce.
        if results.iter().any(|(_, o)| *o != Outcome::Unsettled) {
            self.dirty = true;
            self.archive.indexer().set_settled(false);
        }
        self.noted(&results);
    }

    /// Logs outcomes and schedules the retries of takes still being written.
    fn noted(&mut self, results: &[(String, Outcome)]) {
        log_outcomes(results);
        self.retry
            .note(results, self.cfg.settle, self.cfg.max_retry);
    }

    /// After a sync or a reconciliation.
    fn applied(&mut self, result: crate::error::Result<Vec<(String, Outcome)>>, due: &Due) {
        match result {
            Ok(results) => {
                if due.returned || due.redo {
                    self.redo = None;
                }
                self.dirty = true;
                self.noted(&results);
            }
            Err(e) => {
                // Nothing of the failed change was kept (store first, memory after): the
                // whole archive is looked at again, which finds what is left to do.
                self.redo = self.next_redo();
                tracing::error!(
                    retry_in_s = self.redo.map_or(0.0, |(d, _)| d.as_secs_f64()),
                    "applying archive changes failed (retried): {e}"
                );
            }
        }
    }

    /// The next redo after a failed one: its delay doubles from [`FIRST_REDO`] up to
    /// [`MAX_REDO`].
    fn next_redo(&self) -> Option<(Duration, Instant)> {
        let delay = self.redo.map_or(FIRST_REDO, |(d, _)| (d * 2).min(MAX_REDO));
        Some((delay, Instant::now() + delay))
    }
}
