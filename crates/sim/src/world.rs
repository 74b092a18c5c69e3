//! The physics of the embedded world (rapier3d): a table, dynamic objects and
//! two position-controlled arms whose links and fingers are kinematic bodies,
//! so they push what they touch. Grasping attaches an object that is between
//! the closing fingers and releases it when they open.

use glam::{DMat4, DVec3, Vec3};
use pa_core::embodiment::GripperDescription;
use pa_core::kinematics::origin;
use pa_core::Embodiment;
use rapier3d::prelude::*;

use crate::scene::{
    Button, Hold, JointKind, SceneObject, SceneState, Shape, BUTTON_CAP_HEIGHT_M,
    BUTTON_CAP_RADIUS_M, BUTTON_HOUSING_HEIGHT_M, BUTTON_HOUSING_RADIUS_M, BUTTON_TRAVEL_M,
    STAIN_CELL_M, TABLE_X_RANGE_M, TABLE_Y_RANGE_M,
};

/// Physics time step, seconds.
pub const STEP_S: f64 = 1.0 / 120.0;
/// Radius of the UR3 link capsules, metres (the embodiment carries it).
pub const LINK_RADIUS_M: f64 = 0.022;
/// Least overlap along the fingers between a grasped object and the pads, metres.
pub const MIN_PAD_OVERLAP_M: f64 = 0.015;
/// How far a held handle may lag the tool point before the grip slips, metres.
pub const MAX_HANDLE_MISS_M: f64 = 0.03;
/// Height of the palm along the tool axis, metres.
pub const PALM_DEPTH_M: f64 = 0.03;

/// Body handles of one arm.
struct ArmBodies {
    /// One body per DH segment, posed at the segment's outer frame.
    links: Vec<RigidBodyHandle>,
    palm: RigidBodyHandle,
    fingers: [RigidBodyHandle; 2],
}

/// A running simulation of the table scene.
pub struct SimWorld {
    embodiment: Embodiment,
    physics: PhysicsWorld,
    objects: Vec<RigidBodyHandle>,
    /// The cap of each button (its housing is fixed).
    button_caps: Vec<RigidBodyHandle>,
    arms: Vec<ArmBodies>,
    state: SceneState,
}

/// Height of a button cap's centre when pressed in by `travel_m`, metres.
fn cap_centre_z_m(travel_m: f64) -> f64 {
    BUTTON_HOUSING_HEIGHT_M + BUTTON_CAP_HEIGHT_M / 2.0 - travel_m
}

fn to_pose(t: &DMat4) -> Pose {
    let (_, rotation, translation) = t.to_scale_rotation_translation();
    Pose::from_parts(translation.as_vec3(), rotation.as_quat())
}

/// A cylinder standing along the body's z axis (rapier's stand along y).
fn upright_cylinder(half_height_m: f64, radius_m: f64) -> ColliderBuilder {
    ColliderBuilder::cylinder(half_height_m as f32, radius_m as f32).rotation(Vec3::new(
        std::f32::consts::FRAC_PI_2,
        0.0,
        0.0,
    ))
}

/// Collision group of the robot's links and fingers.
const ROBOT_GROUP: Group = Group::GROUP_2;

fn robot_groups() -> InteractionGroups {
    InteractionGroups::new(ROBOT_GROUP, Group::ALL, Default::default())
}

fn shape_collider(shape: &Shape) -> ColliderBuilder {
    match *shape {
        Shape::Cuboid { half_extents_m: h } => {
            ColliderBuilder::cuboid(h[0] as f32, h[1] as f32, h[2] as f32)
        }
        Shape::Ball { radius_m } => ColliderBuilder::ball(radius_m as f32),
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => upright_cylinder(half_height_m, radius_m),
    }
}

