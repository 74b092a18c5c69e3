//! The ROS 2 driver against a fake ros2_control on a private DDS domain on
//! 127.0.0.1 (`pa_testkit::ros2_control`): a node that subscribes to each
//! controller's trajectory topic, moves its joints along what it receives,
//! publishes `/joint_states` at 100 Hz and a `bgr8` camera image, as the
//! real controller manager and a camera driver do.

use std::collections::BTreeMap;
use std::thread;
use std::time::{Duration, Instant};

use pa_core::{Cancel, Robot};
use pa_robots::camera::Cameras;
use pa_robots::dds::DdsNetwork;
use pa_robots::ros2::{ControlInterface, Ros2Robot, Ros2Settings};
use pa_testkit::ros2_control::{FakeRos2Control, IMAGE_TOPIC};

use crate::common;
use common::smooth_move;

fn ur3() -> pa_core::Embodiment {
    pa_embodiment::shipped("ur3-bimanual").unwrap()
}

/// The robot's names: the embodiment's with `_joint` appended.
fn settings(domain: u16, e: &pa_core::Embodiment) -> Ros2Settings {
    let mut s = Ros2Settings::for_embodiment(e);
    s.network = DdsNetwork::loopback(domain);
    // The topic interface (the action one is tested in ros2_action.rs).
    s.control = ControlInterface::Topic;
    s.image_topic = Some(IMAGE_TOPIC.into());
    s.connect_timeout_s = 10.0;
    for a in &e.arms {
        for j in &a.joint_names {
            s.ros_names.insert(j.clone(), format!("{j}_joint"));
        }
    }
    s
}

/// The fake's initial joints: the ready pose, 0.01 rad further per joint.
fn initial(e: &pa_core::Embodiment) -> BTreeMap<String, f64> {
    let ready = e.ready_joints();
    let mut q = BTreeMap::new();
    for (a, arm) in e.arms.iter().enumerate() {
        let o = e.arm_offset(a);
        for (k, j) in arm.joint_names.iter().enumerate() {
            q.insert(format!("{j}_joint"), ready[o + k] + 0.01 * (k + 1) as f64);
        }
    }
    q
}

fn rig(domain: u16, stall_after_s: Option<f64>, cancel: Cancel) -> (FakeRos2Control, Ros2Robot) {
    let e = ur3();
    let s = settings(domain, &e);
    let topics = s.controllers.iter().map(|c| c.topic.clone()).collect();
    let fake = FakeRos2Control::start(domain, topics, initial(&e), stall_after_s);
    let cameras = common::ros2_cameras(&s);
    let robot = Ros2Robot::connect(&e, s, cameras, 0.25, cancel).unwrap();
    (fake, robot)
}

