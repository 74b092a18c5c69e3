//! The G1 driver against a fake robot on a private DDS domain on 127.0.0.1:
//! it reads `rt/arm_sdk` and publishes `rt/lowstate` at 200 Hz with the
//! types of the vendor's `unitree_hg` IDL (declared here on their own, not
//! the driver's), checks every command's CRC with a bytewise CRC-32/MPEG-2
//! of its own, and blends the arms toward the commanded targets by the
//! command's weight, as the robot's controller does.

use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use pa_core::{Cancel, Robot};
use pa_robots::dds::DdsNetwork;
use pa_robots::g1::{G1Robot, G1Settings};
use ros2_client::{
    Context, MessageTypeName, Name, NodeName, NodeOptions, Publisher, QosProfile, Subscription,
};
use serde::{Deserialize, Serialize};

use crate::common;
use common::g1::{camera, connect_refusal, g1, move_left_shoulder, ready_vendor, settings};

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
struct Motor {
    mode: u8,
    q: f32,
    dq: f32,
    tau: f32,
    kp: f32,
    kd: f32,
    reserve: u32,
}

/// `unitree_hg::msg::dds_::LowCmd_`.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Cmd {
    mode_pr: u8,
    mode_machine: u8,
    motors_0_31: [Motor; 32],
    motors_32_34: [Motor; 3],
    reserve: [u32; 4],
    crc: u32,
}

impl Cmd {
    fn motor(&self, k: usize) -> Motor {
        if k < 32 {
            self.motors_0_31[k]
        } else {
            self.motors_32_34[k - 32]
        }
    }
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
struct MotorState {
    mode: u8,
    q: f32,
    dq: f32,
    ddq: f32,
    tau_est: f32,
    temperature: [i16; 2],
    vol: f32,
    sensor: [u32; 2],
    motorstate: u32,
    reserve: [u32; 4],
}

/// `unitree_hg::msg::dds_::LowState_`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct State {
    version: [u32; 2],
    mode_pr: u8,
    mode_machine: u8,
    tick: u32,
    quaternion: [f32; 4],
    gyroscope: [f32; 3],
    accelerometer: [f32; 3],
    rpy: [f32; 3],
    imu_temperature: i16,
    motors_0_31: [MotorState; 32],
    motors_32_34: [MotorState; 3],
    wireless_remote_0_31: [u8; 32],
    wireless_remote_32_39: [u8; 8],
    reserve: [u32; 4],
    crc: u32,
}

