//! A plain model of what the store holds, the random operations run on both, and what the
//! two show, to compare. The tags are modelled too: put on, removed, imported, and following
//! their takes through renames, new content and deletes ([`Model::follow_indexed`]).

use crate::store::tags::fingerprint;
use crate::store::{
    Change, FileRecord, FileState, GenerationRecord, IndexedTake, NewGeneration, NewTag, SampleRow,
    Store, StoreError, Tag, Track,
};
use motionmap_engine::cluster::Clustering;
use motionmap_engine::index::Run;
use motionmap_engine::map::Map;
use motionmap_engine::samples::Source;
use motionmap_engine::{pose, take as takes};
use proptest::prelude::*;
use std::collections::BTreeMap;

/// File ids the operations draw from: few, so that they keep meeting the same files.
pub(super) const IDS: u32 = 6;

/// Directories of new paths (one not ASCII, one with a space).
const DIRS: [&str; 4] = ["", "sub/", "deep/er/", "ünï cødé/"];

/// A sample: where it came from and its vector.
type Sample = (Source, Vec<f32>);

/// A sample as drawn: a pick among the stored files, its frame and its vector.
type SamplePick = (usize, u32, Vec<f32>);

/// What the store should hold, kept in plain maps.
#[derive(Debug, Clone, Default)]
pub(super) struct Model {
    files: BTreeMap<u32, FileRecord>,
    paths: BTreeMap<String, u32>,
    /// One past the largest file id ever written.
    next_file_id: u32,
    vectors: BTreeMap<u32, Vec<f32>>,
    /// file → its facts track.
    facts: BTreeMap<u32, Track>,
    /// In the order the store keeps them (new ones at the end).
    samples: Vec<Sample>,
    eps: Option<f32>,
    generations: BTreeMap<u64, GenerationRecord>,
    current: Option<u64>,
    /// (generation, file) → node of every frame.
    bmus: BTreeMap<(u64, u32), Vec<u32>>,
    tags: BTreeMap<u64, Tag>,
    next_tag_id: u64,
    /// Paths made so far (not store state: it keeps every new path fresh).
    made: u32,
}

/// An indexed take, owned.
#[derive(Debug, Clone)]
pub(super) struct Take {
    record: FileRecord,
    vectors: Vec<f32>,
    samples: Vec<Sample>,
    bmus: Option<(u64, Vec<u32>)>,
    facts: Option<Track>,
}

/// One change of [`Store::apply`], owned.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // a test model: clarity over size
pub(super) enum Edit {
    Record(FileRecord),
    Indexed(Take),
    Removed(u32),
}

/// One call of the store's write API, with its arguments.
#[derive(Debug, Clone)]
pub(super) enum Step {
    PutIndexed(Take),
    PutRecord(FileRecord),
    Remove(u32),
    Rename {
        old: String,
        record: FileRecord,
    },
    Apply(Vec<Edit>),
    Commit {
        record: GenerationRecord,
        bmus: Vec<(u32, Vec<u32>)>,
        samples: Option<(f32, Vec<Sample>)>,
    },
    AddTag(TagDraft),
    RemoveTag(u64),
    Import(Vec<Tag>),
}

/// A tag to put on: where, which frames, what it says.
#[derive(Debug, Clone)]
pub(super) struct TagDraft {
    path: String,
    range: Option<(u32, u32)>,
    names: Vec<String>,
    note: String,
    created_ms: i64,
}

/// A tag as drawn: a pick among the files (past them: a path no take has), its range, names
/// and note (few of each, so that imports meet equal ones).
#[derive(Debug, Clone)]
pub(super) struct TagSeed {
    pick: usize,
    range: Option<(u32, u32)>,
    names: Vec<String>,
    note: String,
    created_ms: i64,
}

/// The fields of a file record an operation draws.
#[derive(Debug, Clone)]
pub(super) struct RecordSeed {
    dir: usize,
    size: u64,
    mtime_ns: i64,
    hash: u64,
    frames: u32,
    frame_time: f32,
    error: Option<String>,
    skeleton: Option<String>,
}

