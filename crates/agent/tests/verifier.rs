//! Each verifier rule refuses a trajectory built to break it and passes a
//! clean one, on the bimanual UR3 in the embedded world's workspace.

use glam::DVec3;
use pa_agent::{SafetyVerifier, Workspace};
use pa_core::{Embodiment, Evidence, Trajectory, VerificationReport, Verifier};
use pa_sim::ik::{solve_tcp, tcp_pointing_down};

fn workspace() -> Workspace {
    Workspace {
        table_top_z_m: 0.0,
        table_x_m: (-0.15, 0.80),
        table_y_m: (-0.60, 0.60),
        table_tolerance_m: 0.01,
        bounds_min_m: [-0.2, -0.7, -0.01],
        bounds_max_m: [0.9, 0.7, 0.9],
    }
}

fn ready(e: &Embodiment) -> Vec<f64> {
    e.ready_joints()
}

/// A slow move from `a` to `b` over `seconds`.
fn moving(e: &Embodiment, a: &[f64], b: &[f64], seconds: f64) -> Trajectory {
    let n = 40;
    Trajectory {
        joint_names: e.joint_names(),
        times_s: (0..=n).map(|k| seconds * k as f64 / n as f64).collect(),
        positions: (0..=n)
            .map(|k| {
                let s = k as f64 / n as f64;
                let s = s * s * (3.0 - 2.0 * s);
                a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
            })
            .collect(),
    }
}

/// Both arms' tool centres moved to `left` and `right` (pointing down).
fn reaching(e: &Embodiment, left: DVec3, right: DVec3) -> Vec<f64> {
    let mut q = ready(e);
    for (arm, p) in [(0, left), (1, right)] {
        let joints = solve_tcp(
            e,
            arm,
            &tcp_pointing_down(p, std::f64::consts::FRAC_PI_2),
            &q,
        )
        .unwrap_or_else(|| panic!("IK for {p:?}"));
        let offset = e.arm_offset(arm);
        q[offset..offset + joints.len()].copy_from_slice(&joints);
    }
    q
}

/// Keypoints of a steady, fully seen video.
fn steady_keypoints(e: &Embodiment, frames: usize) -> Vec<Vec<Option<[f64; 2]>>> {
    (0..frames)
        .map(|k| {
            (0..e.keypoints.len())
                .map(|j| Some([50.0 + 10.0 * j as f64 + k as f64, 100.0]))
                .collect()
        })
        .collect()
}

fn check(v: &SafetyVerifier, t: &Trajectory, kps: &[Vec<Option<[f64; 2]>>]) -> VerificationReport {
    v.check(
        t,
        &Evidence {
            keypoints_px: kps,
            frame_size_px: [384, 384],
            fps: 16.0,
        },
    )
}

/// The verifier's report on a 4 s move from the ready pose to `target`,
/// seen in a steady video.
fn reach_report(e: &Embodiment, v: &SafetyVerifier, target: &[f64]) -> VerificationReport {
    check(
        v,
        &moving(e, &ready(e), target, 4.0),
        &steady_keypoints(e, 40),
    )
}

fn refused_for(report: &VerificationReport, words: &str) {
    assert!(!report.accepted, "accepted, expected a refusal for {words}");
    assert!(
        report.findings.iter().any(|f| f.contains(words)),
        "no finding about {words}: {:?}",
        report.findings
    );
}

#[test]
fn a_clean_reach_over_the_table_passes_every_rule() {
    let e = pa_sim::ur3::embodiment();
    let v = SafetyVerifier::new(&e, 1.0).with_workspace(workspace());
    let target = reaching(
        &e,
        DVec3::new(0.35, 0.22, 0.12),
        DVec3::new(0.35, -0.22, 0.12),
    );
    let r = check(
        &v,
        &moving(&e, &ready(&e), &target, 4.0),
        &steady_keypoints(&e, 40),
    );
    assert!(r.accepted, "{:?}", r.findings);
    assert!(r.findings.is_empty());
}

