//! The web UI and its small JSON API (SPEC §5), served by `motionmapd` on `--http`.
//!
//! Every API handler is a thin adapter over [`Service`], the same code that answers gRPC:
//! it builds the proto request from the query string, calls the
//! [`MotionMap`] trait method, and turns the proto reply into JSON, PNG bytes or a BVH
//! download. No search, rendering or indexing logic lives here. A `tonic::Status` becomes
//! an HTTP status with a JSON body `{"error": "..."}`: `InvalidArgument` → 400,
//! `NotFound` → 404, `FailedPrecondition` → 409 (e.g. no map yet, or a stale generation),
//! anything else → 500. A malformed or unknown query parameter is a 400 naming it.
//!
//! Nodes are named by id = y·nx + x, files by their path relative to the archive root.
//! `generation` is optional everywhere (0 or absent = the current one); when given and not
//! current, the request fails with 409 naming the current generation.
//!
//! | request | reply |
//! | --- | --- |
//! | `GET /` (and `/app.js`, `/style.css`) | the page |
//! | `GET /api/status` | `{files_indexed, files_pending, files_failed, frames, samples, generation, grid: {nx, ny}, staleness, training, archive, version}` |
//! | `GET /api/map` | `{generation, grid: {nx, ny}, labels: [label per node], borders: [bool per node], clusters: [{label, icon_node, nodes}], frame_counts: [per node], quantization_error, topographic_error, samples, neighbour_distance, t_step}` |
//! | `GET /api/files?offset=&limit=&filter=` | `{total, offset, files: [{path, frames, state: "indexed"\|"pending"\|"failed", error, frame_time}]}`; `limit` ≤ 1000, default 200 |
//! | `GET /api/icon/{node}.png?view=front\|side\|top&size=&generation=` | PNG; with a `generation` it is immutable (`Cache-Control: max-age=1 year, immutable` and an `ETag`), without one `no-cache` |
//! | `GET /api/map.png?cell=&generation=` | PNG of the whole map (its frame counts change as takes are indexed: cached for a minute with a `generation`, else `no-cache`) |
//! | `GET /api/trajectory.png?file=&cell=&subdivision=&generation=` | PNG of the map with the take's trajectory through virtual nodes |
//! | `GET /api/trajectory?file=&generation=` | `{generation, file, frames, frame_time, step, runs: [[node, first, last], ...]}`: the node of every frame (every `step`-th for very long takes), run-length coded |
//! | `GET /api/locate?file=&frame=` | `{generation, node, x, y}` |
//! | `GET /api/expand?node=&threshold=&generation=` | `{generation, node, threshold, nodes: [...]}` |
//! | `GET /api/search?keys=1,2&threshold=&max_frames=&generation=&offset=&limit=` | `{generation, keys, threshold, files, total, offset, segments: [{file, start, end, frames}], expanded: [[...] per collapsed key]}`; `limit` default 100, ≤ 10000 |
//! | `GET /api/export?file=&start=&end=` | the segment as a BVH download (`Content-Disposition: attachment; filename="walk_12-80.bvh"`) |
//!
//! `neighbour_distance` is the median distance between the model vectors of 4-neighbouring
//! nodes and `t_step` half of it (the UI's "widen T" step; chosen with `cargo bench --bench
//! eval`: each step about triples the nodes per key while precision falls gently). The map reply carries no model
//! vectors, so both are measured through `ExpandKey`: for a spread of neighbour pairs, the
//! smallest threshold at which one node's expansion takes in the other, found by bisection
//! (cached per generation). `/api/trajectory` asks `Locate` for every frame, because the
//! service has no per-file node list; the page draws those nodes over its map. The animated
//! previews fetch `/api/export` and play the BVH in the browser.

use crate::service::Service;
use axum::Router;
use axum::extract::{FromRequestParts, Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header, request::Parts};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use motionmap_proto as pb;
use motionmap_proto::motion_map_server::MotionMap;
use serde_json::{Value, json};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use tokio_stream::StreamExt;
use tonic::{Code, Request};

const INDEX_HTML: &str = include_str!("../ui/index.html");
const APP_JS: &str = include_str!("../ui/app.js");
const STYLE_CSS: &str = include_str!("../ui/style.css");

