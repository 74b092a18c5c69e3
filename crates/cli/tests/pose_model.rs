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

/// Ultralytics' own tiny export of a pose model for the UR3 pair, its input
/// open (`dynamic=True`) and its metadata's `imgsz` 384.
fn dynamic_export() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../adapter/tests/data/ultralytics/yolo11_dynamic.onnx")
}

#[test]
fn pose_imgsz_sets_the_size_an_open_input_runs_at_and_what_the_adapter_is_made_from() {
    let dir = tempfile::tempdir().unwrap();
    let bin = || Command::new(env!("CARGO_BIN_EXE_physical-agent"));
    let ok = |out: std::process::Output| {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let data = dir.path().join("collection");
    ok(bin()
        .args(["adapter", "collect", "--samples", "30", "--out"])
        .arg(&data)
        .output()
        .unwrap());
    let model = dynamic_export();
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    // Trained and scored as the export says, then at 640.
    let mut made_from = Vec::new();
    let mut detectors = Vec::new();
    for (name, size) in [("exported", None), ("given", Some("640"))] {
        let adapter = dir.path().join(name).join("model.json");
        let size_flags: Vec<&str> = size.map_or(vec![], |s| vec!["--pose-imgsz", s]);
        ok(bin()
            .args(["adapter", "train", "--data"])
            .arg(&data)
            .arg("--out")
            .arg(&adapter)
            .arg("--keypoints")
            .arg(&model)
            .args(&size_flags)
            .output()
            .unwrap());
        made_from.push(read(&adapter.with_file_name("made_from.json")));
        let out_dir = dir.path().join(name).join("eval");
        ok(bin()
            .args(["adapter", "eval", "--frames", "1", "--data"])
            .arg(&data)
            .arg("--model")
            .arg(&adapter)
            .arg("--out")
            .arg(&out_dir)
            .arg("--keypoints")
            .arg(&model)
            .args(&size_flags)
            .output()
            .unwrap());
        detectors.push(read(&out_dir.join("eval.json"))["detector"].clone());
    }
    let detector = |i: usize| detectors[i].as_str().unwrap().to_string();
    assert!(
        detector(0).contains("open input run at 384 px (its export's imgsz)"),
        "{}",
        detector(0)
    );
    assert!(
        detector(1).contains("open input run at 640 px (as given)"),
        "{}",
        detector(1)
    );
    // No size given: recorded as before sizes could be given, so adapters
    // made then are used still; a size is part of what it is made from.
    let keypoints = |i: usize| made_from[i]["keypoints"].as_str().unwrap().to_string();
    assert_eq!(keypoints(0), format!("PoseModel({model:?})"));
    assert_eq!(
        keypoints(1),
        format!("PoseModel({model:?}, open input at 640 px)")
    );
    assert_eq!(made_from[0]["embodiment"], made_from[1]["embodiment"]);
}

#[test]
fn pose_imgsz_is_refused_for_a_fixed_input_and_without_a_pose_model() {
    let dir = tempfile::tempdir().unwrap();
    let model = row_model(dir.path());
    let refused = |flags: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
            .args([
                "run",
                "--task",
                "pick_cube",
                "--max-attempts",
                "1",
                "--data",
            ])
            .arg(dir.path().join("data"))
            .arg("--out")
            .arg(dir.path().join("runs"))
            .args(flags)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let model = model.to_str().unwrap();
    // The model built here takes a fixed 64 x 64 input.
    let err = refused(&["--keypoints", model, "--pose-imgsz", "640"]);
    assert!(
        err.contains("pose.onnx") && err.contains("fixed at 64 x 64 px"),
        "{err}"
    );
    let err = refused(&["--pose-imgsz", "640"]);
    assert!(err.contains("--keypoints FILE.onnx"), "{err}");
    let err = refused(&["--keypoints", model, "--pose-imgsz", "0"]);
    assert!(err.contains("cannot run at 0 px"), "{err}");
    // Nothing was trained on the way.
    assert!(!dir.path().join("data").join("adapters").exists());
}
