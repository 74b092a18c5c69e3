//! The shipped embodiment files: they load, and their kinematics match
//! independent values (the UR3's DH table; hand-computed G1 and GR1 poses).

use std::f64::consts::FRAC_PI_2;

use glam::{DMat4, DVec3};
use pa_core::kinematics::origin;
use pa_core::DhChain;

fn close(a: DVec3, b: DVec3) {
    assert!((a - b).length() < 1e-9, "{a:?} vs {b:?}");
}

#[test]
fn every_shipped_embodiment_loads_with_both_views() {
    for name in pa_embodiment::SHIPPED {
        let e = pa_embodiment::shipped(name).unwrap_or_else(|err| panic!("{name}: {err}"));
        assert_eq!(e.name, name);
        assert_eq!(e.views(), ["third-person", "egocentric"], "{name}");
        assert_eq!(e.ready_joints().len(), e.joint_names().len());
        assert_eq!(e.joint_limits().len(), e.dof());
        // At the ready pose the third-person camera sees every keypoint; a
        // head camera at least the hands (the shoulders may lie below it).
        let q = e.ready_joints();
        for view in e.views() {
            let cam = e.camera_at(view, &q).unwrap();
            for (k, p) in e.keypoints.iter().zip(e.keypoints_world(&q)) {
                let seen = cam.project(p).is_some_and(|(px, _)| cam.in_image(px));
                use pa_core::embodiment::KeypointSite::{Fingertip, SecondFingertip};
                let hand = matches!(k.site, Fingertip | SecondFingertip)
                    || k.name.ends_with("hand")
                    || k.name.ends_with("wrist_3");
                assert!(
                    seen || (view == "egocentric" && !hand),
                    "{name} {view}: {} unseen",
                    k.name
                );
            }
        }
        // The tool points down at the ready pose, over the table.
        for a in 0..e.arms.len() {
            let tcp = e.tcp(a, &q);
            assert!(tcp.z_axis.z < -0.99, "{name} arm {a}");
            assert!(tcp.w_axis.z > 0.05 && tcp.w_axis.x > 0.1, "{name} arm {a}");
        }
    }
}

#[test]
fn ur3_pair_is_the_papers_forty_features_and_matches_the_dh_table() {
    let e = pa_embodiment::shipped("ur3-bimanual").unwrap();
    assert_eq!(e.dof(), 14);
    assert_eq!(e.keypoints.len(), 14);
    assert_eq!(e.feature_count(), 40);
    let dh = DhChain::ur3();
    for (arm, y) in [(0, 0.25), (1, -0.25)] {
        let mount = DMat4::from_translation(DVec3::new(0.0, y, 0.05))
            * DMat4::from_rotation_z(std::f64::consts::PI);
        for q in [
            [0.0; 6],
            [0.3, -1.2, 1.9, -0.4, 1.1, 2.5],
            [-2.0, 0.5, -0.7, 3.0, -1.5, 0.2],
        ] {
            let mut full = e.ready_joints();
            let o = e.arm_offset(arm);
            full[o..o + 6].copy_from_slice(&q);
            let flange = e.flange(arm, &full);
            assert!(
                flange.abs_diff_eq(dh.flange(mount, &q), 1e-9),
                "arm {arm} at {q:?}"
            );
            // Each joint keypoint sits on the DH frame before it.
            let frames = dh.frames(mount, &q);
            let kps = e.keypoints_world(&full);
            for k in 0..5 {
                close(kps[arm * 7 + k], origin(&frames[k]));
            }
            close(kps[arm * 7 + 5], origin(&frames[6]));
        }
    }
}

