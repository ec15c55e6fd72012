//! The gRPC service (`motionmap.v1.MotionMap`): each handler builds the validated request
//! ([`crate::request`]) from the message, calls the archive and converts the answer back
//! ([`convert`]). The one mapping of [`Error`] to `tonic::Status` lives here; handlers just
//! use `?`.

pub mod convert;
pub mod library;
pub mod standard;

use crate::archive::Archive;
use crate::auth::{self, Caller};
use crate::error::{Error, off_thread};
use crate::request::{
    self, Export, Icon, Like, MapPicture, Page, Points, Retrain, Search, Trajectory,
};
use crate::store::StoreError;
use motionmap_proto as pb;
use std::pin::Pin;
use std::sync::Arc;
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status};

/// Largest request message accepted.
pub const MAX_REQUEST_BYTES: usize = 64 * 1024;
/// Chunk size of streamed exports.
pub(crate) const CHUNK: usize = 64 * 1024;

impl From<Error> for Status {
    fn from(e: Error) -> Status {
        let message = e.to_string();
        match e {
            Error::UnknownFile(_) | Error::UnknownTag(_) => Status::not_found(message),
            Error::UnknownNode { .. } | Error::BadArgument(_) => Status::invalid_argument(message),
            Error::NoMap
            | Error::StaleGeneration { .. }
            | Error::NotIndexed { .. }
            | Error::Changed(_)
            | Error::Busy(_) => Status::failed_precondition(message),
            Error::Unavailable(_) => Status::unavailable(message),
            Error::PermissionDenied(_) => Status::permission_denied(message),
            Error::TooMuchWork(_) => Status::resource_exhausted(message),
            // gRPC's code for "the entire file system is out of space".
            Error::Store(StoreError::NoSpace(_)) => Status::resource_exhausted(message),
            Error::Store(_) | Error::Internal(_) => Status::internal(message),
        }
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

    /// Runs `f` on the archive off the async threads.
    async fn run<T: Send + 'static>(
        &self,
        f: impl FnOnce(&Archive) -> Result<T, Error> + Send + 'static,
    ) -> Result<T, Status> {
        let a = self.archive.clone();
        crate::background::foreground();
        Ok(off_thread(move || f(&a)).await?)
    }
}

type BoxStream<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send>>;

impl TryFrom<&pb::SearchRequest> for Search {
    type Error = Error;
    fn try_from(r: &pb::SearchRequest) -> Result<Search, Error> {
        let search = Search::new(
            r.generation,
            convert::keys(&r.keys, &r.key_list)?,
            r.threshold,
            r.max_frames,
            r.limit,
        )?
        .narrowed(convert::order(r.order)?, &r.files)?
        .filtered(convert::facts_filter(r.filter.as_ref())?)
        .tagged(&r.tags)?;
        Ok(Search {
            mirror: r.mirror,
            ..search
        })
    }
}

impl TryFrom<&pb::SearchLikeRequest> for Like {
    type Error = Error;
    fn try_from(r: &pb::SearchLikeRequest) -> Result<Like, Error> {
        Like::new(
            r.generation,
            &r.file,
            r.start,
            r.end,
            r.limit,
            convert::order(r.order)?,
            &r.files,
        )?
        .filtered(convert::facts_filter(r.filter.as_ref())?)
        .tagged(&r.tags)
    }
}

impl TryFrom<&pb::RetrainRequest> for Retrain {
    type Error = Error;
    fn try_from(r: &pb::RetrainRequest) -> Result<Retrain, Error> {
        Retrain::new(
            (r.nx, r.ny),
            r.epochs,
            convert::trainer(r.trainer)?,
            r.target_samples,
        )
    }
}

#[tonic::async_trait]
impl pb::motion_map_server::MotionMap for Service {
    async fn status(
        &self,
        _: Request<pb::StatusRequest>,
    ) -> Result<Response<pb::StatusReply>, Status> {
        let s = self.archive.status();
        Ok(Response::new(convert::status(&s, self.archive.root())))
    }

    async fn list_files(
        &self,
        req: Request<pb::ListFilesRequest>,
    ) -> Result<Response<pb::ListFilesReply>, Status> {
        let r = req.into_inner();
        let page = Page::new(&r.filter, r.offset, r.limit)?;
        let q = self.archive.queries();
        let (files, total) = q.list(&page);
        Ok(Response::new(pb::ListFilesReply {
            files: files
                .into_iter()
                .map(|f| {
                    let facts = q.take_facts(f.id);
                    convert::file_with_facts(f, facts)
                })
                .collect(),
            total: total as u64,
        }))
    }

    async fn get_map(
        &self,
        _: Request<pb::GetMapRequest>,
    ) -> Result<Response<pb::MapReply>, Status> {
        Ok(Response::new(convert::map(
            &self.archive.queries().map_view(0)?,
        )))
    }

    async fn render_icon(
        &self,
        req: Request<pb::RenderIconRequest>,
    ) -> Result<Response<pb::Image>, Status> {
        let r = req.into_inner();
        let icon = Icon::new(r.generation, r.node, convert::view(r.view)?, r.size)?;
        let png = self.run(move |a| a.queries().icon_png(&icon)).await?;
        Ok(Response::new(convert::image(png)))
    }

    async fn render_map(
        &self,
        req: Request<pb::RenderMapRequest>,
    ) -> Result<Response<pb::Image>, Status> {
        let r = req.into_inner();
        let picture = MapPicture::new(r.generation, r.cell)?.at_level(r.level);
        let png = self.run(move |a| a.queries().map_png(&picture)).await?;
        Ok(Response::new(convert::image(png)))
    }