/// An indexed take as drawn: its nodes are used when a map exists.
#[derive(Debug, Clone)]
pub(super) struct TakeSeed {
    record: RecordSeed,
    /// Appended to the file's stored vectors (its frames so far unchanged) instead of
    /// replacing them.
    extend: bool,
    vectors: Vec<f32>,
    samples: Vec<(u32, Vec<f32>)>,
    nodes: Vec<u32>,
    facts: Option<Track>,
}

/// A generation as drawn: its id step, its record, nodes for the first files, and maybe a
/// new sample set whose sources pick among the stored files.
#[derive(Debug, Clone)]
pub(super) struct GenSeed {
    step: u64,
    record: GenerationRecord,
    nodes: Vec<Vec<u32>>,
    samples: Option<(f32, Vec<SamplePick>)>,
}

/// An operation as drawn, before [`Model::plan`] fits it to the state. A `u32` is a file id
/// (below [`IDS`]); a `usize` picks among the stored files; a rename moves the file to a new
/// path when its `bool` says so, else only refreshes its mtime (as for a touched file).
#[derive(Debug, Clone)]
pub(super) enum Op {
    Index(u32, TakeSeed),
    Record(u32, RecordSeed),
    Remove(u32),
    Rename(usize, RecordSeed, bool),
    Batch(Vec<Op>),
    Commit(GenSeed),
    Tag(TagSeed),
    /// Removes a pick among the tags (past them: an id no tag has).
    Untag(usize),
    /// Imports the tags picked (each moved to another path when its `bool` says so) and
    /// new ones.
    Import(Vec<(usize, bool)>, Vec<TagSeed>),
}

fn float() -> impl Strategy<Value = f32> {
    prop_oneof![Just(0.0f32), Just(-0.0f32), -1e3f32..1e3f32]
}

fn floats(max: usize) -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec(float(), 0..max)
}

fn record_seed() -> impl Strategy<Value = RecordSeed> {
    (
        0..DIRS.len(),
        any::<u64>(),
        any::<i64>(),
        // Few hashes, so that contents come back.
        prop_oneof![0u64..3, any::<u64>()],
        any::<u32>(),
        0f32..1.0,
        prop::option::of("[a-zé:`{ 0-9]{1,12}"),
        prop::option::of("[a-z/]{0,8}\\.asf"),
    )
        .prop_map(
            |(dir, size, mtime_ns, hash, frames, frame_time, error, skeleton)| RecordSeed {
                dir,
                size,
                mtime_ns,
                hash,
                frames,
                frame_time,
                error,
                skeleton,
            },
        )
}

/// A facts track of a few frames (its arrays of one length, their values any).
fn track() -> impl Strategy<Value = Track> {
    (0usize..5).prop_flat_map(|n| {
        let f64s = || prop::collection::vec(-1e6f64..1e6, n);
        let u32s = || prop::collection::vec(any::<u32>(), n);
        (
            float(),
            (f64s(), prop::collection::vec(float(), n)),
            (u32s(), u32s()),
            (f64s(), prop::collection::vec(float(), n)),
        )
            .prop_map(
                |(frame_time, (distance, heading), (planted, feet), (slide, pelvis))| Track {
                    frame_time,
                    distance,
                    heading,
                    planted,
                    feet,
                    slide,
                    pelvis,
                },
            )
    })
}

/// Whole frames of posture vectors (few values, so that frames repeat).
fn frames() -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec(
        prop_oneof![
            Just(vec![0.5f32; pose::DIM]),
            prop::collection::vec(float(), pose::DIM)
        ],
        0..4,
    )
    .prop_map(|f| f.concat())
}

