//! Proof that the robot followed: what went wrong in an execution
//! ([`ExecutionFault`]) and the [`ExecutionMonitor`] every driver and the
//! simulated robot run along a motion. A robot that was sent a trajectory
//! has not executed it until its measured joints say so.

// A fault is returned once per execution, at its end: its size in the
// error slot costs nothing worth boxing it for.
#![allow(clippy::result_large_err)]

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use crate::Trajectory;

/// What kind of thing stopped an execution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// A measured joint left the path tolerance around its command.
    PathDeviation,
    /// A joint did not reach its last target within the settle time.
    GoalNotReached,
    /// The joint state stopped arriving (or arrived too old).
    StaleState,
    /// The controller is not running what was sent (a program ended, a
    /// controller inactive, the arm powered off or paused).
    ControllerNotRunning,
    /// The controller stopped for safety (protective or emergency stop).
    SafetyStop,
    /// The controller refused the motion.
    Rejected,
    /// The connection to the controller failed.
    ConnectionLost,
    /// The user stopped the motion.
    Cancelled,
    /// The real robot and its simulated twin ended apart.
    TwinMismatch,
    /// A gripper did not move when commanded, or stopped short of its
    /// target without holding anything (jammed, blocked, unpowered).
    GripperStalled,
    /// A gripper closed to its end on nothing: the grasp missed. It ends the
    /// attempt, not the run.
    GraspMissed,
    /// A camera stopped delivering frames (unplugged, stream ended or
    /// paused): the loop can no longer see what the robot does.
    CameraStalled,
}

impl FaultKind {
    /// A short lowercase name, as in records.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::PathDeviation => "path deviation",
            Self::GoalNotReached => "goal not reached",
            Self::StaleState => "stale state",
            Self::ControllerNotRunning => "controller not running",
            Self::SafetyStop => "safety stop",
            Self::Rejected => "rejected",
            Self::ConnectionLost => "connection lost",
            Self::Cancelled => "cancelled",
            Self::TwinMismatch => "twin mismatch",
            Self::GripperStalled => "gripper stalled",
            Self::GraspMissed => "grasp missed",
            Self::CameraStalled => "camera stalled",
        }
    }
}

/// Why an execution stopped before its end, and where: the arm, the host or
/// topic it was seen on, the joint and its commanded and measured values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExecutionFault {
    /// What happened.
    pub kind: FaultKind,
    /// The arm concerned (its embodiment name), when one is.
    pub arm: Option<String>,
    /// The controller's host, topic or device the fault was seen on.
    pub source: Option<String>,
    /// The joint concerned, when one is.
    pub joint: Option<String>,
    /// Its commanded position, radians.
    pub commanded_rad: Option<f64>,
    /// Its measured position, radians.
    pub measured_rad: Option<f64>,
    /// Seconds from the motion's start at which it was seen.
    pub at_s: Option<f64>,
    /// What happened, in words.
    pub message: String,
}

impl ExecutionFault {
    /// A fault of `kind` described by `message`, nothing else known yet.
    pub fn new(kind: FaultKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            arm: None,
            source: None,
            joint: None,
            commanded_rad: None,
            measured_rad: None,
            at_s: None,
            message: message.into(),
        }
    }

    /// The same, naming the arm.
    pub fn on_arm(mut self, arm: impl Into<String>) -> Self {
        self.arm = Some(arm.into());
        self
    }

    /// The same, naming the host, topic or device.
    pub fn seen_on(mut self, source: impl Into<String>) -> Self {
        self.source = Some(source.into());
        self
    }

    /// The same, at `at_s` seconds from the motion's start.
    pub fn at(mut self, at_s: f64) -> Self {
        self.at_s = Some(at_s);
        self
    }
}

impl fmt::Display for ExecutionFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.kind.as_str())?;
        if let Some(arm) = &self.arm {
            write!(f, " on the {arm} arm")?;
        }
        if let Some(source) = &self.source {
            write!(f, " ({source})")?;
        }
        if let Some(t) = self.at_s {
            write!(f, " at t = {t:.2} s")?;
        }
        write!(f, ": {}", self.message)?;
        if let (Some(j), Some(c), Some(m)) = (&self.joint, self.commanded_rad, self.measured_rad) {
            write!(f, " ({j}: commanded {c:.3} rad, measured {m:.3} rad)")?;
        }
        Ok(())
    }
}