    async fn render_trajectory(
        &self,
        req: Request<pb::RenderTrajectoryRequest>,
    ) -> Result<Response<pb::Image>, Status> {
        let r = req.into_inner();
        let t = Trajectory::new(r.generation, &r.file, r.subdivision, r.cell)?;
        let png = self.run(move |a| a.queries().trajectory_png(&t)).await?;
        Ok(Response::new(convert::image(png)))
    }

    async fn expand_key(
        &self,
        req: Request<pb::ExpandKeyRequest>,
    ) -> Result<Response<pb::ExpandKeyReply>, Status> {
        let r = req.into_inner();
        let threshold = request::threshold(r.threshold)?;
        let nodes = self
            .archive
            .queries()
            .expand(r.generation, r.node, threshold)?;
        Ok(Response::new(pb::ExpandKeyReply { nodes }))
    }

    async fn locate(
        &self,
        req: Request<pb::LocateRequest>,
    ) -> Result<Response<pb::LocateReply>, Status> {
        let r = req.into_inner();
        let located = self.archive.queries().locate(&r.file, r.frame)?;
        Ok(Response::new(convert::located(located)))
    }

    async fn get_file_nodes(
        &self,
        req: Request<pb::FileNodesRequest>,
    ) -> Result<Response<pb::FileNodesReply>, Status> {
        let r = req.into_inner();
        let nodes = self.archive.queries().file_nodes(&r.file, r.generation)?;
        Ok(Response::new(convert::file_nodes(&nodes)))
    }

    async fn search(
        &self,
        req: Request<pb::SearchRequest>,
    ) -> Result<Response<pb::SearchReply>, Status> {
        let search = Search::try_from(req.get_ref())?;
        let found = self.run(move |a| a.queries().search(&search)).await?;
        Ok(Response::new(convert::found(found)))
    }

    type ExportSegmentStream = BoxStream<pb::Chunk>;

    async fn export_segment(
        &self,
        req: Request<pb::ExportRequest>,
    ) -> Result<Response<Self::ExportSegmentStream>, Status> {
        let who = auth::caller_name(req.extensions().get::<Caller>()).to_string();
        let r = req.into_inner();
        let export = Export::new(&r.file, r.start, r.end)?
            .with_options(r.in_place, r.mirror, r.handles, r.fps)?;
        tracing::info!(token = %who, file = %export.file, start = export.start, end = export.end, options = ?export.options, "export (gRPC)");
        let exported = self.run(move |a| a.queries().export(&export)).await?;
        let mut info = Some(convert::export_info(&exported));
        let chunks: Vec<Result<pb::Chunk, Status>> = exported
            .bytes
            .chunks(CHUNK)
            .map(|c| {
                Ok(pb::Chunk {
                    data: c.to_vec(),
                    info: info.take(),
                })
            })
            .collect();
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks))))
    }

    type RetrainStream = BoxStream<pb::RetrainProgress>;

    async fn retrain(
        &self,
        req: Request<pb::RetrainRequest>,
    ) -> Result<Response<Self::RetrainStream>, Status> {
        let caller = req.extensions().get::<Caller>().cloned();
        auth::may_retrain(caller.as_ref())?;
        let opts = Retrain::try_from(req.get_ref())?;
        tracing::info!(token = %auth::caller_name(caller.as_ref()), "retrain requested");
        if self.archive.status().training.is_some() {
            return Err(Error::Busy("a retrain is already running".into()).into());
        }
        let (tx, rx) = tokio::sync::mpsc::channel(64);
        let a = self.archive.clone();
        let retrain = move || {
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
            let _ = tx.blocking_send(result.map(|g| convert::trained(&g)).map_err(Status::from));
        };
        crate::background::spawn("motionmap-retrain", retrain)
            .map(drop)
            .map_err(|e| Error::Internal(format!("starting the retrain: {e}")))?;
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
                        if tx.send(Ok(convert::event(e))).await.is_err() {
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
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    async fn search_like(
        &self,
        req: Request<pb::SearchLikeRequest>,
    ) -> Result<Response<pb::SearchReply>, Status> {
        let like = Like::try_from(req.get_ref())?;
        let found = self.run(move |a| a.queries().search_like(&like)).await?;
        Ok(Response::new(convert::found(found)))
    }

    async fn get_points(
        &self,
        req: Request<pb::PointsRequest>,
    ) -> Result<Response<pb::PointsReply>, Status> {
        let r = req.into_inner();
        let points = Points::new(&r.file, r.start, r.end)?;
        let reply = self.run(move |a| a.queries().points(&points)).await?;
        Ok(Response::new(convert::points(reply)))
    }

    async fn list_tags(
        &self,
        req: Request<pb::ListTagsRequest>,
    ) -> Result<Response<pb::ListTagsReply>, Status> {
        self.do_list_tags(req).await
    }

    async fn add_tag(&self, req: Request<pb::AddTagRequest>) -> Result<Response<pb::Tag>, Status> {
        self.do_add_tag(req).await
    }

    async fn remove_tag(
        &self,
        req: Request<pb::RemoveTagRequest>,
    ) -> Result<Response<pb::Tag>, Status> {
        self.do_remove_tag(req).await
    }

    async fn export_tags(
        &self,
        req: Request<pb::ExportTagsRequest>,
    ) -> Result<Response<pb::TagExport>, Status> {
        self.do_export_tags(req).await
    }

    async fn import_tags(
        &self,
        req: Request<pb::TagExport>,
    ) -> Result<Response<pb::ImportTagsReply>, Status> {
        self.do_import_tags(req).await
    }

    type BackupStream = BoxStream<pb::Chunk>;

    async fn backup(
        &self,
        req: Request<pb::BackupRequest>,
    ) -> Result<Response<Self::BackupStream>, Status> {
        self.do_backup(req).await
    }
}