#[test]
fn g1_joint_order_follows_the_vendor_indices_12_to_28() {
    let e = pa_embodiment::shipped("g1").unwrap();
    let names = e.joint_names();
    let arm = |side: &str| {
        [
            "shoulder_pitch",
            "shoulder_roll",
            "shoulder_yaw",
            "elbow",
            "wrist_roll",
            "wrist_pitch",
            "wrist_yaw",
        ]
        .map(|j| format!("{side}_{j}_joint"))
    };
    let mut expected: Vec<String> = ["waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint"]
        .map(String::from)
        .to_vec();
    expected.extend(arm("left"));
    expected.push("left_gripper".into());
    expected.extend(arm("right"));
    expected.push("right_gripper".into());
    assert_eq!(names, expected);
    let limits = e.joint_limits();
    // The published arm limits, e.g. the left shoulder roll and the right one mirrored.
    assert_eq!((limits[4].lower, limits[4].upper), (-1.5882, 2.2515));
    assert_eq!((limits[12].lower, limits[12].upper), (-2.2515, 1.5882));
    // The elbow: -60 to +120 degrees, as the vendor lists it (rounded to 4 places).
    assert_eq!(limits[6].upper, 2.0944);
    assert_eq!(limits[6].lower, -limits[6].upper / 2.0);
    assert_eq!(limits[9].velocity, 22.0);
}

/// The G1's left palm frame for the given waist yaw and left elbow angle
/// (everything else at zero).
fn g1_left_palm(waist_yaw: f64, elbow: f64) -> DMat4 {
    let e = pa_embodiment::shipped("g1").unwrap();
    let mut q = vec![0.0; e.dof()];
    q[0] = waist_yaw;
    q[6] = elbow;
    e.flange(0, &q)
}

#[test]
fn g1_poses_by_hand() {
    // The pelvis stands 8 cm forward of the table's edge line, 1 cm up.
    let pelvis = DVec3::new(0.08, 0.0, 0.01);
    // Zero: arm hanging, forearm and hand pointing forward. The palm is the
    // sum of the link offsets from the pelvis.
    let palm = g1_left_palm(0.0, 0.0);
    close(origin(&palm), pelvis + DVec3::new(0.24, 0.146, 0.084));
    close(palm.z_axis.truncate(), DVec3::X);
    // Elbow at +pi/2 turns the forearm about the elbow's y axis to point
    // down: the elbow sits at (0.016, 0.144, 0.094), the forearm and hand
    // add 0.224 downwards and the wrist's 1 cm drop turns into 1 cm back.
    let palm = g1_left_palm(0.0, FRAC_PI_2);
    close(
        origin(&palm),
        pelvis + DVec3::new(0.016 - 0.010, 0.146, 0.094 - 0.224),
    );
    close(palm.z_axis.truncate(), DVec3::NEG_Z);
    // Waist yaw +pi/2 turns the whole upper body about the pelvis's z axis.
    let palm = g1_left_palm(FRAC_PI_2, 0.0);
    close(origin(&palm), pelvis + DVec3::new(-0.146, 0.24, 0.084));
    close(palm.z_axis.truncate(), DVec3::Y);
}

#[test]
fn the_humanoids_two_fingertips_are_the_opening_apart() {
    for name in ["g1", "gr1"] {
        let e = pa_embodiment::shipped(name).unwrap();
        assert_eq!(e.keypoints.len(), 16);
        assert_eq!(e.feature_count(), 49);
        let mut q = e.ready_joints();
        q[e.gripper_index(0)] = 0.05;
        let k = |n: &str| e.keypoints.iter().position(|k| k.name == n).unwrap();
        let p = e.keypoints_world(&q);
        let g = &e.arms[0].gripper;
        let apart = (p[k("left_gripper")] - p[k("left_gripper_2")]).length();
        assert!(
            (apart - (0.05 + 2.0 * g.finger_thickness_m)).abs() < 1e-12,
            "{name}: {apart}"
        );
        // A left-right flip maps each keypoint to its namesake on the other arm.
        let flip = e.mirrored_keypoints();
        assert_eq!(flip[k("left_gripper_2")], k("right_gripper_2"));
        assert_eq!(flip[k("right_shoulder")], k("left_shoulder"));
    }
}

#[test]
fn gr1_poses_by_hand() {
    let e = pa_embodiment::shipped("gr1").unwrap();
    assert!(e.torso.is_none());
    assert_eq!(e.dof(), 16);
    let mut q = vec![0.0; e.dof()];
    // Zero: arms straight down, palms facing down.
    let palm = e.flange(1, &q);
    close(origin(&palm), DVec3::new(0.0, -0.19, -0.12));
    close(palm.z_axis.truncate(), DVec3::NEG_Z);
    // Left elbow at -pi/2: the forearm (22 cm) and hand (5 cm) point forward
    // from the elbow, 15 cm above the table.
    q[3] = -FRAC_PI_2;
    let palm = e.flange(0, &q);
    close(origin(&palm), DVec3::new(0.27, 0.19, 0.15));
    close(palm.z_axis.truncate(), DVec3::X);
}

