//! The paper's key search on a [`Generation`], ranked on the segments' own frames.
//!
//! A key is a node and a posture. The node (the one a user clicked, or the one a chosen
//! frame maps to) gives its expanded node set and so the segments, by the paper's steps
//! ([`crate::index`]). The posture (the node's model vector for a node key, the chosen
//! frame's own stored vector for a frame key) is what the ranking measures: in two phases,
//! so that a server reads stored vectors outside its lock:
//! 1. [`Generation::search`]: the segments its [`Narrow`] lets through, each with the model score
//!    of [`Scorer`] (key fit on the visited nodes' model vectors, and the detour), the best
//!    [`Ranking::pool`] of them kept;
//! 2. [`KeyCandidates::rerank`]: each kept segment's key fit measured again on its own frames
//!    ([`fit::frame_fit`], read from [`StoredVectors`]), the score its mean plus the weighted
//!    detour, and the best [`Ranking::limit`] returned, each with its parts.

use super::query::{FitOn, Ranking};
use super::{Answer, Generation, Hit, QueryError, Span, StoredVectors};
use crate::fit;
use crate::index::{self, FileId, Found, Plan, Query, Segment};
use crate::mirror::{self, MirrorPlan};
use crate::narrow::Narrow;
use crate::rank::{self, Order, Parts, Scorer};

/// A key search planned on one generation: its keys' expansions (worked out once, so a
/// server can weigh the search with [`Planned::work`] before running it) and postures.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    generation: u64,
    kind: Kind,
    /// Per collapsed key, the posture the ranking measures.
    postures: Vec<Vec<f32>>,
}

#[derive(Debug, Clone, PartialEq)]
enum Kind {
    Plain(Plan),
    /// With the mirrored keys' postures.
    Mirror(MirrorPlan, Vec<Vec<f32>>),
}

impl Planned {
    /// The generation the plan is for.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The query planned.
    pub fn query(&self) -> &Query {
        match &self.kind {
            Kind::Plain(p) => p.query(),
            Kind::Mirror(m, _) => m.plain.query(),
        }
    }

    /// The index runs the search visits (a mirror search's mirrored keys included).
    pub fn work(&self, g: &Generation) -> u64 {
        match &self.kind {
            Kind::Plain(p) => p.work(g.index()),
            Kind::Mirror(m, _) => m.work(g.index()),
        }
    }
}

/// A segment with its score (first on the model, then on its frames): what an answer is
/// ordered by. The first phase orders these alone (small, for answers of hundreds of
/// thousands) before it keeps the pool.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Scored {
    segment: Segment,
    score: f32,
    mirrored: bool,
}

/// A segment kept for the re-ranking, with its score's parts.
#[derive(Debug, Clone, PartialEq)]
struct Candidate {
    scored: Scored,
    parts: Parts,
}

/// The kept segments' fits on their own frames ([`KeyCandidates::frame_fits`]); `None` when
/// the ranking reads no frames.
#[derive(Debug)]
pub struct FrameFits(Option<Vec<Option<Vec<f32>>>>);

/// A key search's answer before its segments are ranked on their frames.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyCandidates {
    generation: u64,
    files: usize,
    total: usize,
    expanded: Vec<Vec<u32>>,
    ranking: Ranking,
    unit: f32,
    dim: usize,
    postures: Vec<Vec<f32>>,
    twin_postures: Vec<Vec<f32>>,
    kept: Vec<Candidate>,
}

/// Postures per collapsed key: consecutive equal keys collapse (as the search's node sets
/// do), each keeping its first posture; a key without one takes its node's model vector.
fn collapsed_postures(
    g: &Generation,
    keys: &[u32],
    postures: &[Option<Vec<f32>>],
) -> Vec<Vec<f32>> {
    let mut out = Vec::with_capacity(keys.len());
    let mut prev = None;
    for (i, &k) in keys.iter().enumerate() {
        if prev == Some(k) {
            continue;
        }
        prev = Some(k);
        let posture = postures.get(i).cloned().flatten();
        out.push(posture.unwrap_or_else(|| g.map().node(k as usize).to_vec()));
    }
    out
}

impl Generation {
    /// Plans `query` with node keys (each key's posture its node's model vector); `mirror`
    /// also searches the left-right mirrored keys ([`crate::mirror`]).
    pub fn plan(&self, query: Query, mirror: bool) -> Result<Planned, QueryError> {
        self.plan_with(query, mirror, &[])
    }

