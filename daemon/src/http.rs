//! The web UI and its small JSON API (SPEC §5), served by `motionmapd` on `--http`.
//!
//! A thin adapter over the archive: each handler parses its query string (syntax only; a
//! malformed or unknown parameter is a 400 naming it), builds the same validated request as
//! the gRPC service ([`crate::request`]), calls the archive, and renders the answer with the
//! same conversions and JSON as gRPC and the CLI ([`crate::service::convert`],
//! [`motionmap_proto::json`]). No search, rendering or indexing logic lives here. An
//! [`Error`] becomes an HTTP status in one function, [`http_status`], with a JSON body
//! `{"error": "..."}`.
//!
//! Nodes are named by id = y·nx + x, files by their path relative to the archive root.
//! `generation` is optional everywhere (0 or absent = the current one); when given and not
//! current, the request fails with 409 naming the current generation.
//!
//! | request | reply |
//! | --- | --- |
//! | `GET /` (and `/style.css`, and the page's JavaScript modules `daemon/ui/NAME.js` at `/NAME.js` as `text/javascript`, `/app.js` the entry) | the page |
//! | `GET /api/status` | as `motionmap status --json` |
//! | `GET /api/map` | `{generation, grid: {nx, ny}, labels: [label per node], borders: [bool per node], clusters: [{label, icon_node, nodes}], frame_counts: [per node], quantization_error, topographic_error, samples, neighbour_distance, t_step}` |
//! | `GET /api/files?offset=&limit=&filter=` | `{total, offset, files: [...]}`, each file as in `motionmap files --json`; `limit` ≤ 1000, default 200 |
//! | `GET /api/icon/{node}.png?view=front\|side\|top&size=&generation=` | PNG; with a `generation` it is immutable (`Cache-Control: max-age=1 year, immutable` and an `ETag`), without one `no-cache` |
//! | `GET /api/map.png?cell=&generation=&level=` | PNG of the whole map (its frame counts change as takes are indexed: cached for a minute with a `generation`, else `no-cache`) |
//! | `GET /api/trajectory.png?file=&cell=&subdivision=&generation=` | PNG of the map with the take's trajectory through virtual nodes |
//! | `GET /api/trajectory?file=&generation=` | `{generation, file, frames, frame_time, runs: [[node, first, last], ...]}`: the node of every frame, run-length coded (`GetFileNodes`) |
//! | `GET /api/locate?file=&frame=` | as `motionmap locate --json` |
//! | `GET /api/expand?node=&threshold=&generation=` | `{generation, node, threshold, nodes: [...]}` |
//! | `GET /api/search?keys=1,2&threshold=&max_frames=&generation=&offset=&limit=&order=rank\|file&files=GLOB,GLOB&mirror=` | as `motionmap search --json` (segments best first, each with its `score`), plus `keys`, `threshold` and `offset`; `limit` default 100, ≤ 10000; `mirror=true` also searches the mirrored keys (segments found only so carry `"mirrored": true`) |
//! | `GET /api/like?file=&start=&end=&generation=&offset=&limit=&order=&files=` | query by example clip: as `/api/search`, plus `like: {file, start, end}` |
//! | `GET /api/export?file=&start=&end=` | the segment as a BVH download (`Content-Disposition: attachment; filename="walk_12-80.bvh"`) |
//! | `GET /api/points?file=&start=&end=` | `{file, frame_time, start, points: [19 canonical point names], frames: [[[x, y, z] per point] per frame]}`: world positions in body lengths, +Y up, the root's travel included (`GetPoints`); `start`/`end` optional (the whole take, at most 100,000 frames) |
//! | `GET/POST /api/tags`, `DELETE /api/tags/{id}` | the team's tags ([`tags`]); `tags=A,B` narrows `/api/search` and `/api/like` |
//! | `GET /metrics` | the daemon's metrics in the Prometheus text format ([`crate::metrics`]) |
//!
//! `neighbour_distance` is the median distance d̃ between the model vectors of
//! 4-neighbouring nodes and `t_step` the engine's "widen T" step (half of it), both computed
//! exactly from the map. The animated previews draw `/api/points` (the engine's rig mapping);
//! `/api/export` is the results' BVH download.

