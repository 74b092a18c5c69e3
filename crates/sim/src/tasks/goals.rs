//! What achieving a task means: the goals, the lifts and tolerances they
//! use, and the success and irrecoverable-failure checks on a scene.

use serde::Serialize;

use super::*;

/// Minimum lift of the cube's lowest point above the table for "pick the cube", metres.
pub const CUBE_LIFT_M: f64 = 0.10;
/// Minimum lift of the ball's lowest point above the table for "lift the ball", metres.
pub const BALL_LIFT_M: f64 = 0.15;
/// Clearance under an object one gripper lifts, metres.
pub const SINGLE_LIFT_M: f64 = CUBE_LIFT_M;
/// Clearance under an object both grippers lift, metres.
pub const BOTH_LIFT_M: f64 = BALL_LIFT_M;
/// Fraction of the liquid's spots that must be wiped.
pub const WIPED_FRACTION: f64 = 0.9;
/// Clearance under a handed-over item (the benchmark's 0.8 m over its
/// 0.75 m table), metres.
pub const HANDOVER_LIFT_M: f64 = 0.05;

/// What must be opened before something is put in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Opening {
    /// Nothing (a glass is open at the top).
    Nothing,
    /// The container itself (a drawer is pulled out).
    Container,
    /// The named door or lid.
    Door(&'static str),
}

impl Opening {
    /// What is opened before something goes into `container`.
    pub fn opener(self, container: &'static str) -> Option<&'static str> {
        match self {
            Opening::Nothing => None,
            Opening::Container => Some(container),
            Opening::Door(d) => Some(d),
        }
    }
}

/// Most a folded corner may lie from the corner it is folded onto, metres.
pub const FOLD_TOLERANCE_M: f64 = 0.04;

/// What achieving a task means, in terms the plan, the checks and the
/// oracle share.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Goal {
    /// The object's centre rests inside the target zone.
    Push {
        /// The object pushed.
        object: &'static str,
        /// Whether both arms push it together.
        both: bool,
    },
    /// Each object is held by a gripper with its lowest point at least
    /// `lift_m` above the table (in this order).
    Pick {
        /// The objects, picked one after the other.
        objects: &'static [&'static str],
        /// Clearance required, metres.
        lift_m: f64,
    },
    /// Every target button was pressed in at the same instant.
    PressButtons,
    /// Every piece of dirt rests inside the dustpan (the zone), swept there
    /// with the held tool.
    Sweep {
        /// The object swept with.
        tool: &'static str,
        /// The pieces of dirt.
        dirt: &'static [&'static str],
    },
    /// At least `fraction` of the spilled liquid's spots are wiped with the
    /// held tool.
    Wipe {
        /// The object wiped with.
        tool: &'static str,
        /// Fraction of spots that must be wiped.
        fraction: f64,
    },
    /// The object, first picked by the left gripper, is held by the right
    /// gripper alone with its lowest point at least `lift_m` above the table.
    HandOver {
        /// The object handed over.
        object: &'static str,
        /// Clearance required, metres.
        lift_m: f64,
    },
    /// The object rests inside the container, let go (and, with
    /// `hands_free`, neither gripper holds anything).
    PutIn {
        /// The object put in.
        object: &'static str,
        /// The containers one of which the scene chooses (its `target`); the
        /// first when it chooses none.
        containers: &'static [&'static str],
        /// What is opened first.
        opening: Opening,
        /// Whether both grippers must be empty at the end.
        hands_free: bool,
    },
    /// The object's middle is out of the container, and both grippers are empty.
    TakeOut {
        /// The object taken out.
        object: &'static str,
        /// Where from.
        container: &'static str,
        /// The door opened first.
        door: &'static str,
    },
    /// The rope's head rests in the first zone and its tail in the second.
    Straighten {
        /// The end for the first zone.
        head: &'static str,
        /// The end for the second zone.
        tail: &'static str,
    },
    /// Each near corner lies within [`FOLD_TOLERANCE_M`] of its far corner,
    /// let go: the tissue is folded in half.
    Fold {
        /// (near corner, far corner) pairs; the near ones are held.
        corners: &'static [(&'static str, &'static str)],
    },
    /// The object is held between both grippers with its lowest point at
    /// least `lift_m` above the table, and the riders are still on it.
    LiftBoth {
        /// The object lifted.
        object: &'static str,
        /// Clearance required, metres.
        lift_m: f64,
        /// Objects resting on it that must come along.
        riders: &'static [&'static str],
    },
}

pub(crate) const TWO_BALLS: &[&str] = &["left ball", "right ball"];
pub(crate) const TISSUE_CORNERS: &[(&str, &str)] = &[
    (TISSUE_LEFT, TISSUE_FAR_LEFT),
    (TISSUE_RIGHT, TISSUE_FAR_RIGHT),
];
/// What subtasks on the whole rope call it.
pub const ROPE: &str = "rope";
/// What subtasks on the whole tissue call it.
pub const TISSUE: &str = "tissue";

/// The five pieces of dirt of the dustpan task.
pub const DIRT: &[&str] = &["dirt 1", "dirt 2", "dirt 3", "dirt 4", "dirt 5"];

/// What subtasks on a scene's target buttons call them.
pub const TARGET_BUTTONS: &str = "target buttons";

