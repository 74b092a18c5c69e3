//! The UR driver against a fake controller on 127.0.0.1 that speaks RTDE
//! byte for byte and runs the follower as its URScript says
//! (`pa_testkit::ur_controller`, written from the public RTDE guide,
//! independently of the client), misbehaving as controllers do: powered
//! off, a program ended, never started or hung, a protective stop, a stream
//! that stalls or a connection that drops, a burst of buffered cycles or
//! cycles held back, as a client sees them after it was descheduled.

use std::thread;
use std::time::{Duration, Instant};

use pa_core::{Cancel, FaultKind, Robot, Trajectory};
use pa_robots::camera::Cameras;
use pa_robots::ur::{UrConnection, UrRobot};
use pa_testkit::ur_controller::{Controller, FakeUr, Faults, Follower, Program};

use crate::common;
#[path = "ur_rtde/robotiq.rs"]
mod robotiq;

/// The driver's connection to `fake`, with the tests' timeouts.
fn connection(fake: &FakeUr) -> UrConnection {
    let mut c = UrConnection::new("127.0.0.1");
    c.rtde_port = fake.rtde_port;
    c.script_port = fake.script_port;
    c.timeout = Duration::from_millis(300);
    // Three times the defaults: the fake's threads are not real-time,
    // and on a loaded test machine one may sleep past 0.1 s.
    c.stall_timeout = WATCH_TIMEOUT;
    c.echo_timeout = WATCH_TIMEOUT;
    c
}

/// The stall and echo timeouts the tests run with.
const WATCH_TIMEOUT: Duration = Duration::from_millis(300);

/// Waits (up to 5 s) until the fake has taken in the client's stop: the
/// fake reads once a cycle, so the last packets may still be in flight.
fn wait_for_stop(fake: &FakeUr) {
    for _ in 0..500 {
        if fake
            .state
            .lock()
            .unwrap()
            .inputs
            .last()
            .is_some_and(|i| i.1 == -1)
        {
            return;
        }
        thread::sleep(Duration::from_millis(10));
    }
}

fn camera() -> (tempfile::TempDir, Cameras) {
    let dir = tempfile::tempdir().unwrap();
    let source = common::still_camera(dir.path(), 8, 6);
    (dir, source)
}

/// A smooth move of every arm joint by `delta_rad` over `duration_s`.
fn smooth_move(start: &[f64], names: Vec<String>, delta_rad: f64, duration_s: f64) -> Trajectory {
    let n = 41;
    Trajectory {
        joint_names: names,
        times_s: (0..n)
            .map(|i| duration_s * i as f64 / (n - 1) as f64)
            .collect(),
        positions: (0..n)
            .map(|i| {
                let u = i as f64 / (n - 1) as f64;
                let s = 3.0 * u * u - 2.0 * u * u * u;
                start.iter().map(|q| q + delta_rad * s).collect()
            })
            .collect(),
    }
}

fn ur3() -> pa_core::Embodiment {
    pa_embodiment::shipped("ur3-bimanual").unwrap()
}

fn ready_arm(e: &pa_core::Embodiment, arm: usize) -> [f64; 6] {
    let q = e.ready_joints();
    let o = e.arm_offset(arm);
    std::array::from_fn(|k| q[o + k])
}

/// Two fake controllers for the UR3 pair (the first misbehaving as
/// `faults` say) and the driver connected to them.
struct Rig {
    e: pa_core::Embodiment,
    fakes: [FakeUr; 2],
    robot: UrRobot,
    _camera_dir: tempfile::TempDir,
}

fn rig(faults: Faults, cancel: Cancel) -> Rig {
    let normal = Faults {
        start_delay_cycles: 10,
        ..Default::default()
    };
    rig_of([faults, normal], cancel)
}

/// Two fake controllers misbehaving as `faults` say, left then right.
fn rig_of(faults: [Faults; 2], cancel: Cancel) -> Rig {
    let e = ur3();
    let fakes = [
        FakeUr::start(ready_arm(&e, 0), faults[0]),
        FakeUr::start(ready_arm(&e, 1), faults[1]),
    ];
    let (dir, cam) = camera();
    let connections = fakes.iter().map(connection).collect();
    let robot = UrRobot::connect(&e, connections, cam, 0.25, cancel).unwrap();
    Rig {
        e,
        fakes,
        robot,
        _camera_dir: dir,
    }
}

