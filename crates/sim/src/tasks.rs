//! The task library: seeded initial scenes, the plan of subtasks that fits
//! the current scene, and success and irrecoverable-failure checks on the
//! simulator's state.

use std::f64::consts::PI;

use glam::{DQuat, DVec2, DVec3};
use pa_core::{Embodiment, Subtask};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::scene::{Hold, SceneObject, SceneState, Shape, TargetZone};

/// Minimum lift of the cube's lowest point above the table for "pick the cube", metres.
pub const CUBE_LIFT_M: f64 = 0.10;
/// Minimum lift of the ball's lowest point above the table for "lift the ball", metres.
pub const BALL_LIFT_M: f64 = 0.15;
/// Half size of the cube, metres.
pub const CUBE_HALF_M: f64 = 0.02;
/// Radius of the ball: wider than a gripper opens, so it needs both arms, metres.
pub const BALL_RADIUS_M: f64 = 0.07;

/// The tasks of the embedded world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Push the cube into the marked target zone.
    PushCube,
    /// Pick the cube up and hold it at least 0.10 m above the table.
    PickCube,
    /// Lift the ball at least 0.15 m with both arms.
    LiftBall,
}

/// One subtask the oracle plans and the imagination model can demonstrate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    /// Push the cube until it is inside the zone.
    PushCubeToZone,
    /// Close one gripper around the cube.
    GraspCube,
    /// Raise the held cube.
    LiftCube,
    /// Squeeze the ball between both grippers.
    GraspBall,
    /// Raise the ball with both arms.
    LiftBall,
}

impl Step {
    /// Every step.
    pub const ALL: [Step; 5] = [
        Step::PushCubeToZone,
        Step::GraspCube,
        Step::LiftCube,
        Step::GraspBall,
        Step::LiftBall,
    ];

    /// The subtask's name, as plans and prompts use it.
    pub fn name(self) -> &'static str {
        match self {
            Step::PushCubeToZone => "push the cube into the target zone",
            Step::GraspCube => "grasp the cube",
            Step::LiftCube => "lift the cube",
            Step::GraspBall => "grasp the ball with both grippers",
            Step::LiftBall => "lift the ball with both arms",
        }
    }

    /// What the subtask must achieve.
    pub fn description(self) -> &'static str {
        match self {
            Step::PushCubeToZone => {
                "move the closed gripper behind the red cube and push it along the table until it rests inside the green zone"
            }
            Step::GraspCube => {
                "bring the open gripper above the red cube, lower it around the cube and close the fingers on it"
            }
            Step::LiftCube => "raise the gripper holding the cube at least 10 cm above the table",
            Step::GraspBall => {
                "close both grippers, place them on opposite sides of the ball and press it between them"
            }
            Step::LiftBall => "raise both grippers together, keeping the ball squeezed, at least 15 cm",
        }
    }

    /// The subtask as the core vocabulary carries it.
    pub fn subtask(self) -> Subtask {
        Subtask {
            name: self.name().into(),
            description: self.description().into(),
        }
    }

    /// The step a subtask name refers to.
    pub fn from_name(name: &str) -> Option<Step> {
        let n = name.trim().to_lowercase();
        Step::ALL.into_iter().find(|s| s.name() == n)
    }

    /// The step a free-text subtask (a real VLM's words) most likely means,
    /// from its verb and object: "Grip the red block" is [`Step::GraspCube`].
    /// Reaching for an object counts as grasping it; the demonstration
    /// approaches before it closes.
    pub fn interpret(text: &str) -> Option<Step> {
        let t = text.to_lowercase();
        let words: Vec<&str> = t
            .split(|c: char| !c.is_alphanumeric())
            .filter(|w| !w.is_empty())
            .collect();
        let any = |list: &[&str]| words.iter().any(|w| list.contains(w));
        let ball = any(&["ball", "sphere"]);
        let cube = any(&["cube", "block", "box"]);
        let push = any(&["push", "pushes", "slide", "slides", "shove", "nudge"]);
        let lift = any(&["lift", "lifts", "raise", "raises", "elevate"]);
        let grasp = any(&[
            "grasp",
            "grasps",
            "grip",
            "grips",
            "grab",
            "grabs",
            "close",
            "closes",
            "squeeze",
            "squeezes",
            "hold",
            "holds",
            "pick",
            "picks",
            "reach",
            "reaches",
            "approach",
            "approaches",
        ]);
        match (ball, cube) {
            (true, _) if lift => Some(Step::LiftBall),
            (true, _) if grasp => Some(Step::GraspBall),
            (false, true) if push => Some(Step::PushCubeToZone),
            (false, true) if lift => Some(Step::LiftCube),
            (false, true) if grasp => Some(Step::GraspCube),
            _ => None,
        }
    }
}