#[test]
fn both_controllers_get_their_joints_trajectory_and_the_state_and_frame_are_read() {
    let (fake, mut robot) = rig(41, None, Cancel::new());
    let e = ur3();
    let o = robot.observe().unwrap();
    // Joints by the robot's names, in the embodiment's order.
    let q0 = initial(&e);
    assert!((o.joints.positions[0] - q0["left_shoulder_pan_joint"]).abs() < 1e-12);
    assert!((o.joints.positions[7 + 5] - q0["right_wrist_3_joint"]).abs() < 1e-12);
    // The bgr8 frame, its row padding dropped, as RGB.
    assert_eq!((o.image.width, o.image.height), (3, 2));
    assert_eq!(&o.image.rgb[..6], &[200, 100, 0, 200, 100, 10]);
    assert_eq!(&o.image.rgb[15..18], &[200, 101, 20]);

    let t = smooth_move(&e, &o.joints.positions, 0.1, 1.5);
    let report = robot.execute(&t).unwrap();
    let got = fake.received_n(2);
    assert_eq!(got.len(), 2, "one message per controller");
    for (a, arm) in e.arms.iter().enumerate() {
        let (topic, m) = &got[a];
        assert_eq!(
            topic,
            &format!("/{}_joint_trajectory_controller/joint_trajectory", arm.name)
        );
        let names: Vec<String> = arm
            .joint_names
            .iter()
            .map(|j| format!("{j}_joint"))
            .collect();
        assert_eq!(m.joint_names, names);
        // Both controllers start at one stamp, set ahead of sending.
        assert_eq!(m.header.stamp, got[0].1.header.stamp, "one start for both");
        assert!(m.header.stamp.sec > 0, "a start stamp, not zero");
        assert_eq!(
            m.points.len(),
            t.times_s.len() - 1,
            "every point after the start"
        );
        let last = m.points.last().unwrap();
        assert!((last.time_from_start.seconds() - 1.5).abs() < 1e-9);
        let o = e.arm_offset(a);
        for (k, p) in m.points.iter().enumerate() {
            assert_eq!(p.positions, t.positions[k + 1][o..o + 6].to_vec());
            // The smooth path's velocities and accelerations, so the
            // controller interpolates it with its quintic spline.
            assert_eq!((p.velocities.len(), p.accelerations.len()), (6, 6));
            assert!(p.velocities.iter().all(|v| v.is_finite()));
        }
    }
    // The arm got there (within the goal tolerance: the execution ends
    // once every joint is), and the record says so.
    let end = t.positions.last().unwrap();
    let measured = report.executed.positions.last().unwrap();
    for (k, name) in e.joint_names().iter().enumerate() {
        if !name.ends_with("gripper") {
            assert!(
                (measured[k] - end[k]).abs() <= pa_core::Tolerances::default().goal_rad,
                "{name}: {} vs {}",
                measured[k],
                end[k]
            );
        }
    }
    assert!(
        report.executed.times_s.len() > 100,
        "the state was recorded through the motion"
    );
    assert!(
        report
            .events
            .iter()
            .any(|e| e.contains("left_gripper, right_gripper")),
        "{:?}",
        report.events
    );
}

#[test]
fn an_over_limit_trajectory_never_reaches_the_wire() {
    let (fake, mut robot) = rig(42, None, Cancel::new());
    let e = ur3();
    let q = robot.observe().unwrap().joints.positions;
    // 0.5 rad in 0.5 s: over a quarter of the UR3's speed limits.
    let err = robot
        .execute(&smooth_move(&e, &q, 0.5, 0.5))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("refused, nothing sent") && err.contains("25% of its limit"),
        "{err}"
    );
    // Starting away from where the robot is.
    let mut away = smooth_move(&e, &q, 0.1, 2.0);
    for row in &mut away.positions {
        row[2] += 0.2;
    }
    let err = robot.execute(&away).unwrap_err().to_string();
    assert!(err.contains("the robot is at"), "{err}");
    thread::sleep(Duration::from_millis(300));
    assert!(fake.received().is_empty(), "nothing was published");
    assert!(robot.sent().is_empty());
}

/// The hold the stop path sends each controller: one point at the last
/// measured position, at rest.
fn assert_holds(fake: &FakeRos2Control) {
    let got = fake.received_n(4);
    assert_eq!(got.len(), 4, "the motion and the hold, per controller");
    for (topic, hold) in &got[2..] {
        assert!(topic.contains("joint_trajectory_controller"));
        assert_eq!(hold.points.len(), 1, "{hold:?}");
        let p = &hold.points[0];
        assert_eq!(p.velocities, vec![0.0; 6]);
        assert!(p.time_from_start.seconds() >= 0.1);
        assert_eq!(hold.joint_names.len(), 6);
    }
}

