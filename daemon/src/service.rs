//! The gRPC service (`motionmap.v1.MotionMap`): validates each request, converts proto types
//! into engine types, calls the archive and converts back. The one mapping of archive errors
//! to `tonic::Status` lives here; handlers just use `?`.

use crate::archive::{self, Archive, ArchiveError, Event, RetrainOptions};
use crate::index::{MAX_KEYS, Query};
use crate::render;
use crate::som::Trainer;
use crate::store::FileState;
use motionmap_proto as pb;
use std::pin::Pin;
use std::sync::Arc;
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status};

/// Largest request message accepted.
pub const MAX_REQUEST_BYTES: usize = 64 * 1024;
/// Largest page of `ListFiles`.
pub const MAX_PAGE: u32 = 1000;
/// Chunk size of streamed exports.
const CHUNK: usize = 64 * 1024;

impl From<ArchiveError> for Status {
    fn from(e: ArchiveError) -> Status {
        match e {
            ArchiveError::NotFound(m) => Status::not_found(m),
            ArchiveError::InvalidArgument(m) => Status::invalid_argument(m),
            ArchiveError::FailedPrecondition(m) => Status::failed_precondition(m),
            ArchiveError::Io(m) => Status::unavailable(m),
            ArchiveError::Store(e) => Status::internal(e.to_string()),
        }
    }
}

impl From<render::RenderError> for Status {
    fn from(e: render::RenderError) -> Status {
        Status::invalid_argument(e.to_string())
    }
}

/// The service over one archive.
#[derive(Clone)]
pub struct Service {
    archive: Arc<Archive>,
    stopping: tokio::sync::watch::Sender<bool>,
}

impl Service {
    /// A service answering from `archive`.
    pub fn new(archive: Arc<Archive>) -> Service {
        Service {
            archive,
            stopping: tokio::sync::watch::Sender::new(false),
        }
    }

    /// Ends the open event streams, so a graceful shutdown does not wait for watchers.
    pub fn stop_streams(&self) {
        self.stopping.send_replace(true);
    }

    /// The tonic server with the request size limit applied.
    pub fn server(self) -> pb::motion_map_server::MotionMapServer<Service> {
        pb::motion_map_server::MotionMapServer::new(self)
            .max_decoding_message_size(MAX_REQUEST_BYTES)
            .max_encoding_message_size(64 * 1024 * 1024)
    }
}

type BoxStream<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send>>;

/// Runs blocking archive work off the async threads.
async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, ArchiveError> + Send + 'static,
) -> Result<T, Status> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| Status::internal(format!("worker failed: {e}")))?
        .map_err(Status::from)
}

fn file_state(s: FileState) -> pb::FileState {
    match s {
        FileState::Indexed => pb::FileState::Indexed,
        FileState::Pending => pb::FileState::Pending,
        FileState::Failed => pb::FileState::Failed,
    }
}

fn grid(nx: usize, ny: usize) -> Option<pb::Grid> {
    Some(pb::Grid {
        nx: nx as u32,
        ny: ny as u32,
    })
}

fn view(v: i32) -> Result<render::View, Status> {
    match pb::View::try_from(v) {
        Ok(pb::View::Front) => Ok(render::View::Front),
        Ok(pb::View::Side) => Ok(render::View::Side),
        Ok(pb::View::Top) => Ok(render::View::Top),
        Err(_) => Err(Status::invalid_argument(format!("unknown view {v}"))),
    }
}

