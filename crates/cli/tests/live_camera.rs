//! The whole loop on a UR3 pair (the fake controllers of `pa-testkit`,
//! which run the follower as its URScript says) seeing through a live RTSP
//! camera served by GStreamer's own RTSP server, with remote models (local
//! servers speaking OpenAI's and Replicate's APIs): the VLM is shown the
//! camera's frames, every frame the loop judged was captured after the
//! motion before it ended, and a stream that stops mid-motion ends the run
//! with exit 1 within 1 s, the camera named.
#![cfg(feature = "gstreamer")]

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use base64::Engine;
use common::{chat, imagined_mp4, replicate_serving};
use pa_testkit::peer::LinePeer;
use pa_testkit::ur_controller::{FakeUr, Faults};
use pa_testkit::FakeServer;
use serde_json::{json, Value};

const REPLICATE_KEY: &str = "r8_camera_test";

/// GStreamer's RTSP server with its test source (SMPTE bars, 320 x 240),
/// and its URL.
fn rtsp_camera() -> Option<(LinePeer, String)> {
    if !pa_testkit::python::python_at_runs(
        "/usr/bin/python3",
        pa_testkit::python::GST_RTSP_SERVER,
        "PHYSICAL_AGENT_REQUIRE_GSTREAMER",
        "apt install gir1.2-gst-rtsp-server-1.0 python3-gi",
    ) {
        return None;
    }
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/tests/peers/gst_camera_server.py");
    let mut c = Command::new("/usr/bin/python3");
    c.arg(script).args(["--rtsp", "--fps", "20"]);
    let peer = LinePeer::start(c);
    let url = peer.ready.strip_prefix("url ")?.to_string();
    Some((peer, url))
}

/// Every image a request to the VLM carried, decoded.
fn images_in(body: &Value) -> Vec<image::RgbImage> {
    let mut found = Vec::new();
    let mut stack = vec![body];
    while let Some(v) = stack.pop() {
        match v {
            Value::String(s) => {
                if let Some(b64) = s.strip_prefix("data:image/png;base64,") {
                    let bytes = base64::engine::general_purpose::STANDARD
                        .decode(b64)
                        .unwrap();
                    found.push(image::load_from_memory(&bytes).unwrap().to_rgb8());
                }
            }
            Value::Array(a) => stack.extend(a),
            Value::Object(o) => stack.extend(o.values()),
            _ => {}
        }
    }
    found
}

/// Whether `img` shows the test source's SMPTE bars (white first, blue
/// last), not the simulator's scene.
fn shows_the_bars(img: &image::RgbImage) -> bool {
    let (w, h) = img.dimensions();
    let [r, g, b] = img.get_pixel(w / 14, h / 4).0.map(i32::from);
    let white = r > 150 && (r - g).abs() < 25 && (r - b).abs() < 25;
    let [r, g, b] = img.get_pixel(13 * w / 14, h / 4).0.map(i32::from);
    white && b > 150 && r < 70 && g < 70
}

struct Rig {
    dir: tempfile::TempDir,
    fakes: Vec<FakeUr>,
    camera: LinePeer,
    vlm: FakeServer,
    _replicate: FakeServer,
    /// How many VLM requests carried frames, and how many of those frames
    /// were the camera's.
    seen: Arc<Mutex<(usize, usize)>>,
}

