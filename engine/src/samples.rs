//! Sample postures (paper §3.1): a frame becomes a training sample when it is farther than
//! ε from every sample so far, scanning takes in order and frames in order.
//!
//! The "is any sample within ε" question is answered without comparing against every sample:
//! the last sample that covered a frame is tried first (consecutive frames are close), and
//! the rest are filtered with pivot lower bounds (|d(x,p) − d(s,p)| ≤ d(x,s), LAESA style)
//! before an exact distance is computed. Decisions are made on the same squared distance as
//! the brute-force scan, so the selected set is identical to it.

/// Pivots used for the lower bounds (the first samples).
const PIVOTS: usize = 8;

/// Where a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Source {
    pub file: u32,
    pub frame: u32,
}

/// Squared Euclidean distance (the one function every decision uses).
#[inline]
pub fn dist2(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..8 {
            let d = x[k] - y[k];
            acc[k] += d * d;
        }
    }
    let mut tail = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += (x - y) * (x - y);
    }
    acc.iter().sum::<f32>() + tail
}

/// The selected samples with their sources, plus the search structure over them.
#[derive(Debug, Clone)]
pub struct SampleSet {
    dim: usize,
    eps: f32,
    data: Vec<f32>,
    sources: Vec<Source>,
    /// `samples × PIVOTS` distances from each sample to each pivot (pivots = first samples).
    pivot_dist: Vec<f32>,
    /// Every sample past the pivots as (distance to the first pivot, index), sorted: only
    /// those within ε of a frame's own distance to it can cover the frame.
    by_first: Vec<(f32, u32)>,
    last_hit: usize,
}

impl SampleSet {
    /// An empty set with threshold `eps` for vectors of `dim` floats.
    pub fn new(dim: usize, eps: f32) -> SampleSet {
        SampleSet {
            dim,
            eps,
            data: Vec::new(),
            sources: Vec::new(),
            pivot_dist: Vec::new(),
            by_first: Vec::new(),
            last_hit: 0,
        }
    }

    /// Rebuilds a set from stored samples (e.g. loaded from the index store).
    pub fn from_parts(dim: usize, eps: f32, data: Vec<f32>, sources: Vec<Source>) -> SampleSet {
        assert_eq!(
            data.len(),
            sources.len() * dim,
            "sample data and sources disagree"
        );
        let mut set = SampleSet {
            dim,
            eps,
            data,
            sources,
            pivot_dist: Vec::new(),
            by_first: Vec::new(),
            last_hit: 0,
        };
        set.rebuild_pivots();
        set
    }

    /// Floats per vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The threshold ε.
    pub fn eps(&self) -> f32 {
        self.eps
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.sources.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }

    /// All sample vectors, `len × dim` row-major.
    pub fn vectors(&self) -> &[f32] {
        &self.data
    }

    /// Where each sample came from.
    pub fn sources(&self) -> &[Source] {
        &self.sources
    }

