//! The durable index in redb: files, posture vectors, samples, map generations, per-file
//! frame → node arrays and the node → runs index, and beside it the team's own [`tags`]
//! (the one part not derived from the archive). Every change is one write transaction, so
//! a crash leaves either the whole change or none of it.
//!
//! Values are encoded with a small little-endian codec ([`codec`]); the schema carries a
//! version number checked on open. Backups, restores and the carrying of the tags across a
//! schema upgrade are in [`copy`].

use motionmap_engine::generation::Span;
use motionmap_engine::index::Run;
use motionmap_engine::samples::Source;
use redb::{
    Database, ReadableDatabase, ReadableTable, ReadableTableMetadata, TableDefinition,
    WriteTransaction,
};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::{Mutex, RwLock};

mod codec;
mod copy;
mod handle;
mod library;
pub mod tags;
#[cfg(test)]
mod tests;
pub(super) mod vectors;

use codec::{
    decode_file, decode_generation, decode_sample, decode_track, decode_u32s, encode_file,
    encode_generation, encode_sample, encode_track, encode_u32s, read_u64, sample_file,
};
pub use copy::restore;
use handle::Handle;
pub use handle::{FAIL_WRITES_ENV, pid_file};
pub use motionmap_engine::facts::Track;
use tags::TagChange;
pub use tags::{NewTag, Tag, TagBook};
use vectors::VECTORS;

/// The on-disk format version this build reads and writes. Version 2: posture vectors grew
/// from 54 to 57 floats (the travel velocity), so version 1's vectors, samples and maps
/// cannot be read as they are; the index is rebuilt from the archive instead
/// ([`Store::open_or_rebuild`]). Version 3: a take's vectors are kept in chunks
/// ([`vectors`]) where version 2 kept them in one value; its tags are carried over.
/// Version 4: chunks of 71 frames, one 16 KiB leaf each, where version 3's 84 frames took
/// a 32 KiB leaf (a third of the file was padding).
pub const SCHEMA_VERSION: u64 = 4;

/// redb's page cache (its default is 1 GiB, most of a large archive's resident memory; the
/// operating system caches the file as well, and scans stream through it).
const CACHE_BYTES: usize = 128 << 20;

const META: TableDefinition<&str, &[u8]> = TableDefinition::new("meta");
const FILES: TableDefinition<u32, &[u8]> = TableDefinition::new("files");
const PATHS: TableDefinition<&str, u32> = TableDefinition::new("paths");
/// Samples in selection order: seq → (file, frame, vector).
const SAMPLES: TableDefinition<u64, &[u8]> = TableDefinition::new("samples");
const GENERATIONS: TableDefinition<u64, &[u8]> = TableDefinition::new("generations");
/// (generation, file) → node of every frame.
const BMUS: TableDefinition<(u64, u32), &[u8]> = TableDefinition::new("bmus");
/// (generation, node, file) → the file's runs on that node as (start, end) pairs.
const RUNS: TableDefinition<(u64, u32, u32), &[u8]> = TableDefinition::new("runs");
/// file → its facts track ([`Track`]): written with the take's record, removed with it.
const FACTS: TableDefinition<u32, &[u8]> = TableDefinition::new("facts");

/// Store failures. Messages name the table and key that was wrong.
#[derive(Debug, Clone, thiserror::Error)]
pub enum StoreError {
    #[error("index database: {0}")]
    Db(String),
    #[error("index database {path}: schema version {found}, this build reads version {expected}")]
    Schema {
        path: String,
        found: u64,
        expected: u64,
    },
    #[error(
        "index database {path} is in use by another motionmapd{}: stop it first, or give this one another --db",
        holder.map_or(String::new(), |pid| format!(" (pid {pid})"))
    )]
    InUse { path: String, holder: Option<u32> },
    #[error("index database: corrupt {table} entry {key}: {what}")]
    Corrupt {
        table: &'static str,
        key: String,
        what: &'static str,
    },
    /// The database's file system is full (ENOSPC): the write was not kept.
    #[error("index database: the disk is full, nothing of this change was kept ({0})")]
    NoSpace(String),
}

impl StoreError {
    /// A redb failure by its message: a full file system is [`StoreError::NoSpace`].
    fn of(message: String) -> StoreError {
        if message.contains("No space left on device") || message.contains("os error 28") {
            StoreError::NoSpace(message)
        } else {
            StoreError::Db(message)
        }
    }
}

