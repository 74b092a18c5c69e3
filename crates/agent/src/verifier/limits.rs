//! The joint-limit rules: a trajectory outside the robot's position,
//! velocity or acceleration limits, or with values that are not numbers, is
//! refused.

use pa_core::{Evidence, Trajectory, VerificationReport, Verifier};

use crate::conditioning::{limit_ratios, JointModel};

/// Checks positions, speeds and accelerations against the joint limits.
pub struct LimitsVerifier {
    model: JointModel,
    speed_scale: f64,
}

impl LimitsVerifier {
    /// A verifier for `model` allowing `speed_scale` of the speed and
    /// acceleration limits.
    pub fn new(model: JointModel, speed_scale: f64) -> Self {
        Self { model, speed_scale }
    }
}

impl LimitsVerifier {
    /// What is wrong with `t`, one line per violation.
    pub fn findings(&self, t: &Trajectory) -> Vec<String> {
        let mut findings = Vec::new();
        if let Err(e) = t.validate() {
            findings.push(format!("malformed trajectory: {e}"));
        } else if t.joint_names.len() != self.model.limits.len() {
            findings.push(format!(
                "{} joints in the trajectory, the robot has {}",
                t.joint_names.len(),
                self.model.limits.len()
            ));
        } else if t.positions.iter().flatten().any(|v| !v.is_finite()) {
            findings.push("a joint position is not a finite number".into());
        } else {
            for (j, name) in t.joint_names.iter().enumerate() {
                let l = &self.model.limits[j];
                let (lo, hi) = t
                    .positions
                    .iter()
                    .map(|r| r[j])
                    .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
                if lo < l.lower - 1e-9 || hi > l.upper + 1e-9 {
                    findings.push(format!(
                        "{name} ranges over [{lo:.3}, {hi:.3}], outside its limits [{:.3}, {:.3}]",
                        l.lower, l.upper
                    ));
                }
            }
            let (v, a) = limit_ratios(t, &self.model);
            if v > self.speed_scale + 1e-6 {
                findings.push(format!(
                    "a joint moves at {v:.2} of its velocity limit (allowed {:.2})",
                    self.speed_scale
                ));
            }
            if a > self.speed_scale + 1e-6 {
                findings.push(format!(
                    "a joint accelerates at {a:.2} of its acceleration limit (allowed {:.2})",
                    self.speed_scale
                ));
            }
        }
        findings
    }
}

impl Verifier for LimitsVerifier {
    fn check(&self, t: &Trajectory, _evidence: &Evidence) -> VerificationReport {
        let findings = self.findings(t);
        VerificationReport {
            accepted: findings.is_empty(),
            findings,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pa_core::JointLimits;

    fn verifier() -> LimitsVerifier {
        LimitsVerifier::new(
            JointModel {
                limits: vec![JointLimits {
                    lower: -1.0,
                    upper: 1.0,
                    velocity: 1.0,
                    acceleration: 10.0,
                }],
                grippers: vec![],
            },
            1.0,
        )
    }

    fn check(v: &LimitsVerifier, t: &Trajectory) -> VerificationReport {
        let evidence = Evidence {
            keypoints_px: &[],
            frame_size_px: [64, 64],
            fps: 16.0,
        };
        v.check(t, &evidence)
    }

    fn traj(points: &[(f64, f64)]) -> Trajectory {
        Trajectory {
            joint_names: vec!["j".into()],
            times_s: points.iter().map(|p| p.0).collect(),
            positions: points.iter().map(|p| vec![p.1]).collect(),
        }
    }

    #[test]
    fn accepts_a_slow_motion_within_limits() {
        let r = check(&verifier(), &traj(&[(0.0, 0.0), (1.0, 0.5), (2.0, 0.9)]));
        assert!(r.accepted, "{:?}", r.findings);
    }

    #[test]
    fn refuses_position_speed_and_nan_violations() {
        let v = verifier();
        let out = check(&v, &traj(&[(0.0, 0.0), (5.0, 1.5)]));
        assert!(!out.accepted && out.findings[0].contains("outside its limits"));
        let fast = check(&v, &traj(&[(0.0, 0.0), (0.1, 0.5)]));
        assert!(!fast.accepted && fast.findings.iter().any(|f| f.contains("velocity")));
        let nan = check(&v, &traj(&[(0.0, 0.0), (1.0, f64::NAN)]));
        assert!(!nan.accepted);
        let backwards = check(&v, &traj(&[(1.0, 0.0), (0.5, 0.1)]));
        assert!(!backwards.accepted);
    }
}
