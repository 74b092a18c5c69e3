//! Joints refined by reprojection: the regressor's joints moved, frame by
//! frame, until the robot's forward kinematics seen through the calibrated
//! camera lands on the detected keypoints.
//!
//! Why: the regressor predicts each joint on its own, so its errors add up
//! along the chain; on a 7-DoF arm whose joints it reads to 0.09 rad the
//! tool still ends centimetres from where the video shows it. The
//! keypoints pin the links in the image, the base is fixed and the link
//! lengths are known, so a few Levenberg-Marquardt steps from the
//! regressor's answer (kept near it where the keypoints say little) put
//! the tool where the video shows it. Opt-in (`--refine-joints`): it is not
//! in the paper's pipeline.

use pa_core::embodiment::NamedCamera;
use pa_core::{Embodiment, JointLimits};

use crate::detector::Keypoints;
use crate::least_squares;

/// How far from the regressor's answer a joint may move for the cost of
/// one pixel of reprojection error: radians, and metres for the grippers.
const PRIOR_RAD_PER_PX: f64 = 0.5;
const PRIOR_M_PER_PX: f64 = 0.05;

/// Refines joints against detected keypoints for one camera.
#[derive(Clone, Debug)]
pub struct JointRefiner {
    embodiment: Embodiment,
    camera: NamedCamera,
    limits: Vec<JointLimits>,
    /// Per joint, the prior's scale (radians or metres per pixel).
    prior: Vec<f64>,
}

impl JointRefiner {
    /// For embodiment `e` seen by its `view` camera.
    pub fn new(e: &Embodiment, view: &str) -> Result<Self, String> {
        let camera = e.camera_for(view)?.clone();
        let mut prior = vec![PRIOR_RAD_PER_PX; e.dof()];
        for a in 0..e.arms.len() {
            prior[e.arm_offset(a) + e.arms[a].joint_names.len()] = PRIOR_M_PER_PX;
        }
        Ok(Self {
            embodiment: e.clone(),
            camera,
            limits: e.joint_limits(),
            prior,
        })
    }

    /// Reprojection errors (pixels) of the `detected` keypoints at joints
    /// `q`, then each joint's distance from `start` in prior units.
    fn residuals(&self, q: &[f64], start: &[f64], detected: &Keypoints) -> Vec<f64> {
        let e = &self.embodiment;
        let camera = e.place_camera(&self.camera, q);
        let mut out = Vec::with_capacity(2 * detected.len() + q.len());
        for (p, d) in e.keypoints_world(q).into_iter().zip(detected) {
            if let Some(d) = d {
                match camera.project(p) {
                    Some((px, _)) => out.extend([px.x - d[0], px.y - d[1]]),
                    None => out.extend([camera.width_px as f64; 2]),
                }
            }
        }
        out.extend(
            q.iter()
                .zip(start)
                .zip(&self.prior)
                .map(|((q, s), scale)| (q - s) / scale),
        );
        out
    }

    /// The joints near `predicted` whose keypoints best match `detected`,
    /// within the joints' limits; `predicted` itself when fewer than three
    /// keypoints were found.
    pub fn refine(&self, predicted: &[f64], detected: &Keypoints) -> Vec<f64> {
        if detected.iter().flatten().count() < 3 || predicted.len() != self.limits.len() {
            return predicted.to_vec();
        }
        let clamp = |q: &mut Vec<f64>| {
            for (v, l) in q.iter_mut().zip(&self.limits) {
                *v = v.clamp(l.lower, l.upper);
            }
        };
        let mut q = predicted.to_vec();
        clamp(&mut q);
        least_squares::minimize(
            q,
            predicted.len(),
            |q| self.residuals(q, predicted, detected),
            |q, delta| q.iter().zip(delta).map(|(q, d)| q + d).collect(),
            clamp,
            &least_squares::Settings {
                iterations: 50,
                lambda: 1e-2,
                lambda_floor: 1e-9,
                diagonal_epsilon: 1e-9,
                tries: 8,
                stop: least_squares::Stop::DecreaseBelow(1e-9),
            },
        )
    }
}
