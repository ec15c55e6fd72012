//! Forward kinematics and rig mapping tests on a two-joint take.

use super::*;
use crate::bvh;

const TINY: &str = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Chest\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0 0 0 0 0 0 0\n1 2 3 90 0 0 0 0 0\n";

#[test]
fn forward_kinematics_applies_channels_in_order() {
    let m = bvh::parse(TINY.as_bytes()).unwrap();
    let mut pos = Vec::new();
    world_positions(&m.skeleton, Some(m.frame(0)), &mut pos);
    assert!((pos[1] - Vec3::new(0.0, 10.0, 0.0)).length() < 1e-5);
    world_positions(&m.skeleton, Some(m.frame(1)), &mut pos);
    // 90° about Z turns the +Y bone to −X; the root moved to (1, 2, 3).
    assert!((pos[0] - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-5);
    assert!(
        (pos[1] - Vec3::new(-9.0, 2.0, 3.0)).length() < 1e-4,
        "{:?}",
        pos[1]
    );
}

#[test]
fn forward_kinematics_is_the_product_of_the_channel_rotations() {
    let m = bvh::parse(TINY.as_bytes()).unwrap();
    let (mut pos, mut rot) = (Vec::new(), Vec::new());
    let frame = [4.0, -2.0, 7.0, 33.0, -71.0, 128.0, -15.0, 62.0, 170.0];
    world_transforms(&m.skeleton, Some(&frame), &mut pos, &mut rot);
    let local = |z: f32, x: f32, y: f32| {
        Mat3::from_rotation_z(z.to_radians())
            * Mat3::from_rotation_x(x.to_radians())
            * Mat3::from_rotation_y(y.to_radians())
    };
    let root = local(33.0, -71.0, 128.0);
    let chest = root * local(-15.0, 62.0, 170.0);
    assert!(rot[0].abs_diff_eq(root, 1e-5) && rot[1].abs_diff_eq(chest, 1e-5));
    let at = Vec3::new(4.0, -2.0, 7.0) + root * Vec3::new(0.0, 10.0, 0.0);
    assert!((pos[1] - at).length() < 1e-4, "{:?} {at:?}", pos[1]);
}

#[test]
fn unmapped_rig_names_the_missing_points_and_the_joints() {
    let m = bvh::parse(TINY.as_bytes()).unwrap();
    let e = map_rig(&m).unwrap_err();
    let PoseError::Unmapped(RigError { missing, joints }) = &e else {
        panic!("{e}")
    };
    assert!(missing.contains(&"left elbow") && missing.contains(&"head"));
    // Only essential points are required: chest, spine, neck and toes are derived.
    assert!(!missing.contains(&"pelvis") && !missing.contains(&"chest"));
    assert_eq!(joints, &["Hips", "Chest"]);
    let text = e.to_string();
    assert!(
        text.contains("left knee") && text.contains("joints seen: Hips, Chest"),
        "{text}"
    );
}