#[test]
fn a_controller_that_does_not_execute_is_caught_by_the_monitor() {
    // Subscribed, so "connected", but inactive: the arm never moves.
    let e = ur3();
    let s = settings(47, &e);
    let topics = s.controllers.iter().map(|c| c.topic.clone()).collect();
    let fake = FakeRos2Control::start_with(47, topics, initial(&e), None, true);
    let mut robot =
        Ros2Robot::connect(&e, s.clone(), common::ros2_cameras(&s), 0.25, Cancel::new()).unwrap();
    let q = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&e, &q, 0.5, 2.0);
    let started = Instant::now();
    let err = robot.execute(&t).unwrap_err();
    let took = started.elapsed();
    let pa_core::Error::Execution(report) = err else {
        panic!("not an execution failure: {err}");
    };
    let f = report.fault.clone().unwrap();
    assert_eq!(f.kind, pa_core::FaultKind::PathDeviation);
    assert_eq!(f.arm.as_deref(), Some("left"));
    let text = f.to_string();
    assert!(
        text.contains("left_shoulder_pan") && text.contains("joint_trajectory_controller"),
        "{text}"
    );
    // The command leaves the 0.1 rad tolerance 0.56 s in; with 0.15 s of lag
    // the fault is seen about 0.7 s after the trajectory went out.
    eprintln!(
        "an unmoving arm was stopped {:.0} ms after the trajectory was sent",
        took.as_secs_f64() * 1e3
    );
    // Well before the motion's end (2 s) and its goal check (2.5 s): the
    // path check caught it (the margin is for a loaded machine).
    assert!(took < Duration::from_secs_f64(1.8), "{took:?}");
    // What was measured before it is kept, and both controllers got a hold.
    assert!(report.executed.times_s.len() > 30);
    assert_holds(&fake);
}

#[test]
fn a_stalled_joint_state_stream_takes_the_stop_path() {
    let (fake, mut robot) = rig(43, Some(0.4), Cancel::new());
    let e = ur3();
    let q = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&e, &q, 0.1, 2.0);
    let started = Instant::now();
    let err = robot.execute(&t).unwrap_err().to_string();
    assert!(
        err.contains("stale state") && err.contains("/joint_states"),
        "{err}"
    );
    assert!(
        started.elapsed() < Duration::from_secs_f64(1.5),
        "stopped before the motion's end"
    );
    assert_holds(&fake);
    // The hold is where the arm was last seen: part of the way along.
    let hold = &fake.received()[2].1.points[0].positions;
    let (from, to) = (q[0], t.positions.last().unwrap()[0]);
    assert!(
        hold[0] > from + 0.001 && hold[0] < to - 0.001,
        "{} in ({from}, {to})",
        hold[0]
    );
}

#[test]
fn ctrl_c_holds_the_arms() {
    let cancel = Cancel::new();
    let (fake, mut robot) = rig(44, None, cancel.clone());
    let e = ur3();
    let q = robot.observe().unwrap().joints.positions;
    let t = smooth_move(&e, &q, 0.1, 2.0);
    let c = cancel.clone();
    thread::spawn(move || {
        thread::sleep(Duration::from_millis(500));
        c.cancel();
    });
    let err = robot.execute(&t).unwrap_err().to_string();
    assert!(err.contains("stopped by the user"), "{err}");
    assert_holds(&fake);
}

#[test]
fn a_controller_nobody_runs_and_an_unreported_joint_are_clear_errors() {
    let e = ur3();
    let mut s = settings(45, &e);
    s.connect_timeout_s = 1.5;
    let topics = vec![s.controllers[0].topic.clone()];
    let _fake = FakeRos2Control::start(45, topics, initial(&e), None);
    let err = Ros2Robot::connect(&e, s.clone(), common::ros2_cameras(&s), 0.25, Cancel::new())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("nothing subscribes to /right_joint_trajectory_controller/joint_trajectory"),
        "{err}"
    );
    s.ros_names
        .insert("left_elbow".into(), "elbow_joint".into());
    let err = Ros2Robot::connect(&e, s.clone(), common::ros2_cameras(&s), 0.25, Cancel::new())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("does not report \"elbow_joint\""), "{err}");
}

