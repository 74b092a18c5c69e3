//! Furniture and containers: opening a drawer, door or lid by its handle,
//! putting an object in and taking it out.

use glam::{DMat4, DVec3};
use pa_core::kinematics::origin;

use super::builder::{idle_arms_to_ready, Builder, STRAIGHT_STEP_M};
use super::geometry::{holding_arm, single_hold};
use super::DemoError;
use crate::scene::{Hold, SceneState};
use crate::tasks::{body_centre_m, put_in};

/// Pulls the held handle of a drawer, door or lid along its joint to near
/// the open end of its range, lets go and backs off.
pub(super) fn open_joint(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let o = &scene.objects[index];
    let joint = o.joint.ok_or_else(|| DemoError::NoJoint {
        object: o.name.clone(),
    })?;
    let (arm, object_in_tcp) = single_hold(scene, index)
        .ok_or_else(|| DemoError::not_held(format!("{}'s handle", o.name)))?;
    let parent = scene.objects[joint.parent].pose();
    let grasped_in_self = object_in_tcp.inverse().transform_point3(DVec3::ZERO);
    let point_at = |c: f64| {
        parent.transform_point3(joint.child_in_parent(c).transform_point3(grasped_in_self))
    };
    let now = scene.joint_coordinate(index);
    let range = joint.limits[1] - joint.limits[0];
    // A good pull ends near the far end of the range; a poor one falls short.
    let goal = joint.limits[1] - range * (0.05 + b.normal(0.06 * b.noise.level).abs());
    let tcp = e.tcp(arm, &b.q);
    let offset = origin(&tcp) - point_at(now);
    let path_m = (point_at(goal) - point_at(now))
        .length()
        .max(range.abs() * 0.1);
    let n = ((path_m / STRAIGHT_STEP_M).ceil() as usize).clamp(2, 60);
    let poses: Vec<DMat4> = (1..=n)
        .map(|k| {
            let c = now + (goal - now) * k as f64 / n as f64;
            let mut t = tcp;
            t.w_axis = (point_at(c) + offset).extend(1.0);
            t
        })
        .collect();
    b.move_through(arm, &poses, 2.2)?;
    b.gripper(arm, false, 0.5);
    b.shift_tcp(arm, DVec3::new(-0.04, 0.0, 0.05), 0.7)?;
    Ok(())
}

/// Carries the held object above the container, lowers it in and lets go
/// (or, when it is already in, only opens the grippers and rises).
pub(super) fn put_into(
    b: &mut Builder<'_>,
    scene: &SceneState,
    container: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let c = &scene.objects[container];
    let interior = c.interior.ok_or_else(|| DemoError::NoInterior {
        object: c.name.clone(),
    })?;
    // The object carried: held by one gripper, not a handle of furniture.
    let carried = scene.holds.iter().find_map(|h| match h {
        Hold::Single { object, arm, .. } if !scene.on_furniture(*object) => Some((*object, *arm)),
        _ => None,
    });
    let Some((held, arm)) = carried else {
        // Already in, or nothing carried: let go of everything and rise.
        let holding = let_go(b, scene, None, 0.5);
        if holding.is_empty() {
            return Err(DemoError::NothingToPutIn {
                container: c.name.clone(),
            });
        }
        for a in holding {
            b.shift_tcp(a, DVec3::Z * 0.06, 0.6)?;
        }
        return Ok(());
    };
    let o = &scene.objects[held];
    idle_arms_to_ready(b, scene, arm);
    let pose = c.pose();
    let drop = pose.transform_point3(interior.drop_at_m);
    let rim = pose
        .transform_point3(interior.centre_m + DVec3::Z * interior.half_extents_m.z)
        .z;
    let tcp = e.tcp(arm, &b.q);
    // The tool point relative to the carried object's lowest point.
    let lowest = o.position_m - DVec3::Z * o.half_height_m();
    let from_lowest = origin(&tcp) - lowest;
    let travel = (rim + 0.03).max(lowest.z + 0.02);
    let miss = b.maybe_miss() * 0.4;
    let over = b.jitter_position(drop + miss);
    let at = |p: DVec3| {
        let mut t = tcp;
        t.w_axis = (p + from_lowest).extend(1.0);
        t
    };
    b.move_tcp(arm, at(DVec3::new(lowest.x, lowest.y, travel)), 0.8)?;
    b.move_tcp(arm, at(DVec3::new(over.x, over.y, travel)), 1.4)?;
    b.move_tcp(arm, at(DVec3::new(over.x, over.y, drop.z)), 1.0)?;
    b.gripper(arm, false, 0.5);
    b.move_tcp(arm, at(DVec3::new(over.x, over.y, travel + 0.03)), 0.8)?;
    // Whatever else is still held (a lid) is let go too.
    let_go(b, scene, Some(arm), 0.4);
    Ok(())
}

/// Opens every gripper that holds something in `scene`, but `except`'s,
/// over `duration_s` (nothing is added when none does); returns their arms.
pub(super) fn let_go(
    b: &mut Builder<'_>,
    scene: &SceneState,
    except: Option<usize>,
    duration_s: f64,
) -> Vec<usize> {
    let arms: Vec<usize> = (0..b.e.arms.len())
        .filter(|a| Some(*a) != except && scene.holds.iter().any(|h| h.involves(*a)))
        .collect();
    if !arms.is_empty() {
        for a in &arms {
            b.set_gripper(*a, false);
        }
        b.push_segment(duration_s);
    }
    arms
}

/// Draws the held object straight out of the container it is in, toward
/// the robot, until it is clear, sets it down and lets go.
pub(super) fn take_out(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let o = &scene.objects[index];
    let arm = holding_arm(scene, index).ok_or_else(|| DemoError::not_held(&o.name))?;
    let inside = scene
        .objects
        .iter()
        .find(|c| put_in(scene, &o.name, &c.name));
    if let Some((c, interior)) = inside.and_then(|c| Some((c, c.interior?))) {
        let pose = c.pose();
        let out = pose.transform_vector3(DVec3::NEG_X);
        let front = pose
            .transform_point3(interior.centre_m - DVec3::X * interior.half_extents_m.x)
            .dot(out);
        // Far enough that all of the object is past the opening.
        let centre = body_centre_m(o);
        let far_half = o
            .parts
            .iter()
            .map(|p| p.shape.half_extent_along(o.pose() * p.pose(), out))
            .fold(o.shape.half_extent_along(o.pose(), out), f64::max);
        let pull = front - centre.dot(out) + far_half + 0.02 + b.normal(0.01 * b.noise.level).abs();
        b.shift_tcp(arm, DVec3::Z * 0.015, 0.5)?;
        b.shift_tcp(arm, out * pull, 2.0)?;
        b.shift_tcp(arm, DVec3::Z * -0.01, 0.4)?;
    }
    b.gripper(arm, false, 0.5);
    b.shift_tcp(arm, DVec3::Z * 0.06, 0.6)?;
    Ok(())
}
