//! The ROS 2 driver's default interface, `FollowJointTrajectory` goals,
//! against controllers that are not ours: joint_trajectory_controller
//! stand-ins (`peers/jtc.py`, one process per arm, each publishing its arm's
//! joint states) on two vendors' DDS: Eclipse Cyclone DDS through its own
//! Python binding with rmw_cyclonedds's service conventions
//! (`peers/jtc_cyclonedds.py`), and eProsima Fast DDS (Debian's
//! libfastrtps-dev, through `peers/fastdds_bridge.cpp`, built here with g++)
//! with rmw_fastrtps's (`peers/jtc_fastdds.py`). Each follows a goal, rejects
//! goals as an inactive controller does, or aborts one with
//! PATH_TOLERANCE_VIOLATED. Both run on their vendors' default discovery
//! settings, on the loopback interface only (which has no multicast flag).
//!
//! Needs `python3` with `cyclonedds` (`pip install cyclonedds`), and for Fast
//! DDS `g++` and `libfastrtps-dev`; without them the tests say so and pass,
//! unless `PHYSICAL_AGENT_REQUIRE_CYCLONEDDS` or
//! `PHYSICAL_AGENT_REQUIRE_FASTDDS` is set (CI sets them once the installs
//! worked).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use pa_core::{Cancel, FaultKind, Robot};
use pa_robots::dds::DdsNetwork;
use pa_robots::ros2::gripper::{GripperInterface, Ros2GripperSettings};
use pa_robots::ros2::{ControlInterface, Rmw, Ros2Robot, Ros2Settings};

use crate::common;
use common::smooth_move;

fn ur3() -> pa_core::Embodiment {
    pa_embodiment::shipped("ur3-bimanual").unwrap()
}

/// Whose DDS the controllers run on.
#[derive(Clone, Copy, Debug)]
enum Vendor {
    Cyclone,
    Fastdds,
}

impl Vendor {
    fn rmw(self) -> Rmw {
        match self {
            Self::Cyclone => Rmw::Cyclonedds,
            Self::Fastdds => Rmw::Fastrtps,
        }
    }

    fn script(self) -> &'static str {
        match self {
            Self::Cyclone => "jtc_cyclonedds.py",
            Self::Fastdds => "jtc_fastdds.py",
        }
    }
}

fn peers_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers")
}

/// Whether python3 can load Cyclone DDS's binding (every peer serialises
/// its messages with it); panics where CI requires it.
fn python_peer_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import cyclonedds.domain"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("PHYSICAL_AGENT_REQUIRE_CYCLONEDDS").is_none(),
            "python3 with cyclonedds is required here"
        );
        eprintln!("skipped: no python3 with cyclonedds (pip install cyclonedds)");
    }
    ok
}

/// The Fast DDS bridge, built once per test run; `None` (the test then
/// skips) where g++ or Fast DDS is missing, a panic where CI requires them.
fn fastdds_bridge() -> Option<&'static Path> {
    static BRIDGE: OnceLock<Option<PathBuf>> = OnceLock::new();
    BRIDGE
        .get_or_init(|| {
            let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fastdds_bridge");
            let built = Command::new("g++")
                .args(["-std=c++17", "-O1", "-o"])
                .arg(&out)
                .arg(peers_dir().join("fastdds_bridge.cpp"))
                .args(["-lfastrtps", "-lfastcdr"])
                .output();
            match built {
                Ok(o) if o.status.success() => Some(out),
                other => {
                    let why = match other {
                        Ok(o) => String::from_utf8_lossy(&o.stderr).into_owned(),
                        Err(e) => e.to_string(),
                    };
                    assert!(
                        std::env::var_os("PHYSICAL_AGENT_REQUIRE_FASTDDS").is_none(),
                        "the Fast DDS bridge must build here: {why}"
                    );
                    eprintln!("skipped: the Fast DDS bridge did not build (g++ and libfastrtps-dev?): {why}");
                    None
                }
            }
        })
        .as_deref()
}

/// Whether the peers of `vendor` can run here.
fn peer_available(vendor: Vendor) -> bool {
    python_peer_available()
        && match vendor {
            Vendor::Cyclone => true,
            Vendor::Fastdds => fastdds_bridge().is_some(),
        }
}

/// One arm's controller process.
struct Peer {
    child: Child,
    record: PathBuf,
}