#[test]
fn both_arms_follow_a_trajectory_streamed_at_the_controllers_rate() {
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(
        Faults {
            // A program takes 0.5 s to start: nothing is streamed before.
            start_delay_cycles: 62,
            ..Default::default()
        },
        Cancel::new(),
    );
    let now = robot.observe().unwrap();
    assert_eq!(now.joints.positions, e.ready_joints());
    assert_eq!((now.image.width, now.image.height), (8, 6));
    // 0.05 rad in 0.5 s: within a quarter of the UR3's limits.
    let t = smooth_move(&now.joints.positions, e.joint_names(), 0.05, 0.5);
    let report = robot.execute(&t).unwrap();
    assert_eq!(report.fault, None);
    let last = report.executed.positions.last().unwrap();
    fakes.iter().for_each(wait_for_stop);
    thread::sleep(Duration::from_millis(50));
    assert!(
        report.executed.times_s.len() >= 60,
        "{} cycles",
        report.executed.times_s.len()
    );
    for (a, fake) in fakes.iter().enumerate() {
        let s = fake.state.lock().unwrap();
        let script = &s.scripts[0];
        assert!(script.starts_with("def physical_agent_follow():\n") && script.ends_with("end\n"));
        // The stop decelerates at the arm's acceleration limit times the
        // speed scale (8 rad/s^2 x 0.25).
        assert!(
            script.contains("servoj([c0, c1, c2, c3, c4, c5], 0, 0, 0.008, 0.1, 300)")
                && script.contains("stopj(2)")
        );
        assert!(script.contains("write_output_integer_register(24, counter)"));
        // First the present position with a session counter above what the
        // controller echoed before (41), then targets counting up by one per
        // cycle, then the stop holding the last target.
        assert_eq!(s.inputs[0].1, 42);
        assert_eq!(s.inputs[0].0, ready_arm(&e, a));
        let counters: Vec<i32> = s.inputs.iter().map(|i| i.1).collect();
        let n = counters.len();
        assert_eq!(counters[n - 1], -1);
        assert!(
            counters[..n - 1].windows(2).all(|w| w[1] == w[0] + 1),
            "{counters:?}"
        );
        // The arm ended where the trajectory ends, and the stop kept it there.
        let o = e.arm_offset(a);
        let end = &t.positions.last().unwrap()[o..o + 6];
        assert_eq!(
            s.inputs[n - 1].0,
            s.inputs[n - 2].0,
            "the stop holds the last target"
        );
        for k in 0..6 {
            assert!((s.target_q[k] - end[k]).abs() < 1e-12);
            assert!(
                (last[o + k] - end[k]).abs() < 0.01,
                "measured {} vs {}",
                last[o + k],
                end[k]
            );
        }
        assert_eq!(s.client_stops, 1);
        assert_eq!(s.watchdog_stops, 0);
    }
    // Nothing was streamed to the slow arm before its program ran.
    assert_eq!(fakes[0].state.lock().unwrap().early_targets, 0);
    // Both arms' first targets went out within one controller cycle.
    let skew_ms: f64 = report
        .events
        .iter()
        .find_map(|l| {
            l.strip_prefix("the arms' first targets were written ")?
                .strip_suffix(" ms apart")
        })
        .expect("the start skew is recorded")
        .parse()
        .unwrap();
    eprintln!("UR start skew: {skew_ms} ms");
    // Written back to back after both states were read: well within one
    // 8 ms cycle, even on a loaded machine.
    assert!(skew_ms < 8.0, "{skew_ms} ms");
    assert!(report
        .events
        .iter()
        .any(|e| e.contains("the left arm has no gripper in the robot config")));
}

