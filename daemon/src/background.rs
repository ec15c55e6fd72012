//! The background work: rayon's global threads, which index takes, select samples, train and
//! map, and the threads that drive them (the indexer, a retrain's), run at a lower CPU
//! priority ([`NICE`]) than the threads that answer requests, so that on a busy server a
//! retrain takes longer instead of making searches and tag writes wait. Searches use no
//! rayon thread: what they split runs on scoped threads of normal priority. A thread once
//! lowered stays so (raising it again needs a privilege), so only threads of their own are.
//!
//! A lower priority is not enough where the machine's CPU time is capped (a container's CPU
//! limit, a VM's share of its host): background work that fills every idle moment spends the
//! cap, and then the whole process is stopped until the cap's period ends, searches with it.
//! So while requests are being answered ([`foreground`]), a background loop rests as long
//! as it worked ([`Pacer`]): it takes about half the time it would, and leaves the rest.
//! A retrain's sample selection and training are paced; work done under the writer lock
//! (the new map's nodes), which landing takes wait for, is not.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The nice value of the background threads (0 is the default, 19 the lowest priority).
pub const NICE: i32 = 10;

/// The names of the background threads: `mm-bg-0`, `mm-bg-1`, …
pub const THREAD_PREFIX: &str = "mm-bg-";

/// Builds rayon's global pool with every thread named and at [`NICE`]; call it once at start,
/// before any parallel work.
pub fn init() -> Result<(), rayon::ThreadPoolBuildError> {
    rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("{THREAD_PREFIX}{i}"))
        .start_handler(|_| lower_this_thread())
        .build_global()
}

/// Runs `f` on a new thread named `name` at the background priority: the indexer, the first
/// map's training, a retrain asked for over gRPC (which would otherwise hold one of the
/// threads that answer requests).
pub fn spawn<T: Send + 'static>(
    name: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<T>> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(move || {
            lower_this_thread();
            f()
        })
}

/// Lowers the calling thread's priority to [`NICE`] for good (on Linux a nice value is per
/// thread, and threads it starts inherit it); a refusal leaves it as it was. Only for a
/// thread of the background work's own, never one of a pool that also answers requests.
#[cfg(target_os = "linux")]
fn lower_this_thread() {
    // SAFETY: plain system calls on the calling thread's own id.
    unsafe {
        let tid = libc::gettid();
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, NICE);
    }
}

/// No priorities off Linux.
#[cfg(not(target_os = "linux"))]
fn lower_this_thread() {}

/// Work a [`Pacer`] lets run before it may rest.
const SLICE: Duration = Duration::from_millis(4);
/// The longest rest at once (a loop step that ran long rests no longer than this).
const MAX_REST: Duration = Duration::from_millis(20);
/// A request begun this recently counts as requests being answered.
const BUSY_WINDOW: Duration = Duration::from_millis(200);

/// When the process's clock started: the origin of [`FOREGROUND_AT`].
static ORIGIN: OnceLock<Instant> = OnceLock::new();
/// When a request last began being answered (ms since [`ORIGIN`], plus one: 0 is never).
static FOREGROUND_AT: AtomicU64 = AtomicU64::new(0);

fn since_origin() -> Duration {
    ORIGIN.get_or_init(Instant::now).elapsed()
}

/// Notes that a request is being answered now (where requests go off the async threads).
pub fn foreground() {
    let ms = since_origin().as_millis() as u64 + 1;
    FOREGROUND_AT.store(ms, Ordering::Relaxed);
}

/// Whether a request began within [`BUSY_WINDOW`].
fn serving() -> bool {
    recent(
        FOREGROUND_AT.load(Ordering::Relaxed),
        since_origin().as_millis() as u64 + 1,
    )
}

/// Whether a request begun at `at` (as [`FOREGROUND_AT`] counts; 0 for never) is within
/// [`BUSY_WINDOW`] of `now`.
fn recent(at: u64, now: u64) -> bool {
    at != 0 && now.saturating_sub(at) <= BUSY_WINDOW.as_millis() as u64
}

/// Paces a background loop: call [`Pacer::step`] between its steps. While requests are being
/// answered, after each [`SLICE`] of work it rests as long as it worked (at most
/// [`MAX_REST`]); otherwise it never rests.
pub struct Pacer {
    since: Instant,
}

impl Default for Pacer {
    fn default() -> Self {
        Pacer::new()
    }
}

impl Pacer {
    pub fn new() -> Pacer {
        Pacer {
            since: Instant::now(),
        }
    }

    /// Rests if the loop worked a slice while requests were being answered; returns the rest.
    pub fn step(&mut self) -> Duration {
        let worked = self.since.elapsed();
        if worked < SLICE {
            return Duration::ZERO;
        }
        let rest = if serving() {
            worked.min(MAX_REST)
        } else {
            Duration::ZERO
        };
        if !rest.is_zero() {
            std::thread::sleep(rest);
        }
        self.since = Instant::now();
        rest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_count_as_being_answered_for_a_window() {
        let window = BUSY_WINDOW.as_millis() as u64;
        assert!(!recent(0, 5), "no request yet");
        assert!(recent(1000, 1000));
        assert!(recent(1000, 1000 + window));
        assert!(!recent(1000, 1001 + window));
    }

    #[test]
    fn a_pacer_rests_as_long_as_it_worked_while_requests_are_answered() {
        let mut pacer = Pacer::new();
        foreground();
        let work = Instant::now();
        while work.elapsed() < SLICE * 2 {}
        let rest = pacer.step();
        assert!(rest >= SLICE * 2 && rest <= MAX_REST, "{rest:?}");
        // Less than a slice of work since: no rest.
        assert_eq!(pacer.step(), Duration::ZERO);
    }
}
