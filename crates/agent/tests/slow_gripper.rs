//! A gripper whose closing is slow still closes: the imagined grasp of a
//! UR3 pair with fingers at 0.1 m/s, read back perfectly (the joints the
//! imagination's world went through, one row per frame), conditioned and
//! executed in the embedded world, holds the cube.

use pa_agent::conditioning::{condition, ConditioningSettings, JointModel};
use pa_core::Trajectory;
use pa_sim::demo::demonstrate;
use pa_sim::imagination::VIDEO_FPS;
use pa_sim::robot::play;
use pa_sim::world::STEP_S;
use pa_sim::{DemoNoise, SimWorld, Skill, Step, Task};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The joints a perfect adapter reads from the imagined video of `step`:
/// the demonstration played in a clone of the world, sampled per frame.
fn imagined(e: &pa_core::Embodiment, scene: &pa_sim::scene::SceneState, step: Step) -> Trajectory {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let script = demonstrate(e, scene, step, DemoNoise { level: 0.0 }, &mut rng).unwrap();
    let mut clone = SimWorld::new(e.clone(), scene.clone());
    let frames = (script.duration_s() * VIDEO_FPS).ceil() as usize + 1;
    let (mut times_s, mut positions) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    for k in 0..frames {
        let frame_t = k as f64 / VIDEO_FPS;
        while t + STEP_S / 2.0 < frame_t {
            clone.step(&script.command_at(t));
            t += STEP_S;
        }
        times_s.push(frame_t);
        positions.push(clone.joints().to_vec());
    }
    Trajectory {
        joint_names: e.joint_names(),
        times_s,
        positions,
    }
}

#[test]
fn a_slow_gripper_closes_on_the_cube() {
    let mut e = pa_sim::ur3::embodiment();
    for arm in &mut e.arms {
        arm.gripper.speed_m_per_s = 0.1;
    }
    for seed in 1..=3 {
        let scene = Task::PickCube.initial_scene(&e, seed);
        let raw = imagined(&e, &scene, Step::new(Skill::Grasp, "cube"));
        let (t, notes) = condition(
            &raw,
            &scene.joints,
            &JointModel::of(&e),
            &ConditioningSettings::default(),
        );
        let mut world = SimWorld::new(e.clone(), scene.clone());
        let report = play(&mut world, &t).unwrap();
        assert!(
            world.holds().iter().any(|h| h.object() == 0),
            "seed {seed}: the cube is not held; events {:?}, notes {notes:?}",
            report.events
        );
    }
}