/// Default and largest page of `/api/search`.
const SEARCH_PAGE: u32 = 100;
const SEARCH_MAX: u32 = 10_000;
/// Most frames `/api/trajectory` locates; longer takes are sampled every `step` frames.
const TRAJECTORY_POINTS: u64 = 20_000;
/// Neighbour pairs measured for `neighbour_distance`.
const DISTANCE_PAIRS: usize = 48;
/// `t_step` as a share of the median neighbour distance (the harness's default step).
const STEP_SHARE: f32 = 0.5;
/// Cache lifetime of generation-pinned pictures.
const IMMUTABLE: &str = "public, max-age=31536000, immutable";

struct AppState {
    service: Service,
    /// (generation, median neighbour distance) of the last map asked for.
    distance: Mutex<Option<(u64, f32)>>,
}

type Shared = Arc<AppState>;

/// The web UI and JSON API over `service`.
pub fn router(service: Service) -> Router {
    let state = Arc::new(AppState {
        service,
        distance: Mutex::new(None),
    });
    Router::new()
        .route("/", get(index))
        .route("/index.html", get(index))
        .route("/app.js", get(app_js))
        .route("/style.css", get(style_css))
        .route("/api/status", get(status))
        .route("/api/map", get(map))
        .route("/api/files", get(files))
        .route("/api/icon/{file}", get(icon))
        .route("/api/map.png", get(map_png))
        .route("/api/trajectory.png", get(trajectory_png))
        .route("/api/trajectory", get(trajectory))
        .route("/api/locate", get(locate))
        .route("/api/expand", get(expand))
        .route("/api/search", get(search))
        .route("/api/export", get(export))
        .fallback(not_found)
        .with_state(state)
}

// ---------------------------------------------------------------------------------------
// Errors.

/// An API failure: an HTTP status and a message, sent as `{"error": message}`.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    message: String,
}

impl ApiError {
    fn bad_request(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::BAD_REQUEST,
            message: message.into(),
        }
    }
}

impl From<tonic::Status> for ApiError {
    fn from(s: tonic::Status) -> ApiError {
        let status = match s.code() {
            Code::InvalidArgument => StatusCode::BAD_REQUEST,
            Code::NotFound => StatusCode::NOT_FOUND,
            Code::FailedPrecondition => StatusCode::CONFLICT,
            _ => StatusCode::INTERNAL_SERVER_ERROR,
        };
        ApiError {
            status,
            message: s.message().to_string(),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut r = json_response(json!({ "error": self.message }));
        *r.status_mut() = self.status;
        r
    }
}

type ApiResult = Result<Response, ApiError>;

async fn not_found(uri: axum::http::Uri) -> Response {
    ApiError {
        status: StatusCode::NOT_FOUND,
        message: format!("no such page: {}", uri.path()),
    }
    .into_response()
}

// ---------------------------------------------------------------------------------------
// Query parameters.

/// The query string as name → value, with typed, validated getters whose errors name the
/// parameter.
struct Params(HashMap<String, String>);

impl<S: Send + Sync> FromRequestParts<S> for Params {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Params, ApiError> {
        Query::<HashMap<String, String>>::try_from_uri(&parts.uri)
            .map(|q| Params(q.0))
            .map_err(|e| ApiError::bad_request(format!("bad query string: {e}")))
    }
}

impl Params {
    /// Refuses parameters outside `known` (catches typos such as `treshold`).
    fn only(&self, known: &[&str]) -> Result<&Params, ApiError> {
        let mut unknown: Vec<&str> = self
            .0
            .keys()
            .map(String::as_str)
            .filter(|k| !known.contains(k))
            .collect();
        if unknown.is_empty() {
            return Ok(self);
        }
        unknown.sort_unstable();
        Err(ApiError::bad_request(format!(
            "unknown parameter {}: expected {}",
            unknown.join(", "),
            if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            }
        )))
    }

    fn text(&self, name: &str) -> Option<&str> {
        self.0
            .get(name)
            .map(String::as_str)
            .filter(|v| !v.is_empty())
    }

    fn required(&self, name: &str) -> Result<&str, ApiError> {
        self.text(name)
            .ok_or_else(|| ApiError::bad_request(format!("missing parameter {name}")))
    }

    fn parsed<T: std::str::FromStr>(&self, name: &str, what: &str) -> Result<Option<T>, ApiError> {
        self.text(name)
            .map(|v| {
                v.trim().parse::<T>().map_err(|_| {
                    ApiError::bad_request(format!("parameter {name}={v:?} is not {what}"))
                })
            })
            .transpose()
    }

    fn u32_or(&self, name: &str, default: u32) -> Result<u32, ApiError> {
        Ok(self.parsed(name, "a whole number ≥ 0")?.unwrap_or(default))
    }

