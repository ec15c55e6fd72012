//! Typed async client for motionmapd: one method per RPC of `motionmap.v1.MotionMap`.
//!
//! Methods that take a `generation` name the map generation node ids belong to; 0 means
//! "the current one" (motionmapd's convention), any other number must be the current
//! generation or the call fails with `failed precondition`.
//!
//! ```no_run
//! # async fn demo() -> Result<(), motionmap_client::ClientError> {
//! let client = motionmap_client::Client::connect("127.0.0.1:50051").await?;
//! let status = client.status().await?;
//! println!("{} files indexed, generation {}", status.files_indexed, status.generation);
//! # Ok(())
//! # }
//! ```
//!
//! An `https://` URL connects over TLS (rustls), verifying the server against the system's
//! root certificates, or with [`Client::connect_with_ca`] against a given CA certificate
//! (e.g. a team server's self-signed one). Add [`Client::with_token`] for a daemon started
//! with `--token-file`.

pub mod inspect;
pub mod render;

use std::error::Error as StdError;
use std::path::{Path, PathBuf};
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncWrite, AsyncWriteExt};
use tokio_stream::Stream;
use tonic::metadata::{AsciiMetadataValue, MetadataValue};
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic::{Code, Request};

pub use motionmap_proto as proto;
use motionmap_proto::motion_map_client::MotionMapClient;
pub use motionmap_proto::{
    Chunk, Cluster, Event, ExpandKeyRequest, ExportRequest, FileInfo, FileState, GetMapRequest,
    Grid, Image, ListFilesReply, ListFilesRequest, LocateReply, LocateRequest, MapReply, NodeSet,
    Order, RenderIconRequest, RenderMapRequest, RenderTrajectoryRequest, RetrainProgress,
    RetrainRequest, SearchLikeRequest, SearchReply, SearchRequest, Segment, StatusReply,
    StatusRequest, TrainerKind, View, WatchRequest,
};

/// The address the CLI talks to when neither `--server` nor `MOTIONMAP_SERVER` is given.
pub const DEFAULT_SERVER: &str = "http://127.0.0.1:50051";

/// Largest reply (or request) message the client accepts: PNG pictures and BVH chunks fit.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024 * 1024;

/// Largest page [`Client::list_files_from`] asks for when a maximum is given (the
/// daemon's default page size, so surely within its limit).
pub const LIST_PAGE: u32 = 200;

