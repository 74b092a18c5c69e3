//! `run --robot`: the whole loop with a real driver. The ROS 2 robot is a
//! fake ros2_control on a loopback DDS domain (`pa_testkit::ros2_control`);
//! the embedded stand-in models imagine in the simulated world, which runs
//! as the robot's twin.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use pa_testkit::ros2_control::{FakeRos2Control, IMAGE_TOPIC};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
}

fn ur3() -> pa_core::Embodiment {
    pa_embodiment::shipped("ur3-bimanual").unwrap()
}

/// The UR3 pair's arm joints at the ready pose, by the embodiment's names.
fn ready(e: &pa_core::Embodiment) -> BTreeMap<String, f64> {
    let q = e.ready_joints();
    let mut out = BTreeMap::new();
    for (a, arm) in e.arms.iter().enumerate() {
        for (k, j) in arm.joint_names.iter().enumerate() {
            out.insert(j.clone(), q[e.arm_offset(a) + k]);
        }
    }
    out
}

fn topics(e: &pa_core::Embodiment) -> Vec<String> {
    e.arms
        .iter()
        .map(|a| format!("/{}_joint_trajectory_controller/joint_trajectory", a.name))
        .collect()
}

fn settings_file(dir: &Path, domain: u16) -> std::path::PathBuf {
    let path = dir.join("ros2.toml");
    std::fs::write(
        &path,
        format!(
            "domain_id = {domain}\ninterface = \"127.0.0.1\"\ncontrol = \"topic\"\nimage_topic = \"{IMAGE_TOPIC}\"\n"
        ),
    )
    .unwrap();
    path
}

