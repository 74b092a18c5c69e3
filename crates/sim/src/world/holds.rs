//! Grasping and holding: fingers closing on what is between them, held
//! objects and handles following the tool, slips, releases and wiping.

use glam::{DMat4, DVec3, Vec3};
use pa_core::kinematics::origin;
use rapier3d::prelude::*;

use crate::scene::{Hold, STAIN_CELL_M};

use super::{SimWorld, MAX_HANDLE_MISS_M, MIN_PAD_OVERLAP_M, PALM_DEPTH_M, STEP_S};

impl SimWorld {
    pub(super) fn update_grippers(&mut self) -> Vec<String> {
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

    pub(super) fn update_holds(&mut self) -> Vec<String> {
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
    pub(super) fn wipe(&mut self) {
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
    pub(super) fn driven_pose(
        &self,
        object: usize,
        tcp: &DMat4,
        object_in_tcp: &DMat4,
    ) -> (DMat4, f64) {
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

    pub(super) fn pose_of(&self, object: usize) -> DMat4 {
        let body = &self.physics.bodies[self.objects[object]];
        DMat4::from_rotation_translation(body.rotation().as_dquat(), body.translation().as_dvec3())
    }
}