#[test]
fn joint_position_velocity_and_acceleration_limits() {
    let e = pa_sim::ur3::embodiment();
    let v = SafetyVerifier::new(&e, 1.0);
    let kps = steady_keypoints(&e, 10);
    let start = ready(&e);
    let mut beyond = start.clone();
    beyond[2] = 3.5; // the elbow's limit is pi
    refused_for(
        &check(&v, &moving(&e, &start, &beyond, 20.0), &kps),
        "outside its limits",
    );
    let mut far = start.clone();
    far[0] += 1.5;
    refused_for(
        &check(&v, &moving(&e, &start, &far, 0.3), &kps),
        "velocity limit",
    );
    // Within the speed limit, but reaching it in a hundredth of a second.
    let mut jerk = moving(&e, &start, &start, 1.0);
    for (k, row) in jerk.positions.iter_mut().enumerate() {
        let t = jerk.times_s[k];
        row[0] += if t > 0.5 { 2.0 * (t - 0.5) } else { 0.0 };
    }
    refused_for(&check(&v, &jerk, &kps), "acceleration limit");
}

#[test]
fn a_gripper_driven_into_the_table_is_refused() {
    let e = pa_sim::ur3::embodiment();
    let v = SafetyVerifier::new(&e, 1.0).with_workspace(workspace());
    let low = reaching(
        &e,
        DVec3::new(0.35, 0.22, -0.04),
        DVec3::new(0.35, -0.22, 0.12),
    );
    let r = check(
        &v,
        &moving(&e, &ready(&e), &low, 4.0),
        &steady_keypoints(&e, 40),
    );
    refused_for(&r, "left gripper goes");
    refused_for(&r, "into the table");
    // The same reach with the fingertips on the table top (the tool centre
    // 2 cm above it, as when pinching a tissue) is fine.
    let touch = reaching(
        &e,
        DVec3::new(0.35, 0.22, 0.02),
        DVec3::new(0.35, -0.22, 0.12),
    );
    let r = check(
        &v,
        &moving(&e, &ready(&e), &touch, 4.0),
        &steady_keypoints(&e, 40),
    );
    assert!(r.accepted, "{:?}", r.findings);
}

#[test]
fn the_two_arms_reaching_for_the_same_point_collide() {
    let e = pa_sim::ur3::embodiment();
    let v = SafetyVerifier::new(&e, 1.0).with_workspace(workspace());
    let p = DVec3::new(0.35, 0.0, 0.15);
    let clash = reaching(&e, p, p);
    refused_for(&reach_report(&e, &v, &clash), "collide");
}

#[test]
fn leaving_the_workspace_is_refused() {
    let e = pa_sim::ur3::embodiment();
    let mut w = workspace();
    w.bounds_max_m[2] = 0.3;
    let v = SafetyVerifier::new(&e, 1.0).with_workspace(w);
    let high = reaching(
        &e,
        DVec3::new(0.3, 0.25, 0.4),
        DVec3::new(0.35, -0.22, 0.12),
    );
    refused_for(&reach_report(&e, &v, &high), "leaves the workspace");
}

#[test]
fn a_video_with_too_many_missing_keypoints_is_not_trusted() {
    let e = pa_sim::ur3::embodiment();
    let v = SafetyVerifier::new(&e, 1.0);
    let still = moving(&e, &ready(&e), &ready(&e), 2.0);
    let mut kps = steady_keypoints(&e, 20);
    for frame in kps.iter_mut() {
        for p in frame.iter_mut().step_by(2) {
            *p = None;
        }
    }
    refused_for(&check(&v, &still, &kps), "were not found");
}

#[test]
fn a_keypoint_that_jumps_between_frames_is_not_a_continuous_motion() {
    let e = pa_sim::ur3::embodiment();
    let v = SafetyVerifier::new(&e, 1.0);
    let still = moving(&e, &ready(&e), &ready(&e), 2.0);
    let mut kps = steady_keypoints(&e, 20);
    kps[10][3] = Some([300.0, 300.0]);
    let r = check(&v, &still, &kps);
    refused_for(&r, "left_wrist_1 jumps");
    refused_for(&r, "between frames 9 and 10");
}

