//! Copies of the database: a backup taken while serving (every table read in one read
//! transaction, so a consistent snapshot, written into a new database file that is renamed
//! into place once complete), the tags carried into a new database across a schema upgrade
//! ([`migrate`]), and a restore from a backup before the daemon opens its db ([`restore`]).
//!
//! A schema upgrade builds the new database beside the old one first (`FILE.migrating`,
//! holding the old one's tags), then links the old file to `FILE.schema-N.bak` and renames the
//! new one over `FILE`: a crash at any point leaves either the old database, to be migrated
//! again, or the new one with the tags. A later schema that changes the tags' encoding
//! converts them here.

use super::tags::{TAG_HASHES, TAG_PATHS, TAGS};
use super::{
    BMUS, FILES, GENERATIONS, META, PATHS, RUNS, Result, SAMPLES, SCHEMA_VERSION, Store,
    StoreError, VECTORS,
};
use redb::{
    Database, Key, ReadTransaction, ReadableDatabase, ReadableTable, TableDefinition, Value,
    WriteTransaction,
};
use std::path::{Path, PathBuf};

/// `path` with `suffix` appended to its file name.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(suffix);
    PathBuf::from(p)
}

/// `PATH.NAME.bak`, or `PATH.NAME.1.bak`, `.2.bak` … when taken.
fn free_name(path: &Path, name: &str) -> PathBuf {
    (0..)
        .map(|n| match n {
            0 => with_suffix(path, &format!(".{name}.bak")),
            n => with_suffix(path, &format!(".{name}.{n}.bak")),
        })
        .find(|b| !b.exists())
        .expect("some backup name is free")
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> StoreError {
    move |e| StoreError::Db(format!("{what}: {e}"))
}

/// Copies table `def` from `src` into `dst` (a table `src` lacks is nothing to copy);
/// returns its rows.
fn copy_table<K: Key + 'static, V: Value + 'static>(
    src: &ReadTransaction,
    dst: &WriteTransaction,
    def: TableDefinition<K, V>,
) -> Result<u64> {
    let from = match src.open_table(def) {
        Ok(t) => t,
        Err(redb::TableError::TableDoesNotExist(_)) => return Ok(0),
        Err(e) => return Err(e.into()),
    };
    let mut to = dst.open_table(def)?;
    let mut rows = 0;
    for entry in from.iter()? {
        let (k, v) = entry?;
        to.insert(k.value(), v.value())?;
        rows += 1;
    }
    Ok(rows)
}

/// Copies the tag tables and the next tag id.
fn copy_tags(src: &ReadTransaction, dst: &WriteTransaction) -> Result<u64> {
    let rows = copy_table(src, dst, TAGS)?;
    copy_table(src, dst, TAG_PATHS)?;
    copy_table(src, dst, TAG_HASHES)?;
    if let Ok(meta) = src.open_table(META)
        && let Some(v) = meta.get("next_tag_id")?
    {
        dst.open_table(META)?.insert("next_tag_id", v.value())?;
    }
    Ok(rows)
}

impl Store {
    /// Writes a consistent copy of the whole database to `to` (through `to.partial`, renamed
    /// once complete and synced) while the daemon goes on serving and writing. Returns its
    /// size in bytes.
    pub fn backup(&self, to: &Path) -> Result<u64> {
        let src = self.handle.read(|db| Ok(db.begin_read()?))?;
        let partial = with_suffix(to, ".partial");
        let _ = std::fs::remove_file(&partial);
        let result = (|| {
            let out = Database::create(&partial)?;
            let dst = out.begin_write()?;
            copy_table(&src, &dst, META)?;
            copy_table(&src, &dst, FILES)?;
            copy_table(&src, &dst, PATHS)?;
            copy_table(&src, &dst, VECTORS)?;
            copy_table(&src, &dst, SAMPLES)?;
            copy_table(&src, &dst, GENERATIONS)?;
            copy_table(&src, &dst, BMUS)?;
            copy_table(&src, &dst, RUNS)?;
            copy_tags(&src, &dst)?;
            dst.commit()?;
            drop(out);
            std::fs::rename(&partial, to)
                .map_err(io(format!("renaming the backup to {}", to.display())))?;
            std::fs::metadata(to)
                .map(|m| m.len())
                .map_err(io(format!("the backup {}", to.display())))
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&partial);
        }
        result
    }
}

/// Replaces the database at `path` (of an older schema `found`) by a new one made by
/// `create` holding only the old one's tags, keeping the old file as `FILE.schema-N.bak`;
/// returns that backup's path.
pub(super) fn migrate(
    path: &Path,
    found: u64,
    create: &dyn Fn(&Path) -> Result<()>,
) -> Result<PathBuf> {
    let fresh = with_suffix(path, ".migrating");
    let _ = std::fs::remove_file(&fresh);
    create(&fresh)?;
    let carried = {
        let old = Database::open(path)?;
        let new = Database::open(&fresh)?;
        let mut dst = new.begin_write()?;
        dst.set_quick_repair(true);
        let rows = copy_tags(&old.begin_read()?, &dst)?;
        dst.commit()?;
        rows
    };
    let backup = free_name(path, &format!("schema-{found}"));
    std::fs::hard_link(path, &backup)
        .or_else(|_| std::fs::copy(path, &backup).map(|_| ()))
        .map_err(io(format!(
            "keeping the old index {} as {}",
            path.display(),
            backup.display()
        )))?;
    std::fs::rename(&fresh, path).map_err(io(format!(
        "moving the new index {} to {}",
        fresh.display(),
        path.display()
    )))?;
    tracing::info!(tags = carried, db = %path.display(), "carried the tags into the new index");
    Ok(backup)
}

/// Puts the backup `backup` in place of the database `db` before the daemon opens it: the
/// backup is copied to `db.restoring`, checked to be a motionmap database of a schema this
/// build reads (an older one is migrated on open as usual), and renamed over `db`; a `db`
/// already there is kept as `db.before-restore.bak`, whose path is returned. A `db` another
/// daemon holds is refused.
pub fn restore(backup: &Path, db: &Path) -> Result<Option<PathBuf>> {
    if db.exists() {
        match Database::open(db) {
            Err(redb::DatabaseError::DatabaseAlreadyOpen) => {
                return Err(StoreError::InUse {
                    path: db.display().to_string(),
                    holder: std::fs::read_to_string(super::pid_file(db))
                        .ok()
                        .and_then(|t| t.trim().parse().ok()),
                });
            }
            other => drop(other),
        }
    }
    let staged = with_suffix(db, ".restoring");
    std::fs::copy(backup, &staged)
        .map_err(io(format!("copying the backup {}", backup.display())))?;
    let checked = (|| {
        let copy = Database::open(&staged)?;
        let txn = copy.begin_read()?;
        let schema = match txn.open_table(META) {
            Ok(meta) => meta
                .get("schema")?
                .map(|v| super::codec::read_u64(v.value(), "schema")),
            Err(redb::TableError::TableDoesNotExist(_)) => None,
            Err(e) => return Err(e.into()),
        };
        match schema.transpose()? {
            None => Err(StoreError::Db(format!(
                "{} is not a motionmap index (it has no schema version)",
                backup.display()
            ))),
            Some(v) if v > SCHEMA_VERSION => Err(StoreError::Schema {
                path: backup.display().to_string(),
                found: v,
                expected: SCHEMA_VERSION,
            }),
            Some(_) => Ok(()),
        }
    })();
    if let Err(e) = checked {
        let _ = std::fs::remove_file(&staged);
        return Err(e);
    }
    let aside = db.exists().then(|| free_name(db, "before-restore"));
    if let Some(aside) = &aside {
        std::fs::rename(db, aside).map_err(io(format!("moving {} aside", db.display())))?;
    }
    std::fs::rename(&staged, db).map_err(io(format!("moving the backup to {}", db.display())))?;
    Ok(aside)
}
