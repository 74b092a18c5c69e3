//! The oracle reasoner's plans, prompts and verdicts from the simulator state.

use pa_core::{Image, JointState, Observation, Reasoner, VerdictKind};
use pa_sim::robot::lock;
use pa_sim::scene::Hold;
use pa_sim::*;

fn observation() -> Observation {
    Observation {
        image: Image::filled(2, 2, [0, 0, 0]),
        joints: JointState {
            names: vec![],
            positions: vec![],
        },
        cameras: Vec::new(),
    }
}

#[test]
fn plans_follow_the_scene() {
    let world = shared_world(ur3::embodiment(), Task::PickCube, 1);
    let mut oracle = OracleReasoner::new(world.clone());
    let plan = oracle.plan("pick the cube", &observation()).unwrap();
    let names: Vec<&str> = plan.subtasks.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["grasp the cube", "lift the cube"]);
    // Once the cube is held, only the lift is left.
    {
        let mut w = lock(&world).unwrap();
        let scene = w.snapshot();
        let e = w.embodiment().clone();
        let tcp = e.tcp(0, &scene.joints);
        let mut held = scene.clone();
        held.holds.push(Hold::Single {
            object: 0,
            arm: 0,
            object_in_tcp: tcp.inverse() * scene.objects[0].pose(),
        });
        *w = SimWorld::new(e, held);
    }
    let plan = oracle.plan("pick the cube", &observation()).unwrap();
    assert_eq!(plan.subtasks.len(), 1);
    assert_eq!(plan.subtasks[0].name, "lift the cube");
    assert!(oracle.plan("juggle three oranges", &observation()).is_err());
}

#[test]
fn verdicts_retry_a_missed_grasp_and_replan_a_lost_object() {
    let world = shared_world(ur3::embodiment(), Task::PickCube, 2);
    let mut oracle = OracleReasoner::new(world.clone());
    let o = observation();
    let grasp = Step::new(Skill::Grasp, "cube").subtask();
    let lift = Step::new(Skill::Lift, "cube").subtask();
    let v = oracle.judge("pick the cube", &grasp, &o, &o).unwrap();
    assert_eq!(v.kind, VerdictKind::Retry, "{}", v.reason);
    let v = oracle.judge("pick the cube", &lift, &o, &o).unwrap();
    assert_eq!(v.kind, VerdictKind::Replan, "{}", v.reason);
}

#[test]
fn verdict_aborts_when_the_object_left_the_table_and_continues_when_done() {
    let world = shared_world(ur3::embodiment(), Task::PushCube, 3);
    let mut oracle = OracleReasoner::new(world.clone());
    let o = observation();
    let push = Step::new(Skill::PushToZone, "cube").subtask();
    let (e, mut scene) = {
        let w = lock(&world).unwrap();
        (w.embodiment().clone(), w.snapshot())
    };
    let zone = scene.zone.unwrap();
    scene.objects[0].position_m.x = zone.centre_m.x;
    scene.objects[0].position_m.y = zone.centre_m.y;
    *lock(&world).unwrap() = SimWorld::new(e.clone(), scene.clone());
    assert_eq!(
        oracle.judge("push the cube", &push, &o, &o).unwrap().kind,
        VerdictKind::Continue
    );
    scene.objects[0].position_m = glam::DVec3::new(0.3, 2.0, -1.0);
    *lock(&world).unwrap() = SimWorld::new(e, scene);
    let v = oracle.judge("push the cube", &push, &o, &o).unwrap();
    assert_eq!(v.kind, VerdictKind::Abort);
    assert!(v.reason.contains("fell off"));
}

#[test]
fn prompts_name_the_acting_arm_objects_and_constraints() {
    let world = shared_world(ur3::embodiment(), Task::PickCube, 4);
    let mut oracle = OracleReasoner::new(world);
    let p = oracle
        .video_prompt(
            "pick the cube",
            &Step::new(Skill::Grasp, "cube").subtask(),
            &observation(),
        )
        .unwrap();
    assert!(p.contains("bimanual UR3"));
    assert!(p.contains("the cube is at"));
    assert!(p.contains("stays still"));
    assert!(p.contains("gravity"));
}