#[test]
fn a_link_driven_into_the_table_is_named_as_its_description_names_it() {
    let e = pa_sim::ur3::embodiment();
    let v = SafetyVerifier::new(&e, 1.0).with_workspace(workspace());
    // The left arm's shoulder and elbow turned until a frame before the
    // flange lies 5 cm under the table top, over the table: a link, not the
    // gripper, goes into it.
    let o = e.arm_offset(0);
    let w = workspace();
    let low = (-20..=20)
        .flat_map(|i| (-20..=20).map(move |j| (i, j)))
        .map(|(i, j)| {
            let mut q = ready(&e);
            q[o + 1] += 0.1 * i as f64;
            q[o + 2] += 0.1 * j as f64;
            q
        })
        .find(|q| {
            let frames = e.arm_frames(0, q);
            frames[1..frames.len() - 1].iter().any(|f| {
                let p = f.w_axis;
                p.z < -0.05
                    && (w.table_x_m.0 + 0.05..w.table_x_m.1).contains(&p.x)
                    && (w.table_y_m.0..w.table_y_m.1).contains(&p.y)
            })
        })
        .expect("a pose with a link under the table");
    let r = check(
        &v,
        &moving(&e, &ready(&e), &low, 4.0),
        &steady_keypoints(&e, 40),
    );
    let table: Vec<&String> = r
        .findings
        .iter()
        .filter(|f| f.contains("into the table"))
        .collect();
    assert!(!table.is_empty(), "{:?}", r.findings);
    for f in table {
        let named = e.arms[0]
            .link_names
            .iter()
            .any(|l| f.contains(&format!("left arm's {l} goes")))
            || f.contains("left gripper goes");
        assert!(named, "{f}");
    }
    assert!(
        r.findings
            .iter()
            .any(|f| f.contains("left arm's ") && f.contains("_link goes")),
        "a link, by its URDF name: {:?}",
        r.findings
    );
}

#[test]
fn keypoints_the_head_camera_cannot_see_are_not_counted_missing() {
    // From the G1's head camera, at its ready pose, several keypoints (the
    // shoulders) lie outside the image: a video that finds every other one
    // is to be trusted.
    let e = pa_embodiment::shipped("g1").unwrap();
    let camera = e.named_camera("egocentric").unwrap().clone();
    let q = e.ready_joints();
    let cam = e.camera_at("egocentric", &q).unwrap();
    let seen: Vec<Option<[f64; 2]>> = e
        .keypoints_world(&q)
        .into_iter()
        .map(|p| {
            cam.project(p)
                .filter(|(px, _)| cam.in_image(*px))
                .map(|(px, _)| [px.x, px.y])
        })
        .collect();
    let out_of_view = seen.iter().filter(|p| p.is_none()).count();
    assert!(
        out_of_view as f64 > 0.3 * seen.len() as f64,
        "{out_of_view} of {} out of view",
        seen.len()
    );
    let still = moving(&e, &q, &q, 2.5);
    let kps = vec![seen.clone(); 40];
    let workspace = pa_sim::scene::workspace();
    // Counting every keypoint, as a verifier that knows no camera does.
    let blind = SafetyVerifier::new(&e, 1.0).with_workspace(workspace.clone());
    refused_for(&check(&blind, &still, &kps), "were not found");
    // Through the camera, only the keypoints it could see count.
    let v = SafetyVerifier::new(&e, 1.0)
        .with_workspace(workspace)
        .with_camera(camera);
    let r = check(&v, &still, &kps);
    assert!(r.accepted, "{:?}", r.findings);
    // A keypoint it could see and the video lacks still counts: half of
    // those in view lost is too many.
    let mut lost = kps.clone();
    for frame in lost.iter_mut() {
        for p in frame.iter_mut().filter(|p| p.is_some()).step_by(2) {
            *p = None;
        }
    }
    let r = check(&v, &still, &lost);
    refused_for(&r, "the camera could see were not found");
    refused_for(&r, "out of the camera's view and not counted");
}