    fn required_u32(&self, name: &str) -> Result<u32, ApiError> {
        self.required(name)?;
        self.u32_or(name, 0)
    }

    fn generation(&self) -> Result<u64, ApiError> {
        Ok(self
            .parsed("generation", "a generation number")?
            .unwrap_or(0))
    }

    fn threshold(&self) -> Result<f32, ApiError> {
        let t: f32 = self.parsed("threshold", "a number")?.unwrap_or(0.0);
        if t.is_finite() && t >= 0.0 {
            Ok(t)
        } else {
            Err(ApiError::bad_request(format!(
                "parameter threshold={t} must be a finite number ≥ 0"
            )))
        }
    }
}

fn at_most(name: &str, v: u32, max: u32) -> Result<u32, ApiError> {
    if v <= max {
        Ok(v)
    } else {
        Err(ApiError::bad_request(format!(
            "parameter {name}={v}: at most {max}"
        )))
    }
}

fn view_of(p: &Params) -> Result<pb::View, ApiError> {
    match p.text("view").unwrap_or("front") {
        "front" => Ok(pb::View::Front),
        "side" => Ok(pb::View::Side),
        "top" => Ok(pb::View::Top),
        v => Err(ApiError::bad_request(format!(
            "parameter view={v:?}: expected front, side or top"
        ))),
    }
}

