//! The archive's read side: which files are takes, walking the folder, and looking at one
//! take (stat, read, hash, parse) without changing anything. The one rule for a take that
//! is still being written lives here ([`still_being_written`]).

use super::Archive;
use crate::store::{FileRecord, FileState};
use motionmap_engine::{pose, take};
use std::collections::{HashMap, VecDeque};
use std::path::{Component, Path};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// A take that cannot be parsed counts as still being written (and is retried, not recorded
/// as failed) while its last modification is less than this far from now.
pub const WRITE_GRACE: Duration = Duration::from_secs(2);

/// The one "still being written" rule. A take is still being written when it changed while
/// it was read, or when it cannot be read or parsed and was modified within [`WRITE_GRACE`]
/// of now (either way: a clock that puts the mtime far in the future does not keep a broken
/// take pending forever). An unreadable take stays pending until it can be read: its error
/// says nothing about its content.
pub fn still_being_written(look: &Look, mtime_ns: i64, now: SystemTime) -> bool {
    let recent = || {
        let now = now
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        now.abs_diff(mtime_ns) < WRITE_GRACE.as_nanos() as u64
    };
    match look {
        Look::Unsettled => true,
        Look::Read(Prepared {
            parsed: Some(takes),
            ..
        }) if takes.iter().any(|(_, t)| t.is_err()) => recent(),
        _ => false,
    }
}

/// One take of a file: (frames, frame time, posture vectors), or the error naming it.
pub type TakeResult = std::result::Result<(usize, f32, Vec<f32>), String>;

/// A parsed file: each of its takes by key (the file's path, or `PATH#STACK` for the stacks
/// of an FBX file with several); a file that cannot be parsed at all is one failed take at
/// its own path.
pub type Parsed = Vec<(String, TakeResult)>;

/// Recently parsed contents by (hash, size), so that copies of a take (real archives repeat
/// themselves: the same take in several folders, re-delivered shoots) are parsed once. Only
/// successful parses are kept (an error names its file); the oldest go first past a byte
/// budget.
#[derive(Debug, Default)]
pub struct ContentCache {
    entries: HashMap<(u64, u64), CachedTake>,
    order: VecDeque<(u64, u64)>,
    bytes: usize,
}

/// A cached parse: each take's stack (none for a file of one take), frames, frame time and
/// posture vectors; the keys are made again for the path of the copy.
type CachedTake = Vec<(Option<String>, usize, f32, Arc<[f32]>)>;

/// The [`ContentCache`]'s budget: the vectors of about 280 k frames.
pub const CONTENT_CACHE_BYTES: usize = 64 << 20;

impl ContentCache {
    /// Contents held.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// The parse of an equal content seen before, with the keys of the file `rel`.
    pub fn get(&self, hash: u64, size: u64, rel: &str) -> Option<Parsed> {
        self.entries.get(&(hash, size)).map(|takes| {
            takes
                .iter()
                .map(|(stack, frames, ft, v)| {
                    (
                        take::key(rel, stack.as_deref()),
                        Ok((*frames, *ft, v.to_vec())),
                    )
                })
                .collect()
        })
    }

    /// Keeps a parse whose takes all succeeded, dropping the oldest past the budget.
    pub fn put(&mut self, hash: u64, size: u64, parsed: &Parsed) {
        let mut takes = Vec::with_capacity(parsed.len());
        for (key, result) in parsed {
            let Ok((frames, ft, vectors)) = result else {
                return;
            };
            let stack = take::split_key(key).1.map(str::to_string);
            takes.push((stack, *frames, *ft, Arc::<[f32]>::from(vectors.as_slice())));
        }
        let cost: usize = takes.iter().map(|t| t.3.len() * 4).sum();
        if takes.is_empty()
            || cost > CONTENT_CACHE_BYTES
            || self.entries.contains_key(&(hash, size))
        {
            return;
        }
        while self.bytes + cost > CONTENT_CACHE_BYTES {
            let Some(old) = self.order.pop_front() else {
                break;
            };
            if let Some(t) = self.entries.remove(&old) {
                self.bytes -= t.iter().map(|t| t.3.len() * 4).sum::<usize>();
            }
        }
        self.entries.insert((hash, size), takes);
        self.order.push_back((hash, size));
        self.bytes += cost;
    }
}

