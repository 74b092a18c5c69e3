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

/// A perfect demonstration of `step` from `scene`.
fn perfect(e: &pa_core::Embodiment, scene: &scene::SceneState, step: Step, seed: u64) -> Script {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    demonstrate(e, scene, step, DemoNoise { level: 0.0 }, &mut rng).unwrap()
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
        for seed in 1..=8 {
            let w = scripted_success(task, seed);
            assert!(task.success(&w.snapshot()), "{task:?} seed {seed}");
            assert!(task.irrecoverable(&w.snapshot()).is_none());
        }
    }
}

#[test]
fn every_task_fails_when_its_objects_are_not_where_the_demonstration_went() {
    for task in Task::ALL {
        for seed in 1..=3 {
            // The scripts of a perfect run ...
            let mut twin = world(task, seed);
            let e = twin.embodiment().clone();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut scripts = Vec::new();
            for step in task.plan(&twin.snapshot()) {
                let script = demonstrate(
                    &e,
                    &twin.snapshot(),
                    step,
                    DemoNoise { level: 0.0 },
                    &mut rng,
                )
                .unwrap();
                play(&mut twin, &script);
                scripts.push(script);
            }
            // ... played where everything lies 0.25 m to the side (together:
            // an oven keeps its tray, a rope its links).
            let mut scene = world(task, seed).snapshot();
            let mean_y = scene.objects.iter().map(|o| o.position_m.y).sum::<f64>()
                / scene.objects.len().max(1) as f64;
            let dy = if mean_y > 0.0 { -0.25 } else { 0.25 };
            for o in &mut scene.objects {
                o.position_m.y += dy;
            }
            for z in [&mut scene.zone, &mut scene.second_zone]
                .into_iter()
                .flatten()
            {
                z.centre_m.y += dy;
            }
            for c in &mut scene.stain {
                c.centre_m.y += dy;
            }
            for b in &mut scene.buttons {
                b.centre_m.x += 0.12;
            }
            let mut w = SimWorld::new(e.clone(), scene);
            w.settle(30);
            for script in &scripts {
                play(&mut w, script);
            }
            assert!(!task.success(&w.snapshot()), "{task:?} seed {seed}");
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
    let grasp = perfect(&e, &scene, Step::new(Skill::Grasp, "cube"), 1);
    play(&mut w, &grasp);
    assert!(!task.step_done(Step::new(Skill::Grasp, "cube"), &w.snapshot()));
    let lift = perfect(&e, &w.snapshot(), Step::new(Skill::Lift, "cube"), 1);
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
    let push = perfect(&e, &scene, Step::new(Skill::PushToZone, "cube"), 1);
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
            subtask: Step::new(Skill::Grasp, "cube").subtask(),
            first_frame: pa_core::Image::filled(2, 2, [0, 0, 0]),
            seed: 42,
            after: None,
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
    assert_eq!(Task::find("juggle three oranges"), None);
    assert_eq!(Task::find("fold the tissue"), Some(Task::FoldTissue));
    assert_eq!(
        Task::find("put the item in the top drawer"),
        Some(Task::PutItemInDrawer)
    );
    assert_eq!(
        Task::find("take the tray out of the oven"),
        Some(Task::TakeTrayOutOfOven)
    );
    assert_eq!(
        Task::find("please put a pencil in the glass"),
        Some(Task::PutPencilInGlass)
    );
    // Both of the benchmark's spellings, the paper's short names, old ids.
    for name in [
        "coordinated_push_box",
        "bimanual_push_box",
        "box",
        "push the box",
    ] {
        assert_eq!(Task::find(name), Some(Task::PushBox), "{name}");
    }
    for name in [
        "coordinated_lift_ball",
        "bimanual_lift_ball",
        "ball",
        "lift_ball",
    ] {
        assert_eq!(Task::find(name), Some(Task::LiftBall), "{name}");
    }
    assert_eq!(Task::find("Bimanual-Pick-Plate"), Some(Task::PickPlate));
    assert_eq!(Task::find("coordinated_lift_tray"), Some(Task::LiftTray));
    // The most specific instruction wins; a different object is another task.
    assert_eq!(
        Task::find("lift the baking tray"),
        Some(Task::LiftBakingTray)
    );
    assert_eq!(Task::find("Lift the tray, please"), Some(Task::LiftTray));
    assert_eq!(Task::find("pick the ball"), Some(Task::PickBall));
    assert_eq!(
        Task::find("pick up the two balls"),
        Some(Task::PickTwoBalls)
    );
    assert_eq!(Task::find("grab the thermos"), Some(Task::PickThermos));
    // Every task is found by each of its names.
    for task in Task::ALL {
        let info = task.info();
        for name in [info.id, info.short, info.instruction]
            .into_iter()
            .chain(info.aliases.iter().copied())
        {
            assert_eq!(Task::find(name), Some(task), "{name}");
        }
    }
    assert_eq!(Suite::find("rlbench2").unwrap().tasks()[0], Task::PushBox);
    assert!(Suite::Physical.tasks().contains(&Task::PickCube));
}

#[test]
fn a_vlm_s_own_words_for_a_subtask_are_understood() {
    use pa_sim::tasks::Step;
    let cases = [
        (
            "Grip the red block with the right gripper",
            Some(Step::new(Skill::Grasp, "cube")),
        ),
        ("Reach for the cube", Some(Step::new(Skill::Grasp, "cube"))),
        ("Raise the cube 10 cm", Some(Step::new(Skill::Lift, "cube"))),
        (
            "Slide the box into the green zone",
            Some(Step::new(Skill::PushToZone, "cube")),
        ),
        (
            "Squeeze the ball between both grippers",
            Some(Step::new(Skill::GraspBoth, "ball")),
        ),
        (
            "Lift the ball with both arms",
            Some(Step::new(Skill::LiftBoth, "ball")),
        ),
        ("Wave hello", None),
    ];
    let steps: Vec<Step> = [Task::PickCube, Task::PushCube, Task::LiftBall]
        .iter()
        .flat_map(|t| t.steps())
        .collect();
    for (text, want) in cases {
        assert_eq!(Step::interpret(text, &steps), want, "{text}");
    }
    // Objects with a side and objects of the new tasks.
    let two = Task::PickTwoBalls.steps();
    assert_eq!(
        Step::interpret("Grab the right ball", &two),
        Some(Step::new(Skill::Grasp, "right ball"))
    );
    assert_eq!(
        Step::interpret("raise the left ball", &two),
        Some(Step::new(Skill::Lift, "left ball"))
    );
    assert_eq!(Step::interpret("grab a ball", &two), None);
    assert_eq!(
        Step::interpret("Raise the tray together", &Task::LiftTray.steps()),
        Some(Step::new(Skill::LiftBoth, "tray"))
    );
    assert_eq!(
        Step::interpret("pick up the flask", &Task::PickThermos.steps()),
        Some(Step::new(Skill::Grasp, "thermos"))
    );
}

#[test]
fn rehearsal_scores_a_working_grasp_above_a_still_arm_and_a_stand_in_critic_reports_it_with_its_accuracy(
) {
    use pa_core::{CandidateJudge, CandidateView, JudgeContext, Subtask, Trajectory, Video};
    use std::sync::{Arc, Mutex};
    let w = world(Task::PickCube, 4);
    let e = w.embodiment().clone();
    let scene = w.snapshot();
    let script = perfect(&e, &scene, Step::new(Skill::Grasp, "cube"), 1);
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
        name: Step::new(Skill::Grasp, "cube").name(),
        description: "close on the cube".into(),
    };
    let video = Video {
        frames: vec![],
        fps: 16.0,
    };
    let before = pa_core::Observation {
        image: pa_core::Image::filled(4, 4, [0, 0, 0]),
        joints: pa_core::JointState {
            names: e.joint_names(),
            positions: scene.joints.clone(),
        },
        cameras: Vec::new(),
    };
    let at = JudgeContext {
        instruction: "pick the cube",
        subtask: &subtask,
        prompt: "",
        before: &before,
    };
    let views = [
        CandidateView {
            video: &video,
            trajectory: &grasp,
        },
        CandidateView {
            video: &video,
            trajectory: &still,
        },
    ];
    let scores = judge.judge(&at, &views).unwrap();
    assert_eq!(scores[0].score, 1.0);
    assert!(scores[1].score < 0.5);
    assert!(scores[1].reason.contains("not done"), "{:?}", scores[1]);
    assert_eq!(judge.threshold(), None, "rehearsal only ranks");
    // Rehearsing changes nothing in the world itself.
    assert_eq!(shared.lock().unwrap().snapshot(), scene);

    // A stand-in critic reports rehearsal truly with its accuracy.
    let says_done = |accuracy: f64, seed: u64, calls: usize| -> Vec<bool> {
        let mut critic =
            pa_sim::StandInCritic::new(shared.clone(), Task::PickCube, accuracy, 0.8, seed);
        assert_eq!(critic.threshold(), Some(0.8));
        (0..calls)
            .flat_map(|_| critic.judge(&at, &views).unwrap())
            .map(|s| s.score >= 0.8)
            .collect()
    };
    assert_eq!(says_done(1.0, 1, 1), [true, false]);
    assert_eq!(says_done(0.0, 1, 1), [false, true]);
    let said = says_done(0.7, 3, 100);
    // Truthful: the grasp (even places) said done, the still arm not.
    let truthful = said
        .iter()
        .enumerate()
        .filter(|(i, d)| **d == (i % 2 == 0))
        .count() as f64
        / said.len() as f64;
    assert!((truthful - 0.7).abs() < 0.08, "{truthful}");
    assert_eq!(
        says_done(0.7, 3, 100),
        said,
        "the same seed makes the same mistakes"
    );
}

/// Fraction of pixels that differ between two frames of the same size.
fn differing_fraction(a: &pa_core::Image, b: &pa_core::Image) -> f64 {
    let pixels = (a.width * a.height) as usize;
    let differing = a
        .rgb
        .chunks(3)
        .zip(b.rgb.chunks(3))
        .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > 30))
        .count();
    differing as f64 / pixels as f64
}