use crate::archive::Archive;
use crate::auth::Caller;
use crate::error::{Error, off_thread};
use crate::request::{self, Export, Icon, Key, Like, MapPicture, Order, Page, Search, Trajectory};
use crate::service::convert;
use crate::store::StoreError;
use axum::Router;
use axum::extract::{FromRequestParts, Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header, request::Parts};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use motionmap_engine::render::View;
use motionmap_proto::{self as pb, json};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::sync::Arc;

mod play;
mod tags;

const INDEX_HTML: &str = include_str!("../ui/index.html");
const STYLE_CSS: &str = include_str!("../ui/style.css");
/// The page's JavaScript modules (`daemon/ui/*.js`, `app.js` the entry), each served at its
/// own path.
const SCRIPTS: [(&str, &str); 17] = [
    ("/app.js", include_str!("../ui/app.js")),
    ("/api.js", include_str!("../ui/api.js")),
    ("/state.js", include_str!("../ui/state.js")),
    ("/status.js", include_str!("../ui/status.js")),
    ("/levels.js", include_str!("../ui/levels.js")),
    ("/grid.js", include_str!("../ui/grid.js")),
    ("/map.js", include_str!("../ui/map.js")),
    ("/overlay.js", include_str!("../ui/overlay.js")),
    ("/posture.js", include_str!("../ui/posture.js")),
    ("/keys.js", include_str!("../ui/keys.js")),
    ("/search.js", include_str!("../ui/search.js")),
    ("/results.js", include_str!("../ui/results.js")),
    ("/preview.js", include_str!("../ui/preview.js")),
    ("/takes.js", include_str!("../ui/takes.js")),
    ("/player.js", include_str!("../ui/player.js")),
    ("/motion.js", include_str!("../ui/motion.js")),
    ("/tags.js", include_str!("../ui/tags.js")),
];
const JAVASCRIPT: &str = "text/javascript; charset=utf-8";

/// Default and largest page of `/api/search`.
const SEARCH_PAGE: u32 = 100;
const SEARCH_MAX: u32 = request::MAX_SEGMENTS as u32;
/// Cache lifetime of generation-pinned pictures.
const IMMUTABLE: &str = "public, max-age=31536000, immutable";

type Shared = Arc<Archive>;