impl Peer {
    fn start(
        dir: &Path,
        vendor: Vendor,
        domain: u16,
        e: &pa_core::Embodiment,
        arm: usize,
        mode: &str,
    ) -> Self {
        let a = &e.arms[arm];
        let ready = e.ready_joints();
        let o = e.arm_offset(arm);
        let joints: Vec<String> = a
            .joint_names
            .iter()
            .enumerate()
            .map(|(k, j)| format!("{j}={}", ready[o + k]))
            .collect();
        let record = dir.join(format!("{}.json", a.name));
        let mut command = Command::new("python3");
        command
            .arg(peers_dir().join(vendor.script()))
            .arg(domain.to_string())
            .arg(format!(
                "/{}_joint_trajectory_controller/follow_joint_trajectory",
                a.name
            ))
            .args(&joints)
            .args(["--mode", mode, "--record"])
            .arg(&record)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped());
        match vendor {
            // Cyclone on the loopback interface only, as the driver is, with
            // its default discovery settings otherwise.
            Vendor::Cyclone => command.env("CYCLONEDDS_URI", common::CYCLONE_ON_LOOPBACK),
            Vendor::Fastdds => command.env("FASTDDS_BRIDGE", fastdds_bridge().unwrap()),
        };
        let mut child = command.spawn().unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert_eq!(line.trim(), "ready");
        Self { child, record }
    }

    /// Ends the process; what it received.
    fn finish(mut self) -> serde_json::Value {
        drop(self.child.stdin.take());
        self.child.wait().unwrap();
        serde_json::from_str(&std::fs::read_to_string(&self.record).unwrap()).unwrap()
    }
}

impl Drop for Peer {
    /// Ends the process before the test's folder goes, where `finish`
    /// did not.
    fn drop(&mut self) {
        drop(self.child.stdin.take());
        let _ = self.child.wait();
    }
}

fn settings(vendor: Vendor, domain: u16, e: &pa_core::Embodiment) -> Ros2Settings {
    let mut s = Ros2Settings::for_embodiment(e);
    s.network = DdsNetwork::loopback(domain);
    s.control = ControlInterface::Action;
    s.rmw = vendor.rmw();
    s.connect_timeout_s = 15.0;
    s
}

fn rig(vendor: Vendor, domain: u16, modes: [&str; 2]) -> (tempfile::TempDir, Vec<Peer>, Ros2Robot) {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let peers: Vec<Peer> = (0..2)
        .map(|a| Peer::start(dir.path(), vendor, domain, &e, a, modes[a]))
        .collect();
    let cam = dir.path().join("frame.png");
    image::save_buffer(
        &cam,
        &[90u8; 4 * 3 * 3],
        4,
        3,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    let started = Instant::now();
    let camera = pa_robots::camera::Cameras::files(&cam, "third-person").unwrap();
    let robot = Ros2Robot::connect(
        &e,
        settings(vendor, domain, &e),
        camera,
        0.25,
        Cancel::new(),
    )
    .unwrap();
    let took = started.elapsed();
    eprintln!(
        "connected to two {vendor:?} action servers in {:.2} s",
        took.as_secs_f64()
    );
    // Discovery does not wait for the peers' periodic announcements
    // (Cyclone's come every 8 s, Fast DDS's every 3 s): 0.44 s here with
    // Cyclone, 0.44-1.3 s with Fast DDS, the 0.3 s settle included.
    let bound_s = match vendor {
        Vendor::Cyclone => 2.0,
        Vendor::Fastdds => 3.0,
    };
    assert!(
        took.as_secs_f64() < bound_s,
        "discovery took {:.2} s",
        took.as_secs_f64()
    );
    (dir, peers, robot)
}

fn goals_are_accepted_followed_and_succeed(vendor: Vendor, domain: u16) {
    if !peer_available(vendor) {
        return;
    }
    let e = ur3();
    let (_dir, peers, mut robot) = rig(vendor, domain, ["active", "active"]);
    let q = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&e, &q, 0.1, 1.0);
    let report = robot.execute(&t).unwrap();
    assert_eq!(report.fault, None);
    let end = t.positions.last().unwrap();
    let measured = report.executed.positions.last().unwrap();
    for (k, name) in e.joint_names().iter().enumerate() {
        if !name.ends_with("gripper") {
            assert!((measured[k] - end[k]).abs() <= 0.03, "{name}");
        }
    }
    let mut stamps = Vec::new();
    for (a, peer) in peers.into_iter().enumerate() {
        let got = peer.finish();
        let goals = got["goals"].as_array().unwrap();
        assert_eq!(goals.len(), 1, "{got}");
        let g = &goals[0];
        // Stamped to start after it arrived.
        let stamp = g["start_stamp_s"].as_f64().unwrap();
        assert!(stamp > g["received_s"].as_f64().unwrap(), "{g}");
        stamps.push(stamp);
        assert_eq!(g["joint_names"].as_array().unwrap().len(), 6);
        assert!((g["duration_s"].as_f64().unwrap() - 1.0).abs() < 1e-6);
        let o = e.arm_offset(a);
        for k in 0..6 {
            let sent = g["last_positions"][k].as_f64().unwrap();
            assert!((sent - end[o + k]).abs() < 1e-9);
        }
        // The monitor's tolerances went with the goal.
        let j = &e.arms[a].joint_names[0];
        assert_eq!(g["path_tolerance"][j].as_f64(), Some(0.1));
        assert_eq!(g["goal_tolerance"][j].as_f64(), Some(0.03));
        assert_eq!(g["goal_time_tolerance_s"].as_f64(), Some(0.5));
        assert_eq!(got["results_requested"].as_u64(), Some(1));
        assert_eq!(got["cancels"].as_u64(), Some(0));
    }
    // Both arms start together: one start stamp in both goals.
    let skew_s = (stamps[0] - stamps[1]).abs();
    eprintln!(
        "ROS 2 start skew in the goals' stamps: {:.3} ms",
        skew_s * 1e3
    );
    assert!(skew_s < 0.005, "{skew_s} s");
    assert!(report
        .events
        .iter()
        .any(|l| l.starts_with("every controller's trajectory starts at one stamp")));
}

