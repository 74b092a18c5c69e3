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

use pa_core::{Cancel, Robot};
use pa_robots::g1::G1Robot;

mod common;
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
