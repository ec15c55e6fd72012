//! The redb handle under the store: opening the file (one daemon per db: a second one is
//! refused at once, naming the file and the holder's pid recorded next to it), reopening it
//! after a failed write (redb then refuses every later operation until the database is
//! closed and opened again, which also repairs it), and the last write error for `status`.
//!
//! A failed write transaction is kept wholly or not at all (redb commits atomically): when
//! only the final sync failed, the reopened database may hold it. The archive applies a
//! change to memory only after its commit succeeded, so the previous state keeps serving;
//! the change is retried by the watcher.
//!
//! For tests, `MOTIONMAP_FAIL_WRITES=FILE` opens the database over [`FaultBackend`], which
//! fails every write, resize and sync with "No space left on device" while FILE exists.

use super::StoreError;
use redb::backends::FileBackend;
use redb::{BackendError, Database, StorageBackend, WriteTransaction};
use std::ops::Bound;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, RwLock, RwLockReadGuard};

type Result<T> = std::result::Result<T, StoreError>;

/// The environment variable naming the fault trigger file (tests only).
pub const FAIL_WRITES_ENV: &str = "MOTIONMAP_FAIL_WRITES";

/// Opens a fresh [`Database`] (the first time, and after a failure).
type Opener = Box<dyn Fn() -> Result<Database> + Send + Sync>;

/// The database, reopened after a failure.
pub(super) struct Handle {
    db: RwLock<Option<Database>>,
    open: Opener,
    /// An operation failed: reopen before the next one.
    failed: AtomicBool,
    /// The last failed write, cleared by the next successful one.
    last_error: Mutex<Option<String>>,
    /// The pid file written next to the db file, removed when the handle is dropped.
    pid_file: Option<PathBuf>,
}

/// Read access to the open database.
pub(super) struct Db<'a>(RwLockReadGuard<'a, Option<Database>>);

impl std::ops::Deref for Db<'_> {
    type Target = Database;
    fn deref(&self) -> &Database {
        self.0.as_ref().expect("checked when made")
    }
}

/// `FILE.pid`: where the daemon holding `FILE` records its pid.
pub fn pid_file(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".pid");
    PathBuf::from(p)
}

impl Handle {
    /// A handle over `open`'s database (opened now).
    pub(super) fn new(open: Opener, pid_file: Option<PathBuf>) -> Result<Handle> {
        let db = open()?;
        if let Some(p) = &pid_file {
            // Only the daemon holding the lock writes it; failing to is not fatal.
            if let Err(e) = std::fs::write(p, format!("{}\n", std::process::id())) {
                tracing::warn!(file = %p.display(), "cannot record the daemon's pid: {e}");
            }
        }
        Ok(Handle {
            db: RwLock::new(Some(db)),
            open,
            failed: AtomicBool::new(false),
            last_error: Mutex::new(None),
            pid_file,
        })
    }

    /// The opener of the database file at `path`: over [`FaultBackend`] when
    /// [`FAIL_WRITES_ENV`] is set, else redb's own file backend. A file another process
    /// holds is refused at once with [`StoreError::InUse`].
    pub(super) fn file_opener(path: &Path, cache: usize) -> Opener {
        let path = path.to_path_buf();
        let trigger = std::env::var_os(FAIL_WRITES_ENV).map(PathBuf::from);
        Box::new(move || {
            let mut builder = Database::builder();
            builder.set_cache_size(cache);
            let opened = match &trigger {
                None => builder.create(&path),
                Some(trigger) => {
                    let file = std::fs::OpenOptions::new()
                        .read(true)
                        .write(true)
                        .create(true)
                        .truncate(false)
                        .open(&path)
                        .map_err(|e| StoreError::Db(format!("{}: {e}", path.display())))?;
                    builder.create_with_backend(FaultBackend {
                        inner: FileBackend::new(file),
                        trigger: trigger.clone(),
                    })
                }
            };
            opened.map_err(|e| match e {
                redb::DatabaseError::DatabaseAlreadyOpen => StoreError::InUse {
                    path: path.display().to_string(),
                    holder: std::fs::read_to_string(pid_file(&path))
                        .ok()
                        .and_then(|t| t.trim().parse::<u32>().ok()),
                },
                e => StoreError::Db(format!("{}: {e}", path.display())),
            })
        })
    }

