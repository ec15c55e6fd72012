//! The chunked vectors table against the vectors it was given: whole takes, every span of
//! short takes across chunk edges, spans past a take's end, a take replaced by a shorter one,
//! and a removed take.

use super::library::{index, record};
use crate::store::{Change, Store};
use motionmap_engine::generation::Span;
use motionmap_engine::pose::DIM;

/// `frames` frames of take `id` whose every float is distinct.
fn take(id: u32, frames: usize) -> Vec<f32> {
    (0..frames * DIM)
        .map(|i| id as f32 * 100_000.0 + i as f32)
        .collect()
}

/// Every span the store yields for `spans`, as (index, frames).
fn spans_read(store: &Store, spans: &[Span]) -> Vec<(usize, Vec<f32>)> {
    let mut out = Vec::new();
    store
        .visit_vector_spans(spans, DIM, &mut |i, v| out.push((i, v.to_vec())))
        .unwrap();
    out
}

#[test]
fn chunked_vectors_read_back_whole_and_by_span() {
    let dir = super::library::dir("vectors");
    let store = Store::open(&dir.join("v.redb")).unwrap();
    // 20 frames fill a chunk: takes below, at and across its edges, and a long one.
    let lengths = [1usize, 19, 20, 21, 45, 130];
    for (id, &n) in (1u32..).zip(&lengths) {
        index(
            &store,
            &record(id, &format!("t{id}.bvh"), id as u64, n as u32),
            &take(id, n),
        );
    }
    let ids: Vec<u32> = (1..=lengths.len() as u32).collect();
    let mut streamed = Vec::new();
    store
        .visit_vectors(&ids, &mut |id, v| {
            streamed.push((id, v.to_vec()));
            true
        })
        .unwrap();
    for ((id, &n), (sid, v)) in (1u32..).zip(&lengths).zip(&streamed) {
        assert_eq!(store.vectors(id).unwrap(), take(id, n), "take {id}");
        assert_eq!((*sid, v), (id, &take(id, n)), "streamed take {id}");
    }
    // Every span of every take, and spans one frame past its end (not yielded).
    let mut spans = Vec::new();
    let mut want = Vec::new();
    for (id, &n) in (1u32..).zip(&lengths) {
        let whole = take(id, n);
        for start in 0..=n as u32 {
            for end in start..=n as u32 {
                let i = spans.len();
                spans.push(Span {
                    file: id,
                    start,
                    end,
                });
                if (end as usize) < n {
                    let (a, b) = (start as usize * DIM, (end as usize + 1) * DIM);
                    want.push((i, whole[a..b].to_vec()));
                }
            }
        }
    }
    assert_eq!(spans_read(&store, &spans), want);
    // A take replaced by a shorter one keeps none of its old chunks.
    index(&store, &record(6, "t6.bvh", 60, 25), &take(60, 25));
    assert_eq!(store.vectors(6).unwrap(), take(60, 25));
    let past = [
        Span {
            file: 6,
            start: 20,
            end: 30,
        },
        Span {
            file: 6,
            start: 24,
            end: 24,
        },
    ];
    assert_eq!(
        spans_read(&store, &past),
        vec![(1, take(60, 25)[24 * DIM..].to_vec())]
    );
    // A removed take has none.
    store.apply(&[Change::Removed(5)]).unwrap();
    assert!(store.vectors(5).unwrap().is_empty());
    assert!(
        spans_read(
            &store,
            &[Span {
                file: 5,
                start: 0,
                end: 0
            }]
        )
        .is_empty()
    );
    assert_eq!(store.vectors(4).unwrap(), take(4, 21), "the others stay");
    drop(store);
    std::fs::remove_dir_all(&dir).unwrap();
}
