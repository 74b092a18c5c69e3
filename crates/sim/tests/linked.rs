//! Ropes and tissues: bodies on ball joints that move together, and a
//! tissue the fingers pass through instead of pushing.

use glam::DVec3;
use pa_core::kinematics::origin;
use pa_sim::demo::{demonstrate, DemoNoise};
use pa_sim::tasks::linked::{ROPE_HEAD, TISSUE_LEFT};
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

/// Grasps `name` with a perfect demonstration, then raises the holding
/// arm's tool by `rise_m` in short straight steps; returns the arm.
fn grasp_and_raise(w: &mut SimWorld, name: &'static str, rise_m: f64) -> usize {
    let e = w.embodiment().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let step = Step::new(Skill::Grasp, name);
    let script = demonstrate(&e, &w.snapshot(), step, DemoNoise { level: 0.0 }, &mut rng).unwrap();
    for k in 0..((script.duration_s() / STEP_S) as usize + 60) {
        w.step(&script.command_at(k as f64 * STEP_S));
    }
    let s = w.snapshot();
    assert_eq!(s.arms_holding(name), 1, "{name} not grasped");
    let arm = demo::arm_for(&e, s.object(name).unwrap().position_m.y);
    let mut q = s.commanded(&e);
    let start = e.tcp(arm, &q);
    for k in 1..=20 {
        let mut t = start;
        t.w_axis = (origin(&start) + DVec3::Z * rise_m * k as f64 / 20.0).extend(1.0);
        let o = e.arm_offset(arm);
        let sol = ik::solve_tcp(&e, arm, &t, &q).expect("reachable");
        q[o..o + sol.len()].copy_from_slice(&sol);
        for _ in 0..6 {
            w.step(&q);
        }
    }
    arm
}

#[test]
fn a_rope_end_lifted_draws_its_links_after_it() {
    let mut w = world(Task::StraightenRope, 2);
    let before = w.snapshot();
    grasp_and_raise(&mut w, ROPE_HEAD, 0.08);
    let after = w.snapshot();
    // The link next to the head rose with it; the far end stayed down.
    let z = |s: &scene::SceneState, n: &str| s.object(n).unwrap().position_m.z;
    assert!(z(&after, "rope 10") > z(&before, "rope 10") + 0.03);
    assert!(z(&after, "rope tail") < 0.03);
    // Every joint held: neighbouring links stay about a link apart.
    let names: Vec<&str> = after.objects.iter().map(|o| o.name.as_str()).collect();
    for pair in names.windows(2) {
        let d = (after.object(pair[0]).unwrap().position_m
            - after.object(pair[1]).unwrap().position_m)
            .length();
        assert!(d < 0.04, "{} and {} are {d:.3} m apart", pair[0], pair[1]);
    }
}

#[test]
fn fingers_pass_through_the_tissue_and_a_lifted_corner_brings_the_next_square() {
    let mut w = world(Task::FoldTissue, 1);
    let before = w.snapshot();
    // Closed fingers pressed down through the middle of the tissue.
    let e = w.embodiment().clone();
    let middle = before.object("tissue 12").unwrap().position_m;
    let mut q = before.commanded(&e);
    q[e.gripper_index(1)] = 0.0;
    let t = ik::tcp_pointing_down(middle + DVec3::Z * 0.01, 0.0);
    let o = e.arm_offset(1);
    let sol = ik::solve_tcp(&e, 1, &t, &q).expect("reachable");
    q[o..o + sol.len()].copy_from_slice(&sol);
    for _ in 0..240 {
        w.step(&q);
    }
    let pressed = w.snapshot();
    let moved = before
        .objects
        .iter()
        .zip(&pressed.objects)
        .map(|(a, b)| (a.position_m - b.position_m).length())
        .fold(0.0, f64::max);
    assert!(moved < 0.005, "a square moved {moved:.3} m");
    // A lifted corner lifts the square beside it, not the far corner.
    let mut w = world(Task::FoldTissue, 1);
    grasp_and_raise(&mut w, TISSUE_LEFT, 0.06);
    let s = w.snapshot();
    assert!(s.object(TISSUE_LEFT).unwrap().position_m.z > 0.05);
    assert!(s.object("tissue 3").unwrap().position_m.z > 0.02);
    assert!(s.object("far right tissue corner").unwrap().position_m.z < 0.01);
}
