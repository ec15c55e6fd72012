//! Posture vectors: forward kinematics, the canonical body points of any rig (alias table),
//! and the root-relative, facing- and height-normalised vector of every frame.
//!
//! A posture vector holds the 16 canonical points other than the pelvis (which is the
//! origin), each `(x, y, z)` in a frame where +Y is up, the hips' left-right axis is +X and
//! one unit is the performer's body length, so takes of different rigs, sizes and headings
//! land on the same nodes.

use crate::motion::{Channel, Motion, Skeleton};
use crate::point::{POINTS, Point};
use crate::rig::{self, Aliases, Mapping, RigError};
use glam::{Mat3, Quat, Vec3};
use rayon::prelude::*;

/// Floats of a posture vector's point coordinates: every point but the pelvis, three each.
pub const POSTURE_DIM: usize = (POINTS.len() - 1) * 3;

/// Floats per posture vector: the point coordinates, then the pelvis' travel velocity
/// (3 floats, [`travel_of`]) times [`TRAVEL_WEIGHT`].
pub const DIM: usize = POSTURE_DIM + 3;

/// Seconds the travel velocity is scaled by (so it counts as the distance, in body lengths,
/// travelled in that time): the paper's vectors cannot tell walking from running on the
/// spot, or forward from sideways; 0.5 s was best on the labelled takes
/// (`cargo bench --bench eval -- --sweep velocity`).
pub const TRAVEL_WEIGHT: f32 = 0.5;

/// Errors turning a take into posture vectors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error(transparent)]
    Unmapped(#[from] RigError),
    #[error("degenerate rig: body length {length} (head to ankle) is not positive")]
    Degenerate { length: f32 },
    #[error("value {value} in frame {frame} is not a finite number")]
    NotFinite { frame: usize, value: f32 },
    #[error(
        "frame {frame}: a body point lies {reach} body lengths from the pelvis (at most {MAX_REACH}): the take's values are out of range"
    )]
    OutOfReach { frame: usize, reach: f32 },
    #[error(
        "frames {first}-{last}: the pelvis moves {speed} body lengths per second (at most {MAX_SPEED}): the take's root positions are out of range"
    )]
    TooFast {
        first: usize,
        last: usize,
        speed: f32,
    },
    #[error(
        "{frames} frames: a take may have at most {MAX_FRAMES} (its posture vectors would not fit in memory)"
    )]
    TooLong { frames: usize },
}

/// Most frames one take may have: 4 M frames are 9 hours at 120 fps and 0.9 GB of posture
/// vectors. A crafted take of one channel and millions of one-digit frame lines would
/// otherwise turn each 2 bytes of input into 228 bytes of vectors.
pub const MAX_FRAMES: usize = 4_000_000;

/// Fastest the pelvis may travel, in body lengths per second (a sprinter manages about 6):
/// the travel part of a posture vector stays within [`MAX_REACH`].
pub const MAX_SPEED: f32 = MAX_REACH / TRAVEL_WEIGHT;

/// Farthest a body point may lie from the pelvis, in body lengths. Real postures stay within
/// about one; huge (but finite) channel values could otherwise overflow forward kinematics
/// into infinities and NaNs, or give vectors whose squared distances overflow, and poison the
/// samples and the map.
pub const MAX_REACH: f32 = 1000.0;

/// Which world axis points up in a rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Up(pub Vec3);

/// How a rig's joints map onto the canonical points, plus its up axis and body length.
#[derive(Debug, Clone, PartialEq)]
pub struct RigMap {
    /// Where every canonical point comes from ([`rig::map_points`]).
    pub mapping: Mapping,
    /// Rotation taking the rig's up axis to +Y.
    pub up_to_y: Quat,
    pub up: Vec3,
    /// Head-to-ankle length along the skeleton, the unit of the posture vectors.
    pub body_length: f32,
}