#[test]
fn an_over_limit_trajectory_never_reaches_the_wire() {
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(Faults::default(), Cancel::new());
    let now = robot.observe().unwrap().joints.positions;
    // 0.5 rad in 0.5 s peaks at 1.5 rad/s: above a quarter of pi rad/s.
    let fast = smooth_move(&now, e.joint_names(), 0.5, 0.5);
    let err = robot.execute(&fast).unwrap_err().to_string();
    assert!(
        err.contains("refused, nothing sent") && err.contains("25% of its limit"),
        "{err}"
    );
    // Past the elbow's limit, slowly.
    let mut far = smooth_move(&now, e.joint_names(), 0.0, 10.0);
    far.positions.last_mut().unwrap()[2] = 3.5;
    let err = robot.execute(&far).unwrap_err().to_string();
    assert!(err.contains("refused, nothing sent"), "{err}");
    // Not from where the robot is.
    let away = smooth_move(
        &now.iter().map(|q| q + 0.2).collect::<Vec<_>>(),
        e.joint_names(),
        0.01,
        2.0,
    );
    let err = robot.execute(&away).unwrap_err().to_string();
    assert!(err.contains("the robot is at"), "{err}");
    for fake in &fakes {
        let s = fake.state.lock().unwrap();
        assert!(s.inputs.is_empty(), "a target reached the controller");
        assert!(s.scripts.is_empty(), "a program reached the controller");
    }
}

/// Runs a 2 s motion on a rig whose first controller misbehaves as
/// `faults` say; returns the fault, the fake's record of the fault's time
/// and of the stop, and the rig.
fn faulted(faults: Faults) -> (pa_core::ExecutionReport, Duration, Rig) {
    let mut r = rig(faults, Cancel::new());
    let now = r.robot.observe().unwrap().joints.positions;
    let t = smooth_move(&now, r.e.joint_names(), 0.1, 2.0);
    let started = Instant::now();
    let err = r.robot.execute(&t).unwrap_err();
    let returned = Instant::now();
    let pa_core::Error::Execution(report) = err else {
        panic!("not an execution failure: {err}");
    };
    // The other arm was stopped too, if anything had been sent to it.
    thread::sleep(Duration::from_millis(50));
    for fake in &r.fakes[1..] {
        if fake.state.lock().unwrap().inputs.is_empty() {
            continue;
        }
        wait_for_stop(fake);
        let s = fake.state.lock().unwrap();
        assert_eq!(
            s.inputs.last().unwrap().1,
            -1,
            "the other arm was stopped too"
        );
    }
    // From the fault the fake made (or from the motion's start where the
    // fault is a state the arm was already in) to the driver's return,
    // every arm stopped.
    let fault_at = r.fakes[0].state.lock().unwrap().fault_at;
    let to_stop = returned.saturating_duration_since(fault_at.unwrap_or(started));
    eprintln!(
        "{:?}: stopped {:.0} ms after the {}",
        report.fault.as_ref().unwrap().kind,
        to_stop.as_secs_f64() * 1e3,
        if fault_at.is_some() {
            "fault"
        } else {
            "motion's start"
        }
    );
    if fault_at.is_some() {
        assert!(to_stop < Duration::from_secs(1), "{to_stop:?}");
    }
    (*report, to_stop, r)
}

fn fault_text(report: &pa_core::ExecutionReport) -> String {
    report.fault.as_ref().unwrap().to_string()
}

#[test]
fn a_powered_off_right_arm_is_found_before_the_left_is_sent_anything() {
    let mut r = rig_of(
        [
            Faults::default(),
            Faults {
                robot_mode: Some(3),
                ..Default::default()
            },
        ],
        Cancel::new(),
    );
    let now = r.robot.observe().unwrap().joints.positions;
    let t = smooth_move(&now, r.e.joint_names(), 0.1, 1.0);
    let Err(pa_core::Error::Execution(report)) = r.robot.execute(&t) else {
        panic!("not an execution failure");
    };
    assert_eq!(report.fault.as_ref().unwrap().arm.as_deref(), Some("right"));
    for fake in &r.fakes {
        let s = fake.state.lock().unwrap();
        assert!(s.scripts.is_empty(), "a program was sent");
        assert!(s.inputs.iter().all(|i| i.1 <= 0), "a target was streamed");
    }
}

#[test]
fn a_powered_off_arm_is_named_and_nothing_is_sent() {
    let (report, _, r) = faulted(Faults {
        robot_mode: Some(3),
        ..Default::default()
    });
    let f = report.fault.as_ref().unwrap();
    assert_eq!(f.kind, FaultKind::ControllerNotRunning);
    assert_eq!(f.arm.as_deref(), Some("left"));
    let text = fault_text(&report);
    assert!(
        text.contains("power off") && text.contains("127.0.0.1"),
        "{text}"
    );
    let s = r.fakes[0].state.lock().unwrap();
    assert!(
        s.scripts.is_empty(),
        "a program was sent to a powered-off arm"
    );
    assert!(s.inputs.iter().all(|i| i.1 <= 0), "a target was streamed");
}

