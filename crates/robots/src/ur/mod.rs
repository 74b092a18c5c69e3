//! Universal Robots arms over their own interfaces: RTDE (port 30004) streams
//! the joint state and carries joint targets into input registers; a
//! URScript follower sent on the secondary interface (port 30002) servoes
//! to them and stops the arm when they stop arriving. Two arms are two
//! controllers, two connections.

mod arm;
mod follow;
pub mod rtde;
pub mod script;
mod settings;

use pa_core::{
    Cancel, Embodiment, ExecutionMonitor, ExecutionReport, JointState, MonitoredJoint, Observation,
    Robot, RobotFailure, Trajectory,
};

use crate::camera::Cameras;
use crate::gripper::robotiq::Robotiq;
use crate::gripper::{GripperLink, GripperRun};
use crate::safety::{refusal_of_columns, FIRST_USE_SPEED_SCALE};
use crate::stream;
use crate::RobotError;
use script::{FollowerSettings, PERIOD_S};

pub use arm::{
    robot_mode_name, runtime_state_name, safety_mode_name, ArmState, UrArm, UrConnection,
    SCRIPT_PORT,
};
pub use follow::{follow, ArmMotion, Followed};
pub use settings::{UrArmSettings, UrSettings};

/// A robot of UR arms, one controller each, described by an embodiment whose
/// arms have six joints, each with a Robotiq gripper on its controller's
/// URCap or none (its opening targets are then dropped, with a note in the
/// execution report).
pub struct UrRobot {
    embodiment: Embodiment,
    arms: Vec<Option<UrArm>>,
    grippers: Vec<Option<GripperLink>>,
    connections: Vec<UrConnection>,
    cameras: Cameras,
    speed_scale: f64,
    cancel: Cancel,
    /// The joints a dry run reports (it never connects).
    dry_joints: Option<Vec<f64>>,
}

impl UrRobot {
    /// Connects to one controller per arm of `e`.
    pub fn connect(
        e: &Embodiment,
        connections: Vec<UrConnection>,
        cameras: Cameras,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        let mut robot = Self::new(e, connections, cameras, speed_scale, cancel)?;
        for (a, c) in robot.connections.iter().enumerate() {
            if let Some(why) = c.tolerances.problem() {
                return Err(RobotError::Config(format!("{}: {why}", c.host)));
            }
            let arm = UrArm::connect(c.clone(), &e.arms[a].name).map_err(|err| {
                RobotError::Connection(format!("the {} arm's controller: {err}", e.arms[a].name))
            })?;
            robot.arms[a] = Some(arm);
            if let Some(settings) = &c.robotiq {
                let device = Robotiq::connect(&c.host, settings.clone())
                    .and_then(|g| GripperLink::start(Box::new(g)))
                    .map_err(|err| {
                        RobotError::Connection(format!(
                            "the {} arm's gripper: {err}",
                            e.arms[a].name
                        ))
                    })?;
                robot.grippers[a] = Some(device);
            }
        }
        Ok(robot)
    }

    /// A dry run: checks every trajectory as a real run would and prints
    /// what would be sent, without a connection; the robot "is" at the
    /// embodiment's ready pose and "reaches" every accepted target.
    pub fn dry_run(
        e: &Embodiment,
        connections: Vec<UrConnection>,
        cameras: Cameras,
        speed_scale: f64,
    ) -> Result<Self, RobotError> {
        let mut robot = Self::new(e, connections, cameras, speed_scale, Cancel::new())?;
        robot.dry_joints = Some(e.ready_joints());
        Ok(robot)
    }

    fn new(
        e: &Embodiment,
        connections: Vec<UrConnection>,
        cameras: Cameras,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        if e.torso.is_some() || e.arms.iter().any(|a| a.joint_names.len() != 6) {
            return Err(RobotError::Config(format!(
                "{} is not a set of six-joint UR arms",
                e.name
            )));
        }
        if connections.len() != e.arms.len() {
            return Err(RobotError::Config(format!(
                "{} has {} arms; give one controller address per arm ({} given)",
                e.name,
                e.arms.len(),
                connections.len()
            )));
        }
        Ok(Self {
            embodiment: e.clone(),
            arms: connections.iter().map(|_| None).collect(),
            grippers: connections.iter().map(|_| None).collect(),
            connections,
            cameras,
            speed_scale,
            cancel,
            dry_joints: None,
        })
    }

    /// The speed scale a first run should use.
    pub fn first_use_speed_scale() -> f64 {
        FIRST_USE_SPEED_SCALE
    }

