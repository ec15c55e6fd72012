//! The background work: rayon's global threads, which index takes, select samples, train and
//! map, and the threads that drive them (the indexer, a retrain's), run at a lower CPU
//! priority ([`NICE`]) than the threads that answer requests, so that on a busy server a
//! retrain takes longer instead of making searches and tag writes wait. Searches use no
//! rayon thread: what they split runs on scoped threads of normal priority. A thread once
//! lowered stays so (raising it again needs a privilege), so only threads of their own are.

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