/// A take read and hashed, and parsed unless its content is the indexed one.
#[derive(Debug)]
pub struct Prepared {
    pub size: u64,
    pub mtime: i64,
    pub hash: u64,
    /// `None` for a take whose content the index already has (only its mtime changed).
    pub parsed: Option<Parsed>,
}

/// What [`Archive::look`] found on disk for a take.
#[derive(Debug)]
pub enum Look {
    /// Not a take of the archive: outside it (through a symlinked folder), a folder, a symlink.
    Ignored,
    /// Not on disk.
    Gone,
    /// The size and mtime it was indexed with.
    Unchanged,
    /// Unreadable, or changed while it was read.
    Unsettled,
    /// New or changed (or only touched) content.
    Read(Prepared),
}

/// A fast 64-bit content hash (not cryptographic: it detects changed takes).
pub fn content_hash(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0x9E37_79B9_7F4A_7C15 ^ bytes.len() as u64;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let w = u64::from_le_bytes(c.try_into().unwrap());
        h = (h ^ w).wrapping_mul(0xFF51_AFD7_ED55_8CCD).rotate_left(29);
    }
    for &b in chunks.remainder() {
        h = (h ^ b as u64).wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    }
    h ^ (h >> 32)
}

/// A file's modification time in nanoseconds since the epoch (0 when unknown).
pub fn mtime_ns(meta: &std::fs::Metadata) -> i64 {
    meta.modified()
        .ok()
        .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos() as i64)
}

/// Whether the file at `abs` still has this size and mtime.
pub fn same_stat(abs: &Path, size: u64, mtime: i64) -> bool {
    std::fs::metadata(abs).is_ok_and(|m| (m.len(), mtime_ns(&m)) == (size, mtime))
}

/// Parses a take file and computes the posture vectors of each of its takes.
pub fn parse_take(rel: &str, bytes: &[u8]) -> Parsed {
    match take::parse(rel, bytes) {
        Err(e) => vec![(rel.to_string(), Err(e.to_string()))],
        Ok(takes) => takes
            .into_iter()
            .map(|(key, m)| {
                let vectors = pose::posture_vectors(&m)
                    .map(|v| (m.frames, m.frame_time, v))
                    .map_err(|e| format!("{key}: {e}"));
                (key, vectors)
            })
            .collect(),
    }
}

/// A record's size and state say its content is indexed (or failed for good).
fn settled_record(k: &FileRecord, size: u64) -> bool {
    k.size == size && k.state != FileState::Pending
}

impl Archive {
    /// [`parse_take`], or the parse of an equal content seen lately.
    fn parse_cached(&self, rel: &str, hash: u64, size: u64, bytes: &[u8]) -> Parsed {
        if let Some(p) = self.contents.lock().unwrap().get(hash, size, rel) {
            return p;
        }
        let parsed = parse_take(rel, bytes);
        self.contents.lock().unwrap().put(hash, size, &parsed);
        parsed
    }

    /// The path of `abs` relative to the root, `/`-separated, if it is a take this archive
    /// indexes (inside the root, a take's extension, not an ignored file).
    pub fn relative(&self, abs: &Path) -> Option<String> {
        if self.ignore.iter().any(|i| i == abs) {
            return None;
        }
        let rel = abs.strip_prefix(&self.root).ok()?;
        let parts: Option<Vec<&str>> = rel
            .components()
            .map(|c| match c {
                Component::Normal(s) => s.to_str(),
                _ => None,
            })
            .collect();
        Some(parts?.join("/")).filter(|rel| take::is_take_path(rel))
    }

