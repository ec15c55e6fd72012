use super::build::{self, TrainSpec};
use super::*;
use crate::fit;
use crate::index::Query;
use crate::narrow::Narrow;
use crate::rank;
use crate::rank::{Order, Scorer};
use crate::similar::LikeParams;
use crate::synth::{self, Action, Clip as SynthClip, Rig, TakeSpec};
use crate::{bvh, pose};

/// Posture vectors of a few synthetic takes of every action, by id.
fn takes() -> Vec<(FileId, Vec<f32>)> {
    let plans: [&[(Action, usize)]; 6] = [
        &[(Action::Stand, 60), (Action::Walk, 90)],
        &[(Action::Walk, 120), (Action::Run, 60)],
        &[(Action::Sit, 90), (Action::Stand, 40)],
        &[(Action::Reach, 80), (Action::Kick, 80)],
        &[(Action::Lie, 70), (Action::Wave, 90)],
        &[(Action::Walk, 60), (Action::Unique, 50), (Action::Walk, 60)],
    ];
    plans
        .iter()
        .enumerate()
        .map(|(i, clips)| {
            let spec = TakeSpec {
                seed: i as u64,
                ..TakeSpec::new(
                    Rig::all()[i % 4],
                    clips
                        .iter()
                        .map(|&(action, frames)| SynthClip { action, frames })
                        .collect(),
                )
            };
            let motion = bvh::parse(synth::take(&spec).as_bytes()).unwrap();
            (i as FileId * 3, pose::posture_vectors(&motion).unwrap())
        })
        .collect()
}

fn stored(takes: &[(FileId, Vec<f32>)]) -> Vec<(FileId, &[f32])> {
    takes.iter().map(|(i, v)| (*i, v.as_slice())).collect()
}

fn built(takes: &[(FileId, Vec<f32>)]) -> build::Built {
    let refs: Vec<(FileId, &[f32])> = takes.iter().map(|(i, v)| (*i, v.as_slice())).collect();
    let spec = TrainSpec {
        epochs: Some(20),
        ..TrainSpec::default()
    };
    build::build(pose::DIM, &refs.as_slice(), None, &spec, 7).unwrap()
}

#[test]
fn a_built_generation_maps_every_frame_and_indexes_every_take() {
    let takes = takes();
    let b = built(&takes);
    let g = &b.generation;
    assert_eq!(g.id(), 7);
    assert!(!b.samples.is_empty());
    for (id, v) in &takes {
        let nodes = g.nodes_of(*id).expect("every take is mapped");
        assert_eq!(nodes.len(), v.len() / pose::DIM);
        assert_eq!(&nodes[..], &g.searcher().bmus(v)[..]);
    }
    let frames: usize = takes.iter().map(|(_, v)| v.len() / pose::DIM).sum();
    assert_eq!(g.frame_counts().iter().sum::<u64>(), frames as u64);
    assert_eq!(g.index().files(), takes.len());
}

/// The generation's search is the paper's steps ([`index::run`]), narrowed, then the
/// [`Scorer`] and [`rank::best`]: checked against those primitives called by hand.
#[test]
fn search_is_the_papers_steps_narrowed_scored_and_ranked() {
    let takes = takes();
    let g = built(&takes).generation;
    let (id, _) = takes[1];
    for threshold in [0.0, g.t_step(), 2.0 * g.t_step()] {
        let query = across_the_second_take(&g, &takes, threshold);
        let allow = |f: FileId| f != 6;
        let ranking = Ranking {
            fit_on: FitOn::Model,
            ..Ranking::new(Order::Rank, 5)
        };
        let none: &[(FileId, &[f32])] = &[];
        let answer = g
            .search_keys(
                query.clone(),
                &[],
                false,
                &ranking,
                &Narrow::takes(&allow),
                &none,
            )
            .unwrap();
        let mut segments = index::search(g.index(), g.map(), &query).unwrap().segments;
        segments.retain(|s| allow(s.file));
        let mut scored =
            Scorer::new(g.map(), g.unit(), query.keys()).score_all(&segments, |f| g.track(f));
        rank::best(&mut scored, Order::Rank, 5);
        assert_eq!(answer.total, segments.len());
        assert_eq!(answer.files, index::distinct_files(&segments));
        let expect: Vec<(FileId, u32, u32, f32)> = scored
            .iter()
            .map(|c| (c.segment.file, c.segment.start, c.segment.end, c.score))
            .collect();
        let got: Vec<(FileId, u32, u32, f32)> = answer
            .hits
            .iter()
            .map(|h| (h.file, h.start, h.end, h.score))
            .collect();
        assert_eq!(got, expect);
        assert!(answer.hits.iter().any(|h| h.file == id), "own take found");
        assert!(answer.hits.iter().all(|h| h.file != 6 && !h.mirrored));
    }
}