#[test]
fn a_program_the_controller_ended_stops_the_run() {
    let (report, _, r) = faulted(Faults {
        end_program_after: Some(40),
        ..Default::default()
    });
    let f = report.fault.as_ref().unwrap();
    assert_eq!(f.kind, FaultKind::ControllerNotRunning);
    assert_eq!(f.arm.as_deref(), Some("left"));
    assert!(
        fault_text(&report).contains("not running"),
        "{}",
        fault_text(&report)
    );
    // What ran before the fault is kept.
    assert!(
        report.executed.times_s.len() >= 35,
        "{}",
        report.executed.times_s.len()
    );
    assert!(r.fakes[0].state.lock().unwrap().inputs.len() < 120);
}

#[test]
fn a_program_that_never_starts_is_found_before_anything_moves() {
    let (report, waited, r) = faulted(Faults {
        ignore_programs: true,
        ..Default::default()
    });
    let text = fault_text(&report);
    assert!(
        text.contains("did not start within 1.0 s") && text.contains("left"),
        "{text}"
    );
    // The 1 s start timeout, and a margin for a loaded machine.
    assert!(waited < Duration::from_millis(1600), "{waited:?}");
    // Only the session counter went out, then the stop.
    let s = r.fakes[0].state.lock().unwrap();
    assert!(
        s.inputs.iter().all(|i| i.1 == 42 || i.1 == -1),
        "{:?}",
        s.inputs
    );
}

#[test]
fn a_protective_stop_stops_both_arms() {
    let (report, _, _r) = faulted(Faults {
        protective_stop_after: Some(30),
        ..Default::default()
    });
    assert_eq!(report.fault.as_ref().unwrap().kind, FaultKind::SafetyStop);
    assert!(fault_text(&report).contains("protective stop"));
}

#[test]
fn a_dropped_connection_stops_both_arms() {
    let (report, _, _r) = faulted(Faults {
        drop_after: Some(80),
        ..Default::default()
    });
    let f = report.fault.as_ref().unwrap();
    assert_eq!(f.kind, FaultKind::ConnectionLost);
    assert!(
        fault_text(&report).contains("127.0.0.1"),
        "{}",
        fault_text(&report)
    );
}

#[test]
fn a_stalled_controller_takes_the_stop_path() {
    // The first controller stops streaming about 30 cycles into the motion.
    let (report, _, r) = faulted(Faults {
        stall_after: Some(40),
        ..Default::default()
    });
    assert_eq!(report.fault.as_ref().unwrap().kind, FaultKind::StaleState);
    assert!(fault_text(&report).contains("stopped answering"));
    for fake in &r.fakes {
        wait_for_stop(fake);
        thread::sleep(Duration::from_millis(120));
        let s = fake.state.lock().unwrap();
        // Both followers ended: the stop was sent to each controller (or
        // the watchdog stopped the stalled one).
        assert_eq!(s.inputs.last().unwrap().1, -1);
        assert!(matches!(s.program, Program::Idle), "{:?}", s.program);
        assert!(s.inputs.len() < 120, "streaming went on after the stall");
    }
}

#[test]
fn a_hung_follower_program_takes_the_stop_path() {
    // Still "playing", the program stops echoing 30 cycles into the motion.
    let (report, to_stop, r) = faulted(Faults {
        freeze_after: Some(30),
        ..Default::default()
    });
    let f = report.fault.as_ref().unwrap();
    assert_eq!(f.kind, FaultKind::ControllerNotRunning);
    assert!(fault_text(&report).contains("stopped following"));
    // The stop path ran after the echo timeout (from the last counter sent
    // before the hang, up to a cycle before it), not at once and not after
    // the whole motion (2 s).
    assert!(
        to_stop >= WATCH_TIMEOUT - Duration::from_millis(20),
        "{to_stop:?}"
    );
    assert!(to_stop < Duration::from_millis(1000), "{to_stop:?}");
    let s = r.fakes[0].state.lock().unwrap();
    assert_eq!(s.inputs.last().unwrap().1, -1);
}

