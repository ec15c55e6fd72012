//! The archive's searches (issue 13): the paper's key search narrowed to some takes, scored
//! and ranked ([`motionmap_engine::rank`]), and the query by example clip
//! ([`motionmap_engine::similar`]), both answering with the same [`Found`].

use super::Archive;
use super::state::{Generation, Serving};
use crate::error::{Error, Result};
use crate::request::{Export, FileFilter, Like, Search};
use motionmap_engine::index::{self, FileId, Index, Plan, Segment};
use motionmap_engine::mirror::MirrorPlan;
use motionmap_engine::rank::{self, Order, Scored, Scorer};
use motionmap_engine::similar::{self, LikeParams};
use motionmap_engine::{mirror, pose};
use std::collections::HashMap;

/// A search answer with file paths, best first (or in file order on request).
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub generation: u64,
    /// Distinct files among all matching segments (the paper's "Choice").
    pub files: usize,
    /// Matching segments, of which `segments` are the first.
    pub total: usize,
    pub segments: Vec<FoundSegment>,
    pub expanded: Vec<Vec<u32>>,
}

/// One segment of an answer.
#[derive(Debug, Clone, PartialEq)]
pub struct FoundSegment {
    pub file: String,
    pub start: u32,
    pub end: u32,
    /// Lower is closer.
    pub score: f32,
    /// Found only through the mirrored keys of a mirror search.
    pub mirrored: bool,
}

/// A key search planned on one generation: its keys' expansions, worked out once for the
/// budget and the search.
enum Planned {
    Plain(Plan),
    Mirror(MirrorPlan),
}

impl Planned {
    /// Plans `search` on `g` (its keys checked as nodes of `g`'s map).
    fn new(g: &Generation, search: &Search) -> Result<Planned> {
        for &k in search.query.keys() {
            g.check_node(k)?;
        }
        let q = search.query.clone();
        Ok(if search.mirror {
            Planned::Mirror(MirrorPlan::new(g.map(), q)?)
        } else {
            Planned::Plain(Plan::new(g.map(), q)?)
        })
    }

    fn work(&self, idx: &Index) -> u64 {
        match self {
            Planned::Plain(p) => p.work(idx),
            Planned::Mirror(m) => m.work(idx),
        }
    }
}

impl Archive {
    /// The paper's search, narrowed, scored and ranked, within the work budget
    /// ([`super::budget`]): planned once under the read lock, weighed, then run (planned
    /// again only if a retrain swapped the generation in between).
    pub fn search(&self, search: &Search) -> Result<Found> {
        let (generation, planned, work) = {
            let s = self.serving();
            let g = s.generation_checked(search.generation)?;
            let p = Planned::new(g, search)?;
            let work = p.work(&g.index);
            (g.id(), p, work)
        };
        self.within_budget(work, &search.query, || {
            self.search_now(search, generation, planned)
        })
    }

    /// Runs a planned search on the serving generation, narrowed to the request's takes,
    /// scored, and the best `limit` returned in the request's order.
    fn search_now(&self, search: &Search, planned_on: u64, planned: Planned) -> Result<Found> {
        let s = self.serving();
        let g = s.generation_checked(search.generation)?;
        let planned = if g.id() == planned_on {
            planned
        } else {
            Planned::new(g, search)?
        };
        // A mirror search also runs the mirrored keys; a segment only they find is scored
        // against them (its path follows the mirrored keys) and marked.
        let (r, mirrored) = match &planned {
            Planned::Mirror(plan) => {
                let m = mirror::run_mirrored(&g.index, plan)?;
                let mut r = m.result;
                let (mut plain, mut only) = (Vec::with_capacity(r.segments.len()), Vec::new());
                for (seg, &o) in r.segments.iter().zip(&m.mirrored) {
                    if o { only.push(*seg) } else { plain.push(*seg) }
                }
                r.segments = plain;
                (r, Some((m.keys, narrow(only, &search.files, &s))))
            }
            Planned::Plain(plan) => (index::run(&g.index, plan)?, None),
        };
        let only: &[Segment] = mirrored.as_ref().map_or(&[], |(_, o)| o);
        let mut segments = narrow(r.segments, &search.files, &s);
        let files = distinct_files(&segments, only);
        let total = segments.len() + only.len();
        if search.order == Order::File && only.is_empty() {
            // Already in file order: only the returned ones need a score.
            segments.truncate(search.limit);
        }
        let track = |f| g.track(f);
        let mut scored =
            Scorer::new(g.map(), g.unit, search.query.keys()).score_all(&segments, track);
        if let Some((keys, only)) = &mirrored {
            scored.extend(Scorer::new(g.map(), g.unit, keys).score_all(only, track));
        }
        rank::best(&mut scored, search.order, search.limit);
        let mut segments = with_paths(&scored, &s);
        for (seg, c) in segments.iter_mut().zip(&scored) {
            seg.mirrored = only.binary_search(&c.segment).is_ok();
        }
        Ok(Found {
            generation: g.id(),
            files,
            total,
            segments,
            expanded: r.expanded,
        })
    }