macro_rules! db_errors {
    ($($t:ty),*) => {$(
        impl From<$t> for StoreError {
            fn from(e: $t) -> Self {
                StoreError::of(e.to_string())
            }
        }
    )*};
}
db_errors!(
    redb::Error,
    redb::DatabaseError,
    redb::TransactionError,
    redb::TableError,
    redb::StorageError,
    redb::CommitError
);

type Result<T> = std::result::Result<T, StoreError>;

/// Indexing state of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileState {
    /// Seen, not yet indexed (still being written, or waiting for the first map).
    Pending,
    Indexed,
    Failed,
}

/// What the store knows of one archive file.
#[derive(Debug, Clone, PartialEq)]
pub struct FileRecord {
    pub id: u32,
    /// Path relative to the archive root, `/`-separated.
    pub path: String,
    pub size: u64,
    pub mtime_ns: i64,
    pub hash: u64,
    pub state: FileState,
    pub frames: u32,
    pub frame_time: f32,
    pub error: Option<String>,
    /// The `.asf` (path relative to the root) an AMC take is read against.
    pub skeleton: Option<String>,
}

/// A trained map generation (the engine's type; the store persists it).
pub use motionmap_engine::generation::GenerationRecord;

/// Everything the daemon loads at start.
#[derive(Debug, Default)]
pub struct Snapshot {
    pub files: Vec<FileRecord>,
    pub eps: Option<f32>,
    pub samples: Vec<(Source, Vec<f32>)>,
    pub generation: Option<GenerationRecord>,
    /// Per-file nodes on the current generation.
    pub bmus: Vec<(u32, Vec<u32>)>,
    /// The current generation's runs.
    pub runs: Vec<(u32, Run)>,
    pub next_file_id: u32,
    /// Per-file facts tracks (takes indexed before facts existed have none).
    pub facts: Vec<(u32, Track)>,
}

/// A sample with its source, as written to the store.
pub type SampleRow<'a> = (Source, &'a [f32]);

/// One indexed take to write: its record, vectors, new samples and nodes on the map.
pub struct IndexedTake<'a> {
    pub record: &'a FileRecord,
    pub vectors: &'a [f32],
    pub new_samples: &'a [(Source, &'a [f32])],
    /// Nodes of every frame on `generation`, when a map exists.
    pub bmus: Option<(u64, &'a [u32])>,
    /// The take's facts track.
    pub facts: Option<&'a Track>,
}

/// One change of a file, for [`Store::apply`].
pub enum Change<'a> {
    /// A pending or failed file: its record, without data.
    Record(&'a FileRecord),
    /// An indexed take.
    Indexed(IndexedTake<'a>),
    /// A file gone, with everything derived from it.
    Removed(u32),
}

/// A new generation to commit, with every file's nodes on it.
pub struct NewGeneration<'a> {
    pub record: &'a GenerationRecord,
    pub bmus: &'a [(u32, &'a [u32])],
    /// A re-selected sample set (with its ε) replacing the stored one.
    pub samples: Option<(f32, &'a [SampleRow<'a>])>,
}

/// The redb database.
pub struct Store {
    handle: Handle,
    /// The tags as committed, in memory.
    book: RwLock<TagBook>,
    /// Held from before a write that may change tags until its changes are in `book`, so
    /// the mirror takes them in commit order.
    tag_turn: Mutex<()>,
    /// Tag writes waiting for their turn, written together ([`library::TagQueue`]).
    tag_queue: library::TagQueue,
    /// A write that may have changed tags failed (it may have been kept): reload `book`.
    tags_dirty: AtomicBool,
    /// The database file (`None` in memory).
    path: Option<std::path::PathBuf>,
}

impl Store {
    /// Opens (or creates) the database file and checks its schema version. A file another
    /// process holds open is refused at once ([`StoreError::InUse`], naming the holder's pid
    /// when it recorded it in [`pid_file`]).
    pub fn open(path: &Path) -> Result<Store> {
        Store::open_as(path, SCHEMA_VERSION)
    }

