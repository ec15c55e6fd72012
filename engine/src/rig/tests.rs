use super::*;
use crate::bvh;
use crate::synth::{self, Action, Clip, Rig, TakeSpec};

fn skeleton(rig: Rig) -> Skeleton {
    let spec = TakeSpec::new(
        rig,
        vec![Clip {
            action: Action::Walk,
            frames: 2,
        }],
    );
    bvh::parse(synth::take(&spec).as_bytes()).unwrap().skeleton
}

/// `(point, joint name or "", derived)` of every point.
fn table(rig: Rig) -> Vec<(&'static str, String, bool)> {
    let skel = skeleton(rig);
    let m = map_points(&skel, &Aliases::none()).unwrap_or_else(|e| panic!("{rig:?}: {e}"));
    POINTS
        .iter()
        .map(|&p| {
            let name = match m.sources[p.index()] {
                Source::Joint(j) => skel.joints[j].name.clone(),
                _ => String::new(),
            };
            (p.name(), name, m.derived(p))
        })
        .collect()
}

fn joint_of(rig: Rig, point: Point) -> String {
    table(rig)[point.index()].1.clone()
}

#[test]
fn every_dialect_and_family_maps() {
    for rig in Rig::all().into_iter().chain(Rig::families()) {
        let t = table(rig);
        for p in ESSENTIAL {
            assert!(!t[p.index()].2, "{rig:?}: {} derived", p.name());
        }
    }
}

#[test]
fn full_rigs_use_their_own_joints() {
    for rig in
        Rig::all()
            .into_iter()
            .chain([Rig::LongSpine, Rig::Fingers, Rig::DummyRoot, Rig::Prefixed])
    {
        assert!(
            table(rig).iter().all(|(_, _, d)| !d),
            "{rig:?}: {:?}",
            table(rig)
        );
    }
    assert_eq!(joint_of(Rig::LongSpine, Point::Chest), "spine_03");
    assert_eq!(joint_of(Rig::LongSpine, Point::Neck), "neck_01");
    assert_eq!(joint_of(Rig::Fingers, Point::LeftWrist), "LeftHand");
    assert_eq!(joint_of(Rig::DummyRoot, Point::Pelvis), "Hips");
    assert_eq!(
        joint_of(Rig::Prefixed, Point::RightKnee),
        "Character1_RightLeg"
    );
}

#[test]
fn a_short_spine_gets_a_derived_chest_and_neck() {
    let t = table(Rig::ShortSpine);
    assert_eq!(t[Point::Spine.index()].1, "Spine");
    assert!(
        t[Point::Chest.index()].2 && t[Point::Neck.index()].2,
        "{t:?}"
    );
    let skel = skeleton(Rig::ShortSpine);
    let m = map_points(&skel, &Aliases::none()).unwrap();
    // The neck where the arms branch off (shoulders at 141 cm, Spine at 107, Head at 153),
    // the chest between spine and neck.
    let rest = rest_positions(&skel);
    let rot = vec![Mat3::IDENTITY; rest.len()];
    let base = m.position(Point::Pelvis, &rest, &rot) - Vec3::new(0.0, 95.0, 0.0);
    let neck = m.position(Point::Neck, &rest, &rot) - base;
    let chest = m.position(Point::Chest, &rest, &rot) - base;
    assert!((neck.y - 141.0).abs() < 1.0, "{neck}");
    assert!(chest.y > 115.0 && chest.y < 125.0, "{chest}");
    assert!(
        m.describe(Point::Neck, &skel)
            .contains("from Spine to Head")
    );
}

#[test]
fn missing_toes_sit_ahead_of_the_ankles() {
    let t = table(Rig::NoToes);
    assert!(t[Point::LeftToe.index()].2 && t[Point::RightToe.index()].2);
    let skel = skeleton(Rig::NoToes);
    let m = map_points(&skel, &Aliases::none()).unwrap();
    let rest = rest_positions(&skel);
    let rot = vec![Mat3::IDENTITY; rest.len()];
    // The synthetic ball of the foot is at (±9, 2, 13), 14.3 cm from the ankle.
    for (p, x) in [(Point::LeftToe, 9.0), (Point::RightToe, -9.0)] {
        let base = m.position(Point::Pelvis, &rest, &rot) - Vec3::new(0.0, 95.0, 0.0);
        let toe = m.position(p, &rest, &rot) - base;
        assert!(toe.distance(Vec3::new(x, 2.0, 13.0)) < 2.0, "{toe}");
    }
}

#[test]
fn meaningless_names_map_by_topology() {
    let t = table(Rig::Meaningless);
    let skel = skeleton(Rig::Meaningless);
    let m = map_points(&skel, &Aliases::none()).unwrap();
    let basic = skeleton(Rig::Prefixed);
    let b = map_points(&basic, &Aliases::none()).unwrap();
    // Same joint indices as the same skeleton with names.
    for p in POINTS {
        assert_eq!(m.sources[p.index()], b.sources[p.index()], "{}", p.name());
        assert_eq!(m.found[p.index()], Found::Topology, "{}: {t:?}", p.name());
    }
}

#[test]
fn topology_tells_left_from_right_by_the_rest_pose_not_the_order() {
    // The same skeleton with the right leg and arm listed first: the rest pose decides.
    let text = synth::take(&TakeSpec::new(
        Rig::Meaningless,
        vec![Clip {
            action: Action::Walk,
            frames: 2,
        }],
    ));
    let mut skel = bvh::parse(text.as_bytes()).unwrap().skeleton;
    let m = map_points(&skel, &Aliases::none()).unwrap();
    let rest = rest_positions(&skel);
    let lh = rest[m.joint(Point::LeftHip)];
    let lw = rest[m.joint(Point::LeftWrist)];
    assert!(lh.x > 0.0 && lw.x > 0.0, "{lh} {lw}");
    // Mirror the rest pose: left becomes right.
    for j in &mut skel.joints {
        j.offset.x = -j.offset.x;
    }
    let mirrored = map_points(&skel, &Aliases::none()).unwrap();
    assert_eq!(mirrored.joint(Point::LeftHip), m.joint(Point::RightHip));
    assert_eq!(mirrored.joint(Point::RightWrist), m.joint(Point::LeftWrist));
}

#[test]
fn an_unmappable_rig_lists_missing_essentials_and_the_joints() {
    let tiny = bvh::parse(
        b"HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0\n"
            .as_slice(),
    )
    .unwrap();
    let e = map_points(&tiny.skeleton, &Aliases::none()).unwrap_err();
    assert!(e.missing.contains(&"head") && e.missing.contains(&"left ankle"));
    assert!(!e.missing.contains(&"chest") && !e.missing.contains(&"left toe"));
    assert!(e.to_string().contains("joints seen: Hips, Spine"), "{e}");
}

#[test]
fn studio_aliases_map_a_rig_of_unknown_words() {
    let mut skel = skeleton(Rig::Cmu);
    for j in &mut skel.joints {
        j.name = j.name.replace("LeftUpLeg", "Oberschenkel_Links");
    }
    let aliases =
        Aliases::from_pairs([("left_hip", ["Oberschenkel_Links".to_string()].as_slice())]).unwrap();
    let m = map_points(&skel, &aliases).unwrap();
    assert_eq!(m.found[Point::LeftHip.index()], Found::Alias);
    assert_eq!(
        skel.joints[m.joint(Point::LeftHip)].name,
        "Oberschenkel_Links"
    );
}
