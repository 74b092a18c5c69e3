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
    }
}

#[test]
fn plans_follow_the_scene() {
    let world = shared_world(Task::PickCube, 1);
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
    assert!(oracle.plan("fold the tissue", &observation()).is_err());
}

#[test]
fn verdicts_retry_a_missed_grasp_and_replan_a_lost_object() {
    let world = shared_world(Task::PickCube, 2);
    let mut oracle = OracleReasoner::new(world.clone());
    let o = observation();
    let grasp = Step::GraspCube.subtask();
    let lift = Step::LiftCube.subtask();
    let v = oracle.judge("pick the cube", &grasp, &o, &o).unwrap();
    assert_eq!(v.kind, VerdictKind::Retry, "{}", v.reason);
    let v = oracle.judge("pick the cube", &lift, &o, &o).unwrap();
    assert_eq!(v.kind, VerdictKind::Replan, "{}", v.reason);
}

#[test]
fn verdict_aborts_when_the_object_left_the_table_and_continues_when_done() {
    let world = shared_world(Task::PushCube, 3);
    let mut oracle = OracleReasoner::new(world.clone());
    let o = observation();
    let push = Step::PushCubeToZone.subtask();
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
    let world = shared_world(Task::PickCube, 4);
    let mut oracle = OracleReasoner::new(world);
    let p = oracle
        .video_prompt("pick the cube", &Step::GraspCube.subtask(), &observation())
        .unwrap();
    assert!(p.contains("bimanual UR3"));
    assert!(p.contains("the cube is at"));
    assert!(p.contains("stays still"));
    assert!(p.contains("gravity"));
}