fn a_rejected_goal_is_a_fault_that_names_the_arm_and_the_other_is_cancelled(
    vendor: Vendor,
    domain: u16,
) {
    if !peer_available(vendor) {
        return;
    }
    let e = ur3();
    // The left controller is active, the right one inactive.
    let (_dir, peers, mut robot) = rig(vendor, domain, ["active", "inactive"]);
    let q = robot.observe().unwrap().joints.positions;
    let started = Instant::now();
    let err = robot.execute(&smooth_move(&e, &q, 0.1, 1.0)).unwrap_err();
    let took = started.elapsed();
    let pa_core::Error::Execution(report) = err else {
        panic!("not an execution failure: {err}");
    };
    let f = report.fault.unwrap();
    assert_eq!(f.kind, FaultKind::Rejected);
    assert_eq!(f.arm.as_deref(), Some("right"));
    assert!(f
        .to_string()
        .contains("right_joint_trajectory_controller/follow_joint_trajectory"));
    eprintln!(
        "a rejected goal stopped the motion {:.0} ms after it was sent",
        took.as_secs_f64() * 1e3
    );
    assert!(took < Duration::from_secs(1));
    let mut records = peers.into_iter().map(Peer::finish);
    let left = records.next().unwrap();
    assert_eq!(
        left["cancels"].as_u64(),
        Some(1),
        "the accepted goal was cancelled"
    );
    let right = records.next().unwrap();
    assert_eq!(right["rejected"].as_u64(), Some(1));
}

fn an_aborted_goal_ends_the_motion_with_the_controllers_error(vendor: Vendor, domain: u16) {
    if !peer_available(vendor) {
        return;
    }
    let e = ur3();
    let (_dir, peers, mut robot) = rig(vendor, domain, ["abort", "active"]);
    let q = robot.observe().unwrap().joints.positions;
    let err = robot.execute(&smooth_move(&e, &q, 0.05, 2.0)).unwrap_err();
    let pa_core::Error::Execution(report) = err else {
        panic!("not an execution failure: {err}");
    };
    let f = report.fault.unwrap();
    assert_eq!(f.kind, FaultKind::PathDeviation, "{f}");
    assert_eq!(f.arm.as_deref(), Some("left"));
    assert!(f.to_string().contains("path tolerance violated"), "{f}");
    let mut records = peers.into_iter().map(Peer::finish);
    records.next();
    let right = records.next().unwrap();
    assert_eq!(
        right["cancels"].as_u64(),
        Some(1),
        "the other arm was stopped"
    );
}

#[test]
fn cyclone_goals_are_accepted_followed_and_succeed() {
    goals_are_accepted_followed_and_succeed(Vendor::Cyclone, 71);
}

#[test]
fn cyclone_a_rejected_goal_names_the_arm() {
    a_rejected_goal_is_a_fault_that_names_the_arm_and_the_other_is_cancelled(Vendor::Cyclone, 72);
}