fn tag_seed() -> impl Strategy<Value = TagSeed> {
    (
        0usize..8,
        prop::option::of((0u32..4, 0u32..3)),
        prop::collection::vec(prop_oneof![Just("jump"), Just("ok"), Just("ünï")], 1..3),
        prop_oneof![Just(""), Just("a note"), Just("clean-up: feet")],
        0i64..3,
    )
        .prop_map(|(pick, range, names, note, created_ms)| {
            let mut names: Vec<String> = names.into_iter().map(String::from).collect();
            names.sort();
            names.dedup();
            TagSeed {
                pick,
                range: range.map(|(s, n)| (s, s + n)),
                names,
                note: note.into(),
                created_ms,
            }
        })
}

fn take_seed() -> impl Strategy<Value = TakeSeed> {
    (
        record_seed(),
        any::<bool>(),
        frames(),
        prop::collection::vec((0u32..12, floats(4)), 0..3),
        // Few nodes, so that frames share them and runs are longer than one frame.
        prop::collection::vec(0u32..4, 0..12),
        prop::option::of(track()),
    )
        .prop_map(
            |(record, extend, vectors, samples, nodes, facts)| TakeSeed {
                record,
                extend,
                vectors,
                samples,
                nodes,
                facts,
            },
        )
}

fn generation_record() -> impl Strategy<Value = GenerationRecord> {
    (1usize..4, 1usize..4, 1usize..3).prop_flat_map(|(nx, ny, dim)| {
        let n = nx * ny;
        (
            prop::collection::vec(float(), n * dim),
            prop::collection::vec(0u32..3, n),
            prop::collection::vec(any::<bool>(), n),
            prop::collection::vec(0u32..n as u32, 0..3),
            (float(), float(), any::<u64>(), -1e6f64..1e6, any::<u32>()),
            "[a-zé-]{0,8}",
        )
            .prop_map(move |(nodes, labels, borders, icons, figures, trainer)| {
                let (quantization_error, topographic_error, samples, seconds, epochs) = figures;
                GenerationRecord {
                    id: 0,
                    map: Map { nx, ny, dim, nodes },
                    clustering: Clustering {
                        labels,
                        borders,
                        icons,
                    },
                    quantization_error,
                    topographic_error,
                    samples,
                    seconds,
                    epochs,
                    trainer,
                }
            })
    })
}

fn gen_seed() -> impl Strategy<Value = GenSeed> {
    (
        1u64..3,
        generation_record(),
        prop::collection::vec(prop::collection::vec(0u32..4, 0..8), 0..IDS as usize),
        prop::option::of((
            0f32..1.0,
            prop::collection::vec((any::<usize>(), 0u32..12, floats(4)), 0..5),
        )),
    )
        .prop_map(|(step, record, nodes, samples)| GenSeed {
            step,
            record,
            nodes,
            samples,
        })
}

/// One change inside a batch.
fn edit() -> impl Strategy<Value = Op> {
    prop_oneof![
        3 => (0..IDS, take_seed()).prop_map(|(id, t)| Op::Index(id, t)),
        1 => (0..IDS, record_seed()).prop_map(|(id, r)| Op::Record(id, r)),
        1 => (0..IDS).prop_map(Op::Remove),
    ]
}

/// Any operation of the write API.
pub(super) fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (0..IDS, take_seed()).prop_map(|(id, t)| Op::Index(id, t)),
        2 => (0..IDS, record_seed()).prop_map(|(id, r)| Op::Record(id, r)),
        2 => (0..IDS).prop_map(Op::Remove),
        2 => (any::<usize>(), record_seed(), any::<bool>())
            .prop_map(|(pick, r, moved)| Op::Rename(pick, r, moved)),
        2 => prop::collection::vec(edit(), 0..5).prop_map(Op::Batch),
        2 => gen_seed().prop_map(Op::Commit),
        3 => tag_seed().prop_map(Op::Tag),
        1 => (0usize..6).prop_map(Op::Untag),
        1 => (
            prop::collection::vec((0usize..6, any::<bool>()), 0..4),
            prop::collection::vec(tag_seed(), 0..2)
        )
            .prop_map(|(picks, new)| Op::Import(picks, new)),
    ]
}

