//! The oracle reasoner: an offline stand-in for a vision-language model,
//! usable only in simulation. It decomposes the known tasks, writes the
//! constraint-aware prompt for each subtask, and judges attempts from the
//! simulator's state instead of from the images.

use pa_core::{Error, Observation, Plan, Reasoner, Result, Subtask, Verdict, VerdictKind};

use crate::demo::arm_for;
use crate::robot::{lock, SharedWorld};
use crate::scene::SceneState;
use crate::tasks::{Step, Task, BALL_LIFT_M, CUBE_LIFT_M};

/// The oracle over a shared simulator.
pub struct OracleReasoner {
    world: SharedWorld,
}

impl OracleReasoner {
    /// An oracle that reads `world`.
    pub fn new(world: SharedWorld) -> Self {
        Self { world }
    }

    fn task_for(instruction: &str) -> Result<Task> {
        Task::find(instruction).ok_or_else(|| {
            Error::Reasoner(format!(
                "the oracle knows no task for \"{instruction}\"; it knows: {}",
                Task::ALL.map(|t| t.instruction()).join(", ")
            ))
        })
    }

    fn step_for(subtask: &Subtask) -> Result<Step> {
        Step::from_name(&subtask.name).ok_or_else(|| {
            Error::Reasoner(format!("the oracle knows no subtask \"{}\"", subtask.name))
        })
    }
}

fn describe_scene(scene: &SceneState) -> String {
    let mut parts: Vec<String> = scene
        .objects
        .iter()
        .map(|o| {
            format!(
                "the {} is at x {:.2} m, y {:.2} m, {:.2} m above the table",
                o.name, o.position_m.x, o.position_m.y, o.position_m.z
            )
        })
        .collect();
    if let Some(z) = scene.zone {
        parts.push(format!(
            "a green target zone is marked at x {:.2} m, y {:.2} m",
            z.centre_m.x, z.centre_m.y
        ));
    }
    parts.join("; ")
}

impl Reasoner for OracleReasoner {
    fn name(&self) -> String {
        "oracle (simulator state, no VLM)".into()
    }

    fn plan(&mut self, instruction: &str, _now: &Observation) -> Result<Plan> {
        let task = Self::task_for(instruction)?;
        let scene = lock(&self.world)?.snapshot();
        Ok(Plan {
            instruction: instruction.to_string(),
            subtasks: task.plan(&scene).into_iter().map(Step::subtask).collect(),
        })
    }

    fn video_prompt(
        &mut self,
        _instruction: &str,
        subtask: &Subtask,
        _now: &Observation,
    ) -> Result<String> {
        let step = Self::step_for(subtask)?;
        let w = lock(&self.world)?;
        let scene = w.snapshot();
        let e = w.embodiment();
        let (actor, still) = match step {
            Step::GraspBall | Step::LiftBall => ("Both arms move together".to_string(), None),
            _ => {
                let y = scene.object("cube").map(|o| o.position_m.y).unwrap_or(0.0);
                let a = arm_for(e, y);
                (
                    format!("The robot's {} arm moves", e.arms[a].name),
                    Some(e.arms[1 - a].name.clone()),
                )
            }
        };
        let mut prompt = format!(
            "Third-person view from a fixed camera of a bimanual UR3 robot (two six-joint arms with \
             parallel grippers) at a wooden table. {actor}: {}. Scene: {}. ",
            step.description(),
            describe_scene(&scene)
        );
        if let Some(arm) = still {
            prompt.push_str(&format!("The {arm} arm stays still at its ready pose. "));
        }
        prompt.push_str(
            "Objects obey gravity and rest on the table unless grasped; nothing passes through the \
             table; the camera, lighting and background do not change; the robot's links keep their \
             lengths and its joints bend only about their axes.",
        );
        Ok(prompt)
    }

    fn judge(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        _before: &Observation,
        _after: &Observation,
    ) -> Result<Verdict> {
        let task = Self::task_for(instruction)?;
        let step = Self::step_for(subtask)?;
        let scene = lock(&self.world)?.snapshot();
        if let Some(reason) = task.irrecoverable(&scene) {
            return Ok(Verdict::new(VerdictKind::Abort, reason));
        }
        let object = scene.object(task.object_name());
        let held = scene.arms_holding(task.object_name());
        let height = object
            .map(|o| o.position_m.z - o.shape.resting_half_height_m())
            .unwrap_or(0.0);
        if task.step_done(step, &scene) {
            let reason = match step {
                Step::GraspCube => "the cube is between the closed fingers".to_string(),
                Step::GraspBall => "the ball is squeezed between both grippers".to_string(),
                Step::PushCubeToZone => "the cube rests inside the target zone".to_string(),
                Step::LiftCube | Step::LiftBall => {
                    format!(
                        "the {} is held {:.2} m above the table",
                        task.object_name(),
                        height
                    )
                }
            };
            return Ok(Verdict::new(VerdictKind::Continue, reason));
        }
        let verdict = match step {
            Step::GraspCube | Step::GraspBall => Verdict::new(
                VerdictKind::Retry,
                format!(
                    "the grippers closed but the {} was not caught; it is still on the table",
                    task.object_name()
                ),
            ),
            Step::LiftCube if held == 0 => Verdict::new(
                VerdictKind::Replan,
                "the cube is no longer in the gripper; it must be grasped again",
            ),
            Step::LiftBall if held < 2 => Verdict::new(
                VerdictKind::Replan,
                "the ball slipped from the grippers; it must be grasped again",
            ),
            Step::LiftCube | Step::LiftBall => {
                let need = if step == Step::LiftCube {
                    CUBE_LIFT_M
                } else {
                    BALL_LIFT_M
                };
                Verdict::new(
                    VerdictKind::Retry,
                    format!(
                        "the {} is held but only {:.2} m above the table, below {:.2} m",
                        task.object_name(),
                        height,
                        need
                    ),
                )
            }
            Step::PushCubeToZone => {
                let gap = match (object, scene.zone) {
                    (Some(o), Some(z)) => (o.position_m.truncate() - z.centre_m).length(),
                    _ => f64::NAN,
                };
                Verdict::new(
                    VerdictKind::Retry,
                    format!(
                        "the cube is {:.2} m from the zone's centre, not inside it",
                        gap
                    ),
                )
            }
        };
        Ok(verdict)
    }
}
