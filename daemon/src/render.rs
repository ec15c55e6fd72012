//! Pictures (SPEC §2 "Rendering", paper §3.2–3.3): stick figures of postures from three
//! viewpoints, the whole map with its cluster regions, borders and posture icons, and a take's
//! trajectory over the map through virtual nodes. Pure functions: vectors in, PNG bytes out.
//!
//! **Figures.** A posture vector is drawn as the canonical skeleton ([`pose::BONES`]) with
//! round-capped bones, the head as a filled disc, the trunk dark grey, the performer's left
//! limbs blue and right limbs orange (Okabe–Ito colours, readable for colour-blind people),
//! nearer bones over farther ones and far bones slightly paler. The posture frame has +Y
//! up, the left hip on +X and the body facing +Z (toes in front of the ankles), so:
//! - [`View::Front`] looks at the face (camera on +Z): the performer's left is on the
//!   picture's right, as when facing a person;
//! - [`View::Side`] looks at the performer's right side (camera on −X): the front is on the
//!   picture's right;
//! - [`View::Top`] looks down (camera on +Y) with the front towards the top of the picture
//!   and the performer's left on the picture's left.
//!
//! The scale is fixed, [`FIGURE_SPAN`] body lengths across the picture, so figures of
//! different nodes compare: a standing figure fills about 80 % of the height. The pelvis is
//! at the horizontal centre (and at the centre in the top view). Front and side views get
//! a faint ground line and shadow under the lowest point of the figure (the posture vector
//! knows nothing of the floor: the figure's lowest point stands on it).
//!
//! **Maps.** An `nx × ny` grid of `cell`-pixel squares (node `y * nx + x` at column `x`,
//! row `y` from the top). Each cluster is tinted with a light colour from a palette of 12
//! hues, chosen so that touching regions differ, deeper where more frames fall when counts
//! are given;
//! thick dark lines separate 4-neighbours of different labels; the paper's border (ridge)
//! nodes carry a small grey dot; each cluster's icon node shows the front view of its model
//! vector. [`map_png_with_marks`] also shades chosen nodes (e.g. a key's expanded set).
//!
//! **Trajectories (paper §3.3, Figure 5).** [`VirtualGrid`] subdivides every cell `k × k`:
//! the lattice of `((nx−1)k+1) × ((ny−1)k+1)` actual-or-virtual nodes, whose model vectors
//! are bilinear interpolations of the four surrounding actual nodes (the paper interpolates
//! joint quaternions spherically; our vectors are positions, so the interpolation is
//! linear, as SPEC §2 says). Every frame goes to its nearest lattice node: the blocked,
//! vectorised [`BmuSearcher`] scans the whole lattice (6561 nodes for a 21 × 21 map at
//! k = 4: a 2000-frame take in some tens of milliseconds), then exact distances to the
//! lattice neighbours correct the near-ties its ranking formula can misorder by rounding
//! (so the answer is the exact nearest node up to float rounding). The take is drawn as a
//! polyline through those nodes over a paler map, its colour running from deep blue (first
//! frame, marked by a ring) to orange (last frame, marked by a square).

use std::str::FromStr;

use glam::Vec3;
use rayon::prelude::*;
use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, Path, PathBuilder, PixmapPaint, Rect, Stroke,
    Transform,
};

use crate::bmu::BmuSearcher;
use crate::cluster::Clustering;
use crate::pose::{self, BONES, DIM, POINTS, Point};
use crate::som::Map;

/// The pixmap type of the `*_pixmap` functions (premultiplied RGBA8), re-exported so that
/// callers need not depend on tiny-skia to name it.
pub use tiny_skia::Pixmap;

/// Largest picture side, in pixels.
pub const MAX_SIDE: u32 = 4096;

/// Default subdivision of a cell into virtual nodes (SPEC §2).
pub const DEFAULT_SUBDIVISION: usize = 4;

/// Largest accepted subdivision.
pub const MAX_SUBDIVISION: usize = 32;

/// Largest accepted number of lattice nodes of a [`VirtualGrid`] (bounds its memory).
pub const MAX_VIRTUAL_NODES: usize = 1 << 18;

/// Body lengths (head-to-ankle units of the posture vectors) across a figure picture.
pub const FIGURE_SPAN: f32 = 1.5;

/// Height (body lengths, pelvis = 0) at the middle of front and side pictures: a little
/// below the pelvis, because the feet reach farther down than the head reaches up.
const FIGURE_MIDDLE: f32 = -0.02;

/// Head disc radius, body lengths.
const HEAD_RADIUS: f32 = 0.072;

/// Bone width as a share of the picture side.
const BONE_WIDTH: f32 = 0.042;

/// Thinnest bone, pixels (keeps 32–48 px icons readable).
const MIN_BONE_PX: f32 = 1.6;

const TRUNK: [f32; 3] = [0.22, 0.22, 0.25];
const LEFT: [f32; 3] = [0.0, 0.45, 0.70];
const RIGHT: [f32; 3] = [0.90, 0.45, 0.0];
const BACKGROUND: [f32; 3] = [0.988, 0.988, 0.980];
const BORDER_LINE: [f32; 3] = [0.16, 0.16, 0.18];
/// Trajectory colours from the first frame to the last (plasma-like, without its yellow).
const TRACK: [[f32; 3]; 4] = [
    [0.05, 0.03, 0.53],
    [0.49, 0.01, 0.66],
    [0.80, 0.28, 0.47],
    [0.97, 0.55, 0.20],
];

/// A viewpoint of a stick figure (see the module doc for the exact cameras).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum View {
    /// From the front, looking at the face.
    #[default]
    Front,
    /// From the performer's right side, front to the picture's right.
    Side,
    /// From above, front to the picture's top.
    Top,
}

impl View {
    /// Every view.
    pub const ALL: [View; 3] = [View::Front, View::Side, View::Top];

    /// `front`, `side` or `top`.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
            View::Top => "top",
        }
    }

    /// Screen coordinates of a posture-frame point: (right, up, towards the viewer).
    fn project(self, p: Vec3) -> Vec3 {
        match self {
            View::Front => Vec3::new(p.x, p.y, p.z),
            View::Side => Vec3::new(p.z, p.y, -p.x),
            View::Top => Vec3::new(-p.x, p.z, p.y),
        }
    }

    /// The (right, up) screen point at the middle of the picture.
    fn middle(self) -> (f32, f32) {
        match self {
            View::Front | View::Side => (0.0, FIGURE_MIDDLE),
            View::Top => (0.0, 0.0),
        }
    }
}

impl FromStr for View {
    type Err = RenderError;

    /// Parses `front`, `side` or `top` (any case).
    fn from_str(s: &str) -> Result<View, RenderError> {
        View::ALL
            .into_iter()
            .find(|v| v.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| RenderError::UnknownView(s.to_string()))
    }
}

/// Why a picture could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    #[error("image size {width}×{height} px is out of range: each side must be 1 to {MAX_SIDE} px")]
    BadSize { width: u64, height: u64 },
    #[error("vector has {len} values, expected {expected}")]
    BadVectorLength { len: usize, expected: usize },
    #[error("frame data has {len} values, not a multiple of the vector length {dim}")]
    BadFrames { len: usize, dim: usize },
    #[error("vector value {value} at index {index} is not a finite number")]
    NotFinite { index: usize, value: f32 },
    #[error("the map has no nodes")]
    EmptyMap,
    #[error("inconsistent map: {0}")]
    BadMap(String),
    #[error("clustering does not fit the map: {0}")]
    BadClustering(String),
    #[error("frame counts have {len} entries, the map has {nodes} nodes")]
    BadCounts { len: usize, nodes: usize },
    #[error("marked node {node} is not on the map ({nodes} nodes)")]
    BadMark { node: u32, nodes: usize },
    #[error(
        "subdivision k = {k} is out of range: 1 to {MAX_SUBDIVISION}, and at most \
         {MAX_VIRTUAL_NODES} lattice nodes"
    )]
    BadSubdivision { k: usize },
    #[error("unknown view {0:?}: expected front, side or top")]
    UnknownView(String),
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

// ---------------------------------------------------------------------------------------
// Small drawing helpers.

fn color(c: [f32; 3], alpha: f32) -> Color {
    Color::from_rgba(
        c[0].clamp(0.0, 1.0),
        c[1].clamp(0.0, 1.0),
        c[2].clamp(0.0, 1.0),
        alpha.clamp(0.0, 1.0),
    )
    .unwrap_or(Color::BLACK)
}

fn paint(c: [f32; 3], alpha: f32) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(color(c, alpha));
    p.anti_alias = true;
    p
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// HSL (hue in degrees, saturation and lightness in 0..1) to RGB.
fn hsl(h: f32, s: f32, l: f32) -> [f32; 3] {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h.rem_euclid(360.0) / 60.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    [r + m, g + m, b + m]
}

fn round_stroke(width: f32) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    }
}

fn segment(a: (f32, f32), b: (f32, f32)) -> Option<Path> {
    let mut pb = PathBuilder::new();
    pb.move_to(a.0, a.1);
    pb.line_to(b.0, b.1);
    pb.finish()
}

fn disc(pix: &mut Pixmap, c: (f32, f32), r: f32, p: &Paint) {
    if let Some(path) = PathBuilder::from_circle(c.0, c.1, r.max(0.3)) {
        pix.fill_path(&path, p, FillRule::Winding, Transform::identity(), None);
    }
}

/// A line, or a disc where the line is (nearly) a point: a bone seen end-on still shows.
fn line(pix: &mut Pixmap, a: (f32, f32), b: (f32, f32), width: f32, p: &Paint) {
    if (a.0 - b.0).hypot(a.1 - b.1) < 0.05 {
        disc(pix, a, width / 2.0, p);
    } else if let Some(path) = segment(a, b) {
        pix.stroke_path(&path, p, &round_stroke(width), Transform::identity(), None);
    }
}