/// The runs of one file's nodes: maximal stretches of one node, as (node, start, end) with
/// `end` inclusive. Written here rather than taken from the engine, to check the store's.
fn runs_of(nodes: &[u32]) -> Vec<(u32, u32, u32)> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=nodes.len() {
        if i == nodes.len() || nodes[i] != nodes[start] {
            out.push((nodes[start], start as u32, i as u32 - 1));
            start = i;
        }
    }
    out
}

impl Model {
    /// Fits `op` to the state, in the store's contract as the daemon keeps it: a file keeps
    /// its path except through a rename, no two files share a path, nodes are written on the
    /// current generation, samples come from stored files, generation ids grow. `None` when
    /// `op` has nothing to act on (a rename with no files).
    pub(super) fn plan(&mut self, op: &Op) -> Option<Step> {
        Some(match op {
            Op::Index(id, seed) => Step::PutIndexed(self.take(*id, seed)),
            Op::Record(id, seed) => Step::PutRecord(self.record(*id, seed)),
            Op::Remove(id) => Step::Remove(*id),
            Op::Rename(pick, seed, moved) => {
                let ids: Vec<u32> = self.files.keys().copied().collect();
                let old = self.files[ids.get(pick % ids.len().max(1))?].clone();
                let path = match moved {
                    true => self.fresh_path(old.id, seed.dir),
                    false => old.path.clone(),
                };
                let record = FileRecord {
                    path,
                    mtime_ns: seed.mtime_ns,
                    ..old.clone()
                };
                Step::Rename {
                    old: old.path,
                    record,
                }
            }
            Op::Batch(ops) => {
                // Each change meets the state the ones before it left.
                let mut scratch = self.clone();
                let mut edits = Vec::new();
                for op in ops {
                    let edit = match scratch.plan(op)? {
                        Step::PutIndexed(t) => Edit::Indexed(t),
                        Step::PutRecord(r) => Edit::Record(r),
                        Step::Remove(id) => Edit::Removed(id),
                        _ => unreachable!("a batch holds changes only"),
                    };
                    scratch.apply_edit(&edit);
                    edits.push(edit);
                }
                self.made = scratch.made;
                Step::Apply(edits)
            }
            Op::Commit(seed) => self.generation(seed),
            Op::Tag(seed) => Step::AddTag(self.draft(seed)),
            Op::Untag(pick) => {
                let ids: Vec<u64> = self.tags.keys().copied().collect();
                Step::RemoveTag(ids.get(*pick).copied().unwrap_or(self.next_tag_id + 7))
            }
            Op::Import(picks, new) => {
                let have: Vec<&Tag> = self.tags.values().collect();
                let mut out: Vec<Tag> = (picks.iter())
                    .filter_map(|(pick, moved)| {
                        let t = (*have.get(pick % have.len().max(1))?).clone();
                        Some(match moved {
                            true => Tag {
                                path: format!("elsewhere/{}", t.path),
                                ..t
                            },
                            false => t,
                        })
                    })
                    .collect();
                for seed in new {
                    let d = self.draft(seed);
                    out.push(Tag {
                        id: 0,
                        path: d.path,
                        hash: (seed.pick % 3) as u64,
                        range: d.range,
                        fingerprint: 5,
                        stale: true,
                        names: d.names,
                        note: d.note,
                        author: "imported".into(),
                        created_ms: d.created_ms,
                    });
                }
                Step::Import(out)
            }
        })
    }

    fn draft(&self, seed: &TagSeed) -> TagDraft {
        let paths: Vec<&String> = self.paths.keys().collect();
        TagDraft {
            path: paths
                .get(seed.pick)
                .map_or_else(|| format!("gone/{}.bvh", seed.pick), |p| p.to_string()),
            range: seed.range,
            names: seed.names.clone(),
            note: seed.note.clone(),
            created_ms: seed.created_ms,
        }
    }

