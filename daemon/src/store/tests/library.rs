//! The tags in the store, step by step: following their takes, imports, a schema upgrade
//! carrying them, backups and restores.

use crate::store::tags::Tag;
use crate::store::{Change, FileRecord, FileState, IndexedTake, NewTag, Store, StoreError};
use motionmap_engine::pose;
use std::path::{Path, PathBuf};

pub(super) fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mm-store-lib-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `frames` frames whose floats are `seed` + the frame number.
pub(super) fn frames(seed: f32, frames: usize) -> Vec<f32> {
    (0..frames)
        .flat_map(|f| std::iter::repeat_n(seed + f as f32, pose::DIM))
        .collect()
}

pub(super) fn record(id: u32, path: &str, hash: u64, frames: u32) -> FileRecord {
    FileRecord {
        id,
        path: path.into(),
        size: 10,
        mtime_ns: 0,
        hash,
        state: FileState::Indexed,
        frames,
        frame_time: 1.0 / 30.0,
        error: None,
        skeleton: None,
    }
}

pub(super) fn index(store: &Store, r: &FileRecord, vectors: &[f32]) {
    store
        .put_indexed(&IndexedTake {
            record: r,
            vectors,
            new_samples: &[],
            bmus: None,
            facts: None,
        })
        .unwrap();
}

fn tag(store: &Store, path: &str, range: Option<(u32, u32)>, name: &str) -> Option<Tag> {
    store
        .add_tag(NewTag {
            path: path.into(),
            range,
            names: vec![name.to_string()],
            note: "n".into(),
            author: "alice".into(),
            created_ms: 1,
        })
        .unwrap()
}

fn tags(store: &Store) -> Vec<Tag> {
    store.tags().iter().cloned().collect()
}

#[test]
fn tags_follow_renames_new_content_and_deletes() {
    let store = Store::in_memory().unwrap();
    let a = record(1, "a.bvh", 7, 10);
    index(&store, &a, &frames(0.0, 10));
    let whole = tag(&store, "a.bvh", None, "approved").unwrap();
    let early = tag(&store, "a.bvh", Some((0, 3)), "jump").unwrap();
    let late = tag(&store, "a.bvh", Some((6, 9)), "land").unwrap();
    assert!(
        tag(&store, "a.bvh", Some((8, 10)), "x").is_none(),
        "past the end"
    );
    assert!(tag(&store, "nowhere.bvh", None, "x").is_none());
    assert_eq!((whole.id, early.id, late.id), (1, 2, 3));

    // Renamed: every tag moves.
    let b = record(1, "sub/b.bvh", 7, 10);
    store.rename_file(1, "a.bvh", &b).unwrap();
    assert!(tags(&store).iter().all(|t| t.path == "sub/b.bvh"));

    // New content: the late frames changed, the early ones did not.
    let mut v = frames(0.0, 10);
    v[7 * pose::DIM] = 99.0;
    index(&store, &record(1, "sub/b.bvh", 8, 10), &v);
    let now = tags(&store);
    assert_eq!(
        now.iter().map(|t| t.stale).collect::<Vec<_>>(),
        [false, false, true]
    );
    assert!(now.iter().all(|t| t.hash == 8));
    // Shorter: the early range still holds, the late one is past the end.
    index(&store, &record(1, "sub/b.bvh", 9, 5), &frames(0.0, 5));
    let now = tags(&store);
    assert_eq!(
        now.iter().map(|t| t.stale).collect::<Vec<_>>(),
        [false, false, true]
    );

    // Deleted: orphans at their path; a take of another content elsewhere leaves them.
    store.apply(&[Change::Removed(1)]).unwrap();
    assert_eq!(tags(&store).len(), 3);
    index(&store, &record(2, "c.bvh", 1234, 5), &frames(0.0, 5));
    assert!(tags(&store).iter().all(|t| t.path == "sub/b.bvh"));
    // The same content back under a new name: the tags come with it.
    index(&store, &record(3, "back.bvh", 9, 5), &frames(0.0, 5));
    assert!(
        tags(&store)
            .iter()
            .all(|t| t.path == "back.bvh" && t.hash == 9)
    );
    assert_eq!(store.remove_tag(early.id).unwrap().unwrap().id, early.id);
    assert!(store.remove_tag(early.id).unwrap().is_none());
    assert_eq!(tags(&store).len(), 2);
}

#[test]
fn importing_twice_adds_nothing_and_finds_the_content() {
    let store = Store::in_memory().unwrap();
    index(&store, &record(1, "a.bvh", 7, 10), &frames(0.0, 10));
    let t = tag(&store, "a.bvh", Some((2, 4)), "jump").unwrap();
    let exported = tags(&store);
    let other = Store::in_memory().unwrap();
    // Here the content is at another path.
    index(&other, &record(5, "moved/a.bvh", 7, 10), &frames(0.0, 10));
    let (added, skipped) = other.import_tags(&exported).unwrap();
    assert_eq!((added.len(), skipped), (1, 0));
    assert_eq!(added[0].path, "moved/a.bvh");
    assert!(!added[0].stale);
    let (added, skipped) = other.import_tags(&exported).unwrap();
    assert_eq!((added.len(), skipped), (0, 1));
    // Into the store it came from: already there.
    assert_eq!(store.import_tags(&exported).unwrap().1, 1);
    assert_eq!(tags(&store), vec![t]);
}

