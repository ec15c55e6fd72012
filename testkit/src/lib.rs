//! Support for the end-to-end tests in `tests/` and the benches in `benches/`: where the
//! shared real data lives (and the one policy when it is missing), synthetic takes and
//! archives, and a real `motionmapd` started on an ephemeral port ([`Daemon`]).

use motionmap_engine::synth::{self, Action, Clip, Rig, TakeSpec};
use std::path::{Path, PathBuf};

/// Set to `1` to skip, on purpose, the tests that need `../shared` (they pass without
/// having run, and say so); without it a missing folder fails them.
pub const SKIP_SHARED: &str = "MOTIONMAP_SKIP_SHARED";

/// The folder `rel` of the shared data (`../shared/data/…` from the workspace). The one
/// policy for tests that need it: a missing folder fails the test, naming the path and
/// [`SKIP_SHARED`]; with `MOTIONMAP_SKIP_SHARED=1` it returns `None` (the caller skips,
/// and this prints that it did).
pub fn shared_dir(rel: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(rel);
    if std::env::var(SKIP_SHARED).is_ok_and(|v| v == "1") {
        eprintln!(
            "skipped on purpose ({SKIP_SHARED}=1): needs {}",
            dir.display()
        );
        return None;
    }
    assert!(
        dir.is_dir(),
        "the shared data is missing at {} (set {SKIP_SHARED}=1 to skip the tests that need it)",
        dir.display()
    );
    Some(dir)
}

/// The shared Bandai-Namco takes (`../shared/data/bandai-namco-1/data`), by
/// [`shared_dir`]'s policy.
pub fn shared_takes_dir() -> Option<PathBuf> {
    shared_dir("bandai-namco-1/data")
}

/// The shared HDM05 takes (`../shared/data/hdm05`: a folder per actor), by [`shared_dir`]'s
/// policy.
pub fn shared_hdm05_dir() -> Option<PathBuf> {
    shared_dir("hdm05")
}

/// The shared takes' paths, sorted (the archive's path order).
pub fn shared_takes() -> Option<Vec<PathBuf>> {
    let dir = shared_takes_dir()?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    files.sort();
    Some(files)
}

/// A synthetic take of `clips` (action, frames at the rig's rate) on `rig`.
pub fn synth_spec(rig: Rig, clips: &[(Action, usize)], seed: u64) -> TakeSpec {
    TakeSpec {
        seed,
        ..TakeSpec::new(
            rig,
            clips
                .iter()
                .map(|&(action, frames)| Clip { action, frames })
                .collect(),
        )
    }
}

/// Writes a synthetic take under another name and renames it into place, as a capture tool
/// finishes a take.
pub fn write_take(path: &Path, spec: &TakeSpec) {
    let part = path.with_extension("part");
    std::fs::write(&part, synth::take(spec)).expect("write take");
    std::fs::rename(&part, path).expect("rename take");
}

/// Builds the release `motionmapd` (the benches run it).
pub fn build_release_daemon() {
    let status = std::process::Command::new(std::env::var("CARGO").unwrap_or("cargo".into()))
        .args([
            "build",
            "--release",
            "-p",
            "motionmap-daemon",
            "--bin",
            "motionmapd",
        ])
        .status()
        .expect("cargo build");
    assert!(status.success(), "building motionmapd failed");
}

/// A binary of the workspace, built next to the test executables (`target/<profile>/NAME`).
/// `cargo test --workspace` builds `motionmapd` and `motionmap` first, because the daemon
/// and client packages have integration tests of their own.
pub fn workspace_bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let dir = exe.parent().and_then(|d| d.parent()).expect("target dir");
    let bin = dir.join(name);
    assert!(
        bin.exists(),
        "{} is missing: build it with `cargo build --workspace` (cargo test --workspace does)",
        bin.display()
    );
    bin
}

