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

/// How deep a link or a gripper's fingertips may go into the table before
/// the verifier refuses a trajectory, metres (the imagined grasps keep the
/// fingertips as far above it: `demo::geometry::grasp_height_m`).
pub const TABLE_TOLERANCE_M: f64 = 0.01;

/// The embedded world's table and the box the tools must stay in, for the
/// verifier.
pub fn workspace() -> pa_core::Workspace {
    pa_core::Workspace {
        table_top_z_m: 0.0,
        table_x_m: TABLE_X_RANGE_M,
        table_y_m: TABLE_Y_RANGE_M,
        table_tolerance_m: TABLE_TOLERANCE_M,
        bounds_min_m: [-0.2, -0.7, -0.01],
        bounds_max_m: [0.9, 0.7, 0.9],
    }
}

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
    /// Volume, cubic metres.
    pub fn volume_m3(&self) -> f64 {
        match *self {
            Shape::Cuboid { half_extents_m: h } => 8.0 * h[0] * h[1] * h[2],
            Shape::Ball { radius_m } => 4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3),
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => std::f64::consts::PI * radius_m * radius_m * 2.0 * half_height_m,
        }
    }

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
    /// The joint this object moves on relative to another object, if it is
    /// a jointed part (a laptop's lid, a drawer in its chest). Older records
    /// call it `hinge`.
    #[serde(default, alias = "hinge")]
    pub joint: Option<ObjectJoint>,
    /// More colliders rigidly attached to the body, drawn and collided with
    /// it (a drawer's box behind its handle, a glass's wall). Grippers close
    /// on the main `shape` only.
    #[serde(default)]
    pub parts: Vec<Part>,
    /// Whether the object is fixed furniture (a cabinet, an oven) that
    /// nothing moves.
    #[serde(default)]
    pub fixed: bool,
    /// The space inside the object where what is put in counts as in it.
    #[serde(default)]
    pub interior: Option<Interior>,
    /// Whether grippers pass through it instead of pushing it (a tissue
    /// the fingers pinch, which a rigid finger would shove aside).
    #[serde(default)]
    pub soft: bool,
}

/// What kind of joint an [`ObjectJoint`] is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Turns about the axis; the coordinate is an angle in radians.
    #[default]
    Revolute,
    /// Slides along the axis; the coordinate is a distance in metres.
    Prismatic,
}

/// A joint between an object and the one it hangs on. At coordinate 0 the
/// two bodies share their orientation and the anchors coincide.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectJoint {
    /// Index of the object this one moves on.
    pub parent: usize,
    /// Revolute, prismatic or ball.
    #[serde(default)]
    pub kind: JointKind,
    /// A point on the joint axis in the parent's frame, metres.
    pub anchor_in_parent_m: DVec3,
    /// The same point in this object's frame, metres.
    pub anchor_in_self_m: DVec3,
    /// The joint axis, in both bodies' frames.
    pub axis: DVec3,
    /// The range of the coordinate (radians, or metres for a prismatic
    /// joint); the lower end is closed or shut.
    #[serde(alias = "limits_rad")]
    pub limits: [f64; 2],
    /// Viscous friction of the joint (a drawer stays where it is let go),
    /// in the physics engine's motor damping units; 0 for none.
    #[serde(default)]
    pub friction: f64,
}

impl ObjectJoint {
    /// Whether the coordinate is within the top sixth of its range: a
    /// drawer pulled out, a door swung open.
    pub fn is_open(&self, coordinate: f64) -> bool {
        coordinate >= self.open_threshold()
    }

    /// The coordinate beyond which the joint counts as open.
    pub fn open_threshold(&self) -> f64 {
        self.limits[1] - (self.limits[1] - self.limits[0]) / 6.0
    }

    /// The transform from this object's frame to the parent's at `coordinate`.
    pub fn child_in_parent(&self, coordinate: f64) -> DMat4 {
        let motion = match self.kind {
            JointKind::Revolute => DMat4::from_axis_angle(self.axis.normalize(), coordinate),
            JointKind::Prismatic => DMat4::from_translation(self.axis.normalize() * coordinate),
        };
        DMat4::from_translation(self.anchor_in_parent_m)
            * motion
            * DMat4::from_translation(-self.anchor_in_self_m)
    }

    /// The coordinate that brings the point `point_in_self_m` of this object
    /// nearest to `target_in_parent_m` (a point in the parent's frame),
    /// within the limits; and how far from the target it then is, metres.
    pub fn follow(&self, point_in_self_m: DVec3, target_in_parent_m: DVec3) -> (f64, f64) {
        let axis = self.axis.normalize();
        let v = point_in_self_m - self.anchor_in_self_m;
        let w = target_in_parent_m - self.anchor_in_parent_m;
        let coordinate = match self.kind {
            JointKind::Prismatic => (w - v).dot(axis),
            JointKind::Revolute => {
                let vp = v - axis * v.dot(axis);
                let wp = w - axis * w.dot(axis);
                axis.dot(vp.cross(wp)).atan2(vp.dot(wp))
            }
        }
        .clamp(self.limits[0], self.limits[1]);
        let reached = self
            .child_in_parent(coordinate)
            .transform_point3(point_in_self_m);
        (coordinate, (reached - target_in_parent_m).length())
    }
}

