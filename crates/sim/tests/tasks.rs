//! Task success and failure checks, grasping, and determinism of the world.

use glam::DVec3;
use pa_sim::demo::{demonstrate, DemoNoise, Script};
use pa_sim::world::STEP_S;
use pa_sim::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn world(task: Task, seed: u64) -> SimWorld {
    let e = ur3::embodiment();
    let mut w = SimWorld::new(e.clone(), task.initial_scene(&e, seed));
    w.settle(30);
    w
}

fn play(w: &mut SimWorld, script: &Script) -> Vec<String> {
    let steps = (script.duration_s() / STEP_S) as usize + 60;
    (0..steps)
        .flat_map(|k| w.step(&script.command_at(k as f64 * STEP_S)))
        .collect()
}

/// Plays the task's perfect demonstration, subtask by subtask.
fn scripted_success(task: Task, seed: u64) -> SimWorld {
    let mut w = world(task, seed);
    let e = w.embodiment().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for step in task.plan(&w.snapshot()) {
        let script =
            demonstrate(&e, &w.snapshot(), step, DemoNoise { level: 0.0 }, &mut rng).unwrap();
        play(&mut w, &script);
        assert!(
            task.step_done(step, &w.snapshot()),
            "{task:?} seed {seed}: {step:?} not done"
        );
    }
    w
}

#[test]
fn every_task_succeeds_with_a_perfect_demonstration() {
    for task in Task::ALL {
        for seed in 1..=3 {
            let w = scripted_success(task, seed);
            assert!(task.success(&w.snapshot()), "{task:?} seed {seed}");
            assert!(task.irrecoverable(&w.snapshot()).is_none());
        }
    }
}

#[test]
fn no_task_succeeds_when_the_robot_stays_still() {
    for task in Task::ALL {
        let mut w = world(task, 4);
        w.settle(240);
        assert!(!task.success(&w.snapshot()), "{task:?}");
    }
}

