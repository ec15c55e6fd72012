//! Takes of every supported format: which files are takes (`.bvh`, `.amc`, and `.fbx` with the
//! `fbx` feature), the key each take of a file is known by, parsing a file into its takes,
//! writing a [`Motion`] as BVH and cutting a segment out of a take.
//!
//! **AMC takes** are read against their skeleton: an `.asf` file (not a take itself,
//! [`asf::is_asf_path`]) in the same folder, chosen by [`asf::skeleton_for`]. The caller reads
//! it and passes it in a [`Pairing`] to [`parse_with`] and [`cut_with`]; [`parse`] and [`cut`]
//! on an `.amc` refuse with [`TakeError::NeedsSkeleton`]. An AMC file is one take, known by
//! its path, at the frame rate [`asf::frame_rate`] gives (the pairing's `amc_fps` first).
//!
//! **Keys.** A BVH file is one take, known by its path. An FBX file is one take per animation
//! stack: a file with one stack keeps its plain path, a file with several lists each as
//! `PATH#STACK`. A key names its file up to the first `.fbx#` (any case), so a path that
//! itself contains `.fbx#` is not a take ([`is_take_path`] refuses it).

use crate::asf::{self, AsfError};
use crate::bvh::{self, BvhError};
#[cfg(feature = "fbx")]
use crate::fbx::{self, FbxError};
use crate::motion::Motion;
use std::fmt::Write as _;

/// A take file's format, from its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Bvh,
    Fbx,
    /// Acclaim motion (`.amc`): read against a paired `.asf` skeleton.
    Amc,
}

/// The format of `path` by its extension (any case); `None` for other files, and for FBX
/// when the engine is built without the `fbx` feature.
pub fn format_of(path: &str) -> Option<Format> {
    let name = path.rsplit(['/', '\\']).next().unwrap_or(path);
    let (_, ext) = name.rsplit_once('.')?;
    if ext.eq_ignore_ascii_case("bvh") {
        Some(Format::Bvh)
    } else if ext.eq_ignore_ascii_case("fbx") && cfg!(feature = "fbx") {
        Some(Format::Fbx)
    } else if ext.eq_ignore_ascii_case("amc") {
        Some(Format::Amc)
    } else {
        None
    }
}

/// Byte offset of the `#` that ends the file part of a key, if the key names a stack.
fn stack_mark(key: &str) -> Option<usize> {
    let bytes = key.as_bytes();
    (4..bytes.len()).find(|&i| bytes[i] == b'#' && bytes[i - 4..i].eq_ignore_ascii_case(b".fbx"))
}

/// Whether a file path (relative, `/`-separated) is a take file: a take's extension, and no
/// `.fbx#` inside (which would make its takes' keys ambiguous).
pub fn is_take_path(path: &str) -> bool {
    format_of(path).is_some() && stack_mark(path).is_none()
}

/// The file and the stack a key names (`a/b.fbx#Take 2` → `("a/b.fbx", Some("Take 2"))`).
pub fn split_key(key: &str) -> (&str, Option<&str>) {
    match stack_mark(key) {
        Some(i) => (&key[..i], Some(&key[i + 1..])),
        None => (key, None),
    }
}

/// The file a key names.
pub fn file_of(key: &str) -> &str {
    split_key(key).0
}

/// The key of a file's take.
pub fn key(file: &str, stack: Option<&str>) -> String {
    match stack {
        Some(s) => format!("{file}#{s}"),
        None => file.to_string(),
    }
}

/// Why a take file could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TakeError {
    #[error(transparent)]
    Bvh(#[from] BvhError),
    #[cfg(feature = "fbx")]
    #[error(transparent)]
    Fbx(#[from] FbxError),
    #[error(transparent)]
    Asf(#[from] AsfError),
    #[error("{0}: not a take file (the extension is not one of .bvh, .fbx, .amc)")]
    Unsupported(String),
    #[error(
        "{0}: an AMC take is read against its skeleton: pair it with its folder's .asf (asf::skeleton_for) and read it with take::parse_with"
    )]
    NeedsSkeleton(String),
    #[error("{file}: no animation stack `{stack}` (the file has: {})", .stacks.join(", "))]
    NoStack {
        file: String,
        stack: String,
        stacks: Vec<String>,
    },
}

/// What reading an AMC take needs beyond its own bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pairing<'a> {
    /// The paired skeleton: the `.asf` file's path (for errors) and bytes.
    pub asf: Option<(&'a str, &'a [u8])>,
    /// Frames per second of AMC takes (the daemon's `[amc] fps`); `None`: the rate the name
    /// states, else 120 ([`asf::frame_rate`]).
    pub amc_fps: Option<f32>,
}

/// Parses the file `file` (its path, for the keys and the errors) into its takes: `(key,
/// motion)` in file order. An AMC file needs its skeleton: see [`parse_with`].
pub fn parse(file: &str, bytes: &[u8]) -> Result<Vec<(String, Motion)>, TakeError> {
    parse_with(file, bytes, &Pairing::default())
}