/// A fresh empty folder under the system temp dir.
pub fn temp_dir(name: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "motionmap-{name}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// A running `motionmapd` on an ephemeral port; killed when dropped.
pub struct Daemon {
    child: std::process::Child,
    /// `http://127.0.0.1:PORT` of the gRPC service.
    pub url: String,
    /// `http://127.0.0.1:PORT` of the web UI and its JSON API.
    pub http: String,
    /// Where the daemon's log goes.
    pub log: PathBuf,
}

impl Daemon {
    /// Polls `Status` every 50 ms until `done` holds and returns that status; panics after
    /// `secs` seconds naming `what`, with the last status and the daemon's log.
    pub async fn wait_status(
        &self,
        client: &motionmap_client::Client,
        secs: u64,
        what: &str,
        done: impl Fn(&motionmap_proto::StatusReply) -> bool,
    ) -> motionmap_proto::StatusReply {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(secs);
        loop {
            if let Ok(s) = client.status().await {
                if done(&s) {
                    return s;
                }
                if std::time::Instant::now() > deadline {
                    panic!("timed out waiting for {what}: {s:?}\n{}", self.log_text());
                }
            }
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    }

    /// Starts the daemon on `archive` with database `db` (plus extra flags) and waits until
    /// it reports its bound address.
    pub fn start(archive: &std::path::Path, db: &std::path::Path, extra: &[&str]) -> Daemon {
        Daemon::start_args(
            archive,
            db,
            &[&["--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"], extra].concat(),
        )
    }

    /// Like [`Daemon::start`] without the default `--listen 127.0.0.1:0 --http 127.0.0.1:0`:
    /// `args` choose the addresses (the daemon's own defaults otherwise).
    pub fn start_args(archive: &std::path::Path, db: &std::path::Path, args: &[&str]) -> Daemon {
        Daemon::launch(archive, db, args, &[], &[])
    }

    /// Like [`Daemon::start`], with extra environment variables for the daemon.
    pub fn start_env(
        archive: &std::path::Path,
        db: &std::path::Path,
        extra: &[&str],
        env: &[(&str, &str)],
    ) -> Daemon {
        let args = [&["--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"], extra].concat();
        Daemon::launch(archive, db, &args, env, &[])
    }

    /// Like [`Daemon::start`], run through `wrapper` (e.g. `setpriv --reuid=65534 ...`
    /// to run it as another user); `bin` is the daemon binary to run.
    pub fn start_wrapped(
        archive: &std::path::Path,
        db: &std::path::Path,
        extra: &[&str],
        wrapper: &[&str],
    ) -> Daemon {
        let args = [&["--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"], extra].concat();
        Daemon::launch(archive, db, &args, &[], wrapper)
    }

    /// Like [`Daemon::start`], logging to `log` instead of beside the db (a test that fills
    /// the db's file system keeps the log elsewhere).
    pub fn start_logged(
        archive: &std::path::Path,
        db: &std::path::Path,
        log: &std::path::Path,
        extra: &[&str],
    ) -> Daemon {
        let args = [&["--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"], extra].concat();
        Daemon::launch_logged(archive, db, log.to_path_buf(), &args, &[], &[])
    }

    fn launch(
        archive: &std::path::Path,
        db: &std::path::Path,
        args: &[&str],
        env: &[(&str, &str)],
        wrapper: &[&str],
    ) -> Daemon {
        let log = db.with_extension(format!(
            "log.{}",
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos()
        ));
        Daemon::launch_logged(archive, db, log, args, env, wrapper)
    }

    fn launch_logged(
        archive: &std::path::Path,
        db: &std::path::Path,
        log: PathBuf,
        args: &[&str],
        env: &[(&str, &str)],
        wrapper: &[&str],
    ) -> Daemon {
        use std::io::BufRead;
        let mut command = match wrapper.split_first() {
            None => std::process::Command::new(workspace_bin("motionmapd")),
            Some((program, rest)) => {
                let mut c = std::process::Command::new(program);
                c.args(rest);
                c
            }
        };
        let mut child = command
            .envs(env.iter().copied())
            .arg("--archive")
            .arg(archive)
            .arg("--db")
            .arg(db)
            .args(["--settle-ms", "150"])
            .args(args)
            .env("MOTIONMAP_LOG", "info")
            .stdout(std::process::Stdio::piped())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .expect("start motionmapd");
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if let Some(rest) = line.strip_prefix("motionmapd listening ") {
                    let _ = tx.send(rest.to_string());
                }
            }
        });
        let line = rx
            .recv_timeout(std::time::Duration::from_secs(60))
            .unwrap_or_else(|_| {
                panic!(
                    "motionmapd did not start; log:\n{}",
                    std::fs::read_to_string(&log).unwrap_or_default()
                )
            });
        let grpc = line
            .split_whitespace()
            .find_map(|w| w.strip_prefix("grpc="))
            .expect("grpc address");
        let http = line
            .split_whitespace()
            .find_map(|w| w.strip_prefix("http="))
            .expect("http address");
        Daemon {
            child,
            url: format!("http://{grpc}"),
            http: format!("http://{http}"),
            log,
        }
    }

    /// The daemon's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The daemon's log so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// kill -9.
    pub fn kill9(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM, then waits for a clean exit; returns the exit status.
    pub fn terminate(mut self) -> std::process::ExitStatus {
        let _ = std::process::Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        loop {
            if let Some(status) = self.child.try_wait().expect("wait") {
                return status;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "motionmapd ignored SIGTERM"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Frames of the synthetic part of a [`scale_archive`]: at most this many, the rest copies
/// of the shared takes. `MM_SCALE_SYNTHETIC_FRAMES` overrides it (e.g. 5000000 for an
/// archive of 5 M distinct frames).
pub const SCALE_SYNTHETIC_FRAMES: usize = 1_000_000;

/// [`SCALE_SYNTHETIC_FRAMES`], or `MM_SCALE_SYNTHETIC_FRAMES` where it is set.
fn scale_synthetic_frames() -> usize {
    match std::env::var("MM_SCALE_SYNTHETIC_FRAMES") {
        Ok(v) => v
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("MM_SCALE_SYNTHETIC_FRAMES={v}: not a frame count")),
        Err(_) => SCALE_SYNTHETIC_FRAMES,
    }
}

/// Writes (once, under `target/bench-archives/`) an archive of about `frames` frames the way
/// large archives look: synthetic takes of four rigs (500 frames each, up to
/// [`SCALE_SYNTHETIC_FRAMES`] or its override) and, beyond that, copies of the shared takes in folders of
/// their own (hard links: real archives repeat themselves, and copies cost no disk).
/// Returns the folder and its number of takes.
pub fn scale_archive(frames: usize) -> (PathBuf, usize) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-archives");
    let synthetic = frames.min(scale_synthetic_frames());
    let dir = if synthetic == frames.min(SCALE_SYNTHETIC_FRAMES) {
        root.join(format!("scale-{frames}"))
    } else {
        root.join(format!("scale-{frames}-synthetic-{synthetic}"))
    };
    let shared = shared_takes().expect("the shared takes in ../shared/data");
    let per_copy: usize = shared
        .iter()
        .map(|p| {
            let head = std::fs::read(p).unwrap();
            motionmap_engine::bvh::parse_header_only(&head).unwrap().1
        })
        .sum();
    let per_file = 500;
    let files = synthetic.div_ceil(per_file);
    let copies = frames.saturating_sub(synthetic).div_ceil(per_copy);
    let marker = dir.join(format!(".complete-{files}x{per_file}+{copies}"));
    if !marker.exists() {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for (rel, spec) in synth::archive_specs(files, per_file, 11) {
            let p = dir.join("synthetic").join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, synth::take(&spec)).unwrap();
        }
        for c in 0..copies {
            let to = dir.join(format!("copies/{c:03}"));
            std::fs::create_dir_all(&to).unwrap();
            for f in &shared {
                std::fs::hard_link(f, to.join(f.file_name().unwrap()))
                    .or_else(|_| std::fs::copy(f, to.join(f.file_name().unwrap())).map(|_| ()))
                    .unwrap();
            }
        }
        std::fs::write(&marker, b"").unwrap();
    }
    (dir, files + copies * shared.len())
}

/// Frames of each take of [`short_takes_archive`] (about those of real archives of short
/// clips: one shared data set's 2,902 takes average ~133).
pub const SHORT_TAKE_FRAMES: usize = 130;

/// Writes (once, under `target/bench-archives/`) an archive of about `frames` frames in
/// short generator takes ([`SHORT_TAKE_FRAMES`] each, four rigs, 100 takes a folder), every
/// take's bytes distinct (its own seed): what an archive of many short clips costs, with no
/// two takes sharing content. Returns the folder and its number of takes.
pub fn short_takes_archive(frames: usize) -> (PathBuf, usize) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-archives");
    let dir = root.join(format!("short-{frames}"));
    let files = frames.div_ceil(SHORT_TAKE_FRAMES);
    let marker = dir.join(format!(".complete-{files}x{SHORT_TAKE_FRAMES}"));
    if !marker.exists() {
        let _ = std::fs::remove_dir_all(&dir);
        let specs = synth::archive_specs(files, SHORT_TAKE_FRAMES, 31);
        use rayon::prelude::*;
        specs.par_iter().enumerate().for_each(|(i, (rel, spec))| {
            let name = Path::new(rel).file_name().unwrap();
            let p = dir.join(format!("f{:04}", i / 100)).join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, synth::take(spec)).unwrap();
        });
        std::fs::write(&marker, b"").unwrap();
    }
    (dir, files)
}