fn keys_of(p: &Params) -> Result<Vec<u32>, ApiError> {
    let text = p.required("keys")?;
    text.split(',')
        .map(|k| {
            k.trim().parse::<u32>().map_err(|_| {
                ApiError::bad_request(format!(
                    "parameter keys={text:?}: expected node ids separated by commas, e.g. keys=12,40"
                ))
            })
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// Responses.

fn json_response(v: Value) -> Response {
    (
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        v.to_string(),
    )
        .into_response()
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

/// A PNG; `etag` set means the picture never changes (it is pinned to a generation).
fn png_response(bytes: Vec<u8>, etag: Option<String>) -> Response {
    let mut r = ([(header::CONTENT_TYPE, "image/png")], bytes).into_response();
    let h = r.headers_mut();
    match etag.and_then(|e| HeaderValue::from_str(&e).ok()) {
        Some(e) => {
            h.insert(header::CACHE_CONTROL, HeaderValue::from_static(IMMUTABLE));
            h.insert(header::ETAG, e);
        }
        None => {
            h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
        }
    }
    r
}

/// `304 Not Modified` when the browser already holds the generation-pinned picture.
fn not_modified(headers: &HeaderMap, etag: &Option<String>) -> Option<Response> {
    let etag = etag.as_deref()?;
    let sent = headers.get(header::IF_NONE_MATCH)?.to_str().ok()?;
    sent.split(',').any(|t| t.trim() == etag).then(|| {
        let mut r = StatusCode::NOT_MODIFIED.into_response();
        r.headers_mut()
            .insert(header::CACHE_CONTROL, HeaderValue::from_static(IMMUTABLE));
        if let Ok(v) = HeaderValue::from_str(etag) {
            r.headers_mut().insert(header::ETAG, v);
        }
        r
    })
}

fn grid_json(g: Option<pb::Grid>) -> Value {
    let g = g.unwrap_or_default();
    json!({ "nx": g.nx, "ny": g.ny })
}

fn state_name(state: i32) -> &'static str {
    match pb::FileState::try_from(state) {
        Ok(pb::FileState::Indexed) => "indexed",
        Ok(pb::FileState::Pending) => "pending",
        Ok(pb::FileState::Failed) => "failed",
        _ => "unknown",
    }
}

/// `walk_12-80.bvh` for frames 12..=80 of `dir/walk.bvh`: the take's name, ASCII-safe.
pub fn export_filename(file: &str, start: u32, end: u32) -> String {
    let base = file.rsplit(['/', '\\']).next().unwrap_or(file);
    let stem = match base.len().checked_sub(4) {
        Some(cut) if base.is_char_boundary(cut) && base[cut..].eq_ignore_ascii_case(".bvh") => {
            &base[..cut]
        }
        _ => base,
    };
    let safe: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let safe = if safe.trim_matches(['_', '.']).is_empty() {
        "segment".to_string()
    } else {
        safe
    };
    format!("{safe}_{start}-{end}.bvh")
}

// ---------------------------------------------------------------------------------------
// Handlers.

async fn index() -> Response {
    asset("text/html; charset=utf-8", INDEX_HTML)
}

async fn app_js() -> Response {
    asset("text/javascript; charset=utf-8", APP_JS)
}

async fn style_css() -> Response {
    asset("text/css; charset=utf-8", STYLE_CSS)
}

async fn status(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&[])?;
    let s = MotionMap::status(&st.service, Request::new(pb::StatusRequest {}))
        .await?
        .into_inner();
    Ok(json_response(json!({
        "files_indexed": s.files_indexed,
        "files_pending": s.files_pending,
        "files_failed": s.files_failed,
        "frames": s.frames,
        "samples": s.samples,
        "generation": s.generation,
        "grid": grid_json(s.grid),
        "staleness": s.staleness,
        "training": s.training,
        "archive": s.archive,
        "version": s.version,
    })))
}

async fn map(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&[])?;
    let m = MotionMap::get_map(&st.service, Request::new(pb::GetMapRequest {}))
        .await?
        .into_inner();
    let grid = m.grid.unwrap_or_default();
    let distance = neighbour_distance(&st, m.generation, grid.nx, grid.ny).await?;
    Ok(json_response(json!({
        "generation": m.generation,
        "grid": grid_json(Some(grid)),
        "labels": m.labels,
        "borders": m.borders,
        "clusters": m.clusters.iter().map(|c| json!({
            "label": c.label,
            "icon_node": c.icon_node,
            "nodes": c.nodes,
        })).collect::<Vec<_>>(),
        "frame_counts": m.frame_counts,
        "quantization_error": m.quantization_error,
        "topographic_error": m.topographic_error,
        "samples": m.samples,
        "neighbour_distance": distance,
        "t_step": distance * STEP_SHARE,
    })))
}

/// Whether `b` is within `t` of `a` on generation `generation`, asked through `ExpandKey`.
async fn within(st: &AppState, generation: u64, a: u32, b: u32, t: f32) -> Result<bool, ApiError> {
    let r = MotionMap::expand_key(
        &st.service,
        Request::new(pb::ExpandKeyRequest {
            generation,
            node: a,
            threshold: t,
        }),
    )
    .await?
    .into_inner();
    Ok(r.nodes.contains(&b))
}

/// The median model-vector distance of 4-neighbouring nodes, measured by bisection on the
/// threshold of `ExpandKey` for a spread of neighbour pairs; cached per generation.
async fn neighbour_distance(
    st: &AppState,
    generation: u64,
    nx: u32,
    ny: u32,
) -> Result<f32, ApiError> {
    if let Some((g, d)) = *st.distance.lock().expect("distance cache")
        && g == generation
    {
        return Ok(d);
    }
    let n = nx as usize * ny as usize;
    let mut pairs = Vec::new();
    for k in 0..DISTANCE_PAIRS.min(n) {
        let a = (k * n / DISTANCE_PAIRS.min(n)) as u32;
        let (x, y) = (a % nx, a / nx);
        // Alternate right and lower neighbours, taking whichever exists.
        let right = (x + 1 < nx).then_some(a + 1);
        let down = (y + 1 < ny).then_some(a + nx);
        let b = if k % 2 == 0 {
            right.or(down)
        } else {
            down.or(right)
        };
        if let Some(b) = b {
            pairs.push((a, b));
        }
    }
    let mut distances = Vec::with_capacity(pairs.len());
    for (a, b) in pairs {
        if within(st, generation, a, b, 0.0).await? {
            distances.push(0.0);
            continue;
        }
        let mut hi = 1e-3f32;
        while !within(st, generation, a, b, hi).await? {
            hi *= 2.0;
            if hi > 1e6 {
                break;
            }
        }
        if hi > 1e6 {
            continue;
        }
        let mut lo = hi / 2.0;
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            if within(st, generation, a, b, mid).await? {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        distances.push(hi);
    }
    distances.sort_by(f32::total_cmp);
    let d = distances.get(distances.len() / 2).copied().unwrap_or(0.0);
    // A map of identical nodes still needs a usable step.
    let d = if d > 0.0 { d } else { 0.05 };
    *st.distance.lock().expect("distance cache") = Some((generation, d));
    Ok(d)
}

async fn files(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&["offset", "limit", "filter"])?;
    let offset = p.u32_or("offset", 0)?;
    let limit = at_most("limit", p.u32_or("limit", 200)?, crate::service::MAX_PAGE)?;
    let r = MotionMap::list_files(
        &st.service,
        Request::new(pb::ListFilesRequest {
            offset,
            limit,
            filter: p.text("filter").unwrap_or("").to_string(),
        }),
    )
    .await?
    .into_inner();
    Ok(json_response(json!({
        "total": r.total,
        "offset": offset,
        "files": r.files.iter().map(|f| json!({
            "path": f.path,
            "frames": f.frames,
            "state": state_name(f.state),
            "error": f.error,
            "frame_time": f.frame_time,
        })).collect::<Vec<_>>(),
    })))
}

async fn icon(
    State(st): State<Shared>,
    Path(file): Path<String>,
    headers: HeaderMap,
    p: Params,
) -> ApiResult {
    p.only(&["view", "size", "generation"])?;
    let node = file
        .strip_suffix(".png")
        .ok_or_else(|| ApiError::bad_request(format!("icon {file:?}: expected NODE.png")))?;
    let node: u32 = node
        .parse()
        .map_err(|_| ApiError::bad_request(format!("icon {file:?}: {node:?} is not a node id")))?;
    let view = view_of(&p)?;
    let size = p.u32_or("size", 0)?;
    let generation = p.generation()?;
    let etag = (generation != 0).then(|| {
        format!(
            "\"icon-g{generation}-n{node}-{}-{size}\"",
            view.as_str_name()
        )
    });
    if let Some(r) = not_modified(&headers, &etag) {
        return Ok(r);
    }
    let img = MotionMap::render_icon(
        &st.service,
        Request::new(pb::RenderIconRequest {
            generation,
            node,
            view: view as i32,
            size,
        }),
    )
    .await?
    .into_inner();
    Ok(png_response(img.png, etag))
}

async fn map_png(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&["cell", "generation"])?;
    let cell = p.u32_or("cell", 0)?;
    let generation = p.generation()?;
    let img = MotionMap::render_map(
        &st.service,
        Request::new(pb::RenderMapRequest { generation, cell }),
    )
    .await?
    .into_inner();
    let mut r = png_response(img.png, None);
    if generation != 0 {
        // Frame counts change as takes are indexed within a generation: a minute at most.
        r.headers_mut().insert(
            header::CACHE_CONTROL,
            HeaderValue::from_static("public, max-age=60"),
        );
    }
    Ok(r)
}