    /// Every take under the root (symlinks are not followed), in path order.
    pub fn walk(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut stack = vec![self.root.clone()];
        while let Some(dir) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in entries.flatten() {
                let Ok(ft) = e.file_type() else { continue };
                let p = e.path();
                if ft.is_dir() {
                    stack.push(p);
                } else if ft.is_file()
                    && let Some(rel) = self.relative(&p)
                {
                    out.push(rel);
                }
            }
        }
        out.sort();
        out
    }

    /// What is on disk for `rel`, read without changing anything: the take's bytes hashed
    /// and, unless they are the indexed content, parsed into posture vectors. A sync runs
    /// this ahead on a second thread; indexing acts on it.
    pub(super) fn look(&self, rel: &str) -> Look {
        let abs = self.root.join(rel);
        if self.relative(&abs).as_deref() != Some(rel) {
            return Look::Ignored;
        }
        let meta = match std::fs::symlink_metadata(&abs) {
            Ok(m) if m.is_file() => m,
            Ok(_) => return Look::Ignored,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Look::Gone,
            // Behind an unreadable folder: neither gone nor readable.
            Err(_) => return Look::Unsettled,
        };
        let (size, mtime) = (meta.len(), mtime_ns(&meta));
        // The takes of one file share its size, mtime and hash: any of them tells.
        let known = self.serving().records_of(rel).into_iter().next();
        if known
            .as_ref()
            .is_some_and(|k| settled_record(k, size) && k.mtime_ns == mtime)
        {
            return Look::Unchanged;
        }
        let Ok(bytes) = std::fs::read(&abs) else {
            return Look::Unsettled;
        };
        // A take still being written changes under us: leave it for when it settles.
        if !same_stat(&abs, size, mtime) {
            return Look::Unsettled;
        }
        let hash = content_hash(&bytes);
        // A take only touched (the indexed content) is not parsed again.
        let touched = known
            .as_ref()
            .is_some_and(|k| settled_record(k, size) && k.hash == hash);
        Look::Read(Prepared {
            size,
            mtime,
            hash,
            parsed: (!touched).then(|| self.parse_cached(rel, hash, size, &bytes)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_content_cache_keeps_parses_within_its_budget() {
        let mut c = ContentCache::default();
        let big = vec![0.5f32; CONTENT_CACHE_BYTES / 4 / 3];
        for h in 0..4 {
            c.put(h, 1, &vec![("x.bvh".into(), Ok((1, 0.1, big.clone())))]);
        }
        // The oldest went first; failures are never kept.
        assert!(c.get(0, 1, "y.bvh").is_none());
        let got = c.get(3, 1, "y.bvh").unwrap();
        assert_eq!(got[0].0, "y.bvh", "the keys are the copy's");
        assert_eq!(got[0].1.as_ref().unwrap().2, big);
        assert!(c.get(3, 2, "y.bvh").is_none());
        c.put(9, 1, &vec![("x.bvh".into(), Err("bad".into()))]);
        assert!(c.get(9, 1, "y.bvh").is_none());
        // The stacks of an FBX file come back under the copy's path.
        let two = vec![
            ("a.fbx#S1".to_string(), Ok((1, 0.1, vec![1.0]))),
            ("a.fbx#S2".to_string(), Ok((2, 0.1, vec![2.0, 3.0]))),
        ];
        c.put(7, 7, &two);
        let keys: Vec<String> = c
            .get(7, 7, "b/c.fbx")
            .unwrap()
            .into_iter()
            .map(|t| t.0)
            .collect();
        assert_eq!(keys, ["b/c.fbx#S1", "b/c.fbx#S2"]);
        assert!(c.bytes <= CONTENT_CACHE_BYTES);
    }

    fn read(parsed: Option<Parsed>) -> Look {
        Look::Read(Prepared {
            size: 1,
            mtime: 0,
            hash: 0,
            parsed,
        })
    }

    #[test]
    fn one_rule_decides_what_is_still_being_written() {
        let now = UNIX_EPOCH + Duration::from_secs(1_000_000);
        let ns = |secs_ago: f64| {
            (now.duration_since(UNIX_EPOCH).unwrap().as_secs_f64() - secs_ago) as i64
                * 1_000_000_000
        };
        let broken = read(Some(vec![("a".into(), Err("bad".into()))]));
        assert!(still_being_written(&broken, ns(1.0), now));
        assert!(!still_being_written(&broken, ns(3.0), now));
        // An mtime far in the future does not keep a broken take pending.
        assert!(!still_being_written(&broken, ns(-3600.0), now));
        assert!(still_being_written(&Look::Unsettled, ns(3600.0), now));
        let good = read(Some(vec![("a".into(), Ok((1, 0.1, vec![0.0; pose::DIM])))]));
        assert!(!still_being_written(&good, ns(0.0), now));
        assert!(!still_being_written(&read(None), ns(0.0), now));
        assert!(!still_being_written(&Look::Gone, ns(0.0), now));
    }
}
