//! Jointed furniture and containers: drawers slide and stay, doors and
//! lids turn on their hinges, a held handle drives its joint and slips when
//! pulled off its path, and things put in count only in the right place.

use glam::{DQuat, DVec3};
use pa_core::kinematics::origin;
use pa_sim::demo::{demonstrate, DemoNoise};
use pa_sim::scene::{Hold, SceneState};
use pa_sim::tasks::{furniture, put_in, scene_steps, step_for};
use pa_sim::world::STEP_S;
use pa_sim::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn world_of(scene: SceneState) -> SimWorld {
    let mut w = SimWorld::new(ur3::embodiment(), scene);
    w.settle(30);
    w
}

fn coordinate(scene: &SceneState, name: &str) -> f64 {
    scene.joint_coordinate(scene.object_index(name).unwrap())
}

/// Plays the perfect demonstrations of `task`'s plan from `w` until `stop`
/// (a step name) has been played.
fn play_until(w: &mut SimWorld, task: Task, stop: &str, seed: u64) {
    let e = w.embodiment().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for step in task.plan(&w.snapshot()) {
        let script =
            demonstrate(&e, &w.snapshot(), step, DemoNoise { level: 0.0 }, &mut rng).unwrap();
        for k in 0..((script.duration_s() / STEP_S) as usize + 60) {
            w.step(&script.command_at(k as f64 * STEP_S));
        }
        if step.name() == stop {
            return;
        }
    }
    panic!("{task:?} has no step \"{stop}\"");
}

#[test]
fn a_pulled_drawer_stays_out() {
    let e = ur3::embodiment();
    let mut scene = Task::PutItemInDrawer.initial_scene(&e, 3);
    let i = scene.object_index("top drawer").unwrap();
    let out = scene.objects[i].rotation * DVec3::NEG_X;
    scene.objects[i].position_m += out * 0.05;
    let mut w = world_of(scene);
    w.settle(240);
    assert!((coordinate(&w.snapshot(), "top drawer") - 0.05).abs() < 0.003);
}

#[test]
fn a_held_handle_drives_its_joint_and_slips_when_pulled_off_its_path() {
    let task = Task::PutItemInDrawer;
    let e = ur3::embodiment();
    let scene = task.initial_scene(&e, 2);
    let drawer = task.container(&scene).unwrap();
    let mut w = world_of(scene);
    play_until(&mut w, task, &format!("grasp the {drawer}"), 2);
    let s = w.snapshot();
    let i = s.object_index(drawer).unwrap();
    let arm = s
        .holds
        .iter()
        .find_map(|h| match h {
            Hold::Single { object, arm, .. } if *object == i => Some(*arm),
            _ => None,
        })
        .expect("the handle is held");
    // Along the drawer's way out, the drawer follows the hand, moved in
    // short straight steps (a joint-space move would curve off the path).
    let out = s.objects[i].rotation * DVec3::NEG_X;
    let mut q = s.commanded(&e);
    let tcp = e.tcp(arm, &q);
    let move_to = |w: &mut SimWorld, q: &mut Vec<f64>, to: DVec3| {
        let from = origin(&e.tcp(arm, q));
        let n = ((to - from).length() / 0.005).ceil().max(1.0) as usize;
        let mut events = Vec::new();
        for k in 1..=n {
            let mut t = tcp;
            t.w_axis = from.lerp(to, k as f64 / n as f64).extend(1.0);
            let o = e.arm_offset(arm);
            let sol = ik::solve_tcp(&e, arm, &t, q).expect("reachable");
            q[o..o + sol.len()].copy_from_slice(&sol);
            for _ in 0..6 {
                events.extend(w.step(q));
            }
        }
        for _ in 0..30 {
            events.extend(w.step(q));
        }
        events
    };
    move_to(&mut w, &mut q, origin(&tcp) + out * 0.06);
    let s = w.snapshot();
    assert!((coordinate(&s, drawer) - 0.06).abs() < 0.01);
    assert_eq!(s.arms_holding(drawer), 1);
    // Pulled 2 cm past its travel: the drawer stops at the end, still held.
    let past = furniture::DRAWER_TRAVEL_M + 0.02;
    move_to(&mut w, &mut q, origin(&tcp) + out * past);
    let s = w.snapshot();
    let c = coordinate(&s, drawer);
    assert!(
        (c - furniture::DRAWER_TRAVEL_M).abs() < 0.002,
        "drawer at {c:.4} m"
    );
    assert_eq!(s.arms_holding(drawer), 1);
    // Sideways, off the drawer's path: the grip slips and the drawer stays.
    let sideways = DVec3::Z.cross(out) * 0.05;
    let events = move_to(&mut w, &mut q, origin(&tcp) + out * past + sideways);
    let s = w.snapshot();
    assert_eq!(s.arms_holding(drawer), 0, "{events:?}");
    assert!(events.iter().any(|e| e.contains("slipped")), "{events:?}");
    assert!((coordinate(&s, drawer) - furniture::DRAWER_TRAVEL_M).abs() < 0.005);
}

