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
        let clamp = |q: &mut [f64]| {
            for (v, l) in q.iter_mut().zip(&self.limits) {
                *v = v.clamp(l.lower, l.upper);
            }
        };
        let mut q = predicted.to_vec();
        clamp(&mut q);
        let cost = |q: &[f64]| {
            self.residuals(q, predicted, detected)
                .iter()
                .map(|r| r * r)
                .sum::<f64>()
        };
        let n = q.len();
        let mut current = cost(&q);
        let mut lambda = 1e-2;
        for _ in 0..50 {
            let r0 = self.residuals(&q, predicted, detected);
            let step = 1e-6;
            let columns: Vec<Vec<f64>> = (0..n)
                .map(|j| {
                    let mut plus = q.clone();
                    plus[j] += step;
                    let mut minus = q.clone();
                    minus[j] -= step;
                    let (a, b) = (
                        self.residuals(&plus, predicted, detected),
                        self.residuals(&minus, predicted, detected),
                    );
                    a.iter()
                        .zip(&b)
                        .map(|(a, b)| (a - b) / (2.0 * step))
                        .collect()
                })
                .collect();
            let mut jtj = vec![vec![0.0; n]; n];
            let mut jtr = vec![0.0; n];
            for a in 0..n {
                jtr[a] = columns[a].iter().zip(&r0).map(|(j, r)| j * r).sum();
                for b in a..n {
                    let v: f64 = columns[a].iter().zip(&columns[b]).map(|(x, y)| x * y).sum();
                    jtj[a][b] = v;
                    jtj[b][a] = v;
                }
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut m = jtj.clone();
                for (a, row) in m.iter_mut().enumerate() {
                    row[a] += lambda * (jtj[a][a] + 1e-9);
                }
                let Some(delta) = crate::calibrate::solve(m, jtr.iter().map(|v| -v).collect())
                else {
                    lambda *= 10.0;
                    continue;
                };
                let mut candidate: Vec<f64> = q.iter().zip(&delta).map(|(q, d)| q + d).collect();
                clamp(&mut candidate);
                let c = cost(&candidate);
                if c < current {
                    improved = (current - c) > 1e-9 * current.max(1e-12);
                    q = candidate;
                    current = c;
                    lambda = (lambda / 3.0).max(1e-9);
                    break;
                }
                lambda *= 4.0;
            }
            if !improved {
                break;
            }
        }
        q
    }
}