fn run(dir: &Path, config: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["run", "--task", "lift_ball", "--max-attempts", "3"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(dir.join("data"))
        .arg("--out")
        .arg(dir.join("runs"))
        .args(["--robot", "ros2", "--robot-config"])
        .arg(config)
        .args(if extra.contains(&"--confirm") {
            &[][..]
        } else {
            &["--no-confirm"][..]
        })
        .args(extra)
        .output()
        .unwrap()
}

fn run_folder(dir: &Path) -> std::path::PathBuf {
    std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn config_json(dir: &Path) -> serde_json::Value {
    json(&run_folder(dir).join("config.json"))
}

#[test]
fn the_loop_drives_a_ros2_robot_with_the_simulated_world_as_its_twin() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let fake = FakeRos2Control::start(61, topics(&e), ready(&e), None);
    let config = settings_file(dir.path(), 61);
    let out = run(dir.path(), &config, &["--speed-scale", "1"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = fake.received();
    // Every execution sent both arms their part, in order.
    assert!(
        got.len() >= 4 && got.len().is_multiple_of(2),
        "{} messages",
        got.len()
    );
    for pair in got.chunks(2) {
        assert!(pair[0].0.starts_with("/left_") && pair[1].0.starts_with("/right_"));
        assert_eq!(pair[0].1.joint_names.len(), 6);
        assert!(pair[0].1.points.len() > 10);
    }
    let executions = stdout.lines().filter(|l| l.starts_with("attempt")).count();
    assert_eq!(got.len(), 2 * executions, "{stdout}");
    let c = config_json(dir.path());
    let robot = c["robot"].as_str().unwrap();
    assert!(
        robot.contains("ROS 2 domain 61") && robot.contains("twin"),
        "{robot}"
    );
}

#[test]
fn a_controller_that_does_not_execute_ends_the_run_with_exit_1_not_success() {
    // Subscribed but inactive: the twin would have moved and been judged.
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let _fake = FakeRos2Control::start_with(64, topics(&e), ready(&e), None, true);
    let config = settings_file(dir.path(), 64);
    let out = run(dir.path(), &config, &["--speed-scale", "1"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{err}");
    assert!(
        err.contains("path deviation on the left arm")
            || err.contains("path deviation on the right arm"),
        "{err}"
    );
    assert!(!stdout.contains(": success after"), "{stdout}");
    let summary = json(&run_folder(dir.path()).join("summary.json"));
    assert_eq!(summary["success"], false);
}

#[test]
fn a_real_robot_run_without_a_terminal_asks_for_confirmation_or_refuses() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let config = settings_file(dir.path(), 65);
    // No terminal on standard input, no --no-confirm: refused before any work.
    let out = bin()
        .args([
            "run",
            "--task",
            "lift_ball",
            "--robot",
            "ros2",
            "--robot-config",
        ])
        .arg(&config)
        .arg("--data")
        .arg(dir.path().join("data"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("standard input is not a terminal") && err.contains("--no-confirm"),
        "{err}"
    );
    assert!(!dir.path().join("data").exists(), "no adapter was trained");
    // --confirm answers on standard input: each execution is asked first,
    // and an abort moves nothing.
    let fake = FakeRos2Control::start(65, topics(&e), ready(&e), None);
    let mut child = bin()
        .args(["run", "--task", "lift_ball", "--max-attempts", "3"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(dir.path().join("runs"))
        .args(["--robot", "ros2", "--robot-config"])
        .arg(&config)
        .arg("--confirm")
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child.stdin.take().unwrap().write_all(b"a\n").unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--- about to execute: attempt 1"), "{err}");
    assert!(
        fake.received().is_empty(),
        "something was sent after an abort"
    );
    let summary = json(&run_folder(dir.path()).join("summary.json"));
    assert_eq!(summary["ending"], "aborted");
    assert_eq!(summary["executions"], 0);
}

#[test]
fn a_robot_away_from_its_ready_pose_is_not_moved_and_the_summary_says_not_ready() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let mut joints = ready(&e);
    *joints.get_mut("left_elbow").unwrap() += 0.5;
    let fake = FakeRos2Control::start(66, topics(&e), joints, None);
    let config = settings_file(dir.path(), 66);
    let out = run(dir.path(), &config, &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("left_elbow") && err.contains("ready pose"),
        "{err}"
    );
    let summary = json(&run_folder(dir.path()).join("summary.json"));
    assert_eq!(summary["success"], false);
    assert_eq!(summary["executions"], 0);
    assert_eq!(summary["robot_failure"], "not_ready");
    assert!(fake.received().is_empty(), "nothing was sent");
}

#[test]
fn a_robot_that_stops_answering_ends_the_run_with_the_arms_held() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let fake = FakeRos2Control::start(62, topics(&e), ready(&e), Some(0.5));
    let config = settings_file(dir.path(), 62);
    let out = run(dir.path(), &config, &[]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("stale state") && err.contains("/joint_states"),
        "{err}"
    );
    // The run is a failure, with the motion that ran before the fault.
    let run = run_folder(dir.path());
    let summary = json(&run.join("summary.json"));
    assert_eq!(summary["success"], false);
    assert_eq!(summary["executions"], 1);
    let step = &summary["history"][0];
    assert_eq!(step["executed"], true);
    let executed = json(
        &run.join(step["folder"].as_str().unwrap())
            .join("executed.json"),
    );
    assert_eq!(executed["fault"]["kind"], "stale_state");
    assert!(!executed["executed"]["times_s"]
        .as_array()
        .unwrap()
        .is_empty());
    let page = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(
        page.contains("Execution stopped"),
        "the report shows the fault"
    );
    // The motion, then the hold, per arm.
    let got = fake.received_n(4);
    assert_eq!(got.len(), 4);
    assert!(got[2..].iter().all(|(_, m)| m.points.len() == 1));
    // What was recorded so far stays: the run folder and its configuration.
    assert_eq!(
        config_json(dir.path())["speed_scale"],
        0.25,
        "a quarter of the limits by default"
    );
}

#[test]
fn robot_flags_that_do_not_fit_are_refused() {
    // Refused before any work: nothing is trained into this folder.
    let data = tempfile::tempdir().unwrap();
    let bin = || {
        let mut c = bin();
        c.env("PHYSICAL_AGENT_DATA", data.path());
        c
    };
    let out = bin()
        .args(["run", "--task", "lift_ball", "--robot", "kuka"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected sim, ros2"));
    let out = bin()
        .args(["run", "--task", "lift_ball", "--dry-run"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("for a real robot"));
    let out = bin()
        .args(["run", "--task", "rlbench2", "--robot", "ros2", "--dry-run"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("one task at a time"));
    let out = bin()
        .args([
            "run",
            "--task",
            "lift_ball",
            "--robot",
            "ur-rtde://127.0.0.1,127.0.0.2",
            "--dry-run",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--camera PATH is needed"));
    let out = bin()
        .args(["run", "--task", "lift_ball", "--robot", "ros2", "--dry-run"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("the robot's settings name no camera"));
    // A camera for a view the embodiment does not have, one for another
    // view than the run's, and (in a build without the feature) a stream
    // only GStreamer reads: each refused before any work.
    let cameras = data.path().join("cameras.toml");
    for (table, says) in [
        (
            "[cameras.front]\nsource = \"frames/\"\nview = \"wrist\"\n",
            "view \"wrist\" is not one of",
        ),
        (
            "[cameras.front]\nsource = \"rtsp://127.0.0.1:9/cam\"\nview = \"egocentric\"\n",
            if cfg!(feature = "gstreamer") {
                "stands for view \"third-person\""
            } else {
                "--features gstreamer"
            },
        ),
    ] {
        std::fs::write(&cameras, table).unwrap();
        let out = bin()
            .args([
                "run",
                "--task",
                "lift_ball",
                "--robot",
                "ur-rtde://127.0.0.1,127.0.0.1",
                "--dry-run",
                "--robot-config",
            ])
            .arg(&cameras)
            .output()
            .unwrap();
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(says), "{stderr}");
    }
    std::fs::remove_file(&cameras).unwrap();
    assert_eq!(
        std::fs::read_dir(data.path()).unwrap().count(),
        0,
        "nothing was trained"
    );
}

#[test]
fn a_collection_is_recorded_on_a_ros2_robot_in_the_simulator_s_layout() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let fake = FakeRos2Control::start(63, topics(&e), ready(&e), None);
    let config = settings_file(dir.path(), 63);
    let data = dir.path().join("recorded");
    let out = bin()
        .args(["adapter", "collect", "--samples", "5", "--speed-scale", "1"])
        .args(["--robot", "ros2", "--robot-config"])
        .arg(&config)
        .arg("--out")
        .arg(&data)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("recorded 5 samples on ROS 2 domain 63"),
        "{stdout}"
    );
    // Five moves out and one back, two arms each.
    assert_eq!(fake.received_n(12).len(), 12);
    let frames = std::fs::read_dir(data.join("frames")).unwrap().count();
    assert_eq!(frames, 5);
    // Each row's keypoints are its measured joints projected through the camera.
    let (_, joints) =
        pa_adapter::collect::read_csv(&data.join("test.csv"), &e.joint_names()).unwrap();
    let truth = pa_adapter::evaluate::read_keypoints_csv(
        &data.join("test_keypoints.csv"),
        e.keypoints.len(),
    )
    .unwrap();
    assert_eq!(joints.len(), truth.len());
    let camera = e.camera_for("third-person").unwrap();
    for (q, kps) in joints.iter().zip(&truth) {
        let want = pa_adapter::collect::project_keypoints(&e, &e.place_camera(camera, q), q);
        for ((p, v), (w, wv)) in kps.iter().zip(&want) {
            assert_eq!(v, wv);
            if *v {
                assert!((p[0] - w[0]).abs() < 1e-3 && (p[1] - w[1]).abs() < 1e-3);
            }
        }
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("collection.json")).unwrap())
            .unwrap();
    assert_eq!(meta["recorded_on_robot"], true);
    assert_eq!(meta["samples"], 5);
}

/// `calibrate --robot ros2`: the fake ros2_control films the UR3 pair at its
/// joints of the moment from a camera 3 cm and 2 degrees off the file's
/// (the shipped embodiment file); calibration moves it through its poses
/// over ROS 2, takes a frame after each motion has ended, and finds that
/// camera again.
#[test]
fn a_camera_is_calibrated_on_a_ros2_robot() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let file_camera = e.camera_for("third-person").unwrap().clone();
    let mut truth = file_camera.clone();
    truth.camera.world_from_camera =
        glam::DMat4::from_translation(glam::DVec3::new(0.02, -0.02, 0.01))
            * file_camera.camera.world_from_camera
            * glam::DMat4::from_rotation_y(2f64.to_radians());
    let (seen_by, true_pose) = (e.clone(), truth.camera.world_from_camera);
    let camera: pa_testkit::ros2_control::FakeCamera = Box::new(move |q| {
        let mut joints = seen_by.ready_joints();
        for (k, name) in seen_by.joint_names().iter().enumerate() {
            if let Some(v) = q.get(name) {
                joints[k] = *v;
            }
        }
        let scene = pa_sim::scene::SceneState {
            gripper_closed: vec![false; seen_by.arms.len()],
            joints: joints.clone(),
            ..Default::default()
        };
        let placed = seen_by.place_camera(&truth, &joints);
        let frame = pa_sim::render::render(&seen_by, &scene, &placed, Default::default());
        (frame.width, frame.height, frame.rgb)
    });
    let _fake = FakeRos2Control::start_filming(66, topics(&e), ready(&e), camera);
    let config = settings_file(dir.path(), 66);
    let out = dir.path().join("calibrated.toml");
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../embodiment/robots/ur3-bimanual/embodiment.toml");
    let run = bin()
        .args(["calibrate", "--embodiment"])
        .arg(&file)
        .args([
            "--view",
            "third-person",
            "--poses",
            "10",
            "--speed-scale",
            "1",
        ])
        .args([
            "--keypoints",
            "markers",
            "--robot",
            "ros2",
            "--robot-config",
        ])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let fixed = pa_embodiment::load(&out).unwrap();
    let got = fixed
        .camera_for("third-person")
        .unwrap()
        .camera
        .world_from_camera;
    let position_error_m = (got.w_axis - true_pose.w_axis).truncate().length();
    let angle_error_deg = glam::DQuat::from_mat4(&got)
        .angle_between(glam::DQuat::from_mat4(&true_pose))
        .to_degrees();
    eprintln!(
        "on ROS 2: {:.2} mm and {:.3} degrees off: {stdout}",
        position_error_m * 1000.0,
        angle_error_deg
    );
    assert!(position_error_m < 0.005, "{position_error_m} m off");
    assert!(angle_error_deg < 0.3, "{angle_error_deg} degrees off");
    // Each frame shows the arm where its joints were read: with frames
    // taken up to 0.1 s before a motion had ended, 0.34 px here.
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("calibrated.calibration/calibration.json"))
            .unwrap(),
    )
    .unwrap();
    let rms_px = report["reprojection_rms_px"].as_f64().unwrap();
    assert!(rms_px < 0.25, "{rms_px} px RMS");
}

/// A still 8 x 6 grey frame for a driver's `--camera`, its path.
fn still_frame(dir: &Path) -> String {
    let frame = dir.join("frame.png");
    image::save_buffer(
        &frame,
        &[90u8; 8 * 6 * 3],
        8,
        6,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    frame.to_string_lossy().into_owned()
}

/// A Robotiq URCap stand-in (`pa-robots`' `tests/peers/robotiq_urcap.py`,
/// written from Robotiq's and UR's documents), with its port.
struct Robotiq {
    child: std::process::Child,
    port: u16,
}

impl Robotiq {
    fn start(args: &[&str]) -> Self {
        use std::io::BufRead;
        let script =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/tests/peers/robotiq_urcap.py");
        let mut child = Command::new("python3")
            .arg(script)
            .args(args)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("python3 runs the Robotiq stand-in");
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
        let port = line.trim().strip_prefix("port ").unwrap().parse().unwrap();
        Self { child, port }
    }
}

impl Drop for Robotiq {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn the_loop_picks_the_cube_with_a_ur3_pair_whose_robotiq_grippers_close_on_it() {
    use pa_testkit::ur_controller::{FakeUr, Faults};
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let q = e.ready_joints();
    let fakes: Vec<FakeUr> = (0..2)
        .map(|a| {
            let o = e.arm_offset(a);
            FakeUr::start(std::array::from_fn(|k| q[o + k]), Faults::default())
        })
        .collect();
    // The cube is 4 cm across.
    let grippers: Vec<Robotiq> = (0..2)
        .map(|_| Robotiq::start(&["--object-mm", "40", "--activation-s", "0.2"]))
        .collect();
    let mut toml = String::new();
    for (a, arm) in ["left", "right"].iter().enumerate() {
        toml += &format!(
            "[arms.{arm}]\nrtde_port = {}\nscript_port = {}\nstall_timeout_s = 0.3\n[arms.{arm}.robotiq]\nport = {}\n",
            fakes[a].rtde_port, fakes[a].script_port, grippers[a].port
        );
    }
    let config = dir.path().join("ur.toml");
    std::fs::write(&config, toml).unwrap();
    let (config, frame) = (
        config.to_string_lossy().into_owned(),
        still_frame(dir.path()),
    );
    let robot = [
        "--robot",
        "ur-rtde://127.0.0.1,127.0.0.1",
        "--robot-config",
        &config,
        "--camera",
        &frame,
    ];
    pick_and_find_a_held_grasp(dir.path(), &e, &robot, 3, 0.04);
    let c = config_json(dir.path());
    assert!(c["robot"].as_str().unwrap().contains("UR RTDE"), "{c}");
}

/// A peer process of `pa-robots`' tests (`tests/peers/NAME`), started
/// with `args` and `CYCLONEDDS_URI` on loopback, after `ready`; ended when
/// dropped. `first_line` goes to its standard input first.
struct Peer(std::process::Child);

impl Peer {
    fn start(name: &str, args: &[String], first_line: Option<String>) -> Self {
        use std::io::{BufRead, Write};
        let script = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../robots/tests/peers")
            .join(name);
        let mut child = Command::new("python3")
            .arg(script)
            .args(args)
            .env(
                "CYCLONEDDS_URI",
                "<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces></General></Domain></CycloneDDS>",
            )
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        if let Some(line) = first_line {
            writeln!(child.stdin.as_mut().unwrap(), "{line}").unwrap();
        }
        let mut ready = String::new();
        std::io::BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut ready)
            .unwrap();
        assert_eq!(ready.trim(), "ready", "{name}");
        Self(child)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Whether python3 loads `module` (the peers' DDS or SDK); a panic where
/// CI requires it (`require` set).
fn python_has(check: &[&str], require: &str) -> bool {
    let ok = Command::new("python3")
        .args(check)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok || std::env::var_os(require).is_none(),
        "{require} is set"
    );
    if !ok {
        eprintln!("skipped: python3 cannot run {check:?}");
    }
    ok
}

/// Runs `pick_cube` (at most `attempts`) on the real-robot flags `robot`, then finds a grasp in
/// the record that held the peers' object: the arm's gripper column in the
/// last executed row is about `held_m`.
fn pick_and_find_a_held_grasp(
    dir: &Path,
    e: &pa_core::Embodiment,
    robot: &[&str],
    attempts: usize,
    held_m: f64,
) -> String {
    let out = bin()
        .args(["run", "--task", "pick_cube", "--max-attempts"])
        .arg(attempts.to_string())
        .args(["--adapter-samples", "400", "--data"])
        .arg(dir.join("data"))
        .arg("--out")
        .arg(dir.join("runs"))
        .args(robot)
        .args(["--speed-scale", "1", "--no-confirm"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let run = run_folder(dir);
    let summary = json(&run.join("summary.json"));
    let mut held = false;
    for step in summary["history"].as_array().unwrap() {
        let Ok(text) = std::fs::read_to_string(
            run.join(step["folder"].as_str().unwrap())
                .join("executed.json"),
        ) else {
            continue;
        };
        let executed: serde_json::Value = serde_json::from_str(&text).unwrap();
        let events = executed["events"].as_array().unwrap();
        for a in 0..e.arms.len() {
            let name = &e.arms[a].name;
            if !events.iter().filter_map(|v| v.as_str()).any(|l| {
                l.starts_with(&format!("robot: the {name} gripper: close"))
                    && l.contains("holding an object")
            }) {
                continue;
            }
            held = true;
            let rows = executed["executed"]["positions"].as_array().unwrap();
            let opening = rows.last().unwrap()[e.gripper_index(a)].as_f64().unwrap();
            assert!(
                (opening - held_m).abs() < 0.01,
                "measured {opening} of {held_m}"
            );
        }
    }
    assert!(held, "no grasp held the object:\n{stdout}");
    eprintln!("{stdout}");
    stdout
}

#[test]
fn the_loop_picks_with_ros2_gripper_controllers_closing_on_the_object() {
    if !python_has(
        &["-c", "import cyclonedds.domain"],
        "PHYSICAL_AGENT_REQUIRE_CYCLONEDDS",
    ) {
        return;
    }
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let _fake = FakeRos2Control::start(64, topics(&e), ready(&e), None);
    let _grippers: Vec<Peer> = ["left", "right"]
        .iter()
        .map(|arm| {
            let args = [
                "64".to_string(),
                format!("/{arm}_gripper_controller/gripper_cmd"),
                format!("{arm}_finger_joint"),
                "--object-m".into(),
                "0.04".into(),
                "--speed-m-s".into(),
                "0.2".into(),
            ];
            Peer::start("gripper_cyclonedds.py", &args, None)
        })
        .collect();
    // The arms' controllers on the topic interface, the grippers on their
    // GripperCommand actions (Cyclone DDS's service pairing).
    let mut text = format!(
        "domain_id = 64\ninterface = \"127.0.0.1\"\ncontrol = \"topic\"\nrmw = \"cyclonedds\"\nimage_topic = \"{IMAGE_TOPIC}\"\n"
    );
    for arm in ["left", "right"] {
        text += &format!(
            "[[grippers]]\narm = \"{arm}\"\naction = \"/{arm}_gripper_controller/gripper_cmd\"\njoint = \"{arm}_finger_joint\"\nmax_opening_m = 0.085\n"
        );
    }
    let config = dir.path().join("ros2.toml");
    std::fs::write(&config, text).unwrap();
    let config = config.to_string_lossy().into_owned();
    pick_and_find_a_held_grasp(
        dir.path(),
        &e,
        &["--robot", "ros2", "--robot-config", &config],
        2,
        0.04,
    );
}

#[test]
fn the_loop_picks_with_a_g1_whose_dex3_hands_close_on_the_object() {
    let peer_check = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../robots/tests/peers/g1_unitree_sdk.py")
        .to_string_lossy()
        .into_owned();
    if !python_has(
        &[&peer_check, "--check"],
        "PHYSICAL_AGENT_REQUIRE_UNITREE_SDK",
    ) {
        return;
    }
    let e = pa_embodiment::shipped("g1").unwrap();
    let dir = tempfile::tempdir().unwrap();
    // The G1 at its ready pose, by vendor index, and both hands with an
    // object that stops the fingers half way.
    let names = e.joint_names();
    let q = e.ready_joints();
    let pose: serde_json::Map<String, serde_json::Value> = pa_robots::g1::VENDOR_ARM_SDK_NAMES
        .iter()
        .enumerate()
        .filter_map(|(k, v)| {
            let c = names.iter().position(|n| n == v)?;
            Some(((12 + k).to_string(), serde_json::json!(q[c])))
        })
        .collect();
    let _g1 = Peer::start(
        "g1_unitree_sdk.py",
        &["65".to_string()],
        Some(serde_json::Value::Object(pose).to_string()),
    );
    let _hands = Peer::start(
        "g1_dex3_sdk.py",
        &["65".to_string(), "--object-fraction".into(), "0.5".into()],
        None,
    );
    let config = dir.path().join("g1.toml");
    std::fs::write(
        &config,
        "domain_id = 65\ninterface = \"127.0.0.1\"\nramp_s = 0.2\nkp = 40.0\n[hands.left]\n[hands.right]\n",
    )
    .unwrap();
    let (config, frame) = (
        config.to_string_lossy().into_owned(),
        still_frame(dir.path()),
    );
    let max = e.arms[0].gripper.max_opening_m;
    pick_and_find_a_held_grasp(
        dir.path(),
        &e,
        &[
            "--embodiment",
            "g1",
            "--robot",
            "g1-dds",
            "--robot-config",
            &config,
            "--camera",
            &frame,
        ],
        // The small adapter's first two are refused by the verifier.
        4,
        max * (1.0 - 0.5 / 0.9),
    );
}
