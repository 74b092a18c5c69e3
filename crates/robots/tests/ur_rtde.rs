//! The UR driver against a fake controller on 127.0.0.1 that speaks RTDE
//! byte for byte (written here independently of the client): setup,
//! 125 Hz data packages, the script port, and a follower that moves the arm
//! to the registered targets while the counter advances.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::Duration;

use pa_core::{Cancel, Robot, Trajectory};
use pa_robots::camera::ImageSource;
use pa_robots::ur::{UrConnection, UrRobot};

#[derive(Default)]
struct Controller {
    actual_q: [f64; 6],
    target_q: [f64; 6],
    counter: i32,
    follower_running: bool,
    stale_cycles: u32,
    scripts: Vec<String>,
    /// Every input data package: six targets and the counter.
    inputs: Vec<([f64; 6], i32)>,
    outputs_sent: usize,
    /// Stop streaming outputs after this many (a stalled controller).
    stall_after: Option<usize>,
    watchdog_stops: usize,
    client_stops: usize,
}

struct FakeUr {
    state: Arc<Mutex<Controller>>,
    rtde_port: u16,
    script_port: u16,
}

fn packet(command: u8, payload: &[u8]) -> Vec<u8> {
    let mut out = ((payload.len() + 3) as u16).to_be_bytes().to_vec();
    out.push(command);
    out.extend_from_slice(payload);
    out
}

fn read_packet(s: &mut TcpStream) -> std::io::Result<(u8, Vec<u8>)> {
    let mut h = [0u8; 3];
    s.read_exact(&mut h)?;
    let size = u16::from_be_bytes([h[0], h[1]]) as usize;
    let mut p = vec![0u8; size - 3];
    s.read_exact(&mut p)?;
    Ok((h[2], p))
}

impl FakeUr {
    fn start(initial_q: [f64; 6], stall_after: Option<usize>) -> Self {
        let state = Arc::new(Mutex::new(Controller {
            actual_q: initial_q,
            target_q: initial_q,
            stall_after,
            ..Default::default()
        }));
        let rtde = TcpListener::bind("127.0.0.1:0").unwrap();
        let script = TcpListener::bind("127.0.0.1:0").unwrap();
        let (rtde_port, script_port) = (
            rtde.local_addr().unwrap().port(),
            script.local_addr().unwrap().port(),
        );
        let st = state.clone();
        thread::spawn(move || {
            for conn in script.incoming() {
                let mut text = String::new();
                if conn.unwrap().read_to_string(&mut text).is_ok() {
                    let mut s = st.lock().unwrap();
                    s.scripts.push(text);
                    s.follower_running = true;
                    s.stale_cycles = 0;
                }
            }
        });
        let st = state.clone();
        thread::spawn(move || {
            let (stream, _) = rtde.accept().unwrap();
            let writer = Arc::new(Mutex::new(stream.try_clone().unwrap()));
            let streaming = Arc::new(AtomicBool::new(false));
            // The 125 Hz output stream, and the follower program's cycle.
            let (w, on, s2) = (writer.clone(), streaming.clone(), st.clone());
            thread::spawn(move || loop {
                thread::sleep(Duration::from_millis(8));
                let mut s = s2.lock().unwrap();
                if s.follower_running {
                    if s.counter < 0 {
                        s.follower_running = false;
                        s.client_stops += 1;
                    } else if s.counter > 0 {
                        s.actual_q = s.target_q;
                        s.stale_cycles += 1;
                        if s.stale_cycles > 12 {
                            s.follower_running = false;
                            s.watchdog_stops += 1;
                        }
                    }
                }
                if !on.load(Ordering::SeqCst) || s.stall_after.is_some_and(|n| s.outputs_sent >= n)
                {
                    continue;
                }
                s.outputs_sent += 1;
                let mut p = vec![1u8];
                p.extend_from_slice(&(s.outputs_sent as f64 * 0.008).to_be_bytes());
                for v in s.actual_q.iter().chain(&s.target_q) {
                    p.extend_from_slice(&v.to_be_bytes());
                }
                p.extend_from_slice(&7i32.to_be_bytes()); // robot_mode: running
                p.extend_from_slice(&1i32.to_be_bytes()); // safety_mode: normal
                drop(s);
                if w.lock().unwrap().write_all(&packet(b'U', &p)).is_err() {
                    return;
                }
            });
            let mut reader = stream;
            while let Ok((command, payload)) = read_packet(&mut reader) {
                let reply = match command {
                    b'V' => Some(vec![
                        (u16::from_be_bytes([payload[0], payload[1]]) == 2) as u8,
                    ]),
                    b'v' => Some(
                        [5u32, 11, 0, 0]
                            .iter()
                            .flat_map(|v| v.to_be_bytes())
                            .collect(),
                    ),
                    b'O' => {
                        let names = String::from_utf8(payload[8..].to_vec()).unwrap();
                        let types: Vec<&str> = names
                            .split(',')
                            .map(|n| match n {
                                "timestamp" => "DOUBLE",
                                "actual_q" | "target_q" => "VECTOR6D",
                                "robot_mode" | "safety_mode" => "INT32",
                                _ => "NOT_FOUND",
                            })
                            .collect();
                        let mut r = vec![1u8];
                        r.extend_from_slice(types.join(",").as_bytes());
                        Some(r)
                    }
                    b'I' => {
                        let names = String::from_utf8(payload).unwrap();
                        let types: Vec<&str> = names
                            .split(',')
                            .map(|n| {
                                if n.starts_with("input_double_register_") {
                                    "DOUBLE"
                                } else {
                                    "INT32"
                                }
                            })
                            .collect();
                        let mut r = vec![2u8];
                        r.extend_from_slice(types.join(",").as_bytes());
                        Some(r)
                    }
                    b'S' => {
                        streaming.store(true, Ordering::SeqCst);
                        Some(vec![1])
                    }
                    b'P' => {
                        streaming.store(false, Ordering::SeqCst);
                        Some(vec![1])
                    }
                    b'U' => {
                        assert_eq!(payload[0], 2, "inputs use the input recipe");
                        let q: [f64; 6] = std::array::from_fn(|k| {
                            f64::from_be_bytes(payload[1 + 8 * k..9 + 8 * k].try_into().unwrap())
                        });
                        let counter = i32::from_be_bytes(payload[49..53].try_into().unwrap());
                        let mut s = st.lock().unwrap();
                        s.inputs.push((q, counter));
                        if counter != s.counter {
                            s.stale_cycles = 0;
                        }
                        s.counter = counter;
                        if counter >= 0 {
                            s.target_q = q;
                        }
                        None
                    }
                    other => panic!("unexpected command {}", other as char),
                };
                if let Some(r) = reply {
                    writer
                        .lock()
                        .unwrap()
                        .write_all(&packet(command, &r))
                        .unwrap();
                }
            }
        });
        Self {
            state,
            rtde_port,
            script_port,
        }
    }

