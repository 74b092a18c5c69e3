//! Taking and raising objects with one gripper or both, and handing one over.

use glam::DVec3;
use pa_core::kinematics::origin;

use super::builder::{idle_arms_to_ready, Builder};
use super::geometry::{arm_for, grasp_height_m, grasp_point, grasp_yaw, holding_arm, shoulder_m};
use super::DemoError;
use crate::ik::tcp_pointing_down;
use crate::scene::{Hold, SceneObject, SceneState, Shape};
use crate::tasks::{clearance_m, nearest_half_turn, BOTH_LIFT_M, SINGLE_LIFT_M};

/// One gripper closes on the object from above, the other arms out of the way.
pub(super) fn grasp(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    let arm = arm_for(e, obj.position_m.y);
    let yaw = grasp_yaw(obj, b.tcp_yaw(arm));
    let miss = b.maybe_miss();
    let p = grasp_point(obj, shoulder_m(e, arm));
    let at =
        b.jitter_position(DVec3::new(p.x, p.y, grasp_height_m(obj, &e.arms[arm].gripper)) + miss);
    if scene.gripper_closed[arm] {
        b.gripper(arm, false, 0.5);
    }
    idle_arms_to_ready(b, scene, arm);
    // From above; less far above a high handle, near the arm's reach.
    let approach = if at.z > 0.15 { 0.07 } else { 0.12 };
    b.move_tcp(arm, tcp_pointing_down(at + DVec3::Z * approach, yaw), 1.4)?;
    b.move_tcp(arm, tcp_pointing_down(at, yaw), 1.0)?;
    b.gripper(arm, true, 0.6);
    Ok(())
}

/// The gripper holding the object raises it, drawn back over the workspace.
pub(super) fn lift(b: &mut Builder<'_>, scene: &SceneState, index: usize) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    let arm = holding_arm(scene, index).unwrap_or_else(|| arm_for(e, obj.position_m.y));
    let mut up = e.tcp(arm, &b.q);
    let p = origin(&up);
    let clearance = clearance_m(scene, &obj.name);
    let rise = (SINGLE_LIFT_M + 0.07 - clearance).max(0.0);
    let goal = DVec3::new(p.x.clamp(0.25, 0.38), p.y, p.z + rise);
    up.w_axis = b.jitter_position(goal).extend(1.0);
    b.move_tcp(arm, up, 1.2)?;
    b.push_segment(0.3);
    Ok(())
}

/// Both closed grippers press the object from the robot's left and right.
pub(super) fn grasp_both(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    let c = obj.position_m;
    // Closed fingers press the object from the robot's left and right.
    let contact = obj.shape.half_width_y_m() + e.arms[0].gripper.finger_width_m / 2.0 + 0.004;
    let height = match obj.shape {
        Shape::Ball { .. } => c.z,
        Shape::Cuboid { .. } | Shape::Cylinder { .. } => c.z.max(0.03),
    };
    let miss = b.maybe_miss();
    let centre = b.jitter_position(DVec3::new(c.x, c.y, height) + miss * 0.7);
    // Fingers travelling along x (either way round: the nearer to
    // each arm's present yaw, which matters for a wrist with little range).
    let yaws = [0, 1].map(|arm| nearest_half_turn(0.0, b.tcp_yaw(arm)));
    let side = |s: f64, extra: f64, lift: f64| {
        let p = centre + DVec3::new(0.0, s * (contact + extra), lift);
        tcp_pointing_down(p, yaws[if s > 0.0 { 0 } else { 1 }])
    };
    b.close_both(0.5);
    b.move_both([side(1.0, 0.06, 0.10), side(-1.0, 0.06, 0.10)], 1.4)?;
    b.move_both([side(1.0, 0.06, 0.0), side(-1.0, 0.06, 0.0)], 0.9)?;
    b.move_both([side(1.0, 0.0, 0.0), side(-1.0, 0.0, 0.0)], 0.9)?;
    b.push_segment(0.3);
    Ok(())
}

/// Both grippers raise what they press between them together.
pub(super) fn lift_both(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    // Raise the grippers' midpoint, drawing it back over the middle
    // of the workspace, and keep each gripper's offset from it.
    let mut targets = [e.tcp(0, &b.q), e.tcp(1, &b.q)];
    let mid = (origin(&targets[0]) + origin(&targets[1])) / 2.0;
    let clearance = clearance_m(scene, &obj.name);
    let rise = (BOTH_LIFT_M + 0.06 - clearance).max(0.0);
    let goal = DVec3::new(mid.x.clamp(0.28, 0.36), mid.y, mid.z + rise);
    let shift = b.jitter_position(goal) - mid;
    for t in &mut targets {
        t.w_axis += shift.extend(0.0);
    }
    b.move_both(targets, 1.5)?;
    b.push_segment(0.3);
    Ok(())
}

/// The left gripper hands the bar to the right, which takes its other end.
pub(super) fn hand_over(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    // The left arm gives, the right takes: each holds one end of the bar.
    let (giver, taker) = (0, 1);
    if holding_arm(scene, index) == Some(taker) && scene.held_by_arms(index) == 1 {
        // The right gripper picked it up itself: only raising is left.
        let mut up = e.tcp(taker, &b.q);
        up.w_axis = b.jitter_position(origin(&up) + DVec3::Z * 0.12).extend(1.0);
        b.move_tcp(taker, up, 1.0)?;
        b.push_segment(0.3);
        return Ok(());
    }
    let object_in_tcp = scene
        .holds
        .iter()
        .find_map(|h| match h {
            Hold::Single {
                object,
                arm,
                object_in_tcp,
            } if *object == index && *arm == giver => Some(*object_in_tcp),
            _ => None,
        })
        .ok_or_else(|| DemoError::NotHeldBy {
            arm: e.arms[giver].name.clone(),
            object: obj.name.clone(),
        })?;
    // The giver brings the object's centre to the middle, raised.
    let mut giver_tcp = e.tcp(giver, &b.q);
    let meet = b.jitter_position(DVec3::new(0.32, 0.0, 0.16));
    let centre_from_tcp = giver_tcp.transform_vector3(object_in_tcp.w_axis.truncate());
    giver_tcp.w_axis = (meet - centre_from_tcp).extend(1.0);
    b.move_tcp(giver, giver_tcp, 1.4)?;
    // The taker closes on the other end from above.
    let object_at = e.tcp(giver, &b.q) * object_in_tcp;
    let handed = SceneObject {
        position_m: origin(&object_at),
        rotation: glam::DQuat::from_mat4(&object_at),
        ..obj.clone()
    };
    let yaw = grasp_yaw(&handed, b.tcp_yaw(taker));
    let miss = b.maybe_miss() * 0.5;
    let end = grasp_point(&handed, shoulder_m(e, taker));
    let take = b.jitter_position(
        DVec3::new(
            end.x,
            end.y,
            grasp_height_m(&handed, &e.arms[taker].gripper),
        ) + miss,
    );
    if scene.gripper_closed[taker] {
        b.gripper(taker, false, 0.4);
    }
    b.move_tcp(taker, tcp_pointing_down(take + DVec3::Z * 0.10, yaw), 1.4)?;
    b.move_tcp(taker, tcp_pointing_down(take, yaw), 0.9)?;
    b.gripper(taker, true, 0.6);
    // The giver lets go and moves up, out of the way.
    b.gripper(giver, false, 0.5);
    let mut up = e.tcp(giver, &b.q);
    up.w_axis += DVec3::new(0.0, 0.04, 0.08).extend(0.0);
    b.move_tcp(giver, up, 0.8)?;
    b.push_segment(0.3);
    Ok(())
}