    fn fresh_path(&mut self, id: u32, dir: usize) -> String {
        self.made += 1;
        format!("{}{id}-{}.bvh", DIRS[dir % DIRS.len()], self.made)
    }

    fn record(&mut self, id: u32, seed: &RecordSeed) -> FileRecord {
        let path = match self.files.get(&id) {
            Some(f) => f.path.clone(),
            None => self.fresh_path(id, seed.dir),
        };
        FileRecord {
            id,
            path,
            size: seed.size,
            mtime_ns: seed.mtime_ns,
            hash: seed.hash,
            state: match seed.error {
                Some(_) => FileState::Failed,
                None => FileState::Pending,
            },
            frames: seed.frames,
            frame_time: seed.frame_time,
            error: seed.error.clone(),
            skeleton: seed.skeleton.clone(),
        }
    }

    fn take(&mut self, id: u32, seed: &TakeSeed) -> Take {
        let record = FileRecord {
            state: FileState::Indexed,
            error: None,
            ..self.record(id, &seed.record)
        };
        let vectors = match (seed.extend, self.vectors.get(&id)) {
            (true, Some(old)) => [old.as_slice(), &seed.vectors].concat(),
            _ => seed.vectors.clone(),
        };
        Take {
            record,
            vectors,
            samples: (seed.samples.iter())
                .map(|(frame, v)| {
                    (
                        Source {
                            file: id,
                            frame: *frame,
                        },
                        v.clone(),
                    )
                })
                .collect(),
            bmus: self.current.map(|g| (g, seed.nodes.clone())),
            facts: seed.facts.clone(),
        }
    }

    fn generation(&self, seed: &GenSeed) -> Step {
        let last = self.generations.keys().next_back().copied().unwrap_or(0);
        let record = GenerationRecord {
            id: last + seed.step,
            ..seed.record.clone()
        };
        let ids: Vec<u32> = self.files.keys().copied().collect();
        let bmus = ids
            .iter()
            .copied()
            .zip(seed.nodes.iter().cloned())
            .collect();
        let samples = seed.samples.as_ref().map(|(eps, picks)| {
            let rows = (picks.iter())
                .filter(|_| !ids.is_empty())
                .map(|(pick, frame, v)| {
                    let file = ids[pick % ids.len()];
                    (
                        Source {
                            file,
                            frame: *frame,
                        },
                        v.clone(),
                    )
                })
                .collect();
            (*eps, rows)
        });
        Step::Commit {
            record,
            bmus,
            samples,
        }
    }

    fn write_record(&mut self, r: &FileRecord) {
        self.files.insert(r.id, r.clone());
        self.paths.insert(r.path.clone(), r.id);
        self.next_file_id = self.next_file_id.max(r.id + 1);
    }

    /// Drops everything derived from file `id`.
    fn drop_data(&mut self, id: u32) {
        self.vectors.remove(&id);
        self.facts.remove(&id);
        self.samples.retain(|(s, _)| s.file != id);
        self.bmus.retain(|&(_, file), _| file != id);
    }

    fn apply_edit(&mut self, edit: &Edit) {
        match edit {
            Edit::Record(r) => {
                self.drop_data(r.id);
                self.write_record(r);
            }
            Edit::Indexed(t) => {
                let id = t.record.id;
                self.drop_data(id);
                self.write_record(&t.record);
                self.vectors.insert(id, t.vectors.clone());
                if let Some(track) = &t.facts {
                    self.facts.insert(id, track.clone());
                }
                self.samples.extend(t.samples.iter().cloned());
                if let Some((g, nodes)) = &t.bmus {
                    self.bmus.insert((*g, id), nodes.clone());
                }
                self.follow_indexed(&t.record, &t.vectors);
            }
            Edit::Removed(id) => {
                if let Some(old) = self.files.remove(id) {
                    self.paths.remove(&old.path);
                }
                self.drop_data(*id);
            }
        }
    }