/// `r` times the rotation by `degrees` about channel `ch`'s axis: only the other two columns
/// change, so this is 12 multiplications where a matrix product is 27.
fn rotate_about(r: &mut Mat3, ch: Channel, degrees: f32) {
    let (s, c) = degrees.to_radians().sin_cos();
    let a = ch.axis();
    let (i, j) = ((a + 1) % 3, (a + 2) % 3);
    let (ci, cj) = (r.col(i), r.col(j));
    *r.col_mut(i) = ci * c + cj * s;
    *r.col_mut(j) = cj * c - ci * s;
}

/// World positions of every joint for one frame's channel values (`None`: the rest pose,
/// offsets only). Position channels replace the offset on their axis.
pub fn world_positions(skel: &Skeleton, frame: Option<&[f32]>, out: &mut Vec<Vec3>) {
    let mut rots = Vec::with_capacity(skel.joints.len());
    world_transforms(skel, frame, out, &mut rots);
}

/// World positions and rotations of every joint for one frame (as [`world_positions`]).
pub fn world_transforms(
    skel: &Skeleton,
    frame: Option<&[f32]>,
    out: &mut Vec<Vec3>,
    rots: &mut Vec<Mat3>,
) {
    out.clear();
    rots.clear();
    for joint in &skel.joints {
        let mut t = joint.offset;
        // The world rotation is the parent's times each channel's rotation in channel order,
        // applied to the parent's directly.
        let mut r = joint.parent.map_or(Mat3::IDENTITY, |p| rots[p]);
        if let Some(values) = frame {
            for (k, &ch) in joint.channels.iter().enumerate() {
                let v = values[joint.first_channel + k];
                if ch.is_rotation() {
                    rotate_about(&mut r, ch, v);
                } else {
                    t[ch.axis()] = v;
                }
            }
        }
        match joint.parent {
            Some(p) => out.push(out[p] + rots[p] * t),
            None => out.push(t),
        }
        rots.push(r);
    }
}

/// Sum of bone lengths along the tree path between joints `a` and `b`.
fn path_length(skel: &Skeleton, pos: &[Vec3], a: usize, b: usize) -> f32 {
    let ancestors = |mut j: usize| {
        let mut v = vec![j];
        while let Some(p) = skel.joints[j].parent {
            v.push(p);
            j = p;
        }
        v
    };
    let (pa, pb) = (ancestors(a), ancestors(b));
    let common = pa.iter().find(|j| pb.contains(j)).copied().unwrap_or(0);
    let climb = |path: &[usize]| {
        path.windows(2)
            .take_while(|w| w[0] != common)
            .map(|w| pos[w[0]].distance(pos[w[1]]))
            .sum::<f32>()
    };
    climb(&pa) + climb(&pb)
}

/// The dominant of ±Y, ±Z in `v`, if `v` points clearly along one of them.
fn up_of(v: Vec3, strict: bool) -> Option<Vec3> {
    let len = v.length();
    if len.is_nan() || len <= 0.0 {
        return None;
    }
    let (axis, comp) = if v.y.abs() >= v.z.abs() {
        (Vec3::Y, v.y)
    } else {
        (Vec3::Z, v.z)
    };
    if strict && comp.abs() < 0.7 * len {
        return None;
    }
    Some(axis * comp.signum())
}

/// Maps a take's rig with the built-in names only ([`map_rig_with`]).
pub fn map_rig(motion: &Motion) -> Result<RigMap, PoseError> {
    map_rig_with(motion, &Aliases::none())
}

