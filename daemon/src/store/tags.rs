//! The team's library in the store: tags and notes on takes and frame ranges.
//!
//! It is the first data the daemon owns (the rest is derived from the archive), so it lives
//! apart from the index: tables of its own ([`TAGS`] by tag id, indexed by path in
//! [`TAG_PATHS`] and by content hash in [`TAG_HASHES`]), written in transactions of its own
//! (add, remove, import), carried over by a schema upgrade and a restore (`store::copy`).
//! A tag follows its take inside the index's own transactions, so a crash never splits them:
//!
//! - a tag sits on the take at its `path`; when no take has that path it is an *orphan*
//!   (computed, never stored: a take back at the path has its tags back);
//! - a take renamed in place (the rename detection of the write side) takes its tags along;
//! - a take indexed with new content keeps its tags: `hash` follows the content, and a range
//!   tag is `stale` while the posture vectors of its frames differ from those it was put on
//!   ([`fingerprint`]; frames past the take's end count as changed);
//! - an orphan whose content (hash, and FBX stack) is indexed again at another path moves
//!   there: a take deleted and brought back gets its tags back.
//!
//! The store mirrors the tags in memory ([`TagBook`]) after every commit that changes them.

use super::codec::{decode_file, read_u64};
use super::vectors::SpanReader;
use super::{FILES, FileState, META, PATHS, Result, StoreError, VECTORS};
use crate::store::FileRecord;
use motionmap_engine::{pose, take};
use redb::{ReadableTable, TableDefinition, WriteTransaction};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// Tag id → the tag (JSON: self-describing, so a later schema can read it as it was).
pub(super) const TAGS: TableDefinition<u64, &[u8]> = TableDefinition::new("tags");
/// (path, tag id): the tags on (or left at) a path.
pub(super) const TAG_PATHS: TableDefinition<(&str, u64), ()> = TableDefinition::new("tag_paths");
/// (content hash, tag id): the tags of a content, for orphans coming back.
pub(super) const TAG_HASHES: TableDefinition<(u64, u64), ()> = TableDefinition::new("tag_hashes");

/// A tag record: one or more tag names and a note, on a take or frames `start..=end` of it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tag {
    pub id: u64,
    /// The take it is on (an orphan: the path it was last on).
    pub path: String,
    /// The take's content hash when last seen (`FileRecord::hash`).
    pub hash: u64,
    /// Frames `start..=end`, or `None` for the whole take.
    pub range: Option<(u32, u32)>,
    /// [`fingerprint`] of the range's frames when it was put on (0 for a whole take).
    pub fingerprint: u64,
    /// The range's frames changed since ([`fingerprint`] differs).
    pub stale: bool,
    /// Normalised tag names, sorted, without repeats.
    pub names: Vec<String>,
    pub note: String,
    /// The token's name (`local` without tokens).
    pub author: String,
    /// Milliseconds since the Unix epoch.
    pub created_ms: i64,
}

/// What tells two tags apart on import, besides where they sit: author, time, range, names
/// and note.
type Identity<'a> = (&'a str, i64, Option<(u32, u32)>, &'a [String], &'a str);

impl Tag {
    /// What tells two tags apart on import, besides where they sit (`path` or `hash`).
    fn identity(&self) -> Identity<'_> {
        (
            &self.author,
            self.created_ms,
            self.range,
            &self.names,
            &self.note,
        )
    }
}

/// A tag to put on a take: validated by the caller ([`crate::request::NewTag`]). Owned, so
/// that a write waiting in the store's queue can be written on another caller's turn.
#[derive(Debug, Clone)]
pub struct NewTag {
    pub path: String,
    pub range: Option<(u32, u32)>,
    pub names: Vec<String>,
    pub note: String,
    pub author: String,
    pub created_ms: i64,
}

/// One change of the tags, for the in-memory mirror: the tag's new state, or its removal.
pub(super) type TagChange = (u64, Option<Tag>);

/// The tags in memory, by id and by name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TagBook {
    by_id: BTreeMap<u64, Tag>,
    by_name: HashMap<String, BTreeSet<u64>>,
}

impl TagBook {
    /// Every tag, by id.
    pub fn iter(&self) -> impl Iterator<Item = &Tag> {
        self.by_id.values()
    }

