//! Using a held tool on the table: a brush that sweeps, a cloth that wipes.

use glam::{DMat4, DVec2, DVec3};
use pa_core::kinematics::origin;

use super::builder::Builder;
use super::geometry::{bar_half_length_m, holding_arm};
use super::DemoError;
use crate::ik::tcp_pointing_down;
use crate::scene::SceneState;
use crate::tasks::DIRT;

/// The held brush sweeps the dirt outside the dustpan into it.
pub(super) fn sweep(
    b: &mut Builder<'_>,
    scene: &SceneState,
    index: usize,
) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    let arm = holding_arm(scene, index).ok_or_else(|| DemoError::not_held(&obj.name))?;
    let zone = scene.zone.ok_or_else(|| DemoError::missing("dustpan"))?;
    let dirt: Vec<DVec2> = scene
        .objects
        .iter()
        .filter(|o| DIRT.contains(&o.name.as_str()) && !zone.contains(o.position_m))
        .map(|o| o.position_m.truncate())
        .collect();
    if dirt.is_empty() {
        return Err(DemoError::NothingLeft("dirt left outside the dustpan"));
    }
    let centroid = dirt.iter().copied().sum::<DVec2>() / dirt.len() as f64;
    let dir = (zone.centre_m - centroid).normalize_or(DVec2::X);
    let behind = dirt
        .iter()
        .map(|p| (*p - centroid).dot(dir))
        .fold(f64::INFINITY, f64::min);
    // Turn the tool about the vertical so the brush's long side faces
    // the sweep; the held brush keeps its offset from the tool point,
    // its underside sliding just above the table.
    let long_axis = bar_half_length_m(obj).map_or(DVec3::Y, |(_, axis)| axis);
    let across = dir.perp();
    let mut turn = across.y.atan2(across.x) - long_axis.y.atan2(long_axis.x);
    turn = (turn + std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI)
        - std::f64::consts::FRAC_PI_2;
    let spin = DMat4::from_rotation_z(turn);
    let tcp = e.tcp(arm, &b.q);
    let brush_from_tcp = spin.transform_vector3(obj.position_m - origin(&tcp));
    let mut turned = obj.clone();
    turned.rotation = glam::DQuat::from_rotation_z(turn) * obj.rotation;
    let brush_z = obj.half_height_m() + 0.003;
    let half_depth = turned
        .shape
        .half_extent_along(turned.pose(), dir.extend(0.0));
    let tool_at = |c: DVec2, lift: f64| {
        let mut t = spin * tcp;
        t.w_axis = (c.extend(brush_z + lift) - brush_from_tcp).extend(1.0);
        t
    };
    let miss = b.maybe_miss().truncate() * 0.5;
    let start = centroid + dir * (behind - half_depth - 0.02) + miss;
    let end = zone.centre_m + dir * (zone.half_extents_m.x * 0.3 - half_depth) + miss;
    let start = b.jitter_position(start.extend(0.0)).truncate();
    let end = b.jitter_position(end.extend(0.0)).truncate();
    b.move_tcp(arm, tool_at(start, 0.08), 1.3)?;
    b.move_tcp(arm, tool_at(start, 0.0), 0.8)?;
    b.move_tcp(arm, tool_at(end, 0.0), 1.8)?;
    b.move_tcp(arm, tool_at(end - dir * 0.02, 0.0), 0.4)?;
    b.move_tcp(arm, tool_at(end - dir * 0.02, 0.08), 0.7)?;
    Ok(())
}

/// The held cloth wipes the liquid left on the table in strokes.
pub(super) fn wipe(b: &mut Builder<'_>, scene: &SceneState, index: usize) -> Result<(), DemoError> {
    let e = b.e;
    let obj = &scene.objects[index];
    let arm = holding_arm(scene, index).ok_or_else(|| DemoError::not_held(&obj.name))?;
    let left = scene.stain.iter().filter(|c| !c.wiped);
    let (lo, hi) = left.fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), c| (lo.min(c.centre_m), hi.max(c.centre_m)),
    );
    if !lo.is_finite() {
        return Err(DemoError::NothingLeft("liquid left to wipe"));
    }
    // The tool point height that puts the held object's underside on
    // the table.
    let tcp = e.tcp(arm, &b.q);
    let below_tcp = origin(&tcp).z - obj.position_m.z;
    let press_z = 0.004 + obj.half_height_m() + below_tcp;
    let yaw = b.tcp_yaw(arm);
    let miss = b.maybe_miss() * 0.6;
    // Strokes across y, one per row of spots along x.
    let rows = (((hi.x - lo.x) / 0.03).ceil() as usize).max(1);
    let stroke = |b: &mut Builder<'_>, k: usize| -> Result<(), DemoError> {
        let x = lo.x + (hi.x - lo.x) * k as f64 / rows as f64;
        let (from, to) = if k.is_multiple_of(2) {
            (lo.y, hi.y)
        } else {
            (hi.y, lo.y)
        };
        let at = |y: f64| DVec3::new(x, y, press_z) + miss;
        if k == 0 {
            let start = b.jitter_position(at(from - 0.02) + DVec3::Z * 0.08);
            b.move_tcp(arm, tcp_pointing_down(start, yaw), 1.3)?;
            b.move_tcp(arm, tcp_pointing_down(at(from - 0.02), yaw), 0.8)?;
        } else {
            b.move_tcp(arm, tcp_pointing_down(at(from), yaw), 0.4)?;
        }
        b.move_tcp(arm, tcp_pointing_down(at(to + 0.02), yaw), 0.9)?;
        Ok(())
    };
    for k in 0..=rows {
        stroke(b, k)?;
    }
    let up = origin(&e.tcp(arm, &b.q)) + DVec3::Z * 0.08;
    b.move_tcp(arm, tcp_pointing_down(up, yaw), 0.7)?;
    Ok(())
}
