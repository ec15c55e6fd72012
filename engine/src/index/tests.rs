//! Tests of the run index and the paper's key search.
use super::*;
use crate::rank;
use proptest::prelude::*;

fn line_map(values: &[f32]) -> Map {
    Map {
        nx: values.len(),
        ny: 1,
        dim: 1,
        nodes: values.to_vec(),
    }
}

#[test]
fn radix_sort_matches_the_standard_sort() {
    let mut state = 7u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        state >> 11
    };
    for (n, bits) in [(10, 64), (600, 12), (5000, 40), (20_000, 53), (3000, 1)] {
        let mask = if bits == 64 {
            u64::MAX
        } else {
            (1u64 << bits) - 1
        };
        // Pairs with duplicate keys check that the sort is stable.
        let mut v: Vec<(u64, u32)> = (0..n).map(|i| (next() & mask, i as u32)).collect();
        let mut want = v.clone();
        want.sort_by_key(|p| p.0);
        radix_sort_by_key(&mut v, |p| p.0);
        assert_eq!(v, want, "{n} keys of {bits} bits");
    }
}

fn seg(file: FileId, start: u32, end: u32) -> Segment {
    Segment { file, start, end }
}

fn run(file: FileId, start: u32, end: u32) -> Run {
    Run { file, start, end }
}

fn query(keys: &[u32], threshold: f32) -> Query {
    Query::new(keys.to_vec(), threshold, None).unwrap()
}

#[test]
fn files_are_counted_and_filtered_once_per_file() {
    let seg = |file, start| Segment {
        file,
        start,
        end: start + 1,
    };
    let mut segments = vec![seg(1, 0), seg(1, 5), seg(2, 0), seg(3, 0), seg(3, 4)];
    assert_eq!(distinct_files(&segments), 3);
    let asked = std::cell::RefCell::new(Vec::new());
    retain_files(&mut segments, |f| {
        asked.borrow_mut().push(f);
        f != 2
    });
    assert_eq!(asked.into_inner(), vec![1, 2, 3]);
    assert_eq!(segments, vec![seg(1, 0), seg(1, 5), seg(3, 0), seg(3, 4)]);
    assert_eq!(distinct_files(&segments), 2);
    assert_eq!(distinct_files::<Segment>(&[]), 0);
}

#[test]
fn a_plan_counts_the_runs_its_expanded_keys_visit() {
    // Nodes 0 and 1 are close (0.1), node 2 is far; equal consecutive keys collapse.
    let map = line_map(&[0.0, 0.1, 5.0]);
    let mut index = Index::new(3);
    index.add_file(1, &[0, 0, 1, 2, 0]);
    index.add_file(2, &[1, 2, 2, 1]);
    let plan = Plan::new(&map, query(&[0, 0, 2], 0.2)).unwrap();
    assert_eq!(plan.expanded(), &[vec![0, 1], vec![2]]);
    // Node 0: 2 runs, node 1: 3, node 2: 2.
    assert_eq!(plan.work(&index), 2 + 3 + 2);
    assert_eq!(
        super::run(&index, &plan),
        search(&index, &map, &query(&[0, 0, 2], 0.2))
    );
    assert_eq!(
        Plan::new(&map, query(&[7], 0.0)),
        Err(SearchError::UnknownNode { node: 7, nodes: 3 })
    );
    assert_eq!(
        super::run(&Index::new(2), &plan),
        Err(SearchError::NodeCountMismatch { map: 3, index: 2 })
    );
}

#[test]
fn runs_split_on_node_change() {
    assert!(runs(3, &[]).is_empty());
    assert_eq!(runs(3, &[4]), vec![(4, run(3, 0, 0))]);
    assert_eq!(
        runs(3, &[1, 1, 2, 1, 1, 1]),
        vec![(1, run(3, 0, 1)), (2, run(3, 2, 2)), (1, run(3, 3, 5))]
    );
}

