//! Scripted demonstrations: motion primitives (move the tool, open or close
//! a gripper, wait) solved with inverse kinematics into a joint-space script,
//! with noise on targets and timing so imagined videos are imperfect the way
//! generated videos are.

use glam::{DMat4, DVec3};
use pa_core::kinematics::origin;
use pa_core::Embodiment;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::ik::{solve_tcp, tcp_pointing_down};
use crate::scene::SceneState;
use crate::tasks::{nearest_quarter_turn, Step, BALL_RADIUS_M, CUBE_HALF_M};

/// How imperfect the imagined demonstrations are. Level 0 is a perfect
/// demonstration; level 1 (the default) is what we take for a good video model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DemoNoise {
    /// Dimensionless noise level.
    pub level: f64,
}

impl DemoNoise {
    /// Standard deviation of target offsets per axis, metres.
    pub fn position_sigma_m(&self) -> f64 {
        0.006 * self.level
    }
    /// Standard deviation of the relative change of each primitive's duration.
    pub fn timing_sigma(&self) -> f64 {
        0.15 * self.level
    }
    /// Probability that a grasp or push target is imagined visibly off.
    pub fn miss_probability(&self) -> f64 {
        (0.15 * self.level).min(0.9)
    }
    /// How far off a missed target is, metres.
    pub const MISS_OFFSET_M: f64 = 0.035;
}

/// Spacing of the intermediate poses of a straight tool move, metres.
const STRAIGHT_STEP_M: f64 = 0.01;

/// One segment of a script: move through `via` to `target` over
/// `duration_s` seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Duration, seconds.
    pub duration_s: f64,
    /// Intermediate joint commands, evenly spaced along the path (they keep
    /// the tool on a straight line where joint interpolation would curve).
    pub via: Vec<Vec<f64>>,
    /// Full joint command at the end of the segment.
    pub target: Vec<f64>,
}

/// A joint-space script: a start command and segments, each timed with a
/// minimum-jerk profile along its path.
#[derive(Clone, Debug, PartialEq)]
pub struct Script {
    /// Command at time 0.
    pub start: Vec<f64>,
    /// Segments in order.
    pub segments: Vec<Segment>,
}

impl Script {
    /// Total length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(|s| s.duration_s).sum()
    }

    /// The joint command at `t_s`.
    pub fn command_at(&self, t_s: f64) -> Vec<f64> {
        let mut from = &self.start;
        let mut t = t_s.max(0.0);
        for s in &self.segments {
            if t <= s.duration_s {
                let x = t / s.duration_s;
                let blend = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
                let path: Vec<&Vec<f64>> = std::iter::once(from)
                    .chain(&s.via)
                    .chain(std::iter::once(&s.target))
                    .collect();
                let u = blend * (path.len() - 1) as f64;
                let k = (u.floor() as usize).min(path.len() - 2);
                let a = u - k as f64;
                return path[k]
                    .iter()
                    .zip(path[k + 1])
                    .map(|(p, q)| p + a * (q - p))
                    .collect();
            }
            t -= s.duration_s;
            from = &s.target;
        }
        from.clone()
    }
}

struct Builder<'a> {
    e: &'a Embodiment,
    noise: DemoNoise,
    rng: &'a mut ChaCha8Rng,
    q: Vec<f64>,
    script: Script,
}