/// Maps a take's rig: canonical points ([`rig::map_points`], with a studio's `aliases`),
/// up axis (from the rest pose, or from the frames when the rest pose is not upright, as in
/// rigs whose bones run along X) and body length.
pub fn map_rig_with(motion: &Motion, aliases: &Aliases) -> Result<RigMap, PoseError> {
    let skel = &motion.skeleton;
    let mapping = rig::map_points(skel, aliases)?;
    let j = |p: Point| mapping.joint(p);
    let mut pos = Vec::new();
    world_positions(skel, None, &mut pos);
    let stand = |pos: &[Vec3]| {
        pos[j(Point::Head)] - (pos[j(Point::LeftAnkle)] + pos[j(Point::RightAnkle)]) * 0.5
    };
    let mut up = up_of(stand(&pos), true);
    if up.is_none() && motion.frames > 0 {
        let step = (motion.frames / 64).max(1);
        let mut sum = Vec3::ZERO;
        for f in (0..motion.frames).step_by(step) {
            world_positions(skel, Some(motion.frame(f)), &mut pos);
            sum += stand(&pos).normalize_or_zero();
        }
        up = up_of(sum, false);
    }
    let up = up.unwrap_or(Vec3::Y);
    if motion.frames > 0 {
        world_positions(skel, Some(motion.frame(0)), &mut pos);
    } else {
        world_positions(skel, None, &mut pos);
    }
    let body_length = path_length(skel, &pos, j(Point::Head), j(Point::LeftAnkle));
    if !body_length.is_finite() || body_length <= 1e-6 {
        return Err(PoseError::Degenerate {
            length: body_length,
        });
    }
    Ok(RigMap {
        mapping,
        up_to_y: Quat::from_rotation_arc(up, Vec3::Y),
        up,
        body_length,
    })
}

/// Posture vectors of a whole take: `frames × DIM` floats, row-major. Each row is the
/// frame's [`POSTURE_DIM`] point coordinates ([`posture_of`]) followed by the pelvis' travel
/// velocity times [`TRAVEL_WEIGHT`] ([`travel_of`]), from one forward-kinematics pass.
pub fn posture_vectors(motion: &Motion) -> Result<Vec<f32>, PoseError> {
    posture_vectors_with(motion, &Aliases::none())
}

/// [`posture_vectors`] with a studio's joint-name `aliases`.
pub fn posture_vectors_with(motion: &Motion, aliases: &Aliases) -> Result<Vec<f32>, PoseError> {
    posture_vectors_and_points(motion, aliases).map(|(v, _)| v)
}

/// [`posture_vectors_with`] and every frame's [`world_points`], from one rig mapping and one
/// forward-kinematics pass (indexing needs both: the vectors and the facts track).
pub fn posture_vectors_and_points(
    motion: &Motion,
    aliases: &Aliases,
) -> Result<(Vec<f32>, Vec<[Vec3; POINTS.len()]>), PoseError> {
    if motion.frames > MAX_FRAMES {
        return Err(PoseError::TooLong {
            frames: motion.frames,
        });
    }
    let rig = map_rig_with(motion, aliases)?;
    if let Some(i) = motion.data.iter().position(|v| !v.is_finite()) {
        return Err(PoseError::NotFinite {
            frame: i / motion.skeleton.channels.max(1),
            value: motion.data[i],
        });
    }
    let n = motion.frames;
    let mut out = vec![0.0f32; n * DIM];
    // The pelvis (up axis to +Y) and the heading of every frame, for the travel velocities.
    let mut root = vec![Vec3::ZERO; n];
    let mut heading = vec![Quat::IDENTITY; n];
    let mut world = vec![[Vec3::ZERO; POINTS.len()]; n];
    let scale = 1.0 / rig.body_length;
    const CHUNK: usize = 64;
    out.par_chunks_mut(DIM * CHUNK)
        .zip(root.par_chunks_mut(CHUNK))
        .zip(heading.par_chunks_mut(CHUNK))
        .zip(world.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(chunk, (((rows, roots), heads), world))| {
            let (mut pos, mut rot) = (Vec::new(), Vec::new());
            for (k, row) in rows.chunks_exact_mut(DIM).enumerate() {
                let f = chunk * CHUNK + k;
                world_transforms(&motion.skeleton, Some(motion.frame(f)), &mut pos, &mut rot);
                let points = rig.mapping.positions(&pos, &rot);
                // As `world_points` draws them.
                for (out, p) in world[k].iter_mut().zip(points) {
                    *out = rig.up_to_y * p * scale;
                }
                heads[k] = posture_of(&rig, &points, &mut row[..POSTURE_DIM]);
                roots[k] = rig.up_to_y * points[0];
            }
        });
    // Points first: a frame whose posture overflowed is named as such, not as the travel
    // velocity of its neighbours.
    if let Some((f, x)) = out
        .chunks_exact(DIM)
        .enumerate()
        .flat_map(|(f, row)| row[..POSTURE_DIM].iter().map(move |&x| (f, x)))
        .find(|&(_, x)| x.is_nan() || x.abs() > MAX_REACH)
    {
        // NaN comes from infinities meeting: an overflow too.
        let reach = if x.is_nan() { f32::INFINITY } else { x.abs() };
        return Err(PoseError::OutOfReach { frame: f, reach });
    }
    for (f, row) in out.chunks_exact_mut(DIM).enumerate() {
        let v = travel_of(&root, &heading, f, motion.frame_time, rig.body_length);
        let speed = v.length();
        if speed.is_nan() || speed > MAX_SPEED {
            let h = travel_half_frames(motion.frame_time);
            return Err(PoseError::TooFast {
                first: f.saturating_sub(h),
                last: f.saturating_add(h).min(n - 1),
                speed: if speed.is_nan() { f32::INFINITY } else { speed },
            });
        }
        row[POSTURE_DIM..].copy_from_slice(&(v * TRAVEL_WEIGHT).to_array());
    }
    Ok((out, world))
}

