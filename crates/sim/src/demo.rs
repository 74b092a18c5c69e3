//! Scripted demonstrations: motion primitives (move the tool, open or close
//! a gripper, wait) solved with inverse kinematics into a joint-space script,
//! with noise on targets and timing so imagined videos are imperfect the way
//! generated videos are.

use glam::{DMat4, DVec2, DVec3};
use pa_core::kinematics::origin;
use pa_core::Embodiment;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::ik::{solve_tcp, solve_with_restarts, tcp_pointing_down, IK_RESTARTS};
use crate::scene::{Button, Hold, SceneObject, SceneState, Shape, BUTTON_TRAVEL_M};
use crate::tasks::{
    body_centre_m, clearance_m, linked, nearest_half_turn, nearest_quarter_turn, put_in, Skill,
    Step, BOTH_LIFT_M, DIRT, ROPE, SINGLE_LIFT_M, TISSUE,
};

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

    /// A zero-mean normal sample of standard deviation `sigma` (floored, so
    /// a perfect demonstration still draws from the generator alike).
    fn normal(&mut self, sigma: f64) -> f64 {
        Normal::new(0.0, sigma.max(1e-9))
            .expect("sigma is positive")
            .sample(self.rng)
    }

    fn jitter_duration(&mut self, nominal_s: f64) -> f64 {
        let n = self.normal(self.noise.timing_sigma());
        (nominal_s * (1.0 + n)).max(0.4 * nominal_s)
    }

    fn jitter_position(&mut self, p: DVec3) -> DVec3 {
        let sigma = self.noise.position_sigma_m();
        p + DVec3::new(
            self.normal(sigma),
            self.normal(sigma),
            self.normal(sigma) * 0.5,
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
            .or_else(|| solve_with_restarts(self.e, arm, target, &ready, IK_RESTARTS))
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
    /// by the shortest rotation) to its target, all arms together. A parallel
    /// gripper is the same turned half a turn about its approach axis, so
    /// when a wrist with little range cannot follow a path, the same path
    /// with targets turned so is tried.
    fn move_straight(&mut self, targets: &[(usize, DMat4)], duration_s: f64) -> Result<(), String> {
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

    fn try_straight(&mut self, targets: &[(usize, DMat4)], duration_s: f64) -> Result<(), String> {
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
    fn move_through(&mut self, arm: usize, poses: &[DMat4], duration_s: f64) -> Result<(), String> {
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
    fn shift_tcp(&mut self, arm: usize, offset_m: DVec3, duration_s: f64) -> Result<(), String> {
        let mut t = self.e.tcp(arm, &self.q);
        t.w_axis += offset_m.extend(0.0);
        self.move_tcp(arm, t, duration_s)
    }

    fn tcp_yaw(&self, arm: usize) -> f64 {
        let y = self.e.tcp(arm, &self.q).y_axis;
        y.y.atan2(y.x)
    }
}

/// Where the first joint of `arm` (its shoulder) is with the robot at its
/// ready pose, metres: the side an arm works on (a humanoid's arms share
/// one base link).
fn shoulder_m(e: &Embodiment, arm: usize) -> DVec3 {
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
fn holding_arm(scene: &SceneState, object: usize) -> Option<usize> {
    single_hold(scene, object).map(|(arm, _)| arm)
}

/// Whether a cuboid is a bar: much longer than wide, held by one end.
fn bar_half_length_m(o: &SceneObject) -> Option<(f64, DVec3)> {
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
fn grasp_point(o: &SceneObject, base_m: DVec3) -> DVec3 {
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
fn grasp_yaw(o: &SceneObject, reference: f64) -> f64 {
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

/// Height of the tool point when one gripper grasps `o`: the object's
/// centre, or just below its top for a tall object (the palm stays clear),
/// never so low that the fingertips meet the table, metres.
fn grasp_height_m(o: &SceneObject) -> f64 {
    let top = o.position_m.z + o.half_height_m();
    // A thin object (a tissue) is pinched with the fingertips at the table.
    let lowest = 0.025_f64.min(top + 0.018);
    o.position_m.z.max(top - 0.02).max(lowest)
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
    // Steps on what is not one object: buttons, a whole rope or tissue.
    match (step.skill, step.object) {
        (Skill::PressBoth, _) => {
            press_buttons(&mut b, scene)?;
            return Ok(b.script);
        }
        (Skill::Straighten, ROPE) => {
            straighten_rope(&mut b, scene)?;
            return Ok(b.script);
        }
        (Skill::Fold, TISSUE) => {
            fold_tissue(&mut b, scene)?;
            return Ok(b.script);
        }
        _ => {}
    }
    let index = scene
        .object_index(step.object)
        .ok_or_else(|| format!("the scene has no {}", step.object))?;
    let obj = &scene.objects[index];
    match step.skill {
        // Buttons, ropes and tissues are not one object; handled above.
        Skill::PressBoth | Skill::Straighten | Skill::Fold => {
            return Err(format!(
                "the scene has no {} to {:?}",
                step.object, step.skill
            ));
        }
        Skill::Open => open_joint(&mut b, scene, index)?,
        Skill::PutIn => put_into(&mut b, scene, index)?,
        Skill::TakeOut => take_out(&mut b, scene, index)?,
        Skill::Grasp => {
            let arm = arm_for(e, obj.position_m.y);
            let yaw = grasp_yaw(obj, b.tcp_yaw(arm));
            let miss = b.maybe_miss();
            let p = grasp_point(obj, shoulder_m(e, arm));
            let at = b.jitter_position(DVec3::new(p.x, p.y, grasp_height_m(obj)) + miss);
            if scene.gripper_closed[arm] {
                b.gripper(arm, false, 0.5);
            }
            idle_arms_to_ready(&mut b, scene, arm);
            // From above; less far above a high handle, near the arm's reach.
            let approach = if at.z > 0.15 { 0.07 } else { 0.12 };
            b.move_tcp(arm, tcp_pointing_down(at + DVec3::Z * approach, yaw), 1.4)?;
            b.move_tcp(arm, tcp_pointing_down(at, yaw), 1.0)?;
            b.gripper(arm, true, 0.6);
        }
        Skill::Lift => {
            let arm = holding_arm(scene, index).unwrap_or_else(|| arm_for(e, obj.position_m.y));
            let mut up = e.tcp(arm, &b.q);
            let p = origin(&up);
            let clearance = clearance_m(scene, step.object);
            let rise = (SINGLE_LIFT_M + 0.07 - clearance).max(0.0);
            let goal = DVec3::new(p.x.clamp(0.25, 0.38), p.y, p.z + rise);
            up.w_axis = b.jitter_position(goal).extend(1.0);
            b.move_tcp(arm, up, 1.2)?;
            b.push_segment(0.3);
        }
        Skill::PushToZone => {
            let zone = scene.zone.ok_or("the scene has no target zone")?;
            let arm = arm_for(e, obj.position_m.y);
            let c = obj.position_m;
            let goal = zone.centre_m.extend(c.z);
            let dir = (goal - c).normalize_or(DVec3::X);
            // Finger travel along the push: the closed fingers meet the object
            // with the full width of their pads.
            let yaw = nearest_quarter_turn(dir.y.atan2(dir.x), b.tcp_yaw(arm));
            let behind = obj.shape.half_extent_along(obj.pose(), dir) + 0.035;
            let miss = b.maybe_miss() * 0.6;
            let start = b.jitter_position(c - dir * behind + miss);
            let end = b.jitter_position(goal - dir * (behind - 0.01) + miss);
            if !scene.gripper_closed[arm] {
                b.gripper(arm, true, 0.5);
            }
            push_along(&mut b, &[(arm, start, end)], dir, yaw)?;
        }
        Skill::PushBothToZone => {
            let zone = scene.zone.ok_or("the scene has no target zone")?;
            let c = obj.position_m;
            let goal = zone.centre_m.extend(c.z);
            let dir = (goal - c).normalize_or(DVec3::X);
            let across = DVec3::Z.cross(dir);
            let behind = obj.shape.half_extent_along(obj.pose(), dir) + 0.035;
            let miss = b.maybe_miss() * 0.6;
            let spread = 0.6 * obj.shape.half_width_y_m();
            let paths: Vec<(usize, DVec3, DVec3)> = (0..2)
                .map(|arm| {
                    let s = if shoulder_m(e, arm).y > c.y {
                        1.0
                    } else {
                        -1.0
                    };
                    let side = across * s * spread;
                    let start = b.jitter_position(c - dir * behind + side + miss);
                    let end = b.jitter_position(goal - dir * (behind - 0.01) + side + miss);
                    (arm, start, end)
                })
                .collect();
            let yaw = nearest_quarter_turn(dir.y.atan2(dir.x), b.tcp_yaw(0));
            let left = b.set_gripper(0, true);
            let right = b.set_gripper(1, true);
            if left || right {
                b.push_segment(0.5);
            }
            push_along(&mut b, &paths, dir, yaw)?;
        }
        Skill::GraspBoth => {
            let c = obj.position_m;
            // Closed fingers press the object from the robot's left and right.
            let contact =
                obj.shape.half_width_y_m() + e.arms[0].gripper.finger_width_m / 2.0 + 0.004;
            let height = match obj.shape {
                Shape::Ball { .. } => c.z,
                Shape::Cuboid { .. } | Shape::Cylinder { .. } => c.z.max(0.03),
            };
            let miss = b.maybe_miss();
            let centre = b.jitter_position(DVec3::new(c.x, c.y, height) + miss * 0.7);
            // Fingers travelling along x (either way round: the nearer to
            // each arm's present yaw, which matters for a wrist with little range).
            let yaws = [0, 1].map(|arm| nearest_half_turn(0.0, b.tcp_yaw(arm)));
            let side = |s: f64, extra: f64, lift: f64| {
                let p = centre + DVec3::new(0.0, s * (contact + extra), lift);
                tcp_pointing_down(p, yaws[if s > 0.0 { 0 } else { 1 }])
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
        Skill::LiftBoth => {
            // Raise the grippers' midpoint, drawing it back over the middle
            // of the workspace, and keep each gripper's offset from it.
            let mut targets = [e.tcp(0, &b.q), e.tcp(1, &b.q)];
            let mid = (origin(&targets[0]) + origin(&targets[1])) / 2.0;
            let clearance = clearance_m(scene, step.object);
            let rise = (BOTH_LIFT_M + 0.06 - clearance).max(0.0);
            let goal = DVec3::new(mid.x.clamp(0.28, 0.36), mid.y, mid.z + rise);
            let shift = b.jitter_position(goal) - mid;
            for t in &mut targets {
                t.w_axis += shift.extend(0.0);
            }
            b.move_both(targets, 1.5)?;
            b.push_segment(0.3);
        }
        Skill::Sweep => {
            let arm = holding_arm(scene, index)
                .ok_or_else(|| format!("no gripper holds the {}", step.object))?;
            let zone = scene.zone.ok_or("the scene has no dustpan")?;
            let dirt: Vec<DVec2> = scene
                .objects
                .iter()
                .filter(|o| DIRT.contains(&o.name.as_str()) && !zone.contains(o.position_m))
                .map(|o| o.position_m.truncate())
                .collect();
            if dirt.is_empty() {
                return Err("there is no dirt left outside the dustpan".into());
            }
            let centroid = dirt.iter().copied().sum::<DVec2>() / dirt.len() as f64;
            let dir = (zone.centre_m - centroid).normalize_or(DVec2::X);
            let behind = dirt
                .iter()
                .map(|p| (*p - centroid).dot(dir))
                .fold(f64::INFINITY, f64::min);
            // Turn the tool about the vertical so the brush's long side faces
            // the sweep; the held brush keeps its offset from the tool point,
            // its underside sliding just above the table.
            let long_axis = bar_half_length_m(obj).map_or(DVec3::Y, |(_, axis)| axis);
            let across = dir.perp();
            let mut turn = across.y.atan2(across.x) - long_axis.y.atan2(long_axis.x);
            turn = (turn + std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI)
                - std::f64::consts::FRAC_PI_2;
            let spin = DMat4::from_rotation_z(turn);
            let tcp = e.tcp(arm, &b.q);
            let brush_from_tcp = spin.transform_vector3(obj.position_m - origin(&tcp));
            let mut turned = obj.clone();
            turned.rotation = glam::DQuat::from_rotation_z(turn) * obj.rotation;
            let brush_z = obj.half_height_m() + 0.003;
            let half_depth = turned
                .shape
                .half_extent_along(turned.pose(), dir.extend(0.0));
            let tool_at = |c: DVec2, lift: f64| {
                let mut t = spin * tcp;
                t.w_axis = (c.extend(brush_z + lift) - brush_from_tcp).extend(1.0);
                t
            };
            let miss = b.maybe_miss().truncate() * 0.5;
            let start = centroid + dir * (behind - half_depth - 0.02) + miss;
            let end = zone.centre_m + dir * (zone.half_extents_m.x * 0.3 - half_depth) + miss;
            let start = b.jitter_position(start.extend(0.0)).truncate();
            let end = b.jitter_position(end.extend(0.0)).truncate();
            b.move_tcp(arm, tool_at(start, 0.08), 1.3)?;
            b.move_tcp(arm, tool_at(start, 0.0), 0.8)?;
            b.move_tcp(arm, tool_at(end, 0.0), 1.8)?;
            b.move_tcp(arm, tool_at(end - dir * 0.02, 0.0), 0.4)?;
            b.move_tcp(arm, tool_at(end - dir * 0.02, 0.08), 0.7)?;
        }
        Skill::Wipe => {
            let arm = holding_arm(scene, index)
                .ok_or_else(|| format!("no gripper holds the {}", step.object))?;
            let left = scene.stain.iter().filter(|c| !c.wiped);
            let (lo, hi) = left.fold(
                (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
                |(lo, hi), c| (lo.min(c.centre_m), hi.max(c.centre_m)),
            );
            if !lo.is_finite() {
                return Err("there is no liquid left to wipe".into());
            }
            // The tool point height that puts the held object's underside on
            // the table.
            let tcp = e.tcp(arm, &b.q);
            let below_tcp = origin(&tcp).z - obj.position_m.z;
            let press_z = 0.004 + obj.half_height_m() + below_tcp;
            let yaw = b.tcp_yaw(arm);
            let miss = b.maybe_miss() * 0.6;
            // Strokes across y, one per row of spots along x.
            let rows = (((hi.x - lo.x) / 0.03).ceil() as usize).max(1);
            let stroke = |b: &mut Builder<'_>, k: usize| -> Result<(), String> {
                let x = lo.x + (hi.x - lo.x) * k as f64 / rows as f64;
                let (from, to) = if k.is_multiple_of(2) {
                    (lo.y, hi.y)
                } else {
                    (hi.y, lo.y)
                };
                let at = |y: f64| DVec3::new(x, y, press_z) + miss;
                if k == 0 {
                    let start = b.jitter_position(at(from - 0.02) + DVec3::Z * 0.08);
                    b.move_tcp(arm, tcp_pointing_down(start, yaw), 1.3)?;
                    b.move_tcp(arm, tcp_pointing_down(at(from - 0.02), yaw), 0.8)?;
                } else {
                    b.move_tcp(arm, tcp_pointing_down(at(from), yaw), 0.4)?;
                }
                b.move_tcp(arm, tcp_pointing_down(at(to + 0.02), yaw), 0.9)?;
                Ok(())
            };
            for k in 0..=rows {
                stroke(&mut b, k)?;
            }
            let up = origin(&e.tcp(arm, &b.q)) + DVec3::Z * 0.08;
            b.move_tcp(arm, tcp_pointing_down(up, yaw), 0.7)?;
        }
        Skill::HandOver => {
            // The left arm gives, the right takes: each holds one end of the bar.
            let (giver, taker) = (0, 1);
            if holding_arm(scene, index) == Some(taker) && scene.held_by_arms(index) == 1 {
                // The right gripper picked it up itself: only raising is left.
                let mut up = e.tcp(taker, &b.q);
                up.w_axis = b.jitter_position(origin(&up) + DVec3::Z * 0.12).extend(1.0);
                b.move_tcp(taker, up, 1.0)?;
                b.push_segment(0.3);
                return Ok(b.script);
            }
            let object_in_tcp = scene
                .holds
                .iter()
                .find_map(|h| match h {
                    Hold::Single {
                        object,
                        arm,
                        object_in_tcp,
                    } if *object == index && *arm == giver => Some(*object_in_tcp),
                    _ => None,
                })
                .ok_or_else(|| {
                    format!(
                        "the {} gripper does not hold the {}",
                        e.arms[giver].name, step.object
                    )
                })?;
            // The giver brings the object's centre to the middle, raised.
            let mut giver_tcp = e.tcp(giver, &b.q);
            let meet = b.jitter_position(DVec3::new(0.32, 0.0, 0.16));
            let centre_from_tcp = giver_tcp.transform_vector3(object_in_tcp.w_axis.truncate());
            giver_tcp.w_axis = (meet - centre_from_tcp).extend(1.0);
            b.move_tcp(giver, giver_tcp, 1.4)?;
            // The taker closes on the other end from above.
            let object_at = e.tcp(giver, &b.q) * object_in_tcp;
            let handed = SceneObject {
                position_m: origin(&object_at),
                rotation: glam::DQuat::from_mat4(&object_at),
                ..obj.clone()
            };
            let yaw = grasp_yaw(&handed, b.tcp_yaw(taker));
            let miss = b.maybe_miss() * 0.5;
            let end = grasp_point(&handed, shoulder_m(e, taker));
            let take = b.jitter_position(DVec3::new(end.x, end.y, grasp_height_m(&handed)) + miss);
            if scene.gripper_closed[taker] {
                b.gripper(taker, false, 0.4);
            }
            b.move_tcp(taker, tcp_pointing_down(take + DVec3::Z * 0.10, yaw), 1.4)?;
            b.move_tcp(taker, tcp_pointing_down(take, yaw), 0.9)?;
            b.gripper(taker, true, 0.6);
            // The giver lets go and moves up, out of the way.
            b.gripper(giver, false, 0.5);
            let mut up = e.tcp(giver, &b.q);
            up.w_axis += DVec3::new(0.0, 0.04, 0.08).extend(0.0);
            b.move_tcp(giver, up, 0.8)?;
            b.push_segment(0.3);
        }
    }
    Ok(b.script)
}

/// Sends every arm but `arm` that holds nothing and was left out in the
/// workspace back to its ready pose first, out of the way.
fn idle_arms_to_ready(b: &mut Builder<'_>, scene: &SceneState, arm: usize) {
    for other in (0..b.e.arms.len()).filter(|o| *o != arm) {
        if !scene.holds.iter().any(|h| h.involves(other)) && b.away_from_ready(other) {
            b.arm_to_ready(other, 1.2);
        }
    }
}

/// The arm that holds `object` alone, and the object's pose in its tool frame.
fn single_hold(scene: &SceneState, object: usize) -> Option<(usize, DMat4)> {
    scene.holds.iter().find_map(|h| match h {
        Hold::Single {
            object: o,
            arm,
            object_in_tcp,
        } if *o == object => Some((*arm, *object_in_tcp)),
        _ => None,
    })
}

/// Pulls the held handle of a drawer, door or lid along its joint to near
/// the open end of its range, lets go and backs off.
fn open_joint(b: &mut Builder<'_>, scene: &SceneState, index: usize) -> Result<(), String> {
    let e = b.e;
    let o = &scene.objects[index];
    let joint = o
        .joint
        .ok_or_else(|| format!("the {} moves on no joint", o.name))?;
    let (arm, object_in_tcp) = single_hold(scene, index)
        .ok_or_else(|| format!("no gripper holds the {}'s handle", o.name))?;
    let parent = scene.objects[joint.parent].pose();
    let grasped_in_self = object_in_tcp.inverse().transform_point3(DVec3::ZERO);
    let point_at = |c: f64| {
        parent.transform_point3(joint.child_in_parent(c).transform_point3(grasped_in_self))
    };
    let now = scene.joint_coordinate(index);
    let range = joint.limits[1] - joint.limits[0];
    // A good pull ends near the far end of the range; a poor one falls short.
    let goal = joint.limits[1] - range * (0.05 + b.normal(0.06 * b.noise.level).abs());
    let tcp = e.tcp(arm, &b.q);
    let offset = origin(&tcp) - point_at(now);
    let path_m = (point_at(goal) - point_at(now))
        .length()
        .max(range.abs() * 0.1);
    let n = ((path_m / STRAIGHT_STEP_M).ceil() as usize).clamp(2, 60);
    let poses: Vec<DMat4> = (1..=n)
        .map(|k| {
            let c = now + (goal - now) * k as f64 / n as f64;
            let mut t = tcp;
            t.w_axis = (point_at(c) + offset).extend(1.0);
            t
        })
        .collect();
    b.move_through(arm, &poses, 2.2)?;
    b.gripper(arm, false, 0.5);
    b.shift_tcp(arm, DVec3::new(-0.04, 0.0, 0.05), 0.7)?;
    Ok(())
}

/// Carries the held object above the container, lowers it in and lets go
/// (or, when it is already in, only opens the grippers and rises).
fn put_into(b: &mut Builder<'_>, scene: &SceneState, container: usize) -> Result<(), String> {
    let e = b.e;
    let c = &scene.objects[container];
    let interior = c
        .interior
        .ok_or_else(|| format!("nothing can be put in the {}", c.name))?;
    // The object carried: held by one gripper, not a handle of furniture.
    let carried = scene.holds.iter().find_map(|h| match h {
        Hold::Single { object, arm, .. } if !scene.on_furniture(*object) => Some((*object, *arm)),
        _ => None,
    });
    let Some((held, arm)) = carried else {
        // Already in, or nothing carried: let go of everything and rise.
        let holding = let_go(b, scene, None, 0.5);
        if holding.is_empty() {
            return Err(format!(
                "no gripper holds anything to put in the {}",
                c.name
            ));
        }
        for a in holding {
            b.shift_tcp(a, DVec3::Z * 0.06, 0.6)?;
        }
        return Ok(());
    };
    let o = &scene.objects[held];
    idle_arms_to_ready(b, scene, arm);
    let pose = c.pose();
    let drop = pose.transform_point3(interior.drop_at_m);
    let rim = pose
        .transform_point3(interior.centre_m + DVec3::Z * interior.half_extents_m.z)
        .z;
    let tcp = e.tcp(arm, &b.q);
    // The tool point relative to the carried object's lowest point.
    let lowest = o.position_m - DVec3::Z * o.half_height_m();
    let from_lowest = origin(&tcp) - lowest;
    let travel = (rim + 0.03).max(lowest.z + 0.02);
    let miss = b.maybe_miss() * 0.4;
    let over = b.jitter_position(drop + miss);
    let at = |p: DVec3| {
        let mut t = tcp;
        t.w_axis = (p + from_lowest).extend(1.0);
        t
    };
    b.move_tcp(arm, at(DVec3::new(lowest.x, lowest.y, travel)), 0.8)?;
    b.move_tcp(arm, at(DVec3::new(over.x, over.y, travel)), 1.4)?;
    b.move_tcp(arm, at(DVec3::new(over.x, over.y, drop.z)), 1.0)?;
    b.gripper(arm, false, 0.5);
    b.move_tcp(arm, at(DVec3::new(over.x, over.y, travel + 0.03)), 0.8)?;
    // Whatever else is still held (a lid) is let go too.
    let_go(b, scene, Some(arm), 0.4);
    Ok(())
}

/// Opens every gripper that holds something in `scene`, but `except`'s,
/// over `duration_s` (nothing is added when none does); returns their arms.
fn let_go(
    b: &mut Builder<'_>,
    scene: &SceneState,
    except: Option<usize>,
    duration_s: f64,
) -> Vec<usize> {
    let arms: Vec<usize> = (0..b.e.arms.len())
        .filter(|a| Some(*a) != except && scene.holds.iter().any(|h| h.involves(*a)))
        .collect();
    if !arms.is_empty() {
        for a in &arms {
            b.set_gripper(*a, false);
        }
        b.push_segment(duration_s);
    }
    arms
}

/// Draws the held object straight out of the container it is in, toward
/// the robot, until it is clear, sets it down and lets go.
fn take_out(b: &mut Builder<'_>, scene: &SceneState, index: usize) -> Result<(), String> {
    let o = &scene.objects[index];
    let arm =
        holding_arm(scene, index).ok_or_else(|| format!("no gripper holds the {}", o.name))?;
    let inside = scene
        .objects
        .iter()
        .find(|c| put_in(scene, &o.name, &c.name));
    if let Some(c) = inside {
        let interior = c.interior.expect("a container has an interior");
        let pose = c.pose();
        let out = pose.transform_vector3(DVec3::NEG_X);
        let front = pose
            .transform_point3(interior.centre_m - DVec3::X * interior.half_extents_m.x)
            .dot(out);
        // Far enough that all of the object is past the opening.
        let centre = body_centre_m(o);
        let far_half = o
            .parts
            .iter()
            .map(|p| p.shape.half_extent_along(o.pose() * p.pose(), out))
            .fold(o.shape.half_extent_along(o.pose(), out), f64::max);
        let pull = front - centre.dot(out) + far_half + 0.02 + b.normal(0.01 * b.noise.level).abs();
        b.shift_tcp(arm, DVec3::Z * 0.015, 0.5)?;
        b.shift_tcp(arm, out * pull, 2.0)?;
        b.shift_tcp(arm, DVec3::Z * -0.01, 0.4)?;
    }
    b.gripper(arm, false, 0.5);
    b.shift_tcp(arm, DVec3::Z * 0.06, 0.6)?;
    Ok(())
}

/// The arm that holds the object called `name` alone, and the object's
/// position minus the tool point's.
fn end_held(b: &Builder<'_>, scene: &SceneState, name: &str) -> Result<(usize, DVec3), String> {
    let index = scene
        .object_index(name)
        .ok_or_else(|| format!("the scene has no {name}"))?;
    let arm = holding_arm(scene, index).ok_or_else(|| format!("no gripper holds the {name}"))?;
    Ok((
        arm,
        scene.objects[index].position_m - origin(&b.e.tcp(arm, &b.q)),
    ))
}

/// Moves two held objects together: each from where it is, raised by
/// `lift_m`, over to its goal and down onto it, then lets both go and
/// rises.
fn carry_pair(
    b: &mut Builder<'_>,
    scene: &SceneState,
    goals: [(&str, DVec3); 2],
    lift_m: f64,
    duration_s: f64,
) -> Result<(), String> {
    let e = b.e;
    let held = [
        end_held(b, scene, goals[0].0)?,
        end_held(b, scene, goals[1].0)?,
    ];
    if held[0].0 == held[1].0 {
        return Err("one gripper holds both ends".into());
    }
    // The tools keep their orientations; only their points move.
    let tcps = [e.tcp(0, &b.q), e.tcp(1, &b.q)];
    let mut targets = [DVec3::ZERO; 2];
    for (k, (arm, object_from_tcp)) in held.iter().enumerate() {
        let goal = b.jitter_position(goals[k].1);
        targets[*arm] = goal - *object_from_tcp;
    }
    let pose = |tcps: &[DMat4; 2], arm: usize, p: DVec3| {
        let mut t = tcps[arm];
        t.w_axis = p.extend(1.0);
        t
    };
    let up = [0, 1].map(|a| pose(&tcps, a, origin(&tcps[a]) + DVec3::Z * lift_m));
    b.move_both(up, 0.7)?;
    let over = [0, 1].map(|a| pose(&tcps, a, targets[a] + DVec3::Z * lift_m));
    b.move_both(over, duration_s)?;
    let down = [0, 1].map(|a| pose(&tcps, a, targets[a]));
    b.move_both(down, 0.7)?;
    b.set_gripper(0, false);
    b.set_gripper(1, false);
    b.push_segment(0.5);
    let rise = [0, 1].map(|a| pose(&tcps, a, targets[a] + DVec3::Z * 0.06));
    b.move_both(rise, 0.6)?;
    Ok(())
}

/// Pulls the held rope ends into their zones, the rope drawn nearly taut.
fn straighten_rope(b: &mut Builder<'_>, scene: &SceneState) -> Result<(), String> {
    let (head_zone, tail_zone) = scene
        .zone
        .zip(scene.second_zone)
        .ok_or("the scene has no zones for the rope's ends")?;
    let (h, t) = (head_zone.centre_m, tail_zone.centre_m);
    let dir = (h - t).normalize_or(DVec2::Y);
    // Ends no further apart than the rope lies when drawn straight.
    let slack =
        ((h - t).length() - linked::ROPE_PULLED_FRACTION * linked::ROPE_SPAN_M).max(0.0) / 2.0;
    let z = |name: &str| scene.object(name).map_or(0.015, |o| o.half_height_m()) + 0.004;
    let head = (h - dir * slack).extend(z(linked::ROPE_HEAD));
    let tail = (t + dir * slack).extend(z(linked::ROPE_TAIL));
    carry_pair(
        b,
        scene,
        [(linked::ROPE_HEAD, head), (linked::ROPE_TAIL, tail)],
        0.06,
        2.4,
    )
}

/// Lays the held near corners of the tissue onto its far corners.
fn fold_tissue(b: &mut Builder<'_>, scene: &SceneState) -> Result<(), String> {
    let far = |name: &str| {
        scene
            .object(name)
            .map(|o| o.position_m.truncate())
            .ok_or_else(|| format!("the scene has no {name}"))
    };
    let (left, right) = (
        far(linked::TISSUE_FAR_LEFT)?,
        far(linked::TISSUE_FAR_RIGHT)?,
    );
    // Just short of the far corners, the fold laid a few millimetres above.
    let toward_robot = DVec2::new(-0.006, 0.0);
    carry_pair(
        b,
        scene,
        [
            (linked::TISSUE_LEFT, (left + toward_robot).extend(0.008)),
            (linked::TISSUE_RIGHT, (right + toward_robot).extend(0.008)),
        ],
        0.09,
        1.8,
    )
}

/// Both closed grippers press one target button each (the one on the
/// arm's side), together, and rise again.
fn press_buttons(b: &mut Builder<'_>, scene: &SceneState) -> Result<(), String> {
    let e = b.e;
    let mut targets: Vec<&Button> = scene.buttons.iter().filter(|t| t.target).collect();
    if targets.len() != 2 || e.arms.len() != 2 {
        return Err("pressing two buttons together needs two arms and two target buttons".into());
    }
    // The button further toward an arm's side goes to that arm.
    targets.sort_by(|p, q| q.centre_m.y.total_cmp(&p.centre_m.y));
    let left_first = shoulder_m(e, 0).y > shoulder_m(e, 1).y;
    if !left_first {
        targets.reverse();
    }
    // Fingertips a few millimetres into the cap's travel.
    let tip_below_tcp = e.arms[0].gripper.finger_length_m - e.arms[0].gripper.tcp_offset_m;
    let press_z = Button::rest_top_m() - 0.6 * BUTTON_TRAVEL_M + tip_below_tcp;
    let yaws = [b.tcp_yaw(0), b.tcp_yaw(1)];
    let mut at = [DVec3::ZERO; 2];
    for (arm, t) in targets.iter().enumerate() {
        let miss = b.maybe_miss() * 0.6;
        at[arm] = b.jitter_position(t.centre_m.extend(press_z) + miss);
    }
    let pose = |arm: usize, lift: f64| tcp_pointing_down(at[arm] + DVec3::Z * lift, yaws[arm]);
    let left = b.set_gripper(0, true);
    let right = b.set_gripper(1, true);
    if left || right {
        b.push_segment(0.5);
    }
    b.move_both([pose(0, 0.10), pose(1, 0.10)], 1.4)?;
    b.move_both([pose(0, 0.0), pose(1, 0.0)], 0.9)?;
    b.push_segment(0.4);
    b.move_both([pose(0, 0.10), pose(1, 0.10)], 0.8)?;
    Ok(())
}

/// Lowers each arm's closed gripper behind the object, pushes it from
/// `start` to `end` along `dir`, backs off and rises: all arms together.
fn push_along(
    b: &mut Builder<'_>,
    paths: &[(usize, DVec3, DVec3)],
    dir: DVec3,
    yaw: f64,
) -> Result<(), String> {
    let tcp_height = 0.03;
    let at = |p: DVec3, z: f64| tcp_pointing_down(DVec3::new(p.x, p.y, z), yaw);
    let poses = |f: &dyn Fn(DVec3, DVec3) -> DMat4| -> Vec<(usize, DMat4)> {
        paths.iter().map(|(a, s, e)| (*a, f(*s, *e))).collect()
    };
    b.move_straight(&poses(&|s, _| at(s, tcp_height + 0.10)), 1.3)?;
    b.move_straight(&poses(&|s, _| at(s, tcp_height)), 0.8)?;
    b.move_straight(&poses(&|_, e| at(e, tcp_height)), 1.6)?;
    // Back off before rising, so the fingers do not drag the object up.
    b.move_straight(&poses(&|_, e| at(e - dir * 0.025, tcp_height)), 0.4)?;
    b.move_straight(&poses(&|_, e| at(e - dir * 0.025, tcp_height + 0.10)), 0.7)?;
    Ok(())
}
