//! Where and how a gripper takes an object: the arm on its side, the grasp
//! point, yaw and height, and who holds what.

use glam::{DMat4, DVec3};
use pa_core::embodiment::GripperDescription;
use pa_core::kinematics::origin;
use pa_core::Embodiment;

use crate::scene::{Hold, SceneObject, SceneState, Shape, TABLE_TOLERANCE_M};
use crate::tasks::{nearest_half_turn, nearest_quarter_turn};
use crate::world::MIN_PAD_OVERLAP_M;

/// Where the first joint of `arm` (its shoulder) is with the robot at its
/// ready pose, metres: the side an arm works on (a humanoid's arms share
/// one base link).
pub(super) fn shoulder_m(e: &Embodiment, arm: usize) -> DVec3 {
    origin(&e.arm_frames(arm, &e.ready_joints())[1])
}

/// The arm that should handle an object at lateral position `y_m`: the one
/// whose shoulder is on the same side.
pub fn arm_for(e: &Embodiment, y_m: f64) -> usize {
    (0..e.arms.len())
        .min_by(|a, b| {
            let da = (shoulder_m(e, *a).y - y_m).abs();
            let db = (shoulder_m(e, *b).y - y_m).abs();
            da.total_cmp(&db)
        })
        .unwrap_or(0)
}

/// The arm that holds the object with index `object` alone, if one does.
pub(super) fn holding_arm(scene: &SceneState, object: usize) -> Option<usize> {
    single_hold(scene, object).map(|(arm, _)| arm)
}

/// The arm that holds `object` alone, and the object's pose in its tool frame.
pub(super) fn single_hold(scene: &SceneState, object: usize) -> Option<(usize, DMat4)> {
    scene.holds.iter().find_map(|h| match h {
        Hold::Single {
            object: o,
            arm,
            object_in_tcp,
        } if *o == object => Some((*arm, *object_in_tcp)),
        _ => None,
    })
}

/// Whether a cuboid is a bar: much longer than wide, held by one end.
pub(super) fn bar_half_length_m(o: &SceneObject) -> Option<(f64, DVec3)> {
    match o.shape {
        Shape::Cuboid { half_extents_m: h } if h[0].max(h[1]) > 2.5 * h[0].min(h[1]) => {
            let axis = if h[0] > h[1] { DVec3::X } else { DVec3::Y };
            Some((h[0].max(h[1]), o.rotation * axis))
        }
        _ => None,
    }
}

/// Where (x, y) one gripper closes on `o`: its centre, or for a bar the end
/// nearer the arm's base at `base_m`.
pub(super) fn grasp_point(o: &SceneObject, base_m: DVec3) -> DVec3 {
    match bar_half_length_m(o) {
        Some((half, axis)) => {
            let toward = if (base_m - o.position_m).dot(axis) > 0.0 {
                axis
            } else {
                -axis
            };
            o.position_m + toward * (half - 0.025)
        }
        None => o.position_m,
    }
}

/// The yaw of the finger travel that closes on `o`: across a box's short
/// side (either way round for a square one), as near `reference` as that
/// allows; `reference` itself for round objects.
pub(super) fn grasp_yaw(o: &SceneObject, reference: f64) -> f64 {
    match o.shape {
        Shape::Cuboid { half_extents_m: h } => {
            let (_, _, object_yaw) = o.rotation.to_euler(glam::EulerRot::XYZ);
            if (h[0] - h[1]).abs() < 1e-6 {
                nearest_quarter_turn(object_yaw, reference)
            } else {
                let across = if h[0] < h[1] {
                    object_yaw
                } else {
                    object_yaw + std::f64::consts::FRAC_PI_2
                };
                let half_turn = std::f64::consts::PI;
                across + ((reference - across) / half_turn).round() * half_turn
            }
        }
        Shape::Cylinder { .. } => {
            // Lying down, it is taken across its axis.
            let axis = o.rotation * DVec3::Z;
            if axis.z.abs() < 0.7 {
                nearest_half_turn(
                    axis.y.atan2(axis.x) + std::f64::consts::FRAC_PI_2,
                    reference,
                )
            } else {
                reference
            }
        }
        Shape::Ball { .. } => reference,
    }
}

/// Height of the tool point when gripper `g` grasps `o`: the object's
/// centre, or just below its top for a tall object (the palm stays clear),
/// never so low that the fingertips (`finger_length_m - tcp_offset_m` past
/// the tool point) come near the table: they stay as far above it as the
/// verifier lets them go into it ([`TABLE_TOLERANCE_M`]) where the pads
/// still overlap the object by [`MIN_PAD_OVERLAP_M`] and 5 mm more, and at
/// least 5 mm above it, metres.
///
/// The imagined grasp is read back with the adapter's error: with the
/// fingertips of a cube grasp imagined 5 mm over the table, a 2,000-sample
/// adapter read them back 1.5 to 2.7 cm lower, and the verifier refused 3
/// of seeds 1-10 in 8 to 10 of their 10 attempts. 1 cm higher they are
/// refused rarely; 1.5 cm higher the G1 (whose adapter reads them higher)
/// closed above the cube more often.
pub(super) fn grasp_height_m(o: &SceneObject, g: &GripperDescription) -> f64 {
    let top = o.position_m.z + o.half_height_m();
    // At least 5 mm, for the shipped grippers' fingertips 2 cm past the
    // tool point; a thin object (a tissue) is pinched with the fingertips
    // at the table. (Kept to the bit: the tissue's fold is chaotic.)
    let lowest = 0.025_f64.min(top + 0.018);
    // Up to the clearance where the pads still hold the object.
    let tip = g.finger_length_m - g.tcp_offset_m;
    let clear = tip + (top - MIN_PAD_OVERLAP_M - 0.005).min(TABLE_TOLERANCE_M);
    o.position_m.z.max(top - 0.02).max(lowest).max(clear)
}
