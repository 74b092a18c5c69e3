//! Camera calibration from the robot itself: the keypoints detected in
//! frames taken at known joint positions fix where the camera is. Its pose
//! (relative to its mount) is the one that minimises the reprojection error
//! of the keypoints' forward kinematics, found by Levenberg-Marquardt from
//! the embodiment file's pose (a PnP over every pose at once; the focal
//! length as the file gives it, or fitted too). Detections of keypoints that others nearer the
//! camera cover, or that lie at the image's edge, are not used; a second
//! pass drops detections far off the first fit (a marker mistaken for
//! another).

use std::path::Path;

use glam::{DMat4, DQuat, DVec3};
use pa_core::embodiment::NamedCamera;
use pa_core::{Embodiment, PinholeCamera};
use serde::Serialize;

use crate::collect::{load_frame, read_csv};
use crate::detector::KeypointDetector;
use crate::least_squares;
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
    /// The fitted horizontal field of view, degrees, when the focal length
    /// was fitted too (the file's otherwise).
    pub horizontal_fov_deg: Option<f64>,
    /// Reprojection error over all kept detections, pixels (RMS).
    pub rms_px: f64,
    /// The same with the file's camera, before fitting.
    pub initial_rms_px: f64,
    /// RMS reprojection error per pose, pixels (NaN for a pose without
    /// kept detections).
    pub per_pose_rms_px: Vec<f64>,
    /// Detections used, and those dropped as outliers.
    pub detections_used: usize,
    /// Detections dropped: covered by a keypoint nearer the camera, at the
    /// image's edge, or over 3 times the median error and 2 px off.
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

/// The radius around a keypoint that another keypoint nearer the camera
/// must leave clear for its detection to be used, metres: a joint marker's
/// (and about a joint housing's) size.
pub const KEYPOINT_CLEARANCE_M: f64 = 0.03;

/// What the fit moves: the camera's pose relative to its mount, and its
/// focal length as a factor of the file's.
#[derive(Clone, Copy, Debug)]
struct Estimate {
    mount_from_camera: DMat4,
    focal_scale: f64,
}

