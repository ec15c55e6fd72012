//! The archive's searches: the engine's key search and query by example clip
//! ([`motionmap_engine::generation`]) on the serving generation, narrowed to the request's
//! takes, tags ([`super::tagged`]) and facts and weighed against the budget first, the
//! candidates found under the read lock and re-ranked on their stored frames outside it, with
//! the answer's takes named by path ([`Found`]).

use super::queries::Queries;
use super::tagged::Tagged;
use crate::archive::shared::Serving;
use crate::archive::stored::StoredTakes;
use crate::error::{Error, Result};
use crate::request::{FactsFilter, FileFilter, Key, Like, Search};
use motionmap_engine::facts::Facts;
use motionmap_engine::generation::{Answer, Clip, Planned, Ranking, Span};
use motionmap_engine::index::{FileId, Segment};
use motionmap_engine::narrow::Narrow;
use motionmap_engine::similar::LikeParams;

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
    /// The keys as the search used them (none for a clip query).
    pub keys: Vec<UsedKey>,
}

/// A key of a search: its node, and for a frame key the frame its posture came from.
#[derive(Debug, Clone, PartialEq)]
pub struct UsedKey {
    pub node: u32,
    pub frame: Option<(String, u32)>,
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
    /// The score's parts: each key's fit (body lengths), empty for a clip query.
    pub fit: Vec<f32>,
    /// The detour part (0 for a clip query).
    pub detour: f32,
    /// The facts of the segment's frames (`None` for a take without facts).
    pub facts: Option<Facts>,
}

/// The takes `filter` lets a search see, by id.
fn allowed<'a>(filter: &'a FileFilter, s: &'a Serving) -> impl Fn(FileId) -> bool + 'a {
    move |f| filter.is_all() || s.paths.get(&f).is_some_and(|p| filter.allows(p))
}

/// The facts of frames `start..=end` of take `file`, from its track.
pub(super) fn segment_facts(s: &Serving, file: FileId, start: u32, end: u32) -> Option<Facts> {
    s.facts.get(&file)?.facts(start as usize, end as usize)
}

/// The segments `filter` lets a search return, by their facts.
fn kept<'a>(filter: &'a FactsFilter, s: &'a Serving) -> impl Fn(&Segment) -> bool + 'a {
    move |seg| {
        filter.is_all() || filter.passes(segment_facts(s, seg.file, seg.start, seg.end).as_ref())
    }
}

/// Runs `f` with the narrowing of `filter`, `facts` and `tags` (normalised names, every one
/// must hold) over what `s` serves: takes by the globs and the tags, segments by the tags'
/// ranges and their facts. The team's tags are read (and their lock held) only while their
/// cover is gathered, and only when the search names tags: a tag being written never waits
/// for a search, nor a search for it.
fn narrowed<T>(
    filter: &FileFilter,
    facts: &FactsFilter,
    tags: &[String],
    store: &crate::store::Store,
    s: &Serving,
    f: impl FnOnce(&Narrow) -> T,
) -> T {
    let allow = allowed(filter, s);
    let tagged = match tags.is_empty() {
        true => None,
        false => Tagged::of(tags, &store.tags(), s),
    };
    let take = |id: FileId| allow(id) && tagged.as_ref().is_none_or(|t| t.take(id));
    let keep = kept(facts, s);
    let segment = |seg: &Segment| tagged.as_ref().is_none_or(|t| t.segment(seg)) && keep(seg);
    let by_segment = tagged.is_some() || !facts.is_all();
    f(&Narrow {
        take: &take,
        segment: by_segment.then_some(&segment as &dyn Fn(&Segment) -> bool),
    })
}

/// An engine answer with its takes' paths.
fn found(answer: Answer, s: &Serving) -> Found {
    let segments = answer
        .hits
        .iter()
        .map(|h| FoundSegment {
            file: s.paths.get(&h.file).cloned().unwrap_or_default(),
            start: h.start,
            end: h.end,
            score: h.score,
            mirrored: h.mirrored,
            fit: h.fit.clone(),
            detour: h.detour,
            facts: segment_facts(s, h.file, h.start, h.end),
        })
        .collect();
    Found {
        generation: answer.generation,
        files: answer.files,
        total: answer.total,
        segments,
        expanded: answer.expanded,
        keys: Vec::new(),
    }
}

/// A frame key resolved to its take and stored posture.
struct FramePosture {
    file: FileId,
    posture: Vec<f32>,
}

