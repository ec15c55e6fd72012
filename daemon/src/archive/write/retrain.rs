//! Retraining: samples (kept, or re-selected from every indexed take), a new map, every
//! take's nodes on it, and the swap to the new generation in one store transaction, each
//! step the engine's ([`motionmap_engine::generation::build`]). Indexing goes on meanwhile;
//! takes that land during the training are replayed into the new generation's sample set at
//! the commit.

use super::indexer::Indexer;
use crate::archive::shared::Event;
use crate::archive::status::Progress;
use crate::archive::stored::StoredTakes;
use crate::background;
use crate::error::{Error, Result};
use crate::request::Retrain;
use crate::store::NewGeneration;
use motionmap_engine::bmu::BmuSearcher;
use motionmap_engine::generation::build::{self, TrainSpec, Trained};
use motionmap_engine::generation::{Generation, GenerationRecord};
use motionmap_engine::pose;
use motionmap_engine::samples::{self, SampleSet, Source};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// Every take's nodes on a map, by id.
type TakeNodes = HashMap<u32, Arc<[u32]>>;

impl Indexer {
    /// Trains a new generation and swaps it in. Blocks; `progress` is called as it goes.
    pub fn retrain(
        &self,
        opts: &Retrain,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<GenerationRecord> {
        {
            let mut t = self.training.lock().unwrap_or_else(|e| e.into_inner());
            if t.is_some() {
                return Err(Error::Busy("a retrain is already running".into()));
            }
            *t = Some(Progress {
                stage: "samples",
                epoch: 0,
                epochs: 0,
            });
        }
        let result = self.retrain_stages(opts, progress);
        *self.training.lock().unwrap_or_else(|e| e.into_inner()) = None;
        self.writer().during_training = None;
        result
    }

    fn set_progress(&self, p: Progress, progress: &mut dyn FnMut(&Progress)) {
        progress(&p);
        *self.training.lock().unwrap_or_else(|e| e.into_inner()) = Some(p);
    }

    fn retrain_stages(
        &self,
        opts: &Retrain,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<GenerationRecord> {
        let started = Instant::now();
        let (current, reselected) = self.training_samples(opts)?;
        let set = reselected
            .as_ref()
            .or(current.as_ref())
            .filter(|s| !s.is_empty())
            .ok_or_else(|| Error::Busy("no samples to train on".into()))?;
        let selected_at = started.elapsed();
        let trained = self.train_map(set, opts, progress)?;
        let trained_at = started.elapsed();
        let epochs = trained.config.epochs;
        let stage = "indexing";
        self.set_progress(
            Progress {
                stage,
                epoch: epochs,
                epochs,
            },
            progress,
        );
        let (record, nodes_s) = self.commit(trained, reselected, started)?;
        let done = started.elapsed().as_secs_f64();
        tracing::info!(
            generation = record.id,
            samples_s = selected_at.as_secs_f64(),
            train_s = (trained_at - selected_at).as_secs_f64(),
            nodes_s,
            commit_s = done - trained_at.as_secs_f64() - nodes_s,
            "retrain stages"
        );
        self.shared.emit(Event::Generation { id: record.id });
        Ok(record)
    }

    /// The current sample set, and a re-selection over every indexed take when the request
    /// (or a first map) asks for a target count.
    fn training_samples(&self, opts: &Retrain) -> Result<(Option<SampleSet>, Option<SampleSet>)> {
        let (current, takes) = {
            let mut w = self.writer();
            w.during_training = Some(Vec::new());
            (w.samples.clone(), self.shared.serving().distinct_indexed())
        };
        if takes.firsts.is_empty() {
            return Err(Error::Busy("no indexed takes to train on".into()));
        }
        let target = match (opts.target_samples, &current) {
            (Some(t), _) => Some(Some(t)),
            // The first map picks its ε for the configured (or default) target.
            (None, None) => Some(self.defaults.target_samples),
            (None, Some(_)) => None,
        };
        let Some(target) = target else {
            return Ok((current, None));
        };
        // Copies add no samples: the search and the selection see each content once.
        let frames = takes.frames;
        let target = target.unwrap_or_else(|| samples::default_target(frames));
        let stored = StoredTakes::new(&self.shared.store, takes.firsts).paced();
        let set = build::select_samples(pose::DIM, frames, &stored, target);
        stored.check()?;
        Ok((current, Some(set)))
    }

    /// Trains the map on `set` ([`build::train`]), reporting epochs at most every 100 ms.
    fn train_map(
        &self,
        set: &SampleSet,
        opts: &Retrain,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Trained> {
        let spec = TrainSpec {
            trainer: opts.trainer.unwrap_or(self.defaults.trainer),
            grid: opts.grid,
            epochs: opts.epochs.or(self.defaults.epochs),
            seed: self.defaults.seed,
            ..TrainSpec::default()
        };
        let mut last = Instant::now();
        let mut pacer = background::Pacer::new();
        build::train(set, &spec, &mut |epoch, epochs| {
            pacer.step();
            if last.elapsed().as_millis() >= 100 || epoch == epochs {
                last = Instant::now();
                let stage = "training";
                self.set_progress(
                    Progress {
                        stage,
                        epoch,
                        epochs,
                    },
                    progress,
                );
            }
            true
        })
        .map_err(|e| Error::BadArgument(e.to_string()))
    }

    /// Replays the takes that landed while training into the re-selected set (their new
    /// samples are what the new map has not seen) and returns the new staleness.
    fn replay_landed(
        &self,
        landed: Vec<(u32, bool)>,
        new_set: Option<&mut SampleSet>,
        current: Option<&SampleSet>,
        trained_samples: u64,
    ) -> Result<u64> {
        let Some(set) = new_set else {
            return Ok(current.map_or(0, |s| (s.len() as u64).saturating_sub(trained_samples)));
        };
        let mut added = 0u64;
        for (id, indexed) in landed {
            set.remove_file(id);
            if indexed {
                let before = set.len();
                set.add_take(id, &self.shared.store.vectors(id)?);
                added += (set.len() - before) as u64;
            }
        }
        Ok(added)
    }

    /// Every indexed take's nodes on the new map ([`build::map_takes`]): each content is
    /// mapped once, its copies share the nodes. Returns them with the seconds it took.
    fn map_indexed(&self, map: &BmuSearcher) -> Result<(TakeNodes, f64)> {
        let started = Instant::now();
        let takes = self.shared.serving().distinct_indexed();
        // In key order, so that the store's pages are read in order (ids are its keys).
        let mut firsts = takes.firsts.clone();
        firsts.sort_unstable();
        // Not paced: this runs under the writer lock, which a landing take waits for.
        let stored = StoredTakes::new(&self.shared.store, firsts);
        let nodes = build::map_takes(map, &stored);
        stored.check()?;
        let all = takes
            .all
            .iter()
            .map(|(id, first)| (*id, nodes[first].clone()))
            .collect();
        Ok((all, started.elapsed().as_secs_f64()))
    }

    /// Maps every indexed take onto the new map and swaps the generation in, in one store
    /// transaction, holding the writer so no take lands in between. Returns the record and
    /// the seconds spent mapping frames.
    fn commit(
        &self,
        trained: Trained,
        reselected: Option<SampleSet>,
        started: Instant,
    ) -> Result<(GenerationRecord, f64)> {
        let mut w = self.writer();
        let landed = w.during_training.take().unwrap_or_default();
        let mut new_set = reselected;
        let staleness = self.replay_landed(
            landed,
            new_set.as_mut(),
            w.samples.as_ref(),
            trained.samples,
        )?;
        let (nodes, nodes_s) = self.map_indexed(&BmuSearcher::new(&trained.map))?;
        let id = self
            .shared
            .serving()
            .generation
            .as_ref()
            .map_or(1, |g| g.id() + 1);
        let record = build::record(trained, id, started.elapsed().as_secs_f64());
        let sample_rows: Option<Vec<(Source, &[f32])>> = new_set.as_ref().map(|s| {
            s.sources()
                .iter()
                .copied()
                .zip(s.vectors().chunks_exact(pose::DIM))
                .collect()
        });
        let bmu_rows: Vec<(u32, &[u32])> = nodes.iter().map(|(f, b)| (*f, &b[..])).collect();
        self.shared.store.commit_generation(&NewGeneration {
            record: &record,
            bmus: &bmu_rows,
            samples: new_set
                .as_ref()
                .zip(sample_rows.as_deref())
                .map(|(s, rows)| (s.eps(), rows)),
        })?;
        drop(bmu_rows);
        let generation = Generation::new(record.clone(), nodes);
        if let Some(set) = new_set {
            w.samples = Some(set);
        }
        w.staleness = staleness;
        self.shared.serving_mut().generation = Some(generation);
        Ok((record, nodes_s))
    }
}
