//! Helpers shared by the command line's tests.
// Each test binary uses its own subset.
#![allow(dead_code)]

use std::path::Path;
use std::process::Output;

/// Standard output of a command that must have succeeded (else both
/// streams are shown).
pub fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `results.json` in `dir` without what differs between runs of the same
/// seeds: wall times and where each run folder is.
pub fn results(dir: &Path) -> Vec<serde_json::Value> {
    let v: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    v.into_iter()
        .map(|mut r| {
            let o = r.as_object_mut().unwrap();
            o.remove("wall_time_s");
            o.remove("run_dir");
            r
        })
        .collect()
}

/// A vendor's single-arm URDF used twice, as published
/// (`tests/data/vendor_pair`): the embodiment file.
pub fn vendor_pair() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/vendor_pair/pair.toml")
}

/// What the simulator itself would imagine for the first subtask of "pick
/// the cube" at seed 1: a real video for the mock to serve.
pub fn imagined_mp4(dir: &Path) -> (Vec<u8>, Vec<String>) {
    use pa_core::{Reasoner, Robot, VideoRequest, WorldModel};
    use pa_sim::render::RenderOptions;
    use pa_sim::{DemoNoise, ImaginationWorldModel, OracleReasoner, SimRobot, Task};
    let e = pa_sim::ur3::embodiment();
    let world = pa_sim::shared_world(e.clone(), Task::PickCube, 1);
    pa_sim::robot::lock(&world).unwrap().settle(30);
    let camera = pa_sim::ur3::third_person_camera();
    let mut robot = SimRobot::new(world.clone(), camera.clone(), RenderOptions::default());
    let now = robot.observe().unwrap();
    let plan = OracleReasoner::new(world.clone())
        .plan(Task::PickCube.instruction(), &now)
        .unwrap();
    let mut imagination = ImaginationWorldModel::new(world, camera, DemoNoise { level: 0.0 });
    let video = imagination
        .generate(&VideoRequest {
            prompt: String::new(),
            subtask: plan.subtasks[0].clone(),
            first_frame: now.image,
            seed: 1,
            after: None,
        })
        .unwrap();
    let path = dir.join("served.mp4");
    pa_video::write_mp4(&video, &path).unwrap();
    let names = plan.subtasks.iter().map(|s| s.name.clone()).collect();
    (std::fs::read(path).unwrap(), names)
}

/// An OpenAI chat completion answering `text`.
pub fn chat(text: &str) -> pa_testkit::Reply {
    pa_testkit::Reply::json(
        200,
        serde_json::json!({"choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}]}),
    )
}

/// A Replicate stand-in serving `video` for every prediction (created,
/// then succeeded at the first poll), checking each creation carries
/// `key` and a PNG first frame.
pub fn replicate_serving(video: Vec<u8>, key: &'static str) -> pa_testkit::FakeServer {
    use pa_testkit::Reply;
    use serde_json::json;
    let base = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let b2 = base.clone();
    let replicate = pa_testkit::FakeServer::start(move |r, i| {
        let url = b2.lock().unwrap().clone();
        match (r.method.as_str(), r.route()) {
            ("POST", "/v1/models/wan-video/wan-2.2-i2v-fast/predictions") => {
                assert_eq!(
                    r.header("authorization"),
                    Some(format!("Bearer {key}").as_str())
                );
                assert!(r.json()["input"]["image"]
                    .as_str()
                    .unwrap()
                    .starts_with("data:image/png;base64,"));
                Reply::json(
                    201,
                    json!({"id": format!("p{i}"), "status": "starting", "urls": {"get": format!("{url}/v1/predictions/p{i}"), "cancel": format!("{url}/v1/predictions/p{i}/cancel")}}),
                )
            }
            ("GET", p) if p.starts_with("/v1/predictions/") => Reply::json(
                200,
                json!({"id": p.rsplit('/').next(), "status": "succeeded", "output": format!("{url}/files/video.mp4")}),
            ),
            ("GET", "/files/video.mp4") => Reply::bytes(200, "video/mp4", video.clone()),
            _ => Reply::json(404, json!({"detail": "Not found."})),
        }
    });
    *base.lock().unwrap() = replicate.url();
    replicate
}