#[test]
fn a_cube_grasp_beside_the_cube_fails_and_lifting_without_it_fails() {
    let task = Task::PickCube;
    let mut w = world(task, 5);
    let e = w.embodiment().clone();
    let mut scene = w.snapshot();
    // Demonstrate on a cube imagined 6 cm away from the real one.
    scene.objects[0].position_m += DVec3::new(0.0, 0.06, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let grasp = demonstrate(
        &e,
        &scene,
        Step::GraspCube,
        DemoNoise { level: 0.0 },
        &mut rng,
    )
    .unwrap();
    play(&mut w, &grasp);
    assert!(!task.step_done(Step::GraspCube, &w.snapshot()));
    let lift = demonstrate(
        &e,
        &w.snapshot(),
        Step::LiftCube,
        DemoNoise { level: 0.0 },
        &mut rng,
    )
    .unwrap();
    play(&mut w, &lift);
    assert!(!task.success(&w.snapshot()));
}

#[test]
fn a_cube_pushed_short_of_the_zone_fails() {
    let task = Task::PushCube;
    let mut w = world(task, 6);
    let e = w.embodiment().clone();
    let mut scene = w.snapshot();
    // Imagine the zone 12 cm nearer the robot than it is: the push stops short.
    if let Some(z) = scene.zone.as_mut() {
        z.centre_m.x -= 0.12;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let push = demonstrate(
        &e,
        &scene,
        Step::PushCubeToZone,
        DemoNoise { level: 0.0 },
        &mut rng,
    )
    .unwrap();
    play(&mut w, &push);
    assert!(!task.success(&w.snapshot()));
}

#[test]
fn releasing_the_cube_drops_it_and_ends_the_pick() {
    let task = Task::PickCube;
    let mut w = scripted_success(task, 7);
    assert_eq!(w.holds().len(), 1);
    let mut open = w.commanded_now();
    let e = w.embodiment().clone();
    for (a, arm) in e.arms.iter().enumerate() {
        open[e.gripper_index(a)] = arm.gripper.max_opening_m;
    }
    let events: Vec<String> = (0..240).flat_map(|_| w.step(&open)).collect();
    assert!(events.iter().any(|e| e.contains("released")), "{events:?}");
    let s = w.snapshot();
    assert!(w.holds().is_empty());
    assert!(
        s.objects[0].position_m.z < 0.05,
        "the cube fell back: {:?}",
        s.objects[0].position_m
    );
    assert!(!task.success(&s));
}

#[test]
fn the_ball_needs_both_grippers() {
    let task = Task::LiftBall;
    let w = world(task, 8);
    let e = w.embodiment().clone();
    let ball = &w.snapshot().objects[0];
    // It is wider than one gripper opens.
    assert!(ball.shape.grasp_width_m() > e.arms[0].gripper.max_opening_m);
    let w = scripted_success(task, 8);
    assert!(w
        .holds()
        .iter()
        .any(|h| matches!(h, scene::Hold::Both { .. })));
}

#[test]
fn an_object_off_the_table_is_irrecoverable() {
    let task = Task::PickCube;
    let mut s = world(task, 9).snapshot();
    assert!(task.irrecoverable(&s).is_none());
    s.objects[0].position_m = DVec3::new(0.3, 0.9, -0.4);
    let reason = task.irrecoverable(&s).unwrap();
    assert!(reason.contains("fell off the table"), "{reason}");
}

#[test]
fn the_same_seed_gives_the_same_scene_and_video() {
    let camera = ur3::third_person_camera();
    let video = |seed| {
        let shared = shared_world(ur3::embodiment(), Task::PickCube, seed);
        let mut wm =
            ImaginationWorldModel::new(shared.clone(), camera.clone(), DemoNoise { level: 1.0 });
        let request = pa_core::VideoRequest {
            prompt: String::new(),
            subtask: Step::GraspCube.subtask(),
            first_frame: pa_core::Image::filled(2, 2, [0, 0, 0]),
            seed: 42,
        };
        pa_core::WorldModel::generate(&mut wm, &request).unwrap()
    };
    let (a, b) = (video(3), video(3));
    assert_eq!(a, b);
    assert_ne!(a, video(4));
    assert!(a.frames.len() > 20 && a.fps == 16.0);
    assert_eq!(a.frames[0].width, ur3::FRAME_SIZE_PX);
}

#[test]
fn tasks_are_found_by_id_and_by_instruction() {
    assert_eq!(Task::find("pick the cube"), Some(Task::PickCube));
    assert_eq!(Task::find("Pick up the cube, please"), Some(Task::PickCube));
    assert_eq!(Task::find("push_cube"), Some(Task::PushCube));
    assert_eq!(Task::find("lift the ball"), Some(Task::LiftBall));
    assert_eq!(Task::find("fold the tissue"), None);
}

#[test]
fn a_vlm_s_own_words_for_a_subtask_are_understood() {
    use pa_sim::tasks::Step;
    let cases = [
        (
            "Grip the red block with the right gripper",
            Some(Step::GraspCube),
        ),
        ("Reach for the cube", Some(Step::GraspCube)),
        ("Raise the cube 10 cm", Some(Step::LiftCube)),
        (
            "Slide the box into the green zone",
            Some(Step::PushCubeToZone),
        ),
        (
            "Squeeze the ball between both grippers",
            Some(Step::GraspBall),
        ),
        ("Lift the ball with both arms", Some(Step::LiftBall)),
        ("Wave hello", None),
    ];
    for (text, want) in cases {
        assert_eq!(Step::interpret(text), want, "{text}");
    }
}

#[test]
fn rehearsal_scores_a_working_grasp_above_a_still_arm() {
    use pa_core::{CandidateJudge, Subtask, Trajectory, Video};
    use std::sync::{Arc, Mutex};
    let w = world(Task::PickCube, 4);
    let e = w.embodiment().clone();
    let scene = w.snapshot();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let script = demonstrate(
        &e,
        &scene,
        Step::GraspCube,
        DemoNoise { level: 0.0 },
        &mut rng,
    )
    .unwrap();
    let n = (script.duration_s() / 0.05) as usize + 1;
    let grasp = Trajectory {
        joint_names: e.joint_names(),
        times_s: (0..=n).map(|k| k as f64 * 0.05).collect(),
        positions: (0..=n)
            .map(|k| script.command_at(k as f64 * 0.05))
            .collect(),
    };
    let still = Trajectory {
        joint_names: e.joint_names(),
        times_s: vec![0.0, 1.0],
        positions: vec![scene.joints.clone(), scene.joints.clone()],
    };
    let shared = Arc::new(Mutex::new(w));
    let mut judge = Rehearsal::new(shared.clone(), Task::PickCube);
    let subtask = Subtask {
        name: Step::GraspCube.name().into(),
        description: "close on the cube".into(),
    };
    let video = Video {
        frames: vec![],
        fps: 16.0,
    };
    assert_eq!(judge.score(&subtask, &video, &grasp).unwrap(), 1.0);
    assert!(judge.score(&subtask, &video, &still).unwrap() < 0.5);
    // Rehearsing changes nothing in the world itself.
    assert_eq!(shared.lock().unwrap().snapshot(), scene);
}