    /// The open database, reopened first if an operation failed since.
    pub(super) fn db(&self) -> Result<Db<'_>> {
        if self.failed.load(Ordering::Acquire) {
            let mut slot = self.db.write().unwrap_or_else(|e| e.into_inner());
            if self.failed.load(Ordering::Acquire) {
                // The old handle must be closed (its file lock released) before reopening.
                drop(slot.take());
                let db = (self.open)()?;
                tracing::info!("index database reopened after a failure");
                *slot = Some(db);
                self.failed.store(false, Ordering::Release);
            }
        }
        let guard = self.db.read().unwrap_or_else(|e| e.into_inner());
        if guard.is_none() {
            return Err(StoreError::Db(
                "the index database could not be reopened".into(),
            ));
        }
        Ok(Db(guard))
    }

    /// Runs `f` in one write transaction and commits it; a failure is logged, kept for
    /// `status` ([`Handle::last_error`]) and makes the next operation reopen the database.
    pub(super) fn write<T>(
        &self,
        what: &str,
        f: impl FnOnce(&WriteTransaction) -> Result<T>,
    ) -> Result<T> {
        let result = self.db().and_then(|db| {
            let mut txn = db.begin_write()?;
            // Each commit records the allocator state (and commits in two phases), so that
            // opening the file after a kill -9 needs no walk of the whole database.
            txn.set_quick_repair(true);
            let value = f(&txn)?;
            txn.commit()?;
            Ok(value)
        });
        let mut last = self.last_error.lock().unwrap_or_else(|e| e.into_inner());
        match &result {
            Ok(_) => *last = None,
            Err(e) => {
                self.failed.store(true, Ordering::Release);
                let message = format!("writing the index ({what}) failed: {e}");
                tracing::error!("{message}; nothing of it was kept, the previous state serves");
                *last = Some(message);
            }
        }
        result
    }

    /// Runs a read on the database; a failure makes the next operation reopen it.
    pub(super) fn read<T>(&self, f: impl FnOnce(&Database) -> Result<T>) -> Result<T> {
        let result = self.db().and_then(|db| f(&db));
        if result.is_err() {
            self.failed.store(true, Ordering::Release);
        }
        result
    }

    /// The last failed write, while no write has succeeded since.
    pub(super) fn last_error(&self) -> Option<String> {
        self.last_error
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

impl Drop for Handle {
    fn drop(&mut self) {
        if let Some(p) = &self.pid_file
            && std::fs::read_to_string(p).is_ok_and(|t| t.trim() == std::process::id().to_string())
        {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// redb's file backend, failing writes while a trigger file exists (tests: a full disk on
/// demand). Reads and locks pass through.
#[derive(Debug)]
pub struct FaultBackend {
    inner: FileBackend,
    trigger: PathBuf,
}

impl FaultBackend {
    fn check(&self) -> std::result::Result<(), BackendError> {
        if self.trigger.exists() {
            Err(BackendError::Io(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                format!(
                    "No space left on device (injected while {} exists)",
                    self.trigger.display()
                ),
            )))
        } else {
            Ok(())
        }
    }
}

impl StorageBackend for FaultBackend {
    fn len(&self) -> std::result::Result<u64, BackendError> {
        self.inner.len()
    }
    fn read(&self, offset: u64, out: &mut [u8]) -> std::result::Result<(), BackendError> {
        self.inner.read(offset, out)
    }
    fn set_len(&self, len: u64) -> std::result::Result<(), BackendError> {
        self.check()?;
        self.inner.set_len(len)
    }
    fn sync_data(&self) -> std::result::Result<(), BackendError> {
        self.check()?;
        self.inner.sync_data()
    }
    fn write(&self, offset: u64, data: &[u8]) -> std::result::Result<(), BackendError> {
        self.check()?;
        self.inner.write(offset, data)
    }
    fn close(&self) -> std::result::Result<(), BackendError> {
        self.inner.close()
    }
    fn try_lock_range(
        &self,
        start: Bound<u64>,
        end: Bound<u64>,
    ) -> std::result::Result<bool, BackendError> {
        self.inner.try_lock_range(start, end)
    }
    fn try_lock_shared_range(
        &self,
        start: Bound<u64>,
        end: Bound<u64>,
    ) -> std::result::Result<bool, BackendError> {
        self.inner.try_lock_shared_range(start, end)
    }
    fn lock_range(
        &self,
        start: Bound<u64>,
        end: Bound<u64>,
    ) -> std::result::Result<(), BackendError> {
        self.inner.lock_range(start, end)
    }
    fn lock_shared_range(
        &self,
        start: Bound<u64>,
        end: Bound<u64>,
    ) -> std::result::Result<(), BackendError> {
        self.inner.lock_shared_range(start, end)
    }
    fn unlock_range(
        &self,
        start: Bound<u64>,
        end: Bound<u64>,
    ) -> std::result::Result<(), BackendError> {
        self.inner.unlock_range(start, end)
    }
    fn query_lock_range(
        &self,
        start: Bound<u64>,
        end: Bound<u64>,
    ) -> std::result::Result<bool, BackendError> {
        self.inner.query_lock_range(start, end)
    }
}
