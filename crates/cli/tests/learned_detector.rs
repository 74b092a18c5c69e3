//! `run --detector learned`: the loop on the simulator drawn without
//! markers, its keypoints found by a network trained here on first use and
//! cached beside the marker adapter.
#![cfg(feature = "learned-detector")]

use std::path::Path;
use std::process::{Command, Output};

use pa_core::Image;

fn run_learned(data: &Path, runs: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["run", "--task", "pick_cube", "--max-attempts", "1"])
        .args([
            "--detector",
            "learned",
            "--adapter-samples",
            "200",
            "--data",
        ])
        .arg(data)
        .arg("--out")
        .arg(runs)
        .output()
        .unwrap()
}

fn png(path: &Path) -> Image {
    let img = image::open(path).unwrap().to_rgb8();
    Image {
        width: img.width(),
        height: img.height(),
        rgb: img.into_raw(),
    }
}

#[test]
fn the_loop_runs_without_markers_on_a_network_it_trains_once() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let out = run_learned(&data, &dir.path().join("runs"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("collecting 200 samples without markers"),
        "{stderr}"
    );
    assert!(
        stderr.contains("held-out"),
        "the network's error is reported: {stderr}"
    );

    let cache = data.join("adapters/ur3-bimanual/third-person/learned");
    for file in [
        "collection/collection.json",
        "keypoint_net.json",
        "keypoint_net.safetensors",
        "model.json",
        "metrics.json",
    ] {
        assert!(cache.join(file).exists(), "{file} is cached");
    }
    let collection: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(cache.join("collection/collection.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(collection["markers"], false);

    let run = std::fs::read_dir(dir.path().join("runs"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    let detector = config["keypoint_detector"].as_str().unwrap();
    assert!(detector.contains("keypoint network"), "{detector}");
    assert!(
        config["adapter"]
            .as_str()
            .is_some_and(|a| a.contains("learned")),
        "the run names the marker-free adapter: {config}"
    );

    // The robot is drawn without markers: the marker detector, which finds
    // them in a marked frame, finds next to nothing here, while the
    // network's keypoints were recorded for the step.
    let step = std::fs::read_dir(run.join("attempt_01"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("keypoints.json").exists())
        .expect("a step with keypoints");
    let e = pa_sim::ur3::embodiment();
    let markers = pa_adapter::marker_detector(&e);
    let seen = markers.detect(&png(&step.join("before.png")));
    let marked = seen.iter().filter(|k| k.is_some()).count();
    assert!(
        marked <= 2,
        "{marked} markers found in a frame drawn without them"
    );
    let frames: Vec<Vec<Option<[f64; 2]>>> =
        serde_json::from_str(&std::fs::read_to_string(step.join("keypoints.json")).unwrap())
            .unwrap();
    let found: usize = frames
        .iter()
        .map(|k| k.iter().filter(|p| p.is_some()).count())
        .sum();
    assert!(
        found > frames.len() * e.keypoints.len() / 2,
        "the network finds most keypoints: {found} in {} frames",
        frames.len()
    );

    // The second run uses what the first one cached.
    let again = run_learned(&data, &dir.path().join("runs2"));
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{stderr}");
    assert!(
        !stderr.contains("collecting") && !stderr.contains("training"),
        "{stderr}"
    );
}