    fn sample(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    fn n_pivots(&self) -> usize {
        self.len().min(PIVOTS)
    }

    fn rebuild_pivots(&mut self) {
        let n = self.len();
        self.pivot_dist = vec![0.0; n * PIVOTS];
        for i in 0..n {
            for p in 0..self.n_pivots() {
                self.pivot_dist[i * PIVOTS + p] = dist2(self.sample(i), self.sample(p)).sqrt();
            }
        }
        self.by_first = (PIVOTS.min(n)..n)
            .map(|i| (self.pivot_dist[i * PIVOTS], i as u32))
            .collect();
        self.by_first
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        self.last_hit = 0;
    }

    /// True when some sample is within ε of `x`.
    pub fn covers(&mut self, x: &[f32]) -> bool {
        let n = self.len();
        if n == 0 {
            return false;
        }
        let eps2 = self.eps * self.eps;
        if dist2(x, self.sample(self.last_hit)) <= eps2 {
            return true;
        }
        let np = self.n_pivots();
        let mut dq = [0.0f32; PIVOTS];
        for (p, d) in dq.iter_mut().enumerate().take(np) {
            let d2 = dist2(x, self.sample(p));
            if d2 <= eps2 {
                self.last_hit = p;
                return true;
            }
            *d = d2.sqrt();
        }
        // Slack so that f32 rounding in the bound never prunes a sample the exact test takes.
        let bound = self.eps * (1.0 + 1e-4) + 1e-6;
        let from = self.by_first.partition_point(|&(d, _)| d < dq[0] - bound);
        for &(d, i) in &self.by_first[from..] {
            if d > dq[0] + bound {
                break;
            }
            let i = i as usize;
            let pd = &self.pivot_dist[i * PIVOTS..i * PIVOTS + PIVOTS];
            // The pivots' lower bounds, all at once (this loop is the sampler's hot spot).
            let mut far = false;
            for p in 0..PIVOTS {
                far |= (dq[p] - pd[p]).abs() > bound;
            }
            if !far && dist2(x, self.sample(i)) <= eps2 {
                self.last_hit = i;
                return true;
            }
        }
        false
    }

    fn push(&mut self, x: &[f32], src: Source) {
        let i = self.len();
        self.data.extend_from_slice(x);
        self.sources.push(src);
        if i < PIVOTS {
            // A new pivot: every sample needs its distance to it.
            self.rebuild_pivots();
        } else {
            let mut row = [0.0f32; PIVOTS];
            for (p, r) in row.iter_mut().enumerate() {
                *r = dist2(x, self.sample(p)).sqrt();
            }
            self.pivot_dist.extend_from_slice(&row);
            let key = (row[0], i as u32);
            let at = self
                .by_first
                .partition_point(|a| a.0.total_cmp(&key.0).then(a.1.cmp(&key.1)).is_lt());
            self.by_first.insert(at, key);
        }
        self.last_hit = i;
    }

    /// Scans one take's posture vectors in frame order against the existing samples and
    /// adds the uncovered frames. Returns how many were added.
    pub fn add_take(&mut self, file: u32, vectors: &[f32]) -> usize {
        let before = self.len();
        for (frame, x) in vectors.chunks_exact(self.dim).enumerate() {
            if !self.covers(x) {
                self.push(
                    x,
                    Source {
                        file,
                        frame: frame as u32,
                    },
                );
            }
        }
        self.len() - before
    }

    /// Drops every sample that came from `file`. Returns how many were dropped.
    pub fn remove_file(&mut self, file: u32) -> usize {
        let before = self.len();
        let dim = self.dim;
        let mut keep_data = Vec::with_capacity(self.data.len());
        let mut keep_src = Vec::with_capacity(self.sources.len());
        for (i, s) in self.sources.iter().enumerate() {
            if s.file != file {
                keep_src.push(*s);
                keep_data.extend_from_slice(&self.data[i * dim..(i + 1) * dim]);
            }
        }
        self.data = keep_data;
        self.sources = keep_src;
        self.rebuild_pivots();
        before - self.len()
    }
}

/// Selects samples from takes given in order, with threshold `eps`.
pub fn select(dim: usize, eps: f32, takes: &[(u32, &[f32])]) -> SampleSet {
    select_streamed(dim, eps, &takes)
}

/// [`select`] over takes visited in order.
pub fn select_streamed(dim: usize, eps: f32, takes: &dyn TakeSource) -> SampleSet {
    let mut set = SampleSet::new(dim, eps);
    takes.visit(&mut |file, vectors| {
        set.add_take(file, vectors);
    });
    set
}

/// Takes visited in order, as many times as a search for ε needs: in memory, or streamed by
/// the caller (the daemon reads them from its store one at a time, so a search never holds
/// more than a bounded subsample of an archive).
pub trait TakeSource: Sync {
    /// Calls `f` with every take's id and posture vectors, in order, until `f` returns false.
    fn visit_while(&self, f: &mut dyn FnMut(u32, &[f32]) -> bool);