impl Task {
    /// Every task.
    pub const ALL: [Task; 3] = [Task::PushCube, Task::PickCube, Task::LiftBall];

    /// Identifier on the command line and in records.
    pub fn id(self) -> &'static str {
        match self {
            Task::PushCube => "push_cube",
            Task::PickCube => "pick_cube",
            Task::LiftBall => "lift_ball",
        }
    }

    /// The instruction given to the robot.
    pub fn instruction(self) -> &'static str {
        match self {
            Task::PushCube => "push the cube",
            Task::PickCube => "pick the cube",
            Task::LiftBall => "lift the ball",
        }
    }

    /// What success means, for listings.
    pub fn success_condition(self) -> &'static str {
        match self {
            Task::PushCube => "the cube's centre rests inside the green target zone",
            Task::PickCube => "the cube is held with its lowest point at least 0.10 m above the table",
            Task::LiftBall => {
                "the ball is held by both grippers with its lowest point at least 0.15 m above the table"
            }
        }
    }

    /// Finds a task from free text: its id, its instruction, or an instruction
    /// that names the same action and object ("Pick up the cube", "pick-cube").
    pub fn find(text: &str) -> Option<Task> {
        let words: Vec<String> = text
            .to_lowercase()
            .split(|c: char| !c.is_alphanumeric())
            .filter(|w| !w.is_empty())
            .map(String::from)
            .collect();
        let has = |w: &str| words.iter().any(|x| x == w);
        if has("push") && has("cube") {
            Some(Task::PushCube)
        } else if (has("pick") || has("grasp")) && has("cube") {
            Some(Task::PickCube)
        } else if (has("lift") || has("raise")) && has("ball") {
            Some(Task::LiftBall)
        } else {
            None
        }
    }

    /// A seeded initial scene: the robot at its ready pose, objects placed at
    /// random within the task's ranges.
    pub fn initial_scene(self, e: &Embodiment, seed: u64) -> SceneState {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x005e_ed0f_7a5c);
        let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let (objects, zone) = match self {
            Task::PushCube => {
                let p = DVec3::new(
                    rng.random_range(0.27..0.33),
                    side * rng.random_range(0.10..0.18),
                    CUBE_HALF_M,
                );
                let zone = TargetZone {
                    centre_m: DVec2::new(p.x + rng.random_range(0.12..0.15), p.y),
                    half_extents_m: DVec2::new(0.05, 0.05),
                };
                (
                    vec![cube(p, DQuat::from_rotation_z(rng.random_range(-0.3..0.3)))],
                    Some(zone),
                )
            }
            Task::PickCube => {
                let p = DVec3::new(
                    rng.random_range(0.28..0.38),
                    side * rng.random_range(0.06..0.18),
                    CUBE_HALF_M,
                );
                (
                    vec![cube(p, DQuat::from_rotation_z(rng.random_range(-0.6..0.6)))],
                    None,
                )
            }
            Task::LiftBall => {
                let p = DVec3::new(
                    rng.random_range(0.30..0.36),
                    rng.random_range(-0.03..0.03),
                    BALL_RADIUS_M,
                );
                (vec![ball(p)], None)
            }
        };
        SceneState {
            objects,
            zone,
            joints: crate::ur3::ready_joints(e),
            gripper_closed: vec![false; e.arms.len()],
            holds: Vec::new(),
            time_s: 0.0,
        }
    }

    /// The object the task is about.
    pub fn object_name(self) -> &'static str {
        match self {
            Task::PushCube | Task::PickCube => "cube",
            Task::LiftBall => "ball",
        }
    }

    /// Whether the task is achieved in `scene`.
    pub fn success(self, scene: &SceneState) -> bool {
        let Some(i) = scene.object_index(self.object_name()) else {
            return false;
        };
        let o = &scene.objects[i];
        let bottom = o.position_m.z - o.shape.resting_half_height_m();
        match self {
            Task::PushCube => {
                scene.zone.is_some_and(|z| z.contains(o.position_m)) && o.position_m.z < 0.05
            }
            Task::PickCube => bottom >= CUBE_LIFT_M && scene.held_by_arms(i) >= 1,
            Task::LiftBall => {
                bottom >= BALL_LIFT_M
                    && scene
                        .holds
                        .iter()
                        .any(|h| matches!(h, Hold::Both { object, .. } if *object == i))
            }
        }
    }

    /// A reason the task can no longer be done, if there is one: the object
    /// left the table or fell to the floor.
    pub fn irrecoverable(self, scene: &SceneState) -> Option<String> {
        let o = scene.object(self.object_name())?;
        if o.position_m.z < -0.05 || !SceneState::over_table(o.position_m) {
            return Some(format!(
                "the {} fell off the table (at {:.2}, {:.2}, {:.2} m)",
                o.name, o.position_m.x, o.position_m.y, o.position_m.z
            ));
        }
        None
    }

    /// The subtasks still to do from `scene`, in order.
    pub fn plan(self, scene: &SceneState) -> Vec<Step> {
        let held = scene.arms_holding(self.object_name());
        match self {
            Task::PushCube => vec![Step::PushCubeToZone],
            Task::PickCube if held >= 1 => vec![Step::LiftCube],
            Task::PickCube => vec![Step::GraspCube, Step::LiftCube],
            Task::LiftBall if held >= 2 => vec![Step::LiftBall],
            Task::LiftBall => vec![Step::GraspBall, Step::LiftBall],
        }
    }

    /// Whether `step` has achieved what it should in `scene`.
    pub fn step_done(self, step: Step, scene: &SceneState) -> bool {
        let held = scene.arms_holding(self.object_name());
        match step {
            Step::GraspCube => held >= 1,
            Step::GraspBall => held >= 2,
            Step::PushCubeToZone | Step::LiftCube | Step::LiftBall => self.success(scene),
        }
    }
}

/// The tasks' cube (4 cm, red), centred at `position_m`.
pub fn cube(position_m: DVec3, rotation: DQuat) -> SceneObject {
    SceneObject {
        name: "cube".into(),
        shape: Shape::Cuboid {
            half_extents_m: [CUBE_HALF_M; 3],
        },
        position_m,
        rotation,
        mass_kg: 0.08,
        friction: 0.7,
        color: [172, 52, 48],
    }
}

/// The tasks' ball (14 cm across, orange), centred at `position_m`.
pub fn ball(position_m: DVec3) -> SceneObject {
    SceneObject {
        name: "ball".into(),
        shape: Shape::Ball {
            radius_m: BALL_RADIUS_M,
        },
        position_m,
        rotation: DQuat::IDENTITY,
        mass_kg: 0.15,
        friction: 0.8,
        color: [206, 150, 72],
    }
}

/// The yaw among `yaw + k * pi/2` closest to `reference`, radians.
pub fn nearest_quarter_turn(yaw: f64, reference: f64) -> f64 {
    let quarter = PI / 2.0;
    let k = ((reference - yaw) / quarter).round();
    yaw + k * quarter
}