fn check_side(width: u64, height: u64) -> Result<(), RenderError> {
    let ok = |s: u64| (1..=u64::from(MAX_SIDE)).contains(&s);
    if ok(width) && ok(height) {
        Ok(())
    } else {
        Err(RenderError::BadSize { width, height })
    }
}

fn new_pixmap(width: u64, height: u64) -> Result<Pixmap, RenderError> {
    check_side(width, height)?;
    Pixmap::new(width as u32, height as u32).ok_or(RenderError::BadSize { width, height })
}

fn encode(pix: &Pixmap) -> Result<Vec<u8>, RenderError> {
    pix.encode_png()
        .map_err(|e| RenderError::Encode(e.to_string()))
}

fn check_vector(v: &[f32], expected: usize) -> Result<(), RenderError> {
    if v.len() != expected {
        return Err(RenderError::BadVectorLength {
            len: v.len(),
            expected,
        });
    }
    check_finite(v)
}

fn check_finite(v: &[f32]) -> Result<(), RenderError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(RenderError::NotFinite {
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------
// Stick figures.

/// Which colour family a bone belongs to.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    Trunk,
    Left,
    Right,
}

/// The limb of a bone, by its far end: girdle bones (chest to shoulder, pelvis to hip)
/// belong to the trunk.
fn side_of(end: Point) -> Side {
    use Point::*;
    match end {
        LeftElbow | LeftWrist | LeftKnee | LeftAnkle | LeftToe => Side::Left,
        RightElbow | RightWrist | RightKnee | RightAnkle | RightToe => Side::Right,
        _ => Side::Trunk,
    }
}

fn side_color(s: Side) -> [f32; 3] {
    match s {
        Side::Trunk => TRUNK,
        Side::Left => LEFT,
        Side::Right => RIGHT,
    }
}

/// What to draw under a figure.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Ground {
    /// Nothing.
    None,
    /// A soft shadow under the lowest points.
    Shadow,
    /// The shadow and a faint ground line.
    Line,
}

/// Where a figure goes: the square of side `size` pixels at (`x0`, `y0`).
#[derive(Clone, Copy)]
struct Square {
    x0: f32,
    y0: f32,
    size: f32,
}

/// One thing to paint, ordered far to near.
struct Element {
    depth: f32,
    side: Side,
    /// A bone from `a` to `b`, or the head disc at `a` when `b` is `None`.
    a: (f32, f32),
    b: Option<(f32, f32)>,
}

/// Draws the stick figure of posture points `pts` (pelvis first, see [`pose::points_of`]).
fn draw_figure(
    pix: &mut Pixmap,
    pts: &[Vec3; POINTS.len()],
    view: View,
    at: Square,
    ground: Ground,
) {
    let scale = at.size / FIGURE_SPAN;
    let (mu, mv) = view.middle();
    let screen = |p: Vec3| {
        let q = view.project(p);
        (
            (
                at.x0 + at.size * 0.5 + (q.x - mu) * scale,
                at.y0 + at.size * 0.5 - (q.y - mv) * scale,
            ),
            q.z,
        )
    };
    let width = (at.size * BONE_WIDTH).max(MIN_BONE_PX);
    let head_r = (HEAD_RADIUS * scale).max(width * 1.15);

    let pt = |p: Point| pts[p.index()];
    let up = (pt(Point::Head) - pt(Point::Neck)).normalize_or(Vec3::Y);
    let head_centre = pt(Point::Head) + up * (HEAD_RADIUS * 0.85);

    let mut elements: Vec<Element> = BONES
        .iter()
        .map(|&(a, b)| {
            let (pa, da) = screen(pt(a));
            let (pb, db) = screen(pt(b));
            Element {
                depth: (da + db) * 0.5,
                side: side_of(b),
                a: pa,
                b: Some(pb),
            }
        })
        .collect();
    let (hc, hd) = screen(head_centre);
    elements.push(Element {
        depth: hd,
        side: Side::Trunk,
        a: hc,
        b: None,
    });
    // Far to near; stable, so equal depths keep the skeleton's order.
    elements.sort_by(|x, y| x.depth.total_cmp(&y.depth));

    if ground != Ground::None && view != View::Top {
        draw_ground(pix, pts, &screen, at, width, ground);
    }

    let mean_depth = pts.iter().map(|&p| view.project(p).z).sum::<f32>() / pts.len() as f32;
    for e in &elements {
        // Bones well behind the body's middle are paler: a depth cue in side and top views.
        let behind = ((mean_depth - e.depth) / 0.35).clamp(0.0, 1.0);
        let c = mix(side_color(e.side), BACKGROUND, 0.4 * behind);
        let p = paint(c, 1.0);
        match e.b {
            Some(b) => {
                let w = if e.side == Side::Trunk {
                    width * 1.15
                } else {
                    width
                };
                line(pix, e.a, b, w, &p);
            }
            None => disc(pix, e.a, head_r, &p),
        }
    }
}