/// How long [`Client::connect`] waits for the TCP connection before giving up.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// Everything that can go wrong talking to motionmapd. `Display` is one line.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The server address could not be understood.
    #[error("invalid server URL {url:?}: {reason}")]
    InvalidUrl {
        /// The address as given.
        url: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The daemon could not be reached (refused, timed out, went away).
    #[error("cannot connect to motionmapd at {url}: {detail}")]
    Connect {
        /// The normalised server URL.
        url: String,
        /// The underlying cause, flattened to one line.
        detail: String,
    },
    /// The connection broke during a call (the daemon stopped or was killed).
    #[error("lost the connection to motionmapd at {url}: {detail}")]
    Disconnected {
        /// The normalised server URL.
        url: String,
        /// The underlying cause, flattened to one line.
        detail: String,
    },
    /// The daemon answered with an error status.
    #[error("{}", status_line(.0))]
    Status(tonic::Status),
    /// The bearer token contains characters that cannot go in a gRPC header.
    #[error("invalid token: it must be non-empty printable ASCII without spaces")]
    InvalidToken,
    /// The daemon sent something the protocol does not allow.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// Writing a reply to a local file failed.
    #[error("cannot write {}: {source}", path.display())]
    WriteFile {
        /// The file being written.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Writing a reply to a caller's writer failed.
    #[error("cannot write the output: {0}")]
    Write(#[source] std::io::Error),
}

impl ClientError {
    /// The gRPC status code when the daemon answered with an error.
    pub fn code(&self) -> Option<Code> {
        match self {
            ClientError::Status(status) => Some(status.code()),
            _ => None,
        }
    }

    /// Classifies a status from a call on the connection to `url`: transport failures
    /// (the daemon went away) become [`ClientError::Connect`], the rest stay statuses.
    /// A status with a source was made on this side from a transport error; the daemon's
    /// own statuses arrive without one.
    fn from_status(status: tonic::Status, url: &str) -> ClientError {
        let Some(source) = StdError::source(&status) else {
            return ClientError::Status(status);
        };
        let url = url.to_string();
        let detail = flatten_error(source);
        match status.code() {
            Code::Unavailable => ClientError::Connect { url, detail },
            Code::Unknown | Code::Internal | Code::Cancelled => {
                ClientError::Disconnected { url, detail }
            }
            _ => ClientError::Status(status),
        }
    }
}

/// `"<code name>: <message>"`, the message's line breaks folded.
fn status_line(status: &tonic::Status) -> String {
    let message = one_line(status.message());
    if message.is_empty() {
        code_name(status.code()).to_string()
    } else {
        format!("{}: {}", code_name(status.code()), message)
    }
}

/// The lower-case name of a gRPC status code, as in "not found".
pub fn code_name(code: Code) -> &'static str {
    match code {
        Code::Ok => "ok",
        Code::Cancelled => "cancelled",
        Code::Unknown => "unknown",
        Code::InvalidArgument => "invalid argument",
        Code::DeadlineExceeded => "deadline exceeded",
        Code::NotFound => "not found",
        Code::AlreadyExists => "already exists",
        Code::PermissionDenied => "permission denied",
        Code::ResourceExhausted => "resource exhausted",
        Code::FailedPrecondition => "failed precondition",
        Code::Aborted => "aborted",
        Code::OutOfRange => "out of range",
        Code::Unimplemented => "unimplemented",
        Code::Internal => "internal",
        Code::Unavailable => "unavailable",
        Code::DataLoss => "data loss",
        Code::Unauthenticated => "unauthenticated",
    }
}

/// Folds line breaks and runs of white space into single spaces.
fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// An error and its sources as one line, skipping uninformative wrappers and repeats.
fn flatten_error(error: &(dyn StdError + 'static)) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut current = Some(error);
    while let Some(err) = current {
        if let Some(io) = err.downcast_ref::<std::io::Error>() {
            match io.kind() {
                std::io::ErrorKind::ConnectionRefused => {
                    return "connection refused (is motionmapd running?)".into();
                }
                std::io::ErrorKind::TimedOut => return "timed out".into(),
                std::io::ErrorKind::ConnectionReset
                | std::io::ErrorKind::BrokenPipe
                | std::io::ErrorKind::UnexpectedEof => {
                    return "the connection was closed (did motionmapd stop?)".into();
                }
                _ => {}
            }
        }
        let text = one_line(&err.to_string());
        let wrapper = text.is_empty() || text == "transport error";
        if !wrapper && !parts.iter().any(|p| p.contains(&text)) {
            parts.push(text);
        }
        current = err.source();
    }
    if parts.is_empty() {
        "transport error".into()
    } else {
        parts.join(": ")
    }
}

/// Turns `host:port` into `http://host:port`; keeps `http://` and `https://` URLs.
pub fn normalize_url(url: &str) -> Result<String, ClientError> {
    let trimmed = url.trim();
    let invalid = |reason: &str| ClientError::InvalidUrl {
        url: url.to_string(),
        reason: reason.to_string(),
    };
    if trimmed.is_empty() {
        return Err(invalid("it is empty"));
    }
    let full = match trimmed.split_once("://") {
        Some((scheme, _)) if scheme == "http" || scheme == "https" => trimmed.to_string(),
        Some((scheme, _)) => {
            return Err(invalid(&format!(
                "unsupported scheme {scheme:?} (use http://HOST:PORT or https://HOST:PORT)"
            )));
        }
        None => format!("http://{trimmed}"),
    };
    let uri: tonic::codegen::http::Uri = full
        .parse()
        .map_err(|e: tonic::codegen::http::uri::InvalidUri| invalid(&e.to_string()))?;
    if uri.host().is_none_or(str::is_empty) {
        return Err(invalid("it names no host"));
    }
    Ok(full.trim_end_matches('/').to_string())
}

/// A server-streamed reply (retrain progress, events) with errors as [`ClientError`].
///
/// Read it with [`ReplyStream::message`] or as a [`Stream`].
pub struct ReplyStream<T> {
    inner: tonic::Streaming<T>,
    url: Arc<str>,
}

impl<T> ReplyStream<T> {
    /// The next message, or `None` once the daemon closed the stream.
    pub async fn message(&mut self) -> Result<Option<T>, ClientError> {
        self.inner
            .message()
            .await
            .map_err(|status| ClientError::from_status(status, &self.url))
    }
}

impl<T> Stream for ReplyStream<T> {
    type Item = Result<T, ClientError>;

    fn poll_next(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        let this = self.get_mut();
        let url = &this.url;
        Pin::new(&mut this.inner)
            .poll_next(cx)
            .map(|item| item.map(|r| r.map_err(|s| ClientError::from_status(s, url))))
    }
}

/// A connection to motionmapd. Cheap to clone; every method takes `&self`, so one client
/// serves concurrent calls.
#[derive(Clone)]
pub struct Client {
    inner: MotionMapClient<Channel>,
    url: Arc<str>,
    token: Option<AsciiMetadataValue>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("url", &self.url)
            .field("token", &self.token.as_ref().map(|_| "<set>"))
            .finish()
    }
}

impl Client {
    /// Connects to the daemon at `url` (`http://host:port`, or bare `host:port`;
    /// `https://host:port` for TLS, verified against the system's root certificates).
    pub async fn connect(url: &str) -> Result<Client, ClientError> {
        Client::connect_tls(url, None).await
    }

    /// Connects to the daemon at the `https://` URL `url`, trusting the CA certificate(s)
    /// in `ca_pem` (PEM) instead of the system's roots: for a server with a self-signed or
    /// in-house certificate. The certificate must name the URL's host (DNS name or IP).
    pub async fn connect_with_ca(url: &str, ca_pem: &[u8]) -> Result<Client, ClientError> {
        Client::connect_tls(url, Some(ca_pem)).await
    }

    async fn connect_tls(url: &str, ca_pem: Option<&[u8]>) -> Result<Client, ClientError> {
        let url = normalize_url(url)?;
        let https = url.starts_with("https://");
        if ca_pem.is_some() && !https {
            return Err(ClientError::InvalidUrl {
                url,
                reason: "a CA certificate is given, so the URL must be https://".into(),
            });
        }
        let mut endpoint = Endpoint::from_shared(url.clone())
            .map_err(|e| ClientError::InvalidUrl {
                url: url.clone(),
                reason: flatten_error(&e),
            })?
            .connect_timeout(CONNECT_TIMEOUT)
            .tcp_nodelay(true)
            .http2_keep_alive_interval(Duration::from_secs(30))
            .keep_alive_timeout(Duration::from_secs(20))
            .keep_alive_while_idle(true);
        if https {
            let tls = match ca_pem {
                Some(pem) => ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem)),
                None => ClientTlsConfig::new().with_native_roots(),
            };
            endpoint = endpoint.tls_config(tls).map_err(|e| ClientError::Connect {
                url: url.clone(),
                detail: flatten_error(&e),
            })?;
        }
        let channel = endpoint.connect().await.map_err(|e| ClientError::Connect {
            url: url.clone(),
            detail: flatten_error(&e),
        })?;
        Ok(Client::from_channel(channel, &url))
    }

    /// Wraps an already-built channel; `url` is only used in error messages.
    pub fn from_channel(channel: Channel, url: &str) -> Client {
        let inner = MotionMapClient::new(channel)
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES);
        Client {
            inner,
            url: url.into(),
            token: None,
        }
    }

    /// Sends `authorization: Bearer <token>` with every call from now on.
    pub fn with_token(mut self, token: &str) -> Result<Client, ClientError> {
        self.token = Some(bearer(token)?);
        Ok(self)
    }

    /// The server URL this client talks to.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Wraps a message into a request carrying the token, if any.
    fn request<T>(&self, message: T) -> Request<T> {
        let mut request = Request::new(message);
        if let Some(token) = &self.token {
            request
                .metadata_mut()
                .insert("authorization", token.clone());
        }
        request
    }

    fn error(&self, status: tonic::Status) -> ClientError {
        ClientError::from_status(status, &self.url)
    }

    fn stream<T>(&self, inner: tonic::Streaming<T>) -> ReplyStream<T> {
        ReplyStream {
            inner,
            url: self.url.clone(),
        }
    }

    /// Daemon and index state.
    pub async fn status(&self) -> Result<StatusReply, ClientError> {
        let mut rpc = self.inner.clone();
        let reply = rpc.status(self.request(StatusRequest {})).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner())
    }

    /// One page of the archive's files whose path contains `filter` (empty: all),
    /// starting at `offset`; `limit` 0 asks for the server's default page size.
    pub async fn list_files(
        &self,
        filter: &str,
        offset: u32,
        limit: u32,
    ) -> Result<ListFilesReply, ClientError> {
        let mut rpc = self.inner.clone();
        let request = ListFilesRequest {
            offset,
            limit,
            filter: filter.to_string(),
        };
        let reply = rpc.list_files(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner())
    }

    /// Pages through the files matching `filter` from `offset` and collects at most `max`
    /// of them (`None`: all). `total` is the server's count of matching files.
    pub async fn list_files_from(
        &self,
        filter: &str,
        offset: u32,
        max: Option<usize>,
    ) -> Result<ListFilesReply, ClientError> {
        let mut files: Vec<FileInfo> = Vec::new();
        let mut next = u64::from(offset);
        loop {
            // Ask for what is still wanted (at least one, to learn the total) in pages the
            // server accepts; 0 lets the server pick its page size.
            let limit = match max.map(|m| m.saturating_sub(files.len())) {
                Some(n) => n.clamp(1, LIST_PAGE as usize) as u32,
                None => 0,
            };
            let page_offset = u32::try_from(next)
                .map_err(|_| ClientError::Protocol("file list offset overflows u32".into()))?;
            let page = self.list_files(filter, page_offset, limit).await?;
            let got = page.files.len();
            files.extend(page.files);
            next += got as u64;
            let enough = max.is_some_and(|m| files.len() >= m);
            if got == 0 || next >= page.total || enough {
                if let Some(m) = max {
                    files.truncate(m);
                }
                return Ok(ListFilesReply {
                    files,
                    total: page.total,
                });
            }
        }
    }

    /// Every file matching `filter` (empty: all), paging through the whole list.
    pub async fn list_all_files(&self, filter: &str) -> Result<Vec<FileInfo>, ClientError> {
        Ok(self.list_files_from(filter, 0, None).await?.files)
    }

    /// The current map: grid, clusters, icon nodes, per-node frame counts.
    pub async fn get_map(&self) -> Result<MapReply, ClientError> {
        let mut rpc = self.inner.clone();
        let reply = rpc.get_map(self.request(GetMapRequest {})).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner())
    }

    /// A node's posture as a stick figure, PNG bytes. `size` 0 means 128 pixels.
    pub async fn render_icon(
        &self,
        generation: u64,
        node: u32,
        view: View,
        size: u32,
    ) -> Result<Vec<u8>, ClientError> {
        let request = RenderIconRequest {
            generation,
            node,
            view: view as i32,
            size,
        };
        let mut rpc = self.inner.clone();
        let reply = rpc.render_icon(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner().png)
    }

    /// The whole map with cluster icons and borders, PNG bytes. `cell` 0 means 48 pixels.
    pub async fn render_map(&self, generation: u64, cell: u32) -> Result<Vec<u8>, ClientError> {
        self.render_map_level(generation, cell, None).await
    }

    /// [`Client::render_map`] drawing cluster level `level` (0 the overview, see
    /// `MapReply.levels`); `None` the last level, the paper's clustering.
    pub async fn render_map_level(
        &self,
        generation: u64,
        cell: u32,
        level: Option<u32>,
    ) -> Result<Vec<u8>, ClientError> {
        let request = RenderMapRequest {
            generation,
            cell,
            level,
        };
        let mut rpc = self.inner.clone();
        let reply = rpc.render_map(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner().png)
    }

    /// A file's trajectory over the map, PNG bytes. `subdivision` 0 means 4 virtual nodes
    /// per cell side; `cell` 0 means the server's default cell size.
    pub async fn render_trajectory(
        &self,
        generation: u64,
        file: &str,
        subdivision: u32,
        cell: u32,
    ) -> Result<Vec<u8>, ClientError> {
        let request = RenderTrajectoryRequest {
            generation,
            file: file.to_string(),
            subdivision,
            cell,
        };
        let mut rpc = self.inner.clone();
        let reply = rpc.render_trajectory(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner().png)
    }

    /// The nodes whose model vectors lie within `threshold` of `node`'s (the node included).
    pub async fn expand_key(
        &self,
        generation: u64,
        node: u32,
        threshold: f32,
    ) -> Result<Vec<u32>, ClientError> {
        let request = ExpandKeyRequest {
            generation,
            node,
            threshold,
        };
        let mut rpc = self.inner.clone();
        let reply = rpc.expand_key(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner().nodes)
    }

    /// Query by example: the node a file's frame maps to on the current map.
    pub async fn locate(&self, file: &str, frame: u32) -> Result<LocateReply, ClientError> {
        let request = LocateRequest {
            file: file.to_string(),
            frame,
        };
        let mut rpc = self.inner.clone();
        let reply = rpc.locate(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner())
    }

    /// Segments that start in the first key posture and pass through the others in order.
    pub async fn search(&self, request: SearchRequest) -> Result<SearchReply, ClientError> {
        let mut rpc = self.inner.clone();
        let reply = rpc.search(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner())
    }

    /// Query by example clip (issue 13): segments like frames `start..=end` of a take, best
    /// first.
    pub async fn search_like(
        &self,
        request: SearchLikeRequest,
    ) -> Result<SearchReply, ClientError> {
        let mut rpc = self.inner.clone();
        let reply = rpc.search_like(self.request(request)).await;
        Ok(reply.map_err(|s| self.error(s))?.into_inner())
    }

    /// Opens the chunk stream of a segment export.
    async fn export_stream(
        &self,
        file: &str,
        start: u32,
        end: u32,
    ) -> Result<ReplyStream<Chunk>, ClientError> {
        let request = ExportRequest {
            file: file.to_string(),
            start,
            end,
        };
        let mut rpc = self.inner.clone();
        let reply = rpc.export_segment(self.request(request)).await;
        Ok(self.stream(reply.map_err(|s| self.error(s))?.into_inner()))
    }

    /// Frames `start..=end` of `file` as a standalone BVH file, collected in memory.
    pub async fn export_segment(
        &self,
        file: &str,
        start: u32,
        end: u32,
    ) -> Result<Vec<u8>, ClientError> {
        let mut stream = self.export_stream(file, start, end).await?;
        let mut bvh = Vec::new();
        while let Some(chunk) = stream.message().await? {
            bvh.extend_from_slice(&chunk.data);
        }
        Ok(bvh)
    }

    /// Streams the exported BVH into `out` as it arrives; returns the bytes written.
    pub async fn export_segment_to<W>(
        &self,
        file: &str,
        start: u32,
        end: u32,
        out: &mut W,
    ) -> Result<u64, ClientError>
    where
        W: AsyncWrite + Unpin + ?Sized,
    {
        let mut stream = self.export_stream(file, start, end).await?;
        let mut written = 0u64;
        while let Some(chunk) = stream.message().await? {
            out.write_all(&chunk.data)
                .await
                .map_err(ClientError::Write)?;
            written += chunk.data.len() as u64;
        }
        out.flush().await.map_err(ClientError::Write)?;
        Ok(written)
    }

    /// Writes the exported BVH to `path` (through a temporary file beside it, renamed
    /// once complete, so a failed export leaves no partial file); returns its size.
    pub async fn export_segment_to_path(
        &self,
        file: &str,
        start: u32,
        end: u32,
        path: impl AsRef<Path>,
    ) -> Result<u64, ClientError> {
        let path = path.as_ref();
        // Ask first, so that a refused export does not even create the temporary file.
        let mut stream = self.export_stream(file, start, end).await?;
        let part = partial_path(path);
        let io_err = |source| ClientError::WriteFile {
            path: path.to_path_buf(),
            source,
        };
        let result: Result<u64, ClientError> = async {
            let handle = tokio::fs::File::create(&part).await.map_err(io_err)?;
            let mut out = tokio::io::BufWriter::new(handle);
            let mut written = 0u64;
            while let Some(chunk) = stream.message().await? {
                out.write_all(&chunk.data).await.map_err(io_err)?;
                written += chunk.data.len() as u64;
            }
            out.flush().await.map_err(io_err)?;
            out.into_inner().sync_all().await.map_err(io_err)?;
            tokio::fs::rename(&part, path).await.map_err(io_err)?;
            Ok(written)
        }
        .await;
        if result.is_err() {
            let _ = tokio::fs::remove_file(&part).await;
        }
        result
    }

    /// Starts training a new map generation; the stream yields progress messages and ends
    /// after the one with `done` set (the new generation then serves searches).
    pub async fn retrain(
        &self,
        request: RetrainRequest,
    ) -> Result<ReplyStream<RetrainProgress>, ClientError> {
        let mut rpc = self.inner.clone();
        let reply = rpc.retrain(self.request(request)).await;
        Ok(self.stream(reply.map_err(|s| self.error(s))?.into_inner()))
    }

    /// Index events (files indexed, failed, removed; generations swapped) as they happen.
    pub async fn watch_events(&self) -> Result<ReplyStream<Event>, ClientError> {
        let mut rpc = self.inner.clone();
        let reply = rpc.watch_events(self.request(WatchRequest {})).await;
        Ok(self.stream(reply.map_err(|s| self.error(s))?.into_inner()))
    }
}

