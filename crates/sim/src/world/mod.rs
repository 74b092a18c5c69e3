//! The physics of the embedded world (rapier3d): a table, dynamic objects and
//! two position-controlled arms whose links and fingers are kinematic bodies,
//! so they push what they touch. Grasping attaches an object that is between
//! the closing fingers and releases it when they open.

use glam::{DMat4, DVec3};
use pa_core::embodiment::GripperDescription;
use pa_core::kinematics::origin;
use pa_core::Embodiment;
use rapier3d::prelude::*;

mod build;
mod holds;

use build::{cap_centre_z_m, to_pose};

use crate::scene::{Button, Hold, SceneState, BUTTON_TRAVEL_M};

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

/// Pose of the centre of finger `side` (0 at +y, 1 at -y of the tool frame)
/// for an opening.
pub fn finger_pose(flange: &DMat4, g: &GripperDescription, opening_m: f64, side: usize) -> DMat4 {
    let sign = if side == 0 { 1.0 } else { -1.0 };
    let y = sign * (opening_m / 2.0 + g.finger_thickness_m / 2.0);
    let z = PALM_DEPTH_M + (g.finger_length_m - PALM_DEPTH_M) / 2.0;
    *flange * DMat4::from_translation(DVec3::new(0.0, y, z))
}

impl SimWorld {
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

    /// Whether a finger or the palm of gripper `arm` touches object
    /// `object` now: a contact the physics found at its last step. (A held
    /// object is carried, not in contact; false for an index out of range.)
    pub fn gripper_touches(&self, arm: usize, object: usize) -> bool {
        let (Some(bodies), Some(target)) = (self.arms.get(arm), self.objects.get(object)) else {
            return false;
        };
        std::iter::once(bodies.palm)
            .chain(bodies.fingers)
            .flat_map(|b| self.physics.bodies[b].colliders().to_vec())
            .any(|c| {
                self.physics.contact_pairs_with(c).any(|pair| {
                    let other = if pair.collider1 == c {
                        pair.collider2
                    } else {
                        pair.collider1
                    };
                    pair.has_any_active_contact()
                        && self.physics.colliders.get(other).and_then(|o| o.parent())
                            == Some(*target)
                })
            })
    }

    /// The joint vector that keeps the robot where it is, grippers as commanded.
    pub fn commanded_now(&self) -> Vec<f64> {
        self.state.commanded(&self.embodiment)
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
            // `frames` ends with the tip frame (it is never empty).
            let flange = frames.last().copied().unwrap_or_default();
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