#[test]
fn takes_added_and_removed_leave_the_same_generation_as_a_fresh_one() {
    let takes = takes();
    let full = built(&takes).generation;
    let mut g = full.clone();
    let (a, b) = (takes[0].0, takes[4].0);
    let (na, nb) = (
        g.nodes_of(a).unwrap().clone(),
        g.nodes_of(b).unwrap().clone(),
    );
    g.remove_take(a);
    g.remove_take(b);
    assert!(g.nodes_of(a).is_none() && g.track(b).is_none());
    assert_eq!(g.index().files(), takes.len() - 2);
    g.add_take(b, nb);
    g.add_take(a, na.clone());
    // Replacing a take's nodes leaves one copy of its runs.
    g.add_take(a, na);
    let runs = |g: &Generation| {
        let mut r: Vec<_> = g.index().iter().collect();
        r.sort_by_key(|(n, run)| (*n, run.file, run.start));
        r
    };
    assert_eq!(runs(&g), runs(&full));
    assert_eq!(g.frame_counts(), full.frame_counts());
    assert_eq!(g.track(a).unwrap().path, full.track(a).unwrap().path);
}

#[test]
fn locate_and_expand_name_what_is_out_of_range() {
    let takes = takes();
    let g = built(&takes).generation;
    let (id, v) = &takes[2];
    let frames = (v.len() / pose::DIM) as u32;
    let at = g.locate(*id, 5).unwrap();
    assert_eq!(at.node, g.nodes_of(*id).unwrap()[5]);
    assert_eq!(g.map().id(at.x, at.y), at.node as usize);
    assert_eq!(
        g.locate(*id, frames),
        Err(QueryError::FrameOutOfRange {
            frame: frames,
            frames
        })
    );
    assert_eq!(g.locate(999, 0), Err(QueryError::NotMapped(999)));
    let nodes = g.map().len() as u32;
    assert!(matches!(
        g.expand(nodes, 0.0),
        Err(QueryError::UnknownNode { node, .. }) if node == nodes
    ));
    assert_eq!(g.expand(at.node, 0.0).unwrap(), vec![at.node]);
    let q = Query::new(vec![nodes + 3], 0.0, None).unwrap();
    assert!(matches!(
        g.plan(q, false),
        Err(QueryError::UnknownNode { .. })
    ));
}

#[test]
fn a_clip_finds_its_own_take_first_and_needs_its_vectors() {
    let takes = takes();
    let g = built(&takes).generation;
    let stored: Vec<(FileId, &[f32])> = takes.iter().map(|(i, v)| (*i, v.as_slice())).collect();
    let params = LikeParams::default();
    let (id, _) = takes[5];
    // The planted unique motion: frames 60..=109 of take 5.
    let clip = Clip {
        file: id,
        start: 62,
        end: 105,
    };
    let answer = g
        .search_like(
            clip,
            &params,
            &Narrow::all(),
            &stored.as_slice(),
            Order::Rank,
            5,
        )
        .unwrap();
    let first = &answer.hits[0];
    assert_eq!(first.file, id);
    assert!(first.start <= 70 && first.end >= 95, "{first:?}");
    // The clip's own vectors are missing: an error, not an answer ranked on nothing.
    let without: Vec<(FileId, &[f32])> = stored.iter().copied().filter(|t| t.0 != id).collect();
    assert_eq!(
        g.search_like(
            clip,
            &params,
            &Narrow::all(),
            &without.as_slice(),
            Order::Rank,
            5
        ),
        Err(QueryError::ClipVectorsMissing)
    );
    let long = Clip {
        end: 10_000,
        ..clip
    };
    assert!(matches!(
        g.plan_like(long, &params),
        Err(QueryError::ClipOutOfRange { end: 10_000, .. })
    ));
}