#[test]
fn egocentric_cameras_ride_on_the_torso_where_there_is_one() {
    use pa_core::embodiment::CameraMount;
    let g1 = pa_embodiment::shipped("g1").unwrap();
    assert_eq!(
        g1.named_camera("egocentric").unwrap().mount,
        CameraMount::Torso
    );
    assert_eq!(
        g1.named_camera("third-person").unwrap().mount,
        CameraMount::World
    );
    let mut q = g1.ready_joints();
    let before = g1.camera_at("egocentric", &q).unwrap();
    q[0] += 0.3;
    let after = g1.camera_at("egocentric", &q).unwrap();
    assert!((origin(&before.world_from_camera) - origin(&after.world_from_camera)).length() > 0.01);
    let third = g1.camera_at("third-person", &q).unwrap();
    assert_eq!(third, g1.named_camera("third-person").unwrap().camera);
    let ur3 = pa_embodiment::shipped("ur3-bimanual").unwrap();
    assert_eq!(
        ur3.named_camera("egocentric").unwrap().mount,
        CameraMount::World
    );
}

/// The G1's head camera given in the world (`frame = "world"`, at the
/// ready pose) is the camera its file gives in its tilted link's frame: the
/// same pose relative to the torso, and so the same view at any pose.
#[test]
fn a_head_camera_given_in_the_world_is_the_one_given_in_its_link() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let path = std::path::Path::new(dir).join("robots/g1/embodiment.toml");
    let e = pa_embodiment::load(&path).unwrap();
    let head = e.camera_for("egocentric").unwrap();
    assert_eq!(head.mount, pa_core::embodiment::CameraMount::Torso);
    let q = e.ready_joints();
    let world_from_camera = e.camera_at("egocentric", &q).unwrap().world_from_camera;
    let eye = world_from_camera.w_axis.truncate();
    let target = eye + world_from_camera.z_axis.truncate();
    // OpenCV axes: y is down in the image.
    let up = -world_from_camera.y_axis.truncate();
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text.find("view = \"egocentric\"").unwrap();
    let end = start + text[start..].find("\n\n").unwrap_or(text.len() - start);
    let table = &text[start..end];
    let keep: Vec<&str> = table
        .lines()
        .filter(|l| !["eye_m", "target_m", "up"].iter().any(|k| l.starts_with(k)))
        .collect();
    let world = format!(
        "{}\nframe = \"world\"\neye_m = {:?}\ntarget_m = {:?}\nup = {:?}",
        keep.join("\n"),
        eye.to_array(),
        target.to_array(),
        up.to_array()
    );
    let folder = tempfile::tempdir().unwrap();
    std::fs::copy(
        path.with_file_name("g1_upper_body.urdf"),
        folder.path().join("g1_upper_body.urdf"),
    )
    .unwrap();
    let moved = folder.path().join("embodiment.toml");
    std::fs::write(&moved, text.replace(table, &world)).unwrap();
    let g = pa_embodiment::load(&moved).unwrap();
    let given = g.camera_for("egocentric").unwrap();
    assert!(
        given
            .camera
            .world_from_camera
            .abs_diff_eq(head.camera.world_from_camera, 1e-9),
        "{:?}\n{:?}",
        given.camera.world_from_camera,
        head.camera.world_from_camera
    );
    // The waist turned: both still agree.
    let mut turned = q.clone();
    turned[0] += 0.4;
    let a = e
        .camera_at("egocentric", &turned)
        .unwrap()
        .world_from_camera;
    let b = g
        .camera_at("egocentric", &turned)
        .unwrap()
        .world_from_camera;
    assert!(a.abs_diff_eq(b, 1e-9));
    assert!(
        !a.abs_diff_eq(world_from_camera, 1e-3),
        "the waist moved it"
    );
}