#[test]
fn cyclone_an_aborted_goal_ends_the_motion() {
    an_aborted_goal_ends_the_motion_with_the_controllers_error(Vendor::Cyclone, 73);
}

#[test]
fn fastdds_goals_are_accepted_followed_and_succeed() {
    goals_are_accepted_followed_and_succeed(Vendor::Fastdds, 74);
}

#[test]
fn fastdds_a_rejected_goal_names_the_arm() {
    a_rejected_goal_is_a_fault_that_names_the_arm_and_the_other_is_cancelled(Vendor::Fastdds, 75);
}

#[test]
fn fastdds_an_aborted_goal_ends_the_motion() {
    an_aborted_goal_ends_the_motion_with_the_controllers_error(Vendor::Fastdds, 76);
}

/// A gripper_action_controller stand-in for one arm (`peers/gripper_cyclonedds.py`).
struct GripperPeer {
    child: Child,
    record: PathBuf,
}

impl GripperPeer {
    fn start(dir: &Path, domain: u16, arm: &str, args: &[&str]) -> Self {
        let record = dir.join(format!("{arm}_gripper.json"));
        let mut child = Command::new("python3")
            .arg(peers_dir().join("gripper_cyclonedds.py"))
            .arg(domain.to_string())
            .arg(format!("/{arm}_gripper_controller/gripper_cmd"))
            .arg(format!("{arm}_finger_joint"))
            .args(["--speed-m-s", "0.2", "--record"])
            .arg(&record)
            .args(args)
            .env("CYCLONEDDS_URI", common::CYCLONE_ON_LOOPBACK)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert_eq!(line.trim(), "ready");
        Self { child, record }
    }

    fn finish(mut self) -> serde_json::Value {
        drop(self.child.stdin.take());
        self.child.wait().unwrap();
        serde_json::from_str(&std::fs::read_to_string(&self.record).unwrap()).unwrap()
    }
}

impl Drop for GripperPeer {
    fn drop(&mut self) {
        drop(self.child.stdin.take());
        let _ = self.child.wait();
    }
}

