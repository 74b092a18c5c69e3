//! `calibrate` in the simulator: the scene is rendered from a camera moved
//! 5 cm and panned 3 degrees away from the embodiment file's; calibration
//! recovers it from the robot's own keypoints, and a collection made with
//! the corrected file labels its frames as one made with the true camera.

mod common;

use std::process::Command;

use common::vendor_pair;
use glam::{DMat4, DQuat, DVec3};
use indicatif::ProgressBar;
use pa_adapter::CollectOptions;

/// The file's camera moved (metres, in the world) and panned (degrees
/// about its own vertical axis), as `--sim-camera-error` says.
fn moved(pose: &DMat4, d: [f64; 3], pan_deg: f64) -> DMat4 {
    DMat4::from_translation(DVec3::from_array(d))
        * *pose
        * DMat4::from_rotation_y(pan_deg.to_radians())
}

#[test]
fn a_displaced_camera_is_found_again_and_its_file_labels_frames_as_the_true_camera() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("calibrated.toml");
    let run = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["calibrate", "--embodiment"])
        .arg(vendor_pair())
        .args([
            "--view",
            "third-person",
            "--sim-camera-error",
            "0.04,-0.03,0.0,3",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );

    let file = pa_embodiment::load(&vendor_pair()).unwrap();
    let fixed = pa_embodiment::load(&out).unwrap();
    let pose = |e: &pa_core::Embodiment| {
        e.camera_for("third-person")
            .unwrap()
            .camera
            .world_from_camera
    };
    let truth = moved(&pose(&file), [0.04, -0.03, 0.0], 3.0);
    let position_error_m = (pose(&fixed).w_axis - truth.w_axis).truncate().length();
    let angle_error_deg = DQuat::from_mat4(&pose(&fixed))
        .angle_between(DQuat::from_mat4(&truth))
        .to_degrees();
    assert!(position_error_m < 0.005, "{position_error_m} m off");
    assert!(angle_error_deg < 0.3, "{angle_error_deg} degrees off");
    // The file's camera was 5 cm and 3 degrees off.
    assert!((pose(&file).w_axis - truth.w_axis).truncate().length() > 0.049);

    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("calibrated.calibration/calibration.json"))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(report["per_pose_rms_px"].as_array().unwrap().len(), 24);
    assert!(
        report["reprojection_rms_px"].as_f64().unwrap() < 1.0,
        "{report}"
    );
    assert!(
        report["reprojection_rms_px_before"].as_f64().unwrap() > 5.0,
        "{report}"
    );
    eprintln!(
        "recovered to {:.2} mm and {:.3} degrees: {stdout}",
        position_error_m * 1000.0,
        angle_error_deg
    );

    // Collections with the corrected file and with the true camera label
    // the same frames alike, and their adapters read the joints alike.
    let mut true_camera = file.clone();
    true_camera.cameras[0].camera.world_from_camera = truth;
    let options = CollectOptions {
        samples: 300,
        seed: 5,
        save_frames: false,
        ..Default::default()
    };
    let mut labels = Vec::new();
    let mut errors = Vec::new();
    for (name, e) in [("fixed", &fixed), ("true", &true_camera)] {
        let data = dir.path().join(name);
        pa_sim::collection::collect(
            e,
            &e.ready_joints(),
            &options,
            &data,
            &ProgressBar::hidden(),
        )
        .unwrap();
        labels.push(
            pa_adapter::evaluate::read_keypoints_csv(
                &data.join("train_keypoints.csv"),
                e.keypoints.len(),
            )
            .unwrap(),
        );
        let (_, metrics) = pa_adapter::train(e, "third-person", &data, Default::default()).unwrap();
        errors.push(metrics.mean_revolute_mae_rad);
    }
    let worst_px = labels[0]
        .iter()
        .flatten()
        .zip(labels[1].iter().flatten())
        .filter(|(a, b)| a.1 && b.1)
        .map(|(a, b)| ((a.0[0] - b.0[0]).powi(2) + (a.0[1] - b.0[1]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    eprintln!("labels differ by up to {worst_px:.3} px; adapter errors {errors:?} rad");
    assert!(worst_px < 1.0, "labels differ by up to {worst_px} px");
    assert!(
        (errors[0] - errors[1]).abs() <= 0.1 * errors[1],
        "adapter errors {errors:?}"
    );
}

/// A camera on a link whose frame is turned from its mount's (the G1's head
/// camera on its tilted head link, riding the torso): the fit is relative
/// to the mount, and the file gets it back in the link's frame, so the
/// corrected file places the camera exactly where the fit put it. (How
/// close the fit comes is another matter here: seen from the head, the
/// markers overlap and their centroids shift, about 12 px RMS even at the
/// true camera.)
#[test]
fn a_head_camera_on_a_tilted_link_is_written_back_in_the_links_frame() {
    let dir = tempfile::tempdir().unwrap();
    let g1 = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../embodiment/robots/g1/embodiment.toml");
    let out = dir.path().join("calibrated.toml");
    let run = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["calibrate", "--embodiment"])
        .arg(&g1)
        .args([
            "--view",
            "egocentric",
            "--sim-camera-error",
            "0.02,-0.01,0.01,2",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("calibrated.calibration/calibration.json"))
            .unwrap(),
    )
    .unwrap();
    let file = pa_embodiment::load(&g1).unwrap();
    let fixed = pa_embodiment::load(&out).unwrap();
    let mount_from_camera = |e: &pa_core::Embodiment| {
        let c = e.camera_for("egocentric").unwrap();
        assert_eq!(c.mount, pa_core::embodiment::CameraMount::Torso);
        assert!(!c.mount_from_file_frame.abs_diff_eq(DMat4::IDENTITY, 1e-3));
        c.camera.world_from_camera
    };
    let truth = moved(&mount_from_camera(&file), [0.02, -0.01, 0.01], 2.0);
    let got = mount_from_camera(&fixed);
    let position_error_m = (got.w_axis - truth.w_axis).truncate().length();
    let angle_error_deg = DQuat::from_mat4(&got)
        .angle_between(DQuat::from_mat4(&truth))
        .to_degrees();
    let fitted = &report["simulated_truth"];
    eprintln!("head camera: the file's camera {position_error_m:.4} m and {angle_error_deg:.3} degrees off, the fit's {fitted}");
    // The file says what the fit found (to the 1e-6 the file is written to).
    let fit_m = fitted["position_error_m"].as_f64().unwrap();
    let fit_deg = fitted["angle_error_deg"].as_f64().unwrap();
    assert!(
        (position_error_m - fit_m).abs() < 2e-5,
        "{position_error_m} vs {fit_m}"
    );
    assert!(
        (angle_error_deg - fit_deg).abs() < 2e-3,
        "{angle_error_deg} vs {fit_deg}"
    );
    assert!(
        report["camera_moved_m"].as_f64().unwrap() > 0.005,
        "{report}"
    );
}
