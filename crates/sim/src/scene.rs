//! The scene as plain data: what is on the table, where the robot is, and
//! what it holds. A [`crate::world::SimWorld`] is built from a [`SceneState`]
//! and can be turned back into one, which is how the imagination model clones
//! the world.

use glam::{DMat4, DQuat, DVec2, DVec3};
use pa_core::Embodiment;
use serde::{Deserialize, Serialize};

/// Top surface of the table is at z = 0; these are its bounds, metres.
pub const TABLE_X_RANGE_M: (f64, f64) = (-0.15, 0.80);
/// Table extent across, metres.
pub const TABLE_Y_RANGE_M: (f64, f64) = (-0.60, 0.60);

/// Shape of an object, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// A box with these half extents.
    Cuboid {
        /// Half sizes along the body axes, metres.
        half_extents_m: [f64; 3],
    },
    /// A sphere.
    Ball {
        /// Radius, metres.
        radius_m: f64,
    },
    /// An upright cylinder: its axis is the body's z axis.
    Cylinder {
        /// Radius, metres.
        radius_m: f64,
        /// Half the height along the axis, metres.
        half_height_m: f64,
    },
}

impl Shape {
    /// Narrowest width a gripper would have to close around, metres.
    pub fn grasp_width_m(&self) -> f64 {
        match *self {
            Shape::Cuboid { half_extents_m: h } => 2.0 * h[0].min(h[1]),
            Shape::Ball { radius_m } | Shape::Cylinder { radius_m, .. } => 2.0 * radius_m,
        }
    }

    /// Half height when resting on the table, metres.
    pub fn resting_half_height_m(&self) -> f64 {
        match *self {
            Shape::Cuboid { half_extents_m: h } => h[2],
            Shape::Ball { radius_m } => radius_m,
            Shape::Cylinder { half_height_m, .. } => half_height_m,
        }
    }

    /// Signed distance from a point in the body's frame to the surface,
    /// metres (negative inside).
    pub fn signed_distance_m(&self, p: DVec3) -> f64 {
        match *self {
            Shape::Cuboid { half_extents_m: h } => {
                let q = p.abs() - DVec3::from(h);
                q.max(DVec3::ZERO).length() + q.max_element().min(0.0)
            }
            Shape::Ball { radius_m } => p.length() - radius_m,
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => {
                let d =
                    glam::DVec2::new(p.truncate().length() - radius_m, p.z.abs() - half_height_m);
                d.max(glam::DVec2::ZERO).length() + d.max_element().min(0.0)
            }
        }
    }

    /// Half the extent of the object posed at `pose` along the world
    /// direction `dir`, metres.
    pub fn half_extent_along(&self, pose: DMat4, dir: DVec3) -> f64 {
        let local = pose.inverse().transform_vector3(dir).normalize_or_zero();
        match *self {
            Shape::Cuboid { half_extents_m: h } => {
                local.x.abs() * h[0] + local.y.abs() * h[1] + local.z.abs() * h[2]
            }
            Shape::Ball { radius_m } => radius_m,
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => {
                radius_m * (1.0 - local.z * local.z).max(0.0).sqrt() + half_height_m * local.z.abs()
            }
        }
    }

    /// Half the object's extent along the body's y axis, metres: where
    /// two grippers pressing from the robot's left and right meet it.
    pub fn half_width_y_m(&self) -> f64 {
        match *self {
            Shape::Cuboid { half_extents_m: h } => h[1],
            Shape::Ball { radius_m } | Shape::Cylinder { radius_m, .. } => radius_m,
        }
    }
}

/// A dynamic object on the table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneObject {
    /// Name used by tasks and prompts, e.g. "cube".
    pub name: String,
    /// Geometry.
    pub shape: Shape,
    /// Centre position in the world, metres.
    pub position_m: DVec3,
    /// Orientation in the world.
    pub rotation: DQuat,
    /// Mass, kilograms.
    pub mass_kg: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Colour for the renderer.
    pub color: [u8; 3],
    /// The revolute joint this object turns on, if it is a hinged part of
    /// another (a laptop's lid).
    #[serde(default)]
    pub hinge: Option<Hinge>,
}

/// A revolute joint between an object and the one it is hinged to. At an
/// angle of 0 the two bodies share their orientation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hinge {
    /// Index of the object this one turns on.
    pub parent: usize,
    /// A point on the hinge axis in the parent's frame, metres.
    pub anchor_in_parent_m: DVec3,
    /// The same point in this object's frame, metres.
    pub anchor_in_self_m: DVec3,
    /// The hinge axis, in both bodies' frames.
    pub axis: DVec3,
    /// The range of the joint angle, radians.
    pub limits_rad: [f64; 2],
}

impl SceneObject {
    /// Pose as a transform.
    pub fn pose(&self) -> DMat4 {
        DMat4::from_rotation_translation(self.rotation, self.position_m)
    }

    /// Half the object's vertical extent as it lies now (a toppled
    /// thermos is lower than a standing one), metres.
    pub fn half_height_m(&self) -> f64 {
        self.shape.half_extent_along(self.pose(), DVec3::Z)
    }
}

/// A marked rectangle on the table top (no collider).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetZone {
    /// Centre (x, y) on the table, metres.
    pub centre_m: DVec2,
    /// Half sizes along x and y, metres.
    pub half_extents_m: DVec2,
}

impl TargetZone {
    /// Whether the point's (x, y) lies inside the zone.
    pub fn contains(&self, p: DVec3) -> bool {
        let d = (p.truncate() - self.centre_m).abs();
        d.x <= self.half_extents_m.x && d.y <= self.half_extents_m.y
    }
}

