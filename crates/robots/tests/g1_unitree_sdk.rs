//! The G1 driver against a G1 built on Unitree's own Python SDK (PyPI
//! `unitree-sdk2`, `peers/g1_unitree_sdk.py`): the vendor's generated
//! `unitree_hg` types carried by Eclipse Cyclone DDS, and the vendor's CRC,
//! instead of this crate's fake and CRC of `g1_dds.rs`. What the driver
//! writes must decode into the vendor's LowCmd_ and pass the vendor's CRC;
//! what the vendor's LowState_ carries must be believed, and a state the
//! vendor's CRC would refuse must not be.
//!
//! Needs `python3` with `cyclonedds` and `unitree-sdk2`; without them the
//! tests say so and pass, unless `PHYSICAL_AGENT_REQUIRE_UNITREE_SDK` is set
//! (CI sets it once the install worked).

use std::io::{BufRead, BufReader, Lines, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use pa_core::{Cancel, FaultKind, Robot};
use pa_robots::g1::G1Robot;

use crate::common;
use common::g1::{camera, connect_refusal, g1, move_left_shoulder, ready_vendor, settings};

fn peer() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/g1_unitree_sdk.py")
}

fn sdk_available() -> bool {
    pa_testkit::python::python_peer_loads(
        &peer(),
        "PHYSICAL_AGENT_REQUIRE_UNITREE_SDK",
        "pip install cyclonedds; pip install --no-deps unitree-sdk2",
    )
}

/// What the vendor-SDK robot saw, from its JSON line.
#[derive(serde::Deserialize)]
struct Seen {
    commands: usize,
    bad_crc: usize,
    weights: Vec<f32>,
    left_shoulder_q: Vec<f32>,
    gains: Option<[f32; 3]>,
}

/// The vendor-SDK robot on its own Cyclone DDS participant.
struct VendorG1 {
    child: Child,
    lines: Lines<BufReader<ChildStdout>>,
}

impl VendorG1 {
    fn start(domain: u16, start: &[f32; 35], corrupt_state_crc: bool) -> Self {
        let mut child = Command::new("python3")
            .arg(peer())
            .arg(domain.to_string())
            .args(corrupt_state_crc.then_some("--corrupt-state-crc"))
            .env("CYCLONEDDS_URI", common::CYCLONE_ON_LOOPBACK)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let pose: serde_json::Map<String, serde_json::Value> = (12..29)
            .map(|k| (k.to_string(), serde_json::json!(start[k])))
            .collect();
        let stdin = child.stdin.as_mut().unwrap();
        writeln!(stdin, "{}", serde_json::Value::Object(pose)).unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        assert_eq!(lines.next().unwrap().unwrap(), "ready");
        Self { child, lines }
    }

    /// Stops the robot and reads what it saw.
    fn finish(mut self) -> Seen {
        drop(self.child.stdin.take());
        let line = self.lines.next().unwrap().unwrap();
        let _ = self.child.wait();
        serde_json::from_str(&line).unwrap()
    }
}

impl Drop for VendorG1 {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn the_driver_moves_a_g1_on_unitree_s_sdk_whose_crc_accepts_every_command() {
    if !sdk_available() {
        return;
    }
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let start = ready_vendor(&e);
    let vendor = VendorG1::start(58, &start, false);
    let connecting = Instant::now();
    let mut robot = G1Robot::connect(&e, settings(58), camera(&dir), 0.25, Cancel::new()).unwrap();
    let connected = connecting.elapsed();
    eprintln!("connected to the SDK's robot in {connected:.2?}");
    // Discovery with a stock Cyclone DDS on one machine (the loopback announcer).
    assert!(connected < Duration::from_secs(2), "{connected:?}");

    // The vendor's LowState_, CRC and all, read as the robot's pose.
    let q = robot.observe().unwrap().joints.positions;
    let names = e.joint_names();
    let left = names
        .iter()
        .position(|n| n == "left_shoulder_pitch_joint")
        .unwrap();
    assert!((q[left] - start[15] as f64).abs() < 1e-6, "{}", q[left]);

    // A move the driver verifies as followed, through the vendor's blend.
    let report = robot
        .execute(&move_left_shoulder(&e, &q, 0.2, 1.0))
        .unwrap();
    assert!(report.fault.is_none());
    let after = robot.observe().unwrap().joints.positions;
    assert!(
        (after[left] - (q[left] + 0.2)).abs() < 1e-3,
        "{}",
        after[left]
    );

    // Dropped, the driver hands the arms back.
    drop(robot);
    thread::sleep(Duration::from_millis(100));
    let seen = vendor.finish();
    assert_eq!(
        seen.bad_crc, 0,
        "commands the SDK's CRC refused ({} taken)",
        seen.commands
    );
    assert!(seen.commands > 50, "{} commands", seen.commands);
    assert_eq!(seen.gains, Some([40.0, 1.5, 1.0]));
    assert_eq!(seen.weights.iter().cloned().fold(0.0, f32::max), 1.0);
    assert_eq!(*seen.weights.last().unwrap(), 0.0, "handed back");
    let top = seen
        .left_shoulder_q
        .iter()
        .cloned()
        .fold(f32::MIN, f32::max);
    assert!((top - (start[15] + 0.2)).abs() < 1e-5, "{top}");
}

#[test]
fn a_state_the_sdk_s_crc_refuses_is_not_believed() {
    if !sdk_available() {
        return;
    }
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let _vendor = VendorG1::start(59, &ready_vendor(&e), true);
    let err = connect_refusal(&e, 59, &dir);
    assert!(err.contains("dropped for a wrong CRC"), "{err}");
}

/// The Dex3-1 hands on Unitree's SDK types (`peers/g1_dex3_sdk.py`).
struct VendorHands {
    child: Child,
    lines: Lines<BufReader<ChildStdout>>,
}

impl VendorHands {
    fn start(domain: u16, args: &[&str]) -> Self {
        let mut child = Command::new("python3")
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/g1_dex3_sdk.py"))
            .arg(domain.to_string())
            .args(args)
            .env("CYCLONEDDS_URI", common::CYCLONE_ON_LOOPBACK)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        assert_eq!(lines.next().unwrap().unwrap(), "ready");
        Self { child, lines }
    }