/// The web UI and JSON API over `archive`.
pub fn router(archive: Arc<Archive>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/index.html", get(index))
        .merge(scripts())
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
        .route("/api/like", get(like))
        .route("/api/export", get(export))
        .route("/api/points", get(points))
        .merge(play::routes())
        .merge(tags::routes())
        .route("/metrics", get(metrics))
        .fallback(not_found)
        .with_state(archive)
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

/// The one mapping of the daemon's errors to HTTP status codes.
pub fn http_status(e: &Error) -> StatusCode {
    match e {
        Error::UnknownFile(_) | Error::UnknownTag(_) => StatusCode::NOT_FOUND,
        Error::UnknownNode { .. } | Error::BadArgument(_) => StatusCode::BAD_REQUEST,
        Error::NoMap
        | Error::StaleGeneration { .. }
        | Error::NotIndexed { .. }
        | Error::Changed(_)
        | Error::Busy(_) => StatusCode::CONFLICT,
        Error::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
        Error::PermissionDenied(_) => StatusCode::FORBIDDEN,
        Error::TooMuchWork(_) => StatusCode::TOO_MANY_REQUESTS,
        Error::Store(StoreError::NoSpace(_)) => StatusCode::INSUFFICIENT_STORAGE,
        Error::Store(_) | Error::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
    }
}

impl From<Error> for ApiError {
    fn from(e: Error) -> ApiError {
        ApiError {
            status: http_status(&e),
            message: e.to_string(),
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
        Ok(self.parsed("threshold", "a number")?.unwrap_or(0.0))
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

fn view_of(p: &Params) -> Result<View, ApiError> {
    let v = p.text("view").unwrap_or("front");
    v.parse().map_err(|_| {
        ApiError::bad_request(format!("parameter view={v:?}: expected front, side or top"))
    })
}

/// `keys=12,40` (nodes) or `keys=12,walk/take.bvh:100` (a frame key: its take's path, a
/// colon, the frame): each item a node id or `PATH:FRAME`, in order (a path with a comma
/// cannot be a key here; gRPC takes any).
fn keys_of(p: &Params) -> Result<Vec<Key>, ApiError> {
    let text = p.required("keys")?;
    let bad = || {
        ApiError::bad_request(format!(
            "parameter keys={text:?}: expected node ids or PATH:FRAME frames separated by commas, e.g. keys=12,walk.bvh:100"
        ))
    };
    text.split(',')
        .map(|k| {
            let k = k.trim();
            if let Ok(node) = k.parse::<u32>() {
                return Ok(Key::Node(node));
            }
            let (file, frame) = k.rsplit_once(':').ok_or_else(bad)?;
            let frame = frame.trim().parse::<u32>().map_err(|_| bad())?;
            Ok(Key::frame(file, frame)?)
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

/// `walk_12-80.bvh` for frames 12..=80 of `dir/walk.bvh`: the take's name, ASCII-safe
/// (`a_Take_2_12-80.bvh` for the stack `Take 2` of `dir/a.fbx`).
pub fn export_filename(file: &str, start: u32, end: u32) -> String {
    let (file, stack) = motionmap_engine::take::split_key(file);
    let base = file.rsplit(['/', '\\']).next().unwrap_or(file);
    let stem = match base.len().checked_sub(4) {
        Some(cut)
            if base.is_char_boundary(cut)
                && (base[cut..].eq_ignore_ascii_case(".bvh")
                    || base[cut..].eq_ignore_ascii_case(".fbx")) =>
        {
            &base[..cut]
        }
        _ => base,
    };
    let stem = match stack {
        Some(s) => format!("{stem}_{s}"),
        None => stem.to_string(),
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

/// One route per JavaScript module of the page ([`SCRIPTS`]).
fn scripts() -> Router<Shared> {
    SCRIPTS.iter().fold(Router::new(), |router, &(path, body)| {
        router.route(path, get(move || async move { asset(JAVASCRIPT, body) }))
    })
}

async fn style_css() -> Response {
    asset("text/css; charset=utf-8", STYLE_CSS)
}

/// Runs blocking archive work (disk, rendering) off the async threads.
async fn run<T: Send + 'static>(
    archive: &Shared,
    f: impl FnOnce(&Archive) -> Result<T, Error> + Send + 'static,
) -> Result<T, ApiError> {
    let a = archive.clone();
    crate::background::foreground();
    Ok(off_thread(move || f(&a)).await?)
}

/// `/api/status`, plus (issue 16) `token` and `role` of the caller (`null` on a server
/// without tokens, where everyone may do everything): the page hides what the role may
/// not do.
async fn status(
    State(a): State<Shared>,
    caller: Option<axum::Extension<Caller>>,
    p: Params,
) -> ApiResult {
    p.only(&[])?;
    let reply = convert::status(&a.status(), a.root());
    let mut v = json::status_json(&reply);
    let c = caller.map(|c| c.0);
    v["token"] = c
        .as_ref()
        .map_or(Value::Null, |c| Value::from(c.name.clone()));
    v["role"] = c
        .as_ref()
        .map_or(Value::Null, |c| Value::from(c.role.name()));
    Ok(json_response(v))
}

/// `/metrics`: the Prometheus text exposition.
async fn metrics(State(a): State<Shared>) -> Response {
    let mut r = a.metrics_text().into_response();
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(crate::metrics::CONTENT_TYPE),
    );
    r
}

async fn map(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&[])?;
    Ok(json_response(json::map_json(&convert::map(
        &a.queries().map_view(0)?,
    ))))
}

async fn files(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&["offset", "limit", "filter"])?;
    let page = Page::new(
        p.text("filter").unwrap_or(""),
        p.u32_or("offset", 0)?,
        p.u32_or("limit", 0)?,
    )?;
    let (files, total) = a.queries().list(&page);
    let files: Vec<Value> = files
        .into_iter()
        .map(|f| {
            let facts = a.queries().take_facts(f.id);
            json::file_json(&convert::file_with_facts(f, facts))
        })
        .collect();
    Ok(json_response(json!({
        "total": total,
        "offset": page.offset,
        "files": files,
    })))
}

async fn icon(
    State(a): State<Shared>,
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
    let icon = Icon::new(p.generation()?, node, view_of(&p)?, p.u32_or("size", 0)?)?;
    let etag = (icon.generation != 0).then(|| {
        format!(
            "\"icon-g{}-n{node}-{}-{}\"",
            icon.generation,
            icon.view.name(),
            icon.size
        )
    });
    if let Some(r) = not_modified(&headers, &etag) {
        return Ok(r);
    }
    let png = run(&a, move |a| a.queries().icon_png(&icon)).await?;
    Ok(png_response(png, etag))
}

async fn map_png(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&["cell", "generation", "level"])?;
    let level = p.parsed("level", "a whole number ≥ 0")?;
    let picture = MapPicture::new(p.generation()?, p.u32_or("cell", 0)?)?.at_level(level);
    let pinned = picture.generation != 0;
    let png = run(&a, move |a| a.queries().map_png(&picture)).await?;
    let mut r = png_response(png, None);
    if pinned {
        // Frame counts change as takes are indexed within a generation: a minute at most.
        r.headers_mut().insert(
            header::CACHE_CONTROL,
            HeaderValue::from_static("public, max-age=60"),
        );
    }
    Ok(r)
}

async fn trajectory_png(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "cell", "subdivision", "generation"])?;
    let t = Trajectory::new(
        p.generation()?,
        p.required("file")?,
        p.u32_or("subdivision", 0)?,
        p.u32_or("cell", 0)?,
    )?;
    let png = run(&a, move |a| a.queries().trajectory_png(&t)).await?;
    Ok(png_response(png, None))
}

async fn trajectory(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "generation"])?;
    let nodes = a
        .queries()
        .file_nodes(p.required("file")?, p.generation()?)?;
    Ok(json_response(json::file_nodes_json(&convert::file_nodes(
        &nodes,
    ))))
}

