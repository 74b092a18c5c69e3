//! Building the physics world from a scene: the table, the objects and
//! their colliders, buttons, and each arm's links, palm and fingers.

use glam::{DMat4, Vec3};
use pa_core::kinematics::origin;
use pa_core::Embodiment;
use rapier3d::prelude::*;

use crate::scene::{
    Button, JointKind, SceneObject, SceneState, Shape, BUTTON_CAP_HEIGHT_M, BUTTON_CAP_RADIUS_M,
    BUTTON_HOUSING_HEIGHT_M, BUTTON_HOUSING_RADIUS_M, BUTTON_TRAVEL_M, TABLE_X_RANGE_M,
    TABLE_Y_RANGE_M,
};

use super::{finger_pose, ArmBodies, SimWorld, PALM_DEPTH_M, STEP_S};

/// Height of a button cap's centre when pressed in by `travel_m`, metres.
pub(super) fn cap_centre_z_m(travel_m: f64) -> f64 {
    BUTTON_HOUSING_HEIGHT_M + BUTTON_CAP_HEIGHT_M / 2.0 - travel_m
}

pub(super) fn to_pose(t: &DMat4) -> Pose {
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
        // `frames` ends with the tip frame (it is never empty).
        let flange = frames.last().copied().unwrap_or_default();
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
}