#[test]
fn index_add_replace_remove() {
    let mut index = Index::new(4);
    index.add_file(2, &[0, 0, 1, 1, 0]);
    index.add_file(1, &[0, 3, 3]);
    assert_eq!(index.files(), 2);
    assert_eq!(index.n_runs(), 5);
    assert_eq!(
        index.runs_of(0),
        &[run(1, 0, 0), run(2, 0, 1), run(2, 4, 4)]
    );
    assert!(index.runs_of(99).is_empty());

    index.add_file(2, &[3, 3]);
    assert_eq!(index.files(), 2);
    assert_eq!(index.n_runs(), 3);
    assert_eq!(index.runs_of(0), &[run(1, 0, 0)]);
    assert_eq!(index.runs_of(3), &[run(1, 1, 2), run(2, 0, 1)]);

    assert!(index.remove_file(1));
    assert!(!index.remove_file(1));
    assert!(!index.contains_file(1));
    assert_eq!(index.files(), 1);
    assert_eq!(index.n_runs(), 1);
    assert!(index.runs_of(0).is_empty());

    index.add_file(2, &[]);
    assert_eq!(index, Index::new(4));
}

#[test]
fn from_runs_matches_add_file() {
    let mut index = Index::new(5);
    index.add_file(9, &[4, 4, 0, 1, 0, 0, 4]);
    index.add_file(3, &[0, 2, 2, 2]);
    let mut pairs: Vec<_> = index.iter().collect();
    pairs.reverse();
    pairs.push(pairs[0]);
    assert_eq!(Index::from_runs(5, pairs), index);
}

#[test]
#[should_panic(expected = "out of range")]
fn add_file_rejects_unknown_node() {
    Index::new(2).add_file(0, &[0, 2]);
}

/// Paper Figure 7, reconstructed: key-node[1] and key-node[2] entries and the surviving
/// retrieval list.
#[test]
fn paper_figure_7() {
    let map = line_map(&[0.0, 10.0, 20.0]);
    let key1 = [
        run(1, 223, 236),
        run(1, 430, 431),
        run(3, 163, 175),
        run(5, 120, 135),
    ];
    let key2 = [
        run(1, 247, 259),
        run(1, 320, 336),
        run(3, 142, 148),
        run(3, 180, 195),
        run(5, 100, 110),
    ];
    let index = Index::from_runs(
        3,
        key1.iter()
            .map(|&r| (1, r))
            .chain(key2.iter().map(|&r| (2, r))),
    );
    let result = search(&index, &map, &query(&[1, 2], 0.0)).unwrap();
    assert_eq!(result.segments, vec![seg(1, 223, 259), seg(3, 163, 195)]);
    assert_eq!(result.files, 2);
    assert_eq!(result.expanded, vec![vec![1], vec![2]]);

    let single = search(&index, &map, &query(&[1], 0.0)).unwrap();
    assert_eq!(single.segments.len(), 4);
    assert_eq!(single.files, 3);
}

#[test]
fn shortest_segment_per_file_and_end() {
    let map = line_map(&[0.0, 10.0, 20.0]);
    let mut index = Index::new(3);
    // Node 1 at 0..=1 and 3..=3, node 2 at 5..=6: both end at 6, keep 3..=6.
    index.add_file(4, &[1, 1, 0, 1, 0, 2, 2, 0, 2]);
    let result = search(&index, &map, &query(&[1, 2], 0.0)).unwrap();
    assert_eq!(result.segments, vec![seg(4, 3, 6)]);
    assert_eq!(result.files, 1);
}

