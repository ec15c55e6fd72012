//! Left-right mirrored search: a right punch finds the left one. Each key's model vector is
//! mirrored (left and right points swapped, the lateral axis negated, the travel velocity's
//! lateral part negated), mapped to its nearest node and searched as well.

use crate::index::{self, Found, Index, Plan, Query, SearchError};
use crate::map::Map;
use crate::point::POINTS;
use crate::pose::{DIM, POSTURE_DIM};

/// The left-right mirror image of a posture vector ([`DIM`] floats). In the posture frame
/// +X is the hips' left-right axis, so mirroring swaps each sided point with its twin and
/// negates X; the travel velocity's X is negated too. Vectors of another length (a map of
/// other features) come back unchanged.
pub fn mirror_vector(v: &[f32]) -> Vec<f32> {
    if v.len() != DIM {
        return v.to_vec();
    }
    let mut out = v.to_vec();
    for (k, p) in POINTS[1..].iter().enumerate() {
        let src = p.mirrored().index() - 1;
        out[3 * k] = -v[3 * src];
        out[3 * k + 1] = v[3 * src + 1];
        out[3 * k + 2] = v[3 * src + 2];
    }
    out[POSTURE_DIM] = -v[POSTURE_DIM];
    out
}

/// The node whose model vector is nearest the mirror image of `node`'s.
pub fn mirror_node(map: &Map, node: u32) -> u32 {
    let target = mirror_vector(map.node(node as usize));
    (0..map.len())
        .min_by(|&a, &b| {
            crate::map::distance(map.node(a), &target)
                .total_cmp(&crate::map::distance(map.node(b), &target))
        })
        .unwrap_or(node as usize) as u32
}

/// A search that also looked for the mirrored motion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MirroredResult {
    /// Segments of both searches with their ends, sorted by `(file, start, end)`.
    pub found: Vec<Found>,
    /// Distinct takes among them (both searches').
    pub files: usize,
    /// The query's keys' expanded node sets.
    pub expanded: Vec<Vec<u32>>,
    /// For each segment: found only through the mirrored keys.
    pub mirrored: Vec<bool>,
    /// The mirrored key nodes, in key order.
    pub keys: Vec<u32>,
}

/// A mirror search's two plans: the query's keys and their mirrored twins (same threshold
/// and span limit).
#[derive(Clone, Debug, PartialEq)]
pub struct MirrorPlan {
    pub plain: Plan,
    pub twin: Plan,
}

impl MirrorPlan {
    /// Plans `query` and its mirrored keys on `map`.
    pub fn new(map: &Map, query: Query) -> Result<MirrorPlan, SearchError> {
        let plain = Plan::new(map, query)?;
        let q = plain.query();
        let keys: Vec<u32> = q.keys().iter().map(|&k| mirror_node(map, k)).collect();
        let twin = Plan::new(map, Query::new(keys, q.threshold(), q.max_frames())?)?;
        Ok(MirrorPlan { plain, twin })
    }

    /// The index runs both searches visit.
    pub fn work(&self, index: &Index) -> u64 {
        self.plain.work(index) + self.twin.work(index)
    }
}

/// [`index::search`] of `query` and of its mirrored keys; a segment both find counts once,
/// as not mirrored.
pub fn search_mirrored(
    index: &Index,
    map: &Map,
    query: &Query,
) -> Result<MirroredResult, SearchError> {
    run_mirrored(index, &MirrorPlan::new(map, query.clone())?)
}

/// The two searches of a [`MirrorPlan`], merged as [`search_mirrored`] does.
pub fn run_mirrored(index: &Index, plan: &MirrorPlan) -> Result<MirroredResult, SearchError> {
    let plain = index::run_found(index, &plan.plain)?;
    let other = index::run_found(index, &plan.twin)?;
    let keys = plan.twin.query().keys().to_vec();
    let mut all: Vec<(Found, bool)> = plain
        .found
        .iter()
        .map(|f| (*f, false))
        .chain(other.found.iter().map(|f| (*f, true)))
        .collect();
    all.sort_by_key(|(f, m)| (f.segment, *m));
    all.dedup_by(|b, a| a.0.segment == b.0.segment);
    let (found, mirrored): (Vec<Found>, Vec<bool>) = all.into_iter().unzip();
    Ok(MirroredResult {
        files: index::distinct_files(&found),
        found,
        expanded: plain.expanded,
        mirrored,
        keys,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::point::Point;

    #[test]
    fn mirroring_twice_is_the_identity_and_swaps_sides() {
        let v: Vec<f32> = (0..DIM).map(|i| i as f32 * 0.1 - 2.0).collect();
        let m = mirror_vector(&v);
        assert_eq!(mirror_vector(&m), v);
        let at = |v: &[f32], p: Point, c: usize| v[3 * (p.index() - 1) + c];
        assert_eq!(at(&m, Point::LeftWrist, 0), -at(&v, Point::RightWrist, 0));
        assert_eq!(at(&m, Point::LeftWrist, 1), at(&v, Point::RightWrist, 1));
        assert_eq!(at(&m, Point::Head, 0), -at(&v, Point::Head, 0));
        assert_eq!(at(&m, Point::Head, 2), at(&v, Point::Head, 2));
        assert_eq!(m[POSTURE_DIM], -v[POSTURE_DIM]);
        assert_eq!(m[POSTURE_DIM + 2], v[POSTURE_DIM + 2]);
    }

    #[test]
    fn a_mirrored_take_has_the_mirrored_vectors() {
        use crate::synth::{self, Action, Clip, Rig, TakeSpec};
        use crate::{bvh, pose};
        for rig in Rig::all() {
            let spec = TakeSpec {
                yaw_degrees: 30.0,
                seed: 3,
                ..TakeSpec::new(
                    rig,
                    [Action::Wave, Action::Walk, Action::Kick]
                        .map(|action| Clip { action, frames: 40 })
                        .to_vec(),
                )
            };
            let vectors = |spec: &TakeSpec| {
                let m = bvh::parse(synth::take(spec).as_bytes()).unwrap();
                pose::posture_vectors(&m).unwrap()
            };
            let plain = vectors(&spec);
            let twin = vectors(&TakeSpec {
                mirror: true,
                ..spec.clone()
            });
            let (mut worst, mut apart) = (0.0f32, 0.0f32);
            for (a, b) in plain.chunks_exact(DIM).zip(twin.chunks_exact(DIM)) {
                let m = mirror_vector(a);
                let d = |x: &[f32], y: &[f32]| {
                    x.iter()
                        .zip(y)
                        .map(|(p, q)| (p - q).powi(2))
                        .sum::<f32>()
                        .sqrt()
                };
                worst = worst.max(d(&m, b));
                apart = apart.max(d(a, b));
            }
            assert!(
                worst < 2e-3,
                "{rig:?}: mirrored take {worst} from the mirrored vectors"
            );
            // The wave and the kick are one-sided: the twin differs from the take itself.
            assert!(apart > 0.3, "{rig:?}: {apart}");
        }
    }
}