/// Writes (once) an archive of the shape of a team's first unseen archive: about 600 takes
/// and 80 k frames, the shared takes (hard-linked) beside 426 synthetic takes of 113 frames
/// on four rigs. Returns the folder and its number of takes.
pub fn mixed_archive() -> (PathBuf, usize) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-archives/mixed-80k");
    let shared = shared_takes().expect("the shared takes in ../shared/data");
    let (files, per_file) = (426, 113);
    let marker = dir.join(".complete");
    if !marker.exists() {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("bandai")).unwrap();
        for (rel, spec) in synth::archive_specs(files, per_file, 23) {
            let p = dir.join("synthetic").join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, synth::take(&spec)).unwrap();
        }
        for f in &shared {
            let to = dir.join("bandai").join(f.file_name().unwrap());
            std::fs::hard_link(f, &to)
                .or_else(|_| std::fs::copy(f, &to).map(|_| ()))
                .unwrap();
        }
        std::fs::write(&marker, b"").unwrap();
    }
    (dir, files + shared.len())
}

/// An HTTP reply from the daemon's web port.
#[derive(Debug, Clone)]
pub struct HttpReply {
    pub status: u16,
    /// The status line and headers, as sent.
    pub head: String,
    /// The body, de-chunked.
    pub body: Vec<u8>,
}