    fn finish(mut self) -> serde_json::Value {
        drop(self.child.stdin.take());
        let line = self.lines.next().unwrap().unwrap();
        let _ = self.child.wait();
        serde_json::from_str(&line).unwrap()
    }
}

impl Drop for VendorHands {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The G1 on `domain` with both hands, the hands' stand-in started with `hands`.
fn g1_with_hands(
    domain: u16,
    hands: &[&str],
) -> (tempfile::TempDir, VendorG1, VendorHands, G1Robot) {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let vendor = VendorG1::start(domain, &ready_vendor(&e), false);
    let hands = VendorHands::start(domain, hands);
    let mut s = settings(domain);
    for arm in ["left", "right"] {
        s.hands.insert(arm.into(), Default::default());
    }
    let robot = G1Robot::connect(&e, s, camera(&dir), 0.25, Cancel::new()).unwrap();
    (dir, vendor, hands, robot)
}

/// The left shoulder moves while both hands, open, are told to close at
/// 40% of the motion: a grasp.
fn grasp(e: &pa_core::Embodiment, start: &[f64]) -> pa_core::Trajectory {
    common::closing_at(e, move_left_shoulder(e, start, 0.1, 1.0), 0.09, 0.4)
}

#[test]
fn both_dex3_hands_close_on_the_object_and_the_record_shows_the_openings() {
    if !sdk_available() {
        return;
    }
    let e = g1();
    let (_dir, _vendor, hands, mut robot) = g1_with_hands(60, &["--object-fraction", "0.5"]);
    let now = robot.observe().unwrap().joints.positions;
    // Open hands (all joints at 0) read as the widest opening.
    assert!((now[e.gripper_index(0)] - 0.09).abs() < 1e-6, "{now:?}");
    let t = grasp(&e, &now);
    let report = robot.execute(&t).unwrap();
    assert_eq!(report.fault, None, "{:#?}", report.events);
    let last = report.executed.positions.last().unwrap();
    // The object stops the fingers half way to the joints' limits, which
    // the closed posture (nine tenths of them) would reach.
    let held = 0.09 * (1.0 - 0.5 / 0.9);
    for a in 0..2 {
        let k = e.gripper_index(a);
        assert!(
            (last[k] - held).abs() < 0.01,
            "measured {} of {held}",
            last[k]
        );
        let name = &e.arms[a].name;
        assert!(
            report
                .events
                .iter()
                .any(|l| l.starts_with(&format!("the {name} gripper: close"))
                    && l.contains("holding an object")),
            "{:#?}",
            report.events
        );
    }
    drop(robot);
    let seen = hands.finish();
    for side in ["left", "right"] {
        assert!(seen["commands"][side].as_u64().unwrap() > 5, "{seen}");
        // Every motor enabled under its own id.
        let modes: Vec<u64> = seen["modes"][side]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m.as_u64().unwrap())
            .collect();
        assert_eq!(modes, (0x10..0x17).collect::<Vec<u64>>());
    }
    // The left hand was sent the closed posture: nine tenths of its limits.
    let q = seen["last_q"]["left"].as_array().unwrap();
    assert!(
        (q[2].as_f64().unwrap() - 0.9 * 1.7453).abs() < 1e-3,
        "{q:?}"
    );
}

/// The grasp with the hands started with `hands`: the left or right
/// hand's fault and how long after the close was sent it came.
fn hand_fault(domain: u16, hands: &[&str]) -> (pa_core::ExecutionFault, f64) {
    let e = g1();
    let (_dir, _vendor, _hands, mut robot) = g1_with_hands(domain, hands);
    let now = robot.observe().unwrap().joints.positions;
    common::fault_after_close(robot.execute(&grasp(&e, &now)))
}

#[test]
fn a_hand_that_does_not_move_is_a_stall_named_within_a_second() {
    if !sdk_available() {
        return;
    }
    let (fault, after_s) = hand_fault(61, &["--stall"]);
    assert_eq!(fault.kind, FaultKind::GripperStalled, "{fault}");
    assert!(
        fault.to_string().contains("Dex3 hand on rt/dex3/"),
        "{fault}"
    );
    assert!(after_s < 1.0, "{after_s} s");
}

#[test]
fn a_hand_that_closes_on_nothing_is_a_missed_grasp() {
    if !sdk_available() {
        return;
    }
    let (fault, _) = hand_fault(62, &[]);
    assert_eq!(fault.kind, FaultKind::GraspMissed, "{fault}");
}

#[test]
fn a_hand_that_stops_answering_is_named_within_a_second() {
    if !sdk_available() {
        return;
    }
    let (fault, after_s) = hand_fault(63, &["--object-fraction", "0.5", "--silent-after", "4"]);
    assert_eq!(fault.kind, FaultKind::StaleState, "{fault}");
    assert!(fault.to_string().contains("stopped answering"), "{fault}");
    assert!(after_s < 1.0, "{after_s} s");
}