/// Most frames one [`world_points`] call returns (a player's request is cut to this).
pub const MAX_POINT_FRAMES: usize = 100_000;

/// The canonical points of frames `frames` of a take in world space, as a player draws
/// them: rotated so the rig's up axis is +Y, in body lengths, the root's travel included (no
/// facing or root normalisation). One `[Vec3; 19]` per frame, in [`POINTS`] order; the rig is
/// mapped with the studio's `aliases` exactly as for the posture vectors.
pub fn world_points(
    motion: &Motion,
    aliases: &Aliases,
    frames: std::ops::Range<usize>,
) -> Result<Vec<[Vec3; POINTS.len()]>, PoseError> {
    let rig = map_rig_with(motion, aliases)?;
    let frames = frames.start.min(motion.frames)..frames.end.min(motion.frames);
    let scale = 1.0 / rig.body_length;
    let mut out = vec![[Vec3::ZERO; POINTS.len()]; frames.len()];
    out.par_chunks_mut(64)
        .enumerate()
        .for_each(|(chunk, rows)| {
            let (mut pos, mut rot) = (Vec::new(), Vec::new());
            for (k, row) in rows.iter_mut().enumerate() {
                let f = frames.start + chunk * 64 + k;
                world_transforms(&motion.skeleton, Some(motion.frame(f)), &mut pos, &mut rot);
                let points = rig.mapping.positions(&pos, &rot);
                for (out, p) in row.iter_mut().zip(points) {
                    *out = rig.up_to_y * p * scale;
                }
            }
        });
    Ok(out)
}

/// Half the time window of [`travel_of`]'s differences, in seconds: a whole number of
/// frames at 30, 60 and 120 fps, so that takes of those rates see the same window.
pub const TRAVEL_HALF_WINDOW: f32 = 1.0 / 15.0;

/// Frames on each side of [`travel_of`]'s window at frame time `dt` (at least one; a frame
/// time so small that the count does not fit saturates, and the window is the whole take).
fn travel_half_frames(dt: f32) -> usize {
    ((TRAVEL_HALF_WINDOW / dt).round() as usize).max(1)
}

/// The pelvis' velocity at frame `f` in that frame's own posture frame (+Y up, the hips'
/// left-right axis +X, as in [`posture_of`]), in body lengths per second: the difference of
/// `root` over ±[`TRAVEL_HALF_WINDOW`] (at least one frame each way, clamped at the ends),
/// so that the estimate does not depend on the frame rate; zero for a take of one frame or
/// a frame time that is not a positive finite number. This is what the point coordinates
/// leave out: how fast and which way the body travels relative to where it faces (walking
/// forward, backward or sideways; walking or running).
pub fn travel_of(root: &[Vec3], heading: &[Quat], f: usize, dt: f32, body_length: f32) -> Vec3 {
    let n = root.len();
    if n < 2 || !dt.is_finite() || dt <= 0.0 {
        return Vec3::ZERO;
    }
    let h = travel_half_frames(dt);
    let (a, b) = (f.saturating_sub(h), f.saturating_add(h).min(n - 1));
    let world = (root[b] - root[a]) / ((b - a) as f32 * dt * body_length);
    heading[f] * world
}