async fn trajectory_png(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "cell", "subdivision", "generation"])?;
    let img = MotionMap::render_trajectory(
        &st.service,
        Request::new(pb::RenderTrajectoryRequest {
            generation: p.generation()?,
            file: p.required("file")?.to_string(),
            subdivision: p.u32_or("subdivision", 0)?,
            cell: p.u32_or("cell", 0)?,
        }),
    )
    .await?
    .into_inner();
    Ok(png_response(img.png, None))
}

/// The archive's record of one take, found through `ListFiles`.
async fn file_info(st: &AppState, file: &str) -> Result<pb::FileInfo, ApiError> {
    let mut offset = 0;
    loop {
        let r = MotionMap::list_files(
            &st.service,
            Request::new(pb::ListFilesRequest {
                offset,
                limit: crate::service::MAX_PAGE,
                filter: file.to_string(),
            }),
        )
        .await?
        .into_inner();
        let page = r.files.len() as u32;
        if let Some(f) = r.files.into_iter().find(|f| f.path == file) {
            return Ok(f);
        }
        offset += page;
        if page == 0 || u64::from(offset) >= r.total {
            return Err(ApiError {
                status: StatusCode::NOT_FOUND,
                message: format!("no file named {file} in the archive"),
            });
        }
    }
}

async fn trajectory(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "generation"])?;
    let file = p.required("file")?.to_string();
    let wanted = p.generation()?;
    let info = file_info(&st, &file).await?;
    let frames = info.frames;
    let step = frames.div_ceil(TRAJECTORY_POINTS).max(1);
    let mut runs: Vec<[u64; 3]> = Vec::new();
    let mut generation = wanted;
    let mut frame = 0u64;
    while frame < frames {
        let r = MotionMap::locate(
            &st.service,
            Request::new(pb::LocateRequest {
                file: file.clone(),
                frame: frame as u32,
            }),
        )
        .await?
        .into_inner();
        if generation == 0 {
            generation = r.generation;
        } else if r.generation != generation {
            return Err(ApiError {
                status: StatusCode::CONFLICT,
                message: format!(
                    "generation {generation} is not current: the map is at generation {}",
                    r.generation
                ),
            });
        }
        let node = u64::from(r.node);
        match runs.last_mut() {
            Some(last) if last[0] == node => last[2] = frame,
            _ => runs.push([node, frame, frame]),
        }
        frame += step;
    }
    Ok(json_response(json!({
        "generation": generation,
        "file": file,
        "frames": frames,
        "frame_time": info.frame_time,
        "step": step,
        "runs": runs,
    })))
}

