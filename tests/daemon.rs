//! End-to-end: a real `motionmapd` on a temporary archive and ephemeral ports, driven through
//! the client library and the real `motionmap` CLI.

use motionmap_client::Client;
use motionmap_engine::bvh;
use motionmap_engine::synth::{Action, Rig};
use motionmap_proto as pb;
use motionmap_testkit::{Daemon, shared_takes, synth_spec, temp_dir, workspace_bin, write_take};
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

async fn connect(daemon: &Daemon) -> Client {
    Client::connect(&daemon.url).await.expect("connect")
}

/// Runs the CLI and returns its parsed `--json` output.
fn cli_json(daemon: &Daemon, args: &[&str]) -> Value {
    let out = std::process::Command::new(workspace_bin("motionmap"))
        .args(["--server", &daemon.url, "--json"])
        .args(args)
        .output()
        .expect("run motionmap");
    assert!(
        out.status.success(),
        "motionmap {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "motionmap {args:?}: not JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// Runs the CLI expecting failure; returns stderr.
fn cli_fails(daemon: &Daemon, args: &[&str]) -> String {
    let out = std::process::Command::new(workspace_bin("motionmap"))
        .args(["--server", &daemon.url])
        .args(args)
        .output()
        .expect("run motionmap");
    assert!(!out.status.success(), "motionmap {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn copy_shared_takes(to: &Path) -> usize {
    let files = shared_takes().expect("shared takes");
    for f in &files {
        std::fs::copy(f, to.join(f.file_name().unwrap())).unwrap();
    }
    files.len()
}

fn synth_take(path: &Path, clips: &[(Action, usize)], rig: Rig, seed: u64) {
    write_take(path, &synth_spec(rig, clips, seed));
}

fn search_req(keys: &[u32]) -> pb::SearchRequest {
    pb::SearchRequest {
        keys: keys.to_vec(),
        ..Default::default()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shared_takes_are_indexed_searched_and_cut() {
    if shared_takes().is_none() {
        return;
    }
    let dir = temp_dir("e2e-shared");
    let archive = dir.join("archive");
    std::fs::create_dir_all(&archive).unwrap();
    let daemon = Daemon::start(&archive, &dir.join("index.redb"), &["--epochs", "300"]);
    let client = connect(&daemon).await;
    // Dropped in while the daemon runs.
    let n = copy_shared_takes(&archive) as u64;
    let status = daemon
        .wait_status(&client, 180, "indexing and the first map", |s| {
            s.files_indexed == n && s.generation >= 1
        })
        .await;
    assert_eq!(status.frames, 31_914);
    assert!(status.samples > 50, "{status:?}");
    let grid = status.grid.unwrap();
    assert!(grid.nx >= 2 && grid.ny >= 2);

    // status --json carries the documented fields.
    let s = cli_json(&daemon, &["status"]);
    for field in [
        "files_indexed",
        "files_pending",
        "files_failed",
        "frames",
        "samples",
        "generation",
        "grid",
        "staleness",
    ] {
        assert!(s.get(field).is_some(), "status --json lacks {field}: {s}");
    }
    assert_eq!(s["files_indexed"], n);

    // Query by example: the nodes at 30 % and 70 % of a take, then search for them.
    let take = "dataset-1_walk_normal_001.bvh";
    let frames = client
        .list_files(take, 0, 1000)
        .await
        .unwrap()
        .files
        .first()
        .expect("the walk take is listed")
        .frames as u32;
    let (f30, f70) = (frames * 3 / 10, frames * 7 / 10);
    let a = client.locate(take, f30).await.unwrap();
    let b = client.locate(take, f70).await.unwrap();
    let cli_loc = cli_json(
        &daemon,
        &["locate", "--file", take, "--frame", &f30.to_string()],
    );
    assert_eq!(cli_loc["node"], a.node);
    assert_eq!(cli_loc["x"], a.node % grid.nx);
    assert_eq!(cli_loc["y"], a.node / grid.nx);

    let found = client.search(search_req(&[a.node, b.node])).await.unwrap();
    // The take itself holds a segment from a frame on node a to a later frame on node b
    // (which one survives the shortest-segment rule depends on the map).
    let own = found
        .segments
        .iter()
        .find(|s| s.file == take)
        .unwrap_or_else(|| panic!("the take's own segment is missing: {found:?}"));
    assert_eq!(client.locate(take, own.start).await.unwrap().node, a.node);
    assert_eq!(client.locate(take, own.end).await.unwrap().node, b.node);
    assert!(found.files >= 1 && found.files as usize <= found.segments.len());
    let keys = format!("{},{}", a.node, b.node);
    let cli = cli_json(&daemon, &["search", "--keys", &keys]);
    assert_eq!(cli["generation"], found.generation);
    assert_eq!(cli["files"], found.files);
    let cli_segments: Vec<(String, u64, u64)> = cli["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["file"].as_str().unwrap().to_string(),
                s["start"].as_u64().unwrap(),
                s["end"].as_u64().unwrap(),
            )
        })
        .collect();
    let lib_segments: Vec<(String, u64, u64)> = found
        .segments
        .iter()
        .map(|s| (s.file.clone(), s.start as u64, s.end as u64))
        .collect();
    assert_eq!(cli_segments, lib_segments);

    // Cut the segment through both paths; it parses with the right frame count and the
    // frame data of the original take.
    let bytes = client
        .export_segment(take, own.start, own.end)
        .await
        .unwrap();
    let cut = bvh::parse(&bytes).unwrap();
    assert_eq!(cut.frames as u32, own.end - own.start + 1);
    let original = bvh::parse_file(&archive.join(take)).unwrap();
    assert_eq!(cut.frame(0), original.frame(own.start as usize));
    let out = dir.join("cut.bvh");
    let j = cli_json(
        &daemon,
        &[
            "export",
            "--file",
            take,
            "--start",
            &own.start.to_string(),
            "--end",
            &own.end.to_string(),
            "-o",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(j["bytes"].as_u64().unwrap() as usize, bytes.len());
    assert_eq!(std::fs::read(&out).unwrap(), bytes);

    // Pictures through the CLI: PNGs of the documented sizes.
    let png_size = |path: &Path| {
        let b = std::fs::read(path).unwrap();
        assert_eq!(
            &b[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is not a PNG",
            path.display()
        );
        let be = |at: usize| u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]);
        (be(16), be(20))
    };
    let map_png = dir.join("map.png");
    cli_json(&daemon, &["map", "-o", map_png.to_str().unwrap()]);
    let (w, h) = png_size(&map_png);
    assert!(w >= grid.nx * 48 && h >= grid.ny * 48, "{w}x{h}");
    let icon_png = dir.join("icon.png");
    let node = a.node.to_string();
    cli_json(
        &daemon,
        &[
            "icon",
            "--node",
            &node,
            "--view",
            "side",
            "--size",
            "96",
            "-o",
            icon_png.to_str().unwrap(),
        ],
    );
    assert_eq!(png_size(&icon_png), (96, 96));
    let traj_png = dir.join("trajectory.png");
    cli_json(
        &daemon,
        &[
            "trajectory",
            "--file",
            take,
            "-o",
            traj_png.to_str().unwrap(),
        ],
    );
    assert_eq!(png_size(&traj_png), (w, h));

    // Bad requests get clear errors.
    let e = client
        .search(search_req(&[grid.nx * grid.ny + 5]))
        .await
        .unwrap_err();
    assert!(e.to_string().contains("unknown node"), "{e}");
    let e = client.locate("no-such.bvh", 0).await.unwrap_err();
    assert!(e.to_string().starts_with("not found"), "{e}");
    let e = client.locate(take, frames + 10).await.unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    let err = cli_fails(&daemon, &["search", "--keys", "1", "--threshold", "-1"]);
    assert_eq!(err.lines().count(), 1, "{err}");

    // Retrain through the CLI; old keys then fail with the current generation named.
    let r = cli_json(
        &daemon,
        &["retrain", "--wait", "--epochs", "100", "--grid", "12x10"],
    );
    assert_eq!(r["generation"], found.generation + 1, "{r}");
    for field in [
        "samples",
        "grid",
        "quantization_error",
        "topographic_error",
        "seconds",
    ] {
        assert!(r.get(field).is_some(), "retrain --json lacks {field}: {r}");
    }
    let mut stale = search_req(&[a.node]);
    stale.generation = found.generation;
    let e = client.search(stale).await.unwrap_err();
    assert!(
        e.to_string()
            .contains(&format!("generation {}", found.generation + 1)),
        "{e}"
    );
    let s = client.status().await.unwrap();
    assert_eq!(s.grid.unwrap(), pb::Grid { nx: 12, ny: 10 });

    // A clean shutdown on SIGTERM.
    assert!(daemon.terminate().success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn takes_added_changed_renamed_deleted_and_broken_while_running() {
    let dir = temp_dir("e2e-churn");
    let archive = dir.join("archive");
    std::fs::create_dir_all(archive.join("cmu")).unwrap();
    let base = [
        (Action::Walk, 240),
        (Action::Sit, 200),
        (Action::Wave, 160),
        (Action::Kick, 150),
    ];
    for (i, rig) in [Rig::Cmu, Rig::Bandai, Rig::Mixamo].into_iter().enumerate() {
        let mut clips = base.to_vec();
        clips.rotate_left(i);
        synth_take(
            &archive.join(format!("base_{i}.bvh")),
            &clips,
            rig,
            i as u64,
        );
    }
    let daemon = Daemon::start(&archive, &dir.join("index.redb"), &["--epochs", "200"]);
    let client = connect(&daemon).await;
    daemon
        .wait_status(&client, 120, "the first map", |s| {
            s.files_indexed == 3 && s.generation == 1
        })
        .await;

    // Added: searchable on the current map without a retrain.
    let landed = archive.join("cmu/new.bvh");
    let t0 = Instant::now();
    synth_take(
        &landed,
        &[(Action::Reach, 120), (Action::Lie, 180)],
        Rig::Cmu,
        9,
    );
    daemon
        .wait_status(&client, 30, "the new take", |s| s.files_indexed == 4)
        .await;
    eprintln!("new take searchable after {:?}", t0.elapsed());
    let end = client.locate("cmu/new.bvh", 299).await.unwrap();
    let start = client.locate("cmu/new.bvh", 0).await.unwrap();
    assert_eq!(start.generation, 1);
    let found = client
        .search(search_req(&[start.node, end.node]))
        .await
        .unwrap();
    assert!(
        found
            .segments
            .iter()
            .any(|s| s.file == "cmu/new.bvh" && s.start == 0 && s.end == 299),
        "{found:?}"
    );
    let status = client.status().await.unwrap();
    assert!(
        status.staleness > 0,
        "new samples make the map stale: {status:?}"
    );

    // Changed: re-indexed with its new length.
    synth_take(
        &landed,
        &[(Action::Reach, 120), (Action::Lie, 280)],
        Rig::Cmu,
        9,
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let f = client.list_files("cmu/new.bvh", 0, 10).await.unwrap();
        if f.files.first().is_some_and(|f| f.frames == 400) {
            break;
        }
        assert!(Instant::now() < deadline, "not re-indexed: {f:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    client.locate("cmu/new.bvh", 399).await.unwrap();

    // Broken: reported with file and line; the rest keep serving.
    std::fs::write(
        archive.join("broken.bvh"),
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 zero 0\n",
    )
    .unwrap();
    daemon
        .wait_status(&client, 30, "the broken take", |s| s.files_failed == 1)
        .await;
    let files = cli_json(&daemon, &["files"]);
    let broken = files
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["path"] == "broken.bvh")
        .expect("broken take listed");
    assert_eq!(broken["state"], "failed");
    let error = broken["error"].as_str().unwrap();
    assert!(
        error.starts_with("broken.bvh:4:") && error.contains("`zero`"),
        "{error}"
    );
    client.search(search_req(&[start.node])).await.unwrap();

    // Renamed: same content under a new name is moved, not re-indexed.
    std::fs::rename(archive.join("base_0.bvh"), archive.join("cmu/renamed.bvh")).unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let all = client.list_all_files("").await.unwrap();
        let paths: Vec<&str> = all.iter().map(|f| f.path.as_str()).collect();
        if paths.contains(&"cmu/renamed.bvh") && !paths.contains(&"base_0.bvh") {
            break;
        }
        assert!(Instant::now() < deadline, "rename not seen: {paths:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(daemon.log_text().matches("indexed").count() >= 1);
    client.locate("cmu/renamed.bvh", 10).await.unwrap();

    // Symlinks out of the archive are not followed (neither a linked take nor a linked
    // folder); a take written after them shows that the watcher has looked.
    let outside = dir.join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    synth_take(&outside.join("o.bvh"), &[(Action::Walk, 100)], Rig::Cmu, 3);
    std::os::unix::fs::symlink(outside.join("o.bvh"), archive.join("link.bvh")).unwrap();
    std::os::unix::fs::symlink(&outside, archive.join("linked-dir")).unwrap();
    synth_take(
        &archive.join("after.bvh"),
        &[(Action::Sit, 100)],
        Rig::Mixamo,
        4,
    );
    daemon
        .wait_status(&client, 30, "the take after the links", |s| {
            s.files_indexed == 5
        })
        .await;
    let paths: Vec<String> = client
        .list_all_files("")
        .await
        .unwrap()
        .into_iter()
        .map(|f| f.path)
        .collect();
    assert!(
        !paths.iter().any(|p| p.contains("link")),
        "followed a symlink: {paths:?}"
    );
    std::fs::remove_file(archive.join("after.bvh")).unwrap();
    daemon
        .wait_status(&client, 30, "the removal", |s| s.files_indexed == 4)
        .await;

    // Deleted: gone from files and from every search.
    std::fs::remove_file(&landed).unwrap();
    daemon
        .wait_status(&client, 30, "the deletion", |s| s.files_indexed == 3)
        .await;
    let found = client
        .search(search_req(&[start.node, end.node]))
        .await
        .unwrap();
    assert!(
        found.segments.iter().all(|s| s.file != "cmu/new.bvh"),
        "{found:?}"
    );
    let e = client.locate("cmu/new.bvh", 0).await.unwrap_err();
    assert!(e.to_string().starts_with("not found"), "{e}");

    // The index survives a restart unchanged.
    let before = client.list_all_files("").await.unwrap();
    assert!(daemon.terminate().success());
    let daemon = Daemon::start(&archive, &dir.join("index.redb"), &["--epochs", "200"]);
    let client = connect(&daemon).await;
    let s = client.status().await.unwrap();
    assert_eq!((s.generation, s.files_indexed, s.files_failed), (1, 3, 1));
    assert_eq!(client.list_all_files("").await.unwrap(), before);
    drop(daemon);
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill9_during_indexing_and_retrain_loses_and_doubles_nothing() {
    if shared_takes().is_none() {
        return;
    }
    let dir = temp_dir("e2e-kill");
    let archive = dir.join("archive");
    std::fs::create_dir_all(&archive).unwrap();
    let n = copy_shared_takes(&archive) as u64;
    let db = dir.join("index.redb");
    let flags = ["--epochs", "200"];

    // Killed in the middle of the first scan: as soon as its first batch is committed (the
    // scan of 174 takes commits a batch of 64 at a time and takes well under a second, so
    // the status is polled without a pause).
    let daemon = Daemon::start(&archive, &db, &flags);
    let client = connect(&daemon).await;
    let started = Instant::now();
    let partial = loop {
        let s = client.status().await.unwrap();
        if s.files_indexed >= 1 {
            break s;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no take indexed: {s:?}"
        );
        tokio::time::sleep(Duration::from_millis(1)).await;
    };
    daemon.kill9();
    assert!(
        partial.files_indexed < n,
        "indexing finished before the kill: {partial:?}"
    );

    let daemon = Daemon::start(&archive, &db, &flags);
    let client = connect(&daemon).await;
    let s = daemon
        .wait_status(&client, 180, "recovery", |s| {
            s.files_indexed == n && s.generation >= 1 && !s.training
        })
        .await;
    assert_eq!(s.frames, 31_914);
    let files = client.list_all_files("").await.unwrap();
    assert_eq!(files.len() as u64, n, "no take lost or doubled");
    assert!(
        files
            .iter()
            .all(|f| f.state == pb::FileState::Indexed as i32)
    );

    // The same archive indexed from scratch gives the same samples and searches.
    let clean = Daemon::start(&archive, &dir.join("clean.redb"), &flags);
    let clean_client = connect(&clean).await;
    let c = clean
        .wait_status(&clean_client, 180, "the clean rebuild", |s| {
            s.files_indexed == n && s.generation >= 1 && !s.training
        })
        .await;
    assert_eq!((c.samples, c.frames, c.grid), (s.samples, s.frames, s.grid));
    for frame in [5, 40, 90] {
        let take = "dataset-1_kick_normal_001.bvh";
        let a = client.locate(take, frame).await.unwrap();
        let b = clean_client.locate(take, frame).await.unwrap();
        assert_eq!(a.node, b.node, "same map from the same samples and seed");
        let x = client.search(search_req(&[a.node])).await.unwrap();
        let y = clean_client.search(search_req(&[b.node])).await.unwrap();
        assert_eq!(x.segments, y.segments);
    }
    drop(clean);

    // Killed in the middle of a retrain: the old generation still serves after restart.
    let mut progress = client
        .retrain(pb::RetrainRequest {
            epochs: 20_000,
            ..Default::default()
        })
        .await
        .unwrap();
    let first = progress.message().await.unwrap();
    assert!(first.is_some());
    daemon
        .wait_status(&client, 30, "the retrain to run", |s| s.training)
        .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    daemon.kill9();
    let daemon = Daemon::start(&archive, &db, &flags);
    let client = connect(&daemon).await;
    let after = client.status().await.unwrap();
    assert_eq!(
        after.generation, s.generation,
        "the interrupted generation never landed"
    );
    assert_eq!(after.files_indexed, n);
    assert_eq!(after.samples, s.samples);
    let a = client
        .locate("dataset-1_kick_normal_001.bvh", 40)
        .await
        .unwrap();
    assert!(
        !client
            .search(search_req(&[a.node]))
            .await
            .unwrap()
            .segments
            .is_empty()
    );
    drop(daemon);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A daemon started on the two takes of `tests/fixtures/schema-v1` with the database of
/// `tests/fixtures/FIXTURE` (an older schema); its folder, the daemon and a client.
async fn on_old_db(fixture: &str) -> (std::path::PathBuf, Daemon, Client) {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let dir = temp_dir(fixture);
    let archive = dir.join("archive");
    std::fs::create_dir_all(&archive).unwrap();
    for take in ["take_001.bvh", "take_002.bvh"] {
        std::fs::copy(fixtures.join("schema-v1").join(take), archive.join(take)).unwrap();
    }
    let db = dir.join("motionmap.redb");
    std::fs::copy(fixtures.join(fixture).join("motionmap.redb"), &db).unwrap();
    let daemon = Daemon::start(&archive, &db, &[]);
    let client = connect(&daemon).await;
    (dir, daemon, client)
}

/// An index written by the previous schema (54-float vectors, `tests/fixtures/schema-v1`,
/// made by motionmapd before the travel velocity) is kept aside and rebuilt from the archive.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_index_of_the_old_schema_is_kept_and_rebuilt_from_the_archive() {
    let (dir, daemon, client) = on_old_db("schema-v1").await;
    let s = daemon
        .wait_status(&client, 60, "the rebuilt index", |s| {
            s.files_indexed == 2 && s.generation >= 1 && !s.training
        })
        .await;
    assert_eq!(s.frames, 240, "{s:?}");
    assert_eq!(s.generation, 1, "a new index starts at generation 1");
    let log = daemon.log_text();
    assert!(log.contains("written by an older motionmapd"), "{log}");
    let backup = dir.join("motionmap.redb.schema-1.bak");
    assert!(
        backup.is_file(),
        "the old index is kept at {}",
        backup.display()
    );
    // The rebuilt index answers: a take's own middle frame finds that take.
    let node = client.locate("take_001.bvh", 60).await.unwrap().node;
    let found = client.search(search_req(&[node])).await.unwrap();
    assert!(
        found
            .segments
            .iter()
            .any(|g| g.file == "take_001.bvh" && g.start <= 60 && g.end >= 60),
        "{found:?}"
    );
    assert!(daemon.terminate().success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A database of schema 2 (whole-take vectors, `tests/fixtures/schema-v2`, made by motionmapd
/// before the vectors were chunked) holding two tags, one on a whole take and one on frames
/// 10..=40 of the other with a note: kept aside, the index rebuilt from the archive, and the
/// tags carried over as they were, back on their takes and searchable.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_index_of_schema_2_is_rebuilt_and_keeps_its_tags() {
    rebuilt_with_its_tags(2, (1_797_887_397_033, 1_797_887_397_039)).await;
}

/// The same for a database of schema 3 (`tests/fixtures/schema-v3`: chunks of 84 frames,
/// made by motionmapd before the chunks were sized to a 16 KiB page), with the same tags.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_index_of_schema_3_is_rebuilt_and_keeps_its_tags() {
    rebuilt_with_its_tags(3, (1_797_898_993_069, 1_797_898_993_077)).await;
}

/// Starts on the fixture db of schema `version` (`tests/fixtures/schema-vN`, whose two tags
/// were made at `created` ms) and checks it is kept aside, rebuilt, and keeps its tags.
async fn rebuilt_with_its_tags(version: u32, (one, two): (i64, i64)) {
    let (dir, daemon, client) = on_old_db(&format!("schema-v{version}")).await;
    daemon
        .wait_status(&client, 60, "the rebuilt index", |s| {
            s.files_indexed == 2 && s.generation >= 1 && !s.training
        })
        .await;
    assert!(daemon.log_text().contains("written by an older motionmapd"));
    assert!(
        dir.join(format!("motionmap.redb.schema-{version}.bak"))
            .is_file()
    );
    let tags = client.list_tags("", &[], false).await.unwrap();
    let got: Vec<_> = tags
        .iter()
        .map(|t| {
            let t = t.clone();
            (
                t.id,
                t.file,
                t.start,
                t.end,
                t.tags,
                t.note,
                t.author,
                t.created_ms,
                t.stale,
            )
        })
        .collect();
    assert_eq!(
        got,
        vec![
            (
                1,
                "take_001.bvh".into(),
                None,
                None,
                vec!["approved".to_string()],
                String::new(),
                "local".into(),
                one,
                false
            ),
            (
                2,
                "take_002.bvh".into(),
                Some(10),
                Some(40),
                vec!["jump".to_string()],
                "clean the feet".into(),
                "local".into(),
                two,
                false
            ),
        ]
    );
    assert!(
        client.list_tags("", &[], true).await.unwrap().is_empty(),
        "no orphans"
    );
    // The range tag narrows a search to its frames of its take.
    let node = client.locate("take_002.bvh", 25).await.unwrap().node;
    let mut request = search_req(&[node]);
    request.tags = vec!["jump".into()];
    let found = client.search(request).await.unwrap();
    assert!(!found.segments.is_empty(), "{found:?}");
    assert!(
        found
            .segments
            .iter()
            .all(|g| g.file == "take_002.bvh" && g.start <= 40 && g.end >= 10),
        "{found:?}"
    );
    assert!(daemon.terminate().success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM ends open event streams (a `motionmap watch` and a library watcher) and the
/// daemon exits at once, instead of waiting for watchers that never hang up.
#[tokio::test(flavor = "multi_thread")]
async fn sigterm_with_open_watch_streams_exits_promptly() {
    let dir = temp_dir("sigterm-watch");
    let archive = dir.join("archive");
    std::fs::create_dir_all(&archive).unwrap();
    synth_take(&archive.join("a.bvh"), &[(Action::Walk, 60)], Rig::Cmu, 1);
    let daemon = Daemon::start(&archive, &dir.join("db.redb"), &["--no-auto-train"]);
    let client = connect(&daemon).await;
    daemon
        .wait_status(&client, 60, "the take indexed", |s| s.files_indexed == 1)
        .await;
    let mut events = client.watch_events().await.expect("watch");
    let mut cli = std::process::Command::new(workspace_bin("motionmap"))
        .args(["--server", &daemon.url, "watch"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("motionmap watch");
    // Both streams are open: an event reaches the library watcher.
    synth_take(&archive.join("b.bvh"), &[(Action::Wave, 40)], Rig::Cmu, 2);
    let first = tokio::time::timeout(Duration::from_secs(30), events.message())
        .await
        .expect("an event within 30 s")
        .expect("the stream is open");
    assert!(first.is_some());
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(
        cli.try_wait().unwrap().is_none(),
        "motionmap watch is running"
    );

    let started = Instant::now();
    let status = tokio::task::spawn_blocking(move || daemon.terminate())
        .await
        .unwrap();
    let took = started.elapsed();
    assert!(status.success(), "clean exit: {status}");
    assert!(took < Duration::from_secs(5), "exited after {took:?}");
    // The library's stream ends, and so does the CLI (its stream closed by the daemon).
    tokio::time::timeout(Duration::from_secs(5), async {
        while let Ok(Some(_)) = events.message().await {}
    })
    .await
    .expect("the watch stream ends with the daemon");
    let deadline = Instant::now() + Duration::from_secs(5);
    while cli.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "motionmap watch did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