    fn joints(&mut self) -> Result<Vec<f64>, RobotError> {
        if let Some(q) = &self.dry_joints {
            return Ok(q.clone());
        }
        let mut q = self.embodiment.ready_joints();
        for (a, arm) in self.arms.iter_mut().enumerate() {
            let arm = arm
                .as_mut()
                .ok_or_else(|| RobotError::Connection("not connected".into()))?;
            let state = arm.fresh_state()?;
            let o = self.embodiment.arm_offset(a);
            q[o..o + 6].copy_from_slice(&state.actual_q);
        }
        for (a, g) in self.grippers.iter().enumerate() {
            if let Some((reading, _)) = g.as_ref().and_then(|g| g.latest().reading) {
                q[self.embodiment.gripper_index(a)] = reading.opening_m;
            }
        }
        Ok(q)
    }
}

impl Robot for UrRobot {
    fn name(&self) -> String {
        let hosts: Vec<&str> = self.connections.iter().map(|c| c.host.as_str()).collect();
        let dry = if self.dry_joints.is_some() {
            " (dry run)"
        } else {
            ""
        };
        format!("UR RTDE {}{dry}", hosts.join(", "))
    }

    fn joint_names(&self) -> Vec<String> {
        self.embodiment.joint_names()
    }

    fn observe(&mut self) -> pa_core::Result<Observation> {
        let positions = self.joints().map_err(pa_core::Error::from)?;
        let (image, cameras) = self.cameras.observe().map_err(pa_core::Error::from)?;
        Ok(Observation {
            image,
            joints: JointState {
                names: self.embodiment.joint_names(),
                positions,
            },
            cameras,
        })
    }

    fn execute(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let report = self.execute_motion(t);
        self.cameras.motion_ended();
        report
    }
}