    /// The tags carrying `name` (normalised), by id.
    pub fn named<'a>(&'a self, name: &str) -> impl Iterator<Item = &'a Tag> + 'a {
        let ids = self.by_name.get(name);
        ids.into_iter()
            .flatten()
            .filter_map(move |id| self.by_id.get(id))
    }

    pub fn get(&self, id: u64) -> Option<&Tag> {
        self.by_id.get(&id)
    }

    pub fn len(&self) -> usize {
        self.by_id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }

    fn put(&mut self, tag: Tag) {
        self.remove(tag.id);
        for n in &tag.names {
            self.by_name.entry(n.clone()).or_default().insert(tag.id);
        }
        self.by_id.insert(tag.id, tag);
    }

    fn remove(&mut self, id: u64) {
        if let Some(old) = self.by_id.remove(&id) {
            for n in &old.names {
                if let Some(ids) = self.by_name.get_mut(n) {
                    ids.remove(&id);
                    if ids.is_empty() {
                        self.by_name.remove(n);
                    }
                }
            }
        }
    }

    /// Applies committed changes in order.
    pub(super) fn apply(&mut self, changes: Vec<TagChange>) {
        for (id, tag) in changes {
            match tag {
                Some(t) => self.put(t),
                None => self.remove(id),
            }
        }
    }
}

/// A content fingerprint of frames `start..=end` of a take's posture vectors (every float's
/// bits, FNV-1a), or `None` when the take has fewer frames.
pub fn fingerprint(vectors: &[f32], start: u32, end: u32) -> Option<u64> {
    let (from, to) = (start as usize * pose::DIM, (end as usize + 1) * pose::DIM);
    vectors.get(from..to).map(fingerprint_of)
}

