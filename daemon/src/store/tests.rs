//! The store's tests: the schema check on open, decoding bad bytes, and the store against a
//! plain model over random operations, in memory and on a disk that fails or loses power.

use super::*;
use disk::{Disk, Fault};
use model::{Model, View};
use proptest::prelude::*;

mod disk;
mod library;
mod model;
mod vectors;

/// Overwrites the schema number of the database at `path`.
fn write_schema(path: &Path, version: u64) {
    let db = Database::create(path).unwrap();
    let txn = db.begin_write().unwrap();
    txn.open_table(META)
        .unwrap()
        .insert("schema", version.to_le_bytes().as_slice())
        .unwrap();
    txn.commit().unwrap();
}

#[test]
fn schema_version_is_checked_on_open() {
    let dir = std::env::temp_dir().join(format!("mm-store-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("v.redb");
    let _ = std::fs::remove_file(&path);
    drop(Store::open(&path).unwrap());
    write_schema(&path, 99);
    let Err(e) = Store::open(&path) else {
        panic!("opened a future schema")
    };
    assert!(e.to_string().contains("schema version 99"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_older_schema_is_kept_aside_and_a_newer_one_refused() {
    let dir = std::env::temp_dir().join(format!("mm-store-old-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // A real version-1 database, written by motionmapd before the travel velocity.
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/schema-v1/motionmap.redb");
    let old = std::fs::read(&fixture).unwrap();
    let path = dir.join("motionmap.redb");
    std::fs::write(&path, &old).unwrap();
    let Err(e) = Store::open(&path) else {
        panic!("opened schema 1 as 2")
    };
    assert!(e.to_string().contains("schema version 1,"), "{e}");
    let (store, backup) = Store::open_or_rebuild(&path).unwrap();
    let backup = backup.expect("a backup");
    assert_eq!(backup, dir.join("motionmap.redb.schema-1.bak"));
    let v1_files = |p: &Path| {
        // Still a readable version-1 index with its two takes.
        let db = Database::open(p).unwrap();
        let txn = db.begin_read().unwrap();
        let meta = txn.open_table(META).unwrap();
        let v = meta
            .get("schema")
            .unwrap()
            .map(|v| read_u64(v.value(), "schema"));
        assert_eq!(v.map(|v| v.unwrap()), Some(1));
        txn.open_table(FILES).unwrap().len().unwrap()
    };
    assert_eq!(v1_files(&backup), 2, "the old index is kept");
    let snap = store.load().unwrap();
    assert!(snap.files.is_empty() && snap.generation.is_none());
    drop(store);
    // Once more: the second backup does not overwrite the first.
    std::fs::write(&path, &old).unwrap();
    let (_, again) = Store::open_or_rebuild(&path).unwrap();
    assert_eq!(again.unwrap(), dir.join("motionmap.redb.schema-1.1.bak"));
    assert_eq!(v1_files(&backup), 2);
    // A future schema stays where it is.
    write_schema(&path, 99);
    assert!(Store::open_or_rebuild(&path).is_err());
    assert!(path.exists() && !dir.join("motionmap.redb.schema-99.bak").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A generation value whose grid sizes are anything, with a few model floats and any tail.
fn generation_bytes() -> impl Strategy<Value = Vec<u8>> {
    (
        any::<[u32; 3]>(),
        prop::collection::vec(any::<u32>(), 0..4),
        prop::collection::vec(any::<u8>(), 0..64),
    )
        .prop_map(|(grid, nodes, tail)| {
            let mut v: Vec<u8> = grid.iter().flat_map(|x| x.to_le_bytes()).collect();
            v.extend((nodes.len() as u32).to_le_bytes());
            v.extend(nodes.iter().flat_map(|x| x.to_le_bytes()));
            v.extend(tail);
            v
        })
}

/// A store over `disk`, reopened on it after a failure like the file store.
fn on_disk(disk: &Disk) -> Result<Store> {
    let disk = disk.clone();
    let open = Box::new(move || Ok(Database::builder().create_with_backend(disk.clone())?));
    Store::init(Handle::new(open, None)?, "<disk>")
}

/// The fault run: `ops` on a store on a disk that fails as `fault` says, counting from the
/// first step. A step that failed may have been kept or not, but wholly: the store then
/// equals the model before it or after it, and the run goes on from that one. Once the power
/// is gone, the store is reopened from the bytes the loss left (by `seed`): it must hold
/// every step acknowledged before, and the run goes on there. Returns the disk operations
/// the steps made, and the syncs among them.
fn run_with_faults(
    ops: &[model::Op],
    fault: Option<Fault>,
    seed: u64,
) -> std::result::Result<(u64, u64), TestCaseError> {
    let fail = |e: StoreError| TestCaseError::fail(e.to_string());
    let mut disk = Disk::default();
    let mut store = on_disk(&disk).map_err(fail)?;
    let start = disk.ops();
    if let Some(fault) = fault {
        disk.arm(fault);
    }
    let mut m = Model::default();
    for op in ops {
        let Some(step) = m.plan(op) else { continue };
        let before = m.clone();
        m.apply(&step);
        let result = step.run(&store);
        if disk.dead() {
            drop(store);
            disk = Disk::with(disk.after_power_loss(seed));
            store = on_disk(&disk).map_err(fail)?;
        }
        let view = View::of(&store).map_err(fail)?;
        if result.is_err() && view == before.view() {
            m = before;
        } else {
            prop_assert_eq!(view, m.view(), "after {:?} ({:?})", step, result);
        }
    }
    // After a power loss the disk is a new one, counting from zero: only a run without
    // faults (whose counts place the fault) needs them exact.
    let end = disk.ops();
    Ok((end.0.saturating_sub(start.0), end.1.saturating_sub(start.1)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The store holds what the model says after every operation.
    #[test]
    fn store_agrees_with_a_model(ops in prop::collection::vec(model::op(), 1..40)) {
        let store = Store::in_memory().unwrap();
        let mut m = Model::default();
        for op in &ops {
            let Some(step) = m.plan(op) else { continue };
            step.run(&store).unwrap();
            m.apply(&step);
            prop_assert_eq!(View::of(&store).unwrap(), m.view(), "after {:?}", step);
        }
    }

    /// A failed write, or a power loss at any write, loses nothing acknowledged and leaves
    /// nothing half-written.
    #[test]
    fn faults_lose_nothing_acknowledged(
        ops in prop::collection::vec(model::op(), 1..24),
        at in any::<u64>(),
        syncs_only in any::<bool>(),
        power_loss in any::<bool>(),
        seed in any::<u64>(),
    ) {
        // A run without faults counts the disk's operations, to place the fault among them.
        let (ops_made, syncs) = run_with_faults(&ops, None, seed)?;
        let of = if syncs_only { syncs } else { ops_made };
        let fault = Fault { at: 1 + at % of.max(1), syncs_only, power_loss };
        run_with_faults(&ops, Some(fault), seed)?;
    }

    /// Decoding any bytes gives a value or a corrupt-entry error, never a panic.
    #[test]
    fn decoding_bad_bytes_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..64),
        generation in generation_bytes(),
    ) {
        let _ = codec::decode_file(1, &bytes);
        let _ = codec::decode_sample(1, &bytes);
        let _ = codec::decode_generation(1, &bytes);
        let _ = codec::decode_generation(1, &generation);
        let _ = codec::decode_u32s(&bytes, "bmus", 1);
        let _ = codec::read_u64(&bytes, "schema");
        let _ = codec::decode_track(1, &bytes);
        // A track's header claiming more frames than its value holds.
        let mut track = vec![1u8, 0, 0, 0, 0];
        track.extend_from_slice(&u32::MAX.to_le_bytes());
        track.extend_from_slice(&bytes);
        prop_assert!(codec::decode_track(1, &track).is_err());
    }
}