fn rig() -> Option<Rig> {
    let (camera, url) = rtsp_camera()?;
    let dir = tempfile::tempdir().unwrap();
    let e = pa_embodiment::shipped("ur3-bimanual").unwrap();
    let q = e.ready_joints();
    let fakes: Vec<FakeUr> = (0..2)
        .map(|a| {
            let o = e.arm_offset(a);
            FakeUr::start(std::array::from_fn(|k| q[o + k]), Faults::default())
        })
        .collect();
    let mut toml = String::new();
    for (a, arm) in ["left", "right"].iter().enumerate() {
        toml += &format!(
            "[arms.{arm}]\nrtde_port = {}\nscript_port = {}\n",
            fakes[a].rtde_port, fakes[a].script_port
        );
    }
    toml += &format!(
        "[cameras.front]\nsource = \"{}\"\nview = \"third-person\"\nsettle_s = 0.1\nstall_timeout_s = 0.4\n",
        url
    );
    std::fs::write(dir.path().join("ur.toml"), toml).unwrap();

    let (video, names) = imagined_mp4(dir.path());
    let plan = json!({"subtasks": names.iter().map(|n| json!({"name": n, "description": n})).collect::<Vec<_>>()});
    let seen = Arc::new(Mutex::new((0usize, 0usize)));
    let seen2 = seen.clone();
    let vlm = FakeServer::start(move |r, _| {
        let body = r.json();
        let images = images_in(&body);
        if !images.is_empty() {
            let mut s = seen2.lock().unwrap();
            s.0 += images.len();
            s.1 += images.iter().filter(|i| shows_the_bars(i)).count();
        }
        let text = body.to_string();
        if text.contains("Before:") {
            chat(r#"{"verdict": "continue", "reason": "the step is done"}"#)
        } else if text.contains("image-to-video") {
            chat(r#"{"prompt": "Static camera. The right arm moves its gripper to the red cube."}"#)
        } else {
            chat(&plan.to_string())
        }
    });
    let replicate = replicate_serving(video, REPLICATE_KEY);
    std::fs::write(
        dir.path().join("models.toml"),
        format!(
            "[reasoner]\nprovider = \"openai\"\nmodel = \"gpt-4o\"\nbase_url = \"{}/v1\"\napi_key_env = \"TEST_OPENAI_KEY\"\n\n[world_model]\nprovider = \"replicate\"\nbase_url = \"{}\"\napi_key_env = \"TEST_REPLICATE_KEY\"\n[world_model.video]\npoll_interval_s = 0.05\n",
            vlm.url(),
            replicate.url()
        ),
    )
    .unwrap();
    Some(Rig {
        dir,
        fakes,
        camera,
        vlm,
        _replicate: replicate,
        seen,
    })
}

impl Rig {
    fn command(&self) -> Command {
        let d = self.dir.path();
        let mut c = Command::new(env!("CARGO_BIN_EXE_physical-agent"));
        c.args(["run", "--task", "pick the cube", "--seed", "1"])
            .args(["--max-attempts", "2", "--adapter-samples", "400"])
            .args(["--robot", "ur-rtde://127.0.0.1,127.0.0.1", "--robot-config"])
            .arg(d.join("ur.toml"))
            .arg("--config")
            .arg(d.join("models.toml"))
            .arg("--data")
            .arg(d.join("data"))
            .arg("--out")
            .arg(d.join("runs"))
            .args(["--speed-scale", "1", "--no-confirm"])
            .env("TEST_OPENAI_KEY", "sk-camera-test")
            .env("TEST_REPLICATE_KEY", REPLICATE_KEY);
        c
    }

    fn run_folder(&self) -> PathBuf {
        std::fs::read_dir(self.dir.path().join("runs"))
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.is_dir())
            .unwrap()
    }
}

fn json_file(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn the_loop_picks_the_cube_judging_a_live_rtsp_camera_s_frames_captured_after_each_motion() {
    let Some(rig) = rig() else {
        return;
    };
    let out = rig.command().output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let run = rig.run_folder();
    let summary = json_file(&run.join("summary.json"));
    assert_eq!(summary["ending"], "plan_completed", "{summary}");
    let history = summary["history"].as_array().unwrap();
    assert!(history.iter().all(|s| s["executed"] == true), "{summary}");

    // Every frame the VLM was shown is the camera's, none the simulator's.
    let (frames, bars) = *rig.seen.lock().unwrap();
    assert!(frames >= 2 * history.len(), "{frames} frames shown");
    assert_eq!(bars, frames, "frames not from the camera");
    assert!(rig.vlm.requests().len() > 2 * history.len());

    // Each step's record: the camera's frames with their stamps; the one
    // judged after the motion was captured after its end and settle time.
    let mut motion_ends = 0;
    for step in history {
        let folder = run.join(step["folder"].as_str().unwrap());
        let shots = json_file(&folder.join("cameras.json"));
        let shots = shots.as_array().unwrap();
        let after = shots.iter().find(|s| s["moment"] == "after").unwrap();
        let fresh_after = after["fresh_after_ns"].as_i64().unwrap();
        let captured = after["captured_ns"].as_i64().unwrap();
        assert!(captured >= fresh_after, "{after}");
        assert!(after["latency_s"].as_f64().unwrap() < 0.5, "{after}");
        let hz = after["rate_hz"].as_f64().unwrap();
        assert!((5.0..=40.0).contains(&hz), "{hz} Hz");
        assert_eq!(after["camera"], "front");
        assert!(folder.join(after["file"].as_str().unwrap()).exists());
        let before = shots.iter().find(|s| s["moment"] == "before").unwrap();
        assert!(before["captured_ns"].as_i64().unwrap() < fresh_after);
        motion_ends += 1;
    }
    assert_eq!(motion_ends, history.len());
    let report = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(
        report.contains("the robot&#39;s camera front")
            || report.contains("the robot's camera front")
    );
}

/// Runs the task and, once the first motion is under way, sends the
/// camera server `command`: the run must end with exit 1 within 1 s, the
/// camera named.
fn a_camera_that_goes_mid_motion(command: &str) {
    let Some(mut rig) = rig() else {
        return;
    };
    let mut child = rig
        .command()
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first motion is under way, the stream stops.
    let started = Instant::now();
    while rig.fakes[0].state.lock().unwrap().following_cycles < 25 {
        assert!(
            started.elapsed() < Duration::from_secs(240),
            "no motion started"
        );
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            panic!("the run ended before moving ({status}): {err}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    rig.camera.send(command);
    let stopped = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            stopped.elapsed() < Duration::from_secs(10),
            "the run went on"
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    let took_s = stopped.elapsed().as_secs_f64();
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(took_s < 1.0, "exit {took_s:.2} s after the stream stopped");
    assert!(stderr.contains("camera front"), "{stderr}");
    let summary = json_file(&rig.run_folder().join("summary.json"));
    assert!(summary.to_string().contains("camera front"), "{summary}");
    eprintln!(
        "{command}: exit {took_s:.3} s after, saying: {}",
        stderr
            .lines()
            .rev()
            .find(|l| l.contains("camera front"))
            .unwrap_or_default()
    );
}

#[test]
fn a_camera_stream_that_stops_mid_motion_ends_the_run_with_exit_1_within_a_second() {
    a_camera_that_goes_mid_motion("stop");
}

#[test]
fn a_camera_stream_that_pauses_mid_motion_ends_the_run_with_exit_1_within_a_second() {
    a_camera_that_goes_mid_motion("pause");
}