    /// [`Store::open`] by a build whose schema is `version` (tests play later builds).
    fn open_as(path: &Path, version: u64) -> Result<Store> {
        let handle = Handle::new(Handle::file_opener(path, CACHE_BYTES), Some(pid_file(path)))?;
        let store = Store::init_as(handle, &path.display().to_string(), version)?;
        Ok(Store {
            path: Some(path.to_path_buf()),
            ..store
        })
    }

    /// The database file (`None` for a store in memory).
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The last failed write to the database, while none has succeeded since.
    pub fn last_error(&self) -> Option<String> {
        self.handle.last_error()
    }

    /// Opens the database file like [`Store::open`]; a file of an older schema is kept as
    /// `FILE.schema-N.bak` (never deleted) and a new database takes its place, holding the
    /// old one's tags and nothing else, the rest to be filled from the archive, which holds
    /// everything the index is derived from ([`copy::migrate`]). Returns the backup's path
    /// when that happened. A newer schema is refused untouched.
    pub fn open_or_rebuild(path: &Path) -> Result<(Store, Option<std::path::PathBuf>)> {
        Store::open_or_rebuild_as(path, SCHEMA_VERSION)
    }

    /// [`Store::open_or_rebuild`] by a build whose schema is `version`.
    fn open_or_rebuild_as(
        path: &Path,
        version: u64,
    ) -> Result<(Store, Option<std::path::PathBuf>)> {
        match Store::open_as(path, version) {
            Err(StoreError::Schema {
                found, expected, ..
            }) if found < expected => {
                let backup = copy::migrate(path, found, &|p| {
                    drop(Store::open_as(p, version)?);
                    Ok(())
                })?;
                Ok((Store::open_as(path, version)?, Some(backup)))
            }
            other => other.map(|s| (s, None)),
        }
    }

    /// A store in memory (tests).
    pub fn in_memory() -> Result<Store> {
        let db = Database::builder().create_with_backend(redb::backends::InMemoryBackend::new())?;
        // Reopening an in-memory database would lose it: it is never closed.
        let db = std::sync::Mutex::new(Some(db));
        let open = Box::new(move || {
            db.lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
                .ok_or_else(|| StoreError::Db("the in-memory database failed".into()))
        });
        Store::init(Handle::new(open, None)?, "<memory>")
    }

    fn init(handle: Handle, name: &str) -> Result<Store> {
        Store::init_as(handle, name, SCHEMA_VERSION)
    }

    fn init_as(handle: Handle, name: &str, version: u64) -> Result<Store> {
        let db = handle.db()?;
        let mut txn = db.begin_write()?;
        // As every commit of the store's ([`Handle::write`]): a kill -9 right after this one
        // leaves a file that opens without a walk of the whole database.
        txn.set_quick_repair(true);
        {
            let mut meta = txn.open_table(META)?;
            let found = meta.get("schema")?.map(|v| read_u64(v.value(), "schema"));
            match found {
                None => {
                    meta.insert("schema", version.to_le_bytes().as_slice())?;
                }
                Some(v) => {
                    let v = v?;
                    if v != version {
                        return Err(StoreError::Schema {
                            path: name.into(),
                            found: v,
                            expected: version,
                        });
                    }
                }
            }
            // Create every table so that readers never meet a missing one.
            txn.open_table(FILES)?;
            txn.open_table(PATHS)?;
            txn.open_table(VECTORS)?;
            txn.open_table(SAMPLES)?;
            txn.open_table(GENERATIONS)?;
            txn.open_table(BMUS)?;
            txn.open_table(RUNS)?;
            txn.open_table(FACTS)?;
            tags::create(&txn)?;
        }
        txn.commit()?;
        let book = tags::load(&db.begin_read()?)?;
        drop(db);
        Ok(Store {
            handle,
            book: RwLock::new(book),
            tag_turn: Mutex::new(()),
            tag_queue: library::TagQueue::default(),
            tags_dirty: AtomicBool::new(false),
            path: None,
        })
    }

    /// Loads the whole state needed to serve (vectors stay on disk).
    pub fn load(&self) -> Result<Snapshot> {
        self.handle.read(Store::load_from)
    }