    /// [`Generation::plan`] with the keys' postures: `postures[i]` for key `i` (a frame
    /// key's stored vector, of the map's dimension), `None` or missing for a node key.
    pub fn plan_with(
        &self,
        query: Query,
        mirror: bool,
        postures: &[Option<Vec<f32>>],
    ) -> Result<Planned, QueryError> {
        for &k in query.keys() {
            self.check_node(k)?;
        }
        if let Some(p) = postures
            .iter()
            .flatten()
            .find(|p| p.len() != self.map().dim)
        {
            return Err(QueryError::BadPosture {
                len: p.len(),
                dim: self.map().dim,
            });
        }
        let collapsed = collapsed_postures(self, query.keys(), postures);
        let kind = if mirror {
            let twin = collapsed.iter().map(|p| mirror::mirror_vector(p)).collect();
            Kind::Mirror(MirrorPlan::new(self.map(), query)?, twin)
        } else {
            Kind::Plain(Plan::new(self.map(), query)?)
        };
        Ok(Planned {
            generation: self.id(),
            kind,
            postures: collapsed,
        })
    }

    /// Runs a search planned on this generation: the paper's steps 1–5, the segments of
    /// segments `narrow` lets through (takes asked once each, then segments; before the
    /// scoring and the limit), each with its model score (a segment only
    /// the mirrored keys find is scored against them and marked), and the best
    /// `ranking.pool` kept for [`KeyCandidates::rerank`].
    pub fn search(
        &self,
        planned: &Planned,
        ranking: &Ranking,
        narrow: &Narrow,
    ) -> Result<KeyCandidates, QueryError> {
        let (mut found, mut only, expanded, twin_keys, twin_postures) = match &planned.kind {
            Kind::Mirror(plan, twin) => {
                let m = mirror::run_mirrored(self.index(), plan)?;
                let (mut plain, mut only) = (Vec::with_capacity(m.found.len()), Vec::new());
                for (f, &o) in m.found.iter().zip(&m.mirrored) {
                    if o { only.push(*f) } else { plain.push(*f) }
                }
                (plain, only, m.expanded, m.keys, twin.clone())
            }
            Kind::Plain(plan) => {
                let r = index::run_found(self.index(), plan)?;
                (r.found, Vec::new(), r.expanded, Vec::new(), Vec::new())
            }
        };
        narrow.retain(&mut found);
        narrow.retain(&mut only);
        let files = distinct_files(&found, &only);
        let total = found.len() + only.len();
        if ranking.order == Order::File && only.is_empty() {
            // Already in file order: only the returned ones need a score.
            found.truncate(ranking.limit);
        }
        let scorer = |keys: &[u32]| {
            Scorer::with_weight(self.map(), self.unit(), keys, ranking.detour_weight)
        };
        let plain = scorer(planned.query().keys());
        let twin = (!only.is_empty()).then(|| scorer(&twin_keys));
        let mut scored = self.scored(&plain, &found, false);
        if let Some(twin) = &twin {
            scored.extend(self.scored(twin, &only, true));
        }
        keep_best(&mut scored, ranking);
        let mut kept: Vec<Candidate> = scored
            .into_iter()
            .map(|scored| Candidate {
                scored,
                parts: Parts::default(),
            })
            .collect();
        self.with_parts(&mut kept, &plain, twin.as_ref());
        Ok(KeyCandidates {
            generation: self.id(),
            files,
            total,
            expanded,
            ranking: *ranking,
            unit: self.unit(),
            dim: self.map().dim,
            postures: planned.postures.clone(),
            twin_postures,
            kept,
        })
    }

    /// The segments with their model scores, in their order; their parts are left for
    /// [`Generation::with_parts`] to fill in for the kept ones. With one or two keys a score
    /// comes from the segment's ends ([`Scorer::score_found`]), so thousands of segments in
    /// as many takes cost no read of a take; with a middle key each segment's frames are read
    /// from its take, a large answer in two halves at once ([`in_two`]; mostly cache misses).
    fn scored(&self, scorer: &Scorer, found: &[Found], mirrored: bool) -> Vec<Scored> {
        let candidate = |found: &Found, score| Scored {
            segment: found.segment,
            score,
            mirrored,
        };
        if scorer.keys() <= 2 {
            return found
                .iter()
                .map(|f| candidate(f, scorer.score_found(f).unwrap_or(f32::INFINITY)))
                .collect();
        }
        let score = |fit: &mut Vec<f32>, f: &Found| {
            let s = f.segment;
            let score = self
                .track(s.file)
                .map_or(f32::INFINITY, |t| scorer.score_with(t, s.start, s.end, fit));
            candidate(f, score)
        };
        let all = |part: &[Found], _: usize| {
            let mut fit = Vec::new();
            part.iter().map(|f| score(&mut fit, f)).collect()
        };
        if found.len() < PARALLEL_SCORING {
            return all(found, 0);
        }
        in_two(found, found.len() / 2, all)
    }