    /// The state after `step`.
    pub(super) fn apply(&mut self, step: &Step) {
        match step {
            Step::PutIndexed(t) => self.apply_edit(&Edit::Indexed(t.clone())),
            Step::PutRecord(r) => self.apply_edit(&Edit::Record(r.clone())),
            Step::Remove(id) => self.apply_edit(&Edit::Removed(*id)),
            Step::Rename { old, record } => {
                self.paths.remove(old);
                self.write_record(record);
                for t in self.tags.values_mut().filter(|t| &t.path == old) {
                    t.path = record.path.clone();
                }
            }
            Step::AddTag(d) => self.add_tag(d),
            Step::RemoveTag(id) => {
                self.tags.remove(id);
            }
            Step::Import(tags) => self.import(tags),
            Step::Apply(edits) => edits.iter().for_each(|e| self.apply_edit(e)),
            Step::Commit {
                record,
                bmus,
                samples,
            } => {
                let g = record.id;
                self.generations.insert(g, record.clone());
                // Older generations keep their record, not their nodes.
                self.bmus.retain(|&(gen_id, _), _| gen_id == g);
                for (file, nodes) in bmus {
                    self.bmus.insert((g, *file), nodes.clone());
                }
                if let Some((eps, rows)) = samples {
                    self.eps = Some(*eps);
                    self.samples = rows.clone();
                }
                self.current = Some(g);
            }
        }
    }

    /// A take indexed: the tags at its path, and orphans of its content and stack, follow it.
    fn follow_indexed(&mut self, record: &FileRecord, vectors: &[f32]) {
        let stack = takes::split_key(&record.path).1;
        let paths = &self.paths;
        for t in self.tags.values_mut() {
            let orphan_here = t.hash == record.hash
                && takes::split_key(&t.path).1 == stack
                && !paths.contains_key(&t.path);
            if t.path == record.path || orphan_here {
                *t = on_take(t, record, vectors);
            }
        }
    }

    fn add_tag(&mut self, d: &TagDraft) {
        let Some(&id) = self.paths.get(&d.path) else {
            return;
        };
        let record = &self.files[&id];
        let vectors = self.vectors.get(&id).map_or(&[][..], |v| v.as_slice());
        let fp = match d.range {
            Some((s, e)) => match fingerprint(vectors, s, e) {
                Some(f) => f,
                None => return,
            },
            None => 0,
        };
        self.next_tag_id = self.next_tag_id.max(1);
        let tag = Tag {
            id: self.next_tag_id,
            path: d.path.clone(),
            hash: record.hash,
            range: d.range,
            fingerprint: fp,
            stale: false,
            names: d.names.clone(),
            note: d.note.clone(),
            author: "alice".into(),
            created_ms: d.created_ms,
        };
        self.next_tag_id += 1;
        self.tags.insert(tag.id, tag);
    }

    fn import(&mut self, incoming: &[Tag]) {
        for t in incoming {
            let key = |h: &Tag| {
                (
                    h.author.clone(),
                    h.created_ms,
                    h.range,
                    h.names.clone(),
                    h.note.clone(),
                )
            };
            if (self.tags.values())
                .any(|h| key(h) == key(t) && (h.path == t.path || h.hash == t.hash))
            {
                continue;
            }
            self.next_tag_id = self.next_tag_id.max(1);
            let mut tag = Tag {
                id: self.next_tag_id,
                ..t.clone()
            };
            self.next_tag_id += 1;
            let stack = takes::split_key(&t.path).1;
            let home = self.paths.get(&t.path).copied().or_else(|| {
                (self.paths.values())
                    .map(|id| &self.files[id])
                    .find(|r| {
                        r.state == FileState::Indexed
                            && r.hash == t.hash
                            && takes::split_key(&r.path).1 == stack
                    })
                    .map(|r| r.id)
            });
            if let Some(r) = home
                .map(|id| &self.files[&id])
                .filter(|r| r.state == FileState::Indexed)
            {
                let vectors = self.vectors.get(&r.id).map_or(&[][..], |v| v.as_slice());
                tag = on_take(&tag, r, vectors);
            }
            self.tags.insert(tag.id, tag);
        }
    }