    fn load_from(db: &Database) -> Result<Snapshot> {
        let txn = db.begin_read()?;
        let mut snap = Snapshot::default();
        let meta = txn.open_table(META)?;
        if let Some(v) = meta.get("eps")? {
            snap.eps = Some(f32::from_bits(read_u64(v.value(), "eps")? as u32));
        }
        let current = match meta.get("generation")? {
            Some(v) => Some(read_u64(v.value(), "generation")?),
            None => None,
        };
        let files = txn.open_table(FILES)?;
        for entry in files.iter()? {
            let (k, v) = entry?;
            snap.files.push(decode_file(k.value(), v.value())?);
        }
        snap.next_file_id = snap.files.iter().map(|f| f.id + 1).max().unwrap_or(0);
        if let Some(v) = meta.get("next_file_id")? {
            snap.next_file_id = snap
                .next_file_id
                .max(read_u64(v.value(), "next_file_id")? as u32);
        }
        let facts = txn.open_table(FACTS)?;
        for entry in facts.iter()? {
            let (k, v) = entry?;
            snap.facts
                .push((k.value(), decode_track(k.value(), v.value())?));
        }
        let samples = txn.open_table(SAMPLES)?;
        for entry in samples.iter()? {
            let (k, v) = entry?;
            snap.samples.push(decode_sample(k.value(), v.value())?);
        }
        if let Some(gen_id) = current {
            let gens = txn.open_table(GENERATIONS)?;
            let Some(v) = gens.get(gen_id)? else {
                return Err(StoreError::Corrupt {
                    table: "generations",
                    key: gen_id.to_string(),
                    what: "the current generation is missing",
                });
            };
            snap.generation = Some(decode_generation(gen_id, v.value())?);
            let bmus = txn.open_table(BMUS)?;
            for entry in bmus.range((gen_id, 0)..=(gen_id, u32::MAX))? {
                let (k, v) = entry?;
                let (_, file) = k.value();
                snap.bmus
                    .push((file, decode_u32s(v.value(), "bmus", file)?));
            }
            let runs = txn.open_table(RUNS)?;
            for entry in runs.range((gen_id, 0, 0)..=(gen_id, u32::MAX, u32::MAX))? {
                let (k, v) = entry?;
                let (_, node, file) = k.value();
                let pairs = decode_u32s(v.value(), "runs", file)?;
                for p in pairs.chunks_exact(2) {
                    snap.runs.push((
                        node,
                        Run {
                            file,
                            start: p[0],
                            end: p[1],
                        },
                    ));
                }
            }
        }
        Ok(snap)
    }

    /// The stored posture vectors of a file (empty if none).
    pub fn vectors(&self, file: u32) -> Result<Vec<f32>> {
        self.handle.read(|db| {
            let txn = db.begin_read()?;
            let mut out = Vec::new();
            vectors::read_all(&txn.open_table(VECTORS)?, file, &mut out)?;
            Ok(out)
        })
    }

    /// Calls `f` with the stored posture vectors of each of `files` in order (empty for a
    /// file without any) until it returns false, all read in one transaction through one
    /// reused buffer: a retrain streams the archive this way instead of holding every frame
    /// in memory.
    pub fn visit_vectors(
        &self,
        files: &[u32],
        f: &mut dyn FnMut(u32, &[f32]) -> bool,
    ) -> Result<()> {
        // One read transaction; the handle's lock is not held while `f` runs.
        let txn = self.handle.read(|db| Ok(db.begin_read()?))?;
        let table = txn.open_table(VECTORS)?;
        let mut buf: Vec<f32> = Vec::new();
        for &file in files {
            buf.clear();
            vectors::read_all(&table, file, &mut buf)?;
            if !f(file, &buf) {
                break;
            }
        }
        Ok(())
    }

    /// Calls `f(i, frames)` with frames `start..=end` of each span `spans[i]` (sorted by
    /// take, `dim` floats a frame) that the store holds whole, decoding only those frames:
    /// a query's re-ranking reads its candidates' frames this way, in one transaction.
    pub fn visit_vector_spans(
        &self,
        spans: &[Span],
        dim: usize,
        f: &mut dyn FnMut(usize, &[f32]),
    ) -> Result<()> {
        let txn = self.handle.read(|db| Ok(db.begin_read()?))?;
        let table = txn.open_table(VECTORS)?;
        let mut buf: Vec<f32> = Vec::new();
        let mut reader = vectors::SpanReader::new(&table);
        for (i, s) in spans.iter().enumerate() {
            if reader.read(s.file, (s.start, s.end), dim, &mut buf)? {
                f(i, &buf);
            }
        }
        Ok(())
    }