#[test]
fn a_video_prepared_ahead_starts_where_the_trajectory_will_have_left_the_world() {
    use pa_core::WorldModel;
    let camera = ur3::third_person_camera();
    let shared = shared_world(ur3::embodiment(), Task::PickCube, 3);
    robot::lock(&shared).unwrap().settle(30);
    // The grasp the robot is about to execute, as a joint trajectory.
    let (e, scene) = {
        let w = robot::lock(&shared).unwrap();
        (w.embodiment().clone(), w.snapshot())
    };
    let script = perfect(&e, &scene, Step::new(Skill::Grasp, "cube"), 1);
    let samples = (script.duration_s() * 30.0).ceil() as usize + 1;
    let grasp = pa_core::Trajectory {
        joint_names: e.joint_names(),
        times_s: (0..samples).map(|k| k as f64 / 30.0).collect(),
        positions: (0..samples)
            .map(|k| script.command_at(k as f64 / 30.0))
            .collect(),
    };
    let lift = |after: Option<pa_core::Trajectory>| pa_core::VideoRequest {
        prompt: String::new(),
        subtask: Step::new(Skill::Lift, "cube").subtask(),
        first_frame: pa_core::Image::filled(2, 2, [0, 0, 0]),
        seed: 5,
        after,
    };
    let mut wm =
        ImaginationWorldModel::new(shared.clone(), camera.clone(), DemoNoise { level: 0.0 });
    let before_grasp = wm.generate(&lift(None)).unwrap();
    let ahead = {
        let job = wm.prepare();
        // The robot executes the grasp while the job waits.
        robot::play(&mut robot::lock(&shared).unwrap(), &grasp).unwrap();
        job(vec![lift(Some(grasp.clone()))]).pop().unwrap().unwrap()
    };
    assert!(
        robot::lock(&shared)
            .unwrap()
            .snapshot()
            .arms_holding("cube")
            == 1
    );
    let after_grasp = wm.generate(&lift(None)).unwrap();
    let first = |v: &pa_core::Video| v.frames[0].clone();
    assert!(
        differing_fraction(&first(&ahead), &first(&after_grasp)) < 0.01,
        "the predicted start matches the real one"
    );
    assert!(
        differing_fraction(&first(&ahead), &first(&before_grasp)) > 0.01,
        "and differs from the start before the grasp"
    );
    // The job reads the world when it is prepared: the world changing while
    // it waits (here the cube moved away) does not change what it imagines.
    *robot::lock(&shared).unwrap() = SimWorld::new(e.clone(), scene.clone());
    let job = wm.prepare();
    let mut moved = scene.clone();
    moved.objects[0].position_m.y += 0.1;
    *robot::lock(&shared).unwrap() = SimWorld::new(e.clone(), moved);
    assert_eq!(
        job(vec![lift(Some(grasp.clone()))]).pop().unwrap().unwrap(),
        ahead
    );
}