/// A database of today's schema holding tags, opened by a build of the next schema: the
/// old file is kept, and the new database holds its tags (with the next id after theirs).
#[test]
fn a_schema_upgrade_carries_the_tags() {
    let d = dir("upgrade");
    let path = d.join("motionmap.redb");
    let store = Store::open(&path).unwrap();
    index(&store, &record(1, "a.bvh", 7, 10), &frames(0.0, 10));
    tag(&store, "a.bvh", None, "approved").unwrap();
    tag(&store, "a.bvh", Some((1, 2)), "jump").unwrap();
    let before = tags(&store);
    drop(store);
    let next = super::SCHEMA_VERSION + 1;
    let (store, backup) = Store::open_or_rebuild_as(&path, next).unwrap();
    let backup = backup.expect("kept");
    assert_eq!(
        backup,
        d.join(format!(
            "motionmap.redb.schema-{}.bak",
            super::SCHEMA_VERSION
        ))
    );
    assert!(
        store.load().unwrap().files.is_empty(),
        "the index is rebuilt"
    );
    assert_eq!(tags(&store), before, "the tags are carried");
    assert!(!d.join("motionmap.redb.migrating").exists());
    // Orphans until the take is indexed again, then on it.
    index(&store, &record(1, "a.bvh", 7, 10), &frames(0.0, 10));
    let third = tag(&store, "a.bvh", None, "more").unwrap();
    assert_eq!(third.id, 3, "ids go on");
    drop(store);
    // The kept file is the old database as it was.
    let old = Store::open(&backup).unwrap();
    assert_eq!(tags(&old), before);
    drop(old);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_backup_while_writing_restores_to_what_it_copied() {
    let d = dir("backup");
    let path = d.join("live.redb");
    let store = Store::open(&path).unwrap();
    index(&store, &record(1, "a.bvh", 7, 10), &frames(0.0, 10));
    tag(&store, "a.bvh", None, "approved").unwrap();
    let copied = tags(&store);
    let file = d.join("backup.redb");
    let bytes = store.backup(&file).unwrap();
    assert!(bytes > 0 && !d.join("backup.redb.partial").exists());
    tag(&store, "a.bvh", None, "later").unwrap();
    drop(store);
    // A restore over the live db keeps the live one aside.
    let aside = crate::store::restore(&file, &path)
        .unwrap()
        .expect("kept aside");
    assert_eq!(aside, d.join("live.redb.before-restore.bak"));
    let restored = Store::open(&path).unwrap();
    assert_eq!(tags(&restored), copied);
    assert_eq!(restored.load().unwrap().files.len(), 1);
    drop(restored);
    assert_eq!(tags(&Store::open(&aside).unwrap()).len(), 2);
    // Not a motionmap db: refused, nothing moved.
    std::fs::write(d.join("junk"), b"not a database").unwrap();
    assert!(crate::store::restore(&d.join("junk"), &path).is_err());
    assert!(!d.join("live.redb.before-restore.1.bak").exists());
    assert!(Path::new(&path).exists());
    let held = Store::open(&path).unwrap();
    assert!(matches!(
        crate::store::restore(&file, &path),
        Err(StoreError::InUse { .. })
    ));
    drop(held);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn tags_written_at_once_are_each_answered_and_kept_once() {
    let d = dir("at-once");
    let path = d.join("db.redb");
    let (threads, each) = (12usize, 15usize);
    let long = frames(0.5, 200);
    {
        let store = Store::open(&path).unwrap();
        index(&store, &record(1, "long.bvh", 9, 200), &long);
        std::thread::scope(|s| {
            for t in 0..threads {
                let (store, long) = (&store, &long);
                s.spawn(move || {
                    for i in 0..each {
                        let name = format!("t{t}-{i}");
                        match i % 3 {
                            // A range across the first chunk's end (71 frames).
                            0 => {
                                let got = tag(store, "long.bvh", Some((65, 80)), &name).unwrap();
                                assert_eq!(got.names, std::slice::from_ref(&name));
                                assert_eq!(
                                    Some(got.fingerprint),
                                    crate::store::tags::fingerprint(long, 65, 80)
                                );
                            }
                            1 => assert!(tag(store, "gone.bvh", None, &name).is_none()),
                            _ => {
                                let got = tag(store, "long.bvh", None, &name).unwrap();
                                let removed = store.remove_tag(got.id).unwrap().unwrap();
                                assert_eq!(removed.id, got.id);
                                assert!(store.remove_tag(got.id).unwrap().is_none());
                            }
                        }
                    }
                });
            }
        });
        let kept = tags(&store);
        assert_eq!(
            kept.len(),
            threads * each / 3,
            "one range tag per thread and third"
        );
        let ids: std::collections::BTreeSet<u64> = kept.iter().map(|t| t.id).collect();
        assert_eq!(ids.len(), kept.len(), "ids are distinct");
    }
    // What was answered is what the file holds.
    let again = Store::open(&path).unwrap();
    let mut names: Vec<String> = tags(&again).into_iter().flat_map(|t| t.names).collect();
    names.sort();
    let mut want: Vec<String> = (0..threads)
        .flat_map(|t| {
            (0..each)
                .filter(|i| i % 3 == 0)
                .map(move |i| format!("t{t}-{i}"))
        })
        .collect();
    want.sort();
    assert_eq!(names, want);
    let _ = std::fs::remove_dir_all(&d);
}