    /// The runs table: (generation, node, file) → (start, end) pairs.
    fn runs(&self) -> BTreeMap<(u64, u32, u32), Vec<(u32, u32)>> {
        let mut out: BTreeMap<_, Vec<_>> = BTreeMap::new();
        for (&(g, file), nodes) in &self.bmus {
            for (node, start, end) in runs_of(nodes) {
                out.entry((g, node, file)).or_default().push((start, end));
            }
        }
        out
    }

    /// What the store should show.
    pub(super) fn view(&self) -> View {
        let g = self.current;
        let runs = self.runs();
        let of_current = |gen_id: u64| Some(gen_id) == g;
        View {
            files: self.files.values().cloned().collect(),
            next_file_id: self.next_file_id,
            eps: self.eps,
            samples: self.samples.clone(),
            generation: g.map(|g| self.generations[&g].clone()),
            bmus: (self.bmus.iter())
                .filter(|((gen_id, _), _)| of_current(*gen_id))
                .map(|(&(_, file), nodes)| (file, nodes.clone()))
                .collect(),
            runs: (runs.iter())
                .filter(|((gen_id, _, _), _)| of_current(*gen_id))
                .flat_map(|(&(_, node, file), pairs)| {
                    (pairs.iter()).map(move |&(start, end)| (node, Run { file, start, end }))
                })
                .collect(),
            vectors: (0..IDS)
                .map(|id| self.vectors.get(&id).cloned().unwrap_or_default())
                .collect(),
            facts: self.facts.iter().map(|(&id, t)| (id, t.clone())).collect(),
            counts: vec![
                ("files", self.files.len() as u64),
                ("paths", self.paths.len() as u64),
                (
                    "vector chunks",
                    self.vectors
                        .values()
                        .map(|v| (v.len() * 4).div_ceil(crate::store::vectors::CHUNK_BYTES) as u64)
                        .sum(),
                ),
                ("samples", self.samples.len() as u64),
                ("generations", self.generations.len() as u64),
                ("bmus", self.bmus.len() as u64),
                ("runs", runs.len() as u64),
                ("facts", self.facts.len() as u64),
                ("tags", self.tags.len() as u64),
            ],
            tags: self.tags.values().cloned().collect(),
        }
    }
}

/// `tag` on the take `record` with frames `vectors`, as the store puts it there.
fn on_take(tag: &Tag, record: &FileRecord, vectors: &[f32]) -> Tag {
    Tag {
        path: record.path.clone(),
        hash: record.hash,
        stale: tag
            .range
            .is_some_and(|(s, e)| fingerprint(vectors, s, e) != Some(tag.fingerprint)),
        ..tag.clone()
    }
}

