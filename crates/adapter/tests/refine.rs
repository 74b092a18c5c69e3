//! Joints refined by reprojection (`pa_adapter::refine`): from joints a
//! tenth of a radian off, the keypoints put the tools back within
//! millimetres.

use pa_adapter::detector::Keypoints;
use pa_adapter::refine::JointRefiner;

#[test]
fn joints_off_by_a_tenth_of_a_radian_are_found_again_from_their_keypoints() {
    let e = pa_sim::ur3::embodiment();
    let view = "third-person";
    let refiner = JointRefiner::new(&e, view).unwrap();
    let limits = e.joint_limits();
    let truth: Vec<f64> = e
        .ready_joints()
        .iter()
        .enumerate()
        .map(|(k, q)| (q + 0.05 * ((k as f64) * 1.3).sin()).clamp(limits[k].lower, limits[k].upper))
        .collect();
    let camera = e.camera_at(view, &truth).unwrap();
    let detected: Keypoints = e
        .keypoints_world(&truth)
        .into_iter()
        .map(|p| camera.project(p).map(|(px, _)| [px.x, px.y]))
        .collect();
    let grippers: Vec<usize> = (0..e.arms.len())
        .map(|a| e.arm_offset(a) + e.arms[a].joint_names.len())
        .collect();
    let predicted: Vec<f64> = truth
        .iter()
        .enumerate()
        .map(|(k, q)| {
            if grippers.contains(&k) {
                *q
            } else {
                q + if k % 2 == 0 { 0.1 } else { -0.1 }
            }
        })
        .collect();
    let refined = refiner.refine(&predicted, &detected);
    let tool_error = |q: &[f64]| {
        (0..e.arms.len())
            .map(|a| {
                let t = pa_core::kinematics::origin(e.arm_frames(a, q).last().unwrap());
                let u = pa_core::kinematics::origin(e.arm_frames(a, &truth).last().unwrap());
                (t - u).length()
            })
            .fold(0.0, f64::max)
    };
    let before = tool_error(&predicted);
    let after = tool_error(&refined);
    assert!(before > 0.03, "{before}");
    assert!(
        after < 0.005,
        "the tool {after} m off after, {before} m before"
    );
    // Nothing detected: the prediction stands.
    assert_eq!(
        refiner.refine(&predicted, &vec![None; detected.len()]),
        predicted
    );
}