fn png(bytes: Vec<u8>) -> pb::Image {
    // Width and height sit at bytes 16..24 of the IHDR chunk.
    let dim = |at: usize| {
        bytes
            .get(at..at + 4)
            .map_or(0, |b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    };
    let (width, height) = (dim(16), dim(20));
    pb::Image {
        png: bytes,
        width,
        height,
    }
}

/// Converts a search request into an engine query (validated).
impl TryFrom<&pb::SearchRequest> for Query {
    type Error = Status;
    fn try_from(r: &pb::SearchRequest) -> Result<Query, Status> {
        if r.keys.is_empty() {
            return Err(Status::invalid_argument(
                "a search needs at least one key node",
            ));
        }
        if r.keys.len() > MAX_KEYS {
            return Err(Status::invalid_argument(format!(
                "{} keys given, at most {MAX_KEYS} are allowed",
                r.keys.len()
            )));
        }
        archive::check_threshold(r.threshold)?;
        Ok(Query {
            keys: r.keys.clone(),
            threshold: r.threshold,
            max_frames: (r.max_frames > 0).then_some(r.max_frames),
        })
    }
}

fn retrain_options(r: &pb::RetrainRequest) -> Result<RetrainOptions, Status> {
    let grid = match (r.nx, r.ny) {
        (0, 0) => None,
        (nx, ny) if (2..=256).contains(&nx) && (2..=256).contains(&ny) => {
            Some((nx as usize, ny as usize))
        }
        (nx, ny) => {
            return Err(Status::invalid_argument(format!(
                "grid {nx}x{ny}: both sides must be within 2..=256"
            )));
        }
    };
    if r.epochs > 100_000 {
        return Err(Status::invalid_argument(format!(
            "{} epochs: at most 100000",
            r.epochs
        )));
    }
    if r.target_samples > 1_000_000 {
        return Err(Status::invalid_argument("target_samples: at most 1000000"));
    }
    let trainer = match pb::TrainerKind::try_from(r.trainer) {
        Ok(pb::TrainerKind::TrainerDefault) => None,
        Ok(pb::TrainerKind::TrainerOnline) => Some(Trainer::Online),
        Ok(pb::TrainerKind::TrainerBatch) => Some(Trainer::Batch),
        Err(_) => {
            return Err(Status::invalid_argument(format!(
                "unknown trainer {}",
                r.trainer
            )));
        }
    };
    Ok(RetrainOptions {
        grid,
        epochs: (r.epochs > 0).then_some(r.epochs as usize),
        trainer,
        target_samples: (r.target_samples > 0).then_some(r.target_samples as usize),
    })
}

fn event(e: Event) -> pb::Event {
    use pb::event::Kind;
    let (kind, file, message, generation) = match e {
        Event::FileIndexed { path, frames } => {
            (Kind::FileIndexed, path, format!("{frames} frames"), 0)
        }
        Event::FileFailed { path, error } => (Kind::FileFailed, path, error, 0),
        Event::FileRemoved { path } => (Kind::FileRemoved, path, String::new(), 0),
        Event::Generation { id } => (Kind::Generation, String::new(), String::new(), id),
        Event::ScanSettled => (Kind::ScanSettled, String::new(), String::new(), 0),
    };
    pb::Event {
        kind: kind as i32,
        file,
        message,
        generation,
    }
}

/// The largest cell size whose map picture stays within the renderer's 4096 px.
fn max_cell(map: &crate::som::Map) -> u32 {
    (4096 / map.nx.max(map.ny).max(1)) as u32
}

/// Validates a frame count or cell size parameter with a default.
fn size_or(v: u32, default: u32, max: u32, what: &str) -> Result<u32, Status> {
    match v {
        0 => Ok(default),
        v if v <= max => Ok(v),
        v => Err(Status::invalid_argument(format!(
            "{what} {v}: at most {max}"
        ))),
    }
}

#[tonic::async_trait]
impl pb::motion_map_server::MotionMap for Service {
    async fn status(
        &self,
        _: Request<pb::StatusRequest>,
    ) -> Result<Response<pb::StatusReply>, Status> {
        let s = self.archive.status();
        Ok(Response::new(pb::StatusReply {
            files_indexed: s.files_indexed,
            files_pending: s.files_pending,
            files_failed: s.files_failed,
            frames: s.frames,
            samples: s.samples,
            generation: s.generation,
            grid: grid(s.grid.0, s.grid.1),
            staleness: s.staleness,
            training: s.training.is_some(),
            archive: self.archive.root().display().to_string(),
            version: env!("CARGO_PKG_VERSION").into(),
        }))
    }

    async fn list_files(
        &self,
        req: Request<pb::ListFilesRequest>,
    ) -> Result<Response<pb::ListFilesReply>, Status> {
        let r = req.into_inner();
        let limit = size_or(r.limit, 200, MAX_PAGE, "limit")? as usize;
        let (page, total) = self.archive.list(&r.filter, r.offset as usize, limit);
        let files = page
            .into_iter()
            .map(|f| pb::FileInfo {
                path: f.path,
                frames: f.frames as u64,
                state: file_state(f.state) as i32,
                error: f.error.unwrap_or_default(),
                frame_time: f.frame_time as f64,
            })
            .collect();
        let total = total as u64;
        Ok(Response::new(pb::ListFilesReply { files, total }))
    }

    async fn get_map(
        &self,
        _: Request<pb::GetMapRequest>,
    ) -> Result<Response<pb::MapReply>, Status> {
        let (g, counts) = self.archive.map_of(0)?;
        let c = &g.clustering;
        let mut sizes = vec![0u32; c.icons.len()];
        for &l in &c.labels {
            sizes[l as usize] += 1;
        }
        Ok(Response::new(pb::MapReply {
            generation: g.id,
            grid: grid(g.map.nx, g.map.ny),
            labels: c.labels.clone(),
            borders: c.borders.clone(),
            clusters: c
                .icons
                .iter()
                .enumerate()
                .map(|(label, &icon)| pb::Cluster {
                    label: label as u32,
                    icon_node: icon,
                    nodes: sizes[label],
                })
                .collect(),
            frame_counts: counts,
            quantization_error: g.quantization_error,
            topographic_error: g.topographic_error,
            samples: g.samples,
        }))
    }

    async fn render_icon(
        &self,
        req: Request<pb::RenderIconRequest>,
    ) -> Result<Response<pb::Image>, Status> {
        let r = req.into_inner();
        let size = size_or(r.size, 128, 2048, "size")?;
        let v = view(r.view)?;
        let vector = {
            let s = self.archive.serving();
            let g = s.generation_checked(r.generation)?;
            archive::check_node(&g.record.map, r.node)?;
            g.record.map.node(r.node as usize).to_vec()
        };
        let bytes = tokio::task::spawn_blocking(move || render::posture_png(&vector, v, size))
            .await
            .map_err(|e| Status::internal(e.to_string()))??;
        Ok(Response::new(png(bytes)))
    }

    async fn render_map(
        &self,
        req: Request<pb::RenderMapRequest>,
    ) -> Result<Response<pb::Image>, Status> {
        let r = req.into_inner();
        let cell = size_or(r.cell, 48, 256, "cell")?;
        let (g, counts) = self.archive.map_of(r.generation)?;
        let cell = cell.min(max_cell(&g.map));
        let bytes = tokio::task::spawn_blocking(move || {
            render::map_png(&g.map, &g.clustering, cell, Some(&counts))
        })
        .await
        .map_err(|e| Status::internal(e.to_string()))??;
        Ok(Response::new(png(bytes)))
    }

    async fn render_trajectory(
        &self,
        req: Request<pb::RenderTrajectoryRequest>,
    ) -> Result<Response<pb::Image>, Status> {
        let r = req.into_inner();
        let k = size_or(r.subdivision, 4, 16, "subdivision")?;
        let cell = size_or(r.cell, 48, 256, "cell")?;
        let (g, _) = self.archive.map_of(r.generation)?;
        let cell = cell.min(max_cell(&g.map));
        let a = self.archive.clone();
        let file = r.file.clone();
        let vectors = blocking(move || a.vectors(&file)).await?;
        if vectors.is_empty() {
            return Err(Status::failed_precondition(format!(
                "{} has no indexed frames",
                r.file
            )));
        }
        let bytes = tokio::task::spawn_blocking(move || {
            render::trajectory_png(&g.map, &g.clustering, k as usize, &vectors, cell)
        })
        .await
        .map_err(|e| Status::internal(e.to_string()))??;
        Ok(Response::new(png(bytes)))
    }

    async fn expand_key(
        &self,
        req: Request<pb::ExpandKeyRequest>,
    ) -> Result<Response<pb::ExpandKeyReply>, Status> {
        let r = req.into_inner();
        let nodes = self.archive.expand(r.generation, r.node, r.threshold)?;
        Ok(Response::new(pb::ExpandKeyReply { nodes }))
    }

    async fn locate(
        &self,
        req: Request<pb::LocateRequest>,
    ) -> Result<Response<pb::LocateReply>, Status> {
        let r = req.into_inner();
        let (generation, node, (x, y)) = self.archive.locate(&r.file, r.frame)?;
        Ok(Response::new(pb::LocateReply {
            generation,
            node,
            x: x as u32,
            y: y as u32,
        }))
    }

    async fn search(
        &self,
        req: Request<pb::SearchRequest>,
    ) -> Result<Response<pb::SearchReply>, Status> {
        let r = req.into_inner();
        let query = Query::try_from(&r)?;
        let limit = if r.limit == 0 {
            archive::MAX_SEGMENTS
        } else {
            r.limit as usize
        };
        let found = self.archive.search(r.generation, &query, limit)?;
        Ok(Response::new(pb::SearchReply {
            generation: found.generation,
            files: found.files as u64,
            segments: found
                .segments
                .into_iter()
                .map(|(file, start, end)| pb::Segment { file, start, end })
                .collect(),
            expanded: found
                .expanded
                .into_iter()
                .map(|nodes| pb::NodeSet { nodes })
                .collect(),
            total: found.total as u64,
        }))
    }

    type ExportSegmentStream = BoxStream<pb::Chunk>;

    async fn export_segment(
        &self,
        req: Request<pb::ExportRequest>,
    ) -> Result<Response<Self::ExportSegmentStream>, Status> {
        let r = req.into_inner();
        let a = self.archive.clone();
        let bytes = blocking(move || a.export(&r.file, r.start, r.end)).await?;
        let chunks: Vec<Result<pb::Chunk, Status>> = bytes
            .chunks(CHUNK)
            .map(|c| Ok(pb::Chunk { data: c.to_vec() }))
            .collect();
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks))))
    }

    type RetrainStream = BoxStream<pb::RetrainProgress>;

    async fn retrain(
        &self,
        req: Request<pb::RetrainRequest>,
    ) -> Result<Response<Self::RetrainStream>, Status> {
        let opts = retrain_options(req.get_ref())?;
        if self.archive.status().training.is_some() {
            return Err(Status::failed_precondition("a retrain is already running"));
        }
        let (tx, rx) = tokio::sync::mpsc::channel(64);
        let a = self.archive.clone();
        tokio::task::spawn_blocking(move || {
            let _ = tx.blocking_send(Ok(pb::RetrainProgress {
                stage: "started".into(),
                ..Default::default()
            }));
            let result = a.retrain(&opts, &mut |p| {
                // A full channel or a gone client must not stall the training.
                let _ = tx.try_send(Ok(pb::RetrainProgress {
                    epoch: p.epoch as u32,
                    epochs: p.epochs as u32,
                    stage: p.stage.into(),
                    ..Default::default()
                }));
            });
            let last = match result {
                Ok(g) => Ok(pb::RetrainProgress {
                    epoch: g.epochs,
                    epochs: g.epochs,
                    done: true,
                    generation: g.id,
                    samples: g.samples,
                    grid: grid(g.map.nx, g.map.ny),
                    quantization_error: g.quantization_error,
                    topographic_error: g.topographic_error,
                    seconds: g.seconds,
                    stage: "done".into(),
                }),
                Err(e) => Err(Status::from(e)),
            };
            let _ = tx.blocking_send(last);
        });
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    type WatchEventsStream = BoxStream<pb::Event>;

    async fn watch_events(
        &self,
        _: Request<pb::WatchRequest>,
    ) -> Result<Response<Self::WatchEventsStream>, Status> {
        let mut events = self.archive.subscribe();
        let mut stopping = self.stopping.subscribe();
        let (tx, rx) = tokio::sync::mpsc::channel(256);
        tokio::spawn(async move {
            loop {
                let e = tokio::select! {
                    e = events.recv() => e,
                    _ = stopping.wait_for(|s| *s) => return,
                    _ = tx.closed() => return,
                };
                match e {
                    Ok(e) => {
                        if tx.send(Ok(event(e))).await.is_err() {
                            return;
                        }
                    }
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(n)) => {
                        tracing::warn!("an event watcher fell behind by {n} events");
                    }
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => return,
                }
            }
        });
        let stream = ReceiverStream::new(rx);
        Ok(Response::new(Box::pin(stream)))
    }
}