    /// Fills in the score parts of the kept candidates (each with the scorer of its keys).
    fn with_parts(&self, kept: &mut [Candidate], plain: &Scorer, twin: Option<&Scorer>) {
        for c in kept {
            let (c, parts) = (c.scored, &mut c.parts);
            let scorer = match (c.mirrored, twin) {
                (true, Some(t)) => t,
                _ => plain,
            };
            *parts = self
                .track(c.segment.file)
                .and_then(|t| scorer.parts(t, c.segment.start, c.segment.end))
                .unwrap_or_default();
        }
    }

    /// The whole key search in one call (plan, run, re-rank on `vectors`), for callers that
    /// hold no lock.
    pub fn search_keys(
        &self,
        query: Query,
        postures: &[Option<Vec<f32>>],
        mirror: bool,
        ranking: &Ranking,
        narrow: &Narrow,
        vectors: &dyn StoredVectors,
    ) -> Result<Answer, QueryError> {
        let planned = self.plan_with(query, mirror, postures)?;
        Ok(self.search(&planned, ranking, narrow)?.rerank(vectors))
    }
}

/// Orders candidates by their (model) score, ties by segment, or by segment alone.
fn order_by(kept: &mut [Candidate], order: Order) {
    let cmp = comparator(order);
    kept.sort_by(|a, b| cmp(&a.scored, &b.scored));
}

/// The order of [`order_by`].
fn comparator(order: Order) -> fn(&Scored, &Scored) -> std::cmp::Ordering {
    match order {
        Order::Rank => |a, b| {
            a.score
                .total_cmp(&b.score)
                .then_with(|| a.segment.cmp(&b.segment))
        },
        Order::File => |a, b| a.segment.cmp(&b.segment),
    }
}

/// `f(part, offset)` over `items[..mid]` here and `items[mid..]` on a scoped thread at once,
/// the results in order. A search splits its work this way rather than on the rayon pool,
/// which runs the background work (a retrain may hold it for seconds) at a lower priority.
fn in_two<I: Sync, T: Send>(
    items: &[I],
    mid: usize,
    f: impl Fn(&[I], usize) -> Vec<T> + Sync,
) -> Vec<T> {
    let mid = mid.clamp(1, items.len().max(1));
    let (left, right) = items.split_at(mid.min(items.len()));
    std::thread::scope(|scope| {
        let other = scope.spawn(|| f(right, mid));
        let mut out = f(left, 0);
        out.extend(
            other
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e)),
        );
        out
    })
}

/// Frames of the kept candidates from which their fits are measured in two halves at once
/// ([`KeyCandidates::fit_frames`]): about a millisecond of reading and measuring.
const PARALLEL_FIT_FRAMES: u64 = 4096;

/// Segments from which an answer with a middle key is scored in two halves at once
/// ([`Generation::scored`]).
const PARALLEL_SCORING: usize = 4096;

/// Keeps what the re-ranking needs: in rank order the best `pool` (at least `limit`) when
/// it measures frames, else the best `limit`; in file order the first `limit`.
fn keep_best(kept: &mut Vec<Scored>, ranking: &Ranking) {
    let keep = match (ranking.order, ranking.fit_on) {
        (Order::Rank, FitOn::Frames) => ranking.pool.max(ranking.limit),
        _ => ranking.limit,
    };
    // Only the kept ones need their order: the rest is partitioned off first (the order is
    // total, ties broken by the segment, so this keeps what a whole sort would).
    if kept.len() > keep && keep > 0 {
        let cmp = comparator(ranking.order);
        kept.select_nth_unstable_by(keep - 1, cmp);
    }
    kept.truncate(keep);
    kept.sort_by(comparator(ranking.order));
}

impl KeyCandidates {
    /// The answer ranked on the model vectors alone ([`FitOn::Model`]): what a server gives
    /// when its stored vectors cannot be read.
    pub fn on_model(mut self) -> Answer {
        self.ranking.fit_on = FitOn::Model;
        let none: &[(FileId, &[f32])] = &[];
        self.rerank(&none)
    }

    /// Whether [`KeyCandidates::rerank`] reads stored vectors.
    pub fn needs_vectors(&self) -> bool {
        self.ranking.fit_on == FitOn::Frames && !self.kept.is_empty()
    }

    /// The kept segments' key fits measured on their own frames, read from `vectors` in one
    /// visit (a segment whose frames are missing scores `f32::INFINITY`), their scores and
    /// order made from them, and the best `limit` returned with their parts. With
    /// [`FitOn::Model`] the model parts stand and nothing is read.
    pub fn rerank(self, vectors: &dyn StoredVectors) -> Answer {
        let fits = self.frame_fits(vectors);
        self.apply(fits)
    }