/// How closely a joint must follow its command, radians.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointTolerance {
    /// Largest distance from the command along the motion, radians.
    pub path_rad: f64,
    /// Largest distance from the last target once settled, radians.
    pub goal_rad: f64,
}

/// The execution monitor's settings: per-joint tolerances (a default and
/// overrides by embodiment joint name) and the times they allow. In a
/// driver's settings file they are the `[tolerances]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// Largest distance from the command along the motion, radians.
    #[serde(default = "default_path")]
    pub path_rad: f64,
    /// Largest distance from the last target once settled, radians.
    #[serde(default = "default_goal")]
    pub goal_rad: f64,
    /// How far in time the measured joints may trail their command (a
    /// controller's look-ahead, the state's transport), seconds.
    #[serde(default = "default_lag")]
    pub lag_s: f64,
    /// Time after the motion's end for the joints to reach the goal, seconds.
    #[serde(default = "default_settle")]
    pub settle_s: f64,
    /// Per joint (embodiment names) where the defaults do not fit.
    #[serde(default)]
    pub joints: BTreeMap<String, JointTolerance>,
}

fn default_path() -> f64 {
    0.1
}
fn default_goal() -> f64 {
    0.03
}
fn default_lag() -> f64 {
    0.15
}
fn default_settle() -> f64 {
    0.5
}

impl Default for Tolerances {
    /// 0.1 rad along the path with 0.15 s of lag, 0.03 rad at the goal
    /// within 0.5 s: an arm that does not move is stopped within 0.2 s of
    /// its command leaving the tolerance.
    fn default() -> Self {
        Self {
            path_rad: default_path(),
            goal_rad: default_goal(),
            lag_s: default_lag(),
            settle_s: default_settle(),
            joints: BTreeMap::new(),
        }
    }
}

impl Tolerances {
    /// The tolerance of joint `name`.
    pub fn of(&self, name: &str) -> JointTolerance {
        self.joints.get(name).copied().unwrap_or(JointTolerance {
            path_rad: self.path_rad,
            goal_rad: self.goal_rad,
        })
    }

    /// Why these settings cannot be used, if they cannot.
    pub fn problem(&self) -> Option<String> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        for (what, v) in [
            ("path_rad", self.path_rad),
            ("goal_rad", self.goal_rad),
            ("settle_s", self.settle_s),
        ] {
            if !ok(v) {
                return Some(format!("tolerances.{what} must be above zero, got {v}"));
            }
        }
        if !(self.lag_s.is_finite() && self.lag_s >= 0.0) {
            return Some(format!(
                "tolerances.lag_s must be zero or more, got {}",
                self.lag_s
            ));
        }
        for (j, t) in &self.joints {
            if !ok(t.path_rad) || !ok(t.goal_rad) {
                return Some(format!(
                    "tolerances.joints.{j}: both tolerances must be above zero"
                ));
            }
        }
        None
    }
}

/// One monitored joint: its column in the commanded and measured rows,
/// the arm it belongs to and its tolerance.
#[derive(Clone, Debug)]
pub struct MonitoredJoint {
    /// Column in the trajectory.
    pub column: usize,
    /// Embodiment joint name.
    pub name: String,
    /// The arm (or torso) it belongs to.
    pub arm: String,
    /// Where its state comes from (a host, a topic).
    pub source: String,
    /// How closely it must follow.
    pub tolerance: JointTolerance,
}

/// Watches measured joints against a commanded trajectory: along the
/// motion each joint stays within its path tolerance of where it was
/// commanded at some instant of the last `lag_s`; after the end it reaches
/// its goal tolerance within `settle_s`. The first violation is a fault
/// naming the arm, the joint and both values.
#[derive(Clone, Debug)]
pub struct ExecutionMonitor {
    commanded: Trajectory,
    joints: Vec<MonitoredJoint>,
    lag_s: f64,
    settle_s: f64,
}

/// Time step at which the lag window is searched, seconds.
const LAG_STEP_S: f64 = 0.01;