#[test]
fn buttons_are_sprung_joints_and_both_targets_must_be_in_at_once() {
    let task = Task::DualPushButtons;
    // The instruction names the targets' colours, and still finds the task.
    let scene = world(task, 4).snapshot();
    let instruction = task.instruction_in(&scene);
    for b in &scene.buttons {
        assert_eq!(
            instruction.contains(&b.colour_name),
            b.target,
            "{instruction}"
        );
    }
    assert_eq!(Task::find(&instruction), Some(task));
    let w = scripted_success(task, 4);
    let after = w.snapshot();
    assert!(after.targets_pressed_together);
    // The springs pushed the caps back out once the fingers rose.
    assert!(
        after.buttons.iter().all(|b| b.travel_m < 0.0005),
        "{:?}",
        after.buttons
    );
    // With one target out of its gripper's way, only one is pressed: no success.
    let mut w = world(task, 4);
    let e = w.embodiment().clone();
    let plan_scene = w.snapshot();
    let script = perfect(
        &e,
        &plan_scene,
        Step::new(Skill::PressBoth, "target buttons"),
        1,
    );
    let mut moved = plan_scene.clone();
    let k = moved.buttons.iter().position(|b| b.target).unwrap();
    moved.buttons[k].centre_m.x += 0.12;
    w = SimWorld::new(e, moved);
    let mut deepest = 0.0f64;
    let steps = (script.duration_s() / STEP_S) as usize;
    for i in 0..steps {
        w.step(&script.command_at(i as f64 * STEP_S));
        let s = w.snapshot();
        let (_, other) = s
            .buttons
            .iter()
            .enumerate()
            .find(|(i, b)| b.target && *i != k)
            .unwrap();
        deepest = deepest.max(other.travel_m);
    }
    assert!(
        deepest > scene::BUTTON_PRESSED_M,
        "the other target was pressed ({deepest} m)"
    );
    assert!(!task.success(&w.snapshot()));
}