    /// Applies `changes` in order, in one transaction: all of them or none survive a crash.
    /// (The initial scan commits takes in batches; one fsync per take would cost minutes
    /// on a large archive.)
    pub fn apply(&self, changes: &[Change]) -> Result<()> {
        let what = match changes {
            [Change::Removed(_)] => "take removed".to_string(),
            [_] => "take indexed".to_string(),
            _ => format!("{} takes indexed", changes.len()),
        };
        self.write_following(&what, |txn, followed| {
            for change in changes {
                match change {
                    Change::Record(record) => {
                        remove_file_data(txn, record.id, true)?;
                        write_record(txn, record)?;
                    }
                    Change::Indexed(take) => write_indexed(txn, take, followed)?,
                    Change::Removed(id) => remove_file_data(txn, *id, false)?,
                }
            }
            Ok(())
        })
    }

    /// Records a file as pending or failed (dropping any data it had), in one transaction.
    pub fn put_file_record(&self, record: &FileRecord) -> Result<()> {
        self.apply(&[Change::Record(record)])
    }

    /// Records an indexed take with its vectors, new samples and nodes, replacing whatever
    /// the file had before, in one transaction.
    pub fn put_indexed(&self, take: &IndexedTake) -> Result<()> {
        self.write_following("take indexed", |txn, followed| {
            write_indexed(txn, take, followed)
        })
    }

    /// Removes a file and everything derived from it, in one transaction.
    pub fn remove_file(&self, id: u32) -> Result<()> {
        self.apply(&[Change::Removed(id)])
    }

    /// Renames a file in place (same content: nothing is re-indexed).
    pub fn rename_file(&self, id: u32, old: &str, record: &FileRecord) -> Result<()> {
        debug_assert_eq!(record.id, id);
        self.write_following("take renamed", |txn, followed| {
            {
                let mut paths = txn.open_table(PATHS)?;
                paths.remove(old)?;
            }
            write_record(txn, record)?;
            tags::follow_rename(txn, old, &record.path, followed)
        })
    }

    /// Commits a new generation with all files' nodes and runs, makes it current and drops
    /// the previous generations' nodes and runs — all in one transaction.
    pub fn commit_generation(&self, new: &NewGeneration) -> Result<()> {
        let gen_id = new.record.id;
        self.handle.write(&format!("generation {gen_id}"), |txn| {
            Store::write_generation(txn, new)
        })
    }

    fn write_generation(txn: &WriteTransaction, new: &NewGeneration) -> Result<()> {
        let gen_id = new.record.id;
        {
            let mut gens = txn.open_table(GENERATIONS)?;
            gens.insert(gen_id, encode_generation(new.record).as_slice())?;
            // Old generations keep their record (history) but not their bulky index.
            let mut bmus = txn.open_table(BMUS)?;
            bmus.retain(|(g, _), _| g == gen_id)?;
            let mut runs = txn.open_table(RUNS)?;
            runs.retain(|(g, _, _), _| g == gen_id)?;
        }
        for (file, nodes) in new.bmus {
            write_bmus(txn, gen_id, *file, nodes)?;
        }
        if let Some((eps, samples)) = new.samples {
            let mut table = txn.open_table(SAMPLES)?;
            table.retain(|_, _| false)?;
            for (seq, (src, v)) in samples.iter().enumerate() {
                table.insert(seq as u64, encode_sample(src, v).as_slice())?;
            }
            let mut meta = txn.open_table(META)?;
            meta.insert("eps", (eps.to_bits() as u64).to_le_bytes().as_slice())?;
        }
        {
            let mut meta = txn.open_table(META)?;
            meta.insert("generation", gen_id.to_le_bytes().as_slice())?;
        }
        Ok(())
    }

    /// Row counts per table (for tests and status).
    pub fn counts(&self) -> Result<Vec<(&'static str, u64)>> {
        let txn = self.handle.read(|db| Ok(db.begin_read()?))?;
        Ok(vec![
            ("files", txn.open_table(FILES)?.len()?),
            ("paths", txn.open_table(PATHS)?.len()?),
            ("vector chunks", txn.open_table(VECTORS)?.len()?),
            ("samples", txn.open_table(SAMPLES)?.len()?),
            ("generations", txn.open_table(GENERATIONS)?.len()?),
            ("bmus", txn.open_table(BMUS)?.len()?),
            ("runs", txn.open_table(RUNS)?.len()?),
            ("facts", txn.open_table(FACTS)?.len()?),
            ("tags", txn.open_table(tags::TAGS)?.len()?),
        ])
    }
}