    /// Calls `f` with every take's id and posture vectors, in order.
    fn visit(&self, f: &mut dyn FnMut(u32, &[f32])) {
        self.visit_while(&mut |id, v| {
            f(id, v);
            true
        });
    }
}

impl TakeSource for &[(u32, &[f32])] {
    fn visit_while(&self, f: &mut dyn FnMut(u32, &[f32]) -> bool) {
        for &(id, v) in self.iter() {
            if !f(id, v) {
                return;
            }
        }
    }
}

/// A sample count in progress for one ε, given up once it passes `cap`.
struct Counter {
    set: SampleSet,
    cap: usize,
    over: bool,
}

impl Counter {
    /// [`SampleSet::add_take`] until the count passes the cap.
    fn scan(&mut self, file: u32, vectors: &[f32]) {
        let dim = self.set.dim;
        for (frame, x) in vectors.chunks_exact(dim).enumerate() {
            if self.over {
                return;
            }
            if !self.set.covers(x) {
                let frame = frame as u32;
                self.set.push(x, Source { file, frame });
                self.over = self.set.len() > self.cap;
            }
        }
    }

    fn count(&self) -> Option<usize> {
        (!self.over).then(|| self.set.len())
    }
}

/// The sample counts [`select`] would give for each of `eps` (`None` where a count passes
/// `cap`: a too-small ε makes the scan slow, and the search only needs to know it is too
/// many), in one pass over `takes` with the counters on every core.
fn counts_capped(
    dim: usize,
    eps: &[f32],
    takes: &dyn TakeSource,
    cap: usize,
) -> Vec<Option<usize>> {
    counted(dim, eps, takes, cap)
        .iter()
        .map(Counter::count)
        .collect()
}

/// The counters behind [`counts_capped`]: each one's set is [`select`]'s at its ε, where its
/// count did not pass the cap.
fn counted(dim: usize, eps: &[f32], takes: &dyn TakeSource, cap: usize) -> Vec<Counter> {
    use rayon::prelude::*;
    let mut counters: Vec<Counter> = eps
        .iter()
        .map(|&e| Counter {
            set: SampleSet::new(dim, e),
            cap,
            over: false,
        })
        .collect();
    // Takes are gathered a batch at a time and each counter scans the batch on its own
    // core: one parallel step a short take would cost more than its scan. Once every count
    // passed the cap the rest of the archive cannot change the answer.
    let mut batch: Vec<(u32, usize)> = Vec::new();
    let mut floats: Vec<f32> = Vec::new();
    let scan =
        |counters: &mut Vec<Counter>, batch: &mut Vec<(u32, usize)>, floats: &mut Vec<f32>| {
            counters.par_iter_mut().filter(|c| !c.over).for_each(|c| {
                let mut at = 0;
                for &(file, len) in batch.iter() {
                    c.scan(file, &floats[at..at + len]);
                    at += len;
                }
            });
            batch.clear();
            floats.clear();
            counters.iter().any(|c| !c.over)
        };
    takes.visit_while(&mut |file, vectors| {
        batch.push((file, vectors.len()));
        floats.extend_from_slice(vectors);
        floats.len() < COUNT_BATCH_FLOATS || scan(&mut counters, &mut batch, &mut floats)
    });
    scan(&mut counters, &mut batch, &mut floats);
    counters
}

/// Posture-vector floats a full counting pass gathers before its counters scan them (4 MB).
const COUNT_BATCH_FLOATS: usize = 1 << 20;

/// Frames of the subsample the coarse search for ε runs on (every k-th frame of a larger
/// archive).
pub const COARSE_FRAMES: usize = 40_000;

/// Thresholds a search pass evaluates at once.
const POINTS_PER_PASS: usize = 4;

/// Passes over every frame an archive larger than [`COARSE_FRAMES`] gets to refine ε.
const FULL_PASSES: usize = 4;

/// The share of the target by which [`eps_for_target_streamed`]'s count may miss it. It was
/// 1 % until issue 14: 5 % saves one or two passes over an archive (0.3–0.5 s of the mixed
/// 80 k archive's cold start) at no measured cost in held-out retrieval.
pub const TOLERANCE: f64 = 0.05;

/// Frames per sample of the first map's default target ([`default_target`]).
pub const FRAMES_PER_SAMPLE: usize = 75;

/// Most samples the default target asks for (the training cost grows with their square).
pub const MAX_DEFAULT_SAMPLES: usize = 1500;

/// The sample count a first map aims at for an archive of `frames` frames: one per
/// [`FRAMES_PER_SAMPLE`] frames, within 8..=[`MAX_DEFAULT_SAMPLES`] (the paper's 436 for
/// the shared takes' 31,914 frames is about one per 73).
pub fn default_target(frames: usize) -> usize {
    (frames / FRAMES_PER_SAMPLE).clamp(8, MAX_DEFAULT_SAMPLES)
}

/// Finds ε so that [`select`] yields about `target` samples of `takes` (in memory); see
/// [`eps_for_target_streamed`].
pub fn eps_for_target(dim: usize, takes: &[(u32, &[f32])], target: usize) -> f32 {
    let frames = takes.iter().map(|(_, v)| v.len() / dim.max(1)).sum();
    eps_for_target_streamed(dim, frames, &takes, target)
}

/// Finds ε so that [`select`] over `takes` (`frames` frames in all) yields `target` samples
/// within [`TOLERANCE`] (5 %), or as close as the search gets.
///
/// One pass takes every k-th frame (at most [`COARSE_FRAMES`]) and the largest norm; a
/// search on that subsample alone evaluates [`POINTS_PER_PASS`] thresholds per pass (on
/// every core) until a count is within 5 % of the target. For an archive that fits in the
/// subsample that is the answer. Otherwise thinning only removes frames, so that ε yields at
/// least as many samples on every frame and is a lower bound: at most [`FULL_PASSES`]
/// passes over every frame then bracket and narrow it the same way. (The plain bisection,
/// 40 full scans, took 13.7 s on 1 M frames; a first map trains on about 1,500 samples, so
/// a count within 5 % is as good as an exact one: the target itself is one sample per
/// [`FRAMES_PER_SAMPLE`] frames, and the grid's side moves by 2.5 %.)
pub fn eps_for_target_streamed(
    dim: usize,
    frames: usize,
    takes: &dyn TakeSource,
    target: usize,
) -> f32 {
    search_streamed(dim, frames, takes, target).0
}

/// [`select`] at the ε [`eps_for_target_streamed`] finds. The set a pass over every frame
/// counted at that ε is that selection, so it is kept rather than selected again (one pass
/// over the archive fewer: its store read and the scan on one core).
pub fn select_for_target_streamed(
    dim: usize,
    frames: usize,
    takes: &dyn TakeSource,
    target: usize,
) -> SampleSet {
    match search_streamed(dim, frames, takes, target) {
        (_, Some(set)) => set,
        (eps, None) => select_streamed(dim, eps, takes),
    }
}

/// [`eps_for_target_streamed`], with [`select`]'s set at that ε when a full pass counted it.
fn search_streamed(
    dim: usize,
    frames: usize,
    takes: &dyn TakeSource,
    target: usize,
) -> (f32, Option<SampleSet>) {
    if target == 0 || frames == 0 || dim == 0 {
        return (0.0, None);
    }
    let k = frames.div_ceil(COARSE_FRAMES);
    let mut thinned: Vec<f32> = Vec::with_capacity(frames.div_ceil(k) * dim);
    let mut max_norm2 = 0.0f32;
    let mut at = 0usize;
    takes.visit(&mut |_, vectors| {
        for x in vectors.chunks_exact(dim) {
            max_norm2 = max_norm2.max(x.iter().map(|a| a * a).sum::<f32>());
            if at.is_multiple_of(k) {
                thinned.extend_from_slice(x);
            }
            at += 1;
        }
    });
    // No two vectors are farther apart than twice the largest norm.
    let top = 2.0 * max_norm2.sqrt() + 1e-6;
    let tolerance = (target as f64 * TOLERANCE) as usize;
    let coarse: &[(u32, &[f32])] = &[(0, thinned.as_slice())];
    let (lo, _) = search(dim, coarse, target, (0.0, top), 40, tolerance);
    if k == 1 {
        return (lo, None);
    }
    // Bracket from the lower bound upwards, then narrow, on every frame.
    let mut range = (lo, lo);
    let mut best = (usize::MAX, lo);
    let mut best_set: Option<SampleSet> = None;
    let mut step = 0.05f32;
    let mut passes = 0;
    while passes < FULL_PASSES {
        let points: Vec<f32> = if range.1 > range.0 {
            split(range, POINTS_PER_PASS)
        } else {
            (1..=POINTS_PER_PASS)
                .map(|i| (range.0 * (1.0 + step * i as f32)).min(top))
                .collect()
        };
        let counters = counted(dim, &points, takes, cap_of(target));
        let counts: Vec<Option<usize>> = counters.iter().map(Counter::count).collect();
        passes += 1;
        let was = best;
        let (next, found) = narrow(range, &points, &counts, target, &mut best);
        if best != was {
            best_set = counters
                .into_iter()
                .find(|c| c.set.eps == best.1 && !c.over)
                .map(|c| c.set);
        }
        if found <= tolerance {
            return (best.1, best_set);
        }
        if next.1 > next.0 || range.1 > range.0 {
            range = next;
        } else {
            // Every point still gave too many samples: go on upwards, faster.
            range = (*points.last().unwrap(), *points.last().unwrap());
            step *= 4.0;
        }
    }
    (best.1, best_set)
}

/// `n` thresholds evenly inside `(lo, hi)`.
fn split((lo, hi): (f32, f32), n: usize) -> Vec<f32> {
    (1..=n)
        .map(|i| lo + (hi - lo) * i as f32 / (n + 1) as f32)
        .collect()
}

/// The sub-range of `range` that the counts at `points` say holds the target (where the
/// count crosses it), updating `best` (closest miss, smaller ε on ties); returns it with the
/// smallest miss of this pass.
fn narrow(
    range: (f32, f32),
    points: &[f32],
    counts: &[Option<usize>],
    target: usize,
    best: &mut (usize, f32),
) -> ((f32, f32), usize) {
    let mut lo = range.0;
    let mut hi = None;
    let mut found = usize::MAX;
    for (&e, &n) in points.iter().zip(counts) {
        let miss = n.map_or(usize::MAX - 1, |n| n.abs_diff(target));
        found = found.min(miss);
        if miss < best.0 || (miss == best.0 && e < best.1) {
            *best = (miss, e);
        }
        match n {
            Some(n) if n <= target => {
                hi = Some(e);
                break;
            }
            _ => lo = e,
        }
    }
    let hi = hi.unwrap_or(if range.1 > range.0 { range.1 } else { lo });
    ((lo, hi), found)
}

/// Counts above this are only "too many" to the search.
fn cap_of(target: usize) -> usize {
    target.saturating_mul(2).max(target + 16)
}

/// Narrows ε in `range` for `target` samples of the in-memory `takes`: at most `passes`
/// passes of [`POINTS_PER_PASS`] thresholds, stopping once a count is within `tolerance`;
/// returns the ε of the closest count seen (the smaller ε on ties) and its miss.
fn search(
    dim: usize,
    takes: &[(u32, &[f32])],
    target: usize,
    range: (f32, f32),
    passes: usize,
    tolerance: usize,
) -> (f32, usize) {
    let mut range = range;
    let mut best = (usize::MAX, range.1);
    for _ in 0..passes {
        let points = split(range, POINTS_PER_PASS);
        let counts = counts_capped(dim, &points, &takes, cap_of(target));
        let (next, found) = narrow(range, &points, &counts, target, &mut best);
        if found <= tolerance || next.1 <= next.0 {
            break;
        }
        range = next;
    }
    (best.1, best.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's scan, written out plainly.
    fn brute(dim: usize, eps: f32, takes: &[(u32, &[f32])]) -> Vec<Source> {
        let mut data: Vec<&[f32]> = Vec::new();
        let mut out = Vec::new();
        for &(file, v) in takes {
            for (frame, x) in v.chunks_exact(dim).enumerate() {
                if data.iter().all(|s| dist2(x, s) > eps * eps) {
                    data.push(x);
                    out.push(Source {
                        file,
                        frame: frame as u32,
                    });
                }
            }
        }
        out
    }

    fn walk(seed: u64, frames: usize, dim: usize) -> Vec<f32> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut x = vec![0.0f32; dim];
        let mut out = Vec::new();
        for _ in 0..frames {
            for v in x.iter_mut() {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                *v += ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.2;
                *v *= 0.98;
            }
            out.extend_from_slice(&x);
        }
        out
    }

    #[test]
    fn matches_the_brute_force_scan() {
        let dim = 12;
        let a = walk(1, 800, dim);
        let b = walk(2, 500, dim);
        let takes = [(0, a.as_slice()), (1, b.as_slice())];
        for eps in [0.05, 0.2, 0.5, 1.0] {
            let fast = select(dim, eps, &takes);
            assert_eq!(
                fast.sources(),
                brute(dim, eps, &takes).as_slice(),
                "eps {eps}"
            );
        }
    }

    #[test]
    fn removal_takes_a_files_samples_with_it() {
        let dim = 6;
        let a = walk(3, 300, dim);
        let b = walk(4, 300, dim);
        let mut set = select(dim, 0.3, &[(0, &a), (1, &b)]);
        let from_b = set.sources().iter().filter(|s| s.file == 1).count();
        assert!(from_b > 0);
        assert_eq!(set.remove_file(1), from_b);
        assert!(set.sources().iter().all(|s| s.file == 0));
        // Incremental add after removal still agrees with a fresh scan of the same order.
        set.add_take(1, &b);
        assert_eq!(
            set.sources(),
            brute(dim, 0.3, &[(0, &a), (1, &b)]).as_slice()
        );
    }

    #[test]
    fn the_thinned_search_of_a_large_archive_lands_within_the_tolerance() {
        let dim = 6;
        let takes: Vec<Vec<f32>> = (0..30).map(|i| walk(100 + i, 5_000, dim)).collect();
        let refs: Vec<(u32, &[f32])> = takes
            .iter()
            .enumerate()
            .map(|(i, v)| (i as u32, v.as_slice()))
            .collect();
        const { assert!(150_000 > COARSE_FRAMES) };
        for target in [300, 1500] {
            let eps = eps_for_target(dim, &refs, target);
            let chosen = select(dim, eps, &refs);
            let n = chosen.len();
            let most = (target as f64 * TOLERANCE) as usize + 2;
            assert!(n.abs_diff(target) <= most, "{target}: {n}");
            // The set a full pass counted is the selection at that ε, sources and all.
            let kept = select_for_target_streamed(dim, 150_000, &refs.as_slice(), target);
            assert_eq!(kept.eps(), eps);
            assert_eq!(kept.sources(), chosen.sources());
            assert_eq!(kept.vectors(), chosen.vectors());
        }
    }

    #[test]
    fn bisection_hits_the_target() {
        let dim = 8;
        let a = walk(5, 2000, dim);
        let takes = [(0, a.as_slice())];
        let eps = eps_for_target(dim, &takes, 100);
        let n = select(dim, eps, &takes).len();
        assert!(n.abs_diff(100) <= 5, "{n}");
    }
}