#[test]
fn a_dry_run_checks_and_reports_without_a_network() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let camera = common::still_camera(dir.path(), 4, 3);
    let mut s = Ros2Settings::for_embodiment(&e);
    s.image_topic = None;
    let mut robot = Ros2Robot::dry_run(&e, s, camera, 0.25).unwrap();
    assert!(robot.name().contains("dry run"));
    let q = robot.observe().unwrap().joints.positions;
    assert_eq!(q, e.ready_joints());
    let t = smooth_move(&e, &q, 0.1, 2.0);
    let report = robot.execute(&t).unwrap();
    assert!(report.events.iter().any(|e| e.contains("nothing was sent")));
    assert_eq!(
        robot.observe().unwrap().joints.positions,
        *t.positions.last().unwrap()
    );
    let fast = smooth_move(&e, t.positions.last().unwrap(), 0.5, 0.5);
    assert!(
        robot.execute(&fast).is_err(),
        "a dry run refuses what a real one would"
    );
}

#[test]
fn a_settings_file_names_topics_and_joints_and_an_unknown_joint_is_refused() {
    let e = ur3();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ros2.toml");
    std::fs::write(
        &path,
        r#"
domain_id = 7
interface = "127.0.0.1"
image_topic = "/camera/image_raw"
[[controllers]]
topic = "/arms_controller/joint_trajectory"
joints = ["left_shoulder_pan", "right_shoulder_pan"]
[ros_names]
left_shoulder_pan = "left_shoulder_pan_joint"
"#,
    )
    .unwrap();
    let s = Ros2Settings::load(&path, &e).unwrap();
    assert_eq!(s.network, DdsNetwork::loopback(7));
    assert_eq!(s.controllers.len(), 1);
    assert_eq!(s.ros_name("left_shoulder_pan"), "left_shoulder_pan_joint");
    assert_eq!(s.ros_name("right_shoulder_pan"), "right_shoulder_pan");
    assert_eq!(s.joint_states_topic, "/joint_states");
    assert_eq!(
        s.camera_settings("third-person")["image_topic"].source,
        "ros2:/camera/image_raw"
    );
    let frame = dir.path().join("frame.png");
    image::save_buffer(&frame, &[0u8; 3], 1, 1, image::ExtendedColorType::Rgb8).unwrap();
    let mut bad = s.clone();
    bad.controllers[0].joints.push("left_knee".into());
    let err = Ros2Robot::dry_run(
        &e,
        bad,
        Cameras::files(&frame, "third-person").unwrap(),
        0.25,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        err.contains("drives \"left_knee\", which ur3-bimanual does not have"),
        "{err}"
    );
    std::fs::write(&path, "domain_id = 7\ncontrolers = []\n").unwrap();
    let err = Ros2Settings::load(&path, &e).err().unwrap().to_string();
    assert!(err.contains("controlers"), "{err}");
}

#[test]
fn a_robot_whose_joint_state_is_unstamped_gets_trajectories_that_start_on_receipt() {
    let e = ur3();
    let s = settings(48, &e);
    let topics = s.controllers.iter().map(|c| c.topic.clone()).collect();
    let fake = FakeRos2Control::start_unstamped(48, topics, initial(&e));
    let mut robot =
        Ros2Robot::connect(&e, s.clone(), common::ros2_cameras(&s), 0.25, Cancel::new()).unwrap();
    let q = robot.observe().unwrap().joints.positions;
    let report = robot
        .execute(&common::smooth_move(&e, &q, 0.05, 0.5))
        .unwrap();
    assert_eq!(report.fault, None);
    // Its clock is not known: no stamp on this machine's clock.
    let got = fake.received();
    assert!(got.len() >= 2);
    assert!(got
        .iter()
        .all(|(_, m)| m.header.stamp.sec == 0 && m.header.stamp.nanosec == 0));
    assert!(report
        .events
        .iter()
        .any(|l| l.contains("the joint state carries no stamps")));
}