/// `/api/points`: a take's canonical points, as `motionmap points --json` prints them.
async fn points(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "start", "end"])?;
    let asked = request::Points::new(
        p.required("file")?,
        p.parsed("start", "a frame number")?,
        p.parsed("end", "a frame number")?,
    )?;
    let reply = run(&a, move |a| a.queries().points(&asked)).await?;
    let text = json::points_json_text(&convert::points(reply));
    Ok((
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        text,
    )
        .into_response())
}

async fn locate(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&["file", "frame"])?;
    let located = a
        .queries()
        .locate(p.required("file")?, p.required_u32("frame")?)?;
    Ok(json_response(json::locate_json(&convert::located(located))))
}

async fn expand(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&["node", "threshold", "generation"])?;
    let generation = p.generation()?;
    let node = p.required_u32("node")?;
    let threshold = request::threshold(p.threshold()?)?;
    let nodes = a.queries().expand(generation, node, threshold)?;
    Ok(json_response(json!({
        "generation": generation,
        "node": node,
        "threshold": threshold,
        "nodes": nodes,
    })))
}

/// `/api/search`.
async fn search(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&[
        "keys",
        "threshold",
        "max_frames",
        "generation",
        "offset",
        "limit",
        "mirror",
        "order",
        "files",
        "min_speed",
        "max_speed",
        "in_place",
        "max_foot_slide",
        "tags",
    ])?;
    let offset = at_most("offset", p.u32_or("offset", 0)?, SEARCH_MAX)?;
    let mirror = p
        .parsed::<bool>("mirror", "true or false")?
        .unwrap_or(false);
    let limit = at_most("limit", p.u32_or("limit", SEARCH_PAGE)?, SEARCH_MAX)?;
    let search = Search::new(
        p.generation()?,
        keys_of(&p)?,
        p.threshold()?,
        p.u32_or("max_frames", 0)?,
        // The archive answers from the first segment: ask for everything up to this page's
        // end, then skip to the page.
        (offset + limit).clamp(1, SEARCH_MAX),
    )?
    .narrowed(order_of(&p)?, &globs_of(&p))?
    .filtered(play::facts_filter_of(&p)?)
    .tagged(&tags::tags_of(&p))?;
    let search = Search { mirror, ..search };
    let asked = search.clone();
    let reply = convert::found(run(&a, move |a| a.queries().search(&asked)).await?);
    let mut body = json::search_json(&page_of(reply, offset, limit));
    body["threshold"] = json!(search.threshold);
    body["offset"] = json!(offset);
    Ok(json_response(body))
}

