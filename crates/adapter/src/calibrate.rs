//! Camera calibration from the robot itself: the keypoints detected in
//! frames taken at known joint positions fix where the camera is. Its pose
//! (relative to its mount) is the one that minimises the reprojection error
//! of the keypoints' forward kinematics, found by Levenberg-Marquardt from
//! the embodiment file's pose (a PnP over every pose at once; intrinsics as
//! the file gives them). A second pass drops detections far off the first
//! fit (a marker mistaken for another).

use std::path::Path;

use glam::{DMat4, DQuat, DVec3};
use pa_core::Embodiment;
use serde::Serialize;

use crate::collect::{load_frame, read_csv};
use crate::detector::KeypointDetector;
use crate::AdapterError;

/// What one calibration pose gave: the joints it stood at and the
/// keypoints found in its frame.
#[derive(Clone, Debug)]
pub struct CalibrationPose {
    /// Measured joint positions (radians; gripper openings in metres).
    pub joints: Vec<f64>,
    /// Detected keypoints, pixels.
    pub detected: Vec<Option<[f64; 2]>>,
}

/// The fitted camera and how well it explains the detections.
#[derive(Clone, Debug, Serialize)]
pub struct CameraFit {
    /// The camera's pose relative to its mount (the world for a fixed one).
    pub mount_from_camera: DMat4,
    /// Reprojection error over all kept detections, pixels (RMS).
    pub rms_px: f64,
    /// The same with the file's camera, before fitting.
    pub initial_rms_px: f64,
    /// RMS reprojection error per pose, pixels (NaN for a pose without
    /// kept detections).
    pub per_pose_rms_px: Vec<f64>,
    /// Detections used, and those dropped as outliers.
    pub detections_used: usize,
    /// Detections dropped (over 3 times the median error and 2 px).
    pub detections_dropped: usize,
}

/// Reads a collection made at calibration poses (`train.csv`/`test.csv` and
/// their frames) and detects the keypoints in every frame.
pub fn poses_of_collection(
    e: &Embodiment,
    data: &Path,
    detector: &dyn KeypointDetector,
) -> Result<Vec<CalibrationPose>, AdapterError> {
    let names = e.joint_names();
    let mut out = Vec::new();
    for split in ["train", "test"] {
        let (_, joints) = read_csv(&data.join(format!("{split}.csv")), &names)?;
        for (k, q) in joints.into_iter().enumerate() {
            let frame = load_frame(data, split, k)?;
            let detected = detector
                .detect(&frame)
                .map_err(|err| AdapterError::Data(err.to_string()))?;
            out.push(CalibrationPose {
                joints: q,
                detected,
            });
        }
    }
    Ok(out)
}

/// `pose` perturbed by the six parameters: a rotation vector and a
/// translation, both in the camera's own frame.
fn perturbed(pose: &DMat4, p: &[f64; 6]) -> DMat4 {
    let r = DVec3::new(p[0], p[1], p[2]);
    let rotation = if r.length() > 0.0 {
        DQuat::from_scaled_axis(r)
    } else {
        DQuat::IDENTITY
    };
    *pose * DMat4::from_rotation_translation(rotation, DVec3::new(p[3], p[4], p[5]))
}

/// Residuals (u, v per used detection) of `mount_from_camera`.
fn residuals(
    e: &Embodiment,
    view: &str,
    mount_from_camera: &DMat4,
    poses: &[CalibrationPose],
    used: &[Vec<bool>],
) -> Vec<f64> {
    let Ok(named) = e.camera_for(view) else {
        return Vec::new();
    };
    let mut named = named.clone();
    named.camera.world_from_camera = *mount_from_camera;
    let mut out = Vec::new();
    for (pose, keep) in poses.iter().zip(used) {
        let camera = e.place_camera(&named, &pose.joints);
        for ((p, d), k) in e
            .keypoints_world(&pose.joints)
            .iter()
            .zip(&pose.detected)
            .zip(keep)
        {
            let (Some(d), true) = (d, k) else { continue };
            match camera.project(*p) {
                Some((px, _)) => out.extend([px.x - d[0], px.y - d[1]]),
                // Behind the camera: as far off as a frame is wide.
                None => out.extend([camera.width_px as f64; 2]),
            }
        }
    }
    out
}