#[test]
fn the_laptop_lid_turns_on_its_hinge_and_falls_shut() {
    let e = ur3::embodiment();
    let mut scene = Task::PickLaptop.initial_scene(&e, 3);
    let lid = scene.object_index("lid").unwrap();
    let hinge = scene.objects[lid].joint.unwrap();
    let base = scene.objects[hinge.parent].clone();
    // Open the lid by a radian about its hinge, then let go.
    let turn = glam::DQuat::from_axis_angle(base.rotation * hinge.axis, 1.0);
    let pivot = base.pose().transform_point3(hinge.anchor_in_parent_m);
    let o = &mut scene.objects[lid];
    o.position_m = pivot + turn * (o.position_m - pivot);
    o.rotation = turn * o.rotation;
    let opened_z = o.position_m.z;
    let mut w = SimWorld::new(e, scene);
    w.settle(240);
    let after = w.snapshot();
    let lid_now = &after.objects[lid];
    // It swung down about the hinge (not fell free): shut on the base, its
    // hinge edge where it was.
    assert!(
        lid_now.position_m.z < opened_z - 0.03,
        "{:?}",
        lid_now.position_m
    );
    let edge = lid_now.pose().transform_point3(hinge.anchor_in_self_m);
    assert!(
        (edge - pivot).length() < 0.005,
        "hinge moved by {:?}",
        edge - pivot
    );
    let angle = lid_now
        .rotation
        .angle_between(after.objects[hinge.parent].rotation);
    assert!(angle < 0.05, "the lid is still open by {angle} rad");
}