#[test]
fn a_mirror_search_marks_what_only_the_mirrored_keys_find() {
    let takes = takes();
    let g = built(&takes).generation;
    let (id, _) = takes[3];
    let nodes = g.nodes_of(id).unwrap().clone();
    // The right-leg kick's keys; its mirror (a left kick) is in no take, so whatever the
    // mirrored keys add is flagged and every plain hit is not.
    let query = Query::new(vec![nodes[100], nodes[120]], 0.0, None).unwrap();
    let ranking = Ranking::new(Order::Rank, usize::MAX);
    let stored = stored(&takes);
    let v = &stored.as_slice();
    let plain = g
        .search_keys(query.clone(), &[], false, &ranking, &Narrow::all(), v)
        .unwrap();
    let both = g
        .search_keys(query, &[], true, &ranking, &Narrow::all(), v)
        .unwrap();
    let key = |h: &Hit| (h.file, h.start, h.end);
    let plain_set: std::collections::BTreeSet<_> = plain.hits.iter().map(key).collect();
    for h in &both.hits {
        assert_eq!(h.mirrored, !plain_set.contains(&key(h)), "{h:?}");
    }
    assert_eq!(
        both.hits.iter().filter(|h| !h.mirrored).count(),
        plain.hits.len()
    );
    assert!(both.total >= plain.total);
}

/// Ranked on the stored frames, every hit's fit is the best monotone assignment of the keys'
/// postures to its own frames, its score the mean fit plus the detour, hits best first; and a
/// frame key carries that frame's posture, so its own take fits it exactly.
#[test]
fn frame_keys_rank_by_the_segments_own_frames() {
    let takes = takes();
    let g = built(&takes).generation;
    let stored = stored(&takes);
    let (id, vectors) = &takes[1];
    let nodes = g.nodes_of(*id).unwrap().clone();
    let (fa, fb) = (20usize, 140usize);
    let posture = |f: usize| vectors[f * pose::DIM..(f + 1) * pose::DIM].to_vec();
    let query = Query::new(vec![nodes[fa], nodes[fb]], g.t_step(), None).unwrap();
    let keys = [Some(posture(fa)), Some(posture(fb))];
    let ranking = Ranking::new(Order::Rank, 20);
    let answer = g
        .search_keys(
            query.clone(),
            &keys,
            false,
            &ranking,
            &Narrow::all(),
            &stored.as_slice(),
        )
        .unwrap();
    assert!(!answer.hits.is_empty());
    let unit = g.unit();
    for h in &answer.hits {
        let take = &stored.iter().find(|t| t.0 == h.file).unwrap().1;
        let frames = &take[h.start as usize * pose::DIM..(h.end as usize + 1) * pose::DIM];
        let want: Vec<f32> = fit::frame_fit(
            &[&keys[0].clone().unwrap(), &keys[1].clone().unwrap()],
            frames,
            pose::DIM,
        )
        .into_iter()
        .map(|d| d / unit)
        .collect();
        assert_eq!(h.fit, want, "{h:?}");
        let score = (h.fit[0] + h.fit[1]) / 2.0 + rank::DETOUR_WEIGHT * h.detour;
        assert!((h.score - score).abs() < 1e-5, "{h:?}");
    }
    assert!(answer.hits.windows(2).all(|w| w[0].score <= w[1].score));
    // The own take holds both key frames: its segment through them fits them exactly.
    let own = answer
        .hits
        .iter()
        .find(|h| h.file == *id && h.start as usize <= fa && h.end as usize >= fb);
    if let Some(own) = own {
        assert!(own.fit.iter().all(|&d| d < 1e-5), "{own:?}");
        assert_eq!(answer.hits[0].fit, own.fit, "the exact fit ranks first");
    }
    // Without their vectors the kept segments score infinity (none is silently ranked on
    // nothing), and a posture of another dimension is refused.
    let none: &[(FileId, &[f32])] = &[];
    let blind = g
        .search_keys(query.clone(), &keys, false, &ranking, &Narrow::all(), &none)
        .unwrap();
    assert!(
        blind
            .hits
            .iter()
            .all(|h| h.score.is_infinite() && h.fit.is_empty())
    );
    let short = [Some(vec![0.0; 3]), None];
    assert!(matches!(
        g.plan_with(query, false, &short),
        Err(QueryError::BadPosture { len: 3, .. })
    ));
}