/// How an object is attached to the grippers, as RLBench attaches a grasped
/// object instead of simulating finger friction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hold {
    /// Held between the fingers of one gripper.
    Single {
        /// Index of the object.
        object: usize,
        /// Index of the arm.
        arm: usize,
        /// Object pose in the gripper's tool frame at the moment of grasping.
        object_in_tcp: DMat4,
    },
    /// Squeezed between both grippers (an object too large for one).
    Both {
        /// Index of the object.
        object: usize,
        /// Object centre minus the midpoint of the two tool points, metres.
        offset_from_midpoint_m: DVec3,
        /// Distance between the tool points when grasped, metres.
        separation_m: f64,
    },
}

impl Hold {
    /// The held object's index.
    pub fn object(&self) -> usize {
        match self {
            Hold::Single { object, .. } | Hold::Both { object, .. } => *object,
        }
    }

    /// Whether `arm` takes part in this hold.
    pub fn involves(&self, arm: usize) -> bool {
        match self {
            Hold::Single { arm: a, .. } => *a == arm,
            Hold::Both { .. } => true,
        }
    }
}

/// Side of a square spot of spilled liquid, metres.
pub const STAIN_CELL_M: f64 = 0.02;

/// One spot of spilled liquid on the table top.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StainCell {
    /// Centre (x, y) on the table, metres.
    pub centre_m: DVec2,
    /// Whether something held has been wiped over it.
    pub wiped: bool,
}

/// Radius of a push button's housing, metres.
pub const BUTTON_HOUSING_RADIUS_M: f64 = 0.035;
/// Height of a push button's housing above the table, metres.
pub const BUTTON_HOUSING_HEIGHT_M: f64 = 0.02;
/// Radius of a push button's cap, metres.
pub const BUTTON_CAP_RADIUS_M: f64 = 0.02;
/// Height of a push button's cap, metres.
pub const BUTTON_CAP_HEIGHT_M: f64 = 0.012;
/// How far a cap can be pressed in, metres.
pub const BUTTON_TRAVEL_M: f64 = 0.008;
/// Travel beyond which a button counts as pressed (the benchmark's), metres.
pub const BUTTON_PRESSED_M: f64 = 0.001;

/// A push button on the table: a fixed housing and a cap on a prismatic
/// joint with a spring that pushes it back out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Button {
    /// The colour's name, as instructions and prompts use it.
    pub colour_name: String,
    /// The cap's colour for the renderer.
    pub colour: [u8; 3],
    /// Centre (x, y) on the table, metres.
    pub centre_m: DVec2,
    /// Whether the task asks for this button.
    pub target: bool,
    /// How far the cap is pressed in now, metres (0 at rest).
    pub travel_m: f64,
}

impl Button {
    /// Whether the cap is pressed in past the benchmark's threshold.
    pub fn pressed(&self) -> bool {
        self.travel_m > BUTTON_PRESSED_M
    }

    /// Height of the cap's top at rest, metres.
    pub fn rest_top_m() -> f64 {
        BUTTON_HOUSING_HEIGHT_M + BUTTON_CAP_HEIGHT_M
    }
}

/// Everything needed to rebuild the world exactly.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneState {
    /// Objects on the table.
    pub objects: Vec<SceneObject>,
    /// The marked zone, if the task has one.
    pub zone: Option<TargetZone>,
    /// Spilled liquid, if the task has some.
    #[serde(default)]
    pub stain: Vec<StainCell>,
    /// Push buttons, if the task has some.
    #[serde(default)]
    pub buttons: Vec<Button>,
    /// Whether every target button has been pressed in at one instant.
    #[serde(default)]
    pub targets_pressed_together: bool,
    /// Robot joint vector (arm joints and gripper openings, embodiment order).
    pub joints: Vec<f64>,
    /// Whether each gripper is commanded closed.
    pub gripper_closed: Vec<bool>,
    /// Current attachments.
    pub holds: Vec<Hold>,
    /// Simulated time, seconds.
    pub time_s: f64,
}

impl SceneState {
    /// The joint vector that holds the robot where it is: measured arm
    /// joints, each gripper commanded open or closed as it is now.
    pub fn commanded(&self, e: &Embodiment) -> Vec<f64> {
        let mut q = self.joints.clone();
        for (a, arm) in e.arms.iter().enumerate() {
            q[e.gripper_index(a)] = if self.gripper_closed[a] {
                0.0
            } else {
                arm.gripper.max_opening_m
            };
        }
        q
    }

    /// How many arms hold the object called `name` (0 if there is none).
    pub fn arms_holding(&self, name: &str) -> usize {
        self.object_index(name).map_or(0, |i| self.held_by_arms(i))
    }

    /// Index of the object called `name`.
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// The object that `object` is (through its hinges) a part of.
    pub fn root_of(&self, mut object: usize) -> usize {
        for _ in 0..self.objects.len() {
            match self.objects.get(object).and_then(|o| o.hinge) {
                Some(h) if h.parent < self.objects.len() => object = h.parent,
                _ => break,
            }
        }
        object
    }

    /// The object called `name`.
    pub fn object(&self, name: &str) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// Whether `object` is held by anything, and by how many arms.
    pub fn held_by_arms(&self, object: usize) -> usize {
        self.holds
            .iter()
            .filter(|h| h.object() == object)
            .map(|h| match h {
                Hold::Single { .. } => 1,
                Hold::Both { .. } => 2,
            })
            .sum()
    }

    /// Whether a point lies above the table top's footprint.
    pub fn over_table(p: DVec3) -> bool {
        (TABLE_X_RANGE_M.0..=TABLE_X_RANGE_M.1).contains(&p.x)
            && (TABLE_Y_RANGE_M.0..=TABLE_Y_RANGE_M.1).contains(&p.y)
    }
}