    /// The first half of [`KeyCandidates::rerank`]: every kept segment's key fits on its own
    /// frames read from `vectors` (`None` where they are missing), changing nothing, so that
    /// a caller whose read failed can still answer [`KeyCandidates::on_model`].
    pub fn frame_fits(&self, vectors: &dyn StoredVectors) -> FrameFits {
        if !self.needs_vectors() {
            return FrameFits(None);
        }
        FrameFits(Some(self.fit_frames(vectors)))
    }

    /// The second half of [`KeyCandidates::rerank`]: the fits made scores, the order made
    /// from them, and the best `limit` returned with their parts.
    pub fn apply(mut self, fits: FrameFits) -> Answer {
        if let Some(fits) = fits.0 {
            let weight = self.ranking.detour_weight;
            for (c, fit) in self.kept.iter_mut().zip(fits) {
                match fit {
                    Some(fit) => {
                        c.parts.fit = fit;
                        c.scored.score = rank::total(&c.parts.fit, c.parts.detour, weight);
                    }
                    None => {
                        c.parts.fit.clear();
                        c.scored.score = f32::INFINITY;
                    }
                }
            }
            order_by(&mut self.kept, self.ranking.order);
        }
        self.kept.truncate(self.ranking.limit);
        let hits = self
            .kept
            .into_iter()
            .map(|c| Hit {
                file: c.scored.segment.file,
                start: c.scored.segment.start,
                end: c.scored.segment.end,
                score: c.scored.score,
                mirrored: c.scored.mirrored,
                fit: c.parts.fit,
                detour: c.parts.detour,
            })
            .collect();
        Answer {
            generation: self.generation,
            files: self.files,
            total: self.total,
            hits,
            expanded: self.expanded,
        }
    }

    /// Every kept segment's fit on its frames, in units of d̃ (`None` where they are missing).
    /// Candidates of many frames (idle runs, long segments between keys) are read and measured
    /// in two halves at once ([`in_two`]).
    fn fit_frames(&self, vectors: &dyn StoredVectors) -> Vec<Option<Vec<f32>>> {
        self.fit_frames_from(vectors, PARALLEL_FIT_FRAMES)
    }

    /// [`KeyCandidates::fit_frames`] in two halves from `parallel` frames on.
    pub(super) fn fit_frames_from(
        &self,
        vectors: &dyn StoredVectors,
        parallel: u64,
    ) -> Vec<Option<Vec<f32>>> {
        let mut order: Vec<usize> = (0..self.kept.len()).collect();
        order.sort_unstable_by_key(|&i| self.kept[i].scored.segment);
        let spans: Vec<Span> = (order.iter())
            .map(|&i| self.kept[i].scored.segment.into())
            .collect();
        let (dim, unit) = (self.dim, self.unit);
        let plain: Vec<&[f32]> = self.postures.iter().map(Vec::as_slice).collect();
        let twin: Vec<&[f32]> = self.twin_postures.iter().map(Vec::as_slice).collect();
        // The fits of `spans[from..]`'s, as (index into `kept`, fit).
        let visit = |spans: &[Span], from: usize| {
            let mut out = Vec::with_capacity(spans.len());
            vectors.visit_spans(spans, dim, &mut |j, frames| {
                let i = order[from + j];
                let keys = if self.kept[i].scored.mirrored {
                    &twin
                } else {
                    &plain
                };
                let fit = fit::frame_fit(keys, frames, dim);
                out.push((i, fit.into_iter().map(|d| d / unit).collect::<Vec<f32>>()));
            });
            out
        };
        let frames: Vec<u64> = spans
            .iter()
            .scan(0u64, |sum, s| {
                *sum += u64::from(s.end - s.start) + 1;
                Some(*sum)
            })
            .collect();
        let total = frames.last().copied().unwrap_or(0);
        let found = if total < parallel || spans.len() < 2 {
            visit(&spans, 0)
        } else {
            in_two(&spans, frames.partition_point(|&f| f < total / 2), visit)
        };
        let mut fits = vec![None; self.kept.len()];
        for (i, fit) in found {
            fits[i] = Some(fit);
        }
        fits
    }
}

/// Distinct takes of two lists of segments, each grouped by take.
fn distinct_files(segments: &[Found], more: &[Found]) -> usize {
    if more.is_empty() {
        return index::distinct_files(segments);
    }
    let mut files: Vec<FileId> = segments
        .iter()
        .chain(more)
        .map(|f| f.segment.file)
        .collect();
    files.sort_unstable();
    files.dedup();
    files.len()
}