#[test]
fn consecutive_equal_keys_collapse() {
    let map = line_map(&[0.0, 10.0, 20.0]);
    let mut index = Index::new(3);
    index.add_file(0, &[0, 0, 1, 1, 1, 1, 2]);
    let held = search(&index, &map, &query(&[1, 1], 0.0)).unwrap();
    assert_eq!(held.segments, vec![seg(0, 2, 5)]);
    assert_eq!(held.expanded, vec![vec![1]]);
    let then = search(&index, &map, &query(&[1, 1, 2, 2], 0.0)).unwrap();
    assert_eq!(then.segments, vec![seg(0, 2, 6)]);
    assert_eq!(then.expanded.len(), 2);
    // Not consecutive: the second 1 needs a later run on node 1.
    let back = search(&index, &map, &query(&[1, 2, 1], 0.0)).unwrap();
    assert!(back.segments.is_empty());
    assert_eq!(back.files, 0);
}

#[test]
fn threshold_expands_to_nearby_nodes() {
    let map = Map {
        nx: 2,
        ny: 2,
        dim: 2,
        nodes: vec![0.0, 0.0, 0.5, 0.0, 3.0, 4.0, 10.0, 0.0],
    };
    assert_eq!(expand(&map, 0, 0.0), vec![0]);
    assert_eq!(expand(&map, 0, 1.0), vec![0, 1]);
    assert_eq!(expand(&map, 0, 5.0), vec![0, 1, 2]);
    assert_eq!(expand(&map, 3, 0.0), vec![3]);
    assert_eq!(expand(&map, 3, f32::INFINITY), vec![0, 1, 2, 3]);

    let mut index = Index::new(4);
    index.add_file(0, &[1, 1, 3, 3]);
    index.add_file(1, &[2, 2, 3]);
    assert!(
        search(&index, &map, &query(&[0, 3], 0.0))
            .unwrap()
            .segments
            .is_empty()
    );
    let near = search(&index, &map, &query(&[0, 3], 1.0)).unwrap();
    assert_eq!(near.segments, vec![seg(0, 0, 3)]);
    assert_eq!(near.expanded, vec![vec![0, 1], vec![3]]);
    let wide = search(&index, &map, &query(&[0, 3], 5.0)).unwrap();
    assert_eq!(wide.segments, vec![seg(0, 0, 3), seg(1, 0, 2)]);
    assert_eq!(wide.files, 2);
}

#[test]
fn max_frames_drops_long_segments() {
    let map = line_map(&[0.0, 10.0, 20.0]);
    let mut index = Index::new(3);
    index.add_file(0, &[1, 2, 2]); // 0..=2: 3 frames
    index.add_file(1, &[1, 0, 0, 0, 2]); // 0..=4: 5 frames
    let mut q = query(&[1, 2], 0.0);
    q.max_frames = Some(3);
    let result = search(&index, &map, &q).unwrap();
    assert_eq!(result.segments, vec![seg(0, 0, 2)]);
    assert_eq!(result.files, 1);
    q.max_frames = Some(2);
    assert!(search(&index, &map, &q).unwrap().segments.is_empty());
    q.max_frames = Some(0);
    assert!(search(&index, &map, &q).unwrap().segments.is_empty());
}

#[test]
fn planted_sequence_is_found_at_its_frames() {
    let map = Map {
        nx: 21,
        ny: 21,
        dim: 2,
        nodes: (0..441)
            .flat_map(|i| [(i % 21) as f32, (i / 21) as f32])
            .collect(),
    };
    let mut index = Index::new(441);
    let mut state = 0x9e37_79b9_u32;
    let mut noise = |n: usize| -> Vec<u32> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let node = state % 441;
            if node != 90 && node != 91 {
                let len = 1 + (state >> 20) as usize % 12;
                out.extend(std::iter::repeat_n(node, len));
            }
        }
        out.truncate(n);
        out
    };
    for file in 0..20 {
        let mut bmus = noise(1000);
        if file == 7 {
            bmus[500..=510].fill(90);
            bmus[511..=520].fill(91);
        }
        index.add_file(file, &bmus);
    }
    let result = search(&index, &map, &query(&[90, 91], 0.0)).unwrap();
    assert_eq!(result.segments, vec![seg(7, 500, 520)]);
    assert_eq!(result.files, 1);
}