/// CRC-32/MPEG-2 over bytes, most significant bit first.
fn crc32_mpeg2(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= (b as u32) << 24;
        for _ in 0..8 {
            crc = if crc & 0x8000_0000 != 0 {
                (crc << 1) ^ 0x04C1_1DB7
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// The vendor's CRC: the C struct's little-endian words, each fed most
/// significant byte first, the CRC word excluded.
fn vendor_crc(c_bytes: &[u8]) -> u32 {
    let be: Vec<u8> = c_bytes[..c_bytes.len() - 4]
        .chunks_exact(4)
        .flat_map(|w| [w[3], w[2], w[1], w[0]])
        .collect();
    crc32_mpeg2(&be)
}

fn le<T: Serialize>(m: &T) -> Vec<u8> {
    ros2_client::dds::rustdds::cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).unwrap()
}

/// `LowCmd_` as C lays it out: two bytes of padding after the mode bytes,
/// each motor's `mode` followed by 3 (CDR packs motor 0's mode at byte 2).
fn cmd_c_bytes(c: &Cmd) -> Vec<u8> {
    let cdr = le(c);
    let mut out = cdr[..2].to_vec();
    out.extend_from_slice(&[0, 0]);
    let mut at: usize = 2;
    for _ in 0..35 {
        let body_start = (at + 1).next_multiple_of(4);
        out.extend_from_slice(&[cdr[at], 0, 0, 0]);
        out.extend_from_slice(&cdr[body_start..body_start + 24]);
        at = body_start + 24;
    }
    out.extend_from_slice(&cdr[at..]);
    assert_eq!(out.len(), 1004);
    out
}

/// `LowState_` as C lays it out: the IMU's struct padded from 54 to 56
/// bytes, each motor's `mode` followed by 3 bytes of padding.
fn state_c_bytes(s: &State) -> Vec<u8> {
    let cdr = le(s);
    // CDR runs the IMU (16..70) straight into motor 0's mode at 70, then
    // pads to 72; C pads the IMU to 72 and puts mode there.
    let mut c = cdr[..70].to_vec();
    c.extend_from_slice(&[0, 0]);
    let mut at = 70;
    for _ in 0..35 {
        let mode = cdr[at];
        // The mode, then CDR's padding to the next f32.
        let body_start = (at + 1).next_multiple_of(4);
        c.extend_from_slice(&[mode, 0, 0, 0]);
        c.extend_from_slice(&cdr[body_start..body_start + 52]);
        at = body_start + 52;
    }
    c.extend_from_slice(&cdr[at..]);
    assert_eq!(c.len(), 2092);
    c
}

struct Robot1 {
    /// Vendor-indexed joint positions.
    q: [f32; 35],
    /// The pose the robot's own controller holds the arms in.
    own: [f32; 35],
    commands: Vec<Cmd>,
    bad_crc: usize,
    stall_after_commands: Option<usize>,
    corrupt_state_crc: bool,
    /// No state is published while set (an outage of rt/lowstate).
    outage: bool,
    /// When the last state before an outage went out.
    last_state_at: Option<Instant>,
}

struct FakeG1 {
    state: Arc<Mutex<Robot1>>,
    stop: Arc<Mutex<bool>>,
}

const MODE_MACHINE: u8 = 5;

impl FakeG1 {
    fn start(
        domain: u16,
        q: [f32; 35],
        stall_after_commands: Option<usize>,
        corrupt_state_crc: bool,
    ) -> Self {
        let state = Arc::new(Mutex::new(Robot1 {
            q,
            own: q,
            stall_after_commands,
            corrupt_state_crc,
            commands: Vec::new(),
            bad_crc: 0,
            outage: false,
            last_state_at: None,
        }));
        let stop = Arc::new(Mutex::new(false));
        let ready = Arc::new(Mutex::new(false));
        let (st, sp, r) = (state.clone(), stop.clone(), ready.clone());
        thread::spawn(move || {
            let context = Context::from_domain_participant(
                DdsNetwork::loopback(domain).participant().unwrap(),
            )
            .unwrap();
            let mut node = context
                .new_node(NodeName::new("/", "g1").unwrap(), NodeOptions::new())
                .unwrap();
            let qos = QosProfile::publisher_default();
            let t = node
                .create_topic(
                    &Name::new("/", "arm_sdk").unwrap(),
                    MessageTypeName::new("unitree_hg", "LowCmd"),
                    &qos,
                )
                .unwrap();
            let commands: Subscription<Cmd> = node.create_subscription(&t, None).unwrap();
            let t = node
                .create_topic(
                    &Name::new("/", "lowstate").unwrap(),
                    MessageTypeName::new("unitree_hg", "LowState"),
                    &qos,
                )
                .unwrap();
            let states: Publisher<State> = node.create_publisher(&t, None).unwrap();
            *r.lock().unwrap() = true;
            let mut tick = 0;
            while !*sp.lock().unwrap() {
                thread::sleep(Duration::from_millis(5));
                tick += 5;
                let mut s = st.lock().unwrap();
                while let Ok(Some((c, _))) = commands.take() {
                    if vendor_crc(&cmd_c_bytes(&c)) != c.crc {
                        s.bad_crc += 1;
                        continue;
                    }
                    // The arm SDK's blend: weight 1 follows the command,
                    // 0 the robot's own controller.
                    let w = c.motor(29).q.clamp(0.0, 1.0);
                    for k in 12..29 {
                        s.q[k] = (1.0 - w) * s.own[k] + w * c.motor(k).q;
                    }
                    s.commands.push(c);
                }
                if s.outage
                    || s.stall_after_commands
                        .is_some_and(|n| s.commands.len() >= n)
                {
                    continue;
                }
                s.last_state_at = Some(Instant::now());
                let mut out = State {
                    mode_machine: MODE_MACHINE,
                    tick,
                    ..Default::default()
                };
                for k in 0..35 {
                    let m = MotorState {
                        mode: 1,
                        q: s.q[k],
                        ..Default::default()
                    };
                    if k < 32 {
                        out.motors_0_31[k] = m;
                    } else {
                        out.motors_32_34[k - 32] = m;
                    }
                }
                out.crc =
                    vendor_crc(&state_c_bytes(&out)) ^ if s.corrupt_state_crc { 1 } else { 0 };
                drop(s);
                let _ = states.publish(out);
            }
        });
        while !*ready.lock().unwrap() {
            thread::sleep(Duration::from_millis(5));
        }
        Self { state, stop }
    }

    fn commands(&self) -> Vec<Cmd> {
        self.state.lock().unwrap().commands.clone()
    }

    /// The commands, once those in flight have arrived.
    fn commands_settled(&self) -> Vec<Cmd> {
        thread::sleep(Duration::from_millis(100));
        self.commands()
    }
}

impl Drop for FakeG1 {
    fn drop(&mut self) {
        *self.stop.lock().unwrap() = true;
    }
}

#[test]
fn the_weight_ramps_up_the_arm_follows_and_is_held_then_handed_back() {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let fake = FakeG1::start(51, ready_vendor(&e), None, false);
    let mut robot = G1Robot::connect(&e, settings(51), camera(&dir), 0.25, Cancel::new()).unwrap();
    let q = robot.observe().unwrap().joints.positions;
    let t = move_left_shoulder(&e, &q, 0.2, 1.0);
    let report = robot.execute(&t).unwrap();
    let got = fake.commands_settled();
    assert_eq!(
        fake.state.lock().unwrap().bad_crc,
        0,
        "every command's CRC is right"
    );
    // 0.2 s of ramp (11 commands) and 1 s of motion at 50 Hz.
    assert!(got.len() >= 11 + 50, "{} commands", got.len());
    let weights: Vec<f32> = got.iter().map(|c| c.motor(29).q).collect();
    assert_eq!(weights[0], 0.0);
    assert!(
        weights[..11]
            .windows(2)
            .all(|w| w[1] > w[0] && w[1] - w[0] <= 0.2 + 1e-6),
        "{weights:?}"
    );
    assert!(
        weights[10..].iter().all(|w| *w == 1.0),
        "held at 1 after the ramp"
    );
    // During the ramp the targets are where the arm is; the legs are untouched.
    let start = ready_vendor(&e);
    for c in &got {
        assert_eq!(
            c.mode_machine, MODE_MACHINE,
            "the state's machine mode is echoed"
        );
        assert_eq!(c.motor(0).mode, 0);
        assert_eq!(
            (c.motor(15).kp, c.motor(15).kd, c.motor(15).mode),
            (40.0, 1.5, 1)
        );
    }
    assert!((got[5].motor(15).q - start[15]).abs() < 1e-6);
    let end = got.last().unwrap().motor(15).q as f64;
    assert!(
        (end - t.positions.last().unwrap()[e
            .joint_names()
            .iter()
            .position(|n| n == "left_shoulder_pitch_joint")
            .unwrap()])
        .abs()
            < 1e-5
    );
    assert!(report.executed.times_s.len() > 20);
    assert!(
        report.events.iter().any(|e| e.contains("gripper")),
        "{:?}",
        report.events
    );

    // Between motions the arm is held: commands keep coming at weight 1.
    let n = fake.commands().len();
    thread::sleep(Duration::from_millis(200));
    let held = fake.commands();
    assert!(
        held.len() >= n + 5,
        "the hold goes on while the loop thinks"
    );
    assert!(held[n..].iter().all(|c| c.motor(29).q == 1.0));

    // Dropped, the driver hands the arms back: the weight ramps to 0.
    drop(robot);
    let all = fake.commands_settled();
    let tail: Vec<f32> = all[n..].iter().map(|c| c.motor(29).q).collect();
    assert_eq!(*tail.last().unwrap(), 0.0, "{tail:?}");
    let first_down = tail.iter().position(|w| *w < 1.0).unwrap();
    assert!(
        tail[first_down..].windows(2).all(|w| w[1] < w[0]),
        "down without a jump: {tail:?}"
    );
    assert!(tail.len() - first_down >= 10);
}

#[test]
fn an_over_limit_trajectory_never_reaches_the_wire() {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let fake = FakeG1::start(52, ready_vendor(&e), None, false);
    let mut robot = G1Robot::connect(&e, settings(52), camera(&dir), 0.25, Cancel::new()).unwrap();
    let q = robot.observe().unwrap().joints.positions;
    // 3 rad in 0.3 s.
    let err = robot
        .execute(&move_left_shoulder(&e, &q, 3.0, 0.3))
        .unwrap_err()
        .to_string();
    assert!(err.contains("refused, nothing sent"), "{err}");
    thread::sleep(Duration::from_millis(200));
    assert!(fake.commands().is_empty());
}

#[test]
fn a_stalled_state_hands_the_arms_back() {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    // The state stops once 30 commands have arrived: mid-motion.
    let fake = FakeG1::start(53, ready_vendor(&e), Some(30), false);
    let mut robot = G1Robot::connect(&e, settings(53), camera(&dir), 0.25, Cancel::new()).unwrap();
    let q = robot.observe().unwrap().joints.positions;
    let started = Instant::now();
    let err = robot
        .execute(&move_left_shoulder(&e, &q, 0.2, 3.0))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("stale state") && err.contains("rt/lowstate") && err.contains("handed back"),
        "{err}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(3),
        "stopped before the motion's end"
    );
    let w: Vec<f32> = fake
        .commands_settled()
        .iter()
        .map(|c| c.motor(29).q)
        .collect();
    assert_eq!(*w.last().unwrap(), 0.0, "released: {w:?}");
    let top = w.iter().position(|v| *v == 1.0).unwrap();
    let down = &w[top..];
    assert!(down.windows(2).all(|p| p[1] <= p[0]), "{down:?}");
}

#[test]
fn a_state_with_a_wrong_crc_is_not_believed() {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let _fake = FakeG1::start(54, ready_vendor(&e), None, true);
    let err = connect_refusal(&e, 54, &dir);
    assert!(err.contains("dropped for a wrong CRC"), "{err}");
}

#[test]
fn a_dry_run_checks_without_a_network_and_a_robot_without_g1_joints_is_refused() {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let mut robot = G1Robot::dry_run(&e, G1Settings::default(), camera(&dir), 0.25).unwrap();
    assert!(robot.name().contains("dry run"));
    let q = robot.observe().unwrap().joints.positions;
    let t = move_left_shoulder(&e, &q, 0.2, 1.0);
    assert!(robot
        .execute(&t)
        .unwrap()
        .events
        .iter()
        .any(|e| e.contains("nothing was sent")));
    assert!(robot
        .execute(&move_left_shoulder(
            &e,
            t.positions.last().unwrap(),
            3.0,
            0.3
        ))
        .is_err());
    let ur3 = pa_embodiment::shipped("ur3-bimanual").unwrap();
    let err = G1Robot::dry_run(&ur3, G1Settings::default(), camera(&dir), 0.25)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("none of the G1's arm SDK joints"), "{err}");
}

