//! The `motionmapd` binary's command line: bad settings fail at once with one clear line.

use std::process::Command;

fn motionmapd(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_motionmapd"))
        .args(args)
        .env_remove("MOTIONMAP_ARCHIVE")
        .output()
        .expect("run motionmapd");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn missing_archive_is_a_one_line_error() {
    let (ok, err) = motionmapd(&[]);
    assert!(!ok);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--archive"), "{err}");
}

#[test]
fn unknown_config_keys_name_the_file_and_key() {
    let dir = std::env::temp_dir().join(format!("motionmapd-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "archive = \"/tmp\"\nlisten-on = \"x\"\n").unwrap();
    let (ok, err) = motionmapd(&["--config", cfg.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        err.contains("bad.toml") && err.contains("listen-on"),
        "{err}"
    );
    let (ok, err) = motionmapd(&[
        "--archive",
        dir.join("missing").to_str().unwrap(),
        "--db",
        dir.join("x.redb").to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        err.contains("missing") && err.contains("not a folder"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn help_lists_the_documented_flags() {
    let out = Command::new(env!("CARGO_BIN_EXE_motionmapd"))
        .arg("--help")
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in ["--archive", "--db", "--listen", "--http", "--config"] {
        assert!(help.contains(flag), "{flag} missing from --help:\n{help}");
    }
}