#[test]
fn the_simulated_robot_refuses_malformed_trajectories() {
    use pa_core::{Robot, Trajectory};
    let world = shared_world(ur3::embodiment(), Task::PickCube, 5);
    let e = ur3::embodiment();
    let mut robot = SimRobot::new(world, ur3::third_person_camera(), Default::default());
    let names = e.joint_names();
    let good = pa_core::Robot::observe(&mut robot)
        .unwrap()
        .joints
        .positions;
    let mut bad = good.clone();
    bad[0] = f64::NAN;
    let nan = Trajectory {
        joint_names: names.clone(),
        times_s: vec![0.0, 1.0],
        positions: vec![good.clone(), bad],
    };
    assert!(robot.execute(&nan).is_err());
    let wrong_names = Trajectory {
        joint_names: vec!["a".into()],
        times_s: vec![0.0],
        positions: vec![vec![0.0]],
    };
    assert!(robot.execute(&wrong_names).is_err());
    // A target far outside the limits is clamped: the arm never passes them,
    // and, as it cannot follow, the execution monitor says so, naming the arm.
    let mut far = good.clone();
    far[2] = 100.0;
    let t = Trajectory {
        joint_names: names.clone(),
        times_s: vec![0.0, 2.0],
        positions: vec![good.clone(), far],
    };
    let pa_core::Error::Execution(report) = robot.execute(&t).unwrap_err() else {
        panic!("not an execution failure");
    };
    let fault = report.fault.clone().unwrap();
    assert_eq!(fault.kind, pa_core::FaultKind::PathDeviation);
    assert_eq!(fault.arm.as_deref(), Some("left"));
    assert_eq!(fault.joint.as_deref(), Some(names[2].as_str()));
    // A motion within the limits is followed and completes.
    let now = pa_core::Robot::observe(&mut robot)
        .unwrap()
        .joints
        .positions;
    let mut near = now.clone();
    near[0] += 0.2;
    let fine = Trajectory {
        joint_names: names,
        times_s: vec![0.0, 2.0],
        positions: vec![now, near],
    };
    assert_eq!(robot.execute(&fine).unwrap().fault, None);
    let limit = e.joint_limits()[2].upper;
    assert!(report
        .executed
        .positions
        .iter()
        .all(|q| q[2] <= limit + 1e-9));
}

#[test]
fn an_object_out_of_reach_aborts_and_a_dropped_first_object_replans() {
    let world = shared_world(ur3::embodiment(), Task::PickTwoBalls, 2);
    let mut oracle = OracleReasoner::new(world.clone());
    let o = observation();
    let instruction = Task::PickTwoBalls.instruction();
    let lift_right = Step::new(Skill::Lift, "right ball").subtask();
    let (e, scene) = {
        let w = lock(&world).unwrap();
        (w.embodiment().clone(), w.snapshot())
    };
    // Nothing is held: judging the last step sends the plan back to the start.
    let v = oracle.judge(instruction, &lift_right, &o, &o).unwrap();
    assert_eq!(v.kind, VerdictKind::Replan, "{}", v.reason);
    assert!(v.reason.contains("grasp the left ball"), "{}", v.reason);
    // A ball rolled to the far edge of the table: no arm reaches it.
    let mut far = scene;
    far.objects[0].position_m = glam::DVec3::new(0.75, 0.0, far.objects[0].position_m.z);
    *lock(&world).unwrap() = SimWorld::new(e, far);
    let v = oracle.judge(instruction, &lift_right, &o, &o).unwrap();
    assert_eq!(v.kind, VerdictKind::Abort, "{}", v.reason);
    assert!(v.reason.contains("out of the arms' reach"), "{}", v.reason);
}

