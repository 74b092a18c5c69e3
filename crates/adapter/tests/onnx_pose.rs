//! The ONNX pose detector on models built here, whose outputs are known:
//! a constant YOLO-Pose-shaped output plus a term that reads the input's
//! mean, so the letterbox (scale, padding, RGB order, 0..1) is checked
//! through the runtime, then decoding, suppression and the mapping back.
#![cfg(feature = "onnx")]

use crate::support;

use pa_adapter::pose::{OnnxPoseDetector, PoseSettings};
use pa_adapter::KeypointDetector;
use pa_core::Image;
use support::onnx_model::write_pose_model;

/// Anchor rows (1 class, 2 keypoints): box (cx, cy, w, h), class score,
/// then (x, y, v) per keypoint.
fn rows() -> Vec<Vec<f32>> {
    vec![
        vec![
            30.0, 32.0, 40.0, 20.0, 0.9, 20.0, 30.0, 0.9, 40.0, 34.0, 0.3,
        ],
        // A weaker near-copy of anchor 0: suppressed.
        vec![31.0, 32.0, 40.0, 20.0, 0.8, 5.0, 5.0, 0.9, 5.0, 5.0, 0.9],
        // Under the score threshold.
        vec![10.0, 10.0, 8.0, 8.0, 0.1, 1.0, 1.0, 0.9, 1.0, 1.0, 0.9],
        // Elsewhere and weaker: kept, but not the robot.
        vec![55.0, 55.0, 6.0, 6.0, 0.6, 55.0, 55.0, 0.9, 56.0, 56.0, 0.9],
    ]
}

#[test]
fn a_pose_model_s_output_is_decoded_to_the_frame_s_keypoints() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pose.onnx");
    // Keypoint 0's x reads the input's mean (channel 5, anchor 0).
    write_pose_model(&path, &rows(), Some((5, 0)));
    let det = OnnxPoseDetector::load(&path, 2, PoseSettings::default()).unwrap();
    assert_eq!(det.fixed_input_size(), Some((64, 64)));
    assert!(det.describe().contains("64 x 64"));
    // A red 32 x 16 frame: scaled by 2 into 64 x 32, 16 rows of grey above and below.
    let frame = Image {
        width: 32,
        height: 16,
        rgb: [255u8, 0, 0].repeat(32 * 16),
    };
    let k = det.detect(&frame).unwrap();
    let grey = 114.0 / 255.0;
    let mean = (0.5 * 1.0 + 0.5 * grey + 2.0 * 0.5 * grey) / 3.0;
    let x0 = (20.0 + 64.0 * mean) / 2.0;
    let p = k[0].unwrap();
    // f32 sums over the 12,288 inputs; a wrong padding grey or channel
    // order would move it by pixels.
    assert!((p[0] - x0).abs() < 2e-3, "{} vs {x0}", p[0]);
    assert!((p[1] - (30.0 - 16.0) / 2.0).abs() < 1e-9);
    assert_eq!(k[1], None, "visibility 0.3 is under the threshold");
    // A blue frame has the same mean: the channels are read as a whole.
    let blue = Image {
        rgb: [0u8, 0, 255].repeat(32 * 16),
        ..frame.clone()
    };
    assert!((det.detect(&blue).unwrap()[0].unwrap()[0] - x0).abs() < 2e-3);
    // With a lower visibility threshold the second keypoint is found.
    let lenient = PoseSettings {
        keypoint_threshold: 0.2,
        ..Default::default()
    };
    let det = OnnxPoseDetector::load(&path, 2, lenient).unwrap();
    assert_eq!(det.detect(&frame).unwrap()[1], Some([20.0, 9.0]));
}

#[test]
fn a_model_that_does_not_fit_the_robot_or_a_broken_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pose.onnx");
    write_pose_model(&path, &rows(), None);
    // Five keypoints need 4 + 1 + 15 channels; the model has 11.
    let err = OnnxPoseDetector::load(&path, 5, PoseSettings::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("pose.onnx")
            && err.contains("[1, 11, 4]")
            && err.contains("does not fit 5 keypoints"),
        "{err}"
    );
    let broken = dir.path().join("broken.onnx");
    std::fs::write(&broken, b"not a model").unwrap();
    let err = OnnxPoseDetector::load(&broken, 2, PoseSettings::default())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("broken.onnx"), "{err}");
}
