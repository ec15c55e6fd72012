//! A search narrowed by tags ([`Tagged`]): for every tag name the search asks for, the takes
//! tagged with it as a whole and the frame ranges tagged with it. A segment passes when, for
//! every name, its take is tagged as a whole or it overlaps a range so tagged. Stale range
//! tags count as they are (their frames changed, the tag still names them); orphans have no
//! take and cover nothing.

use crate::archive::shared::Serving;
use crate::store::TagBook;
use motionmap_engine::index::{FileId, Segment};
use std::collections::HashMap;

/// What one tag name covers of one take.
#[derive(Debug, Default, Clone, PartialEq)]
struct Cover {
    whole: bool,
    ranges: Vec<(u32, u32)>,
}

/// The cover of every name a search asks for, by take.
#[derive(Debug, Clone, PartialEq)]
pub struct Tagged {
    names: Vec<HashMap<FileId, Cover>>,
}

impl Tagged {
    /// The cover of `names` (normalised) over the takes `serving` holds; `None` for no names.
    pub fn of(names: &[String], book: &TagBook, serving: &Serving) -> Option<Tagged> {
        if names.is_empty() {
            return None;
        }
        let names = names
            .iter()
            .map(|name| {
                let mut by_take: HashMap<FileId, Cover> = HashMap::new();
                for tag in book.named(name) {
                    let Some(record) = serving.files.get(&tag.path) else {
                        continue;
                    };
                    let cover = by_take.entry(record.id).or_default();
                    match tag.range {
                        None => cover.whole = true,
                        Some(r) => cover.ranges.push(r),
                    }
                }
                by_take
            })
            .collect();
        Some(Tagged { names })
    }

    /// Whether every name covers some of take `file`.
    pub fn take(&self, file: FileId) -> bool {
        self.names.iter().all(|by_take| by_take.contains_key(&file))
    }

    /// Whether every name covers `seg`: its take as a whole, or a range it overlaps.
    pub fn segment(&self, seg: &Segment) -> bool {
        self.names.iter().all(|by_take| {
            by_take.get(&seg.file).is_some_and(|c| {
                c.whole
                    || c.ranges
                        .iter()
                        .any(|&(s, e)| s <= seg.end && seg.start <= e)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::{FileRecord, FileState, Store};

    #[test]
    fn every_name_must_cover_the_take_or_a_range_the_segment_overlaps() {
        let store = Store::in_memory().unwrap();
        let mut serving = Serving::default();
        for (id, path) in [(1, "a.bvh"), (2, "b.bvh")] {
            let record = FileRecord {
                id,
                path: path.into(),
                size: 1,
                mtime_ns: 0,
                hash: id as u64,
                state: FileState::Indexed,
                frames: 100,
                frame_time: 0.1,
                error: None,
                skeleton: None,
            };
            let vectors = vec![0.0; 100 * motionmap_engine::pose::DIM];
            store
                .put_indexed(&crate::store::IndexedTake {
                    record: &record,
                    vectors: &vectors,
                    new_samples: &[],
                    bmus: None,
                    facts: None,
                })
                .unwrap();
            serving.put_file(record);
        }
        let put = |path: &str, range, names: &[&str]| {
            let names: Vec<String> = names.iter().map(|n| n.to_string()).collect();
            store
                .add_tag(crate::store::NewTag {
                    path: path.to_string(),
                    range,
                    names: names.clone(),
                    note: String::new(),
                    author: "a".into(),
                    created_ms: 0,
                })
                .unwrap()
                .unwrap();
        };
        put("a.bvh", None, &["approved"]);
        put("a.bvh", Some((10, 20)), &["jump"]);
        put("b.bvh", Some((50, 60)), &["jump", "approved"]);
        let seg = |file, start, end| Segment { file, start, end };
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let book = store.tags();
        assert!(Tagged::of(&[], &book, &serving).is_none());
        let jump = Tagged::of(&names(&["jump"]), &book, &serving).unwrap();
        assert!(jump.take(1) && jump.take(2) && !jump.take(3));
        assert!(jump.segment(&seg(1, 0, 10)) && jump.segment(&seg(1, 20, 30)));
        assert!(!jump.segment(&seg(1, 21, 30)) && !jump.segment(&seg(2, 0, 49)));
        let both = Tagged::of(&names(&["jump", "approved"]), &book, &serving).unwrap();
        assert!(both.segment(&seg(1, 15, 16)) && !both.segment(&seg(1, 30, 40)));
        assert!(both.segment(&seg(2, 55, 70)) && !both.segment(&seg(2, 61, 70)));
        let none = Tagged::of(&names(&["nobody"]), &book, &serving).unwrap();
        assert!(!none.take(1));
    }
}
