//! Scripted demonstrations: motion primitives (move the tool, open or close
//! a gripper, wait) solved with inverse kinematics into a joint-space script,
//! with noise on targets and timing so imagined videos are imperfect the way
//! generated videos are. The primitives are in `builder`, where a gripper
//! takes an object in `geometry`, and each skill is one function: `pick`
//! (grasp, lift, with both arms, hand over), `push`, `tools` (sweep, wipe),
//! `furniture` (open, put in, take out) and `pairs` (a rope's ends, a
//! tissue's corners, two buttons).

mod builder;
mod furniture;
mod geometry;
mod pairs;
mod pick;
mod push;
mod tools;

use glam::DVec3;
use pa_core::Embodiment;
use rand_chacha::ChaCha8Rng;

use crate::scene::SceneState;
use crate::tasks::{Skill, Step, ROPE, TISSUE};
use builder::Builder;
pub use geometry::arm_for;

/// How imperfect the imagined demonstrations are. Level 0 is a perfect
/// demonstration; level 1 (the default) is what we take for a good video model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DemoNoise {
    /// Dimensionless noise level.
    pub level: f64,
}

impl DemoNoise {
    /// Standard deviation of target offsets per axis, metres.
    pub fn position_sigma_m(&self) -> f64 {
        0.006 * self.level
    }
    /// Standard deviation of the relative change of each primitive's duration.
    pub fn timing_sigma(&self) -> f64 {
        0.15 * self.level
    }
    /// Probability that a grasp or push target is imagined visibly off.
    pub fn miss_probability(&self) -> f64 {
        (0.15 * self.level).min(0.9)
    }
    /// How far off a missed target is, metres.
    pub const MISS_OFFSET_M: f64 = 0.035;
}

/// One segment of a script: move through `via` to `target` over
/// `duration_s` seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Duration, seconds.
    pub duration_s: f64,
    /// Intermediate joint commands, evenly spaced along the path (they keep
    /// the tool on a straight line where joint interpolation would curve).
    pub via: Vec<Vec<f64>>,
    /// Full joint command at the end of the segment.
    pub target: Vec<f64>,
}

/// A joint-space script: a start command and segments, each timed with a
/// minimum-jerk profile along its path.
#[derive(Clone, Debug, PartialEq)]
pub struct Script {
    /// Command at time 0.
    pub start: Vec<f64>,
    /// Segments in order.
    pub segments: Vec<Segment>,
}

impl Script {
    /// Total length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(|s| s.duration_s).sum()
    }

    /// The joint command at `t_s`.
    pub fn command_at(&self, t_s: f64) -> Vec<f64> {
        let mut from = &self.start;
        let mut t = t_s.max(0.0);
        for s in &self.segments {
            if t <= s.duration_s {
                let x = t / s.duration_s;
                let blend = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
                let path: Vec<&Vec<f64>> = std::iter::once(from)
                    .chain(&s.via)
                    .chain(std::iter::once(&s.target))
                    .collect();
                let u = blend * (path.len() - 1) as f64;
                let k = (u.floor() as usize).min(path.len() - 2);
                let a = u - k as f64;
                return path[k]
                    .iter()
                    .zip(path[k + 1])
                    .map(|(p, q)| p + a * (q - p))
                    .collect();
            }
            t -= s.duration_s;
            from = &s.target;
        }
        from.clone()
    }
}

/// Why a step cannot be demonstrated from a scene.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DemoError {
    /// An object, zone or dustpan the step needs is not in the scene.
    #[error("the scene has no {0}")]
    Missing(String),
    /// A step on several objects (buttons, a rope, a tissue) named another.
    #[error("the scene has no {object} to {skill:?}")]
    NotOneObject {
        /// What was to be done.
        skill: Skill,
        /// The object named.
        object: String,
    },
    /// The step needs the object held and no gripper holds it.
    #[error("no gripper holds the {0}")]
    NotHeld(String),
    /// The step needs `arm`'s gripper to hold the object.
    #[error("the {arm} gripper does not hold the {object}")]
    NotHeldBy {
        /// The arm's name.
        arm: String,
        /// The object's name.
        object: String,
    },
    /// Nothing is held to put in `container`.
    #[error("no gripper holds anything to put in the {container}")]
    NothingToPutIn {
        /// The container's name.
        container: String,
    },
    /// A pair of ends (rope, tissue) must be held by two grippers.
    #[error("one gripper holds both ends")]
    OneGripperHoldsBoth,
    /// The task is already done for what the step works on.
    #[error("there is no {0}")]
    NothingLeft(&'static str),
    /// Opening needs an object on a joint.
    #[error("the {object} moves on no joint")]
    NoJoint {
        /// The object's name.
        object: String,
    },
    /// Putting in needs a container.
    #[error("nothing can be put in the {object}")]
    NoInterior {
        /// The object's name.
        object: String,
    },
    /// Pressing together needs two arms and two target buttons.
    #[error("pressing two buttons together needs two arms and two target buttons")]
    NotTwoButtons,
    /// No joint configuration puts `arm`'s tool at the target.
    #[error("no inverse kinematics solution for the {arm} arm at {at_m:?}")]
    Unreachable {
        /// The arm's name.
        arm: String,
        /// The target tool position, metres.
        at_m: DVec3,
    },
}

impl DemoError {
    fn missing(what: impl Into<String>) -> Self {
        Self::Missing(what.into())
    }

    fn not_held(what: impl Into<String>) -> Self {
        Self::NotHeld(what.into())
    }
}

/// A demonstration of `step` starting from `scene`.
pub fn demonstrate(
    e: &Embodiment,
    scene: &SceneState,
    step: Step,
    noise: DemoNoise,
    rng: &mut ChaCha8Rng,
) -> Result<Script, DemoError> {
    let mut b = Builder::new(e, scene.commanded(e), noise, rng);
    add_step(&mut b, scene, step)?;
    Ok(b.script)
}

/// Adds the motions of `step` to `b`: one function per skill.
fn add_step(b: &mut Builder<'_>, scene: &SceneState, step: Step) -> Result<(), DemoError> {
    // Steps on what is not one object: buttons, a whole rope or tissue.
    match (step.skill, step.object) {
        (Skill::PressBoth, _) => return pairs::press_buttons(b, scene),
        (Skill::Straighten, ROPE) => return pairs::straighten_rope(b, scene),
        (Skill::Fold, TISSUE) => return pairs::fold_tissue(b, scene),
        _ => {}
    }
    let index = scene
        .object_index(step.object)
        .ok_or_else(|| DemoError::missing(step.object))?;
    match step.skill {
        Skill::PressBoth | Skill::Straighten | Skill::Fold => Err(DemoError::NotOneObject {
            skill: step.skill,
            object: step.object.to_string(),
        }),
        Skill::Open => furniture::open_joint(b, scene, index),
        Skill::PutIn => furniture::put_into(b, scene, index),
        Skill::TakeOut => furniture::take_out(b, scene, index),
        Skill::Grasp => pick::grasp(b, scene, index),
        Skill::Lift => pick::lift(b, scene, index),
        Skill::GraspBoth => pick::grasp_both(b, scene, index),
        Skill::LiftBoth => pick::lift_both(b, scene, index),
        Skill::HandOver => pick::hand_over(b, scene, index),
        Skill::PushToZone => push::push_to_zone(b, scene, index),
        Skill::PushBothToZone => push::push_both_to_zone(b, scene, index),
        Skill::Sweep => tools::sweep(b, scene, index),
        Skill::Wipe => tools::wipe(b, scene, index),
    }
}