/// Writes the point coordinates of one frame's world canonical points (`points`, in
/// [`POINTS`] order, [`Mapping::positions`]) into `row` ([`POSTURE_DIM`] floats) and returns
/// the rotation about +Y that turns the body to face the canonical way (its heading).
pub fn posture_of(rig: &RigMap, points: &[Vec3; POINTS.len()], row: &mut [f32]) -> Quat {
    let p = |pt: Point| rig.up_to_y * (points[pt.index()] - points[0]);
    let mut lr = p(Point::LeftHip) - p(Point::RightHip);
    if lr.x.hypot(lr.z) < 1e-3 * rig.body_length {
        // Hips straight above each other (lying on the side): the shoulders tell the heading.
        lr = p(Point::LeftShoulder) - p(Point::RightShoulder);
    }
    let theta = lr.z.atan2(lr.x);
    let facing = Quat::from_rotation_y(theta);
    let scale = 1.0 / rig.body_length;
    for (k, &pt) in POINTS[1..].iter().enumerate() {
        let v = facing * p(pt) * scale;
        row[3 * k..3 * k + 3].copy_from_slice(&v.to_array());
    }
    facing
}

/// The canonical points of a posture vector as positions (pelvis at the origin), for drawing.
pub fn points_of(vector: &[f32]) -> [Vec3; POINTS.len()] {
    let mut pts = [Vec3::ZERO; POINTS.len()];
    for (k, pt) in pts[1..].iter_mut().enumerate() {
        *pt = Vec3::new(vector[3 * k], vector[3 * k + 1], vector[3 * k + 2]);
    }
    pts
}