/// The colliders of an object: its shape and its parts, the mass shared
/// by volume; a soft object does not collide with the robot.
fn object_colliders(o: &SceneObject) -> Vec<ColliderBuilder> {
    let total: f64 = o.shape.volume_m3() + o.parts.iter().map(|p| p.shape.volume_m3()).sum::<f64>();
    let groups = if o.soft {
        InteractionGroups::new(Group::GROUP_1, Group::ALL ^ ROBOT_GROUP, Default::default())
    } else {
        InteractionGroups::all()
    };
    let with_mass = |b: ColliderBuilder, shape: &Shape| {
        b.mass((o.mass_kg * shape.volume_m3() / total.max(1e-12)) as f32)
            .friction(o.friction as f32)
            .collision_groups(groups)
    };
    std::iter::once(with_mass(shape_collider(&o.shape), &o.shape))
        .chain(o.parts.iter().map(|p| {
            // A part's own orientation composes with the builder's (the
            // upright cylinder's turn).
            let base = shape_collider(&p.shape);
            let pose = to_pose(&p.pose()) * base.position;
            with_mass(base.position(pose), &p.shape)
        }))
        .collect()
}

/// Pose of the centre of finger `side` (0 at +y, 1 at -y of the tool frame)
/// for an opening.
pub fn finger_pose(flange: &DMat4, g: &GripperDescription, opening_m: f64, side: usize) -> DMat4 {
    let sign = if side == 0 { 1.0 } else { -1.0 };
    let y = sign * (opening_m / 2.0 + g.finger_thickness_m / 2.0);
    let z = PALM_DEPTH_M + (g.finger_length_m - PALM_DEPTH_M) / 2.0;
    *flange * DMat4::from_translation(DVec3::new(0.0, y, z))
}

impl SimWorld {
    /// Builds the world from a scene state.
    pub fn new(embodiment: Embodiment, state: SceneState) -> Self {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vec3::new(0.0, 0.0, -9.81);
        physics.integration_parameters.dt = STEP_S as f32;

        let (x0, x1) = TABLE_X_RANGE_M;
        let (y0, y1) = TABLE_Y_RANGE_M;
        let table = physics.insert_body(RigidBodyBuilder::fixed().translation(Vec3::new(
            ((x0 + x1) / 2.0) as f32,
            ((y0 + y1) / 2.0) as f32,
            -0.02,
        )));
        physics.insert_collider(
            ColliderBuilder::cuboid(((x1 - x0) / 2.0) as f32, ((y1 - y0) / 2.0) as f32, 0.02)
                .friction(0.6),
            Some(table),
        );

        let objects: Vec<RigidBodyHandle> = state
            .objects
            .iter()
            .map(|o| {
                let builder = if o.fixed {
                    RigidBodyBuilder::fixed()
                } else {
                    RigidBodyBuilder::dynamic()
                        .linear_damping(0.2)
                        .angular_damping(0.5)
                        // A sleeping body is not woken by a kinematic finger
                        // moving into it: it would be pushed only once deeply
                        // penetrated, and then stick.
                        .can_sleep(false)
                };
                let body = physics.insert_body(builder.pose(to_pose(&o.pose())));
                for c in object_colliders(o) {
                    physics.insert_collider(c, Some(body));
                }
                body
            })
            .collect();

        // Jointed parts move on their joints, within their limits.
        for (i, o) in state.objects.iter().enumerate() {
            let Some(j) = o
                .joint
                .filter(|j| j.parent < objects.len() && j.parent != i)
            else {
                continue;
            };
            let (a1, a2) = (j.anchor_in_parent_m.as_vec3(), j.anchor_in_self_m.as_vec3());
            let limits = [j.limits[0] as f32, j.limits[1] as f32];
            let friction = j.friction as f32;
            // One free axis: turning about x or sliding along x of the
            // joint's frame, whose x is the joint's axis.
            let (mut joint, free): (GenericJoint, JointAxis) = match j.kind {
                JointKind::Revolute => (
                    RevoluteJointBuilder::new(j.axis.as_vec3()).build().into(),
                    JointAxis::AngX,
                ),
                JointKind::Prismatic => (
                    PrismaticJointBuilder::new(j.axis.as_vec3()).build().into(),
                    JointAxis::LinX,
                ),
            };
            joint
                .set_local_anchor1(a1)
                .set_local_anchor2(a2)
                .set_limits(free, limits)
                .set_contacts_enabled(false);
            if friction > 0.0 {
                joint.set_motor_velocity(free, 0.0, friction);
            }
            physics.insert_impulse_joint(objects[j.parent], objects[i], joint);
        }
        for link in &state.links {
            let [a, b] = link.objects;
            if a.max(b) >= objects.len() || a == b {
                continue;
            }
            physics.insert_impulse_joint(
                objects[a],
                objects[b],
                SphericalJointBuilder::new()
                    .local_anchor1(link.anchors_m[0].as_vec3())
                    .local_anchor2(link.anchors_m[1].as_vec3())
                    .contacts_enabled(false),
            );
        }

        let button_caps = state
            .buttons
            .iter()
            .map(|b| Self::insert_button(&mut physics, b))
            .collect();

        let arms = (0..embodiment.arms.len())
            .map(|a| Self::insert_arm(&mut physics, &embodiment, a, &state.joints))
            .collect();

        let mut world = Self {
            embodiment,
            physics,
            objects,
            button_caps,
            arms,
            state,
        };
        for i in 0..world.state.holds.len() {
            let object = world.state.holds[i].object();
            world.physics.bodies[world.objects[object]]
                .set_body_type(RigidBodyType::KinematicPositionBased, true);
        }
        world
    }