#[test]
fn errors() {
    let map = line_map(&[0.0, 1.0, 2.0]);
    let index = Index::new(3);
    let err = |q: Query| search(&index, &map, &q).unwrap_err();
    let bad = |keys: &[u32], t: f32| Query::new(keys.to_vec(), t, None).unwrap_err();
    assert_eq!(bad(&[], 0.0), SearchError::NoKeys);
    assert_eq!(
        bad(&[0; MAX_KEYS + 1], 0.0),
        SearchError::TooManyKeys {
            count: MAX_KEYS + 1,
            max: MAX_KEYS
        }
    );
    assert!(search(&index, &map, &query(&[0; MAX_KEYS], 0.0)).is_ok());
    assert!(matches!(bad(&[0], -0.5), SearchError::BadThreshold(t) if t == -0.5));
    assert!(matches!(bad(&[0], f32::NAN), SearchError::BadThreshold(t) if t.is_nan()));
    assert!(matches!(
        bad(&[0], f32::INFINITY),
        SearchError::BadThreshold(_)
    ));
    assert_eq!(check_threshold(1e30), Ok(1e30));
    let unknown = err(query(&[1, 3], 0.0));
    assert_eq!(unknown, SearchError::UnknownNode { node: 3, nodes: 3 });
    let text = unknown.to_string();
    assert!(text.contains('3') && text.contains("3 nodes"), "{text}");
    assert_eq!(
        search(&Index::new(4), &map, &query(&[0], 0.0)).unwrap_err(),
        SearchError::NodeCountMismatch { map: 3, index: 4 }
    );
}

/// Steps 1–5 read literally: every run checked against every run, no shared helpers.
fn brute_force(
    files: &[(FileId, Vec<u32>)],
    map: &Map,
    keys: &[u32],
    threshold: f32,
    max_frames: Option<u32>,
) -> (Vec<Segment>, usize) {
    let mut table: Vec<(u32, FileId, u32, u32)> = Vec::new(); // (node, file, start, end)
    for (file, bmus) in files {
        let mut f = 0;
        while f < bmus.len() {
            let mut g = f;
            while g + 1 < bmus.len() && bmus[g + 1] == bmus[f] {
                g += 1;
            }
            table.push((bmus[f], *file, f as u32, g as u32));
            f = g + 1;
        }
    }
    let mut collapsed: Vec<u32> = Vec::new();
    for &k in keys {
        if collapsed.last() != Some(&k) {
            collapsed.push(k);
        }
    }
    let in_set = |key: u32, node: u32| {
        let a = &map.nodes[key as usize * map.dim..(key as usize + 1) * map.dim];
        let b = &map.nodes[node as usize * map.dim..(node as usize + 1) * map.dim];
        let d: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
        node == key || d.sqrt() <= threshold
    };
    let entries = |key: u32| -> Vec<(FileId, u32, u32)> {
        table
            .iter()
            .filter(|e| in_set(key, e.0))
            .map(|e| (e.1, e.2, e.3))
            .collect()
    };
    let mut list = entries(collapsed[0]);
    for &key in &collapsed[1..] {
        let e_i = entries(key);
        let mut next = Vec::new();
        for &(file, start, end) in &list {
            let mut best: Option<u32> = None;
            for &(f2, _, e2) in &e_i {
                if f2 == file && e2 > end && best.is_none_or(|b| e2 < b) {
                    best = Some(e2);
                }
            }
            if let Some(e2) = best {
                next.push((file, start, e2));
            }
        }
        list = next;
    }
    let mut out: Vec<Segment> = Vec::new();
    for &(file, start, end) in &list {
        let shortest = list
            .iter()
            .all(|&(f2, s2, e2)| !(f2 == file && e2 == end && s2 > start));
        let fits = max_frames.is_none_or(|m| (end - start + 1) as u64 <= m as u64);
        if shortest && fits && !out.contains(&seg(file, start, end)) {
            out.push(seg(file, start, end));
        }
    }
    out.sort();
    let mut names: Vec<FileId> = out.iter().map(|s| s.file).collect();
    names.sort();
    names.dedup();
    (out, names.len())
}

