//! The ONNX pose detector on Ultralytics' own exports, against Ultralytics'
//! own predictor: tiny YOLO11 and YOLO26 pose models trained on an `adapter
//! export` of the UR3 pair, exported fixed, dynamic, with NMS inside and at
//! opset 12, and the keypoints Ultralytics' predictor found on frames of
//! 384, 640, 1024 x 768 and 1280 x 720 px (`tests/data/ultralytics`, made by
//! `tests/peers/ultralytics_pose_reference.py`, which needs torch; see its
//! header to remake them).
#![cfg(feature = "onnx")]

use std::path::{Path, PathBuf};

use pa_adapter::pose::{OnnxPoseDetector, OpenSideFrom, PoseSettings};
use pa_adapter::KeypointDetector;
use pa_core::Image;
use serde_json::Value;

/// The UR3 pair's keypoints.
const KEYPOINTS: usize = 14;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/ultralytics")
}

fn reference() -> Value {
    serde_json::from_str(&std::fs::read_to_string(data().join("reference.json")).unwrap()).unwrap()
}

fn frame(file: &str) -> Image {
    let img = image::open(data().join(file)).unwrap().to_rgb8();
    Image {
        width: img.width(),
        height: img.height(),
        rgb: img.into_raw(),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

#[test]
fn every_export_form_loads_and_finds_what_ultralytics_finds() {
    let reference = reference();
    let models = reference["models"].as_object().unwrap();
    assert!(
        models.len() >= 9,
        "fixed, dynamic, nms, opset 12 and YOLO26 exports"
    );
    // Distances per frame size over every model, pixels.
    let mut by_size: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    let mut compared = 0;
    for (file, model) in models {
        let export = &model["export"];
        let dynamic = export["dynamic"].as_bool().unwrap_or(false);
        // Ultralytics' predictor runs a dynamic export at its own default
        // imgsz (640), not the export's; the reference was made so. Here an
        // open input runs at the export's imgsz unless a size is given.
        let settings = PoseSettings {
            open_input_px: dynamic.then_some(640),
            ..PoseSettings::default()
        };
        let det = OnnxPoseDetector::load(&data().join(file), KEYPOINTS, settings)
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(det.fixed_input_size().is_none(), dynamic, "{file}");
        // An export with NMS inside is read before its suppression (boxes as
        // corners) and suppressed here; YOLO26's end-to-end head (exported
        // with nms=False) ranks its own detections.
        let layout = det.head().unwrap().layout;
        let expected = match export["nms"].as_bool() {
            Some(false) => "EndToEnd",
            Some(true) => "Anchors { classes: 1, channels_first: true, corners: true }",
            None => "Anchors { classes: 1, channels_first: true, corners: false }",
        };
        assert_eq!(format!("{layout:?}"), expected, "{file}");
        for (name, want) in model["frames"].as_object().unwrap() {
            let image = frame(name);
            let got = det.detect(&image).unwrap();
            let size = name.rsplit('_').next().unwrap().trim_end_matches(".png");
            if want["detections"].as_u64().unwrap() == 0 {
                assert!(got.iter().all(Option::is_none), "{file} {name}: {got:?}");
                continue;
            }
            let want = want["keypoints"].as_array().unwrap();
            assert_eq!(got.len(), want.len());
            for (k, (g, w)) in got.iter().zip(want).enumerate() {
                match (g, w.as_array()) {
                    (Some(g), Some(w)) => {
                        let (x, y) = (w[0].as_f64().unwrap(), w[1].as_f64().unwrap());
                        let d = ((g[0] - x).powi(2) + (g[1] - y).powi(2)).sqrt();
                        by_size.entry(size.to_string()).or_default().push(d);
                        compared += 1;
                    }
                    (None, None) => {}
                    _ => panic!("{file} {name}: keypoint {k} is {g:?} here, {w} in Ultralytics"),
                }
            }
        }
    }
    assert!(compared > 100, "{compared} keypoints compared");
    eprintln!("frame size | keypoints | median px | max px");
    for (size, d) in &by_size {
        let max = d.iter().copied().fold(0.0, f64::max);
        let med = median(d.clone());
        eprintln!("{size} | {} | {med:.4} | {max:.4}", d.len());
        assert!(
            med <= 0.5 && max <= 2.0,
            "{size}: median {med} px, max {max} px"
        );
    }
    assert_eq!(by_size.len(), 4, "{:?}", by_size.keys());
}

#[test]
fn a_model_trained_for_another_robot_is_refused_when_it_loads() {
    for file in [
        "yolo11_fixed.onnx",
        "yolo11_dynamic.onnx",
        "yolo11_nms.onnx",
    ] {
        // The G1 has 16 keypoints; these models find the UR3 pair's 14.
        let err = OnnxPoseDetector::load(&data().join(file), 16, PoseSettings::default())
            .err()
            .unwrap_or_else(|| panic!("{file} loaded for 16 keypoints"))
            .to_string();
        assert!(
            err.contains(file) && err.contains("finds 14 keypoints") && err.contains("has 16"),
            "{err}"
        );
    }
}

#[test]
fn an_open_input_is_run_at_its_export_s_imgsz_unless_a_size_is_given() {
    // Exported (and trained) at imgsz 384: run at 384, the stride's padding
    // on the shorter side.
    let det = OnnxPoseDetector::load(
        &data().join("yolo11_dynamic.onnx"),
        KEYPOINTS,
        PoseSettings::default(),
    )
    .unwrap();
    assert_eq!(det.open_side(), Some((384, OpenSideFrom::Export)));
    assert_eq!(det.input_size_for((1280, 720)), (384, 224));
    assert_eq!(det.input_size_for((1024, 768)), (384, 288));
    assert_eq!(det.input_size_for((384, 384)), (384, 384));
    assert!(
        det.describe()
            .contains("open input run at 384 px (its export's imgsz)"),
        "{}",
        det.describe()
    );
    assert_eq!(
        det.describe_at([1280, 720]),
        "pose model yolo11_dynamic.onnx at 384x224 px"
    );
    // At its own size the dynamic export finds what the fixed one (the
    // same weights, exported at 384 x 384) found in Ultralytics.
    let reference = reference();
    let fixed_found = &reference["models"]["yolo11_fixed.onnx"]["frames"]["frame0_384x384.png"];
    let got = det.detect(&frame("frame0_384x384.png")).unwrap();
    let want = fixed_found["keypoints"].as_array().unwrap();
    assert_eq!(got.len(), want.len());
    let mut compared = 0;
    for (g, w) in got.iter().zip(want) {
        if let (Some(g), Some(w)) = (g, w.as_array()) {
            let d = ((g[0] - w[0].as_f64().unwrap()).powi(2)
                + (g[1] - w[1].as_f64().unwrap()).powi(2))
            .sqrt();
            assert!(d <= 2.0, "{g:?} vs {w:?}");
            compared += 1;
        }
    }
    assert!(compared >= KEYPOINTS / 2, "{got:?} vs {want:?}");

    // A size given wins: Ultralytics' predictor default, 640.
    let given = OnnxPoseDetector::load(
        &data().join("yolo11_dynamic.onnx"),
        KEYPOINTS,
        PoseSettings {
            open_input_px: Some(640),
            ..PoseSettings::default()
        },
    )
    .unwrap();
    assert_eq!(given.open_side(), Some((640, OpenSideFrom::Given)));
    assert_eq!(given.input_size_for((1280, 720)), (640, 384));
    assert_eq!(given.input_size_for((1024, 768)), (640, 480));
    assert_eq!(given.input_size_for((384, 384)), (640, 640));
    assert_eq!(
        given.describe_at([1280, 720]),
        "pose model yolo11_dynamic.onnx at 640x384 px"
    );

    // A fixed input keeps its size, whatever size is given.
    for settings in [
        PoseSettings::default(),
        PoseSettings {
            open_input_px: Some(640),
            ..PoseSettings::default()
        },
    ] {
        let fixed =
            OnnxPoseDetector::load(&data().join("yolo11_fixed.onnx"), KEYPOINTS, settings).unwrap();
        assert_eq!(fixed.open_side(), None);
        assert_eq!(fixed.input_size_for((1280, 720)), (384, 384));
        assert_eq!(
            fixed.describe_at([1280, 720]),
            "pose model yolo11_fixed.onnx at 384x384 px"
        );
    }
}

#[test]
fn a_pose_model_source_carries_the_size_to_its_detector_and_to_what_an_adapter_is_made_from() {
    use pa_adapter::cache::MadeFrom;
    use pa_adapter::source::KeypointSource;
    let e = pa_sim::ur3::embodiment();
    let at = |file: &str, open_input_px| KeypointSource::PoseModel {
        path: data().join(file),
        open_input_px,
    };
    let exported = at("yolo11_dynamic.onnx", None).detector(&e).unwrap();
    assert!(
        exported
            .describe()
            .contains("open input run at 384 px (its export's imgsz)"),
        "{}",
        exported.describe()
    );
    let given = at("yolo11_dynamic.onnx", Some(640)).detector(&e).unwrap();
    assert!(
        given
            .describe()
            .contains("open input run at 640 px (as given)"),
        "{}",
        given.describe()
    );
    assert_eq!(
        given.describe_at([1280, 720]),
        "pose model yolo11_dynamic.onnx at 640x384 px"
    );
    // A fixed input cannot run at another size: refused, naming its own.
    let err = at("yolo11_fixed.onnx", Some(640))
        .detector(&e)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("yolo11_fixed.onnx") && err.contains("fixed at 384 x 384 px"),
        "{err}"
    );
    assert!(at("yolo11_fixed.onnx", None).detector(&e).is_ok());
    // The size is part of what an adapter is made from.
    let options = pa_adapter::CollectOptions::default();
    let made = |source: &KeypointSource| MadeFrom::new(&e, &options, source);
    let (was, now) = (
        made(&at("yolo11_dynamic.onnx", None)),
        made(&at("yolo11_dynamic.onnx", Some(640))),
    );
    let changes = was.changes(&now);
    assert!(
        changes.len() == 1 && changes[0].contains("open input at 640 px"),
        "{changes:?}"
    );
    assert!(was
        .changes(&made(&at("yolo11_dynamic.onnx", None)))
        .is_empty());
}