impl HttpReply {
    /// The body as text.
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    /// The body as JSON (panics naming the body if it is not).
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text()))
    }
}

/// `GET path` on the web port at `base` (`http://ADDR`), with a bearer `token` if given.
pub fn http_get(base: &str, path: &str, token: Option<&str>) -> HttpReply {
    http_request(base, "GET", path, token, None)
}

/// `method path` on the web port at `base` (`http://ADDR`), with a bearer `token` and a
/// `(content type, text)` body if given.
pub fn http_request(
    base: &str,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<(&str, &str)>,
) -> HttpReply {
    use std::io::{Read, Write};
    let addr = base.strip_prefix("http://").expect("an http:// URL");
    let mut stream = std::net::TcpStream::connect(addr).expect("connect to the web port");
    stream
        .set_read_timeout(Some(std::time::Duration::from_secs(60)))
        .unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n");
    if let Some(t) = token {
        req.push_str(&format!("Authorization: Bearer {t}\r\n"));
    }
    let (content_type, text) = body.unwrap_or(("", ""));
    if !content_type.is_empty() {
        req.push_str(&format!("Content-Type: {content_type}\r\n"));
    }
    if body.is_some() || method != "GET" {
        req.push_str(&format!("Content-Length: {}\r\n", text.len()));
    }
    req.push_str("\r\n");
    req.push_str(text);
    stream.write_all(req.as_bytes()).unwrap();
    let mut raw = Vec::new();
    stream.read_to_end(&mut raw).expect("read the reply");
    let at = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("an HTTP reply");
    let head = String::from_utf8_lossy(&raw[..at]).into_owned();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("a status code");
    let body = &raw[at + 4..];
    let chunked = head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked");
    let body = if chunked {
        dechunk(body)
    } else {
        body.to_vec()
    };
    HttpReply { status, head, body }
}

fn dechunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(eol) = data.windows(2).position(|w| w == b"\r\n") {
        let size = String::from_utf8_lossy(&data[..eol]);
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 || data.len() < eol + 2 + n {
            break;
        }
        out.extend_from_slice(&data[eol + 2..eol + 2 + n]);
        data = &data[(eol + 4 + n).min(data.len())..];
    }
    out
}

/// Runs the real `motionmap` CLI against the daemon at `url`.
pub fn cli(url: &str, args: &[&str]) -> std::process::Output {
    std::process::Command::new(workspace_bin("motionmap"))
        .args(["--server", url])
        .args(args)
        .output()
        .expect("run motionmap")
}

/// Runs `motionmap --json ARGS` against `url` and parses its output (panics with stderr if
/// it fails).
pub fn cli_json(url: &str, args: &[&str]) -> serde_json::Value {
    let out = cli(url, &[&["--json"], args].concat());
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

/// Runs `motionmap ARGS` against `url` expecting it to fail; returns its stderr.
pub fn cli_fails(url: &str, args: &[&str]) -> String {
    let out = cli(url, args);
    assert!(!out.status.success(), "motionmap {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The commit a figure was measured at: `abc1234`, with ` + uncommitted changes` when the
/// work tree differs from it (for the headers of benchmark and evaluation reports).
pub fn commit_label() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .ok()
    };
    let head = git(&["rev-parse", "--short", "HEAD"])
        .filter(|o| o.status.success())
        .map_or_else(
            || "?".into(),
            |o| String::from_utf8_lossy(&o.stdout).trim().to_string(),
        );
    let dirty = git(&["diff", "--quiet", "HEAD"]).is_some_and(|o| !o.status.success());
    if dirty {
        format!("{head} + uncommitted changes")
    } else {
        head
    }
}
