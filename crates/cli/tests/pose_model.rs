//! `run --pose-model`: the loop on the simulator with an ONNX pose model in
//! place of the markers. The model, built here, reports the same keypoints
//! for every frame, so the run's recorded keypoints can be checked exactly.
#![cfg(feature = "onnx")]

#[path = "../../adapter/tests/support/onnx_model.rs"]
mod onnx_model;

use std::process::Command;

use pa_adapter::pose::yolo::Letterbox;

/// A model in `dir` that always finds the UR3 pair's 14 keypoints along a
/// row, at input (4 + 4k, 30), keypoint 13 not visible: one anchor, one class.
fn row_model(dir: &std::path::Path) -> std::path::PathBuf {
    let model = dir.join("pose.onnx");
    let mut row = vec![32.0, 32.0, 60.0, 60.0, 0.9];
    for k in 0..14 {
        row.extend([4.0 + 4.0 * k as f32, 30.0, if k == 13 { 0.1 } else { 0.9 }]);
    }
    onnx_model::write_pose_model(&model, &[row], None);
    model
}

#[test]
fn the_loop_reads_its_videos_with_an_onnx_pose_model() {
    let dir = tempfile::tempdir().unwrap();
    let model = row_model(dir.path());
    let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["run", "--task", "pick_cube", "--max-attempts", "1"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(dir.path().join("runs"))
        .arg("--pose-model")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = std::fs::read_dir(dir.path().join("runs"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    let detector = config["keypoint_detector"].as_str().unwrap();
    assert!(
        detector.contains("ONNX pose model") && detector.contains("pose.onnx"),
        "{detector}"
    );
    let step = std::fs::read_dir(run.join("attempt_01"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("keypoints.json").exists())
        .expect("a step with keypoints");
    let frame = image::open(step.join("before.png")).unwrap();
    let lb = Letterbox::fit((frame.width(), frame.height()), (64, 64), None);
    let frames: Vec<Vec<Option<[f64; 2]>>> =
        serde_json::from_str(&std::fs::read_to_string(step.join("keypoints.json")).unwrap())
            .unwrap();
    assert!(!frames.is_empty());
    for k in &frames {
        assert_eq!(k.len(), 14);
        for (i, p) in k.iter().enumerate().take(13) {
            let want = lb.to_frame(4.0 + 4.0 * i as f64, 30.0);
            let got = p.expect("visible keypoint");
            assert!(
                (got[0] - want[0]).abs() < 1e-9 && (got[1] - want[1]).abs() < 1e-9,
                "{got:?} vs {want:?}"
            );
        }
        assert_eq!(k[13], None);
    }
}

#[test]
fn adapter_eval_scores_an_onnx_pose_model_against_the_projected_keypoints() {
    let dir = tempfile::tempdir().unwrap();
    let model = row_model(dir.path());
    let bin = || Command::new(env!("CARGO_BIN_EXE_physical-agent"));
    let data = dir.path().join("collection");
    let adapter = dir.path().join("adapter.json");
    for args in [
        vec![
            "adapter",
            "collect",
            "--samples",
            "120",
            "--out",
            data.to_str().unwrap(),
        ],
        vec![
            "adapter",
            "train",
            "--data",
            data.to_str().unwrap(),
            "--out",
            adapter.to_str().unwrap(),
        ],
    ] {
        let out = bin().args(&args).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out_dir = dir.path().join("eval");
    let out = bin()
        .args(["adapter", "eval", "--frames", "2", "--data"])
        .arg(&data)
        .arg("--model")
        .arg(&adapter)
        .arg("--out")
        .arg(&out_dir)
        .arg("--pose-model")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("eval.json")).unwrap()).unwrap();
    assert!(report["detector"]
        .as_str()
        .unwrap()
        .contains("ONNX pose model"));
    let k = report["keypoints"].as_array().unwrap();
    assert_eq!(k[13]["detected_fraction"], 0.0, "{}", k[13]);
    assert_eq!(k[0]["detected_fraction"], 1.0, "{}", k[0]);
    // The constant model is far from where the robot is.
    assert!(k[0]["median_px"].as_f64().unwrap() > 5.0, "{}", k[0]);
}
