//! The query by example clip on a [`Generation`] ([`crate::similar`]): its keys from the
//! clip's own trajectory on the map, candidates from the paper's search under the caller's
//! lock, then re-ranked by banded DTW on the stored posture vectors outside it.

use super::query::{Answer, hit};
use super::{Generation, QueryError, Span, StoredVectors};
use crate::index::{FileId, Plan, Query};
use crate::narrow::Narrow;
use crate::rank::Order;
use crate::similar::{self, LikeParams};

/// A clip of a take: frames `start..=end` of `file`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Clip {
    pub file: FileId,
    pub start: u32,
    pub end: u32,
}

impl From<Clip> for Span {
    fn from(c: Clip) -> Span {
        Span {
            file: c.file,
            start: c.start,
            end: c.end,
        }
    }
}

/// A clip query planned on one generation.
#[derive(Debug, Clone, PartialEq)]
pub struct LikePlan {
    generation: u64,
    clip: Clip,
    plan: Plan,
    candidates: usize,
}

impl LikePlan {
    /// The generation the plan is for.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The clip's key search.
    pub fn query(&self) -> &Query {
        self.plan.query()
    }

    /// The index runs the search visits.
    pub fn work(&self, g: &Generation) -> u64 {
        self.plan.work(g.index())
    }
}

/// A clip query's candidates, before they are re-ranked on the stored vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct LikeCandidates {
    generation: u64,
    clip: Clip,
    dim: usize,
    unit: f32,
    found: similar::Candidates,
}

impl Generation {
    /// Plans a query by example clip: its keys come from the clip's frames' nodes
    /// ([`similar::clip_keys`]) and T is widened by `params.t_steps` steps.
    pub fn plan_like(&self, clip: Clip, params: &LikeParams) -> Result<LikePlan, QueryError> {
        let nodes = self
            .nodes_of(clip.file)
            .ok_or(QueryError::NotMapped(clip.file))?;
        let clip_nodes = nodes.get(clip.start as usize..=clip.end as usize).ok_or(
            QueryError::ClipOutOfRange {
                start: clip.start,
                end: clip.end,
                frames: nodes.len() as u32,
            },
        )?;
        Ok(LikePlan {
            generation: self.id(),
            clip,
            plan: similar::plan(self.map(), self.t_step(), clip_nodes, params)?,
            candidates: params.candidates,
        })
    }

    /// A clip query's candidates: the paper's search of its plan, what `narrow` lets through,
    /// the best `params.candidates` by the key score (to be re-ranked with
    /// [`LikeCandidates::rerank`], outside any lock the caller holds).
    pub fn like_candidates(
        &self,
        plan: &LikePlan,
        narrow: &Narrow,
    ) -> Result<LikeCandidates, QueryError> {
        let found = similar::candidates(
            self.index(),
            self.map(),
            self.unit(),
            &plan.plan,
            plan.candidates,
            narrow,
            |f| self.track(f),
        )?;
        Ok(LikeCandidates {
            generation: self.id(),
            clip: plan.clip,
            dim: self.map().dim,
            unit: self.unit(),
            found,
        })
    }

    /// The whole clip query in one call (plan, candidates, re-rank), for callers that hold
    /// no lock.
    pub fn search_like(
        &self,
        clip: Clip,
        params: &LikeParams,
        narrow: &Narrow,
        vectors: &dyn StoredVectors,
        order: Order,
        limit: usize,
    ) -> Result<Answer, QueryError> {
        let plan = self.plan_like(clip, params)?;
        self.like_candidates(&plan, narrow)?
            .rerank(vectors, order, limit)
    }
}

impl LikeCandidates {
    /// The candidates re-ranked by banded DTW between the clip's posture vectors and each
    /// candidate's ([`similar::rerank_sequences`]), only their frames read from `vectors`
    /// in one visit of their spans, and the best `limit` in `order`.
    pub fn rerank(
        mut self,
        vectors: &dyn StoredVectors,
        order: Order,
        limit: usize,
    ) -> Result<Answer, QueryError> {
        // Each candidate's frames and the clip's, by take (the clip last, as `usize::MAX`).
        let clip = self.clip;
        let mut spans: Vec<(Span, usize)> = (self.found.best.iter().enumerate())
            .map(|(i, c)| (Span::from(c.segment), i))
            .chain([(Span::from(clip), usize::MAX)])
            .collect();
        spans.sort_unstable();
        let list: Vec<Span> = spans.iter().map(|&(s, _)| s).collect();
        let (len, dim) = (similar::DTW_LEN, self.dim);
        let mut seqs: Vec<Option<Vec<f32>>> = vec![None; self.found.best.len()];
        let mut query = None;
        vectors.visit_spans(&list, dim, &mut |j, frames| {
            let (s, i) = spans[j];
            let seq = similar::resample(frames, dim, 0, s.end - s.start, len);
            match seqs.get_mut(i) {
                Some(slot) => *slot = seq,
                None => query = seq,
            }
        });
        let query = query.ok_or(QueryError::ClipVectorsMissing)?;
        let found = &mut self.found;
        similar::rerank_sequences(&query, dim, self.unit, &mut found.best, &seqs, order, limit);
        Ok(Answer {
            generation: self.generation,
            files: found.files,
            total: found.total,
            hits: found.best.iter().map(hit).collect(),
            expanded: std::mem::take(&mut found.expanded),
        })
    }
}
