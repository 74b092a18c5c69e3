//! Camera calibration from the robot itself: the keypoints detected in
//! frames taken at known joint positions fix where the camera is. Its pose
//! (relative to its mount) is the one that minimises the reprojection error
//! of the keypoints' forward kinematics, found by Levenberg-Marquardt from
//! the embodiment file's pose (a PnP over every pose at once; intrinsics as
//! the file gives them). A second pass drops detections far off the first
//! fit (a marker mistaken for another).

use std::path::Path;

use glam::{DMat4, DQuat, DVec3};
use pa_core::embodiment::NamedCamera;
use pa_core::{Embodiment, PinholeCamera};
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

/// What the fit needs of one pose, computed once: the keypoints' world
/// positions and where the camera's mount stands.
struct Observed<'a> {
    world_from_mount: DMat4,
    points: Vec<DVec3>,
    detected: &'a [Option<[f64; 2]>],
}

/// The poses as the fit sees them, with the `view` camera as a template
/// for the intrinsics.
struct Problem<'a> {
    camera: PinholeCamera,
    observed: Vec<Observed<'a>>,
}

impl<'a> Problem<'a> {
    fn new(e: &Embodiment, named: &NamedCamera, poses: &'a [CalibrationPose]) -> Self {
        // A camera at the mount's origin is placed where the mount is.
        let mut at_mount = named.clone();
        at_mount.camera.world_from_camera = DMat4::IDENTITY;
        Self {
            camera: named.camera.clone(),
            observed: poses
                .iter()
                .map(|p| Observed {
                    world_from_mount: e.place_camera(&at_mount, &p.joints).world_from_camera,
                    points: e.keypoints_world(&p.joints),
                    detected: &p.detected,
                })
                .collect(),
        }
    }

    /// Per pose and keypoint, the (u, v) error of its detection through a
    /// camera at `mount_from_camera`; `None` where nothing was detected.
    /// A point behind the camera is as far off as the frame is wide.
    fn errors(&self, mount_from_camera: &DMat4) -> Vec<Vec<Option<[f64; 2]>>> {
        let mut camera = self.camera.clone();
        self.observed
            .iter()
            .map(|o| {
                camera.world_from_camera = o.world_from_mount * *mount_from_camera;
                o.points
                    .iter()
                    .zip(o.detected)
                    .map(|(p, d)| {
                        let d = (*d)?;
                        Some(match camera.project(*p) {
                            Some((px, _)) => [px.x - d[0], px.y - d[1]],
                            None => [camera.width_px as f64; 2],
                        })
                    })
                    .collect()
            })
            .collect()
    }

    /// The errors of the `used` detections, flattened (u, v, u, v, ...).
    fn residuals(&self, mount_from_camera: &DMat4, used: &[Vec<bool>]) -> Vec<f64> {
        let mut out = Vec::new();
        for (errors, keep) in self.errors(mount_from_camera).iter().zip(used) {
            for (error, k) in errors.iter().zip(keep) {
                if let (Some(r), true) = (error, k) {
                    out.extend(r);
                }
            }
        }
        out
    }
}

/// Levenberg-Marquardt over the six pose parameters from `start`.
fn refine(problem: &Problem, start: DMat4, used: &[Vec<bool>]) -> DMat4 {
    let cost = |m: &DMat4| {
        problem
            .residuals(m, used)
            .iter()
            .map(|r| r * r)
            .sum::<f64>()
    };
    let mut pose = start;
    let mut current = cost(&pose);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let r0 = problem.residuals(&pose, used);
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
            let plus = problem.residuals(&perturbed(&pose, &p), used);
            p[j] = -step;
            let minus = problem.residuals(&perturbed(&pose, &p), used);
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
    let named = e.camera_for(view).map_err(AdapterError::Config)?;
    let start = named.camera.world_from_camera;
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
    let problem = Problem::new(e, named, poses);
    let initial_rms_px = rms(&problem.residuals(&start, &all));
    let first = refine(&problem, start, &all);
    // Drop detections far off the first fit, then fit again.
    let distances: Vec<Vec<Option<f64>>> = problem
        .errors(&first)
        .iter()
        .map(|row| row.iter().map(|r| r.map(|[u, v]| u.hypot(v))).collect())
        .collect();
    let mut sorted: Vec<f64> = distances.iter().flatten().flatten().copied().collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let limit = (3.0 * median).max(2.0);
    let kept: Vec<Vec<bool>> = distances
        .iter()
        .map(|row| row.iter().map(|d| d.is_some_and(|d| d <= limit)).collect())
        .collect();
    let used: usize = kept.iter().flatten().filter(|v| **v).count();
    let fitted = refine(&problem, first, &kept);
    let per_pose_rms_px = problem
        .errors(&fitted)
        .iter()
        .zip(&kept)
        .map(|(errors, keep)| {
            let r: Vec<f64> = errors
                .iter()
                .zip(keep)
                .filter_map(|(e, k)| e.filter(|_| *k))
                .flatten()
                .collect();
            rms(&r)
        })
        .collect();
    Ok(CameraFit {
        mount_from_camera: fitted,
        rms_px: rms(&problem.residuals(&fitted, &kept)),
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