    fn connection(&self) -> UrConnection {
        let mut c = UrConnection::new("127.0.0.1");
        c.rtde_port = self.rtde_port;
        c.script_port = self.script_port;
        c.timeout = Duration::from_millis(300);
        c
    }
}

/// Waits (up to 5 s) until the fake has taken in the client's stop: the
/// fake reads on its own thread, so the last packets may still be in flight.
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

fn camera() -> (tempfile::TempDir, ImageSource) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame.png");
    image::save_buffer(
        &path,
        &[90u8; 8 * 6 * 3],
        8,
        6,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    let source = ImageSource::open(&path).unwrap();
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

/// Two fake controllers for the UR3 pair (the first stops streaming after
/// `stall_first` packages, if given) and the driver connected to them.
struct Rig {
    e: pa_core::Embodiment,
    fakes: [FakeUr; 2],
    robot: UrRobot,
    _camera_dir: tempfile::TempDir,
}

fn rig(stall_first: Option<usize>, cancel: Cancel) -> Rig {
    let e = ur3();
    let fakes = [
        FakeUr::start(ready_arm(&e, 0), stall_first),
        FakeUr::start(ready_arm(&e, 1), None),
    ];
    let (dir, cam) = camera();
    let connections = fakes.iter().map(FakeUr::connection).collect();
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
    } = rig(None, Cancel::new());
    let now = robot.observe().unwrap();
    assert_eq!(now.joints.positions, e.ready_joints());
    assert_eq!((now.image.width, now.image.height), (8, 6));
    // 0.05 rad in 0.5 s: within a quarter of the UR3's limits.
    let t = smooth_move(&now.joints.positions, e.joint_names(), 0.05, 0.5);
    let report = robot.execute(&t).unwrap();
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
        assert!(script.contains("servoj(q, 0, 0, 0.008, 0.1, 300)") && script.contains("stopj(2)"));
        // First the present position with counter 0, then targets counting
        // up by one per cycle, then the stop.
        assert_eq!(s.inputs[0].1, 0);
        assert_eq!(s.inputs[0].0, ready_arm(&e, a));
        let counters: Vec<i32> = s.inputs.iter().map(|i| i.1).collect();
        let n = counters.len();
        assert_eq!(counters[n - 1], -1);
        assert!(
            counters[1..n - 1].windows(2).all(|w| w[1] == w[0] + 1),
            "{counters:?}"
        );
        // The arm ended where the trajectory ends.
        let o = e.arm_offset(a);
        let end = &t.positions.last().unwrap()[o..o + 6];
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
    assert!(report
        .events
        .iter()
        .any(|e| e.contains("grippers are not driven")));
}

#[test]
fn an_over_limit_trajectory_never_reaches_the_wire() {
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(None, Cancel::new());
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

#[test]
fn a_stalled_controller_takes_the_stop_path() {
    // The first controller stops streaming about 30 cycles into the motion.
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(Some(32), Cancel::new());
    let now = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&now, e.joint_names(), 0.05, 1.0);
    let err = robot.execute(&t).unwrap_err().to_string();
    assert!(err.contains("stalled"), "{err}");
    for fake in &fakes {
        wait_for_stop(fake);
        thread::sleep(Duration::from_millis(50));
        let s = fake.state.lock().unwrap();
        // Both followers ended: the stop was sent to each controller, and
        // neither arm is following targets any more.
        assert_eq!(
            s.inputs.last().unwrap().1,
            -1,
            "the stop reached the controller"
        );
        assert!(!s.follower_running);
        assert!(s.inputs.len() < 120, "streaming went on after the stall");
    }
}

#[test]
fn a_cancelled_run_stops_both_arms() {
    let cancel = Cancel::new();
    let Rig {
        e,
        fakes,
        mut robot,
        _camera_dir,
    } = rig(None, cancel.clone());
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
    } = rig(None, Cancel::new());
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