    /// A fixed housing and a cap on a vertical prismatic joint, limited to
    /// the button's travel, with a stiff spring back to rest.
    fn insert_button(physics: &mut PhysicsWorld, b: &Button) -> RigidBodyHandle {
        let c = b.centre_m;
        let housing_z = BUTTON_HOUSING_HEIGHT_M / 2.0;
        let housing = physics.insert_body(RigidBodyBuilder::fixed().translation(Vec3::new(
            c.x as f32,
            c.y as f32,
            housing_z as f32,
        )));
        physics.insert_collider(
            upright_cylinder(housing_z, BUTTON_HOUSING_RADIUS_M),
            Some(housing),
        );
        let cap = physics.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vec3::new(
                    c.x as f32,
                    c.y as f32,
                    cap_centre_z_m(b.travel_m) as f32,
                ))
                // The spring holds the cap up; only a finger moves it.
                .gravity_scale(0.0)
                .can_sleep(false),
        );
        physics.insert_collider(
            upright_cylinder(BUTTON_CAP_HEIGHT_M / 2.0, BUTTON_CAP_RADIUS_M)
                .mass(0.01)
                .friction(0.8),
            Some(cap),
        );
        let rest = (cap_centre_z_m(0.0) - housing_z) as f32;
        physics.insert_impulse_joint(
            housing,
            cap,
            PrismaticJointBuilder::new(Vec3::Z)
                .local_anchor1(Vec3::new(0.0, 0.0, rest))
                .local_anchor2(Vec3::ZERO)
                .limits([-(BUTTON_TRAVEL_M as f32), 0.0])
                .motor_position(0.0, 2000.0, 60.0)
                .contacts_enabled(false),
        );
        cap
    }

    fn insert_arm(physics: &mut PhysicsWorld, e: &Embodiment, a: usize, q: &[f64]) -> ArmBodies {
        let arm = &e.arms[a];
        let frames = e.arm_frames(a, q);
        let links = (1..frames.len())
            .map(|k| {
                let prev_local = frames[k].inverse().transform_point3(origin(&frames[k - 1]));
                let body = physics.insert_body(
                    RigidBodyBuilder::kinematic_position_based().pose(to_pose(&frames[k])),
                );
                physics.insert_collider(
                    ColliderBuilder::capsule_from_endpoints(
                        Vec3::ZERO,
                        prev_local.as_vec3(),
                        arm.link_radius_m as f32,
                    )
                    .friction(0.8)
                    .collision_groups(robot_groups()),
                    Some(body),
                );
                body
            })
            .collect();
        let flange = *frames.last().expect("arm has links");
        let half_span = (arm.gripper.max_opening_m / 2.0 + arm.gripper.finger_thickness_m) as f32;
        let palm = physics
            .insert_body(RigidBodyBuilder::kinematic_position_based().pose(to_pose(&flange)));
        physics.insert_collider(
            ColliderBuilder::cuboid(0.02, half_span, (PALM_DEPTH_M / 2.0) as f32)
                .translation(Vec3::new(0.0, 0.0, (PALM_DEPTH_M / 2.0) as f32))
                .collision_groups(robot_groups()),
            Some(palm),
        );
        let opening = e.gripper_opening(a, q);
        let half_finger = ((arm.gripper.finger_length_m - PALM_DEPTH_M) / 2.0) as f32;
        let fingers = [0, 1].map(|side| {
            let pose = finger_pose(&flange, &arm.gripper, opening, side);
            let body = physics
                .insert_body(RigidBodyBuilder::kinematic_position_based().pose(to_pose(&pose)));
            physics.insert_collider(
                ColliderBuilder::cuboid(
                    (arm.gripper.finger_width_m / 2.0) as f32,
                    (arm.gripper.finger_thickness_m / 2.0) as f32,
                    half_finger,
                )
                .friction(0.5)
                .collision_groups(robot_groups()),
                Some(body),
            );
            body
        });
        ArmBodies {
            links,
            palm,
            fingers,
        }
    }

    /// The embodiment simulated.
    pub fn embodiment(&self) -> &Embodiment {
        &self.embodiment
    }

    /// The current state, with object poses read from the physics.
    pub fn snapshot(&self) -> SceneState {
        let mut s = self.state.clone();
        for (o, h) in s.objects.iter_mut().zip(&self.objects) {
            let body = &self.physics.bodies[*h];
            o.position_m = body.translation().as_dvec3();
            o.rotation = body.rotation().as_dquat().normalize();
        }
        // Button travel is read into the state after every physics step.
        s
    }

    /// How far button `k`'s cap is pressed in, from its height, metres.
    fn button_travel_m(&self, k: usize) -> f64 {
        let z = self.physics.bodies[self.button_caps[k]].translation().z as f64;
        (cap_centre_z_m(0.0) - z).clamp(0.0, BUTTON_TRAVEL_M)
    }

    /// Measured joint vector (arm joints in radians, gripper openings in metres).
    pub fn joints(&self) -> &[f64] {
        &self.state.joints
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.state.time_s
    }

    /// The current attachments.
    pub fn holds(&self) -> &[Hold] {
        &self.state.holds
    }

    /// Advances one physics step while tracking `command` (a full joint
    /// vector): arm joints move toward it within their velocity limits; a
    /// gripper closes when its commanded opening is below half its range.
    /// Returns descriptions of grasps made or lost during the step.
    pub fn step(&mut self, command: &[f64]) -> Vec<String> {
        let e = &self.embodiment;
        let limits = e.joint_limits();
        for a in 0..e.arms.len() {
            let o = e.arm_offset(a);
            let n = e.arms[a].joint_names.len();
            for j in o..o + n {
                let max_step = limits[j].velocity * STEP_S;
                let target = command[j].clamp(limits[j].lower, limits[j].upper);
                let delta = (target - self.state.joints[j]).clamp(-max_step, max_step);
                self.state.joints[j] += delta;
            }
            let g = &e.arms[a].gripper;
            self.state.gripper_closed[a] = command[o + n] < g.max_opening_m / 2.0;
        }
        let mut events = self.update_grippers();
        events.extend(self.update_holds());
        self.place_kinematic_bodies();
        self.physics.step();
        self.wipe();
        for k in 0..self.state.buttons.len() {
            self.state.buttons[k].travel_m = self.button_travel_m(k);
        }
        let mut targets = self.state.buttons.iter().filter(|b| b.target).peekable();
        if targets.peek().is_some() && targets.all(Button::pressed) {
            self.state.targets_pressed_together = true;
        }
        self.state.time_s += STEP_S;
        events
    }

    /// Runs `steps` physics steps holding the current command.
    pub fn settle(&mut self, steps: usize) {
        let hold = self.commanded_now();
        for _ in 0..steps {
            self.step(&hold);
        }
    }

    /// The joint vector that keeps the robot where it is, grippers as commanded.
    pub fn commanded_now(&self) -> Vec<f64> {
        self.state.commanded(&self.embodiment)
    }

    fn update_grippers(&mut self) -> Vec<String> {
        let mut events = Vec::new();
        for a in 0..self.embodiment.arms.len() {
            let arm = &self.embodiment.arms[a];
            let g = self.embodiment.gripper_index(a);
            let closed = self.state.gripper_closed[a];
            let held_width = self.state.holds.iter().find_map(|h| match h {
                Hold::Single {
                    object, arm: ha, ..
                } if *ha == a => Some(self.state.objects[*object].shape.grasp_width_m()),
                _ => None,
            });
            if !closed {
                let before = self.state.holds.len();
                self.state.holds.retain(|h| !h.involves(a));
                if self.state.holds.len() < before {
                    events.push(format!(
                        "{} gripper opened and released its object",
                        arm.name
                    ));
                }
            }
            let target = if closed {
                held_width.unwrap_or(0.0)
            } else {
                arm.gripper.max_opening_m
            };
            let step = arm.gripper.speed_m_per_s * STEP_S;
            let now = self.state.joints[g];
            self.state.joints[g] = now + (target - now).clamp(-step, step);
        }
        events
    }

    fn update_holds(&mut self) -> Vec<String> {
        let mut events = Vec::new();
        let e = &self.embodiment;
        let q = &self.state.joints;
        let tcps: Vec<DMat4> = (0..e.arms.len()).map(|a| e.tcp(a, q)).collect();
        // Losing a two-handed hold: the grippers drew apart or pressed through.
        let mut kept = Vec::new();
        for mut h in self.state.holds.drain(..) {
            if let Hold::Both { separation_m, .. } = &mut h {
                let now = (origin(&tcps[0]) - origin(&tcps[1])).length();
                // Pressing harder tightens the grip; drawing apart loses it.
                *separation_m = separation_m.min(now);
                if now - *separation_m > 0.03 {
                    events.push(format!(
                        "two-handed hold lost: grippers {:.3} m apart, grasped at {:.3} m",
                        now, *separation_m
                    ));
                    continue;
                }
            }
            kept.push(h);
        }
        // A gripper on a handle follows the joint; pulled off its path, it slips.
        kept.retain(|h| match h {
            Hold::Single {
                object,
                arm,
                object_in_tcp,
            } if self.state.on_furniture(*object) => {
                let (_, miss_m) = self.driven_pose(*object, &tcps[*arm], object_in_tcp);
                if miss_m > MAX_HANDLE_MISS_M {
                    events.push(format!(
                        "{} gripper slipped off the {} ({:.3} m from where the joint lets it go)",
                        e.arms[*arm].name, self.state.objects[*object].name, miss_m
                    ));
                }
                miss_m <= MAX_HANDLE_MISS_M
            }
            _ => true,
        });
        self.state.holds = kept;
        let positions: Vec<DVec3> = self
            .objects
            .iter()
            .map(|h| self.physics.bodies[*h].translation().as_dvec3())
            .collect();
        // New single-gripper grasps: an object between the closing fingers.
        for (a, arm) in e.arms.iter().enumerate() {
            if !self.state.gripper_closed[a] || self.state.holds.iter().any(|h| h.involves(a)) {
                continue;
            }
            let opening = e.gripper_opening(a, q);
            let tcp_inv = tcps[a].inverse();
            for (i, obj) in self.state.objects.iter().enumerate() {
                let width = obj.shape.grasp_width_m();
                // An object held by the other gripper alone may be taken
                // over (a handover); one held by both may not.
                let taken = self.state.holds.iter().any(|h| {
                    h.object() == i
                        && match h {
                            Hold::Both { .. } => true,
                            Hold::Single { arm: b, .. } => *b == a,
                        }
                });
                if width > arm.gripper.max_opening_m - 0.005 || taken || obj.fixed {
                    continue;
                }
                // The object lies between the finger pads: its centre within
                // the opening and along the pads' length, and its extent across
                // the pads overlapping them (a bar may be held by one end).
                let g = &arm.gripper;
                let pose = self.pose_of(i);
                let p = tcp_inv.transform_point3(positions[i]);
                let pad_top = g.tcp_offset_m - PALM_DEPTH_M;
                let pad_tip = g.finger_length_m - g.tcp_offset_m;
                let across = obj.shape.half_extent_along(pose, tcps[a].x_axis.truncate());
                // Along the fingers, the object and the pads overlap by at
                // least this much (a tall object may stand below the tips).
                let along = obj.shape.half_extent_along(pose, tcps[a].z_axis.truncate());
                let overlap = (pad_tip).min(p.z + along) - (-pad_top).max(p.z - along);
                let between = p.x.abs() <= g.finger_width_m / 2.0 + across
                    && p.y.abs() <= opening / 2.0
                    && overlap >= MIN_PAD_OVERLAP_M.min(along);
                // A handle on fixed furniture cannot be drawn to the middle
                // by the fingers: it is caught off-centre, once the nearer
                // finger reaches it and the other closes on it.
                let fixed_handle = self.state.on_furniture(i);
                let off_centre = if fixed_handle { 2.0 * p.y.abs() } else { 0.0 };
                // (Once slipped, closed fingers do not catch it again.)
                let closing_on = !fixed_handle || opening > width;
                if between && closing_on && opening <= width + off_centre + 0.006 {
                    let object_in_tcp = tcp_inv * pose;
                    self.state.holds.push(Hold::Single {
                        object: i,
                        arm: a,
                        object_in_tcp,
                    });
                    events.push(format!("{} gripper grasped the {}", arm.name, obj.name));
                    break;
                }
            }
        }
        // New two-handed grasps: both closed grippers pressing on opposite
        // sides of an object too wide for one gripper.
        if e.arms.len() == 2
            && self.state.gripper_closed.iter().all(|c| *c)
            && self.state.holds.is_empty()
        {
            let narrowest_opening = e
                .arms
                .iter()
                .map(|a| a.gripper.max_opening_m)
                .fold(f64::INFINITY, f64::min);
            for (i, obj) in self.state.objects.iter().enumerate() {
                if obj.shape.grasp_width_m() <= narrowest_opening - 0.005
                    || self.state.objects[self.state.root_of(i)].fixed
                {
                    continue;
                }
                let c = positions[i];
                let body_inv = self.pose_of(i).inverse();
                let touching = |tcp: &DMat4| {
                    let d = obj
                        .shape
                        .signed_distance_m(body_inv.transform_point3(origin(tcp)));
                    (-0.02..=0.03).contains(&d)
                };
                let d0 = origin(&tcps[0]) - c;
                let d1 = origin(&tcps[1]) - c;
                if touching(&tcps[0])
                    && touching(&tcps[1])
                    && d0.normalize().dot(d1.normalize()) < -0.6
                {
                    // Pressing a hinged part holds what it is hinged to.
                    let root = self.state.root_of(i);
                    let mid = (origin(&tcps[0]) + origin(&tcps[1])) / 2.0;
                    self.state.holds.push(Hold::Both {
                        object: root,
                        offset_from_midpoint_m: positions[root] - mid,
                        separation_m: (d0 - d1).length(),
                    });
                    events.push(format!(
                        "both grippers grasped the {}",
                        self.state.objects[root].name
                    ));
                    break;
                }
            }
        }
        // Held objects are carried kinematically; released ones fall again.
        for (i, h) in self.objects.iter().enumerate() {
            if self.state.objects[i].fixed {
                continue;
            }
            let held = self.state.held_by_arms(i) > 0;
            let body = &mut self.physics.bodies[*h];
            let want = if held {
                RigidBodyType::KinematicPositionBased
            } else {
                RigidBodyType::Dynamic
            };
            if body.body_type() != want {
                body.set_body_type(want, true);
                body.set_linvel(Vec3::ZERO, true);
                body.set_angvel(Vec3::ZERO, true);
            }
        }
        events
    }

    /// Spots of liquid under a held object pressed to the table are wiped.
    fn wipe(&mut self) {
        if self.state.stain.iter().all(|c| c.wiped) {
            return;
        }
        for i in 0..self.objects.len() {
            if self.state.held_by_arms(i) == 0 {
                continue;
            }
            let shape = self.state.objects[i].shape;
            let pose = self.pose_of(i);
            if origin(&pose).z - shape.half_extent_along(pose, DVec3::Z) > 0.006 {
                continue;
            }
            let inv = pose.inverse();
            let hx = shape.half_extent_along(pose, pose.x_axis.truncate());
            let hy = shape.half_extent_along(pose, pose.y_axis.truncate());
            let reach = STAIN_CELL_M / 2.0;
            for cell in self.state.stain.iter_mut().filter(|c| !c.wiped) {
                let p = inv.transform_point3(cell.centre_m.extend(0.0));
                cell.wiped = p.x.abs() <= hx + reach && p.y.abs() <= hy + reach;
            }
        }
    }

    /// The pose of a jointed part of fixed furniture held at its grasped
    /// point by a tool at `tcp`: the joint coordinate that brings that point
    /// nearest the tool point; and how far from it the point then is, metres.
    fn driven_pose(&self, object: usize, tcp: &DMat4, object_in_tcp: &DMat4) -> (DMat4, f64) {
        let o = &self.state.objects[object];
        let Some(j) = o.joint else {
            return (*tcp * *object_in_tcp, 0.0);
        };
        // Fixed furniture does not move: its pose in the state is current.
        let parent = self.state.objects[j.parent].pose();
        let grasped_in_self = object_in_tcp.inverse().transform_point3(DVec3::ZERO);
        let target = parent.inverse().transform_point3(origin(tcp));
        let (coordinate, miss_m) = j.follow(grasped_in_self, target);
        (parent * j.child_in_parent(coordinate), miss_m)
    }

    fn pose_of(&self, object: usize) -> DMat4 {
        let body = &self.physics.bodies[self.objects[object]];
        DMat4::from_rotation_translation(body.rotation().as_dquat(), body.translation().as_dvec3())
    }

    fn place_kinematic_bodies(&mut self) {
        let e = &self.embodiment;
        let q = &self.state.joints;
        for (a, bodies) in self.arms.iter().enumerate() {
            let arm = &e.arms[a];
            let frames = e.arm_frames(a, q);
            for (k, h) in bodies.links.iter().enumerate() {
                self.physics.bodies[*h].set_next_kinematic_position(to_pose(&frames[k + 1]));
            }
            let flange = *frames.last().expect("arm has links");
            self.physics.bodies[bodies.palm].set_next_kinematic_position(to_pose(&flange));
            let opening = e.gripper_opening(a, q);
            for (side, h) in bodies.fingers.iter().enumerate() {
                let pose = finger_pose(&flange, &arm.gripper, opening, side);
                self.physics.bodies[*h].set_next_kinematic_position(to_pose(&pose));
            }
        }
        let tcps: Vec<DMat4> = (0..e.arms.len()).map(|a| e.tcp(a, q)).collect();
        for h in &self.state.holds {
            let pose = match h {
                Hold::Single {
                    object,
                    arm,
                    object_in_tcp,
                } if self.state.on_furniture(*object) => (
                    *object,
                    self.driven_pose(*object, &tcps[*arm], object_in_tcp).0,
                ),
                Hold::Single {
                    object,
                    arm,
                    object_in_tcp,
                } => (*object, tcps[*arm] * *object_in_tcp),
                Hold::Both {
                    object,
                    offset_from_midpoint_m,
                    ..
                } => {
                    let mid = (origin(&tcps[0]) + origin(&tcps[1])) / 2.0;
                    let rot = self.physics.bodies[self.objects[*object]]
                        .rotation()
                        .as_dquat();
                    (
                        *object,
                        DMat4::from_rotation_translation(rot, mid + *offset_from_midpoint_m),
                    )
                }
            };
            self.physics.bodies[self.objects[pose.0]].set_next_kinematic_position(to_pose(&pose.1));
        }
    }
}
