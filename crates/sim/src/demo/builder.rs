//! Motion primitives: moving the tool (straight, or through poses), opening
//! or closing a gripper, waiting; each solved into joint commands with the
//! noise model's jitter.

use glam::{DMat4, DVec3};
use pa_core::kinematics::origin;
use pa_core::Embodiment;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::{DemoError, DemoNoise, Script, Segment};
use crate::ik::{solve_tcp, solve_with_restarts, IK_RESTARTS};
use crate::scene::SceneState;

/// Spacing of the intermediate poses of a straight tool move, metres.
pub(super) const STRAIGHT_STEP_M: f64 = 0.01;

/// A script under construction: the joint command so far and its segments.
pub(super) struct Builder<'a> {
    pub(super) e: &'a Embodiment,
    pub(super) noise: DemoNoise,
    rng: &'a mut ChaCha8Rng,
    pub(super) q: Vec<f64>,
    pub(super) script: Script,
}

impl<'a> Builder<'a> {
    pub(super) fn new(
        e: &'a Embodiment,
        start: Vec<f64>,
        noise: DemoNoise,
        rng: &'a mut ChaCha8Rng,
    ) -> Self {
        Self {
            e,
            noise,
            rng,
            q: start.clone(),
            script: Script {
                start,
                segments: Vec::new(),
            },
        }
    }

    /// A zero-mean normal sample of standard deviation `sigma` (floored, so
    /// a perfect demonstration still draws from the generator alike).
    pub(super) fn normal(&mut self, sigma: f64) -> f64 {
        // As `Normal::new(0.0, sigma)` draws it.
        sigma.max(1e-9) * self.rng.sample::<f64, _>(StandardNormal)
    }

    fn jitter_duration(&mut self, nominal_s: f64) -> f64 {
        let n = self.normal(self.noise.timing_sigma());
        (nominal_s * (1.0 + n)).max(0.4 * nominal_s)
    }

    pub(super) fn jitter_position(&mut self, p: DVec3) -> DVec3 {
        let sigma = self.noise.position_sigma_m();
        p + DVec3::new(
            self.normal(sigma),
            self.normal(sigma),
            self.normal(sigma) * 0.5,
        )
    }

    /// A horizontal miss offset with the noise model's probability.
    pub(super) fn maybe_miss(&mut self) -> DVec3 {
        if self.rng.random_bool(self.noise.miss_probability()) {
            let a = self.rng.random_range(0.0..std::f64::consts::TAU);
            DVec3::new(a.cos(), a.sin(), 0.0) * DemoNoise::MISS_OFFSET_M
        } else {
            DVec3::ZERO
        }
    }

    pub(super) fn push_segment(&mut self, duration_s: f64) {
        self.push_path(Vec::new(), duration_s);
    }

    fn push_path(&mut self, via: Vec<Vec<f64>>, duration_s: f64) {
        let d = self.jitter_duration(duration_s);
        self.script.segments.push(Segment {
            duration_s: d,
            via,
            target: self.q.clone(),
        });
    }

    fn set_arm(&mut self, arm: usize, target: &DMat4) -> Result<(), DemoError> {
        // From the current pose first; from the arm's ready pose if that fails
        // (after a fumble the arm can sit where the solver gets stuck).
        let mut ready = self.q.clone();
        let o = self.e.arm_offset(arm);
        let centre = &self.e.arms[arm].collection_centre_rad;
        ready[o..o + centre.len()].copy_from_slice(centre);
        let q = solve_tcp(self.e, arm, target, &self.q)
            .or_else(|| solve_with_restarts(self.e, arm, target, &ready, IK_RESTARTS))
            .ok_or_else(|| DemoError::Unreachable {
                arm: self.e.arms[arm].name.clone(),
                at_m: origin(target),
            })?;
        self.q[o..o + q.len()].copy_from_slice(&q);
        Ok(())
    }

    pub(super) fn move_tcp(
        &mut self,
        arm: usize,
        target: DMat4,
        duration_s: f64,
    ) -> Result<(), DemoError> {
        self.move_straight(&[(arm, target)], duration_s)
    }

    pub(super) fn move_both(
        &mut self,
        targets: [DMat4; 2],
        duration_s: f64,
    ) -> Result<(), DemoError> {
        self.move_straight(&[(0, targets[0]), (1, targets[1])], duration_s)
    }

    /// Moves each named arm's tool in a straight line (and its orientation
    /// by the shortest rotation) to its target, all arms together. A parallel
    /// gripper is the same turned half a turn about its approach axis, so
    /// when a wrist with little range cannot follow a path, the same path
    /// with targets turned so is tried.
    pub(super) fn move_straight(
        &mut self,
        targets: &[(usize, DMat4)],
        duration_s: f64,
    ) -> Result<(), DemoError> {
        let before = self.q.clone();
        let first = self.try_straight(targets, duration_s);
        if first.is_ok() {
            return first;
        }
        for turned in 1..(1usize << targets.len()) {
            self.q.clone_from(&before);
            let alternative: Vec<(usize, DMat4)> = targets
                .iter()
                .enumerate()
                .map(|(k, (arm, t))| {
                    let half = turned & (1 << k) != 0;
                    (
                        *arm,
                        if half {
                            *t * DMat4::from_rotation_z(std::f64::consts::PI)
                        } else {
                            *t
                        },
                    )
                })
                .collect();
            if self.try_straight(&alternative, duration_s).is_ok() {
                return Ok(());
            }
        }
        self.q = before;
        first
    }