/// The weights of the commands sent after the first `from`.
fn weights_after(fake: &FakeG1, from: usize) -> Vec<f32> {
    fake.commands()[from..]
        .iter()
        .map(|c| c.motor(29).q)
        .collect()
}

#[test]
fn an_outage_between_motions_hands_the_arms_back_within_the_timeout() {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    let fake = FakeG1::start(55, ready_vendor(&e), None, false);
    let mut robot = G1Robot::connect(&e, settings(55), camera(&dir), 0.25, Cancel::new()).unwrap();
    let q = robot.observe().unwrap().joints.positions;
    robot
        .execute(&move_left_shoulder(&e, &q, 0.1, 0.6))
        .unwrap();
    // The loop thinks; the arms are held at weight 1; the state stops.
    let n = fake.commands().len();
    fake.state.lock().unwrap().outage = true;
    let started = Instant::now();
    let mut released = None;
    while started.elapsed() < Duration::from_secs(3) {
        if weights_after(&fake, n).last() == Some(&0.0) {
            released = Some(started.elapsed());
            break;
        }
        thread::sleep(Duration::from_millis(5));
    }
    let took = released.expect("the arms were never handed back");
    let w = weights_after(&fake, n);
    let down = w.iter().position(|v| *v < 1.0).unwrap();
    assert!(
        w[down..].windows(2).all(|p| p[1] < p[0]),
        "down without a jump: {w:?}"
    );
    // The timeout (0.1 s) and the ramp (0.2 s at weight 1).
    eprintln!(
        "outage between motions: weight at 0 after {:.0} ms",
        took.as_secs_f64() * 1e3
    );
    assert!(took < Duration::from_secs(1), "{took:?}");
    // The next step hears of it, and nothing moves before the state returns.
    fake.state.lock().unwrap().outage = false;
    let err = robot.observe().unwrap_err().to_string();
    assert!(
        err.contains("rt/lowstate") && err.contains("handed back"),
        "{err}"
    );
}