/// Velocity-aware vectors of a take: each frame's point coordinates (a row of [`POSTURE_DIM`] floats of
/// `postures`) followed by `weight` times its velocity, `2 × POSTURE_DIM` floats per frame.
///
/// The velocity is the central difference (x[f+1] − x[f−1]) / (2·frame_time), one-sided at
/// the first and last frame, in body lengths per second; `weight` is in seconds, so the
/// second half is how far each point moves in `weight` seconds and both halves share one
/// unit. A take of one frame, or a `frame_time` that is not a positive finite number, gets
/// zero velocities. The posture half is copied unchanged.
///
/// # Panics
/// If `postures.len()` is not a multiple of [`POSTURE_DIM`].
pub fn velocity_vectors(postures: &[f32], frame_time: f32, weight: f32) -> Vec<f32> {
    assert!(
        postures.len().is_multiple_of(POSTURE_DIM),
        "{} floats are not whole posture vectors",
        postures.len()
    );
    let frames = postures.len() / POSTURE_DIM;
    let row = |f: usize| &postures[f * POSTURE_DIM..(f + 1) * POSTURE_DIM];
    let usable = frames > 1 && frame_time.is_finite() && frame_time > 0.0;
    let mut out = vec![0.0f32; frames * 2 * POSTURE_DIM];
    for (f, dst) in out.chunks_exact_mut(2 * POSTURE_DIM).enumerate() {
        let (pos, vel) = dst.split_at_mut(POSTURE_DIM);
        pos.copy_from_slice(row(f));
        if !usable {
            continue;
        }
        let (a, b) = (f.saturating_sub(1), (f + 1).min(frames - 1));
        let scale = weight / ((b - a) as f32 * frame_time);
        for ((v, &hi), &lo) in vel.iter_mut().zip(row(b)).zip(row(a)) {
            *v = (hi - lo) * scale;
        }
    }
    out
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod overflow_tests {
    use super::*;
    use crate::bvh;
    use crate::synth::{self, Action, Clip, Rig, TakeSpec};

    /// A two-frame take of `rig` whose second frame has every value replaced by `value`.
    fn take_with_second_frame(rig: Rig, value: &str) -> crate::motion::Motion {
        let spec = TakeSpec::new(
            rig,
            vec![Clip {
                action: Action::Walk,
                frames: 2,
            }],
        );
        let text = synth::take(&spec);
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let last = lines.last_mut().unwrap();
        *last = last
            .split_whitespace()
            .map(|_| value)
            .collect::<Vec<_>>()
            .join(" ");
        bvh::parse((lines.join("\n") + "\n").as_bytes()).unwrap()
    }

    #[test]
    fn one_pass_gives_the_vectors_and_the_points_a_player_draws() {
        for rig in [Rig::Bandai, Rig::Cmu, Rig::Mixamo, Rig::ZUp] {
            let spec = TakeSpec::new(
                rig,
                vec![Clip {
                    action: Action::Walk,
                    frames: 150,
                }],
            );
            let m = bvh::parse(synth::take(&spec).as_bytes()).unwrap();
            let (vectors, points) = posture_vectors_and_points(&m, &Aliases::none()).unwrap();
            assert_eq!(vectors, posture_vectors(&m).unwrap());
            assert_eq!(
                points,
                world_points(&m, &Aliases::none(), 0..m.frames).unwrap()
            );
        }
    }

    #[test]
    fn huge_finite_values_are_refused_not_passed_on() {
        // Found while writing the fuzz target's check on posture vectors: 3e38 in every
        // channel of a frame overflowed forward kinematics into infinities and NaNs, which
        // went on into the samples and the map.
        for rig in Rig::all() {
            assert!(posture_vectors(&take_with_second_frame(rig, "0")).is_ok());
            for value in ["3e38", "-3.4e38", "1e30", "1e20", "1e9"] {
                let m = take_with_second_frame(rig, value);
                match posture_vectors(&m) {
                    Ok(v) => assert!(
                        v.iter().all(|x| x.abs() <= MAX_REACH),
                        "{rig:?} with {value}: a posture out of reach"
                    ),
                    Err(e) => {
                        assert!(
                            matches!(
                                e,
                                PoseError::OutOfReach { frame: 1, .. }
                                    | PoseError::TooFast { first: 0, .. }
                            ),
                            "{rig:?} with {value}: {e}"
                        );
                        assert!(
                            e.to_string().starts_with("frame 1: ")
                                || e.to_string().starts_with("frames 0-"),
                            "{e}"
                        );
                        assert!(!e.to_string().contains("NaN"), "{e}");
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod velocity_tests {
    use super::*;
    use crate::bvh;
    use crate::synth::{self, Action, Clip, Rig, TakeSpec};

    /// Mean travel velocity of a synthetic clip of `action` on `rig`.
    fn mean_travel(rig: Rig, action: Action) -> Vec3 {
        let spec = TakeSpec::new(
            rig,
            vec![Clip {
                action,
                frames: 240,
            }],
        );
        let m = bvh::parse(synth::take(&spec).as_bytes()).unwrap();
        let v = posture_vectors(&m).unwrap();
        assert_eq!(v.len(), m.frames * DIM);
        v.chunks_exact(DIM)
            .map(|r| Vec3::new(r[POSTURE_DIM], r[POSTURE_DIM + 1], r[POSTURE_DIM + 2]))
            .sum::<Vec3>()
            / (m.frames as f32 * TRAVEL_WEIGHT)
    }

    #[test]
    fn travel_velocities_point_forward_the_same_way_on_every_rig() {
        let mut forward = None;
        for rig in Rig::all() {
            let walk = mean_travel(rig, Action::Walk);
            let run = mean_travel(rig, Action::Run);
            let speed = walk.length();
            // 1.3 m/s over a body length of about 1.5 m.
            assert!((0.4..1.5).contains(&speed), "{rig:?}: walk {walk:?}");
            assert!(
                walk.x.abs() < 0.2 * speed && walk.y.abs() < 0.2 * speed,
                "{rig:?}: {walk:?}"
            );
            let sign = walk.z.signum();
            assert_eq!(
                *forward.get_or_insert(sign),
                sign,
                "{rig:?}: forward flipped"
            );
            assert_eq!(run.z.signum(), sign, "{rig:?}: run {run:?}");
            // 3.3 m/s against 1.3 m/s.
            let ratio = run.length() / speed;
            assert!(
                (1.8..3.2).contains(&ratio),
                "{rig:?}: run/walk speed {ratio}"
            );
        }
    }

    #[test]
    fn a_take_too_long_for_memory_is_refused_before_any_work() {
        let spec = TakeSpec::new(
            Rig::Cmu,
            vec![Clip {
                action: Action::Walk,
                frames: 3,
            }],
        );
        let mut m = bvh::parse(synth::take(&spec).as_bytes()).unwrap();
        assert!(posture_vectors(&m).is_ok());
        // Only the count is looked at before refusing: no need to build the frames.
        m.frames = MAX_FRAMES + 1;
        let e = posture_vectors(&m).unwrap_err();
        assert_eq!(
            e,
            PoseError::TooLong {
                frames: MAX_FRAMES + 1
            }
        );
        assert!(e.to_string().contains("at most 4000000"), "{e}");
    }

    #[test]
    fn travel_windows_of_extreme_frame_times_stay_inside_the_take() {
        let root: Vec<Vec3> = (0..5).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
        let heading = vec![Quat::IDENTITY; 5];
        for dt in [1e-30, 1e-3, 1.0 / 30.0, 1e30, f32::MIN_POSITIVE] {
            for f in 0..5 {
                let v = travel_of(&root, &heading, f, dt, 1.0);
                assert!(v.is_finite(), "dt {dt}, frame {f}: {v:?}");
                // One unit per frame: the window's difference is 1/dt whatever its width.
                let want = 1.0 / dt;
                assert!(
                    !want.is_finite() || (v.x - want).abs() <= 1e-3 * want,
                    "dt {dt}, frame {f}: {v:?}"
                );
            }
        }
        // At 30 fps the window is ±2 frames, at 120 fps ±8: the same time span.
        assert_eq!(travel_half_frames(1.0 / 30.0), 2);
        assert_eq!(travel_half_frames(1.0 / 120.0), 8);
        assert_eq!(travel_half_frames(1e-30), usize::MAX);
    }

    #[test]
    fn velocity_vectors_append_scaled_central_differences() {
        // Three frames; coordinate 0 moves 0 → 1 → 3, the rest stay at 0.5.
        let mut postures = vec![0.5f32; 3 * POSTURE_DIM];
        for (f, x) in [0.0, 1.0, 3.0].into_iter().enumerate() {
            postures[f * POSTURE_DIM] = x;
        }
        let v = velocity_vectors(&postures, 0.5, 2.0);
        assert_eq!(v.len(), 3 * 2 * POSTURE_DIM);
        for f in 0..3 {
            assert_eq!(
                &v[f * 2 * POSTURE_DIM..f * 2 * POSTURE_DIM + POSTURE_DIM],
                &postures[f * POSTURE_DIM..(f + 1) * POSTURE_DIM]
            );
            assert!(
                v[f * 2 * POSTURE_DIM + POSTURE_DIM + 1..(f + 1) * 2 * POSTURE_DIM]
                    .iter()
                    .all(|&x| x == 0.0)
            );
        }
        // One-sided ends: (1 − 0)/0.5·2 = 4, (3 − 1)/0.5·2 = 8; central: (3 − 0)/1·2 = 6.
        let vel0: Vec<f32> = (0..3)
            .map(|f| v[f * 2 * POSTURE_DIM + POSTURE_DIM])
            .collect();
        assert_eq!(vel0, [4.0, 6.0, 8.0]);
    }

    #[test]
    fn velocity_vectors_of_a_single_frame_or_bad_frame_time_are_zero() {
        let one = vec![0.25f32; POSTURE_DIM];
        assert!(
            velocity_vectors(&one, 1.0 / 30.0, 1.0)[POSTURE_DIM..]
                .iter()
                .all(|&x| x == 0.0)
        );
        let two: Vec<f32> = (0..2 * POSTURE_DIM).map(|i| i as f32).collect();
        for dt in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let v = velocity_vectors(&two, dt, 1.0);
            assert!(
                v[POSTURE_DIM..2 * POSTURE_DIM]
                    .iter()
                    .chain(&v[3 * POSTURE_DIM..])
                    .all(|&x| x == 0.0)
            );
        }
    }
}