/// What a store shows through its read API (or a model says it should).
#[derive(Debug, PartialEq)]
pub(super) struct View {
    files: Vec<FileRecord>,
    next_file_id: u32,
    eps: Option<f32>,
    samples: Vec<Sample>,
    generation: Option<GenerationRecord>,
    bmus: Vec<(u32, Vec<u32>)>,
    runs: Vec<(u32, Run)>,
    /// Of every file id below [`IDS`], by id.
    vectors: Vec<Vec<f32>>,
    /// By file id.
    facts: Vec<(u32, Track)>,
    counts: Vec<(&'static str, u64)>,
    /// By id.
    tags: Vec<Tag>,
}

impl View {
    /// Reads everything `store` shows: [`Store::load`], the vectors of every id below
    /// [`IDS`] one by one and through [`Store::visit_vectors`] (which must agree), the
    /// row counts.
    pub(super) fn of(store: &Store) -> Result<View, StoreError> {
        let snap = store.load()?;
        let vectors: Vec<Vec<f32>> = (0..IDS)
            .map(|id| store.vectors(id))
            .collect::<Result<_, _>>()?;
        // Forth and back, so that the reused buffer is met after a longer take.
        let ids: Vec<u32> = (0..IDS).chain((0..IDS).rev()).collect();
        let mut visited = Vec::new();
        store.visit_vectors(&ids, &mut |id, v| {
            visited.push((id, v.to_vec()));
            true
        })?;
        let want: Vec<(u32, Vec<f32>)> = (ids.iter())
            .map(|&id| (id, vectors[id as usize].clone()))
            .collect();
        assert_eq!(visited, want, "visit_vectors and vectors disagree");
        let tags: Vec<Tag> = store.tags().iter().cloned().collect();
        let stored = store.handle.read(|db| {
            use redb::ReadableDatabase;
            crate::store::tags::load(&db.begin_read()?)
        })?;
        assert_eq!(
            stored.iter().cloned().collect::<Vec<_>>(),
            tags,
            "the tags in memory are not those stored"
        );
        Ok(View {
            files: snap.files,
            next_file_id: snap.next_file_id,
            eps: snap.eps,
            samples: snap.samples,
            generation: snap.generation,
            bmus: snap.bmus,
            runs: snap.runs,
            vectors,
            facts: snap.facts,
            counts: store.counts()?,
            tags,
        })
    }
}

impl Take {
    fn rows(&self) -> Vec<SampleRow<'_>> {
        (self.samples.iter())
            .map(|(s, v)| (*s, v.as_slice()))
            .collect()
    }

    fn indexed<'a>(&'a self, rows: &'a [SampleRow<'a>]) -> IndexedTake<'a> {
        IndexedTake {
            record: &self.record,
            vectors: &self.vectors,
            new_samples: rows,
            bmus: self.bmus.as_ref().map(|(g, n)| (*g, n.as_slice())),
            facts: self.facts.as_ref(),
        }
    }
}

impl Step {
    /// Calls the store's write API.
    pub(super) fn run(&self, store: &Store) -> Result<(), StoreError> {
        match self {
            Step::PutIndexed(t) => store.put_indexed(&t.indexed(&t.rows())),
            Step::PutRecord(r) => store.put_file_record(r),
            Step::Remove(id) => store.remove_file(*id),
            Step::Rename { old, record } => store.rename_file(record.id, old, record),
            Step::Apply(edits) => {
                let rows: Vec<_> = (edits.iter())
                    .map(|e| match e {
                        Edit::Indexed(t) => t.rows(),
                        _ => Vec::new(),
                    })
                    .collect();
                let changes: Vec<Change> = (edits.iter().zip(&rows))
                    .map(|(e, rows)| match e {
                        Edit::Record(r) => Change::Record(r),
                        Edit::Indexed(t) => Change::Indexed(t.indexed(rows)),
                        Edit::Removed(id) => Change::Removed(*id),
                    })
                    .collect();
                store.apply(&changes)
            }
            Step::Commit {
                record,
                bmus,
                samples,
            } => {
                let bmus: Vec<(u32, &[u32])> =
                    bmus.iter().map(|(f, n)| (*f, n.as_slice())).collect();
                let rows: Option<(f32, Vec<SampleRow>)> = samples.as_ref().map(|(eps, s)| {
                    (
                        *eps,
                        s.iter().map(|(src, v)| (*src, v.as_slice())).collect(),
                    )
                });
                store.commit_generation(&NewGeneration {
                    record,
                    bmus: &bmus,
                    samples: rows.as_ref().map(|(eps, rows)| (*eps, rows.as_slice())),
                })
            }
            Step::AddTag(d) => store
                .add_tag(NewTag {
                    path: d.path.clone(),
                    range: d.range,
                    names: d.names.clone(),
                    note: d.note.clone(),
                    author: "alice".into(),
                    created_ms: d.created_ms,
                })
                .map(drop),
            Step::RemoveTag(id) => store.remove_tag(*id).map(drop),
            Step::Import(tags) => store.import_tags(tags).map(drop),
        }
    }
}
