//! A robot the project has never seen, defined by two files only (a URDF
//! and an embodiment file written here): its data is collected, its adapter
//! trained, and a task run with it, all through the command line.

use crate::common;

use std::path::Path;
use std::process::Command;

use common::vendor_pair;

const URDF: &str = r#"<?xml version="1.0"?>
<!-- A small 6-DoF table-top arm: base yaw, three pitches, a roll and a yaw. -->
<robot name="tabletop_arm">
  <link name="world"/><link name="base"/><link name="shoulder"/><link name="upper_arm"/>
  <link name="forearm"/><link name="wrist"/><link name="wrist_roll"/><link name="flange"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/></joint>
  <joint name="base_yaw" type="revolute"><parent link="base"/><child link="shoulder"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="20" velocity="2"/></joint>
  <joint name="shoulder_pitch" type="revolute"><parent link="shoulder"/><child link="upper_arm"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="20" velocity="2"/></joint>
  <joint name="elbow_pitch" type="revolute"><parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.26" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="10" velocity="2"/></joint>
  <joint name="wrist_pitch" type="revolute"><parent link="forearm"/><child link="wrist"/>
    <origin xyz="0 0 0.24" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="3"/></joint>
  <joint name="wrist_roll" type="revolute"><parent link="wrist"/><child link="wrist_roll"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="3"/></joint>
  <joint name="wrist_yaw" type="revolute"><parent link="wrist_roll"/><child link="flange"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="5" velocity="3"/></joint>
</robot>
"#;

const EMBODIMENT: &str = r#"
name = "tabletop-arm"
description = "a single six-joint table-top arm with a parallel gripper"
urdf = "arm.urdf"
skeleton = [["base", "shoulder"], ["shoulder", "elbow"], ["elbow", "wrist"], ["wrist", "flange"], ["flange", "gripper"]]

[[arms]]
name = "right"
base_link = "base"
tip_link = "flange"
# Pointing down 16 cm over the table, 28 cm in front of the base.
ready_rad = [0.0, 0.228, 1.742, 1.172, 0.0, 0.0]
collection_half_range_rad = [0.8, 0.5, 0.6, 0.6, 0.5, 1.2]
acceleration_rad_s2 = 6.0
[arms.gripper]
joint = "gripper"
max_opening_m = 0.10
finger_length_m = 0.10
tcp_offset_m = 0.08
finger_thickness_m = 0.012
finger_width_m = 0.03
speed_m_per_s = 0.25

[[keypoints]]
name = "base"
link = "shoulder"
[[keypoints]]
name = "shoulder"
link = "upper_arm"
[[keypoints]]
name = "elbow"
link = "forearm"
[[keypoints]]
name = "wrist"
link = "wrist"
[[keypoints]]
name = "flange"
link = "flange"
[[keypoints]]
name = "gripper"
fingertip = "right"

[[cameras]]
view = "third-person"
width_px = 384
height_px = 384
horizontal_fov_deg = 58
eye_m = [0.95, 0.0, 0.62]
target_m = [0.18, 0.0, 0.16]
"#;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
}