/// `estimate` moved by the parameters: a rotation vector and a translation,
/// both in the camera's own frame, and, when there is a seventh, the log of
/// a focal length factor.
fn perturbed(estimate: &Estimate, p: &[f64]) -> Estimate {
    let r = DVec3::new(p[0], p[1], p[2]);
    let rotation = if r.length() > 0.0 {
        DQuat::from_scaled_axis(r)
    } else {
        DQuat::IDENTITY
    };
    Estimate {
        mount_from_camera: estimate.mount_from_camera
            * DMat4::from_rotation_translation(rotation, DVec3::new(p[3], p[4], p[5])),
        focal_scale: estimate.focal_scale * p.get(6).map_or(1.0, |s| s.exp()),
    }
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

    /// Per pose and keypoint, the (u, v) error of its detection through the
    /// camera of `estimate`; `None` where nothing was detected. A point
    /// behind the camera is as far off as the frame is wide.
    fn errors(&self, estimate: &Estimate) -> Vec<Vec<Option<[f64; 2]>>> {
        self.observed
            .iter()
            .map(|o| {
                let camera = self.camera(estimate, o);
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

    /// The camera of `estimate` on the mount of pose `o`.
    fn camera(&self, estimate: &Estimate, o: &Observed) -> PinholeCamera {
        let mut camera = self.camera.clone();
        camera.world_from_camera = o.world_from_mount * estimate.mount_from_camera;
        camera.fx_px *= estimate.focal_scale;
        camera.fy_px *= estimate.focal_scale;
        camera
    }

    /// Per pose and keypoint, whether its detection can be trusted through
    /// the camera of `estimate`: the keypoint's disc of
    /// [`KEYPOINT_CLEARANCE_M`] lies inside the image and clear of the disc
    /// of every keypoint nearer the camera. Seen from close up (a head
    /// camera) keypoints cover each other, and a partly covered marker's
    /// centroid, or an occluded joint a pose model guesses, is off by a
    /// good part of its size.
    fn clear(&self, estimate: &Estimate) -> Vec<Vec<bool>> {
        let (w, h) = (self.camera.width_px as f64, self.camera.height_px as f64);
        self.observed
            .iter()
            .map(|o| {
                let camera = self.camera(estimate, o);
                let discs: Vec<Option<(glam::DVec2, f64, f64)>> = o
                    .points
                    .iter()
                    .map(|p| {
                        let (px, depth) = camera.project(*p)?;
                        Some((px, depth, camera.fx_px * KEYPOINT_CLEARANCE_M / depth))
                    })
                    .collect();
                discs
                    .iter()
                    .enumerate()
                    .map(|(i, d)| {
                        let Some((c, depth, r)) = *d else {
                            return false;
                        };
                        let inside = c.x >= r && c.y >= r && c.x <= w - r && c.y <= h - r;
                        inside
                            && discs.iter().enumerate().all(|(j, other)| match other {
                                Some((oc, od, or)) if j != i && *od < depth => {
                                    (c - *oc).length() > r + or
                                }
                                _ => true,
                            })
                    })
                    .collect()
            })
            .collect()
    }

    /// The errors of the `used` detections, flattened (u, v, u, v, ...).
    fn residuals(&self, estimate: &Estimate, used: &[Vec<bool>]) -> Vec<f64> {
        let mut out = Vec::new();
        for (errors, keep) in self.errors(estimate).iter().zip(used) {
            for (error, k) in errors.iter().zip(keep) {
                if let (Some(r), true) = (error, k) {
                    out.extend(r);
                }
            }
        }
        out
    }
}

/// Levenberg-Marquardt from `start` over the six pose parameters, and the
/// focal length too when `free` is 7.
fn refine(problem: &Problem, start: Estimate, used: &[Vec<bool>], free: usize) -> Estimate {
    least_squares::minimize(
        start,
        free,
        |e| problem.residuals(e, used),
        perturbed,
        |_| {},
        &least_squares::Settings {
            iterations: 200,
            lambda: 1e-3,
            lambda_floor: 1e-12,
            diagonal_epsilon: 1e-12,
            tries: 10,
            stop: least_squares::Stop::StepBelow(1e-12),
        },
    )
}

/// RMS of residual pairs.
fn rms(r: &[f64]) -> f64 {
    if r.is_empty() {
        return f64::NAN;
    }
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2) as f64).sqrt()
}

/// Fits the `view` camera's pose (and its focal length, with
/// `refine_focal_length`) to the detections at `poses`, starting from the
/// embodiment's camera.
pub fn fit_camera(
    e: &Embodiment,
    view: &str,
    poses: &[CalibrationPose],
    refine_focal_length: bool,
) -> Result<CameraFit, AdapterError> {
    let named = e.camera_for(view).map_err(AdapterError::Config)?;
    let start = Estimate {
        mount_from_camera: named.camera.world_from_camera,
        focal_scale: 1.0,
    };
    let free = if refine_focal_length { 7 } else { 6 };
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
    // Detections clear of others through the file's camera first, then
    // through the first fit's.
    let clear_of_others = |pose: &Estimate| -> Vec<Vec<bool>> {
        let clear = problem.clear(pose);
        let kept: Vec<Vec<bool>> = all
            .iter()
            .zip(&clear)
            .map(|(found, c)| found.iter().zip(c).map(|(f, c)| *f && *c).collect())
            .collect();
        // Too few clear ones (a camera far off, a crowded view): all of them.
        if kept.iter().flatten().filter(|v| **v).count() < 6 {
            all.clone()
        } else {
            kept
        }
    };
    let first = refine(&problem, start, &clear_of_others(&start), free);
    let clear = clear_of_others(&first);
    // Drop detections far off the first fit, then fit again.
    let distances: Vec<Vec<Option<f64>>> = problem
        .errors(&first)
        .iter()
        .map(|row| row.iter().map(|r| r.map(|[u, v]| u.hypot(v))).collect())
        .collect();
    let mut sorted: Vec<f64> = distances
        .iter()
        .zip(&clear)
        .flat_map(|(row, c)| row.iter().zip(c).filter_map(|(d, c)| d.filter(|_| *c)))
        .collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let limit = (3.0 * median).max(2.0);
    let kept: Vec<Vec<bool>> = distances
        .iter()
        .zip(&clear)
        .map(|(row, c)| {
            row.iter()
                .zip(c)
                .map(|(d, c)| *c && d.is_some_and(|d| d <= limit))
                .collect()
        })
        .collect();
    let used: usize = kept.iter().flatten().filter(|v| **v).count();
    let fitted = refine(&problem, first, &kept, free);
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
    let fitted_camera = PinholeCamera {
        fx_px: named.camera.fx_px * fitted.focal_scale,
        ..named.camera.clone()
    };
    Ok(CameraFit {
        mount_from_camera: fitted.mount_from_camera,
        horizontal_fov_deg: refine_focal_length
            .then(|| fitted_camera.horizontal_fov_rad().to_degrees()),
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
}