impl ExecutionMonitor {
    /// A monitor of `joints` following `commanded` (its time from its first point).
    pub fn new(
        commanded: &Trajectory,
        joints: Vec<MonitoredJoint>,
        tolerances: &Tolerances,
    ) -> Self {
        let t0 = commanded.times_s.first().copied().unwrap_or(0.0);
        let mut commanded = commanded.clone();
        for t in &mut commanded.times_s {
            *t -= t0;
        }
        Self {
            commanded,
            joints,
            lag_s: tolerances.lag_s,
            settle_s: tolerances.settle_s,
        }
    }

    /// The commanded motion's length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.commanded.duration_s()
    }

    /// When the goal must be reached, seconds from the start.
    pub fn deadline_s(&self) -> f64 {
        self.duration_s() + self.settle_s
    }

    /// Checks a state measured at `t_s` seconds from the motion's start.
    pub fn check_path(&self, t_s: f64, measured: &[f64]) -> Result<(), ExecutionFault> {
        let from = (t_s - self.lag_s).max(0.0);
        let steps = ((t_s - from) / LAG_STEP_S).ceil().max(0.0) as usize;
        let window: Vec<Vec<f64>> = (0..=steps)
            .map(|k| {
                self.commanded
                    .sample((from + k as f64 * LAG_STEP_S).min(t_s))
            })
            .collect();
        for j in &self.joints {
            let Some(&q) = measured.get(j.column) else {
                continue;
            };
            let nearest = window
                .iter()
                .map(|row| row[j.column])
                .min_by(|a, b| (a - q).abs().total_cmp(&(b - q).abs()))
                .unwrap_or(q);
            if !q.is_finite() || (nearest - q).abs() > j.tolerance.path_rad {
                return Err(self.fault(
                    FaultKind::PathDeviation,
                    j,
                    nearest,
                    q,
                    t_s,
                    format!(
                        "the measured position left the path tolerance of {:.3} rad",
                        j.tolerance.path_rad
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Whether a state measured at `t_s` has every joint at its goal;
    /// past the deadline, a joint that is not is a fault.
    pub fn check_goal(&self, t_s: f64, measured: &[f64]) -> Result<bool, ExecutionFault> {
        let end = self.commanded.positions.last().cloned().unwrap_or_default();
        let missed = self.joints.iter().find(|j| {
            let q = measured.get(j.column).copied().unwrap_or(f64::NAN);
            let within = (end[j.column] - q).abs() <= j.tolerance.goal_rad;
            !within
        });
        match missed {
            None => Ok(true),
            Some(j) if t_s > self.deadline_s() => {
                let q = measured.get(j.column).copied().unwrap_or(f64::NAN);
                Err(self.fault(
                    FaultKind::GoalNotReached,
                    j,
                    end[j.column],
                    q,
                    t_s,
                    format!(
                        "not within {:.3} rad of the last target {:.2} s after the motion's end",
                        j.tolerance.goal_rad, self.settle_s
                    ),
                ))
            }
            Some(_) => Ok(false),
        }
    }

    /// Checks a state measured at `t_s`: the path during the motion, the
    /// goal after it. Returns whether the execution is complete (the goal
    /// reached after the motion's end).
    pub fn check(&self, t_s: f64, measured: &[f64]) -> Result<bool, ExecutionFault> {
        self.check_path(t_s, measured)?;
        if t_s < self.duration_s() {
            return Ok(false);
        }
        self.check_goal(t_s, measured)
    }

    /// A stale-state fault if the newest state is `age_s` old at `t_s`,
    /// more than `limit_s`.
    pub fn check_fresh(
        &self,
        t_s: f64,
        age_s: f64,
        limit_s: f64,
        source: &str,
    ) -> Result<(), ExecutionFault> {
        if age_s > limit_s {
            return Err(ExecutionFault::new(
                FaultKind::StaleState,
                format!("no joint state for {age_s:.2} s (at most {limit_s:.2} s allowed)"),
            )
            .seen_on(source)
            .at(t_s));
        }
        Ok(())
    }

    fn fault(
        &self,
        kind: FaultKind,
        j: &MonitoredJoint,
        commanded: f64,
        measured: f64,
        t_s: f64,
        message: String,
    ) -> ExecutionFault {
        ExecutionFault {
            kind,
            arm: Some(j.arm.clone()),
            source: Some(j.source.clone()),
            joint: Some(j.name.clone()),
            commanded_rad: Some(commanded),
            measured_rad: Some(measured),
            at_s: Some(t_s),
            message,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Trajectory {
        // One joint from 0 to 1 rad in 2 s, linearly; a second held at 0.
        Trajectory {
            joint_names: vec!["a".into(), "b".into()],
            times_s: vec![0.0, 2.0],
            positions: vec![vec![0.0, 0.0], vec![1.0, 0.0]],
        }
    }

    fn monitor() -> ExecutionMonitor {
        let joints = (0..2)
            .map(|c| MonitoredJoint {
                column: c,
                name: ["a", "b"][c].into(),
                arm: "left".into(),
                source: "10.0.0.2".into(),
                tolerance: JointTolerance {
                    path_rad: 0.1,
                    goal_rad: 0.02,
                },
            })
            .collect();
        ExecutionMonitor::new(&ramp(), joints, &Tolerances::default())
    }

    #[test]
    fn a_follower_passes_and_a_lagging_one_within_the_lag_too() {
        let m = monitor();
        for k in 0..=25 {
            let t = k as f64 * 0.1;
            let q = (t / 2.0).min(1.0);
            assert_eq!(m.check(t, &[q, 0.0]).unwrap(), t >= 2.0);
            // 0.1 s behind, 0.05 rad: within the lag whatever the tolerance.
            let behind = ((t - 0.1).max(0.0) / 2.0).min(1.0);
            m.check_path(t, &[behind, 0.0]).unwrap();
        }
    }

    #[test]
    fn an_arm_that_does_not_move_is_named_with_its_joint_and_values() {
        let m = monitor();
        // The command leaves 0.1 rad at 0.2 s; with 0.15 s of lag the fault
        // is seen at 0.36 s.
        let first = (0..100)
            .map(|k| k as f64 * 0.01)
            .find(|t| m.check(*t, &[0.0, 0.0]).is_err())
            .unwrap();
        assert!((0.34..=0.38).contains(&first), "{first}");
        let f = m.check(0.5, &[0.0, 0.0]).unwrap_err();
        assert_eq!(f.kind, FaultKind::PathDeviation);
        assert_eq!(f.joint.as_deref(), Some("a"));
        let text = f.to_string();
        assert!(
            text.contains("left arm") && text.contains("10.0.0.2"),
            "{text}"
        );
        assert!(
            text.contains("commanded 0.175") && text.contains("measured 0.000"),
            "{text}"
        );
    }

    #[test]
    fn the_goal_must_be_reached_within_the_settle_time() {
        let m = monitor();
        assert!(!m.check(2.2, &[0.95, 0.0]).unwrap());
        let f = m.check(2.6, &[0.95, 0.0]).unwrap_err();
        assert_eq!(f.kind, FaultKind::GoalNotReached);
        assert!(m.check(2.6, &[0.99, 0.0]).unwrap());
        // A NaN is never within tolerance.
        assert!(m.check(1.0, &[f64::NAN, 0.0]).is_err());
    }

    #[test]
    fn stale_states_and_bad_settings_are_named() {
        let m = monitor();
        m.check_fresh(1.0, 0.05, 0.1, "/joint_states").unwrap();
        let f = m.check_fresh(1.0, 0.3, 0.1, "/joint_states").unwrap_err();
        assert_eq!(f.kind, FaultKind::StaleState);
        assert!(f.to_string().contains("/joint_states"));
        let mut t = Tolerances::default();
        assert_eq!(t.problem(), None);
        t.goal_rad = 0.0;
        assert!(t.problem().unwrap().contains("goal_rad"));
        let parsed: Tolerances =
            toml::from_str("path_rad = 0.2\n[joints.a]\npath_rad = 0.5\ngoal_rad = 0.1\n").unwrap();
        assert_eq!(parsed.of("a").path_rad, 0.5);
        assert_eq!(parsed.of("b").path_rad, 0.2);
    }
}
