//! The cluster levels of a stored map, for judging them (issue 17):
//! `cargo run --release --example levels_report -- DB [OUT_DIR]` on a copy of a daemon's
//! index database (or one no daemon holds). Prints the map size, the cluster count of every
//! level, the overview's regions (nodes, frames, room of the icon) and how alike the
//! overview's icons are (pairs closer than 2 d̃, d̃ the median neighbour distance), and the
//! merge heights the overview's count is chosen from; with OUT_DIR, writes `overview.png`
//! (the overview level drawn as `motionmap map --level 0` draws it), `icons.png` (the
//! overview's icons in a row, most frames first) and `icons-frames.png` (each region's most
//! visited roomy node instead, to compare the two ways of choosing an icon).

use motionmap_daemon::store::Store;
use motionmap_engine::cluster::Clustering;
use motionmap_engine::levels;
use motionmap_engine::map::{Map, distance};
use motionmap_engine::render;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(db) = args.first() else {
        eprintln!("usage: levels_report DB [OUT_DIR]");
        std::process::exit(2);
    };
    let snap = Store::open(std::path::Path::new(db))?.load()?;
    let g = snap.generation.ok_or("the database holds no trained map")?;
    let map = &g.map;
    let mut counts = vec![0u64; map.len()];
    for (_, nodes) in &snap.bmus {
        for &n in nodes {
            counts[n as usize] += 1;
        }
    }
    let t0 = std::time::Instant::now();
    let lv = levels::levels(map, &g.clustering, &counts);
    let took = t0.elapsed();
    let d = map.median_neighbour_distance() as f64;
    println!(
        "{} takes, {} frames; map {}x{}; levels {:?} ({:.1} ms)",
        snap.files.len(),
        counts.iter().sum::<u64>(),
        map.nx,
        map.ny,
        lv.iter().map(|l| l.n_clusters()).collect::<Vec<_>>(),
        took.as_secs_f64() * 1e3
    );
    let costs = levels::merge_costs(map, &g.clustering);
    let k0 = g.clustering.n_clusters();
    let mut h = 0.0f64;
    let mut heights = vec![0.0; k0 + 1];
    for (i, &c) in costs.iter().enumerate() {
        h = h.max(c);
        heights[k0 - i] = h;
    }
    println!(
        "merge heights H(K) for K = 6..=26 (relative to H(24)): {}",
        (6..=26.min(k0))
            .map(|k| format!("{k}:{:.2}", heights[k] / heights[24.min(k0)]))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let o = &lv[0];
    let room = levels::room(map, &o.labels);
    let k = o.n_clusters();
    let regions: Vec<(usize, u64, u32, u32)> = (0..k)
        .map(|c| {
            let nodes = o.labels.iter().filter(|&&l| l as usize == c).count();
            let frames = (0..map.len())
                .filter(|&n| o.labels[n] as usize == c)
                .map(|n| counts[n])
                .sum();
            (nodes, frames, o.icons[c], room[o.icons[c] as usize])
        })
        .collect();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by_key(|&c| std::cmp::Reverse(regions[c].1));
    println!("overview regions (nodes, frames, icon node, icon room), most frames first:");
    for &c in &order {
        let r = regions[c];
        println!(
            "  {c:>2}: {:>5} nodes {:>8} frames  icon {:>5} room {}",
            r.0, r.1, r.2, r.3
        );
    }
    let mut close = Vec::new();
    for a in 0..k {
        for b in a + 1..k {
            let dist = distance(map.node(o.icons[a] as usize), map.node(o.icons[b] as usize));
            if dist < 2.0 * d {
                close.push((a, b, dist / d));
            }
        }
    }
    println!(
        "icon pairs closer than 2 d̃ (d̃ = {d:.3}): {} of {}: {:?}",
        close.len(),
        k * (k - 1) / 2,
        close
            .iter()
            .map(|(a, b, r)| format!("{a}-{b} {r:.2}"))
            .collect::<Vec<_>>()
    );
    let small = regions.iter().filter(|r| r.0 * 4 * k < map.len()).count();
    println!("regions under a quarter of the mean size: {small}");
    if let Some(out) = args.get(1) {
        std::fs::create_dir_all(out)?;
        let overview = Clustering {
            labels: o.labels.clone(),
            borders: vec![false; map.len()],
            icons: o.icons.clone(),
        };
        let cell = (1400 / map.nx.max(map.ny)).clamp(4, 64) as u32;
        std::fs::write(
            format!("{out}/overview.png"),
            render::map_png(map, &overview, cell, Some(&counts))?,
        )?;
        // The icons as a 1 × k map of their vectors, one cluster each.
        let mut nodes = Vec::with_capacity(k * map.dim);
        for &c in &order {
            nodes.extend_from_slice(map.node(o.icons[c] as usize));
        }
        let row = Map {
            nx: k,
            ny: 1,
            dim: map.dim,
            nodes,
        };
        let strip = Clustering {
            labels: (0..k as u32).collect(),
            borders: vec![false; k],
            icons: (0..k as u32).collect(),
        };
        std::fs::write(
            format!("{out}/icons.png"),
            render::map_png(&row, &strip, 96, None)?,
        )?;
        // Most frames among the roomy nodes.
        let mut nodes = Vec::with_capacity(k * map.dim);
        for &c in &order {
            let best_room = (0..map.len())
                .filter(|&n| o.labels[n] as usize == c)
                .map(|n| room[n])
                .max()
                .unwrap();
            let n = (0..map.len())
                .filter(|&n| o.labels[n] as usize == c && room[n] * 2 >= best_room)
                .max_by_key(|&n| counts[n])
                .unwrap();
            nodes.extend_from_slice(map.node(n));
        }
        let row = Map {
            nx: k,
            ny: 1,
            dim: map.dim,
            nodes,
        };
        std::fs::write(
            format!("{out}/icons-frames.png"),
            render::map_png(&row, &strip, 96, None)?,
        )?;
        println!("wrote {out}/overview.png and {out}/icons.png");
    }
    Ok(())
}