#[test]
fn the_oven_door_falls_open_once_past_a_third_and_the_lid_stays_up() {
    let e = ur3::embodiment();
    // A door let go well open swings down to lie flat, on its limit.
    let mut scene = Task::TakeTrayOutOfOven.initial_scene(&e, 1);
    let door = scene.object_index("oven door").unwrap();
    let joint = scene.objects[door].joint.unwrap();
    let parent = scene.objects[joint.parent].pose();
    let open_at = |c: f64, s: &mut SceneState, i: usize| {
        let pose = parent * joint.child_in_parent(c);
        s.objects[i].position_m = origin(&pose);
        s.objects[i].rotation = DQuat::from_mat4(&pose);
    };
    open_at(1.0, &mut scene, door);
    let mut w = world_of(scene);
    w.settle(360);
    let c = coordinate(&w.snapshot(), "oven door");
    assert!(c > 1.45, "door at {c:.2} rad");
    assert!(w.snapshot().is_open("oven door"));
    // The chest fridge's lid opened past upright stays open.
    let mut scene = Task::PutBottleInFridge.initial_scene(&e, 1);
    let lid = scene.object_index("fridge lid").unwrap();
    let joint = scene.objects[lid].joint.unwrap();
    let parent = scene.objects[joint.parent].pose();
    let pose = parent * joint.child_in_parent(1.75);
    scene.objects[lid].position_m = origin(&pose);
    scene.objects[lid].rotation = DQuat::from_mat4(&pose);
    let mut w = world_of(scene);
    w.settle(360);
    assert!(w.snapshot().is_open("fridge lid"));
    // Shut, it stays shut.
    let mut w = world_of(Task::PutBottleInFridge.initial_scene(&e, 1));
    w.settle(360);
    assert!(coordinate(&w.snapshot(), "fridge lid").abs() < 0.02);
}

#[test]
fn the_item_counts_only_in_the_chosen_drawer() {
    let task = Task::PutItemInDrawer;
    let e = ur3::embodiment();
    // The variation chooses each drawer over the seeds, and the
    // instruction names it.
    let chosen: std::collections::BTreeSet<String> = (1..=12)
        .map(|seed| task.initial_scene(&e, seed).target.unwrap())
        .collect();
    assert_eq!(chosen.len(), 3);
    let scene = task.initial_scene(&e, 2);
    let target = task.container(&scene).unwrap();
    assert_eq!(
        task.instruction_in(&scene),
        format!("put the item in the {target}")
    );
    assert_eq!(Task::find(&task.instruction_in(&scene)), Some(task));
    // Success put it in the chosen drawer.
    let mut w = world_of(scene.clone());
    play_until(
        &mut w,
        task,
        &format!("put the held object in the {target}"),
        2,
    );
    let done = w.snapshot();
    assert!(task.success(&done));
    assert!(put_in(&done, "item", target));
    // The same end state with another drawer asked for is no success.
    let other = furniture::DRAWERS.iter().find(|d| **d != target).unwrap();
    let mut asked_other = done.clone();
    asked_other.target = Some(other.to_string());
    assert!(!task.success(&asked_other));
}

#[test]
fn a_lying_pencil_is_lost_but_a_lying_bottle_still_fits_the_fridge() {
    let e = ur3::embodiment();
    let lay_down = |task: Task, name: &str| {
        let mut scene = task.initial_scene(&e, 1);
        let i = scene.object_index(name).unwrap();
        scene.objects[i].rotation = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
        scene.objects[i].position_m.z = 0.03;
        let mut w = world_of(scene);
        w.settle(120);
        w.snapshot()
    };
    let pencil = lay_down(Task::PutPencilInGlass, "pencil");
    let reason = Task::PutPencilInGlass.irrecoverable(&pencil).unwrap();
    assert!(reason.contains("pencil fell over"), "{reason}");
    let bottle = lay_down(Task::PutBottleInFridge, "bottle");
    assert_eq!(Task::PutBottleInFridge.irrecoverable(&bottle), None);
    // A pencil let go inside the glass stays in it.
    let mut w = world_of(Task::PutPencilInGlass.initial_scene(&e, 4));
    play_until(
        &mut w,
        Task::PutPencilInGlass,
        "put the held object in the glass",
        4,
    );
    w.settle(240);
    let s = w.snapshot();
    assert!(put_in(&s, "pencil", "glass"));
    assert!(Task::PutPencilInGlass.success(&s));
}

#[test]
fn vlm_words_for_opening_and_putting_in_are_understood() {
    let e = ur3::embodiment();
    let cases = [
        (
            Task::PutItemInDrawer,
            "Pull the top drawer open",
            "open the top drawer",
        ),
        (
            Task::PutItemInDrawer,
            "Grab the handle of the middle drawer",
            "grasp the middle drawer",
        ),
        (
            Task::PutBottleInFridge,
            "Open the fridge",
            "open the fridge lid",
        ),
        (
            Task::PutBottleInFridge,
            "Place the bottle into the fridge",
            "put the held object in the fridge",
        ),
        (
            Task::TakeTrayOutOfOven,
            "Take the tray out of the oven",
            "take the oven tray out",
        ),
        (
            Task::TakeTrayOutOfOven,
            "Swing the oven door open",
            "open the oven door",
        ),
        (
            Task::PutPencilInGlass,
            "Insert the pencil into the cup",
            "put the held object in the glass",
        ),
    ];
    for (task, words, expected) in cases {
        let scene = task.initial_scene(&e, 1);
        let steps = scene_steps(&scene);
        let subtask = pa_core::Subtask {
            name: words.into(),
            description: String::new(),
        };
        let step = step_for(&subtask, &steps).unwrap_or_else(|| panic!("{words}: no step"));
        assert_eq!(step.name(), expected, "{words}");
    }
    // Steps only for what can undergo them: nothing is put in the bottle.
    let steps = scene_steps(&Task::PutBottleInFridge.initial_scene(&e, 1));
    assert!(!steps
        .iter()
        .any(|s| s.name() == "put the held object in the bottle"));
}