/// The `authorization` header value for `token`.
fn bearer(token: &str) -> Result<AsciiMetadataValue, ClientError> {
    let token = token.trim();
    if token.is_empty() || !token.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(ClientError::InvalidToken);
    }
    MetadataValue::try_from(format!("Bearer {token}")).map_err(|_| ClientError::InvalidToken)
}

/// Checks that `token` can be sent as a bearer token (non-empty printable ASCII, no
/// spaces), without connecting.
pub fn check_token(token: &str) -> Result<(), ClientError> {
    bearer(token).map(drop)
}

/// `OUT.bvh` → `OUT.bvh.part`, beside it.
fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".part");
    path.with_file_name(name)
}

/// Writes `bytes` to `path` through a temporary file beside it, renamed once complete.
pub async fn write_file_atomically(path: &Path, bytes: &[u8]) -> Result<(), ClientError> {
    let part = partial_path(path);
    let io_err = |source| ClientError::WriteFile {
        path: path.to_path_buf(),
        source,
    };
    let result = async {
        tokio::fs::write(&part, bytes).await.map_err(io_err)?;
        tokio::fs::rename(&part, path).await.map_err(io_err)
    }
    .await;
    if result.is_err() {
        let _ = tokio::fs::remove_file(&part).await;
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_are_normalised() {
        assert_eq!(
            normalize_url("localhost:50051").unwrap(),
            "http://localhost:50051"
        );
        assert_eq!(
            normalize_url("http://10.0.0.1:7/").unwrap(),
            "http://10.0.0.1:7"
        );
        assert_eq!(
            normalize_url(" [::1]:50051 ").unwrap(),
            "http://[::1]:50051"
        );
        assert_eq!(normalize_url("https://a.b:1").unwrap(), "https://a.b:1");
        assert!(normalize_url("").is_err());
        assert!(normalize_url("ftp://x:1").is_err());
        assert!(normalize_url("http://").is_err());
        assert!(normalize_url("a b:1").is_err());
    }

    #[test]
    fn status_errors_are_one_line() {
        let err = ClientError::Status(tonic::Status::not_found(
            "no file named walk.bvh in the archive",
        ));
        assert_eq!(
            err.to_string(),
            "not found: no file named walk.bvh in the archive"
        );
        assert_eq!(err.code(), Some(Code::NotFound));
        let err = ClientError::Status(tonic::Status::failed_precondition("line one\nline two"));
        assert_eq!(err.to_string(), "failed precondition: line one line two");
        let err = ClientError::Status(tonic::Status::new(Code::Internal, ""));
        assert_eq!(err.to_string(), "internal");
    }

    #[test]
    fn transport_failures_are_told_apart_from_daemon_errors() {
        let url = "http://127.0.0.1:9";
        let daemon = tonic::Status::unavailable("index is being rebuilt");
        assert!(matches!(
            ClientError::from_status(daemon, url),
            ClientError::Status(_)
        ));
        let broken: Box<dyn StdError + Send + Sync> =
            Box::new(std::io::Error::from(std::io::ErrorKind::BrokenPipe));
        let local = tonic::Status::from_error(broken);
        let err = ClientError::from_status(local, url);
        assert_eq!(
            err.to_string(),
            "lost the connection to motionmapd at http://127.0.0.1:9: the connection was closed (did motionmapd stop?)"
        );
    }

    #[test]
    fn refused_connections_say_so() {
        let io = std::io::Error::from(std::io::ErrorKind::ConnectionRefused);
        let err = ClientError::Connect {
            url: "http://127.0.0.1:1".into(),
            detail: flatten_error(&io),
        };
        assert_eq!(
            err.to_string(),
            "cannot connect to motionmapd at http://127.0.0.1:1: connection refused (is motionmapd running?)"
        );
    }

    #[tokio::test]
    async fn tokens_must_be_header_safe() {
        let channel = Endpoint::from_static("http://127.0.0.1:1").connect_lazy();
        let client = Client::from_channel(channel, "http://127.0.0.1:1");
        let with = client.clone().with_token("s3cret").unwrap();
        let request = with.request(());
        assert_eq!(
            request.metadata().get("authorization").unwrap(),
            "Bearer s3cret"
        );
        assert!(client.request(()).metadata().get("authorization").is_none());
        for bad in ["bad\ntoken", "two words", "", "tökén"] {
            assert!(matches!(
                client.clone().with_token(bad),
                Err(ClientError::InvalidToken)
            ));
        }
        assert!(check_token(" padded ").is_ok());
    }

    #[tokio::test]
    async fn connecting_to_a_closed_port_is_refused() {
        // A port that was just free on loopback: nothing listens there.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let url = format!("127.0.0.1:{port}");
        let err = Client::connect(&url).await.unwrap_err();
        let message = err.to_string();
        assert!(
            message.starts_with(&format!("cannot connect to motionmapd at http://{url}: ")),
            "{message}"
        );
        assert!(message.contains("connection refused"), "{message}");
        assert!(!message.contains('\n'));
        assert!(matches!(
            Client::connect("ftp://x:1").await,
            Err(ClientError::InvalidUrl { .. })
        ));
    }

    #[test]
    fn partial_files_sit_beside_the_output() {
        assert_eq!(
            partial_path(Path::new("out/a.bvh")),
            PathBuf::from("out/a.bvh.part")
        );
    }
}