/// A segment filter ([`Narrow::segment`]) is applied inside the search: the
/// count, the distinct takes and the best `limit` are those of the segments it passes.
#[test]
fn a_segment_filter_narrows_before_the_count_and_the_limit() {
    let takes = takes();
    let g = built(&takes).generation;
    let query = across_the_second_take(&g, &takes, 2.0 * g.t_step());
    let all = |_: FileId| true;
    let stored = stored(&takes);
    let stored = stored.as_slice();
    let ranking = Ranking::new(Order::Rank, 3);
    let plain = g.search_keys(
        query.clone(),
        &[],
        true,
        &Ranking::new(Order::Rank, 10_000),
        &Narrow::all(),
        &stored,
    );
    let plain = plain.unwrap();
    assert!(plain.total >= 2, "{plain:?}");
    let long = |s: &index::Segment| s.end - s.start >= 40;
    let want: Vec<&Hit> = plain
        .hits
        .iter()
        .filter(|h| h.end - h.start >= 40)
        .collect();
    let planned = g.plan(query, true).unwrap();
    let narrow = Narrow {
        take: &all,
        segment: Some(&long),
    };
    let narrowed = g
        .search(&planned, &ranking, &narrow)
        .unwrap()
        .rerank(&stored);
    assert_eq!(narrowed.total, want.len());
    let got: Vec<(FileId, u32, u32)> = narrowed
        .hits
        .iter()
        .map(|h| (h.file, h.start, h.end))
        .collect();
    let expect: Vec<(FileId, u32, u32)> = want
        .iter()
        .take(3)
        .map(|h| (h.file, h.start, h.end))
        .collect();
    assert_eq!(got, expect);
    assert!(
        narrowed.total < plain.total,
        "the filter passes everything: {plain:?}"
    );
}

/// The re-ranking's fits are the same read in two halves at once as in one pass, for plain
/// and mirrored candidates, and a candidate whose frames the store lacks has none either way.
#[test]
fn fits_read_in_two_halves_are_the_fits_read_in_one() {
    let takes = takes();
    let g = built(&takes).generation;
    let query = across_the_second_take(&g, &takes, 2.0 * g.t_step());
    let planned = g.plan(query, true).unwrap();
    let candidates = g
        .search(&planned, &Ranking::new(Order::Rank, 50), &Narrow::all())
        .unwrap();
    // All but the first take's vectors: its candidates have no fit.
    let stored = stored(&takes);
    let partial = &stored[1..];
    for vectors in [stored.as_slice(), partial] {
        let one = candidates.fit_frames_from(&vectors, u64::MAX);
        let two = candidates.fit_frames_from(&vectors, 0);
        assert!(one.len() >= 2, "{one:?}");
        assert_eq!(one, two);
        assert!(one.iter().any(Option::is_some));
    }
    let lacking = candidates.fit_frames_from(&partial, 0);
    assert!(lacking.iter().any(Option::is_none), "{lacking:?}");
}

/// Two keys, the nodes of frames 10 and 150 of the second take, at `threshold`.
fn across_the_second_take(g: &Generation, takes: &[(FileId, Vec<f32>)], threshold: f32) -> Query {
    let nodes = g.nodes_of(takes[1].0).unwrap();
    Query::new(vec![nodes[10], nodes[150]], threshold, None).unwrap()
}