fn succeeded(out: &std::process::Output) -> (String, String) {
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    (stdout, stderr)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `adapter collect` of 900 samples of the robot in `file` into `out`.
fn collect(file: &Path, out: &Path) {
    succeeded(
        &bin()
            .args(["adapter", "collect", "--embodiment"])
            .arg(file)
            .args(["--samples", "900", "--out"])
            .arg(out)
            .output()
            .unwrap(),
    );
}

/// `adapter train` on `collection` into `model`.
fn train(collection: &Path, model: &Path) {
    succeeded(
        &bin()
            .args(["adapter", "train", "--data"])
            .arg(collection)
            .arg("--out")
            .arg(model)
            .output()
            .unwrap(),
    );
}

/// `run --task pick_cube --seed 3` with the robot in `file`: standard
/// output and error.
fn pick_the_cube(file: &Path, data: &Path, runs: &Path) -> (String, String) {
    succeeded(
        &bin()
            .args([
                "run",
                "--task",
                "pick_cube",
                "--seed",
                "3",
                "--max-attempts",
                "4",
            ])
            .arg("--embodiment")
            .arg(file)
            .arg("--data")
            .arg(data)
            .arg("--out")
            .arg(runs)
            .output()
            .unwrap(),
    )
}

#[test]
fn a_robot_defined_only_by_files_collects_trains_and_runs_a_task() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("arm.urdf"), URDF).unwrap();
    let file = dir.path().join("arm.toml");
    std::fs::write(&file, EMBODIMENT).unwrap();
    let data = dir.path().join("data");

    // Collect and train, step by step, as the README tells a user to.
    let collection = dir.path().join("collection");
    collect(&file, &collection);
    let meta = json(&collection.join("collection.json"));
    assert_eq!(meta["embodiment"], "tabletop-arm");
    assert_eq!(meta["joints"].as_array().unwrap().len(), 7);
    let model = data.join("adapters/tabletop-arm/third-person");
    train(&collection, &model.join("model.json"));
    let metrics = json(&model.join("metrics.json"));
    let joints = metrics["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 7);
    // Even from 900 samples the arm joints are read to within a few tenths of a radian.
    let mae = metrics["mean_revolute_mae_rad"].as_f64().unwrap();
    assert!(mae < 0.3, "mean joint error {mae} rad");

    // Run a task with it: the trained adapter is found in the cache.
    let runs = dir.path().join("runs");
    let (stdout, stderr) = pick_the_cube(&file, &data, &runs);
    assert!(
        !stderr.contains("collecting"),
        "the cached adapter is used: {stderr}"
    );
    let folder = Path::new(stdout.lines().last().unwrap().trim()).to_path_buf();
    let summary = json(&folder.join("summary.json"));
    assert_eq!(summary["embodiment"], "tabletop-arm");
    assert!(summary["executions"].as_u64().unwrap() >= 1, "{summary}");
    // Everything here is seeded: this seed picks the cube within its attempts.
    assert_eq!(summary["success"], true, "{summary}");
    let config = json(&folder.join("config.json"));
    let names = config["joints"].as_array().unwrap();
    assert_eq!(names[0], "base_yaw");
    assert_eq!(names[6], "gripper");
    // The run was really carried out by this arm: the executed trajectory of
    // the first step is the arm's, and the prompt describes it.
    let step = folder.join(summary["history"][0]["folder"].as_str().unwrap());
    let trajectory = json(&step.join("trajectory.json"));
    let names = trajectory["conditioned"]["joint_names"].as_array().unwrap();
    assert_eq!(names.len(), 7);
    assert_eq!(names[1], "shoulder_pitch");
    let prompt = std::fs::read_to_string(step.join("prompt.txt")).unwrap();
    assert!(
        prompt.contains("single six-joint table-top arm"),
        "{prompt}"
    );
}

#[test]
fn a_pair_of_vendor_urdfs_unchanged_collects_trains_and_picks_the_cube() {
    let file = vendor_pair();
    // As loaded: the two copies under their prefixes, each at its mount,
    // the tool pointing down at the ready pose although the vendor's tool0
    // points its x axis along the tool.
    let e = pa_embodiment::load(&file).unwrap();
    let names = e.joint_names();
    assert_eq!(names.len(), 14);
    assert_eq!(
        (names[0].as_str(), names[7].as_str()),
        ("left_base_yaw", "right_base_yaw")
    );
    let q = e.ready_joints();
    for (arm, y) in [(0, 0.3), (1, -0.3)] {
        let base = e.arm_frames(arm, &q)[0].w_axis;
        assert!(
            (base.y - y).abs() < 1e-9,
            "arm {arm} stands at y = {}",
            base.y
        );
        let tool_z = e.tcp(arm, &q).z_axis;
        assert!(
            tool_z.z < -0.95,
            "arm {arm}'s tool points {tool_z:?} at the ready pose"
        );
        // The continuous base joint has the limits the file gives.
        let l = e.joint_limits()[e.arm_offset(arm)];
        assert_eq!((l.lower, l.upper, l.velocity), (-3.1, 3.1, 2.0));
    }

    let dir = tempfile::tempdir().unwrap();
    let (collection, data) = (dir.path().join("collection"), dir.path().join("data"));
    collect(&file, &collection);
    let model = data.join("adapters/vendor-pair/third-person/model.json");
    train(&collection, &model);
    let mae = json(&model.with_file_name("metrics.json"))["mean_revolute_mae_rad"]
        .as_f64()
        .unwrap();
    assert!(mae < 0.3, "mean joint error {mae} rad");
    let (stdout, stderr) = pick_the_cube(&file, &data, &dir.path().join("runs"));
    assert!(
        !stderr.contains("collecting"),
        "the adapter trained by hand is used: {stderr}"
    );
    let folder = Path::new(stdout.lines().last().unwrap().trim()).to_path_buf();
    let summary = json(&folder.join("summary.json"));
    assert_eq!(summary["embodiment"], "vendor-pair");
    // Seeded: this seed picks the cube within its attempts.
    assert_eq!(summary["success"], true, "{summary}");
}

