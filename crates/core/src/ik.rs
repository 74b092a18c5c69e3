//! Inverse kinematics: damped least squares on the tool centre point pose,
//! for the simulator's scripted demonstrations and for sampling poses over
//! the table when collecting adapter data.

use crate::Embodiment;
use glam::{DMat3, DMat4, DVec3};
use nalgebra::{DMatrix, DVector, Vector6};

/// Largest position error accepted as a solution, metres.
pub const POSITION_TOLERANCE_M: f64 = 1e-3;
/// Largest orientation error accepted as a solution, radians.
pub const ORIENTATION_TOLERANCE_RAD: f64 = 1e-2;

fn rotation_error(target: DMat3, current: DMat3) -> DVec3 {
    let r = target * current.transpose();
    let (axis, angle) = glam::DQuat::from_mat3(&r).to_axis_angle();
    axis * angle
}

fn pose_error(target: &DMat4, current: &DMat4) -> Vector6<f64> {
    let dp = target.w_axis.truncate() - current.w_axis.truncate();
    let dr = rotation_error(DMat3::from_mat4(*target), DMat3::from_mat4(*current));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Arm joints that put the tool centre point of `arm` at `target` (world frame),
/// starting from the full joint vector `seed` (a torso stays where the seed
/// has it). Returns the arm's joints, or
/// `None` when no solution within limits was found.
pub fn solve_tcp(e: &Embodiment, arm: usize, target: &DMat4, seed: &[f64]) -> Option<Vec<f64>> {
    let offset = e.arm_offset(arm);
    let dof = e.arms[arm].joint_names.len();
    let limits = &e.arms[arm].limits;
    let mut q = seed.to_vec();
    let damping = 0.02;
    for _ in 0..300 {
        let current = e.tcp(arm, &q);
        let err = pose_error(target, &current);
        if err.fixed_rows::<3>(0).norm() < POSITION_TOLERANCE_M
            && err.fixed_rows::<3>(3).norm() < ORIENTATION_TOLERANCE_RAD
        {
            return Some(q[offset..offset + dof].to_vec());
        }
        let mut jac = DMatrix::<f64>::zeros(6, dof);
        let h = 1e-6;
        for j in 0..dof {
            let mut qh = q.clone();
            qh[offset + j] += h;
            let col = pose_error(&e.tcp(arm, &qh), &current) / h;
            jac.set_column(j, &col);
        }
        let jt = jac.transpose();
        let lhs = &jac * &jt + DMatrix::<f64>::identity(6, 6) * (damping * damping);
        let err = DVector::from_column_slice(err.as_slice());
        let step = &jt * lhs.lu().solve(&err)?;
        let norm = step.norm();
        let scale = if norm > 0.3 { 0.3 / norm } else { 1.0 };
        for j in 0..dof {
            let v = q[offset + j] + step[j] * scale;
            q[offset + j] = v.clamp(limits[j].lower, limits[j].upper);
        }
    }
    None
}

/// Restarts the demonstrations and the oracle's reach check allow.
pub const IK_RESTARTS: usize = 6;

/// Restarts [`solve_with_restarts`] tries after the seed, each from the
/// seed moved by up to this much per joint, radians.
const RESTART_SPREAD_RAD: f64 = 0.6;

/// Like [`solve_tcp`], and when the seed leads nowhere (damped least squares
/// stalls at a joint limit or a singularity), tries again from `restarts`
/// seeds spread around it, the same ones every time.
pub fn solve_with_restarts(
    e: &Embodiment,
    arm: usize,
    target: &DMat4,
    seed: &[f64],
    restarts: usize,
) -> Option<Vec<f64>> {
    solve_tcp(e, arm, target, seed).or_else(|| {
        let offset = e.arm_offset(arm);
        let limits = &e.arms[arm].limits;
        (1..=restarts).find_map(|r| {
            let mut q = seed.to_vec();
            for (j, l) in limits.iter().enumerate() {
                // A fixed low-discrepancy pattern in [-1, 1) per restart and joint.
                let u = ((r * 7 + j * 13) as f64 * 0.618_033_988_75).fract() * 2.0 - 1.0;
                q[offset + j] = (q[offset + j] + u * RESTART_SPREAD_RAD).clamp(l.lower, l.upper);
            }
            solve_tcp(e, arm, target, &q)
        })
    })
}

/// A tool pose pointing straight down at `position`, with the fingers closing
/// along the horizontal direction at `yaw_rad` from the world x axis.
pub fn tcp_pointing_down(position: DVec3, yaw_rad: f64) -> DMat4 {
    tcp_pointing(
        position,
        DVec3::NEG_Z,
        DVec3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0),
    )
}

/// A tool pose at `position` approaching along `approach` with the fingers
/// travelling along `finger_travel` (made perpendicular to the approach).
pub fn tcp_pointing(position: DVec3, approach: DVec3, finger_travel: DVec3) -> DMat4 {
    let z = approach.normalize();
    let y = (finger_travel - z * finger_travel.dot(z)).normalize();
    let x = y.cross(z);
    DMat4::from_cols(
        x.extend(0.0),
        y.extend(0.0),
        z.extend(0.0),
        position.extend(1.0),
    )
}
