//! Building a generation from takes: the training samples ([`select_samples`]), a trained map
//! with its figures ([`train`]), every take's nodes on it ([`map_takes`]) and the clustering
//! ([`record`]). The daemon's retrain runs these steps one by one (it takes its writer lock
//! between training and mapping); [`build`] runs them in a row for the evaluation harness and
//! the examples.

use super::{Generation, GenerationRecord};
use crate::bmu::BmuSearcher;
use crate::cluster;
use crate::index::FileId;
use crate::map::Map;
use crate::samples::{self, SampleSet, TakeSource};
use crate::som::{self, Cooling, Init, SomError, TrainConfig, Trainer};
use std::collections::HashMap;
use std::sync::Arc;

/// Posture-vector floats gathered before [`map_takes`] maps them in parallel (8 M floats:
/// 32 MB, 140 k frames of 57 floats), so that memory stays bounded however large the archive.
pub const NODES_BATCH_FLOATS: usize = 8 << 20;

/// How a map is trained: the trainer, and what overrides its defaults for the sample count.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrainSpec {
    pub trainer: Trainer,
    /// `None`: [`som::default_grid`] of the sample count.
    pub grid: Option<(usize, usize)>,
    /// `None`: the trainer's own ([`Trainer::default_epochs`]).
    pub epochs: Option<usize>,
    /// `None`: the trainer's own ([`Trainer::default_cooling`]).
    pub cooling: Option<Cooling>,
    /// `None`: PCA.
    pub init: Option<Init>,
    pub seed: u64,
}

impl TrainSpec {
    /// The training configuration for `samples` samples.
    pub fn config(&self, samples: usize) -> TrainConfig {
        let mut config = TrainConfig::for_trainer(samples, self.trainer);
        if let Some((nx, ny)) = self.grid {
            (config.nx, config.ny) = (nx, ny);
        }
        config.epochs = self.epochs.unwrap_or(config.epochs);
        config.cooling = self.cooling.unwrap_or(config.cooling);
        config.init = self.init.unwrap_or(config.init);
        config.seed = self.seed;
        config
    }
}

/// The training samples of `takes` (`frames` frames of `dim` floats in all): the selection at
/// the ε that gives about `target` samples ([`samples::select_for_target_streamed`]).
pub fn select_samples(
    dim: usize,
    frames: usize,
    takes: &dyn TakeSource,
    target: usize,
) -> SampleSet {
    samples::select_for_target_streamed(dim, frames, takes, target)
}

/// A map trained on a sample set, before it is a generation.
#[derive(Debug, Clone)]
pub struct Trained {
    pub map: Map,
    pub config: TrainConfig,
    pub quantization_error: f32,
    pub topographic_error: f32,
    pub samples: u64,
}

/// Trains a map on `set` as `spec` says, with its quantisation and topographic errors.
/// `progress` is called after every epoch (epochs done, total); false cancels.
pub fn train(
    set: &SampleSet,
    spec: &TrainSpec,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Trained, SomError> {
    let config = spec.config(set.len());
    let map = som::train(set.vectors(), set.dim(), &config, progress)?;
    Ok(Trained {
        quantization_error: som::quantization_error(&map, set.vectors()),
        topographic_error: som::topographic_error(&map, set.vectors()),
        samples: set.len() as u64,
        map,
        config,
    })
}

/// The node of every frame of every take `takes` visits. Takes are gathered a batch
/// ([`NODES_BATCH_FLOATS`]) at a time into one buffer, whose frames [`BmuSearcher::bmus`]
/// maps in parallel chunks: most takes are shorter than one such chunk, and mapped one call
/// a take, the per-call set-up and the part tiles cost more than the frames.
pub fn map_takes(searcher: &BmuSearcher, takes: &dyn TakeSource) -> HashMap<FileId, Arc<[u32]>> {
    let mut nodes: HashMap<FileId, Arc<[u32]>> = HashMap::new();
    let dim = searcher.dim().max(1);
    let mut lengths: Vec<(FileId, usize)> = Vec::new();
    let mut floats: Vec<f32> = Vec::new();
    let map_batch =
        |lengths: &mut Vec<(FileId, usize)>, floats: &mut Vec<f32>, nodes: &mut HashMap<_, _>| {
            let mapped = searcher.bmus(floats);
            let mut at = 0;
            for &(id, frames) in lengths.iter() {
                nodes.insert(id, Arc::from(&mapped[at..at + frames]));
                at += frames;
            }
            lengths.clear();
            floats.clear();
        };
    takes.visit(&mut |id, vectors| {
        lengths.push((id, vectors.len() / dim));
        floats.extend_from_slice(&vectors[..vectors.len() / dim * dim]);
        if floats.len() >= NODES_BATCH_FLOATS {
            map_batch(&mut lengths, &mut floats, &mut nodes);
        }
    });
    map_batch(&mut lengths, &mut floats, &mut nodes);
    nodes
}

/// The record of generation `id` trained as `trained` (clustered here), `seconds` after
/// its retrain started.
pub fn record(trained: Trained, id: u64, seconds: f64) -> GenerationRecord {
    GenerationRecord {
        id,
        clustering: cluster::cluster(&trained.map),
        map: trained.map,
        quantization_error: trained.quantization_error,
        topographic_error: trained.topographic_error,
        samples: trained.samples,
        seconds,
        epochs: trained.config.epochs as u32,
        trainer: trained.config.trainer.name().into(),
    }
}

/// A generation built from takes, with the samples it was trained on.
#[derive(Debug, Clone)]
pub struct Built {
    pub samples: SampleSet,
    pub generation: Generation,
}

/// Every step in a row: samples for `target` (`None`: [`samples::default_target`] of the
/// takes' frames), the map, every take's nodes, the clustering, as generation `id`.
pub fn build(
    dim: usize,
    takes: &dyn TakeSource,
    target: Option<usize>,
    spec: &TrainSpec,
    id: u64,
) -> Result<Built, SomError> {
    let started = std::time::Instant::now();
    let mut frames = 0;
    takes.visit(&mut |_, v| frames += v.len() / dim.max(1));
    let target = target.unwrap_or_else(|| samples::default_target(frames));
    let set = select_samples(dim, frames, takes, target);
    let trained = train(&set, spec, &mut |_, _| true)?;
    let searcher = BmuSearcher::new(&trained.map);
    let nodes = map_takes(&searcher, takes);
    let record = record(trained, id, started.elapsed().as_secs_f64());
    Ok(Built {
        samples: set,
        generation: Generation::new(record, nodes),
    })
}
