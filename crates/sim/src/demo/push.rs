//! Pushing an object into a zone with closed grippers.

use glam::{DMat4, DVec3};

use super::builder::Builder;
use super::geometry::{arm_for, shoulder_m};
use super::DemoError;
use crate::ik::tcp_pointing_down;
use crate::scene::SceneState;
use crate::tasks::nearest_quarter_turn;

/// One closed gripper pushes the object into the target zone.
pub(super) fn push_to_zone(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    let zone = scene
        .zone
        .ok_or_else(|| DemoError::missing("target zone"))?;
    let arm = arm_for(e, obj.position_m.y);
    let c = obj.position_m;
    let goal = zone.centre_m.extend(c.z);
    let dir = (goal - c).normalize_or(DVec3::X);
    // Finger travel along the push: the closed fingers meet the object
    // with the full width of their pads.
    let yaw = nearest_quarter_turn(dir.y.atan2(dir.x), b.tcp_yaw(arm));
    let behind = obj.shape.half_extent_along(obj.pose(), dir) + 0.035;
    let miss = b.maybe_miss() * 0.6;
    let start = b.jitter_position(c - dir * behind + miss);
    let end = b.jitter_position(goal - dir * (behind - 0.01) + miss);
    if !scene.gripper_closed[arm] {
        b.gripper(arm, true, 0.5);
    }
    push_along(b, &[(arm, start, end)], dir, yaw)?;
    Ok(())
}

/// Both closed grippers push the object into the target zone side by side.
pub(super) fn push_both_to_zone(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    let zone = scene
        .zone
        .ok_or_else(|| DemoError::missing("target zone"))?;
    let c = obj.position_m;
    let goal = zone.centre_m.extend(c.z);
    let dir = (goal - c).normalize_or(DVec3::X);
    let across = DVec3::Z.cross(dir);
    let behind = obj.shape.half_extent_along(obj.pose(), dir) + 0.035;
    let miss = b.maybe_miss() * 0.6;
    let spread = 0.6 * obj.shape.half_width_y_m();
    let paths: Vec<(usize, DVec3, DVec3)> = (0..2)
        .map(|arm| {
            let s = if shoulder_m(e, arm).y > c.y {
                1.0
            } else {
                -1.0
            };
            let side = across * s * spread;
            let start = b.jitter_position(c - dir * behind + side + miss);
            let end = b.jitter_position(goal - dir * (behind - 0.01) + side + miss);
            (arm, start, end)
        })
        .collect();
    let yaw = nearest_quarter_turn(dir.y.atan2(dir.x), b.tcp_yaw(0));
    b.close_both(0.5);
    push_along(b, &paths, dir, yaw)?;
    Ok(())
}

/// Lowers each arm's closed gripper behind the object, pushes it from
/// `start` to `end` along `dir`, backs off and rises: all arms together.
fn push_along(
    b: &mut Builder<'_>,
    paths: &[(usize, DVec3, DVec3)],
    dir: DVec3,
    yaw: f64,
) -> Result<(), DemoError> {
    let tcp_height = 0.03;
    let at = |p: DVec3, z: f64| tcp_pointing_down(DVec3::new(p.x, p.y, z), yaw);
    let poses = |f: &dyn Fn(DVec3, DVec3) -> DMat4| -> Vec<(usize, DMat4)> {
        paths.iter().map(|(a, s, e)| (*a, f(*s, *e))).collect()
    };
    b.move_straight(&poses(&|s, _| at(s, tcp_height + 0.10)), 1.3)?;
    b.move_straight(&poses(&|s, _| at(s, tcp_height)), 0.8)?;
    b.move_straight(&poses(&|_, e| at(e, tcp_height)), 1.6)?;
    // Back off before rising, so the fingers do not drag the object up.
    b.move_straight(&poses(&|_, e| at(e - dir * 0.025, tcp_height)), 0.4)?;
    b.move_straight(&poses(&|_, e| at(e - dir * 0.025, tcp_height + 0.10)), 0.7)?;
    Ok(())
}