/// The [`fingerprint`] of `frames`, the vectors of a range's frames and nothing else.
fn fingerprint_of(frames: &[f32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in frames {
        for b in x.to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn corrupt(id: u64, what: &'static str) -> StoreError {
    StoreError::Corrupt {
        table: "tags",
        key: id.to_string(),
        what,
    }
}

pub(super) fn decode(id: u64, v: &[u8]) -> Result<Tag> {
    let tag: Tag = serde_json::from_slice(v).map_err(|_| corrupt(id, "not a tag record"))?;
    if tag.id != id {
        return Err(corrupt(id, "the record names another id"));
    }
    Ok(tag)
}

fn encode(tag: &Tag) -> Vec<u8> {
    serde_json::to_vec(tag).expect("a tag serialises")
}

/// Creates the tag tables (so readers never meet a missing one).
pub(super) fn create(txn: &WriteTransaction) -> Result<()> {
    txn.open_table(TAGS)?;
    txn.open_table(TAG_PATHS)?;
    txn.open_table(TAG_HASHES)?;
    Ok(())
}

/// Every stored tag.
pub(super) fn load(txn: &redb::ReadTransaction) -> Result<TagBook> {
    let mut book = TagBook::default();
    for entry in txn.open_table(TAGS)?.iter()? {
        let (k, v) = entry?;
        book.put(decode(k.value(), v.value())?);
    }
    Ok(book)
}

fn get(txn: &WriteTransaction, id: u64) -> Result<Option<Tag>> {
    match txn.open_table(TAGS)?.get(id)? {
        Some(v) => Ok(Some(decode(id, v.value())?)),
        None => Ok(None),
    }
}

/// Writes `new` (replacing `old`, the same tag as stored) with its index entries.
fn put(
    txn: &WriteTransaction,
    old: Option<&Tag>,
    new: &Tag,
    out: &mut Vec<TagChange>,
) -> Result<()> {
    if old == Some(new) {
        return Ok(());
    }
    if let Some(old) = old {
        unindex(txn, old)?;
    }
    txn.open_table(TAGS)?
        .insert(new.id, encode(new).as_slice())?;
    txn.open_table(TAG_PATHS)?
        .insert((new.path.as_str(), new.id), ())?;
    txn.open_table(TAG_HASHES)?.insert((new.hash, new.id), ())?;
    out.push((new.id, Some(new.clone())));
    Ok(())
}

fn unindex(txn: &WriteTransaction, tag: &Tag) -> Result<()> {
    txn.open_table(TAG_PATHS)?
        .remove((tag.path.as_str(), tag.id))?;
    txn.open_table(TAG_HASHES)?.remove((tag.hash, tag.id))?;
    Ok(())
}

/// The ids of the tags at `path`.
fn ids_at(txn: &WriteTransaction, path: &str) -> Result<Vec<u64>> {
    let table = txn.open_table(TAG_PATHS)?;
    let mut ids = Vec::new();
    for entry in table.range((path, 0)..=(path, u64::MAX))? {
        ids.push(entry?.0.value().1);
    }
    Ok(ids)
}

/// The ids of the tags of content `hash`.
fn ids_of(txn: &WriteTransaction, hash: u64) -> Result<Vec<u64>> {
    let table = txn.open_table(TAG_HASHES)?;
    let mut ids = Vec::new();
    for entry in table.range((hash, 0)..=(hash, u64::MAX))? {
        ids.push(entry?.0.value().1);
    }
    Ok(ids)
}

/// Whether a take of the index has `path`.
fn has_take(txn: &WriteTransaction, path: &str) -> Result<bool> {
    Ok(txn.open_table(PATHS)?.get(path)?.is_some())
}

/// `tag` as it is on the take `record` whose frames' vectors are `vectors`.
fn on_take(tag: &Tag, record: &FileRecord, vectors: &[f32]) -> Tag {
    let now = tag.range.and_then(|(s, e)| fingerprint(vectors, s, e));
    moved_to(tag, record, now)
}

/// `tag` on the take `record`, whose frames in the tag's range now have fingerprint `now`
/// (`None`: the take lacks them): a range tag is stale where they differ.
fn moved_to(tag: &Tag, record: &FileRecord, now: Option<u64>) -> Tag {
    Tag {
        path: record.path.clone(),
        hash: record.hash,
        stale: tag.range.is_some() && now != Some(tag.fingerprint),
        ..tag.clone()
    }
}

/// A take indexed (new, or with new content): its tags follow the content, and orphans of
/// that content (of the same stack) come back to it.
pub(super) fn follow_indexed(
    txn: &WriteTransaction,
    record: &FileRecord,
    vectors: &[f32],
    out: &mut Vec<TagChange>,
) -> Result<()> {
    let stack = take::split_key(&record.path).1;
    let mut ids = ids_at(txn, &record.path)?;
    for id in ids_of(txn, record.hash)? {
        if ids.contains(&id) {
            continue;
        }
        let Some(tag) = get(txn, id)? else { continue };
        if take::split_key(&tag.path).1 == stack && !has_take(txn, &tag.path)? {
            ids.push(id);
        }
    }
    for id in ids {
        let Some(tag) = get(txn, id)? else { continue };
        put(txn, Some(&tag), &on_take(&tag, record, vectors), out)?;
    }
    Ok(())
}

/// A take renamed in place: its tags move with it.
pub(super) fn follow_rename(
    txn: &WriteTransaction,
    old: &str,
    new: &str,
    out: &mut Vec<TagChange>,
) -> Result<()> {
    if old == new {
        return Ok(());
    }
    for id in ids_at(txn, old)? {
        let Some(tag) = get(txn, id)? else { continue };
        let moved = Tag {
            path: new.to_string(),
            ..tag.clone()
        };
        put(txn, Some(&tag), &moved, out)?;
    }
    Ok(())
}

/// The next tag id (kept in the meta table: ids are never reused).
fn next_id(txn: &WriteTransaction) -> Result<u64> {
    let mut meta = txn.open_table(META)?;
    let next = match meta.get("next_tag_id")? {
        Some(v) => read_u64(v.value(), "next_tag_id")?,
        None => 1,
    };
    meta.insert("next_tag_id", (next + 1).to_le_bytes().as_slice())?;
    Ok(next)
}

/// The id of the take at `path`.
fn file_id_of(txn: &WriteTransaction, path: &str) -> Result<Option<u32>> {
    Ok(txn.open_table(PATHS)?.get(path)?.map(|v| v.value()))
}

/// The record of take `id`.
fn decode_file_at(txn: &WriteTransaction, id: u32) -> Result<Option<FileRecord>> {
    match txn.open_table(FILES)?.get(id)? {
        Some(v) => Ok(Some(decode_file(id, v.value())?)),
        None => Ok(None),
    }
}

/// The record of the take at `path`, if the index has it.
fn take_at(txn: &WriteTransaction, path: &str) -> Result<Option<FileRecord>> {
    match file_id_of(txn, path)? {
        Some(id) => decode_file_at(txn, id),
        None => Ok(None),
    }
}

/// The [`fingerprint`] of frames `range` of take `id`, reading only the chunks that hold
/// them; `None` when the take has fewer frames.
fn range_fingerprint(txn: &WriteTransaction, id: u32, range: (u32, u32)) -> Result<Option<u64>> {
    let table = txn.open_table(VECTORS)?;
    let mut frames = Vec::new();
    let whole = SpanReader::new(&table).read(id, range, pose::DIM, &mut frames)?;
    Ok(whole.then(|| fingerprint_of(&frames)))
}

/// Puts a new tag on the take at `new.path`; `None` when the index has no such take, or
/// (for a range) not those frames.
pub(super) fn add(
    txn: &WriteTransaction,
    new: &NewTag,
    out: &mut Vec<TagChange>,
) -> Result<Option<Tag>> {
    let Some(record) = take_at(txn, &new.path)? else {
        return Ok(None);
    };
    let fingerprint = match new.range {
        Some(range) => match range_fingerprint(txn, record.id, range)? {
            Some(f) => f,
            None => return Ok(None),
        },
        None => 0,
    };
    let tag = Tag {
        id: next_id(txn)?,
        path: record.path,
        hash: record.hash,
        range: new.range,
        fingerprint,
        stale: false,
        names: new.names.clone(),
        note: new.note.clone(),
        author: new.author.clone(),
        created_ms: new.created_ms,
    };
    put(txn, None, &tag, out)?;
    Ok(Some(tag))
}

/// Removes tag `id`; `None` when there is none.
pub(super) fn remove(
    txn: &WriteTransaction,
    id: u64,
    out: &mut Vec<TagChange>,
) -> Result<Option<Tag>> {
    let Some(tag) = get(txn, id)? else {
        return Ok(None);
    };
    unindex(txn, &tag)?;
    txn.open_table(TAGS)?.remove(id)?;
    out.push((id, None));
    Ok(Some(tag))
}

/// Merges exported tags (their ids ignored): a tag already here (the same author, time,
/// range, names and note, at the same path or of the same content) is skipped, so importing
/// twice adds nothing. A new one sits on the take at its path or, when there is none, on a
/// take of its content (and stack) or as an orphan; its staleness is worked out on the take
/// it lands on. Returns the tags added and the number skipped.
pub(super) fn import(
    txn: &WriteTransaction,
    tags: &[Tag],
    out: &mut Vec<TagChange>,
) -> Result<(Vec<Tag>, usize)> {
    let mut have: Vec<Tag> = Vec::new();
    for entry in txn.open_table(TAGS)?.iter()? {
        let (k, v) = entry?;
        have.push(decode(k.value(), v.value())?);
    }
    let by_content = indexed_by_content(txn)?;
    let (mut added, mut skipped) = (Vec::new(), 0);
    for t in tags {
        let seen = |h: &Tag| h.identity() == t.identity() && (h.path == t.path || h.hash == t.hash);
        if have.iter().any(seen) {
            skipped += 1;
            continue;
        }
        let mut tag = Tag {
            id: next_id(txn)?,
            ..t.clone()
        };
        let stack = take::split_key(&t.path).1.map(str::to_string);
        let home = match take_at(txn, &t.path)? {
            Some(found) => Some(found),
            None => match by_content.get(&(t.hash, stack)) {
                Some(path) => take_at(txn, path)?,
                None => None,
            },
        };
        if let Some(record) = home.filter(|r| r.state == FileState::Indexed) {
            let now = match tag.range {
                Some(range) => range_fingerprint(txn, record.id, range)?,
                None => None,
            };
            tag = moved_to(&tag, &record, now);
        }
        put(txn, None, &tag, out)?;
        have.push(tag.clone());
        added.push(tag);
    }
    Ok((added, skipped))
}

/// The first indexed take (in path order) of every (content hash, stack).
fn indexed_by_content(txn: &WriteTransaction) -> Result<HashMap<(u64, Option<String>), String>> {
    let mut out = HashMap::new();
    for entry in txn.open_table(PATHS)?.iter()? {
        let (path, id) = entry?;
        let Some(r) = decode_file_at(txn, id.value())? else {
            continue;
        };
        if r.state == FileState::Indexed {
            let stack = take::split_key(&r.path).1.map(str::to_string);
            out.entry((r.hash, stack))
                .or_insert_with(|| path.value().to_string());
        }
    }
    Ok(out)
}