    fn try_straight(
        &mut self,
        targets: &[(usize, DMat4)],
        duration_s: f64,
    ) -> Result<(), DemoError> {
        let starts: Vec<DMat4> = targets
            .iter()
            .map(|(a, _)| self.e.tcp(*a, &self.q))
            .collect();
        let longest = targets
            .iter()
            .zip(&starts)
            .map(|((_, t), s)| (origin(t) - origin(s)).length())
            .fold(0.0, f64::max);
        let steps = ((longest / STRAIGHT_STEP_M).ceil() as usize).clamp(1, 80);
        let mut via = Vec::with_capacity(steps - 1);
        for i in 1..=steps {
            let f = i as f64 / steps as f64;
            for ((arm, target), start) in targets.iter().zip(&starts) {
                let (_, r0, p0) = start.to_scale_rotation_translation();
                let (_, r1, p1) = target.to_scale_rotation_translation();
                let pose = DMat4::from_rotation_translation(r0.slerp(r1, f), p0.lerp(p1, f));
                self.set_arm(*arm, &pose)?;
            }
            if i < steps {
                via.push(self.q.clone());
            }
        }
        self.push_path(via, duration_s);
        Ok(())
    }

    /// Sets a gripper command without adding a segment; says whether it changed.
    pub(super) fn set_gripper(&mut self, arm: usize, closed: bool) -> bool {
        let g = self.e.gripper_index(arm);
        let value = if closed {
            0.0
        } else {
            self.e.arms[arm].gripper.max_opening_m
        };
        let changed = self.q[g] != value;
        self.q[g] = value;
        changed
    }

    /// Closes both grippers, waiting `duration_s` when either was open.
    pub(super) fn close_both(&mut self, duration_s: f64) {
        let left = self.set_gripper(0, true);
        let right = self.set_gripper(1, true);
        if left || right {
            self.push_segment(duration_s);
        }
    }

    pub(super) fn gripper(&mut self, arm: usize, closed: bool, duration_s: f64) {
        self.set_gripper(arm, closed);
        self.push_segment(duration_s);
    }

    /// Whether `arm` is more than 0.2 rad from its ready pose in any joint.
    fn away_from_ready(&self, arm: usize) -> bool {
        let o = self.e.arm_offset(arm);
        let ready = &self.e.arms[arm].collection_centre_rad;
        ready
            .iter()
            .zip(&self.q[o..o + ready.len()])
            .any(|(r, q)| (r - q).abs() > 0.2)
    }

    /// Moves `arm` back to its ready pose in joint space, gripper open.
    fn arm_to_ready(&mut self, arm: usize, duration_s: f64) {
        let o = self.e.arm_offset(arm);
        let ready = self.e.arms[arm].collection_centre_rad.clone();
        self.q[o..o + ready.len()].copy_from_slice(&ready);
        self.set_gripper(arm, false);
        self.push_segment(duration_s);
    }

    /// Moves `arm`'s tool through `poses` in order (a path no straight line
    /// follows: the arc of a door's handle).
    pub(super) fn move_through(
        &mut self,
        arm: usize,
        poses: &[DMat4],
        duration_s: f64,
    ) -> Result<(), DemoError> {
        let mut via = Vec::with_capacity(poses.len());
        for pose in poses {
            self.set_arm(arm, pose)?;
            via.push(self.q.clone());
        }
        via.pop();
        self.push_path(via, duration_s);
        Ok(())
    }

    /// Moves `arm`'s tool by `offset_m`, keeping its orientation.
    pub(super) fn shift_tcp(
        &mut self,
        arm: usize,
        offset_m: DVec3,
        duration_s: f64,
    ) -> Result<(), DemoError> {
        let mut t = self.e.tcp(arm, &self.q);
        t.w_axis += offset_m.extend(0.0);
        self.move_tcp(arm, t, duration_s)
    }

    pub(super) fn tcp_yaw(&self, arm: usize) -> f64 {
        let y = self.e.tcp(arm, &self.q).y_axis;
        y.y.atan2(y.x)
    }
}

/// Sends every arm but `arm` that holds nothing and was left out in the
/// workspace back to its ready pose first, out of the way.
pub(super) fn idle_arms_to_ready(b: &mut Builder<'_>, scene: &SceneState, arm: usize) {
    for other in (0..b.e.arms.len()).filter(|o| *o != arm) {
        if !scene.holds.iter().any(|h| h.involves(other)) && b.away_from_ready(other) {
            b.arm_to_ready(other, 1.2);
        }
    }
}