impl Task {
    /// The instruction for `scene`: the task's, naming what the scene's
    /// variation chose ("put the item in the top drawer", "push the two
    /// target buttons, the red and blue ones, at the same time").
    pub fn instruction_in(self, scene: &SceneState) -> String {
        match (self.goal(), &scene.target) {
            (Goal::PutIn { object, .. }, Some(target)) => {
                format!("put the {object} in the {target}")
            }
            (Goal::PressButtons, _) if scene.buttons.iter().any(|b| b.target) => {
                let colours: Vec<&str> = scene
                    .buttons
                    .iter()
                    .filter(|b| b.target)
                    .map(|b| b.colour_name.as_str())
                    .collect();
                format!(
                    "push the two target buttons, the {} ones, at the same time",
                    colours.join(" and ")
                )
            }
            _ => self.instruction().to_string(),
        }
    }

    /// The container the scene's variation chose for a task that puts
    /// something in one.
    pub fn container(self, scene: &SceneState) -> Option<&'static str> {
        match self.goal() {
            Goal::PutIn { containers, .. } => containers
                .iter()
                .copied()
                .find(|c| scene.target.as_deref() == Some(*c))
                .or(containers.first().copied()),
            Goal::TakeOut { container, .. } => Some(container),
            _ => None,
        }
    }

    /// Whether the task is achieved in `scene`.
    pub fn success(self, scene: &SceneState) -> bool {
        match self.goal() {
            Goal::PressButtons => scene.targets_pressed_together,
            Goal::Sweep { dirt, .. } => dirt.iter().all(|d| in_zone(scene, d)),
            Goal::Push { object, .. } => in_zone(scene, object),
            Goal::Pick { objects, lift_m } => objects
                .iter()
                .all(|o| scene.arms_holding(o) >= 1 && clearance_m(scene, o) >= lift_m),
            Goal::HandOver { object, lift_m } => {
                held_by_right_alone(scene, object) && clearance_m(scene, object) >= lift_m
            }
            Goal::Wipe { fraction, .. } => wiped_fraction(scene) >= fraction,
            Goal::LiftBoth {
                object,
                lift_m,
                riders,
            } => {
                held_by_both(scene, object)
                    && clearance_m(scene, object) >= lift_m
                    && riders
                        .iter()
                        .all(|r| clearance_m(scene, r) >= lift_m && rides_on(scene, r, object))
            }
            Goal::PutIn {
                object, hands_free, ..
            } => {
                let container = self.container(scene).unwrap_or_default();
                put_in(scene, object, container)
                    && scene.arms_holding(object) == 0
                    && (!hands_free || scene.holds.is_empty())
            }
            Goal::TakeOut {
                object, container, ..
            } => {
                scene.object(object).is_some()
                    && !put_in(scene, object, container)
                    && scene.holds.is_empty()
            }
            Goal::Straighten { head, tail } => {
                in_zone(scene, head) && in_zone_of(scene, tail, scene.second_zone)
            }
            Goal::Fold { corners } => corners.iter().all(|(near, far)| {
                scene.arms_holding(near) == 0
                    && distance_xy_m(scene, near, far).is_some_and(|d| d <= FOLD_TOLERANCE_M)
            }),
        }
    }

    /// A reason the task can no longer be done, if there is one: an object
    /// it needs left the table or fell to the floor, or what should ride on
    /// the lifted object fell off it.
    pub fn irrecoverable(self, scene: &SceneState) -> Option<String> {
        if let Goal::LiftBoth { object, riders, .. } = self.goal() {
            if let Some(r) = riders.iter().find(|r| !rides_on(scene, r, object)) {
                return Some(format!("the {r} fell off the {object}"));
            }
        }
        if let Goal::PutIn {
            object, containers, ..
        } = self.goal()
        {
            // Something meant to stand (a glass, a pencil) lies on its side.
            let toppled = |name: &str| {
                scene.object(name).is_some_and(|o| {
                    matches!(o.shape, crate::scene::Shape::Cylinder { .. })
                        && !o.fixed
                        && (o.rotation * glam::DVec3::Z).z < 0.5
                })
            };
            let container = self.container(scene).unwrap_or_default();
            if let Some(c) = containers.iter().find(|c| toppled(c)) {
                return Some(format!("the {c} fell over"));
            }
            // Lying down, it fits only a container wider than it is long.
            let too_long = match (scene.object(object), scene.object(container)) {
                (Some(o), Some(c)) => c.interior.is_some_and(|i| {
                    2.0 * o.shape.resting_half_height_m()
                        > 2.0 * i.half_extents_m.x.max(i.half_extents_m.y)
                }),
                _ => false,
            };
            if too_long
                && toppled(object)
                && scene.arms_holding(object) == 0
                && !put_in(scene, object, container)
            {
                return Some(format!("the {object} fell over on the table"));
            }
        }
        self.objects().into_iter().find_map(|name| {
            let o = scene.object(name)?;
            (o.position_m.z < -0.05 || !SceneState::over_table(o.position_m)).then(|| {
                format!(
                    "the {} fell off the table (at {:.2}, {:.2}, {:.2} m)",
                    o.name, o.position_m.x, o.position_m.y, o.position_m.z
                )
            })
        })
    }

    /// The clearance the task's lifts need, metres (0 for pushes and wipes).
    pub fn lift_m(self) -> f64 {
        match self.goal() {
            Goal::Push { .. }
            | Goal::Wipe { .. }
            | Goal::PressButtons
            | Goal::Sweep { .. }
            | Goal::PutIn { .. }
            | Goal::TakeOut { .. }
            | Goal::Straighten { .. }
            | Goal::Fold { .. } => 0.0,
            Goal::Pick { lift_m, .. }
            | Goal::HandOver { lift_m, .. }
            | Goal::LiftBoth { lift_m, .. } => lift_m,
        }
    }
}
