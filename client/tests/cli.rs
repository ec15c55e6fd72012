//! The `motionmap` binary: failures are one line on stderr with a non-zero exit status.

use std::process::Command;

fn motionmap(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_motionmap"))
        .args(args)
        .env_remove("MOTIONMAP_SERVER")
        .env_remove("MOTIONMAP_TOKEN")
        .output()
        .expect("run motionmap");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A loopback port nobody listens on.
fn closed_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

#[test]
fn a_daemon_that_is_not_running_is_one_clear_line() {
    let url = format!("http://127.0.0.1:{}", closed_port());
    let (code, stdout, stderr) = motionmap(&["--server", &url, "status", "--json"]);
    assert_ne!(code, 0);
    assert!(stdout.is_empty(), "{stdout}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("motionmap: error: cannot connect to motionmapd at"),
        "{stderr}"
    );
}

#[test]
fn bad_arguments_are_refused_before_connecting() {
    let url = format!("http://127.0.0.1:{}", closed_port());
    for (args, want) in [
        (vec!["retrain", "--grid", "21"], "expected NXxNY"),
        (vec!["search", "--keys", "1,x"], "--keys"),
        (
            vec!["search", "--keys", "3", "--threshold", "-1"],
            "threshold",
        ),
        (
            vec!["icon", "--node", "1", "--view", "back", "-o", "/tmp/x.png"],
            "back",
        ),
    ] {
        let mut all = vec!["--server", url.as_str()];
        all.extend(args.iter().copied());
        let (code, _, stderr) = motionmap(&all);
        assert_ne!(code, 0, "{args:?}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
        assert!(
            !stderr.contains("cannot connect"),
            "{args:?} connected first: {stderr}"
        );
    }
}