    /// Query by example clip: the keys come from the clip's frames' nodes
    /// ([`similar::clip_keys`]), the paper's search with a widened T gives the candidates
    /// (narrowed), the best [`similar::LIKE_CANDIDATES`] by the key score are re-ranked by
    /// banded DTW on the stored posture vectors, and the best `limit` of those are returned.
    pub fn search_like(&self, like: &Like) -> Result<Found> {
        let params = LikeParams::default();
        let (generation, plan, work) = {
            let s = self.serving();
            let (g, nodes) = s.nodes_of(&like.clip.file, like.generation)?;
            let plan = similar::plan(g.map(), g.t_step, clip_nodes(nodes, &like.clip)?, &params)?;
            let work = plan.work(&g.index);
            (g.id(), plan, work)
        };
        self.within_budget(work, plan.query(), || {
            self.like_now(like, &params, generation, &plan)
        })
    }

    /// Runs a planned clip query (planned again if a retrain swapped the generation).
    fn like_now(
        &self,
        like: &Like,
        params: &LikeParams,
        planned_on: u64,
        plan: &Plan,
    ) -> Result<Found> {
        let clip = &like.clip;
        // Under the read lock: the candidates and the paths of their files.
        let (generation, mut found, own, paths, unit) = {
            let s = self.serving();
            let (g, nodes) = s.nodes_of(&clip.file, like.generation)?;
            let own = s.file(&clip.file)?.id;
            let replanned;
            let plan = if g.id() == planned_on {
                plan
            } else {
                replanned = similar::plan(g.map(), g.t_step, clip_nodes(nodes, clip)?, params)?;
                &replanned
            };
            let found = similar::candidates(
                &g.index,
                g.map(),
                g.unit,
                plan,
                params.candidates,
                |f| s.paths.get(&f).is_some_and(|p| like.files.allows(p)),
                |f| g.track(f),
            )?;
            let paths: HashMap<FileId, String> = found
                .best
                .iter()
                .filter_map(|c| {
                    let f = c.segment.file;
                    s.paths.get(&f).map(|p| (f, p.clone()))
                })
                .collect();
            (g.id(), found, own, paths, g.unit)
        };
        // Outside the lock: read the vectors (one transaction), resampling each candidate
        // (and the clip) as its take goes by, then warp.
        let mut by_file: Vec<(FileId, usize)> = found
            .best
            .iter()
            .enumerate()
            .map(|(i, c)| (c.segment.file, i))
            .collect();
        by_file.sort_unstable();
        let mut ids: Vec<FileId> = by_file.iter().map(|&(f, _)| f).collect();
        ids.push(own);
        ids.sort_unstable();
        ids.dedup();
        let len = similar::DTW_LEN;
        let mut seqs: Vec<Option<Vec<f32>>> = vec![None; found.best.len()];
        let mut query = None;
        self.store.visit_vectors(&ids, &mut |id, v| {
            if id == own {
                query = similar::resample(v, pose::DIM, clip.start, clip.end, len);
            }
            let from = by_file.partition_point(|&(f, _)| f < id);
            for &(_, i) in by_file[from..].iter().take_while(|&&(f, _)| f == id) {
                let seg = found.best[i].segment;
                seqs[i] = similar::resample(v, pose::DIM, seg.start, seg.end, len);
            }
        })?;
        let query = query.ok_or_else(|| Error::Changed(clip.file.clone()))?;
        similar::rerank_sequences(
            &query,
            pose::DIM,
            unit,
            &mut found.best,
            &seqs,
            like.order,
            like.limit,
        );
        let segments = found
            .best
            .iter()
            .map(|c| FoundSegment {
                file: paths.get(&c.segment.file).cloned().unwrap_or_default(),
                start: c.segment.start,
                end: c.segment.end,
                score: c.score,
                mirrored: false,
            })
            .collect();
        Ok(Found {
            generation,
            files: found.files,
            total: found.total,
            segments,
            expanded: found.expanded,
        })
    }
}

/// The nodes of a clip's frames, or an error naming the take's frame count.
fn clip_nodes<'a>(nodes: &'a [u32], clip: &Export) -> Result<&'a [u32]> {
    nodes
        .get(clip.start as usize..=clip.end as usize)
        .ok_or_else(|| {
            Error::BadArgument(format!(
                "clip {}..={} of {}: the take has {} frames",
                clip.start,
                clip.end,
                clip.file,
                nodes.len()
            ))
        })
}

/// The segments of takes `filter` allows.
fn narrow(mut segments: Vec<Segment>, filter: &FileFilter, s: &Serving) -> Vec<Segment> {
    if !filter.is_all() {
        index::retain_files(&mut segments, |f| {
            s.paths.get(&f).is_some_and(|p| filter.allows(p))
        });
    }
    segments
}

/// Distinct files of two lists of segments, each grouped by file.
fn distinct_files(segments: &[Segment], more: &[Segment]) -> usize {
    if more.is_empty() {
        return index::distinct_files(segments);
    }
    let mut files: Vec<FileId> = segments.iter().chain(more).map(|s| s.file).collect();
    files.sort_unstable();
    files.dedup();
    files.len()
}

fn with_paths(scored: &[Scored], s: &Serving) -> Vec<FoundSegment> {
    scored
        .iter()
        .map(|c| FoundSegment {
            file: s.paths.get(&c.segment.file).cloned().unwrap_or_default(),
            start: c.segment.start,
            end: c.segment.end,
            score: c.score,
            mirrored: false,
        })
        .collect()
}