type Case = (Map, Vec<(FileId, Vec<u32>)>, Vec<u32>, f32, Option<u32>);

fn case() -> impl Strategy<Value = Case> {
    (1usize..5, 1usize..5, 1usize..3).prop_flat_map(|(nx, ny, dim)| {
        let n = nx * ny;
        (
            prop::collection::vec(0u8..4, n * dim).prop_map(move |v| Map {
                nx,
                ny,
                dim,
                nodes: v.into_iter().map(f32::from).collect(),
            }),
            prop::collection::vec((0u32..8, prop::collection::vec(0..n as u32, 0..40)), 0..6),
            prop::collection::vec(0..n as u32, 1..5),
            prop::sample::select(vec![0.0f32, 0.5, 1.0, 1.5, 2.0, 3.0]),
            prop::option::of(1u32..30),
        )
    })
}

proptest! {
    #[test]
    fn search_matches_brute_force((map, files, keys, t, max_frames) in case()) {
        let mut index = Index::new(map.len());
        // Junk that must be replaced or removed before searching.
        index.add_file(100, &[0; 7]);
        for (file, _) in &files {
            index.add_file(*file, &[0, 0, 0]);
        }
        let mut kept: BTreeMap<FileId, Vec<u32>> = BTreeMap::new();
        for (file, bmus) in &files {
            index.add_track(*file, bmus, &rank::path_lengths(&map, bmus));
            kept.insert(*file, bmus.clone());
        }
        prop_assert!(index.remove_file(100));
        let paths: BTreeMap<FileId, Vec<f32>> =
            kept.iter().map(|(f, b)| (*f, rank::path_lengths(&map, b))).collect();
        let kept: Vec<(FileId, Vec<u32>)> = kept.into_iter().collect();
        prop_assert_eq!(index.files(), kept.iter().filter(|f| !f.1.is_empty()).count());
        let mut loaded = Index::from_runs(map.len(), index.iter());
        loaded.set_paths(|f| paths.get(&f).map(Vec::as_slice));
        prop_assert_eq!(&loaded, &index);

        let q = Query::new(keys.clone(), t, max_frames).unwrap();
        let got = search(&index, &map, &q).unwrap();
        let (segments, n_files) = brute_force(&kept, &map, &keys, t, max_frames);
        prop_assert_eq!(&got.segments, &segments);
        prop_assert_eq!(got.files, n_files);

        // Each found segment carries the nodes and paths of its first and last frame, and
        // a one- or two-key score made from them is the score read from its take.
        let found = run_found(&index, &Plan::new(&map, q).unwrap()).unwrap();
        let found_segments: Vec<Segment> = found.found.iter().map(|f| f.segment).collect();
        prop_assert_eq!(&found_segments, &segments);
        let scorer = rank::Scorer::new(&map, rank::unit(&map), &keys);
        let bmus: BTreeMap<FileId, &Vec<u32>> = kept.iter().map(|(f, b)| (*f, b)).collect();
        for f in &found.found {
            let s = f.segment;
            let (nodes, path) = (bmus[&s.file], &paths[&s.file]);
            prop_assert_eq!(f.first, End { node: nodes[s.start as usize], path: path[s.start as usize] });
            prop_assert_eq!(f.last, End { node: nodes[s.end as usize], path: path[s.end as usize] });
            let track = rank::Track { nodes, path };
            match scorer.score_found(f) {
                Some(score) => prop_assert_eq!(score, scorer.score(track, s.start, s.end)),
                None => prop_assert!(scorer.keys() > 2),
            }
        }
    }
}
