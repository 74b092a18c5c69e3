//! Predicates on the simulator's scene the goals and plans are made of:
//! heights, zones, containers, holds, angles.

use std::f64::consts::PI;

use super::*;

/// How far the lowest point of the object called `name` is above the table, metres.
pub fn clearance_m(scene: &SceneState, name: &str) -> f64 {
    scene
        .object(name)
        .map_or(0.0, |o| o.position_m.z - o.half_height_m())
}

/// Whether the object called `name` rests inside the target zone.
pub fn in_zone(scene: &SceneState, name: &str) -> bool {
    in_zone_of(scene, name, scene.zone)
}

/// Whether the object called `name` rests inside `zone`.
pub fn in_zone_of(scene: &SceneState, name: &str, zone: Option<crate::scene::TargetZone>) -> bool {
    match (scene.object(name), zone) {
        (Some(o), Some(z)) => {
            z.contains(o.position_m) && o.position_m.z < 2.0 * o.shape.resting_half_height_m()
        }
        _ => false,
    }
}

/// The middle of an object's body, its shape and parts weighted by volume,
/// metres (a tray's plate, not the post it is held by).
pub fn body_centre_m(o: &SceneObject) -> glam::DVec3 {
    let pose = o.pose();
    let (sum, volume) = o.parts.iter().fold(
        (o.position_m * o.shape.volume_m3(), o.shape.volume_m3()),
        |(sum, volume), p| {
            let v = p.shape.volume_m3();
            (sum + pose.transform_point3(p.offset_m) * v, volume + v)
        },
    );
    sum / volume.max(1e-12)
}

/// Whether the middle of the object called `name` lies inside `container`.
pub fn put_in(scene: &SceneState, name: &str, container: &str) -> bool {
    scene
        .object(name)
        .is_some_and(|o| scene.inside(container, body_centre_m(o)))
}

/// How far apart the objects called `a` and `b` are across the table, metres.
pub fn distance_xy_m(scene: &SceneState, a: &str, b: &str) -> Option<f64> {
    let (a, b) = (scene.object(a)?, scene.object(b)?);
    Some((a.position_m.truncate() - b.position_m.truncate()).length())
}

/// Fraction of the spilled liquid's spots wiped (1 when there is none).
pub fn wiped_fraction(scene: &SceneState) -> f64 {
    if scene.stain.is_empty() {
        return 1.0;
    }
    scene.stain.iter().filter(|c| c.wiped).count() as f64 / scene.stain.len() as f64
}

/// Whether the object called `name` is pressed between both grippers.
pub fn held_by_both(scene: &SceneState, name: &str) -> bool {
    scene.object_index(name).is_some_and(|i| {
        scene
            .holds
            .iter()
            .any(|h| matches!(h, Hold::Both { object, .. } if *object == i))
    })
}

/// Whether the object called `name` is held by the right gripper (the
/// second arm) and by nothing else.
pub fn held_by_right_alone(scene: &SceneState, name: &str) -> bool {
    scene.object_index(name).is_some_and(|i| {
        let holds: Vec<&Hold> = scene.holds.iter().filter(|h| h.object() == i).collect();
        matches!(holds[..], [Hold::Single { arm: 1, .. }])
    })
}

/// Whether `rider` lies above `base`'s footprint (it is still on it).
pub(crate) fn rides_on(scene: &SceneState, rider: &str, base: &str) -> bool {
    match (scene.object(rider), scene.object(base)) {
        (Some(r), Some(b)) => {
            let local = b.pose().inverse().transform_point3(r.position_m);
            let h = b.shape.half_width_y_m().max(0.05);
            local.z > 0.0 && local.x.abs() < h && local.y.abs() < h
        }
        _ => false,
    }
}

/// The yaw among `yaw + k * pi/2` closest to `reference`, radians.
pub fn nearest_quarter_turn(yaw: f64, reference: f64) -> f64 {
    nearest_turn(yaw, reference, PI / 2.0)
}

/// The yaw among `yaw + k * pi` closest to `reference` (a parallel gripper
/// is the same turned half a turn), radians.
pub fn nearest_half_turn(yaw: f64, reference: f64) -> f64 {
    nearest_turn(yaw, reference, PI)
}

fn nearest_turn(yaw: f64, reference: f64, turn: f64) -> f64 {
    yaw + ((reference - yaw) / turn).round() * turn
}