async fn locate(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "frame"])?;
    let r = MotionMap::locate(
        &st.service,
        Request::new(pb::LocateRequest {
            file: p.required("file")?.to_string(),
            frame: p.required_u32("frame")?,
        }),
    )
    .await?
    .into_inner();
    Ok(json_response(json!({
        "generation": r.generation,
        "node": r.node,
        "x": r.x,
        "y": r.y,
    })))
}

async fn expand(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&["node", "threshold", "generation"])?;
    let generation = p.generation()?;
    let node = p.required_u32("node")?;
    let threshold = p.threshold()?;
    let r = MotionMap::expand_key(
        &st.service,
        Request::new(pb::ExpandKeyRequest {
            generation,
            node,
            threshold,
        }),
    )
    .await?
    .into_inner();
    Ok(json_response(json!({
        "generation": generation,
        "node": node,
        "threshold": threshold,
        "nodes": r.nodes,
    })))
}

async fn search(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&[
        "keys",
        "threshold",
        "max_frames",
        "generation",
        "offset",
        "limit",
    ])?;
    let keys = keys_of(&p)?;
    let threshold = p.threshold()?;
    let offset = at_most("offset", p.u32_or("offset", 0)?, SEARCH_MAX)?;
    let limit = at_most("limit", p.u32_or("limit", SEARCH_PAGE)?, SEARCH_MAX)?;
    let r = MotionMap::search(
        &st.service,
        Request::new(pb::SearchRequest {
            generation: p.generation()?,
            keys: keys.clone(),
            threshold,
            max_frames: p.u32_or("max_frames", 0)?,
            // The service pages from the start: ask for everything up to this page's end.
            limit: (offset + limit).clamp(1, SEARCH_MAX),
        }),
    )
    .await?
    .into_inner();
    let segments: Vec<Value> = r
        .segments
        .iter()
        .skip(offset as usize)
        .take(limit as usize)
        .map(|s| {
            json!({
                "file": s.file,
                "start": s.start,
                "end": s.end,
                "frames": s.end.saturating_sub(s.start) + 1,
            })
        })
        .collect();
    Ok(json_response(json!({
        "generation": r.generation,
        "keys": keys,
        "threshold": threshold,
        "files": r.files,
        "total": r.total,
        "offset": offset,
        "segments": segments,
        "expanded": r.expanded.iter().map(|s| &s.nodes).collect::<Vec<_>>(),
    })))
}

async fn export(State(st): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "start", "end"])?;
    let file = p.required("file")?.to_string();
    let start = p.required_u32("start")?;
    let end = p.required_u32("end")?;
    let mut stream = MotionMap::export_segment(
        &st.service,
        Request::new(pb::ExportRequest {
            file: file.clone(),
            start,
            end,
        }),
    )
    .await?
    .into_inner();
    let mut bytes = Vec::new();
    while let Some(chunk) = stream.next().await {
        bytes.extend_from_slice(&chunk?.data);
    }
    let disposition = format!(
        "attachment; filename=\"{}\"",
        export_filename(&file, start, end)
    );
    let mut r = ([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response();
    let h = r.headers_mut();
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(v) = HeaderValue::from_str(&disposition) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn export_names_keep_the_take_and_the_frames() {
        assert_eq!(export_filename("walk.bvh", 12, 80), "walk_12-80.bvh");
        assert_eq!(export_filename("cmu/take 01.BVH", 0, 9), "take_01_0-9.bvh");
        assert_eq!(export_filename("a/b/\"x\".bvh", 1, 2), "_x__1-2.bvh");
        assert_eq!(export_filename("ü.bvh", 1, 2), "segment_1-2.bvh");
        assert_eq!(export_filename("noext", 3, 4), "noext_3-4.bvh");
    }

    #[test]
    fn statuses_map_to_http_codes() {
        let code = |s: tonic::Status| ApiError::from(s).status;
        assert_eq!(
            code(tonic::Status::invalid_argument("x")),
            StatusCode::BAD_REQUEST
        );
        assert_eq!(code(tonic::Status::not_found("x")), StatusCode::NOT_FOUND);
        assert_eq!(
            code(tonic::Status::failed_precondition("x")),
            StatusCode::CONFLICT
        );
        assert_eq!(
            code(tonic::Status::unavailable("x")),
            StatusCode::INTERNAL_SERVER_ERROR
        );
    }
}