impl Queries {
    /// The paper's search, narrowed, scored and ranked, within the work budget: each frame
    /// key's posture read from the store, the search planned under the read lock, weighed,
    /// run (planned again only if a retrain swapped the generation in between), and its
    /// candidates re-ranked on their stored frames outside the lock.
    pub fn search(&self, search: &Search) -> Result<Found> {
        let frames = self.frame_postures(search)?;
        let plan_on = |s: &Serving| -> Result<(Planned, Vec<u32>, u64)> {
            let g = s.generation_checked(search.generation)?;
            let mut nodes = Vec::with_capacity(search.keys.len());
            for (key, posture) in search.keys.iter().zip(&frames) {
                nodes.push(match (key, posture) {
                    (Key::Node(n), _) => *n,
                    (Key::Frame { file, frame }, p) => {
                        let id = p.as_ref().map_or(u32::MAX, |p| p.file);
                        g.locate(id, *frame)
                            .map_err(|e| Error::in_take(file, e))?
                            .node
                    }
                });
            }
            let postures: Vec<Option<Vec<f32>>> = frames
                .iter()
                .map(|f| f.as_ref().map(|f| f.posture.clone()))
                .collect();
            let planned = g.plan_with(search.query(nodes.clone())?, search.mirror, &postures)?;
            let work = planned.work(g);
            Ok((planned, nodes, work))
        };
        let (planned, nodes, work) = plan_on(&self.shared.serving())?;
        let ranking = Ranking::new(search.order, search.limit);
        let (candidates, nodes) = self.budget.run(work, planned.query(), || {
            let s = self.shared.serving();
            let g = s.generation_checked(search.generation)?;
            let (planned, nodes) = if g.id() == planned.generation() {
                (planned.clone(), nodes.clone())
            } else {
                let (p, n, _) = plan_on(&s)?;
                (p, n)
            };
            let found = narrowed(
                &search.files,
                &search.filter,
                &search.tags,
                &self.shared.store,
                &s,
                |narrow| g.search(&planned, &ranking, narrow),
            )?;
            Ok((found, nodes))
        })?;
        // Outside the lock: the candidates' frames, read in one transaction. A store that
        // cannot be read (a failed disk, reported by the status) still gets an answer,
        // ranked on the model vectors.
        let stored = StoredTakes::new(&self.shared.store, Vec::new());
        let fits = candidates.frame_fits(&stored);
        let answer = match stored.check() {
            Ok(()) => candidates.apply(fits),
            Err(e) => {
                tracing::warn!(error = %e, "search ranked on the model vectors: the stored frames cannot be read");
                candidates.on_model()
            }
        };
        let mut found = found(answer, &self.shared.serving());
        found.keys = search
            .keys
            .iter()
            .zip(nodes)
            .map(|(k, node)| UsedKey {
                node,
                frame: match k {
                    Key::Frame { file, frame } => Some((file.clone(), *frame)),
                    Key::Node(_) => None,
                },
            })
            .collect();
        Ok(found)
    }

    /// Per key, a frame key's take and stored posture (`None` for a node key): the takes
    /// found under the read lock, their frames read outside it in one transaction.
    fn frame_postures(&self, search: &Search) -> Result<Vec<Option<FramePosture>>> {
        let mut spans = Vec::new();
        {
            let s = self.shared.serving();
            for key in &search.keys {
                if let Key::Frame { file, frame } = key {
                    let (g, id) = s.take_on(file, search.generation)?;
                    g.locate(id, *frame).map_err(|e| Error::in_take(file, e))?;
                    spans.push(Span {
                        file: id,
                        start: *frame,
                        end: *frame,
                    });
                }
            }
        }
        let mut read: Vec<Option<Vec<f32>>> = vec![None; spans.len()];
        if !spans.is_empty() {
            let mut order: Vec<usize> = (0..spans.len()).collect();
            order.sort_by_key(|&i| spans[i]);
            let sorted: Vec<Span> = order.iter().map(|&i| spans[i]).collect();
            let dim = self.shared.serving().current()?.map().dim;
            self.shared
                .store
                .visit_vector_spans(&sorted, dim, &mut |j, v| read[order[j]] = Some(v.to_vec()))?;
        }
        let mut read = read.into_iter().zip(spans);
        let mut out = Vec::with_capacity(search.keys.len());
        for key in &search.keys {
            let Key::Frame { file, frame } = key else {
                out.push(None);
                continue;
            };
            let Some((Some(posture), span)) = read.next() else {
                return Err(Error::BadArgument(format!(
                    "frame {frame} of {file} is not stored"
                )));
            };
            out.push(Some(FramePosture {
                file: span.file,
                posture,
            }));
        }
        Ok(out)
    }

    /// Query by example clip: the engine's clip plan and candidates under the read lock
    /// (planned again if a retrain swapped the generation after the budget was weighed),
    /// then the re-ranking on the stored posture vectors outside it (one store transaction).
    pub fn search_like(&self, like: &Like) -> Result<Found> {
        let params = LikeParams::default();
        let clip = &like.clip;
        let plan_on = |s: &Serving| -> Result<_> {
            let (g, file) = s.take_on(&clip.file, like.generation)?;
            let c = Clip {
                file,
                start: clip.start,
                end: clip.end,
            };
            let plan = g
                .plan_like(c, &params)
                .map_err(|e| Error::in_take(&clip.file, e))?;
            Ok((plan.work(g), plan))
        };
        let (work, plan) = plan_on(&self.shared.serving())?;
        let candidates = self.budget.run(work, plan.query(), || {
            let s = self.shared.serving();
            let g = s.generation_checked(like.generation)?;
            let plan = if g.id() == plan.generation() {
                plan.clone()
            } else {
                plan_on(&s)?.1
            };
            Ok(narrowed(
                &like.files,
                &like.filter,
                &like.tags,
                &self.shared.store,
                &s,
                |narrow| g.like_candidates(&plan, narrow),
            )?)
        })?;
        // Outside the lock: the vectors, read in one transaction.
        let stored = StoredTakes::new(&self.shared.store, Vec::new());
        let answer = candidates.rerank(&stored, like.order, like.limit);
        stored.check()?;
        let answer = answer.map_err(|e| Error::in_take(&clip.file, e))?;
        Ok(found(answer, &self.shared.serving()))
    }
}