/// The shadow (and ground line) under a front or side figure.
fn draw_ground(
    pix: &mut Pixmap,
    pts: &[Vec3; POINTS.len()],
    screen: &dyn Fn(Vec3) -> ((f32, f32), f32),
    at: Square,
    width: f32,
    ground: Ground,
) {
    let screen_pts: Vec<(f32, f32)> = pts.iter().map(|&p| screen(p).0).collect();
    let lowest = screen_pts.iter().map(|p| p.1).fold(f32::MIN, f32::max);
    let floor = lowest + width * 0.5 + (at.size / 200.0).max(0.5);
    // The shadow spans the points near the floor (the feet when standing).
    let near: Vec<f32> = screen_pts
        .iter()
        .filter(|p| p.1 > lowest - at.size * 0.06)
        .map(|p| p.0)
        .collect();
    let lo = near.iter().copied().fold(f32::MAX, f32::min) - width * 1.5;
    let hi = near.iter().copied().fold(f32::MIN, f32::max) + width * 1.5;
    let h = (width * 1.1).max(1.5);
    if let Some(oval) = Rect::from_ltrb(lo, floor - h / 2.0, hi, floor + h / 2.0)
        && let Some(path) = PathBuilder::from_oval(oval)
    {
        pix.fill_path(
            &path,
            &paint([0.0; 3], 0.13),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    if ground == Ground::Line {
        let lw = (at.size / 256.0).max(1.0);
        if let Some(path) = segment(
            (at.x0 + at.size * 0.08, floor),
            (at.x0 + at.size * 0.92, floor),
        ) {
            let stroke = Stroke {
                width: lw,
                line_cap: LineCap::Round,
                ..Stroke::default()
            };
            pix.stroke_path(
                &path,
                &paint([0.0; 3], 0.22),
                &stroke,
                Transform::identity(),
                None,
            );
        }
    }
}

/// The stick figure of a posture vector ([`DIM`] floats) on a `size × size` pixmap with an
/// opaque light background and, in front and side views, a ground line and shadow.
pub fn posture_pixmap(vector: &[f32], view: View, size: u32) -> Result<Pixmap, RenderError> {
    check_vector(vector, DIM)?;
    let mut pix = new_pixmap(u64::from(size), u64::from(size))?;
    pix.fill(color(BACKGROUND, 1.0));
    let at = Square {
        x0: 0.0,
        y0: 0.0,
        size: size as f32,
    };
    draw_figure(&mut pix, &pose::points_of(vector), view, at, Ground::Line);
    Ok(pix)
}

/// [`posture_pixmap`] as straight (not premultiplied) RGBA8 bytes, row-major, `size²·4`.
pub fn posture_rgba(vector: &[f32], view: View, size: u32) -> Result<Vec<u8>, RenderError> {
    Ok(posture_pixmap(vector, view, size)?.take_demultiplied())
}

/// [`posture_pixmap`] as PNG bytes. `size` is 1 to [`MAX_SIDE`]; figures are readable from
/// about 32 px.
pub fn posture_png(vector: &[f32], view: View, size: u32) -> Result<Vec<u8>, RenderError> {
    encode(&posture_pixmap(vector, view, size)?)
}

// ---------------------------------------------------------------------------------------
// Maps.

/// What to draw on a map besides its regions, borders and icons.
#[derive(Clone, Copy, Default)]
struct MapStyle<'a> {
    counts: Option<&'a [u64]>,
    marks: &'a [(u32, [u8; 4])],
    /// Paler regions and icons, as the ground of a trajectory.
    faded: bool,
}

/// Icons need at least this many pixels per cell; smaller cells show a dot instead.
const MIN_ICON_CELL: u32 = 12;

fn check_map(map: &Map) -> Result<(), RenderError> {
    if map.is_empty() {
        return Err(RenderError::EmptyMap);
    }
    if map.dim == 0 || map.nodes.len() != map.len() * map.dim {
        return Err(RenderError::BadMap(format!(
            "{} floats for {} × {} nodes of dim {}",
            map.nodes.len(),
            map.nx,
            map.ny,
            map.dim
        )));
    }
    check_finite(&map.nodes)
}

fn check_clustering(map: &Map, c: &Clustering) -> Result<(), RenderError> {
    let n = map.len();
    if c.labels.len() != n || c.borders.len() != n {
        return Err(RenderError::BadClustering(format!(
            "{} labels and {} border flags for {n} nodes",
            c.labels.len(),
            c.borders.len()
        )));
    }
    if let Some(&i) = c.icons.iter().find(|&&i| i as usize >= n) {
        return Err(RenderError::BadClustering(format!(
            "icon node {i} is not on the map ({n} nodes)"
        )));
    }
    Ok(())
}

/// Hues of the region tints, in the order they are handed out (30° apart, successive ones
/// far apart).
const HUES: usize = 12;

fn palette_hue(i: usize) -> f32 {
    ((i * 150 + 200) % 360) as f32
}

/// Palette index of every cluster: a greedy colouring of the clusters' adjacency
/// (4-neighbour nodes of different labels), in label order, each cluster taking the hue
/// farthest from those of its already coloured neighbours (ties: the least used hue, then
/// palette order), so that touching regions differ in colour.
fn cluster_hues(map: &Map, labels: &[u32]) -> Vec<usize> {
    let k = labels.iter().max().map_or(0, |&m| m as usize + 1);
    let mut adjacent = vec![Vec::new(); k];
    for y in 0..map.ny {
        for x in 0..map.nx {
            let id = map.id(x, y);
            let mut link = |other: usize| {
                let (a, b) = (labels[id] as usize, labels[other] as usize);
                if a != b {
                    adjacent[a].push(b);
                    adjacent[b].push(a);
                }
            };
            if x + 1 < map.nx {
                link(id + 1);
            }
            if y + 1 < map.ny {
                link(id + map.nx);
            }
        }
    }
    let mut hue: Vec<Option<usize>> = vec![None; k];
    let mut used = [0usize; HUES];
    for c in 0..k {
        adjacent[c].sort_unstable();
        adjacent[c].dedup();
        let spread = |p: usize| {
            adjacent[c]
                .iter()
                .filter_map(|&n| hue[n])
                .map(|q| {
                    let d = (palette_hue(p) - palette_hue(q)).abs();
                    d.min(360.0 - d) as u32
                })
                .min()
                .unwrap_or(360)
        };
        let best = (0..HUES)
            .max_by_key(|&p| (spread(p), std::cmp::Reverse(used[p]), std::cmp::Reverse(p)))
            .unwrap_or(0);
        hue[c] = Some(best);
        used[best] += 1;
    }
    hue.into_iter().map(|h| h.unwrap_or(0)).collect()
}

/// Light tint of palette hue `hue`; `t` in 0..1 deepens it (more frames).
fn cluster_tint(hue: usize, t: f32, faded: bool) -> [f32; 3] {
    let l = 0.90 - 0.20 * t;
    let c = hsl(palette_hue(hue), 0.55, l);
    if faded { mix(c, [1.0; 3], 0.45) } else { c }
}

fn map_pixmap_styled(
    map: &Map,
    clustering: &Clustering,
    cell: u32,
    style: MapStyle,
) -> Result<Pixmap, RenderError> {
    check_map(map)?;
    if map.dim != DIM {
        return Err(RenderError::BadMap(format!(
            "model vectors have {} values, posture vectors {DIM}",
            map.dim
        )));
    }
    check_clustering(map, clustering)?;
    let n = map.len();
    if let Some(counts) = style.counts
        && counts.len() != n
    {
        return Err(RenderError::BadCounts {
            len: counts.len(),
            nodes: n,
        });
    }
    if let Some(&(node, _)) = style.marks.iter().find(|m| m.0 as usize >= n) {
        return Err(RenderError::BadMark { node, nodes: n });
    }
    let (w, h) = (
        map.nx as u64 * u64::from(cell),
        map.ny as u64 * u64::from(cell),
    );
    check_side(u64::from(cell), u64::from(cell))?;
    let mut pix = new_pixmap(w, h)?;
    pix.fill(color([1.0; 3], 1.0));
    let c = cell as f32;
    let rect = |id: usize| {
        let (x, y) = map.coords(id);
        Rect::from_xywh(x as f32 * c, y as f32 * c, c, c)
    };

    // Regions, deeper with more frames (log scale).
    let max_log = style
        .counts
        .map(|k| (k.iter().copied().max().unwrap_or(0) as f32).ln_1p())
        .unwrap_or(0.0);
    let hues = cluster_hues(map, &clustering.labels);
    for id in 0..n {
        let t = match style.counts {
            Some(k) if max_log > 0.0 => (k[id] as f32).ln_1p() / max_log,
            _ => 0.35,
        };
        let tint = cluster_tint(hues[clustering.labels[id] as usize], t, style.faded);
        if let Some(r) = rect(id) {
            pix.fill_rect(r, &paint(tint, 1.0), Transform::identity(), None);
        }
    }
    // Marked nodes.
    for &(node, [r, g, b, a]) in style.marks {
        if let Some(rc) = rect(node as usize) {
            let mut p = Paint::default();
            p.set_color_rgba8(r, g, b, a);
            pix.fill_rect(rc, &p, Transform::identity(), None);
        }
    }
    // Faint grid.
    if cell >= 6 {
        let mut pb = PathBuilder::new();
        for x in 1..map.nx {
            pb.move_to(x as f32 * c, 0.0);
            pb.line_to(x as f32 * c, h as f32);
        }
        for y in 1..map.ny {
            pb.move_to(0.0, y as f32 * c);
            pb.line_to(w as f32, y as f32 * c);
        }
        if let Some(path) = pb.finish() {
            let stroke = Stroke {
                width: 1.0,
                ..Stroke::default()
            };
            pix.stroke_path(
                &path,
                &paint([0.0; 3], 0.08),
                &stroke,
                Transform::identity(),
                None,
            );
        }
    }
    // Border (ridge) nodes.
    let centre = |id: usize| {
        let (x, y) = map.coords(id);
        ((x as f32 + 0.5) * c, (y as f32 + 0.5) * c)
    };
    let dot = paint(BORDER_LINE, if style.faded { 0.15 } else { 0.25 });
    for id in (0..n).filter(|&id| clustering.borders[id]) {
        disc(&mut pix, centre(id), (c * 0.045).max(1.0), &dot);
    }
    // Cluster borders: edges between 4-neighbours of different labels, and the frame.
    let bw = (c * 0.07).max(2.0);
    let mut pb = PathBuilder::new();
    let labels = &clustering.labels;
    for y in 0..map.ny {
        for x in 0..map.nx {
            let id = map.id(x, y);
            if x + 1 < map.nx && labels[id] != labels[id + 1] {
                pb.move_to((x + 1) as f32 * c, y as f32 * c);
                pb.line_to((x + 1) as f32 * c, (y + 1) as f32 * c);
            }
            if y + 1 < map.ny && labels[id] != labels[id + map.nx] {
                pb.move_to(x as f32 * c, (y + 1) as f32 * c);
                pb.line_to((x + 1) as f32 * c, (y + 1) as f32 * c);
            }
        }
    }
    let frame = Rect::from_ltrb(bw / 2.0, bw / 2.0, w as f32 - bw / 2.0, h as f32 - bw / 2.0);
    if let Some(r) = frame {
        pb.push_rect(r);
    }
    let border_alpha = if style.faded { 0.55 } else { 1.0 };
    if let Some(path) = pb.finish() {
        pix.stroke_path(
            &path,
            &paint(BORDER_LINE, border_alpha),
            &round_stroke(bw),
            Transform::identity(),
            None,
        );
    }
    // Icons: front views of the icon nodes (on their own layer when faded).
    if cell >= MIN_ICON_CELL {
        let mut layer = if style.faded {
            Some(new_pixmap(w, h)?)
        } else {
            None
        };
        let target = layer.as_mut().unwrap_or(&mut pix);
        for &icon in &clustering.icons {
            let (x, y) = map.coords(icon as usize);
            let at = Square {
                x0: x as f32 * c,
                y0: y as f32 * c,
                size: c,
            };
            let pts = pose::points_of(map.node(icon as usize));
            draw_figure(target, &pts, View::Front, at, Ground::Shadow);
        }
        if let Some(layer) = layer {
            let p = PixmapPaint {
                opacity: 0.5,
                ..PixmapPaint::default()
            };
            pix.draw_pixmap(0, 0, layer.as_ref(), &p, Transform::identity(), None);
        }
    } else {
        for &icon in &clustering.icons {
            disc(&mut pix, centre(icon as usize), c * 0.3, &paint(TRUNK, 1.0));
        }
    }
    Ok(pix)
}

/// The map as a pixmap: see [`map_png_with_marks`].
pub fn map_pixmap(
    map: &Map,
    clustering: &Clustering,
    cell: u32,
    counts: Option<&[u64]>,
    marks: &[(u32, [u8; 4])],
) -> Result<Pixmap, RenderError> {
    let style = MapStyle {
        counts,
        marks,
        faded: false,
    };
    map_pixmap_styled(map, clustering, cell, style)
}

/// The whole map as PNG: `nx·cell × ny·cell` pixels (each side at most [`MAX_SIDE`]), the
/// cluster regions tinted, borders between clusters drawn thick and dark, border nodes
/// dotted, and the icon of each cluster (its front view; cells under 12 px get a dot).
/// With `counts` (frames per node, one per node), cells with more frames are deeper in
/// colour (log scale). `map.dim` must be [`DIM`].
pub fn map_png(
    map: &Map,
    clustering: &Clustering,
    cell: u32,
    counts: Option<&[u64]>,
) -> Result<Vec<u8>, RenderError> {
    map_png_with_marks(map, clustering, cell, counts, &[])
}

/// [`map_png`] with chosen nodes shaded: every `(node, rgba)` in `marks` paints its cell
/// with that colour over the region tint (source-over, so the alpha says how strongly;
/// e.g. `[255, 200, 0, 140]` for the expanded set of a key), under the borders and icons.
pub fn map_png_with_marks(
    map: &Map,
    clustering: &Clustering,
    cell: u32,
    counts: Option<&[u64]>,
    marks: &[(u32, [u8; 4])],
) -> Result<Vec<u8>, RenderError> {
    encode(&map_pixmap(map, clustering, cell, counts, marks)?)
}

// ---------------------------------------------------------------------------------------
// Trajectories.

/// The map's cells subdivided `k × k` (paper §3.3): a lattice of actual and virtual nodes
/// whose model vectors interpolate the actual nodes bilinearly. Lattice node `(i, j)` sits
/// at map coordinates `(i / k, j / k)` in node units; `(x·k, y·k)` is actual node (x, y).
#[derive(Debug, Clone)]
pub struct VirtualGrid {
    k: usize,
    /// Lattice size, `((nx−1)k+1, (ny−1)k+1)`.
    vx: usize,
    vy: usize,
    dim: usize,
    /// Lattice model vectors, node-major, lattice id `j·vx + i`.
    vectors: Vec<f32>,
    searcher: BmuSearcher,
}

impl VirtualGrid {
    /// Builds the lattice of `map` with subdivision `k` (1 = the actual nodes only).
    pub fn new(map: &Map, k: usize) -> Result<VirtualGrid, RenderError> {
        check_map(map)?;
        if !(1..=MAX_SUBDIVISION).contains(&k) {
            return Err(RenderError::BadSubdivision { k });
        }
        let (vx, vy) = ((map.nx - 1) * k + 1, (map.ny - 1) * k + 1);
        if vx * vy > MAX_VIRTUAL_NODES {
            return Err(RenderError::BadSubdivision { k });
        }
        let dim = map.dim;
        // The cell a lattice index falls in, and its fraction across the cell.
        let split = |i: usize, n: usize| {
            if n == 1 {
                return (0, 0, 0.0);
            }
            let c = (i / k).min(n - 2);
            (c, c + 1, (i - c * k) as f32 / k as f32)
        };
        let mut vectors = Vec::with_capacity(vx * vy * dim);
        for j in 0..vy {
            let (y0, y1, fy) = split(j, map.ny);
            for i in 0..vx {
                let (x0, x1, fx) = split(i, map.nx);
                let corners = [
                    (map.node(map.id(x0, y0)), (1.0 - fx) * (1.0 - fy)),
                    (map.node(map.id(x1, y0)), fx * (1.0 - fy)),
                    (map.node(map.id(x0, y1)), (1.0 - fx) * fy),
                    (map.node(map.id(x1, y1)), fx * fy),
                ];
                vectors
                    .extend((0..dim).map(|d| corners.iter().map(|(m, w)| m[d] * w).sum::<f32>()));
            }
        }
        let lattice = Map {
            nx: vx,
            ny: vy,
            dim,
            nodes: vectors,
        };
        let searcher = BmuSearcher::new(&lattice);
        Ok(VirtualGrid {
            k,
            vx,
            vy,
            dim,
            vectors: lattice.nodes,
            searcher,
        })
    }

    /// The subdivision.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Lattice size `(columns, rows)`.
    pub fn size(&self) -> (usize, usize) {
        (self.vx, self.vy)
    }

    /// Length of the model vectors.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The model vector of lattice node `(i, j)`.
    ///
    /// # Panics
    /// If `(i, j)` is outside the lattice.
    pub fn vector(&self, i: usize, j: usize) -> &[f32] {
        assert!(i < self.vx && j < self.vy, "lattice node out of range");
        let id = j * self.vx + i;
        &self.vectors[id * self.dim..(id + 1) * self.dim]
    }

    fn node(&self, id: usize) -> &[f32] {
        &self.vectors[id * self.dim..(id + 1) * self.dim]
    }

    /// From the blocked search's answer, steps to any of the 8 lattice neighbours that is
    /// nearer by the exact distance (ties: smaller id) until none is: the ranking formula
    /// of the blocked search can misorder near-ties by float rounding.
    fn refine(&self, x: &[f32], id: u32) -> u32 {
        let dist = |a: &[f32]| -> f32 { x.iter().zip(a).map(|(p, q)| (p - q) * (p - q)).sum() };
        let mut best = id as usize;
        let mut best_d = dist(self.node(best));
        loop {
            let (i, j) = (best % self.vx, best / self.vx);
            let mut moved = false;
            for nj in j.saturating_sub(1)..=(j + 1).min(self.vy - 1) {
                for ni in i.saturating_sub(1)..=(i + 1).min(self.vx - 1) {
                    let c = nj * self.vx + ni;
                    let d = dist(self.node(c));
                    if d < best_d || (d == best_d && c < best) {
                        (best, best_d, moved) = (c, d, true);
                    }
                }
            }
            if !moved {
                return best as u32;
            }
        }
    }

    /// Map coordinates (node units) of lattice id `id`.
    fn coords(&self, id: u32) -> (f32, f32) {
        let id = id as usize;
        let k = self.k as f32;
        ((id % self.vx) as f32 / k, (id / self.vx) as f32 / k)
    }

    /// Map coordinates (node units, fractional at virtual nodes) of the actual-or-virtual
    /// node nearest to `x` (exact search over the whole lattice).
    ///
    /// # Panics
    /// If `x.len() != self.dim()`.
    pub fn nearest(&self, x: &[f32]) -> (f32, f32) {
        self.coords(self.refine(x, self.searcher.bmu(x)))
    }

    /// [`nearest`](Self::nearest) of every frame of `vectors` (row-major, `dim` floats per
    /// frame), in parallel.
    pub fn trajectory(&self, vectors: &[f32]) -> Result<Vec<(f32, f32)>, RenderError> {
        if !vectors.len().is_multiple_of(self.dim) {
            return Err(RenderError::BadFrames {
                len: vectors.len(),
                dim: self.dim,
            });
        }
        check_finite(vectors)?;
        let ids = self.searcher.bmus(vectors);
        Ok(ids
            .par_iter()
            .zip(vectors.par_chunks_exact(self.dim))
            .map(|(&id, x)| self.coords(self.refine(x, id)))
            .collect())
    }
}

/// Map coordinates (node units) of the nearest actual-or-virtual node of every frame of
/// `vectors` (frames × `map.dim`), on the lattice of subdivision `k`.
pub fn trajectory_points(
    map: &Map,
    k: usize,
    vectors: &[f32],
) -> Result<Vec<(f32, f32)>, RenderError> {
    VirtualGrid::new(map, k)?.trajectory(vectors)
}

/// Colour of the trajectory at `t` in 0..1 (first to last frame).
fn track_color(t: f32) -> [f32; 3] {
    let s = t.clamp(0.0, 1.0) * (TRACK.len() - 1) as f32;
    let i = (s as usize).min(TRACK.len() - 2);
    mix(TRACK[i], TRACK[i + 1], s - i as f32)
}

/// Draws a trajectory (map coordinates) over a map pixmap of `cell`-pixel cells.
fn draw_track(pix: &mut Pixmap, points: &[(f32, f32)], cell: u32) {
    let c = cell as f32;
    let to_px = |p: (f32, f32)| ((p.0 + 0.5) * c, (p.1 + 0.5) * c);
    // Consecutive frames on the same lattice node are one vertex (keeping its frame index
    // for the colour).
    let mut verts: Vec<((f32, f32), usize)> = Vec::new();
    for (f, &p) in points.iter().enumerate() {
        if verts.last().is_none_or(|v| v.0 != to_px(p)) {
            verts.push((to_px(p), f));
        }
    }
    let Some(&(first, _)) = verts.first() else {
        return;
    };
    let last = to_px(points[points.len() - 1]);
    let lw = (c * 0.065).max(1.5);
    let frames = (points.len().max(2) - 1) as f32;

    if verts.len() > 1 {
        // Pieces of up to 32 segments within a few cells and 1/64 of the take: small paths
        // rasterise fast even when a take jumps all over the map, and each piece has its
        // own colour.
        let segs = verts.len() - 1;
        let colour_span = (points.len() / 64).max(1);
        let mut pieces: Vec<(Path, f32)> = Vec::new();
        let mut start = 0;
        while start < segs {
            let (mut lo, mut hi) = (verts[start].0, verts[start].0);
            let mut end = start;
            while end < segs && end - start < 32 {
                let p = verts[end + 1].0;
                let (l, h) = (
                    (lo.0.min(p.0), lo.1.min(p.1)),
                    (hi.0.max(p.0), hi.1.max(p.1)),
                );
                let long = verts[end + 1].1 - verts[start].1 > colour_span;
                if end > start && (long || (h.0 - l.0) + (h.1 - l.1) > 4.0 * c) {
                    break;
                }
                (lo, hi, end) = (l, h, end + 1);
            }
            let mut pb = PathBuilder::new();
            pb.move_to(verts[start].0.0, verts[start].0.1);
            for v in &verts[start + 1..=end] {
                pb.line_to(v.0.0, v.0.1);
            }
            let mid = (verts[start].1 + verts[end].1) as f32 * 0.5 / frames;
            if let Some(path) = pb.finish() {
                pieces.push((path, mid));
            }
            start = end;
        }
        // A white halo under the whole line keeps it readable over borders and icons.
        let halo = round_stroke(lw * 2.2);
        for (path, _) in &pieces {
            pix.stroke_path(
                path,
                &paint([1.0; 3], 1.0),
                &halo,
                Transform::identity(),
                None,
            );
        }
        let stroke = round_stroke(lw);
        for (path, t) in &pieces {
            let p = paint(track_color(*t), 1.0);
            pix.stroke_path(path, &p, &stroke, Transform::identity(), None);
        }
    }
    // End: a square in the last colour; start: a ring in the first colour (drawn last, so
    // a take that ends where it began still shows its start).
    let r = lw * 2.4;
    if let Some(sq) = Rect::from_ltrb(last.0 - r, last.1 - r, last.0 + r, last.1 + r) {
        let path = PathBuilder::from_rect(sq);
        pix.fill_path(
            &path,
            &paint(track_color(1.0), 1.0),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
        pix.stroke_path(
            &path,
            &paint([1.0; 3], 1.0),
            &round_stroke(lw * 0.6),
            Transform::identity(),
            None,
        );
    }
    if let Some(path) = PathBuilder::from_circle(first.0, first.1, r) {
        pix.stroke_path(
            &path,
            &paint([1.0; 3], 1.0),
            &round_stroke(lw * 1.6),
            Transform::identity(),
            None,
        );
        pix.stroke_path(
            &path,
            &paint(track_color(0.0), 1.0),
            &round_stroke(lw * 0.9),
            Transform::identity(),
            None,
        );
    }
}

/// The trajectory picture as a pixmap: see [`trajectory_png`].
pub fn trajectory_pixmap(
    map: &Map,
    clustering: &Clustering,
    k: usize,
    vectors: &[f32],
    cell: u32,
) -> Result<Pixmap, RenderError> {
    let style = MapStyle {
        faded: true,
        ..MapStyle::default()
    };
    let mut pix = map_pixmap_styled(map, clustering, cell, style)?;
    let points = trajectory_points(map, k, vectors)?;
    draw_track(&mut pix, &points, cell);
    Ok(pix)
}

/// A take's trajectory over the map as PNG: the map as in [`map_png`] but paler, and the
/// polyline through the nearest actual-or-virtual node of every frame (subdivision `k`,
/// [`DEFAULT_SUBDIVISION`] usually), coloured from deep blue at the first frame to orange at
/// the last, the start marked by a ring and the end by a square. `vectors` is frames ×
/// [`DIM`]; no frames gives the map alone.
pub fn trajectory_png(
    map: &Map,
    clustering: &Clustering,
    k: usize,
    vectors: &[f32],
    cell: u32,
) -> Result<Vec<u8>, RenderError> {
    encode(&trajectory_pixmap(map, clustering, k, vectors, cell)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    // --- fixtures -----------------------------------------------------------------------

    /// A hand-made standing posture (body lengths, pelvis at the origin, facing +Z).
    fn standing_points() -> [Vec3; POINTS.len()] {
        use Point::*;
        let mut p = [Vec3::ZERO; POINTS.len()];
        let mut set = |pt: Point, v: [f32; 3]| p[pt.index()] = Vec3::from_array(v);
        set(Spine, [0.0, 0.08, -0.01]);
        set(Chest, [0.0, 0.18, -0.01]);
        set(Neck, [0.0, 0.33, -0.01]);
        set(Head, [0.0, 0.40, 0.0]);
        for (s, shoulder, elbow, wrist, hip, knee, ankle, toe) in [
            (
                1.0,
                LeftShoulder,
                LeftElbow,
                LeftWrist,
                LeftHip,
                LeftKnee,
                LeftAnkle,
                LeftToe,
            ),
            (
                -1.0,
                RightShoulder,
                RightElbow,
                RightWrist,
                RightHip,
                RightKnee,
                RightAnkle,
                RightToe,
            ),
        ] {
            set(shoulder, [0.11 * s, 0.31, -0.01]);
            set(elbow, [0.13 * s, 0.13, -0.01]);
            set(wrist, [0.14 * s, -0.04, 0.02]);
            set(hip, [0.06 * s, -0.03, 0.0]);
            set(knee, [0.065 * s, -0.31, 0.01]);
            set(ankle, [0.065 * s, -0.58, 0.0]);
            set(toe, [0.07 * s, -0.62, 0.09]);
        }
        p
    }

    /// A posture vector standing still (travel velocity zero).
    fn to_vector(p: &[Vec3; POINTS.len()]) -> Vec<f32> {
        let mut v: Vec<f32> = p[1..].iter().flat_map(|v| v.to_array()).collect();
        v.resize(DIM, 0.0);
        v
    }

    fn standing() -> Vec<f32> {
        to_vector(&standing_points())
    }

    /// Standing with the right arm stretched forward at shoulder height.
    fn right_arm_forward() -> Vec<f32> {
        let mut p = standing_points();
        p[Point::RightElbow.index()] = Vec3::new(-0.11, 0.31, 0.17);
        p[Point::RightWrist.index()] = Vec3::new(-0.11, 0.31, 0.34);
        to_vector(&p)
    }

    /// Standing with both arms straight up.
    fn arms_up() -> Vec<f32> {
        let mut p = standing_points();
        for (s, e, w) in [
            (1.0, Point::LeftElbow, Point::LeftWrist),
            (-1.0, Point::RightElbow, Point::RightWrist),
        ] {
            p[e.index()] = Vec3::new(0.12 * s, 0.49, 0.0);
            p[w.index()] = Vec3::new(0.13 * s, 0.66, 0.0);
        }
        to_vector(&p)
    }

    // --- picture analysis ---------------------------------------------------------------

    fn rgb(pix: &Pixmap, x: u32, y: u32) -> [i32; 3] {
        let c = pix.pixel(x, y).unwrap().demultiply();
        [c.red() as i32, c.green() as i32, c.blue() as i32]
    }

    fn bg() -> [i32; 3] {
        BACKGROUND.map(|c| (c * 255.0).round() as i32)
    }

    /// Strong ink: some channel far from the background (bones and head, not the faint
    /// ground line or shadow).
    fn is_ink(c: [i32; 3]) -> bool {
        let b = bg();
        (0..3).any(|i| (c[i] - b[i]).abs() > 100)
    }
    fn is_blue(c: [i32; 3]) -> bool {
        c[2] > c[0] + 60
    }
    fn is_orange(c: [i32; 3]) -> bool {
        c[0] > c[2] + 100
    }
    fn is_dark(c: [i32; 3]) -> bool {
        c.iter().all(|&v| v < 110)
    }

    /// Every pixel that satisfies `f`.
    fn find(pix: &Pixmap, f: impl Fn([i32; 3]) -> bool) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for y in 0..pix.height() {
            for x in 0..pix.width() {
                if f(rgb(pix, x, y)) {
                    out.push((x, y));
                }
            }
        }
        out
    }

    /// (min x, min y, max x, max y) of some pixels.
    fn bbox(px: &[(u32, u32)]) -> (u32, u32, u32, u32) {
        assert!(!px.is_empty(), "no pixels");
        px.iter().fold((u32::MAX, u32::MAX, 0, 0), |b, &(x, y)| {
            (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y))
        })
    }

    fn mean_x(px: &[(u32, u32)]) -> f32 {
        px.iter().map(|p| p.0 as f32).sum::<f32>() / px.len() as f32
    }

    fn decode(png: &[u8]) -> Pixmap {
        Pixmap::decode_png(png).expect("our PNG decodes")
    }

    // --- figures ------------------------------------------------------------------------

    #[test]
    fn front_view_of_a_standing_figure_has_head_on_top_and_feet_below() {
        let size = 128;
        let pix = decode(&posture_png(&standing(), View::Front, size).unwrap());
        assert_eq!((pix.width(), pix.height()), (size, size));
        let ink = find(&pix, is_ink);
        let (x0, y0, x1, y1) = bbox(&ink);
        let s = size as f32;
        // A standing figure fills most of the height, and is centred.
        assert!((y0 as f32) < 0.2 * s && (y1 as f32) > 0.8 * s, "{y0}..{y1}");
        assert!((y1 - y0) as f32 > 0.7 * s);
        assert!(((x0 + x1) as f32 / 2.0 - s / 2.0).abs() < 3.0, "{x0}..{x1}");
        // The head (a dark disc) is at the top, the feet (limb colours) at the bottom.
        let dark = find(&pix, is_dark);
        let limbs = find(&pix, |c| is_blue(c) || is_orange(c));
        assert!(bbox(&dark).1 < bbox(&limbs).1, "head above every limb");
        assert!((bbox(&dark).1 as f32) < 0.2 * s);
        assert!((bbox(&limbs).3 as f32) > 0.8 * s);
        assert!(
            (bbox(&dark).3 as f32) < 0.6 * s,
            "no trunk colour down at the feet"
        );
        // The head disc is wider than a bone: its top rows hold a solid run of dark pixels.
        let head_row = bbox(&dark).1 + (HEAD_RADIUS * s / FIGURE_SPAN) as u32;
        let run = dark.iter().filter(|p| p.1 == head_row).count() as f32;
        assert!(run > 1.5 * BONE_WIDTH * s, "head row {head_row}: {run} px");
        // Seen from the front, the performer's left (blue) is on the picture's right.
        let blue = find(&pix, is_blue);
        let orange = find(&pix, is_orange);
        assert!(mean_x(&blue) > s / 2.0 + 4.0 && mean_x(&orange) < s / 2.0 - 4.0);
        // Anti-aliased: some pixels lie between ink and background.
        let between = find(&pix, |c| {
            let d = (c[0] - bg()[0]).abs();
            d > 30 && d < 150 && (c[2] - bg()[2]).abs() < 150
        });
        assert!(!between.is_empty());
    }

    #[test]
    fn icons_are_readable_at_48_px() {
        for view in View::ALL {
            let pix = posture_pixmap(&standing(), view, 48).unwrap();
            // From the right side the left limbs hide behind the right ones.
            assert!(
                view == View::Side || !find(&pix, is_blue).is_empty(),
                "{view:?}"
            );
            assert!(!find(&pix, is_orange).is_empty(), "{view:?}");
            assert!(!find(&pix, is_dark).is_empty(), "{view:?}");
        }
        let pix = posture_pixmap(&standing(), View::Front, 48).unwrap();
        let (_, y0, _, y1) = bbox(&find(&pix, is_ink));
        assert!(y0 < 10 && y1 > 38, "{y0}..{y1}");
    }

    #[test]
    fn line_widths_scale_with_the_size() {
        let ink_share = |size| {
            let pix = posture_pixmap(&standing(), View::Front, size).unwrap();
            find(&pix, is_ink).len() as f32 / (size * size) as f32
        };
        let (small, large) = (ink_share(64), ink_share(256));
        assert!((small / large - 1.0).abs() < 0.35, "{small} vs {large}");
    }

    #[test]
    fn top_view_of_a_standing_figure_is_compact() {
        let size = 128;
        let front = posture_pixmap(&standing(), View::Front, size).unwrap();
        let top = posture_pixmap(&standing(), View::Top, size).unwrap();
        let (_, fy0, _, fy1) = bbox(&find(&front, is_ink));
        let (tx0, ty0, tx1, ty1) = bbox(&find(&top, is_ink));
        let extent = (tx1 - tx0).max(ty1 - ty0);
        assert!(
            extent * 2 < fy1 - fy0,
            "top {extent} px, front height {} px",
            fy1 - fy0
        );
        // Centred on the pelvis both ways.
        let s = size as f32 / 2.0;
        assert!(((tx0 + tx1) as f32 / 2.0 - s).abs() < 6.0);
        assert!(((ty0 + ty1) as f32 / 2.0 - s).abs() < 10.0);
        // From above, the toes point to the top of the picture and the left side is left.
        let blue = find(&top, is_blue);
        let orange = find(&top, is_orange);
        assert!(mean_x(&blue) < s && mean_x(&orange) > s);
        let toe_y = blue.iter().chain(&orange).map(|p| p.1).min().unwrap();
        assert!((toe_y as f32) < s - 4.0, "toes above the pelvis: {toe_y}");
    }

    #[test]
    fn side_view_shows_an_arm_stretched_forward() {
        let size = 128u32;
        let s = size as f32;
        let scale = s / FIGURE_SPAN;
        // Shoulder height in the picture, and everything 0.2 body lengths in front of the
        // pelvis (the front is on the picture's right).
        let shoulder_y = s / 2.0 - (0.31 - FIGURE_MIDDLE) * scale;
        let front_x = (s / 2.0 + 0.2 * scale) as u32;
        let count = |v: &[f32]| {
            let pix = posture_pixmap(v, View::Side, size).unwrap();
            find(&pix, is_ink)
                .iter()
                .filter(|p| p.0 > front_x && (p.1 as f32 - shoulder_y).abs() < 0.1 * scale)
                .count()
        };
        let (forward, down) = (count(&right_arm_forward()), count(&standing()));
        assert!(forward > 40, "{forward}");
        assert_eq!(down, 0);
        // The stretched arm is the right one: orange, and nearer than the body.
        let pix = posture_pixmap(&right_arm_forward(), View::Side, size).unwrap();
        let tip = (s / 2.0 + 0.3 * scale) as u32;
        assert!(is_orange(rgb(&pix, tip, shoulder_y as u32)));
        // The front view hardly changes: the arm points at the camera.
        let front = posture_pixmap(&right_arm_forward(), View::Front, size).unwrap();
        assert!(!find(&front, is_orange).is_empty());
    }

    #[test]
    fn nearer_limbs_cover_farther_ones() {
        // From the right side the right knee (orange) covers the left knee (blue).
        let size = 128u32;
        let s = size as f32;
        let scale = s / FIGURE_SPAN;
        let knee = standing_points()[Point::RightKnee.index()];
        let x = s / 2.0 + knee.z * scale;
        let y = s / 2.0 - (knee.y - FIGURE_MIDDLE) * scale;
        let pix = posture_pixmap(&standing(), View::Side, size).unwrap();
        assert!(
            is_orange(rgb(&pix, x as u32, y as u32)),
            "{:?}",
            rgb(&pix, x as u32, y as u32)
        );
    }

    #[test]
    fn arms_up_reach_above_the_head_and_stay_in_the_picture() {
        let size = 96;
        let pix = posture_pixmap(&arms_up(), View::Front, size).unwrap();
        let limbs = find(&pix, |c| is_blue(c) || is_orange(c));
        let dark = find(&pix, is_dark);
        assert!(bbox(&limbs).1 < bbox(&dark).1, "hands above the head");
        assert!(bbox(&limbs).1 > 0, "not clipped at the top");
    }

    #[test]
    fn rgba_matches_the_pixmap() {
        let rgba = posture_rgba(&standing(), View::Side, 40).unwrap();
        assert_eq!(rgba.len(), 40 * 40 * 4);
        assert!(rgba.chunks_exact(4).all(|p| p[3] == 255), "opaque");
    }

    #[test]
    fn bad_figure_requests_are_errors() {
        let v = standing();
        assert!(matches!(
            posture_png(&v, View::Front, 0),
            Err(RenderError::BadSize { .. })
        ));
        assert!(matches!(
            posture_png(&v, View::Front, 4097),
            Err(RenderError::BadSize { .. })
        ));
        assert!(posture_png(&v, View::Front, 4096).is_ok());
        assert_eq!(
            posture_png(&v[1..], View::Top, 64),
            Err(RenderError::BadVectorLength {
                len: DIM - 1,
                expected: DIM
            })
        );
        let mut nan = v.clone();
        nan[5] = f32::NAN;
        assert!(matches!(
            posture_png(&nan, View::Side, 64),
            Err(RenderError::NotFinite { index: 5, .. })
        ));
        // Far-off points are clipped, not a failure.
        assert!(posture_png(&[1e6; DIM], View::Side, 32).is_ok());
        assert!(posture_png(&[-3.0e30; DIM], View::Top, 32).is_ok());
        // A degenerate posture (all points at the pelvis) still draws.
        assert!(posture_png(&[0.0; DIM], View::Front, 32).is_ok());
    }

    #[test]
    fn views_parse_from_their_names() {
        for v in View::ALL {
            assert_eq!(v.name().parse::<View>().unwrap(), v);
        }
        assert_eq!("SIDE".parse::<View>().unwrap(), View::Side);
        assert!(matches!(
            "back".parse::<View>(),
            Err(RenderError::UnknownView(_))
        ));
    }

    #[test]
    fn pose_frame_faces_plus_z_so_the_front_view_sees_the_face() {
        // The convention the views rely on, checked on a synthetic standing take.
        use crate::synth::{Action, Clip, Rig, TakeSpec, take};
        let spec = TakeSpec::new(
            Rig::Cmu,
            vec![Clip {
                action: Action::Stand,
                frames: 4,
            }],
        );
        let motion = crate::bvh::parse(take(&spec).as_bytes()).unwrap();
        let vectors = pose::posture_vectors(&motion).unwrap();
        let p = pose::points_of(&vectors[..DIM]);
        for (ankle, toe) in [
            (Point::LeftAnkle, Point::LeftToe),
            (Point::RightAnkle, Point::RightToe),
        ] {
            assert!(
                p[toe.index()].z > p[ankle.index()].z + 0.03,
                "toes in front (+Z)"
            );
        }
        assert!(p[Point::LeftHip.index()].x > 0.0);
        assert!(p[Point::Head.index()].y > 0.3);
    }

    // --- maps ---------------------------------------------------------------------------

    /// A 6 × 4 map: standing postures on the left half (x < 3), arms up on the right, each
    /// varied a little across the grid; the clustering says so by hand.
    fn two_cluster_map() -> (Map, Clustering) {
        let (nx, ny) = (6, 4);
        let mut map = Map::zeros(nx, ny, DIM);
        let mut labels = Vec::new();
        for y in 0..ny {
            for x in 0..nx {
                let mut v = if x < 3 { standing() } else { arms_up() };
                v[1] += 0.005 * x as f32;
                v[2] += 0.003 * y as f32;
                let id = map.id(x, y);
                map.nodes[id * DIM..(id + 1) * DIM].copy_from_slice(&v);
                labels.push(u32::from(x >= 3));
            }
        }
        let mut borders = vec![false; nx * ny];
        borders[map.id(2, 3)] = true;
        let clustering = Clustering {
            labels,
            borders,
            icons: vec![map.id(1, 1) as u32, map.id(4, 2) as u32],
        };
        (map, clustering)
    }

    #[test]
    fn map_draws_the_border_between_two_clusters() {
        let (map, cl) = two_cluster_map();
        let cell = 40u32;
        let pix = decode(&map_png(&map, &cl, cell, None).unwrap());
        assert_eq!((pix.width(), pix.height()), (6 * cell, 4 * cell));
        let dark = |c: [i32; 3]| c.iter().all(|&v| v < 90);
        // Along the column between x = 2 and x = 3: dark all the way down.
        for y in (2..4 * cell - 2).step_by(3) {
            let c = rgb(&pix, 3 * cell, y);
            assert!(dark(c), "border at y = {y}: {c:?}");
        }
        // Between cells of one cluster only a faint grid line.
        for y in [cell / 4, 5 * cell / 2, 7 * cell / 2] {
            let c = rgb(&pix, 2 * cell, y);
            assert!(c.iter().all(|&v| v > 150), "no border at y = {y}: {c:?}");
        }
        // The two regions have different tints (cell centres away from icons and dots).
        let a = rgb(&pix, cell / 2, cell * 7 / 2);
        let b = rgb(&pix, cell * 11 / 2, cell / 2);
        assert!(
            (0..3).map(|i| (a[i] - b[i]).abs()).sum::<i32>() > 40,
            "{a:?} vs {b:?}"
        );
        assert!(
            a.iter().all(|&v| v > 170) && b.iter().all(|&v| v > 170),
            "light tints"
        );
        // Icons in their cells: both limb colours; no icon in another cell.
        let cell_pixels = |cx: u32, cy: u32, f: &dyn Fn([i32; 3]) -> bool| {
            (cy * cell..(cy + 1) * cell)
                .flat_map(|y| (cx * cell..(cx + 1) * cell).map(move |x| (x, y)))
                .filter(|&(x, y)| f(rgb(&pix, x, y)))
                .count()
        };
        for (x, y) in [(1, 1), (4, 2)] {
            assert!(cell_pixels(x, y, &is_blue) > 5 && cell_pixels(x, y, &is_orange) > 5);
        }
        assert_eq!(cell_pixels(0, 0, &is_blue), 0);
        // The border node's dot: darker than its cell's tint at the centre.
        let dot = rgb(&pix, cell * 5 / 2, cell * 7 / 2);
        let plain = rgb(&pix, cell / 2, cell * 7 / 2);
        assert!(dot.iter().sum::<i32>() + 60 < plain.iter().sum::<i32>());
    }

    #[test]
    fn counts_deepen_cells_and_marks_shade_them() {
        let (map, cl) = two_cluster_map();
        let cell = 24u32;
        let mut counts = vec![0u64; map.len()];
        counts[map.id(0, 0)] = 1000;
        counts[map.id(0, 2)] = 1;
        let pix = decode(&map_png(&map, &cl, cell, Some(&counts)).unwrap());
        let lum = |x: u32, y: u32| {
            rgb(&pix, x * cell + cell / 2, y * cell + cell / 2)
                .iter()
                .sum::<i32>()
        };
        assert!(lum(0, 0) + 30 < lum(0, 3), "many frames deeper than none");
        assert!(lum(0, 2) < lum(0, 3) && lum(0, 0) < lum(0, 2));
        let marks = [
            (map.id(5, 3) as u32, [255, 0, 0, 255]),
            (map.id(0, 3) as u32, [0, 0, 255, 128]),
        ];
        let pix = decode(&map_png_with_marks(&map, &cl, cell, None, &marks).unwrap());
        let c = rgb(&pix, 5 * cell + cell / 2, 3 * cell + cell / 2);
        assert_eq!(c, [255, 0, 0]);
        let c = rgb(&pix, cell / 2, 3 * cell + cell / 2);
        assert!(
            c[2] > c[0] + 60,
            "half-transparent blue over the tint: {c:?}"
        );
    }

    #[test]
    fn small_cells_get_dots_instead_of_icons() {
        let (map, cl) = two_cluster_map();
        let pix = map_pixmap(&map, &cl, 8, None, &[]).unwrap();
        assert_eq!((pix.width(), pix.height()), (48, 32));
        assert!(is_dark(rgb(&pix, 12, 12)), "dot at icon (1, 1)");
    }

    #[test]
    fn bad_map_requests_are_errors() {
        let (map, cl) = two_cluster_map();
        let empty = Map::zeros(0, 0, DIM);
        let none = Clustering {
            labels: vec![],
            borders: vec![],
            icons: vec![],
        };
        assert_eq!(map_png(&empty, &none, 32, None), Err(RenderError::EmptyMap));
        assert!(matches!(
            map_png(&map, &cl, 0, None),
            Err(RenderError::BadSize { .. })
        ));
        assert!(matches!(
            map_png(&map, &cl, 700, None),
            Err(RenderError::BadSize { .. })
        ));
        assert_eq!(
            map_png(&map, &cl, 16, Some(&[1, 2, 3])),
            Err(RenderError::BadCounts { len: 3, nodes: 24 })
        );
        assert_eq!(
            map_png_with_marks(&map, &cl, 16, None, &[(24, [0; 4])]),
            Err(RenderError::BadMark {
                node: 24,
                nodes: 24
            })
        );
        let mut short = cl.clone();
        short.labels.pop();
        assert!(matches!(
            map_png(&map, &short, 16, None),
            Err(RenderError::BadClustering(_))
        ));
        let mut far = cl.clone();
        far.icons.push(99);
        assert!(matches!(
            map_png(&map, &far, 16, None),
            Err(RenderError::BadClustering(_))
        ));
        let small = Map::zeros(3, 3, 5);
        let cl3 = Clustering {
            labels: vec![0; 9],
            borders: vec![false; 9],
            icons: vec![4],
        };
        assert!(matches!(
            map_png(&small, &cl3, 16, None),
            Err(RenderError::BadMap(_))
        ));
    }

    #[test]
    fn map_of_the_clustering_module_renders() {
        let (map, _) = two_cluster_map();
        let cl = crate::cluster::cluster(&map);
        let pix = decode(&map_png(&map, &cl, 20, None).unwrap());
        assert_eq!(pix.width(), 120);
    }

    // --- trajectories -------------------------------------------------------------------

    /// An `n × n` map whose model vectors are an affine function of the grid coordinates:
    /// m(x, y) = standing + 0.1·x·e₀ + 0.1·y·e₁, so bilinear interpolation is exact and the
    /// nearest lattice node of m(p) is the lattice point nearest to p.
    fn affine_map(n: usize) -> Map {
        let mut map = Map::zeros(n, n, DIM);
        let base = standing();
        for y in 0..n {
            for x in 0..n {
                let id = map.id(x, y);
                let v = &mut map.nodes[id * DIM..(id + 1) * DIM];
                v.copy_from_slice(&base);
                v[0] += 0.1 * x as f32;
                v[1] += 0.1 * y as f32;
            }
        }
        map
    }

    fn affine(p: (f32, f32)) -> Vec<f32> {
        let mut v = standing();
        v[0] += 0.1 * p.0;
        v[1] += 0.1 * p.1;
        v
    }

    #[test]
    fn virtual_nodes_interpolate_the_actual_ones() {
        let (map, _) = two_cluster_map();
        let g = VirtualGrid::new(&map, 4).unwrap();
        assert_eq!(g.size(), (21, 13));
        assert_eq!(g.k(), 4);
        for y in 0..map.ny {
            for x in 0..map.nx {
                assert_eq!(g.vector(4 * x, 4 * y), map.node(map.id(x, y)));
            }
        }
        // The middle of cell (2, 1)–(3, 2) is the mean of its four corners.
        let mid = g.vector(10, 6);
        for (d, &m) in mid.iter().enumerate() {
            let mean = [(2, 1), (3, 1), (2, 2), (3, 2)]
                .iter()
                .map(|&(x, y)| map.node(map.id(x, y))[d])
                .sum::<f32>()
                / 4.0;
            assert!((m - mean).abs() < 1e-6);
        }
        // A quarter along an edge.
        let q = g.vector(9, 4);
        let (a, b) = (map.node(map.id(2, 1)), map.node(map.id(3, 1)));
        assert!((0..DIM).all(|d| (q[d] - (0.75 * a[d] + 0.25 * b[d])).abs() < 1e-6));
        // Each node's own vector finds itself.
        assert_eq!(g.nearest(map.node(map.id(4, 3))), (4.0, 3.0));
        assert_eq!(g.nearest(g.vector(9, 4)), (2.25, 1.0));
        // k = 1 is the map itself; a one-row map has a one-row lattice.
        assert_eq!(VirtualGrid::new(&map, 1).unwrap().size(), (6, 4));
        let row = affine_map(1);
        assert_eq!(VirtualGrid::new(&row, 4).unwrap().size(), (1, 1));
        assert!(matches!(
            VirtualGrid::new(&map, 0),
            Err(RenderError::BadSubdivision { k: 0 })
        ));
        assert!(matches!(
            VirtualGrid::new(&map, 33),
            Err(RenderError::BadSubdivision { .. })
        ));
        assert!(matches!(
            VirtualGrid::new(&Map::zeros(0, 3, DIM), 4),
            Err(RenderError::EmptyMap)
        ));
    }

    #[test]
    fn a_take_cycling_between_two_nodes_revisits_two_places() {
        let map = affine_map(5);
        let (a, b) = (
            map.node(map.id(1, 1)).to_vec(),
            map.node(map.id(3, 2)).to_vec(),
        );
        let frames: Vec<f32> = (0..20)
            .flat_map(|i| if i % 2 == 0 { a.clone() } else { b.clone() })
            .collect();
        let pts = trajectory_points(&map, 4, &frames).unwrap();
        assert_eq!(pts.len(), 20);
        for (i, p) in pts.iter().enumerate() {
            assert_eq!(*p, if i % 2 == 0 { (1.0, 1.0) } else { (3.0, 2.0) });
        }
    }

    #[test]
    fn an_interpolated_take_runs_through_virtual_nodes() {
        let map = affine_map(5);
        let k = 4;
        let (a, b) = ((1.0f32, 1.0f32), (3.0f32, 2.0f32));
        let n = 41;
        let frames: Vec<f32> = (0..n)
            .flat_map(|i| {
                let t = i as f32 / (n - 1) as f32;
                affine((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)))
            })
            .collect();
        let pts = trajectory_points(&map, k, &frames).unwrap();
        assert_eq!(pts[0], a);
        assert_eq!(pts[n - 1], b);
        for w in pts.windows(2) {
            assert!(w[1].0 >= w[0].0 && w[1].1 >= w[0].1, "monotonic: {w:?}");
        }
        let mut distinct = pts.clone();
        distinct.dedup();
        assert!(distinct.len() >= 9, "{distinct:?}");
        assert!(
            distinct
                .iter()
                .any(|p| p.0.fract() != 0.0 || p.1.fract() != 0.0)
        );
        for p in &pts {
            // On the lattice, and within half a lattice step (per axis) of the line.
            assert_eq!((p.0 * k as f32).fract(), 0.0);
            let t = (p.0 - a.0) / (b.0 - a.0);
            let on_line = a.1 + t * (b.1 - a.1);
            assert!(
                (p.1 - on_line).abs() <= 0.5 / k as f32 + 0.5 / k as f32 * 0.5 + 1e-6,
                "{p:?}"
            );
        }
        // Without virtual nodes the same take jumps between actual nodes only.
        let coarse = trajectory_points(&map, 1, &frames).unwrap();
        assert!(
            coarse
                .iter()
                .all(|p| p.0.fract() == 0.0 && p.1.fract() == 0.0)
        );
    }

    #[test]
    fn trajectory_picture_runs_from_start_to_end() {
        let map = affine_map(5);
        let (map, cl) = (
            map,
            Clustering {
                labels: vec![0; 25],
                borders: vec![false; 25],
                icons: vec![12],
            },
        );
        let frames: Vec<f32> = (0..=40)
            .flat_map(|i| {
                let t = i as f32 / 40.0;
                affine((0.0 + 4.0 * t, 1.0 + 2.0 * t))
            })
            .collect();
        let cell = 40u32;
        let pix = decode(&trajectory_png(&map, &cl, 4, &frames, cell).unwrap());
        assert_eq!((pix.width(), pix.height()), (200, 200));
        let at = |p: (f32, f32)| {
            rgb(
                &pix,
                ((p.0 + 0.5) * cell as f32) as u32,
                ((p.1 + 0.5) * cell as f32) as u32,
            )
        };
        let start = at((0.0, 1.0));
        let end = at((4.0, 3.0));
        let middle = at((2.0, 2.0));
        assert!(
            start[2] > start[0] + 60 && start[1] < 80,
            "deep blue start: {start:?}"
        );
        assert!(end[0] > 200 && end[2] < 120, "orange end: {end:?}");
        assert!(
            middle[0] > 100 && middle[1] < 100,
            "purple-pink middle: {middle:?}"
        );
        // Off the path, the faded map.
        let off = at((4.0, 0.0));
        assert!(off.iter().all(|&v| v > 180), "{off:?}");
        // No frames: the map alone; bad frame data: an error.
        assert!(trajectory_png(&map, &cl, 4, &[], cell).is_ok());
        assert!(matches!(
            trajectory_png(&map, &cl, 4, &frames[1..], cell),
            Err(RenderError::BadFrames { .. })
        ));
    }

    #[test]
    fn trajectories_of_long_takes_are_fast() {
        // The paper's 21 × 21 map at k = 4 (6561 lattice nodes), a 2000-frame take.
        let n = 21;
        let mut map = Map::zeros(n, n, DIM);
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        let base = standing();
        for (i, v) in map.nodes.iter_mut().enumerate() {
            *v = base[i % DIM] + 0.2 * rnd();
        }
        // A take drifts smoothly: from one random posture to the next over 40 frames.
        let keys: Vec<Vec<f32>> = (0..51)
            .map(|_| (0..DIM).map(|d| base[d] + 0.2 * rnd()).collect())
            .collect();
        let frames: Vec<f32> = (0..2000)
            .flat_map(|f| {
                let (k, t) = (f / 40, (f % 40) as f32 / 40.0);
                (0..DIM)
                    .map(|d| keys[k][d] + t * (keys[k + 1][d] - keys[k][d]))
                    .collect::<Vec<f32>>()
            })
            .collect();
        let cl = crate::cluster::cluster(&map);
        let t = Instant::now();
        let pts = trajectory_points(&map, 4, &frames).unwrap();
        let search = t.elapsed();
        let png = trajectory_png(&map, &cl, 4, &frames, 32).unwrap();
        let total = t.elapsed();
        assert_eq!(pts.len(), 2000);
        assert!(!png.is_empty());
        eprintln!("2000 frames on 21×21, k = 4: search {search:?}, search + picture {total:?}");
        assert!(total.as_secs_f32() < 3.0, "{total:?}");
        // The exact search agrees with a plain scan.
        let sq =
            |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>();
        let g = VirtualGrid::new(&map, 4).unwrap();
        let (vx, vy) = g.size();
        for f in frames.chunks_exact(DIM).take(50) {
            let mut best = (f32::INFINITY, (0.0, 0.0));
            for j in 0..vy {
                for i in 0..vx {
                    let d = sq(f, g.vector(i, j));
                    if d < best.0 {
                        best = (d, (i as f32 / 4.0, j as f32 / 4.0));
                    }
                }
            }
            let got = g.nearest(f);
            let gi = ((got.0 * 4.0) as usize, (got.1 * 4.0) as usize);
            let dg = sq(f, g.vector(gi.0, gi.1));
            assert!(
                dg <= best.0 * (1.0 + 1e-5) + 1e-7,
                "{got:?} vs {:?}",
                best.1
            );
        }
    }

    // --- sample pictures (run by hand) ---------------------------------------------------

    /// Writes sample pictures to `target/render-samples/` for a person to look at:
    /// `cargo test -p motionmap-daemon --lib render::tests::write_samples -- --ignored`.
    /// Uses the Bandai-Namco takes in `../shared/data` when present, synthetic takes
    /// otherwise.
    #[test]
    #[ignore]
    fn write_samples() {
        use crate::synth::{Action, Clip, Rig, TakeSpec, take};
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let out = root.join("target/render-samples");
        std::fs::create_dir_all(&out).unwrap();
        let save = |name: &str, png: Vec<u8>| std::fs::write(out.join(name), png).unwrap();

        // Icons of synthetic actions, the last frame of each clip.
        let actions = [
            Action::Stand,
            Action::Walk,
            Action::Sit,
            Action::Reach,
            Action::Kick,
            Action::Lie,
            Action::Wave,
            Action::Unique,
        ];
        let clips: Vec<Clip> = actions
            .iter()
            .map(|&action| Clip {
                action,
                frames: 200,
            })
            .collect();
        let motion = crate::bvh::parse(take(&TakeSpec::new(Rig::Cmu, clips)).as_bytes()).unwrap();
        let vectors = pose::posture_vectors(&motion).unwrap();
        for (i, a) in actions.iter().enumerate() {
            let f = 200 * i + 150;
            let v = &vectors[f * DIM..(f + 1) * DIM];
            for view in View::ALL {
                for size in [48, 256] {
                    let name = format!("icon-{a:?}-{}-{size}.png", view.name()).to_lowercase();
                    save(&name, posture_png(v, view, size).unwrap());
                }
            }
        }
        // Contact sheets: a row per action, a column per view.
        for size in [48u32, 128] {
            let mut sheet = Pixmap::new(3 * size, actions.len() as u32 * size).unwrap();
            for (i, _) in actions.iter().enumerate() {
                let f = 200 * i + 150;
                for (c, view) in View::ALL.into_iter().enumerate() {
                    let icon =
                        posture_pixmap(&vectors[f * DIM..(f + 1) * DIM], view, size).unwrap();
                    let (x, y) = (c as i32 * size as i32, i as i32 * size as i32);
                    sheet.draw_pixmap(
                        x,
                        y,
                        icon.as_ref(),
                        &PixmapPaint::default(),
                        Transform::identity(),
                        None,
                    );
                }
            }
            save(&format!("sheet-{size}.png"), encode(&sheet).unwrap());
        }
        save(
            "hand-standing-front-256.png",
            posture_png(&standing(), View::Front, 256).unwrap(),
        );
        save(
            "hand-arm-forward-side-256.png",
            posture_png(&right_arm_forward(), View::Side, 256).unwrap(),
        );

        // A map: real takes when there are, else the synthetic one.
        let data = root.join("../shared/data/bandai-namco-1/data");
        let mut takes: Vec<(String, Vec<f32>)> = Vec::new();
        if let Ok(dir) = std::fs::read_dir(&data) {
            let mut paths: Vec<_> = dir
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
                .collect();
            paths.sort();
            for p in &paths {
                let m = crate::bvh::parse_file(p).unwrap();
                takes.push((
                    p.file_name().unwrap().to_string_lossy().into(),
                    pose::posture_vectors(&m).unwrap(),
                ));
            }
        }
        if takes.is_empty() {
            takes.push(("synthetic".into(), vectors.clone()));
        }
        let (_, v0) = &takes[0];
        let p = pose::points_of(&v0[..DIM]);
        eprintln!(
            "{}: head y {:.2}, ankles y {:.2}, toe z − ankle z {:.2}",
            takes[0].0,
            p[Point::Head.index()].y,
            p[Point::LeftAnkle.index()].y,
            p[Point::LeftToe.index()].z - p[Point::LeftAnkle.index()].z
        );
        let refs: Vec<(u32, &[f32])> = takes
            .iter()
            .enumerate()
            .map(|(i, t)| (i as u32, t.1.as_slice()))
            .collect();
        let eps = crate::samples::eps_for_target(DIM, &refs, 436);
        let set = crate::samples::select(DIM, eps, &refs);
        let cfg = crate::som::TrainConfig {
            nx: 21,
            ny: 21,
            epochs: 200,
            trainer: crate::som::Trainer::Batch,
            init: crate::som::Init::Pca,
            seed: 1,
        };
        let map = crate::som::train(set.vectors(), DIM, &cfg, &mut |_, _| true).unwrap();
        let cl = crate::cluster::cluster(&map);
        let searcher = BmuSearcher::new(&map);
        let mut counts = vec![0u64; map.len()];
        for (_, v) in &takes {
            for n in searcher.bmus(v) {
                counts[n as usize] += 1;
            }
        }
        eprintln!("{} samples, {} clusters", set.len(), cl.n_clusters());
        save("map-48.png", map_png(&map, &cl, 48, Some(&counts)).unwrap());
        save("map-plain-32.png", map_png(&map, &cl, 32, None).unwrap());
        let key = cl.icons[0];
        let marks: Vec<(u32, [u8; 4])> = (0..map.len() as u32)
            .filter(|&n| cl.labels[n as usize] == cl.labels[key as usize])
            .map(|n| (n, [255, 190, 0, 150]))
            .collect();
        save(
            "map-marks-48.png",
            map_png_with_marks(&map, &cl, 48, None, &marks).unwrap(),
        );
        let full = map_pixmap(&map, &cl, 48, None, &marks).unwrap();
        let crop = full
            .clone_rect(tiny_skia::IntRect::from_xywh(0, 0, 336, 432).unwrap())
            .unwrap();
        let mut zoom = Pixmap::new(672, 864).unwrap();
        let paint = PixmapPaint {
            quality: tiny_skia::FilterQuality::Nearest,
            ..PixmapPaint::default()
        };
        zoom.draw_pixmap(
            0,
            0,
            crop.as_ref(),
            &paint,
            Transform::from_scale(2.0, 2.0),
            None,
        );
        save("map-marks-zoom.png", encode(&zoom).unwrap());
        let wanted = [
            "walk_normal",
            "run_normal",
            "bow_active",
            "kick_normal",
            "byebye_normal",
        ];
        for (name, v) in takes
            .iter()
            .filter(|t| wanted.iter().any(|w| t.0.contains(w)))
            .chain(takes.iter().take(1))
        {
            let t = Instant::now();
            let png = trajectory_png(&map, &cl, 4, v, 48).unwrap();
            let jumps = |k| {
                let pts = trajectory_points(&map, k, v).unwrap();
                pts.windows(2)
                    .filter(|w| (w[0].0 - w[1].0).abs() + (w[0].1 - w[1].1).abs() > 2.0)
                    .count()
            };
            eprintln!(
                "  jumps over 2 nodes: k = 1: {}, k = 4: {}",
                jumps(1),
                jumps(4)
            );
            eprintln!(
                "trajectory of {name} ({} frames): {:?}",
                v.len() / DIM,
                t.elapsed()
            );
            save(&format!("trajectory-{name}.png").replace(".bvh", ""), png);
        }
        for (i, &icon) in cl.icons.iter().enumerate().take(6) {
            for view in View::ALL {
                save(
                    &format!("map-icon{i}-{}-256.png", view.name()),
                    posture_png(map.node(icon as usize), view, 256).unwrap(),
                );
            }
        }
    }
}
