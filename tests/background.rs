//! The background pool of a real `motionmapd` (Linux): rayon's threads, which index and
//! train, run at the lower priority `background::NICE`; the threads answering requests stay
//! at the default.

use motionmap_daemon::background::{NICE, THREAD_PREFIX};
use motionmap_engine::synth::{Action, Rig};
use motionmap_testkit::{Daemon, synth_spec, temp_dir, write_take};

/// Each thread of process `pid`: (name, nice value), from `/proc`.
fn threads(pid: u32) -> Vec<(String, i32)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task"))
        .unwrap()
        .flatten()
    {
        let dir = task.path();
        let name = std::fs::read_to_string(dir.join("comm")).unwrap_or_default();
        let stat = std::fs::read_to_string(dir.join("stat")).unwrap_or_default();
        // Fields after the name in parentheses: state is 3rd, nice the 19th.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            continue;
        };
        let nice = rest.split_whitespace().nth(16).and_then(|n| n.parse().ok());
        if let Some(nice) = nice {
            out.push((name.trim().to_string(), nice));
        }
    }
    out
}

#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn background_threads_run_at_a_lower_priority_than_the_request_threads() {
    let dir = temp_dir("background");
    let archive = dir.join("archive");
    std::fs::create_dir_all(&archive).unwrap();
    for (i, action) in [Action::Walk, Action::Wave, Action::Kick]
        .into_iter()
        .enumerate()
    {
        let spec = synth_spec(Rig::Cmu, &[(action, 80)], i as u64);
        write_take(&archive.join(format!("t{i}.bvh")), &spec);
    }
    let daemon = Daemon::start(&archive, &dir.join("db.redb"), &[]);
    let client = motionmap_client::Client::connect(&daemon.url)
        .await
        .unwrap();
    daemon
        .wait_status(&client, 60, "the takes indexed and a map", |s| {
            s.files_indexed == 3 && s.generation >= 1 && !s.training
        })
        .await;
    let all = threads(daemon.pid());
    let background: Vec<_> = all
        .iter()
        .filter(|(n, _)| n.starts_with(THREAD_PREFIX))
        .collect();
    assert!(!background.is_empty(), "no background thread among {all:?}");
    assert!(background.iter().all(|(_, nice)| *nice == NICE), "{all:?}");
    let requests: Vec<_> = all.iter().filter(|(n, _)| n.starts_with("tokio")).collect();
    assert!(!requests.is_empty(), "no tokio thread among {all:?}");
    assert!(requests.iter().all(|(_, nice)| *nice == 0), "{all:?}");
    assert!(daemon.terminate().success());
    let _ = std::fs::remove_dir_all(&dir);
}
