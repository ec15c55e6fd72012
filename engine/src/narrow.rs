//! What a search may return: the takes a caller lets it see (asked once per take) and, within
//! them, the segments it lets through (a server's tags on frame ranges, for example). Applied
//! inside the search, before scoring, ranking and the limit.

use crate::index::{self, FileId, Segment};

/// A search's narrowing: `take` decides per take, `segment` (when set) per segment of a take
/// `take` passed.
#[derive(Clone, Copy)]
pub struct Narrow<'a> {
    pub take: &'a dyn Fn(FileId) -> bool,
    pub segment: Option<&'a dyn Fn(&Segment) -> bool>,
}

/// Every take.
fn every_take(_: FileId) -> bool {
    true
}

impl Narrow<'static> {
    /// Every segment of every take.
    pub fn all() -> Narrow<'static> {
        Narrow::takes(&every_take)
    }
}

impl<'a> Narrow<'a> {
    /// Only the takes `take` passes, every segment of them.
    pub fn takes(take: &'a dyn Fn(FileId) -> bool) -> Narrow<'a> {
        Narrow {
            take,
            segment: None,
        }
    }

    /// Keeps the segments this narrowing lets through (segments come grouped by take).
    pub fn retain<S: AsRef<Segment>>(&self, segments: &mut Vec<S>) {
        index::retain_files(segments, self.take);
        if let Some(keep) = self.segment {
            segments.retain(|s| keep(s.as_ref()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn takes_then_segments_are_narrowed() {
        let seg = |file, start, end| Segment { file, start, end };
        let mut all = vec![seg(1, 0, 9), seg(1, 20, 29), seg(2, 0, 9), seg(3, 5, 6)];
        let take = |f: FileId| f != 2;
        let late = |s: &Segment| s.end >= 20 || s.file == 3;
        let narrow = Narrow {
            take: &take,
            segment: Some(&late),
        };
        narrow.retain(&mut all);
        assert_eq!(all, vec![seg(1, 20, 29), seg(3, 5, 6)]);
        let mut again = vec![seg(2, 0, 1), seg(4, 0, 1)];
        Narrow::takes(&take).retain(&mut again);
        assert_eq!(again, vec![seg(4, 0, 1)]);
    }
}