/// Levenberg-Marquardt over the six pose parameters from `start`.
fn refine(
    e: &Embodiment,
    view: &str,
    start: DMat4,
    poses: &[CalibrationPose],
    used: &[Vec<bool>],
) -> DMat4 {
    let cost = |m: &DMat4| {
        residuals(e, view, m, poses, used)
            .iter()
            .map(|r| r * r)
            .sum::<f64>()
    };
    let mut pose = start;
    let mut current = cost(&pose);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let r0 = residuals(e, view, &pose, poses, used);
        let n = r0.len();
        if n < 6 {
            break;
        }
        // Numeric Jacobian, central differences.
        let step = 1e-6;
        let mut jacobian = vec![[0.0; 6]; n];
        for j in 0..6 {
            let mut p = [0.0; 6];
            p[j] = step;
            let plus = residuals(e, view, &perturbed(&pose, &p), poses, used);
            p[j] = -step;
            let minus = residuals(e, view, &perturbed(&pose, &p), poses, used);
            for i in 0..n {
                jacobian[i][j] = (plus[i] - minus[i]) / (2.0 * step);
            }
        }
        let mut jtj = [[0.0; 6]; 6];
        let mut jtr = [0.0; 6];
        for (row, r) in jacobian.iter().zip(&r0) {
            for a in 0..6 {
                jtr[a] += row[a] * r;
                for b in 0..6 {
                    jtj[a][b] += row[a] * row[b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut m = jtj;
            for (a, row) in m.iter_mut().enumerate() {
                row[a] += lambda * (jtj[a][a] + 1e-12);
            }
            let Some(delta) = solve6(m, jtr.map(|v| -v)) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = perturbed(&pose, &delta);
            let c = cost(&candidate);
            if c < current {
                let tiny = delta.iter().map(|d| d.abs()).fold(0.0, f64::max) < 1e-12;
                pose = candidate;
                current = c;
                lambda = (lambda / 3.0).max(1e-12);
                improved = !tiny;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    pose
}

/// Solves the 6 x 6 system `m x = b` by Gaussian elimination with partial
/// pivoting; `None` when it is singular.
fn solve6(mut m: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let pivot = (col..6).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[pivot][col].abs() < 1e-300 {
            return None;
        }
        m.swap(col, pivot);
        b.swap(col, pivot);
        let (pivot_row, pivot_b) = (m[col], b[col]);
        for row in col + 1..6 {
            let f = m[row][col] / pivot_row[col];
            for (x, p) in m[row].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            b[row] -= f * pivot_b;
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let s: f64 = (row + 1..6).map(|k| m[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / m[row][row];
    }
    Some(x)
}

/// RMS of residual pairs.
fn rms(r: &[f64]) -> f64 {
    if r.is_empty() {
        return f64::NAN;
    }
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2) as f64).sqrt()
}

/// Fits the `view` camera's pose to the detections at `poses`, starting
/// from the embodiment's camera.
pub fn fit_camera(
    e: &Embodiment,
    view: &str,
    poses: &[CalibrationPose],
) -> Result<CameraFit, AdapterError> {
    let start = e
        .camera_for(view)
        .map_err(AdapterError::Config)?
        .camera
        .world_from_camera;
    let all: Vec<Vec<bool>> = poses
        .iter()
        .map(|p| p.detected.iter().map(Option::is_some).collect())
        .collect();
    let found: usize = all.iter().flatten().filter(|v| **v).count();
    if found < 6 {
        return Err(AdapterError::Data(format!(
            "{found} keypoints were detected over {} poses; a camera pose needs at least 6 \
             (is the robot in view of the \"{view}\" camera?)",
            poses.len()
        )));
    }
    let initial_rms_px = rms(&residuals(e, view, &start, poses, &all));
    let first = refine(e, view, start, poses, &all);
    // Drop detections far off the first fit, then fit again.
    let per_point = |pose: &DMat4, used: &[Vec<bool>]| -> Vec<Vec<Option<f64>>> {
        poses
            .iter()
            .zip(used)
            .map(|(p, keep)| {
                let one = std::slice::from_ref(p);
                let mut errors = Vec::new();
                for k in 0..keep.len() {
                    let mut mask = vec![false; keep.len()];
                    mask[k] = keep[k];
                    let r = residuals(e, view, pose, one, &[mask]);
                    errors.push((r.len() == 2).then(|| (r[0] * r[0] + r[1] * r[1]).sqrt()));
                }
                errors
            })
            .collect()
    };
    let errors = per_point(&first, &all);
    let mut sorted: Vec<f64> = errors.iter().flatten().flatten().copied().collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let limit = (3.0 * median).max(2.0);
    let kept: Vec<Vec<bool>> = errors
        .iter()
        .map(|row| row.iter().map(|e| e.is_some_and(|e| e <= limit)).collect())
        .collect();
    let used: usize = kept.iter().flatten().filter(|v| **v).count();
    let fitted = refine(e, view, first, poses, &kept);
    let per_pose_rms_px = poses
        .iter()
        .zip(&kept)
        .map(|(p, keep)| {
            rms(&residuals(
                e,
                view,
                &fitted,
                std::slice::from_ref(p),
                std::slice::from_ref(keep),
            ))
        })
        .collect();
    Ok(CameraFit {
        mount_from_camera: fitted,
        rms_px: rms(&residuals(e, view, &fitted, poses, &kept)),
        initial_rms_px,
        per_pose_rms_px,
        detections_used: used,
        detections_dropped: found - used,
    })
}

/// The `eye`, `target` and `up` an embodiment file writes for a camera at
/// `mount_from_camera` (OpenCV axes: x right, y down, z forward), the
/// target `distance_m` ahead.
pub fn eye_target_up(mount_from_camera: &DMat4, distance_m: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let eye = mount_from_camera.w_axis.truncate();
    let forward = mount_from_camera.z_axis.truncate().normalize();
    let down = mount_from_camera.y_axis.truncate().normalize();
    (
        eye.to_array(),
        (eye + forward * distance_m).to_array(),
        (-down).to_array(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use pa_core::PinholeCamera;

    #[test]
    fn eye_target_and_up_give_the_same_camera_back() {
        let c = PinholeCamera::looking_at(
            64,
            48,
            1.0,
            DVec3::new(1.0, 0.2, 0.6),
            DVec3::new(0.1, -0.1, 0.1),
            DVec3::Z,
        );
        let (eye, target, up) = eye_target_up(&c.world_from_camera, 0.7);
        let again = PinholeCamera::looking_at(
            64,
            48,
            1.0,
            DVec3::from_array(eye),
            DVec3::from_array(target),
            DVec3::from_array(up),
        );
        assert!(again
            .world_from_camera
            .abs_diff_eq(c.world_from_camera, 1e-12));
    }

    #[test]
    fn the_normal_equations_are_solved() {
        let mut m = [[0.0; 6]; 6];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = if i == j {
                    4.0
                } else {
                    1.0 / (1.0 + i as f64 + j as f64)
                };
            }
        }
        let x = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0];
        let b: [f64; 6] = std::array::from_fn(|i| (0..6).map(|j| m[i][j] * x[j]).sum());
        let got = solve6(m, b).unwrap();
        for (g, w) in got.iter().zip(x) {
            assert!((g - w).abs() < 1e-12);
        }
        assert!(solve6([[0.0; 6]; 6], [1.0; 6]).is_none());
    }
}