/// [`parse`], reading an AMC file against the pairing's skeleton (other formats ignore it).
pub fn parse_with(
    file: &str,
    bytes: &[u8],
    pairing: &Pairing,
) -> Result<Vec<(String, Motion)>, TakeError> {
    match format_of(file) {
        Some(Format::Amc) => {
            let (asf_file, asf_bytes) = pairing
                .asf
                .ok_or_else(|| TakeError::NeedsSkeleton(file.to_string()))?;
            let motion = asf::parse_take(file, bytes, asf_file, asf_bytes, pairing.amc_fps)?;
            Ok(vec![(file.to_string(), motion)])
        }
        Some(Format::Bvh) => Ok(vec![(
            file.to_string(),
            bvh::parse(bytes).map_err(|e| e.in_file(file))?,
        )]),
        #[cfg(feature = "fbx")]
        Some(Format::Fbx) => {
            let takes = fbx::parse(bytes).map_err(|e| e.in_file(file))?;
            let one = takes.len() == 1;
            Ok(takes
                .into_iter()
                .map(|t| {
                    let stack = (!one).then_some(t.stack.as_str());
                    (key(file, stack), t.motion)
                })
                .collect())
        }
        _ => Err(TakeError::Unsupported(file.to_string())),
    }
}

/// One take's posture vectors, with its frame count, frame time and facts track
/// ([`crate::facts::Track`]), or the error naming it.
pub type TakeVectors = Result<(usize, f32, Vec<f32>, crate::facts::Track), String>;

/// The one way a take file becomes posture vectors and facts (the daemon's indexing and the
/// evaluation harness both call this): each of its takes by key, its rig mapped with the
/// studio's `aliases` (an AMC file read against the pairing's skeleton); a file that cannot be
/// parsed at all is one failed take at its own path.
pub fn posture_vectors(
    file: &str,
    bytes: &[u8],
    pairing: &Pairing,
    aliases: &crate::rig::Aliases,
) -> Vec<(String, TakeVectors)> {
    match parse_with(file, bytes, pairing) {
        Err(e) => vec![(file.to_string(), Err(e.to_string()))],
        Ok(takes) => takes
            .into_iter()
            .map(|(key, m)| {
                let vectors = crate::pose::posture_vectors_and_points(&m, aliases)
                    .map(|(v, points)| {
                        let track = crate::facts::Track::new(&points, m.frame_time);
                        (m.frames, m.frame_time, v, track)
                    })
                    .map_err(|e| format!("{key}: {e}"));
                (key, vectors)
            })
            .collect(),
    }
}

/// The take `key` (a file's path, or `PATH#STACK`) read from its file's bytes (an AMC take
/// against the pairing's skeleton).
pub fn motion_of(key: &str, bytes: &[u8], pairing: &Pairing) -> Result<Motion, TakeError> {
    let (file, stack) = split_key(key);
    let takes = parse_with(file, bytes, pairing)?;
    let names: Vec<String> = takes
        .iter()
        .map(|(k, _)| split_key(k).1.unwrap_or("").to_string())
        .collect();
    let found = match stack {
        None if takes.len() == 1 => takes.into_iter().next(),
        _ => takes.into_iter().find(|(k, _)| k == key),
    };
    found
        .map(|(_, motion)| motion)
        .ok_or_else(|| TakeError::NoStack {
            file: file.to_string(),
            stack: stack.unwrap_or("").to_string(),
            stacks: names,
        })
}

/// Cuts frames `start..=end` of the take `key` out of its file's bytes as a standalone BVH:
/// a BVH take byte for byte ([`bvh::cut`]), an FBX take written by [`write_bvh`] (the same
/// skeleton, at the take's rate). An AMC take needs its skeleton: see [`cut_with`].
pub fn cut(key: &str, bytes: &[u8], start: usize, end: usize) -> Result<Vec<u8>, TakeError> {
    cut_with(key, bytes, &Pairing::default(), start, end)
}

/// [`cut`], reading an AMC take against the pairing's skeleton; it is written by
/// [`write_bvh`] (one joint per bone, rotation channels in each bone's own order).
pub fn cut_with(
    key: &str,
    bytes: &[u8],
    pairing: &Pairing,
    start: usize,
    end: usize,
) -> Result<Vec<u8>, TakeError> {
    let file = split_key(key).0;
    if format_of(file) == Some(Format::Bvh) {
        return Ok(bvh::cut(bytes, start, end).map_err(|e| e.in_file(file))?);
    }
    let motion = motion_of(key, bytes, pairing)?;
    if start > end || end >= motion.frames {
        return Err(BvhError {
            file: key.to_string(),
            line: 0,
            message: format!(
                "segment {start}..={end} is outside the take's frames 0..={}",
                motion.frames.saturating_sub(1)
            ),
        }
        .into());
    }
    Ok(write_bvh(&motion, start, end))
}