#[test]
fn a_late_client_reading_buffered_cycles_is_not_a_fault() {
    // Eight cycles arrive at once mid-motion; their echoes predate the
    // client's newest writes, and the follower is fine.
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(
        Faults {
            burst_at: Some(40),
            ..Default::default()
        },
        Cancel::new(),
    );
    let now = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&now, e.joint_names(), 0.05, 0.5);
    let report = robot.execute(&t).unwrap();
    assert_eq!(report.fault, None);
    fakes.iter().for_each(wait_for_stop);
    thread::sleep(Duration::from_millis(50));
    let s = fakes[0].state.lock().unwrap();
    assert!(s.outputs_sent >= 40, "the burst came during the motion");
    assert_eq!((s.client_stops, s.watchdog_stops), (1, 0));
}

/// The largest ratio of a commanded per-cycle speed, and of its change per
/// second, to the follower's limits, over the cycles the follower commanded.
fn worst_step(s: &Controller) -> (f64, f64) {
    let script = s.scripts.last().unwrap();
    let limits = Follower::from_script(script, [0.0; 6]);
    let dt = 0.008;
    let (mut speed, mut change) = (0.0f64, 0.0f64);
    let mut before = [0.0; 6];
    for w in s.commanded.windows(2) {
        for j in 0..6 {
            let v = (w[1][j] - w[0][j]) / dt;
            speed = speed.max(v.abs() / limits.vmax[j]);
            change = change.max(((v - before[j]) / dt).abs() / limits.amax[j]);
            before[j] = v;
        }
    }
    (speed, change)
}

#[test]
fn a_client_paused_for_50_ms_mid_motion_never_steps_beyond_the_limits() {
    // At its fastest, the client gets nothing for 7 cycles (56 ms) and then
    // every cycle it missed at once, as after being descheduled; the
    // controller's program ran on meanwhile with no new target.
    let pause_cycles = 7;
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(
        Faults {
            withhold: Some((80, pause_cycles)),
            ..Default::default()
        },
        Cancel::new(),
    );
    let now = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&now, e.joint_names(), 0.5, 1.2);
    let report = robot.execute(&t).unwrap();
    assert_eq!(report.fault, None);
    fakes.iter().for_each(wait_for_stop);
    thread::sleep(Duration::from_millis(50));
    for (a, fake) in fakes.iter().enumerate() {
        let s = fake.state.lock().unwrap();
        assert!(
            s.outputs_sent > 80 + pause_cycles,
            "the pause came during the motion"
        );
        let (speed, change) = worst_step(&s);
        eprintln!("arm {a}: worst speed {speed:.3}, acceleration {change:.3} of the scaled limits");
        assert!(
            speed <= 1.0 + 1e-9 && change <= 1.0 + 1e-9,
            "arm {a}: speed {speed:.3}, acceleration {change:.3} of the scaled limits"
        );
        // The arm ended at the trajectory's end.
        let o = e.arm_offset(a);
        let end = &t.positions.last().unwrap()[o..o + 6];
        for k in 0..6 {
            assert!(
                (s.actual_q[k] - end[k]).abs() < 1e-3,
                "{:?} vs {end:?}",
                s.actual_q
            );
        }
    }
    // The paused arm's counter stood still for the pause, then the client
    // wrote one target (where the motion is now), not the seven it owed.
    let s = fakes[0].state.lock().unwrap();
    let paused_at = s
        .inputs
        .windows(2)
        .position(|w| w[0].1 + 1 == w[1].1 && (w[1].0[0] - w[0].0[0]).abs() > 0.02)
        .expect("the target skipped ahead after the pause");
    let step = (s.inputs[paused_at + 1].0[0] - s.inputs[paused_at].0[0]).abs();
    assert!(step < 0.75 * 0.008 * (pause_cycles as f64 + 2.0), "{step}");
}

#[test]
fn a_cancelled_run_stops_both_arms() {
    let cancel = Cancel::new();
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(Faults::default(), cancel.clone());
    let now = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&now, e.joint_names(), 0.05, 2.0);
    let c = cancel.clone();
    thread::spawn(move || {
        thread::sleep(Duration::from_millis(300));
        c.cancel();
    });
    let err = robot.execute(&t).unwrap_err().to_string();
    assert!(err.contains("stopped by the user"), "{err}");
    for fake in &fakes {
        wait_for_stop(fake);
        let s = fake.state.lock().unwrap();
        assert_eq!(s.inputs.last().unwrap().1, -1);
        assert!(s.inputs.len() < 250, "the whole trajectory was sent");
    }
}

