//! Both arms at once on what is not one object: a rope's two ends, a
//! tissue's two corners, two buttons.

use glam::{DMat4, DVec2, DVec3};
use pa_core::kinematics::origin;

use super::builder::Builder;
use super::geometry::{holding_arm, shoulder_m};
use super::DemoError;
use crate::ik::tcp_pointing_down;
use crate::scene::{Button, SceneState, BUTTON_TRAVEL_M};
use crate::tasks::linked;

/// The arm that holds the object called `name` alone, and the object's
/// position minus the tool point's.
pub(super) fn end_held(
    b: &Builder<'_>,
    scene: &SceneState,
    name: &str,
) -> Result<(usize, DVec3), DemoError> {
    let index = scene
        .object_index(name)
        .ok_or_else(|| DemoError::missing(name))?;
    let arm = holding_arm(scene, index).ok_or_else(|| DemoError::not_held(name))?;
    Ok((
        arm,
        scene.objects[index].position_m - origin(&b.e.tcp(arm, &b.q)),
    ))
}

/// Moves two held objects together: each from where it is, raised by
/// `lift_m`, over to its goal and down onto it, then lets both go and
/// rises.
pub(super) fn carry_pair(
    b: &mut Builder<'_>,
    scene: &SceneState,
    goals: [(&str, DVec3); 2],
    lift_m: f64,
    duration_s: f64,
) -> Result<(), DemoError> {
    let e = b.e;
    let held = [
        end_held(b, scene, goals[0].0)?,
        end_held(b, scene, goals[1].0)?,
    ];
    if held[0].0 == held[1].0 {
        return Err(DemoError::OneGripperHoldsBoth);
    }
    // The tools keep their orientations; only their points move.
    let tcps = [e.tcp(0, &b.q), e.tcp(1, &b.q)];
    let mut targets = [DVec3::ZERO; 2];
    for (k, (arm, object_from_tcp)) in held.iter().enumerate() {
        let goal = b.jitter_position(goals[k].1);
        targets[*arm] = goal - *object_from_tcp;
    }
    let pose = |tcps: &[DMat4; 2], arm: usize, p: DVec3| {
        let mut t = tcps[arm];
        t.w_axis = p.extend(1.0);
        t
    };
    let up = [0, 1].map(|a| pose(&tcps, a, origin(&tcps[a]) + DVec3::Z * lift_m));
    b.move_both(up, 0.7)?;
    let over = [0, 1].map(|a| pose(&tcps, a, targets[a] + DVec3::Z * lift_m));
    b.move_both(over, duration_s)?;
    let down = [0, 1].map(|a| pose(&tcps, a, targets[a]));
    b.move_both(down, 0.7)?;
    b.set_gripper(0, false);
    b.set_gripper(1, false);
    b.push_segment(0.5);
    let rise = [0, 1].map(|a| pose(&tcps, a, targets[a] + DVec3::Z * 0.06));
    b.move_both(rise, 0.6)?;
    Ok(())
}

/// Pulls the held rope ends into their zones, the rope drawn nearly taut.
pub(super) fn straighten_rope(b: &mut Builder<'_>, scene: &SceneState) -> Result<(), DemoError> {
    let (head_zone, tail_zone) = scene
        .zone
        .zip(scene.second_zone)
        .ok_or_else(|| DemoError::missing("zones for the rope's ends"))?;
    let (h, t) = (head_zone.centre_m, tail_zone.centre_m);
    let dir = (h - t).normalize_or(DVec2::Y);
    // Ends no further apart than the rope lies when drawn straight.
    let slack =
        ((h - t).length() - linked::ROPE_PULLED_FRACTION * linked::ROPE_SPAN_M).max(0.0) / 2.0;
    let z = |name: &str| scene.object(name).map_or(0.015, |o| o.half_height_m()) + 0.004;
    let head = (h - dir * slack).extend(z(linked::ROPE_HEAD));
    let tail = (t + dir * slack).extend(z(linked::ROPE_TAIL));
    carry_pair(
        b,
        scene,
        [(linked::ROPE_HEAD, head), (linked::ROPE_TAIL, tail)],
        0.06,
        2.4,
    )
}

/// Lays the held near corners of the tissue onto its far corners.
pub(super) fn fold_tissue(b: &mut Builder<'_>, scene: &SceneState) -> Result<(), DemoError> {
    let far = |name: &str| {
        scene
            .object(name)
            .map(|o| o.position_m.truncate())
            .ok_or_else(|| DemoError::missing(name))
    };
    let (left, right) = (
        far(linked::TISSUE_FAR_LEFT)?,
        far(linked::TISSUE_FAR_RIGHT)?,
    );
    // Just short of the far corners, the fold laid a few millimetres above.
    let toward_robot = DVec2::new(-0.006, 0.0);
    carry_pair(
        b,
        scene,
        [
            (linked::TISSUE_LEFT, (left + toward_robot).extend(0.008)),
            (linked::TISSUE_RIGHT, (right + toward_robot).extend(0.008)),
        ],
        0.09,
        1.8,
    )
}

/// Both closed grippers press one target button each (the one on the
/// arm's side), together, and rise again.
pub(super) fn press_buttons(b: &mut Builder<'_>, scene: &SceneState) -> Result<(), DemoError> {
    let e = b.e;
    let mut targets: Vec<&Button> = scene.buttons.iter().filter(|t| t.target).collect();
    if targets.len() != 2 || e.arms.len() != 2 {
        return Err(DemoError::NotTwoButtons);
    }
    // The button further toward an arm's side goes to that arm.
    targets.sort_by(|p, q| q.centre_m.y.total_cmp(&p.centre_m.y));
    let left_first = shoulder_m(e, 0).y > shoulder_m(e, 1).y;
    if !left_first {
        targets.reverse();
    }
    // Fingertips a few millimetres into the cap's travel.
    let tip_below_tcp = e.arms[0].gripper.finger_length_m - e.arms[0].gripper.tcp_offset_m;
    let press_z = Button::rest_top_m() - 0.6 * BUTTON_TRAVEL_M + tip_below_tcp;
    let yaws = [b.tcp_yaw(0), b.tcp_yaw(1)];
    let mut at = [DVec3::ZERO; 2];
    for (arm, t) in targets.iter().enumerate() {
        let miss = b.maybe_miss() * 0.6;
        at[arm] = b.jitter_position(t.centre_m.extend(press_z) + miss);
    }
    let pose = |arm: usize, lift: f64| tcp_pointing_down(at[arm] + DVec3::Z * lift, yaws[arm]);
    b.close_both(0.5);
    b.move_both([pose(0, 0.10), pose(1, 0.10)], 1.4)?;
    b.move_both([pose(0, 0.0), pose(1, 0.0)], 0.9)?;
    b.push_segment(0.4);
    b.move_both([pose(0, 0.10), pose(1, 0.10)], 0.8)?;
    Ok(())
}