#[test]
fn inspect_shows_what_the_file_makes_of_the_robot_and_solves_a_ready_pose() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("inspect");
    let (stdout, stderr) = succeeded(
        &bin()
            .args(["embodiment", "inspect"])
            .arg(vendor_pair())
            .arg("--out")
            .arg(&out)
            .args(["--ready-from", "0.3,0.3,0.15;0.3,-0.3,0.15"])
            .output()
            .unwrap(),
    );
    assert!(
        stdout.contains("vendor-pair: 14 joints, 2 arm(s), 12 keypoints"),
        "{stdout}"
    );
    assert!(stdout.contains("left_base_yaw"), "{stdout}");
    assert!(stdout.contains("grasps from above"), "{stdout}");
    assert!(!stderr.contains("warning"), "{stderr}");
    let report = json(&out.join("inspect.json"));
    assert_eq!(report["arms"][1]["grasps"], "from above");
    assert_eq!(report["views"][0]["in_view"].as_array().unwrap().len(), 12);
    let picture = image::open(out.join("third-person.png")).unwrap();
    assert_eq!((picture.width(), picture.height()), (384, 384));
    // The solved ready pose is printed to paste, and puts the tool there.
    let line = stdout
        .lines()
        .filter(|l| l.trim_start().starts_with("ready_rad = ["))
        .nth(1)
        .expect("a ready_rad line per arm");
    let values: Vec<f64> = line
        .split(['[', ']'])
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect();
    let e = pa_embodiment::load(&vendor_pair()).unwrap();
    let mut q = e.ready_joints();
    let o = e.arm_offset(1);
    q[o..o + 6].copy_from_slice(&values);
    let tcp = e.tcp(1, &q);
    let at = tcp.w_axis.truncate();
    assert!(
        (at - glam::DVec3::new(0.3, -0.3, 0.15)).length() < 2e-3,
        "{at:?}"
    );
    assert!(tcp.z_axis.z < -0.99);

    // The vendor's tool0 without the file's tool frame points along x:
    // inspect warns and says what to set.
    let bare = dir.path().join("bare.toml");
    let text = std::fs::read_to_string(vendor_pair())
        .unwrap()
        .replace("tool = { rpy_rad = [0.0, 1.5707963267948966, 0.0] }\n", "");
    std::fs::write(&bare, text).unwrap();
    std::fs::copy(
        vendor_pair().with_file_name("vendor_arm.urdf"),
        dir.path().join("vendor_arm.urdf"),
    )
    .unwrap();
    let (_, stderr) = succeeded(
        &bin()
            .args(["embodiment", "inspect"])
            .arg(&bare)
            .output()
            .unwrap(),
    );
    assert!(
        stderr.contains("warning: arm \"left\"") && stderr.contains("set `tool = {"),
        "{stderr}"
    );
}

/// A seven-joint arm whose link frames coincide in pairs, as a Panda's do
/// (`tests/data/panda`, from Franka's published kinematics): with keypoints
/// set off the coinciding frames and a camera that sees the arm's plane
/// obliquely, its adapter reads the joints better than the shipped UR3
/// pair's does at the same sample count, and it picks the cube.
#[test]
fn a_seven_joint_arm_whose_frames_coincide_in_pairs_picks_the_cube() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/panda/panda.toml");
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    for seed in ["1", "2", "3"] {
        let (stdout, _) = succeeded(
            &bin()
                .args(["run", "--task", "pick_cube", "--seed", seed])
                .args(["--adapter-samples", "2000", "--record", "minimal"])
                .arg("--embodiment")
                .arg(&file)
                .arg("--data")
                .arg(&data)
                .arg("--out")
                .arg(dir.path().join("runs"))
                .output()
                .unwrap(),
        );
        assert!(
            stdout.contains("pick_cube: success"),
            "seed {seed}: {stdout}"
        );
    }
    let metrics = json(&data.join("adapters/panda/third-person/metrics.json"));
    let mae = metrics["mean_revolute_mae_rad"].as_f64().unwrap();
    eprintln!("the 7-DoF arm's mean revolute joint error: {mae:.4} rad");
    // The UR3 pair's, by the same command at 2000 samples: 0.157 rad.
    assert!(mae < 1.5 * 0.157, "{mae} rad");
    assert!(mae < 0.1, "{mae} rad");
}