/// Query by example clip (issue 13): as `/api/search`, for frames `start..=end` of `file`.
async fn like(State(a): State<Shared>, p: Params) -> ApiResult {
    p.only(&[
        "file",
        "start",
        "end",
        "generation",
        "offset",
        "limit",
        "order",
        "files",
        "min_speed",
        "max_speed",
        "in_place",
        "max_foot_slide",
        "tags",
    ])?;
    let offset = at_most("offset", p.u32_or("offset", 0)?, SEARCH_MAX)?;
    let limit = at_most("limit", p.u32_or("limit", SEARCH_PAGE)?, SEARCH_MAX)?;
    let like = Like::new(
        p.generation()?,
        p.required("file")?,
        p.required_u32("start")?,
        p.required_u32("end")?,
        (offset + limit).clamp(1, SEARCH_MAX),
        order_of(&p)?,
        &globs_of(&p),
    )?
    .filtered(play::facts_filter_of(&p)?)
    .tagged(&tags::tags_of(&p))?;
    let clip = like.clip.clone();
    let found = run(&a, move |a| a.queries().search_like(&like)).await?;
    let mut body = json::search_json(&page_of(convert::found(found), offset, limit));
    body["like"] = json!({ "file": clip.file, "start": clip.start, "end": clip.end });
    body["offset"] = json!(offset);
    Ok(json_response(body))
}

/// The segments `offset..offset + limit` of an answer.
fn page_of(mut reply: pb::SearchReply, offset: u32, limit: u32) -> pb::SearchReply {
    reply.segments = reply
        .segments
        .into_iter()
        .skip(offset as usize)
        .take(limit as usize)
        .collect();
    reply
}

/// `order=rank|file` (default rank).
fn order_of(p: &Params) -> Result<Order, ApiError> {
    match p.text("order") {
        None | Some("rank") => Ok(Order::Rank),
        Some("file") => Ok(Order::File),
        Some(other) => Err(ApiError::bad_request(format!(
            "parameter order={other:?}: expected rank or file"
        ))),
    }
}

/// `files=GLOB,GLOB` (globs separated by commas; none: every take).
fn globs_of(p: &Params) -> Vec<String> {
    p.text("files")
        .map(|t| {
            t.split(',')
                .map(str::trim)
                .filter(|g| !g.is_empty())
                .map(String::from)
                .collect()
        })
        .unwrap_or_default()
}

async fn export(
    State(a): State<Shared>,
    caller: Option<axum::Extension<Caller>>,
    p: Params,
) -> ApiResult {
    p.only(&[
        "file", "start", "end", "in_place", "mirror", "handles", "fps",
    ])?;
    let export = Export::new(
        p.required("file")?,
        p.required_u32("start")?,
        p.required_u32("end")?,
    )?
    .with_options(
        p.parsed::<bool>("in_place", "true or false")?
            .unwrap_or(false),
        p.parsed::<bool>("mirror", "true or false")?
            .unwrap_or(false),
        p.u32_or("handles", 0)?,
        p.parsed("fps", "a number")?.unwrap_or(0.0),
    )?;
    let who = crate::auth::caller_name(caller.as_ref().map(|c| &c.0)).to_string();
    tracing::info!(token = %who, file = %export.file, start = export.start, end = export.end, options = ?export.options, "export (web)");
    let disposition = format!("attachment; filename=\"{}\"", play::export_name(&export));
    let exported = run(&a, move |a| a.queries().export(&export)).await?;
    let bytes = exported.bytes;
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
        assert_eq!(export_filename("x/a.FBX", 3, 4), "a_3-4.bvh");
        assert_eq!(
            export_filename("x/a.fbx#Armature|walk/1", 3, 4),
            "a_Armature_walk_1_3-4.bvh"
        );
    }

    #[test]
    fn errors_map_to_http_codes() {
        let code = |e: Error| http_status(&e);
        assert_eq!(
            code(Error::BadArgument("x".into())),
            StatusCode::BAD_REQUEST
        );
        assert_eq!(code(Error::UnknownFile("x".into())), StatusCode::NOT_FOUND);
        assert_eq!(code(Error::NoMap), StatusCode::CONFLICT);
        assert_eq!(
            code(Error::StaleGeneration {
                wanted: 1,
                current: 2
            }),
            StatusCode::CONFLICT
        );
        assert_eq!(
            code(Error::Unavailable("x".into())),
            StatusCode::SERVICE_UNAVAILABLE
        );
    }
}