/// An indexed take replacing whatever its file had; its tags follow it.
fn write_indexed(
    txn: &WriteTransaction,
    take: &IndexedTake,
    followed: &mut Vec<TagChange>,
) -> Result<()> {
    let id = take.record.id;
    remove_file_data(txn, id, true)?;
    write_record(txn, take.record)?;
    {
        vectors::insert(txn, id, take.vectors)?;
        let mut samples = txn.open_table(SAMPLES)?;
        let first = samples.last()?.map_or(0, |(k, _)| k.value() + 1);
        for (seq, (src, v)) in (first..).zip(take.new_samples) {
            samples.insert(seq, encode_sample(src, v).as_slice())?;
        }
    }
    if let Some(track) = take.facts {
        txn.open_table(FACTS)?
            .insert(id, encode_track(track).as_slice())?;
    }
    if let Some((gen_id, nodes)) = take.bmus {
        write_bmus(txn, gen_id, id, nodes)?;
    }
    tags::follow_indexed(txn, take.record, take.vectors, followed)
}

fn write_record(txn: &WriteTransaction, record: &FileRecord) -> Result<()> {
    let mut files = txn.open_table(FILES)?;
    files.insert(record.id, encode_file(record).as_slice())?;
    let mut paths = txn.open_table(PATHS)?;
    paths.insert(record.path.as_str(), record.id)?;
    let mut meta = txn.open_table(META)?;
    let next = match meta.get("next_file_id")? {
        Some(v) => read_u64(v.value(), "next_file_id")?,
        None => 0,
    };
    if u64::from(record.id) >= next {
        meta.insert(
            "next_file_id",
            (u64::from(record.id) + 1).to_le_bytes().as_slice(),
        )?;
    }
    Ok(())
}

/// Deletes a file's vectors, facts, samples, nodes and runs (and, unless `keep_record`, its
/// record).
/// A file without a record has none of them (they are only ever written with it).
fn remove_file_data(txn: &WriteTransaction, id: u32, keep_record: bool) -> Result<()> {
    if txn.open_table(FILES)?.get(id)?.is_none() {
        return Ok(());
    }
    if !keep_record {
        let mut files = txn.open_table(FILES)?;
        let old = files.remove(id)?.map(|v| decode_file(id, v.value()));
        if let Some(old) = old {
            let mut paths = txn.open_table(PATHS)?;
            paths.remove(old?.path.as_str())?;
        }
    }
    vectors::remove(txn, id)?;
    txn.open_table(FACTS)?.remove(id)?;
    txn.open_table(SAMPLES)?
        .retain(|_, v| sample_file(v) != Some(id))?;
    // Only the current generation has nodes and runs (a commit drops the older ones).
    let current = match txn.open_table(META)?.get("generation")? {
        Some(v) => Some(read_u64(v.value(), "generation")?),
        None => None,
    };
    let Some(g) = current else { return Ok(()) };
    let mut bmus = txn.open_table(BMUS)?;
    let nodes = match bmus.remove((g, id))? {
        Some(v) => decode_u32s(v.value(), "bmus", id)?,
        None => return Ok(()),
    };
    let mut touched = nodes;
    touched.sort_unstable();
    touched.dedup();
    let mut runs = txn.open_table(RUNS)?;
    for node in touched {
        runs.remove((g, node, id))?;
    }
    Ok(())
}

fn write_bmus(txn: &WriteTransaction, gen_id: u64, file: u32, nodes: &[u32]) -> Result<()> {
    txn.open_table(BMUS)?
        .insert((gen_id, file), encode_u32s(nodes).as_slice())?;
    let mut per_node: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for (node, run) in motionmap_engine::index::runs(file, nodes) {
        let v = per_node.entry(node).or_default();
        v.push(run.start);
        v.push(run.end);
    }
    let mut runs = txn.open_table(RUNS)?;
    for (node, pairs) in per_node {
        runs.insert((gen_id, node, file), encode_u32s(&pairs).as_slice())?;
    }
    Ok(())
}