#[test]
fn an_outage_mid_motion_and_a_wrong_crc_mid_motion_stop_within_a_second() {
    let e = g1();
    let dir = tempfile::tempdir().unwrap();
    for (domain, corrupt) in [(56u16, false), (57, true)] {
        let fake = FakeG1::start(domain, ready_vendor(&e), None, false);
        let mut robot =
            G1Robot::connect(&e, settings(domain), camera(&dir), 0.25, Cancel::new()).unwrap();
        let q = robot.observe().unwrap().joints.positions;
        let f = fake.state.clone();
        let fault = thread::spawn(move || {
            thread::sleep(Duration::from_millis(600));
            let mut s = f.lock().unwrap();
            if corrupt {
                s.corrupt_state_crc = true;
            } else {
                s.outage = true;
            }
            Instant::now()
        });
        let err = robot
            .execute(&move_left_shoulder(&e, &q, 0.2, 3.0))
            .unwrap_err();
        let stopped = Instant::now();
        let at = fault.join().unwrap();
        let took = stopped.duration_since(at);
        let pa_core::Error::Execution(report) = err else {
            panic!("not an execution failure: {err}");
        };
        let f = report.fault.as_ref().unwrap();
        assert_eq!(f.kind, pa_core::FaultKind::StaleState);
        assert!(!report.executed.times_s.is_empty(), "what ran is kept");
        eprintln!(
            "{} mid-motion: stopped (weight at 0) {:.0} ms after the fault",
            if corrupt { "wrong CRC" } else { "outage" },
            took.as_secs_f64() * 1e3
        );
        assert!(took < Duration::from_secs(1), "{took:?}");
        let w: Vec<f32> = fake
            .commands_settled()
            .iter()
            .map(|c| c.motor(29).q)
            .collect();
        assert_eq!(*w.last().unwrap(), 0.0);
    }
}
