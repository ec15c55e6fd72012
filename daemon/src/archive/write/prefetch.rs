//! Read-ahead for a sync over takes the page cache does not hold (a daemon started after a
//! reboot, an archive copied in): a thread of its own opens the takes a little ahead of the
//! ones being parsed and asks the kernel to read them ([`will_need`]), so the disk is kept
//! busy while the cores parse, instead of each parser waiting for its own file.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// Takes the read-ahead stays ahead of the parsers by, at most.
pub(super) const AHEAD: usize = 512;

/// Where the parsers are (the index of the next take they look at), shared with the
/// read-ahead thread.
#[derive(Default)]
pub(super) struct Progress(AtomicUsize);

impl Progress {
    /// The parsers have started on take `at`.
    pub(super) fn reached(&self, at: usize) {
        self.0.fetch_max(at, Ordering::Relaxed);
    }
}

/// Asks for `paths` (in the order they will be read) to be read into the page cache, staying
/// at most [`AHEAD`] takes ahead of `progress`; returns when all are asked for or `stop`
/// says so.
pub(super) fn run(paths: &[&Path], progress: &Progress, stop: &dyn Fn() -> bool) {
    run_with(paths, progress, stop, &will_need);
}

/// [`run`] with `advise` for [`will_need`].
fn run_with(paths: &[&Path], progress: &Progress, stop: &dyn Fn() -> bool, advise: &dyn Fn(&Path)) {
    for (i, path) in paths.iter().enumerate() {
        while i > progress.0.load(Ordering::Relaxed) + AHEAD {
            if stop() {
                return;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        if stop() {
            return;
        }
        advise(path);
    }
}

/// Starts reading the whole file at `path` into the page cache without waiting for it
/// (`posix_fadvise(WILLNEED)`); opening it also brings in its inode. Failures are ignored:
/// the parser reads the file anyway and reports what is wrong with it.
#[cfg(target_os = "linux")]
pub(super) fn will_need(path: &Path) {
    use std::os::fd::AsRawFd;
    if let Ok(file) = std::fs::File::open(path) {
        // SAFETY: the descriptor is open for the call; the advice reads nothing into memory
        // the program owns.
        unsafe {
            libc::posix_fadvise(file.as_raw_fd(), 0, 0, libc::POSIX_FADV_WILLNEED);
        }
    }
}

/// No read-ahead off Linux.
#[cfg(not(target_os = "linux"))]
pub(super) fn will_need(_path: &Path) {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;
    use std::sync::Mutex;

    #[test]
    fn read_ahead_stays_ahead_by_at_most_its_window_and_stops_when_told() {
        let owned: Vec<PathBuf> = (0..3 * AHEAD)
            .map(|i| PathBuf::from(format!("t{i}")))
            .collect();
        let paths: Vec<&Path> = owned.iter().map(PathBuf::as_path).collect();
        let (progress, advised) = (Progress::default(), Mutex::new(Vec::new()));
        let stop = std::sync::atomic::AtomicBool::new(false);
        std::thread::scope(|scope| {
            scope.spawn(|| {
                let advise = |p: &Path| advised.lock().unwrap().push(p.to_path_buf());
                run_with(&paths, &progress, &|| stop.load(Ordering::Relaxed), &advise);
            });
            let count = || advised.lock().unwrap().len();
            let settle = |want: usize| {
                for _ in 0..500 {
                    if count() == want {
                        std::thread::sleep(Duration::from_millis(20));
                        return count();
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
                count()
            };
            // Parsers at take 0: takes 0..=AHEAD are asked for, and no more.
            assert_eq!(settle(AHEAD + 1), AHEAD + 1);
            progress.reached(AHEAD);
            assert_eq!(settle(2 * AHEAD + 1), 2 * AHEAD + 1);
            // Progress never goes back.
            progress.reached(1);
            assert_eq!(settle(2 * AHEAD + 1), 2 * AHEAD + 1);
            stop.store(true, Ordering::Relaxed);
        });
        let advised = advised.into_inner().unwrap();
        assert_eq!(advised.len(), 2 * AHEAD + 1, "stopped where it waited");
        assert_eq!(advised, owned[..2 * AHEAD + 1], "in order");
        // A missing file is no error.
        will_need(Path::new("/nonexistent/motionmap/take.bvh"));
    }
}