/// The pick-the-cube world with `arm`'s tool centre pointing down at
/// `offset_m` from the cube's centre, its gripper commanded `closed` at
/// `opening_m`, settled a few physics steps; and the arm.
fn gripper_near_cube(
    seed: u64,
    offset_m: glam::DVec3,
    closed: bool,
    opening_m: f64,
) -> (SharedWorld, usize) {
    let world = shared_world(ur3::embodiment(), Task::PickCube, seed);
    {
        let mut w = lock(&world).unwrap();
        let e = w.embodiment().clone();
        let mut scene = w.snapshot();
        let cube = scene.objects[0].position_m;
        let arm = pa_sim::demo::arm_for(&e, cube.y);
        let target = pa_sim::ik::tcp_pointing_down(cube + offset_m, std::f64::consts::FRAC_PI_2);
        let q = pa_sim::ik::solve_tcp(&e, arm, &target, &scene.joints).expect("IK near the cube");
        let o = e.arm_offset(arm);
        scene.joints[o..o + q.len()].copy_from_slice(&q);
        scene.joints[e.gripper_index(arm)] = opening_m;
        scene.gripper_closed[arm] = closed;
        *w = SimWorld::new(e, scene);
        w.settle(3);
    }
    let arm = {
        let w = lock(&world).unwrap();
        let y = w.snapshot().objects[0].position_m.y;
        pa_sim::demo::arm_for(w.embodiment(), y)
    };
    (world, arm)
}

fn grasp_verdict(world: &SharedWorld) -> pa_core::Verdict {
    let mut oracle = OracleReasoner::new(world.clone());
    let o = observation();
    let grasp = Step::new(Skill::Grasp, "cube").subtask();
    oracle.judge("pick the cube", &grasp, &o, &o).unwrap()
}

#[test]
fn a_missed_grasp_says_whether_the_gripper_closed_and_where() {
    let name = |arm: usize| if arm == 0 { "left" } else { "right" };
    // Around the cube, but the gripper never closed.
    let (world, arm) = gripper_near_cube(2, glam::DVec3::ZERO, false, 0.1);
    let v = grasp_verdict(&world);
    assert_eq!(v.kind, VerdictKind::Retry, "{}", v.reason);
    assert!(
        v.reason
            .contains(&format!("the {} gripper never closed", name(arm))),
        "{}",
        v.reason
    );
    assert!(!v.reason.contains("closed but"), "{}", v.reason);
    // Closed 4 cm beside the cube's face.
    let (world, arm) = gripper_near_cube(2, glam::DVec3::new(0.06, 0.0, 0.0), true, 0.0);
    let v = grasp_verdict(&world);
    assert_eq!(v.kind, VerdictKind::Retry, "{}", v.reason);
    assert!(
        v.reason
            .contains(&format!("the {} gripper closed beside the cube", name(arm))),
        "{}",
        v.reason
    );
    // Closed far from it, on nothing.
    let (world, _) = gripper_near_cube(2, glam::DVec3::new(0.0, 0.0, 0.15), true, 0.0);
    let v = grasp_verdict(&world);
    assert!(v.reason.contains("closed on nothing"), "{}", v.reason);
    // Closing, but not yet closed when the motion ended (a slow gripper).
    let (world, _) = gripper_near_cube(2, glam::DVec3::new(0.0, 0.0, 0.15), true, 0.08);
    let v = grasp_verdict(&world);
    assert!(v.reason.contains("still closing"), "{}", v.reason);
    // Closed above it: the fingertips end over its top.
    let (world, _) = gripper_near_cube(2, glam::DVec3::new(0.0, 0.0, 0.05), true, 0.0);
    let v = grasp_verdict(&world);
    assert!(v.reason.contains("closed above the cube"), "{}", v.reason);
    // At the ready pose nothing closed at all.
    let world = shared_world(ur3::embodiment(), Task::PickCube, 2);
    let v = grasp_verdict(&world);
    assert!(v.reason.contains("never closed"), "{}", v.reason);
}
