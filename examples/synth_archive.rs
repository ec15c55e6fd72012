//! Writes a synthetic archive of mixed rigs (the generator behind `motionmapd --demo`), for
//! looking at maps of many takes: `cargo run --example synth_archive -- DIR [FILES] [FRAMES]
//! [SEED]` (defaults 300 takes of 600 frames, seed 7).
//!
//! With `--labelled` first, the takes are labelled for the held-out harness instead: each
//! is named `{action}_{rig}_{i:03}.bvh` after its main action (70–100 % of its frames; half
//! the takes lead in or trail off with another action), over all eleven rigs, every third
//! take turned, every fifth scaled. Evaluate with `cargo bench --bench eval -- --heldout
//! --data DIR --label-regex '^([a-z]+)_' --group-regex '^[a-z]+_([a-z-]+)_'` (folds over
//! rigs).

use motionmap_engine::synth::{self, Action, Clip, Rig, TakeSpec};
use std::path::{Path, PathBuf};

fn main() -> std::io::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let labelled = args.first().is_some_and(|a| a == "--labelled");
    if labelled {
        args.remove(0);
    }
    let Some(dir) = args.first() else {
        eprintln!("usage: synth_archive [--labelled] DIR [FILES] [FRAMES] [SEED]");
        std::process::exit(2);
    };
    let num = |i: usize, default: u64| -> u64 {
        args.get(i).map_or(default, |v| {
            v.parse().unwrap_or_else(|_| {
                eprintln!("synth_archive: {v:?} is not a whole number");
                std::process::exit(2)
            })
        })
    };
    let (files, frames, seed) = (num(1, 300) as usize, num(2, 600) as usize, num(3, 7));
    let dir = Path::new(dir);
    let written = if labelled {
        let mut written = Vec::with_capacity(files);
        for (rel, spec) in labelled_specs(files, frames.max(4), seed) {
            let path = dir.join(rel);
            std::fs::create_dir_all(dir)?;
            std::fs::write(&path, synth::take(&spec))?;
            written.push(path);
        }
        written
    } else {
        synth::archive(dir, files, frames, seed)?
    };
    println!("wrote {} takes into {}", written.len(), dir.display());
    Ok(())
}

/// Single-label takes: rigs in turn, main actions in turn (every action), a share of
/// 70–100 % for the main action and, when below 100 %, another action before or after it.
fn labelled_specs(files: usize, frames: usize, seed: u64) -> Vec<(PathBuf, TakeSpec)> {
    let mut rng = seed ^ 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        // SplitMix64.
        rng = rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let rigs: Vec<Rig> = Rig::all().into_iter().chain(Rig::families()).collect();
    let actions = Action::all();
    (0..files)
        .map(|i| {
            let rig = rigs[i % rigs.len()];
            let main = actions[(i / rigs.len()) % actions.len()];
            let unit = |r: u64| (r >> 11) as f32 / (1u64 << 53) as f32;
            let share = if next() % 2 == 0 {
                1.0
            } else {
                0.7 + 0.3 * unit(next())
            };
            let main_frames = ((frames as f32 * share).round() as usize).clamp(1, frames);
            let mut clips = vec![Clip {
                action: main,
                frames: main_frames,
            }];
            if main_frames < frames {
                let other = loop {
                    let a = actions[(next() % actions.len() as u64) as usize];
                    if a != main {
                        break a;
                    }
                };
                let extra = Clip {
                    action: other,
                    frames: frames - main_frames,
                };
                if next() % 2 == 0 {
                    clips.insert(0, extra);
                } else {
                    clips.push(extra);
                }
            }
            let mut spec = TakeSpec::new(rig, clips);
            if i % 3 == 1 {
                spec.yaw_degrees = -180.0 + 360.0 * unit(next());
            }
            if i % 5 == 2 {
                spec.scale = 0.85 + 0.3 * unit(next());
            }
            spec.seed = next();
            let name = format!("{main:?}").to_lowercase();
            (
                PathBuf::from(format!("{name}_{}_{i:03}.bvh", rig.name())),
                spec,
            )
        })
        .collect()
}