/// Both arms' controllers and grippers on Cyclone DDS (the left gripper
/// started with `left`), and the driver.
fn gripper_rig(
    domain: u16,
    left: &[&str],
) -> (tempfile::TempDir, Vec<Peer>, Vec<GripperPeer>, Ros2Robot) {
    gripper_rig_on(domain, left, GripperInterface::GripperCommand)
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// [`gripper_rig`], the grippers serving `interface`.
fn gripper_rig_on(
    domain: u16,
    left: &[&str],
    interface: GripperInterface,
) -> (tempfile::TempDir, Vec<Peer>, Vec<GripperPeer>, Ros2Robot) {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let peers: Vec<Peer> = (0..2)
        .map(|a| Peer::start(dir.path(), Vendor::Cyclone, domain, &e, a, "active"))
        .collect();
    let parallel = interface == GripperInterface::ParallelGripperCommand;
    let with_mode = |args: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = args.iter().map(|a| a.to_string()).collect();
        if parallel {
            v.push("--parallel".into());
        }
        v
    };
    let (left, right) = (with_mode(left), with_mode(&["--object-m", "0.04"]));
    let grippers = vec![
        GripperPeer::start(dir.path(), domain, "left", &strs(&left)),
        GripperPeer::start(dir.path(), domain, "right", &strs(&right)),
    ];
    let mut s = settings(Vendor::Cyclone, domain, &e);
    s.grippers = ["left", "right"]
        .iter()
        .map(|arm| Ros2GripperSettings {
            arm: arm.to_string(),
            interface,
            action: format!("/{arm}_gripper_controller/gripper_cmd"),
            joint: format!("{arm}_finger_joint"),
            closed_position: 0.0,
            open_position: None,
            max_opening_m: 0.085,
            empty_below_m: 0.003,
            max_effort: 20.0,
            state_timeout_s: 0.25,
        })
        .collect();
    let cam = dir.path().join("frame.png");
    image::save_buffer(
        &cam,
        &[90u8; 4 * 3 * 3],
        4,
        3,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    let camera = pa_robots::camera::Cameras::files(&cam, "third-person").unwrap();
    let robot = Ros2Robot::connect(&e, s, camera, 0.25, Cancel::new()).unwrap();
    (dir, peers, grippers, robot)
}

/// The arms move while both grippers, open, are told to close at 40% of
/// the motion: a pick's grasp.
fn grasp(e: &pa_core::Embodiment, start: &[f64]) -> pa_core::Trajectory {
    common::closing_at(e, smooth_move(e, start, 0.05, 1.0), 0.10, 0.4)
}

#[test]
fn cyclone_both_grippers_close_on_the_cube_through_gripper_command() {
    both_grippers_close_on_the_cube(77, GripperInterface::GripperCommand);
}

#[test]
fn cyclone_both_grippers_close_on_the_cube_through_parallel_gripper_command() {
    both_grippers_close_on_the_cube(81, GripperInterface::ParallelGripperCommand);
}

fn both_grippers_close_on_the_cube(domain: u16, interface: GripperInterface) {
    if !python_peer_available() {
        return;
    }
    let e = ur3();
    let (_dir, _peers, grippers, mut robot) =
        gripper_rig_on(domain, &["--object-m", "0.04"], interface);
    let now = robot.observe().unwrap().joints.positions;
    let t = grasp(&e, &now);
    let report = robot.execute(&t).unwrap();
    assert_eq!(report.fault, None, "{:#?}", report.events);
    let last = report.executed.positions.last().unwrap();
    for a in 0..2 {
        let k = e.gripper_index(a);
        assert_eq!(t.positions.last().unwrap()[k], 0.0, "commanded closed");
        assert!((last[k] - 0.04).abs() < 0.002, "measured {}", last[k]);
        let name = &e.arms[a].name;
        assert!(
            report
                .events
                .iter()
                .any(|l| l.starts_with(&format!("the {name} gripper: close"))
                    && l.contains("holding an object at 0.04")),
            "{:#?}",
            report.events
        );
    }
    for g in grippers {
        let seen = g.finish();
        let goals = seen["goals"].as_array().unwrap();
        assert_eq!(goals.len(), 1, "one close: {seen}");
        assert_eq!(goals[0]["position"].as_f64(), Some(0.0));
        assert_eq!(goals[0]["max_effort"].as_f64(), Some(20.0));
        let results = seen["results"].as_array().unwrap();
        assert_eq!(results[0]["stalled"].as_bool(), Some(true), "{seen}");
        assert_eq!(results[0]["reached_goal"].as_bool(), Some(false));
    }
}

/// The grasp with the left gripper started with `left`: the fault and how
/// long after the close was sent it came.
fn left_gripper_fault(domain: u16, left: &[&str]) -> (pa_core::ExecutionFault, f64) {
    let e = ur3();
    let (_dir, _peers, _grippers, mut robot) = gripper_rig(domain, left);
    let now = robot.observe().unwrap().joints.positions;
    common::fault_after_close(robot.execute(&grasp(&e, &now)))
}

#[test]
fn cyclone_a_jammed_gripper_is_a_stall_named_within_a_second() {
    if !python_peer_available() {
        return;
    }
    let (fault, after_s) = left_gripper_fault(78, &["--stall"]);
    assert_eq!(fault.kind, FaultKind::GripperStalled);
    assert_eq!(fault.arm.as_deref(), Some("left"));
    assert!(
        fault
            .to_string()
            .contains("left_gripper_controller/gripper_cmd"),
        "{fault}"
    );
    assert!(after_s < 1.0, "{after_s} s");
}

#[test]
fn cyclone_a_grasp_on_nothing_is_a_missed_grasp() {
    if !python_peer_available() {
        return;
    }
    let (fault, _) = left_gripper_fault(79, &[]);
    assert_eq!(fault.kind, FaultKind::GraspMissed, "{fault}");
    assert_eq!(fault.arm.as_deref(), Some("left"));
}

#[test]
fn cyclone_a_gripper_controller_that_stops_answering_is_named_within_a_second() {
    if !python_peer_available() {
        return;
    }
    let (fault, after_s) =
        left_gripper_fault(80, &["--object-m", "0.04", "--silent-after-goals", "1"]);
    assert_eq!(fault.kind, FaultKind::StaleState, "{fault}");
    assert_eq!(fault.arm.as_deref(), Some("left"));
    assert!(after_s < 1.0, "{after_s} s");
}

#[test]
fn cyclone_a_gripper_controller_that_rejects_the_goal_is_named_at_once() {
    if !python_peer_available() {
        return;
    }
    let (fault, after_s) = left_gripper_fault(82, &["--inactive"]);
    assert_eq!(fault.kind, FaultKind::GripperStalled, "{fault}");
    assert!(fault.message.contains("rejected the goal"), "{fault}");
    assert!(after_s < 0.5, "{after_s} s");
}