/// A ball joint between two objects at one point, about which they turn
/// freely: the links of a rope, the pieces of a tissue.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BallLink {
    /// Indices of the two objects.
    pub objects: [usize; 2],
    /// The joint point in each object's frame, metres.
    pub anchors_m: [DVec3; 2],
}

impl BallLink {
    /// A link between objects `a` and `b` (of `objects`) at the world point `at_m`.
    pub fn at(objects: &[SceneObject], a: usize, b: usize, at_m: DVec3) -> Self {
        let local = |i: usize| objects[i].pose().inverse().transform_point3(at_m);
        Self {
            objects: [a, b],
            anchors_m: [local(a), local(b)],
        }
    }
}

/// A collider rigidly attached to an object's body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// Geometry.
    pub shape: Shape,
    /// Centre in the object's frame, metres.
    pub offset_m: DVec3,
    /// Orientation in the object's frame.
    #[serde(default)]
    pub rotation: DQuat,
}

impl Part {
    /// The part's pose in the object's frame.
    pub fn pose(&self) -> DMat4 {
        DMat4::from_rotation_translation(self.rotation, self.offset_m)
    }
}

/// The box, in an object's frame, inside which things count as in it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interior {
    /// Centre of the box, metres.
    pub centre_m: DVec3,
    /// Half sizes of the box, metres.
    pub half_extents_m: DVec3,
    /// Where a held object is let go to put it in (above the floor, in the
    /// open part), metres.
    pub drop_at_m: DVec3,
}

impl Interior {
    /// Whether the point `p_in_self_m` (in the owner's frame) is inside.
    pub fn contains(&self, p_in_self_m: DVec3) -> bool {
        let d = (p_in_self_m - self.centre_m).abs();
        d.x <= self.half_extents_m.x && d.y <= self.half_extents_m.y && d.z <= self.half_extents_m.z
    }

    /// Height of the floor above the box's centre's frame origin, metres.
    pub fn floor_m(&self) -> f64 {
        self.centre_m.z - self.half_extents_m.z
    }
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
    /// A second marked zone, if the task has two (the rope's tail's).
    #[serde(default)]
    pub second_zone: Option<TargetZone>,
    /// The object the task's variation chose, if it chooses one (which
    /// drawer the item goes in).
    #[serde(default)]
    pub target: Option<String>,
    /// Spilled liquid, if the task has some.
    #[serde(default)]
    pub stain: Vec<StainCell>,
    /// Ball joints between objects (ropes, tissues).
    #[serde(default)]
    pub links: Vec<BallLink>,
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

    /// The object that `object` is (through its joints) a part of.
    pub fn root_of(&self, mut object: usize) -> usize {
        for _ in 0..self.objects.len() {
            match self.objects.get(object).and_then(|o| o.joint) {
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

    /// The coordinate of the joint `object` moves on (0 if it has none):
    /// how far a drawer is out, metres, or a door open, radians.
    pub fn joint_coordinate(&self, object: usize) -> f64 {
        let Some((o, j)) = self
            .objects
            .get(object)
            .and_then(|o| o.joint.map(|j| (o, j)))
        else {
            return 0.0;
        };
        let Some(parent) = self.objects.get(j.parent) else {
            return 0.0;
        };
        let axis = j.axis.normalize();
        match j.kind {
            JointKind::Prismatic => {
                let p = parent.pose().inverse().transform_point3(o.position_m);
                (p + j.anchor_in_self_m - j.anchor_in_parent_m).dot(axis)
            }
            JointKind::Revolute => {
                let r = parent.rotation.inverse() * o.rotation;
                let s = DVec3::new(r.x, r.y, r.z).dot(axis);
                let angle = 2.0 * s.atan2(r.w);
                // The same turn either way round: within (-pi, pi].
                (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI
            }
        }
    }

    /// Whether the object called `name` is on a joint and open (a drawer
    /// pulled out, a door swung open).
    pub fn is_open(&self, name: &str) -> bool {
        self.object_index(name).is_some_and(|i| {
            self.objects[i]
                .joint
                .is_some_and(|j| j.is_open(self.joint_coordinate(i)))
        })
    }

    /// Whether `object` hangs on a joint from fixed furniture, so a gripper
    /// holding it drives the joint instead of carrying it freely.
    pub fn on_furniture(&self, object: usize) -> bool {
        self.objects
            .get(object)
            .and_then(|o| o.joint)
            .and_then(|j| self.objects.get(j.parent))
            .is_some_and(|p| p.fixed)
    }

    /// Whether the point `p` (world) lies inside the object called `container`.
    pub fn inside(&self, container: &str, p: DVec3) -> bool {
        self.object(container).is_some_and(|c| {
            c.interior
                .is_some_and(|i| i.contains(c.pose().inverse().transform_point3(p)))
        })
    }

    /// Whether a point lies above the table top's footprint.
    pub fn over_table(p: DVec3) -> bool {
        (TABLE_X_RANGE_M.0..=TABLE_X_RANGE_M.1).contains(&p.x)
            && (TABLE_Y_RANGE_M.0..=TABLE_Y_RANGE_M.1).contains(&p.y)
    }
}
