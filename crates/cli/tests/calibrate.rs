//! `calibrate` in the simulator: the scene is rendered from a camera moved
//! 5 cm and panned 3 degrees away from the embodiment file's; calibration
//! recovers it from the robot's own keypoints, and a collection made with
//! the corrected file labels its frames as one made with the true camera.

use crate::common;

use std::path::Path;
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

/// Runs `calibrate` in the simulator on `file`'s `view` camera displaced by
/// `error` (`--sim-camera-error`), with `extra` flags, writing `out`; its
/// standard output and `calibration.json`.
fn calibrate(
    file: &Path,
    view: &str,
    error: &str,
    extra: &[&str],
    out: &Path,
) -> (String, serde_json::Value) {
    let run = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["calibrate", "--embodiment"])
        .arg(file)
        .args(["--view", view, "--sim-camera-error", error])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report = out.with_file_name(format!(
        "{}.calibration/calibration.json",
        out.file_stem().unwrap().to_str().unwrap()
    ));
    let report = serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    (stdout, report)
}

#[test]
fn a_displaced_camera_is_found_again_and_its_file_labels_frames_as_the_true_camera() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("calibrated.toml");
    let (stdout, report) = calibrate(
        &vendor_pair(),
        "third-person",
        "0.04,-0.03,0.0,3",
        &[],
        &out,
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
/// corrected file places the camera exactly where the fit put it. Seen
/// from the head the markers overlap (31.7 px RMS at the true camera with
/// every detection): the fit uses only keypoints clear of nearer ones, and
/// comes within 1 cm and 1 degree (the centroid of a disc seen obliquely
/// through a 100-degree lens is not its centre's projection, about 1.8 px
/// here).
#[test]
fn a_head_camera_on_a_tilted_link_is_written_back_in_the_links_frame() {
    let dir = tempfile::tempdir().unwrap();
    // A shipped robot by name, as every command takes it: the file is
    // written with a copy of its URDF beside it.
    let out = dir.path().join("calibrated.toml");
    let (_, report) = calibrate(
        Path::new("g1"),
        "egocentric",
        "0.02,-0.01,0.01,2",
        &[],
        &out,
    );
    assert!(dir.path().join("g1_upper_body.urdf").is_file());
    let file = pa_embodiment::shipped("g1").unwrap();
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

/// A camera whose lens is wider than the file says: fitting the focal
/// length too (`--refine-focal-length`) finds the pose and the field of
/// view, and writes both; the pose alone makes up for the lens by moving
/// the camera (8 cm here).
#[test]
fn the_focal_length_is_fitted_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let calibrate = |extra: &[&str], out: &Path| {
        let (_, report) = calibrate(
            &vendor_pair(),
            "third-person",
            "0.04,-0.03,0.0,3,4",
            extra,
            out,
        );
        report["simulated_truth"].clone()
    };
    let fitted = dir.path().join("fitted.toml");
    let truth = calibrate(&["--refine-focal-length"], &fitted);
    eprintln!("with the focal length: {truth}");
    assert!(
        truth["position_error_m"].as_f64().unwrap() < 0.005,
        "{truth}"
    );
    assert!(truth["angle_error_deg"].as_f64().unwrap() < 0.3, "{truth}");
    assert!(
        truth["horizontal_fov_error_deg"].as_f64().unwrap().abs() < 0.3,
        "{truth}"
    );
    let file = pa_embodiment::load(&vendor_pair()).unwrap();
    let fixed = pa_embodiment::load(&fitted).unwrap();
    let fx = |e: &pa_core::Embodiment| e.camera_for("third-person").unwrap().camera.fx_px;
    assert!(
        fx(&fixed) < fx(&file),
        "a wider lens, a shorter focal length"
    );

    let kept = calibrate(&[], &dir.path().join("kept.toml"));
    eprintln!("without: {kept}");
    assert!(kept["position_error_m"].as_f64().unwrap() > 0.02, "{kept}");
    assert_eq!(kept["horizontal_fov_error_deg"].as_f64(), Some(-4.0));
}
