//! Writes a synthetic archive of mixed rigs (the generator behind `motionmapd --demo`), for
//! looking at maps of many takes: `cargo run --example synth_archive -- DIR [FILES] [FRAMES]
//! [SEED]` (defaults 300 takes of 600 frames, seed 7).

fn main() -> std::io::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        eprintln!("usage: synth_archive DIR [FILES] [FRAMES] [SEED]");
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
    let written = motionmap_engine::synth::archive(std::path::Path::new(dir), files, frames, seed)?;
    println!("wrote {} takes into {dir}", written.len());
    Ok(())
}