/// Writes frames `start..=end` of a motion as BVH text: its HIERARCHY (joints, offsets,
/// channels, `End Site`s), `Frames:` = `end - start + 1` and its frame time. Numbers are
/// written in the shortest form that reads back to the same `f32`.
///
/// # Panics
/// If `start > end` or `end >= motion.frames`.
pub fn write_bvh(motion: &Motion, start: usize, end: usize) -> Vec<u8> {
    assert!(
        start <= end && end < motion.frames,
        "frames {start}..={end}"
    );
    let skel = &motion.skeleton;
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); skel.joints.len()];
    for (i, j) in skel.joints.iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    let mut out = String::from("HIERARCHY\n");
    // (joint, depth, opening) — a closing entry writes the joint's End Site and brace.
    let mut stack: Vec<(usize, usize, bool)> = skel
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.parent.is_none())
        .take(1)
        .map(|(i, _)| (i, 0, true))
        .collect();
    while let Some((j, depth, opening)) = stack.pop() {
        let joint = &skel.joints[j];
        let pad = "\t".repeat(depth);
        if !opening {
            if let Some(e) = joint.end_site {
                let _ = writeln!(
                    out,
                    "{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET {} {} {}\n{pad}\t}}",
                    e.x, e.y, e.z
                );
            }
            let _ = writeln!(out, "{pad}}}");
            continue;
        }
        let word = if depth == 0 { "ROOT" } else { "JOINT" };
        let o = joint.offset;
        let _ = writeln!(
            out,
            "{pad}{word} {}\n{pad}{{\n{pad}\tOFFSET {} {} {}",
            joint.name, o.x, o.y, o.z
        );
        if !joint.channels.is_empty() {
            let names: Vec<String> = joint.channels.iter().map(|c| format!("{c:?}")).collect();
            let _ = writeln!(out, "{pad}\tCHANNELS {} {}", names.len(), names.join(" "));
        }
        stack.push((j, depth, false));
        for &c in children[j].iter().rev() {
            stack.push((c, depth + 1, true));
        }
    }
    let _ = write!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {}\n",
        end - start + 1,
        motion.frame_time
    );
    for f in start..=end {
        let mut first = true;
        for v in motion.frame(f) {
            if !first {
                out.push(' ');
            }
            first = false;
            let _ = write!(out, "{v}");
        }
        out.push('\n');
    }
    out.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_name_their_file_and_stack() {
        assert_eq!(split_key("a/b.fbx#Take 2"), ("a/b.fbx", Some("Take 2")));
        assert_eq!(
            split_key("a/b.FBX#x#y.fbx#z"),
            ("a/b.FBX", Some("x#y.fbx#z"))
        );
        assert_eq!(split_key("a/b.fbx"), ("a/b.fbx", None));
        assert_eq!(split_key("a#1/b.bvh"), ("a#1/b.bvh", None));
        assert_eq!(key("a.fbx", Some("S")), "a.fbx#S");
        assert_eq!(file_of(&key("x/a.fbx", Some("Armature|walk"))), "x/a.fbx");
        assert!(is_take_path("a/b.BVH"));
        assert!(is_take_path("a#b/c.bvh"));
        assert!(!is_take_path("a.fbx#b/c.bvh"), "a key would be ambiguous");
        assert!(!is_take_path("a/b.txt") && !is_take_path("bvh") && !is_take_path("a.bvh/"));
        assert_eq!(is_take_path("a/b.Fbx"), cfg!(feature = "fbx"));
    }

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Chest\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Yrotation Xrotation\n    End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n  JOINT Leg\n  {\n    OFFSET 3 -10 0.25\n  }\n}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n1 2 3 4 5 6 7 8 9\n-1 -2.5e1 3E-2 0 0 0 1.5 +2 .5\n0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8 1e-7\n";

    #[test]
    fn written_bvh_reads_back_to_the_same_motion() {
        let m = bvh::parse(SMALL.as_bytes()).unwrap();
        let all = bvh::parse(&write_bvh(&m, 0, 2)).unwrap();
        assert_eq!(all, m);
        let part = bvh::parse(&write_bvh(&m, 1, 2)).unwrap();
        assert_eq!(part.frames, 2);
        assert_eq!(part.skeleton, m.skeleton);
        assert_eq!(part.frame_time, m.frame_time);
        assert_eq!(part.data, m.data[9..]);
    }

    #[test]
    fn cut_refuses_what_is_out_of_range_and_unknown() {
        assert!(cut("a.bvh", SMALL.as_bytes(), 1, 3).is_err());
        let e = cut("a.txt", b"x", 0, 0).unwrap_err();
        assert!(e.to_string().contains("a.txt"), "{e}");
        assert!(matches!(
            parse("a.obj", b""),
            Err(TakeError::Unsupported(_))
        ));
    }
}