impl<'a> Builder<'a> {
    fn new(e: &'a Embodiment, start: Vec<f64>, noise: DemoNoise, rng: &'a mut ChaCha8Rng) -> Self {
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

    fn jitter_duration(&mut self, nominal_s: f64) -> f64 {
        let n: f64 = Normal::new(0.0, self.noise.timing_sigma().max(1e-9))
            .expect("sigma is positive")
            .sample(self.rng);
        (nominal_s * (1.0 + n)).max(0.4 * nominal_s)
    }

    fn jitter_position(&mut self, p: DVec3) -> DVec3 {
        let normal = Normal::new(0.0, self.noise.position_sigma_m().max(1e-9)).expect("positive");
        p + DVec3::new(
            normal.sample(self.rng),
            normal.sample(self.rng),
            normal.sample(self.rng) * 0.5,
        )
    }

    /// A horizontal miss offset with the noise model's probability.
    fn maybe_miss(&mut self) -> DVec3 {
        if self.rng.random_bool(self.noise.miss_probability()) {
            let a = self.rng.random_range(0.0..std::f64::consts::TAU);
            DVec3::new(a.cos(), a.sin(), 0.0) * DemoNoise::MISS_OFFSET_M
        } else {
            DVec3::ZERO
        }
    }

    fn push_segment(&mut self, duration_s: f64) {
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

    fn set_arm(&mut self, arm: usize, target: &DMat4) -> Result<(), String> {
        // From the current pose first; from the arm's ready pose if that fails
        // (after a fumble the arm can sit where the solver gets stuck).
        let mut ready = self.q.clone();
        let o = self.e.arm_offset(arm);
        let centre = &self.e.arms[arm].collection_centre_rad;
        ready[o..o + centre.len()].copy_from_slice(centre);
        let q = solve_tcp(self.e, arm, target, &self.q)
            .or_else(|| solve_tcp(self.e, arm, target, &ready))
            .ok_or_else(|| {
                format!(
                    "no inverse kinematics solution for the {} arm at {:?}",
                    self.e.arms[arm].name,
                    origin(target)
                )
            })?;
        self.q[o..o + q.len()].copy_from_slice(&q);
        Ok(())
    }

    fn move_tcp(&mut self, arm: usize, target: DMat4, duration_s: f64) -> Result<(), String> {
        self.move_straight(&[(arm, target)], duration_s)
    }

    fn move_both(&mut self, targets: [DMat4; 2], duration_s: f64) -> Result<(), String> {
        self.move_straight(&[(0, targets[0]), (1, targets[1])], duration_s)
    }

    /// Moves each named arm's tool in a straight line (and its orientation
    /// by the shortest rotation) to its target, all arms together.
    fn move_straight(&mut self, targets: &[(usize, DMat4)], duration_s: f64) -> Result<(), String> {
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
    fn set_gripper(&mut self, arm: usize, closed: bool) -> bool {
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

    fn gripper(&mut self, arm: usize, closed: bool, duration_s: f64) {
        self.set_gripper(arm, closed);
        self.push_segment(duration_s);
    }

    fn tcp_yaw(&self, arm: usize) -> f64 {
        let y = self.e.tcp(arm, &self.q).y_axis;
        y.y.atan2(y.x)
    }
}

/// The arm that should handle an object at lateral position `y_m`: the one
/// whose base is on the same side.
pub fn arm_for(e: &Embodiment, y_m: f64) -> usize {
    (0..e.arms.len())
        .min_by(|a, b| {
            let da = (origin(&e.arms[*a].world_from_base).y - y_m).abs();
            let db = (origin(&e.arms[*b].world_from_base).y - y_m).abs();
            da.total_cmp(&db)
        })
        .unwrap_or(0)
}

/// A demonstration of `step` starting from `scene`.
pub fn demonstrate(
    e: &Embodiment,
    scene: &SceneState,
    step: Step,
    noise: DemoNoise,
    rng: &mut ChaCha8Rng,
) -> Result<Script, String> {
    let mut b = Builder::new(e, scene.commanded(e), noise, rng);
    let object = |name: &str| {
        scene
            .object(name)
            .ok_or_else(|| format!("the scene has no {name}"))
    };
    match step {
        Step::GraspCube => {
            let cube = object("cube")?;
            let arm = arm_for(e, cube.position_m.y);
            let (_, _, cube_yaw) = cube.rotation.to_euler(glam::EulerRot::XYZ);
            let yaw = nearest_quarter_turn(cube_yaw, b.tcp_yaw(arm));
            let miss = b.maybe_miss();
            let at = b.jitter_position(cube.position_m + miss);
            if scene.gripper_closed[arm] {
                b.gripper(arm, false, 0.5);
            }
            b.move_tcp(arm, tcp_pointing_down(at + DVec3::Z * 0.12, yaw), 1.4)?;
            b.move_tcp(arm, tcp_pointing_down(at, yaw), 1.0)?;
            b.gripper(arm, true, 0.6);
        }
        Step::LiftCube => {
            let cube = object("cube")?;
            let arm = arm_for(e, cube.position_m.y);
            let mut up = e.tcp(arm, &b.q);
            let p = origin(&up);
            let goal = DVec3::new(p.x.clamp(0.25, 0.38), p.y, CUBE_HALF_M + 0.17);
            up.w_axis = b.jitter_position(goal).extend(1.0);
            b.move_tcp(arm, up, 1.2)?;
            b.push_segment(0.3);
        }
        Step::PushCubeToZone => {
            let cube = object("cube")?;
            let zone = scene.zone.ok_or("the scene has no target zone")?;
            let arm = arm_for(e, cube.position_m.y);
            let c = cube.position_m;
            let goal = zone.centre_m.extend(c.z);
            let dir = (goal - c).normalize_or(DVec3::X);
            // Finger travel along the push: the closed fingers meet the cube with
            // the full width of their pads.
            let yaw = nearest_quarter_turn(dir.y.atan2(dir.x), b.tcp_yaw(arm));
            let behind = 0.02 + 0.035;
            let miss = b.maybe_miss() * 0.6;
            let start = b.jitter_position(c - dir * behind + miss);
            let end = b.jitter_position(goal - dir * (behind - 0.01) + miss);
            let tcp_height = 0.03;
            if !scene.gripper_closed[arm] {
                b.gripper(arm, true, 0.5);
            }
            let mut high = start;
            high.z = tcp_height + 0.10;
            b.move_tcp(arm, tcp_pointing_down(high, yaw), 1.3)?;
            let mut low = start;
            low.z = tcp_height;
            b.move_tcp(arm, tcp_pointing_down(low, yaw), 0.8)?;
            let mut through = end;
            through.z = tcp_height;
            b.move_tcp(arm, tcp_pointing_down(through, yaw), 1.6)?;
            // Back off before rising, so the fingers do not drag the cube up.
            let mut away = through - dir * 0.025;
            b.move_tcp(arm, tcp_pointing_down(away, yaw), 0.4)?;
            away.z += 0.10;
            b.move_tcp(arm, tcp_pointing_down(away, yaw), 0.7)?;
        }
        Step::GraspBall => {
            let ball = object("ball")?;
            let c = ball.position_m;
            // Closed fingers press the ball from the robot's left and right.
            let contact = BALL_RADIUS_M + e.arms[0].gripper.finger_width_m / 2.0 + 0.004;
            let miss = b.maybe_miss();
            let centre = b.jitter_position(c + miss * 0.7);
            let side = |s: f64, extra: f64, lift: f64| {
                let p = centre + DVec3::new(0.0, s * (contact + extra), lift);
                tcp_pointing_down(p, 0.0)
            };
            let left = b.set_gripper(0, true);
            let right = b.set_gripper(1, true);
            if left || right {
                b.push_segment(0.5);
            }
            b.move_both([side(1.0, 0.06, 0.10), side(-1.0, 0.06, 0.10)], 1.4)?;
            b.move_both([side(1.0, 0.06, 0.0), side(-1.0, 0.06, 0.0)], 0.9)?;
            b.move_both([side(1.0, 0.0, 0.0), side(-1.0, 0.0, 0.0)], 0.9)?;
            b.push_segment(0.3);
        }
        Step::LiftBall => {
            // Raise the grippers' midpoint, drawing it back over the middle
            // of the workspace, and keep each gripper's offset from it.
            let mut targets = [e.tcp(0, &b.q), e.tcp(1, &b.q)];
            let mid = (origin(&targets[0]) + origin(&targets[1])) / 2.0;
            let goal = DVec3::new(mid.x.clamp(0.28, 0.36), mid.y, BALL_RADIUS_M + 0.21);
            let shift = b.jitter_position(goal) - mid;
            for t in &mut targets {
                t.w_axis += shift.extend(0.0);
            }
            b.move_both(targets, 1.5)?;
            b.push_segment(0.3);
        }
    }
    Ok(b.script)
}