impl UrRobot {
    /// Streams `t` to every arm and follows it to its end (the trait's
    /// `execute`).
    fn execute_motion(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let e = self.embodiment.clone();
        let measured = self.joints().map_err(pa_core::Error::from)?;
        // Refuse before anything moves: every arm's columns are checked
        // first, then the stream that would be sent, sample by sample.
        let limits = e.joint_limits();
        let arm_cols: Vec<Vec<usize>> = (0..e.arms.len())
            .map(|a| (e.arm_offset(a)..e.arm_offset(a) + 6).collect())
            .collect();
        for cols in &arm_cols {
            if let Some(why) = refusal_of_columns(t, cols, &limits, self.speed_scale, &measured) {
                return Err(pa_core::Error::robot(
                    RobotFailure::Refused,
                    format!("refused, nothing sent: {why}"),
                ));
            }
        }
        let all: Vec<usize> = arm_cols.iter().flatten().copied().collect();
        let all_limits: Vec<_> = all.iter().map(|&c| limits[c]).collect();
        let planned =
            stream::plan(t, &all, &all_limits, self.speed_scale, PERIOD_S).map_err(|why| {
                pa_core::Error::robot(
                    RobotFailure::Refused,
                    format!("refused, nothing sent: {why}"),
                )
            })?;
        let mut events: Vec<String> = (0..e.arms.len())
            .filter(|&a| self.grippers[a].is_none() && self.dry_joints.is_none())
            .map(|a| {
                format!(
                    "the {} arm has no gripper in the robot config; its opening targets were dropped",
                    e.arms[a].name
                )
            })
            .collect();
        if planned.slowed_by > 1.0 {
            events.push(format!(
                "slowed to {:.2} times the planned duration so that every 8 ms target keeps within {:.0}% of the limits",
                planned.slowed_by,
                self.speed_scale * 100.0
            ));
        }
        let names = e.joint_names();
        let motions: Vec<ArmMotion> = arm_cols
            .iter()
            .enumerate()
            .map(|(a, cols)| {
                let samples: Vec<Vec<f64>> = planned
                    .samples
                    .iter()
                    .map(|row| row[6 * a..6 * a + 6].to_vec())
                    .collect();
                let commanded = Trajectory {
                    joint_names: cols.iter().map(|&c| names[c].clone()).collect(),
                    times_s: (0..samples.len()).map(|k| k as f64 * PERIOD_S).collect(),
                    positions: samples,
                };
                let c = &self.connections[a];
                let joints = cols
                    .iter()
                    .enumerate()
                    .map(|(k, &col)| MonitoredJoint {
                        column: k,
                        name: names[col].clone(),
                        arm: e.arms[a].name.clone(),
                        source: format!("UR controller {}", c.host),
                        tolerance: c.tolerances.of(&names[col]),
                    })
                    .collect();
                let arm_limits: Vec<_> = cols.iter().map(|&col| limits[col]).collect();
                let slowest = arm_limits
                    .iter()
                    .map(|l| l.acceleration)
                    .fold(f64::INFINITY, f64::min);
                let per_joint = |f: &dyn Fn(&pa_core::JointLimits) -> f64| -> [f64; 6] {
                    std::array::from_fn(|k| f(&arm_limits[k]))
                };
                let scale = self.speed_scale;
                ArmMotion {
                    path: planned.path.clone(),
                    columns: 6 * a..6 * a + 6,
                    limits: arm_limits.clone(),
                    monitor: ExecutionMonitor::new(&commanded, joints, &c.tolerances),
                    follower: FollowerSettings {
                        stop_deceleration_rad_s2: (slowest * scale * 1e3).round() / 1e3,
                        velocity_limits_rad_s: per_joint(&|l| l.velocity * scale),
                        acceleration_limits_rad_s2: per_joint(&|l| l.acceleration * scale),
                        lower_rad: per_joint(&|l| l.lower),
                        upper_rad: per_joint(&|l| l.upper),
                        ..c.follower
                    },
                }
            })
            .collect();
        if self.dry_joints.is_some() {
            for (a, m) in motions.iter().enumerate() {
                let program = script::follower(&m.follower);
                tracing::info!(
                    "dry run, {}: would send the follower program ({} lines) and targets at {:.0} Hz for {:.2} s, from {:?} to {:?}",
                    self.connections[a].host,
                    program.lines().count(),
                    1.0 / PERIOD_S,
                    m.path.duration_s(),
                    m.target(0.0).0,
                    m.target(m.path.duration_s()).0
                );
            }
            events.push("dry run: nothing was sent".into());
            let end = t.positions.last().cloned().unwrap_or_default();
            self.dry_joints = Some(end);
            return Ok(ExecutionReport::completed(t.clone(), events));
        }
        let Some(mut arms) = self
            .arms
            .iter_mut()
            .map(|a| a.as_mut())
            .collect::<Option<Vec<&mut UrArm>>>()
        else {
            return Err(RobotError::Connection("not connected".into()).into());
        };
        // The grippers: each cycle the trajectory's opening at that time
        // (the motion may have been slowed), sent when its target changes.
        let connections = &self.connections;
        let mut grippers = GripperRun::new(&self.grippers, &e, t, planned.slowed_by, |a| {
            connections[a].gripper_tolerances
        });
        let mut openings: Vec<Vec<f64>> = Vec::new();
        let cameras = &self.cameras;
        let mut each_cycle = |time_s: f64| -> Result<(), pa_core::ExecutionFault> {
            grippers.cycle(time_s)?;
            crate::camera::watch(cameras, time_s)?;
            let mut row = measured.clone();
            grippers.fill(&mut row);
            openings.push(row);
            Ok(())
        };
        let mut followed = follow(&mut arms, &motions, &self.cancel, &mut each_cycle);
        // The arms hold; the grippers finish their last command.
        let end_s = followed.times_s.last().copied().unwrap_or(0.0);
        followed.fault = grippers.finish(followed.fault.take(), end_s, &self.cancel, &mut events);
        let executed_rows: Vec<Vec<f64>> = (0..followed.times_s.len())
            .map(|k| {
                let mut row = openings.get(k).cloned().unwrap_or_else(|| measured.clone());
                for (a, m) in followed.measured.iter().enumerate() {
                    let o = e.arm_offset(a);
                    row[o..o + 6].copy_from_slice(&m[k]);
                }
                row
            })
            .collect();
        events.push(format!("{} controller cycles", followed.times_s.len()));
        if let Some(skew) = followed.start_skew_s.filter(|_| e.arms.len() > 1) {
            events.push(format!(
                "the arms' first targets were written {:.2} ms apart",
                skew * 1e3
            ));
        }
        let executed = Trajectory {
            joint_names: e.joint_names(),
            times_s: followed.times_s,
            positions: executed_rows,
        };
        match followed.fault {
            None => Ok(ExecutionReport::completed(executed, events)),
            Some(mut fault) => {
                fault.message.push_str("; every arm was stopped");
                Err(ExecutionReport::failed(executed, events, fault))
            }
        }
    }
}