#[test]
fn a_dry_run_checks_and_reports_without_connecting() {
    let e = ur3();
    let (_dir, cam) = camera();
    let connections = vec![
        UrConnection::new("192.0.2.1"),
        UrConnection::new("192.0.2.2"),
    ];
    let mut robot = UrRobot::dry_run(&e, connections, cam, 0.25).unwrap();
    assert!(robot.name().contains("dry run"));
    let now = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&now, e.joint_names(), 0.05, 0.5);
    let report = robot.execute(&t).unwrap();
    assert!(report
        .events
        .iter()
        .any(|e| e == "dry run: nothing was sent"));
    assert_eq!(
        robot.observe().unwrap().joints.positions,
        *t.positions.last().unwrap()
    );
    let fast = smooth_move(&now, e.joint_names(), 0.5, 0.5);
    assert!(
        robot.execute(&fast).is_err(),
        "a dry run refuses what a real run would"
    );
}

#[test]
fn an_embodiment_that_is_not_ur_arms_is_refused() {
    let (_dir, cam) = camera();
    let g1 = pa_embodiment::shipped("g1").unwrap();
    let err = UrRobot::dry_run(&g1, vec![UrConnection::new("h"); 2], cam, 0.25)
        .err()
        .unwrap();
    assert!(err.to_string().contains("not a set of six-joint UR arms"));
}

#[test]
fn an_observation_is_the_present_state_not_a_buffered_one() {
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(Faults::default(), Cancel::new());
    assert_eq!(robot.observe().unwrap().joints.positions, e.ready_joints());
    // Someone moves the arm with the teach pendant while the loop thinks.
    let moved = [0.1, -1.9, 1.8, -1.4, -1.5, 1.6];
    {
        let mut s = fakes[0].state.lock().unwrap();
        s.actual_q = moved;
        s.target_q = moved;
    }
    thread::sleep(Duration::from_millis(300));
    let q = robot.observe().unwrap().joints.positions;
    assert_eq!(q[..6], moved, "the driver read a stale package");
    // The stream is paused between reads: the controller is not left
    // streaming into a socket nobody reads.
    let sent = fakes[0].state.lock().unwrap().outputs_sent;
    thread::sleep(Duration::from_millis(200));
    assert!(fakes[0].state.lock().unwrap().outputs_sent <= sent + 2);
}

#[test]
fn the_follower_closes_a_gap_within_the_limits_without_overshoot_or_passing_a_limit() {
    use pa_robots::ur::script::{follower, FollowerSettings};
    // The limits the driver would send, read back off the program.
    let settings = FollowerSettings {
        velocity_limits_rad_s: [1.0; 6],
        acceleration_limits_rad_s2: [2.0; 6],
        lower_rad: [-0.2; 6],
        upper_rad: [0.2; 6],
        ..Default::default()
    };
    let script = follower(&settings);
    // A target 0.15 rad away at rest (after a pause), and one beyond the
    // upper limit approached at speed.
    for (target, speed) in [(0.15f64, 0.0f64), (0.5, 1.0)] {
        let mut f = Follower::from_script(&script, [0.0; 6]);
        let (mut top, mut fastest, mut change) = (f64::MIN, 0.0f64, 0.0f64);
        let mut before = 0.0;
        for k in 0..500 {
            let q = (target.min(speed * 0.008 * k as f64 + 0.15)).min(target);
            f.step(Some(([q; 6], [0.0; 6])));
            top = top.max(f.c[0]);
            fastest = fastest.max(f.v[0].abs());
            change = change.max((f.v[0] - before).abs() / 0.008);
            before = f.v[0];
        }
        assert!(top <= target.min(0.2) + 1e-4, "overshoot to {top}");
        assert!(
            fastest <= 1.0 + 1e-9 && change <= 2.0 + 1e-9,
            "{fastest} {change}"
        );
        assert!(
            (f.c[0] - target.min(0.2)).abs() < 1e-6,
            "ends at {}",
            f.c[0]
        );
    }
}
