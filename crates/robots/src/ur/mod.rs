//! Universal Robots arms over their own interfaces: RTDE (port 30004) streams
//! the joint state and carries joint targets into input registers; a
//! URScript follower sent on the secondary interface (port 30002) servoes
//! to them and stops the arm when they stop arriving. Two arms are two
//! controllers, two connections.

pub mod rtde;
pub mod script;

use std::io::Write;
use std::net::TcpStream;
use std::time::Duration;

use pa_core::{Cancel, Embodiment, ExecutionReport, JointState, Observation, Robot, Trajectory};

use crate::camera::ImageSource;
use crate::safety::{refusal_of_columns, FIRST_USE_SPEED_SCALE};
use crate::RobotError;
use rtde::{Recipe, RtdeClient};
use script::{FollowerSettings, PERIOD_S};

/// The secondary interface port, which takes URScript programs.
pub const SCRIPT_PORT: u16 = 30002;

/// Outputs read every cycle.
const OUTPUTS: [&str; 5] = [
    "timestamp",
    "actual_q",
    "target_q",
    "robot_mode",
    "safety_mode",
];

/// How long the last target is held before the follower is stopped:
/// `servoj` trails its targets by its look-ahead time, seconds.
pub const SETTLE_S: f64 = 0.25;

/// `safety_mode` values in which the arm may move (normal, reduced).
const SAFE_MODES: [f64; 2] = [1.0, 2.0];

/// How to reach one controller and how to drive it.
#[derive(Clone, Debug)]
pub struct UrConnection {
    /// Controller address.
    pub host: String,
    /// RTDE port (30004 on a real controller).
    pub rtde_port: u16,
    /// Secondary interface port (30002).
    pub script_port: u16,
    /// Longest wait for the controller before the stop path is taken.
    pub timeout: Duration,
    /// The follower program's settings.
    pub follower: FollowerSettings,
}

impl UrConnection {
    /// A controller at `host` on the standard ports.
    pub fn new(host: &str) -> Self {
        Self {
            host: host.to_string(),
            rtde_port: rtde::PORT,
            script_port: SCRIPT_PORT,
            timeout: Duration::from_millis(500),
            follower: FollowerSettings::default(),
        }
    }
}

/// One arm's controller, connected and streaming.
pub struct UrArm {
    connection: UrConnection,
    rtde: RtdeClient,
    outputs: Recipe,
    inputs: Recipe,
    counter: i32,
}

/// One cycle's state of an arm.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmState {
    /// Controller time, seconds.
    pub timestamp_s: f64,
    /// Measured joint positions, radians.
    pub actual_q: Vec<f64>,
    /// The controller's target, radians.
    pub target_q: Vec<f64>,
    /// `safety_mode` (1 normal, 2 reduced; others stop motion).
    pub safety_mode: f64,
}

impl UrArm {
    /// Connects: protocol version 2, output recipe at 125 Hz, the input
    /// recipe of the follower's registers. The output stream runs only while
    /// the driver reads it (a motion, or one fresh state): left running, the
    /// socket would fill with packages and the next read would be stale.
    pub fn connect(connection: UrConnection) -> Result<Self, RobotError> {
        let mut rtde =
            RtdeClient::connect(&connection.host, connection.rtde_port, connection.timeout)?;
        rtde.negotiate(2)?;
        let version = rtde.controller_version()?;
        tracing::info!("UR controller at {}: version {version:?}", connection.host);
        let outputs = rtde.setup_outputs(1.0 / PERIOD_S, &OUTPUTS)?;
        let b = connection.follower.register_base;
        let names: Vec<String> = (0..6)
            .map(|k| format!("input_double_register_{}", b + k))
            .chain(std::iter::once(format!("input_int_register_{b}")))
            .collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let inputs = rtde.setup_inputs(&names)?;
        Ok(Self {
            connection,
            rtde,
            outputs,
            inputs,
            counter: 0,
        })
    }

    /// The present state: the stream started, one package read, paused.
    pub fn fresh_state(&mut self) -> Result<ArmState, RobotError> {
        self.rtde.start()?;
        let state = self.state();
        self.rtde.pause()?;
        state
    }

    /// The next package's state (the stream must be running).
    fn state(&mut self) -> Result<ArmState, RobotError> {
        let f = self.rtde.read_outputs(&self.outputs)?;
        Ok(ArmState {
            timestamp_s: f[0][0],
            actual_q: f[1].clone(),
            target_q: f[2].clone(),
            safety_mode: f[4][0],
        })
    }

    fn write(&mut self, q: &[f64], counter: i32) -> Result<(), RobotError> {
        let mut values: Vec<Vec<f64>> = q.iter().map(|v| vec![*v]).collect();
        values.push(vec![counter as f64]);
        self.rtde.send_inputs(&self.inputs, &values)
    }

    /// Tells the follower to stop the arm (its `stopj`); best effort, as the
    /// connection may be what failed. The follower's watchdog stops the arm
    /// anyway when targets stop arriving.
    pub fn stop(&mut self) {
        let q = vec![0.0; 6];
        if let Err(e) = self.write(&q, -1) {
            tracing::warn!(
                "could not send the stop to {}: {e}; the follower's watchdog stops the arm",
                self.connection.host
            );
        }
        let _ = self.rtde.pause();
    }

    /// Sends the follower program, holding the arm where it is.
    fn start_follower(&mut self, hold: &[f64]) -> Result<(), RobotError> {
        self.counter = 0;
        self.write(hold, 0)?;
        let program = script::follower(&self.connection.follower);
        let addr = (self.connection.host.as_str(), self.connection.script_port);
        let mut s = TcpStream::connect(addr).map_err(|e| {
            RobotError::Connection(format!("script port {}:{}: {e}", addr.0, addr.1))
        })?;
        s.set_write_timeout(Some(self.connection.timeout))?;
        s.write_all(program.as_bytes())?;
        Ok(())
    }

    /// Checks one cycle's state: a safe mode and no stop request.
    fn cycle(&mut self, cancel: &Cancel) -> Result<ArmState, RobotError> {
        let state = self.state()?;
        if !SAFE_MODES.contains(&state.safety_mode) {
            return Err(RobotError::Stopped(format!(
                "the controller is in safety mode {} (protective or emergency stop)",
                state.safety_mode
            )));
        }
        if cancel.is_cancelled() {
            return Err(RobotError::Stopped("stopped by the user".into()));
        }
        Ok(state)
    }
}

/// Streams each arm's `targets` (one row of six per controller cycle, all
/// arms the same length) to its controller, all arms together, paced by the
/// controllers' output streams; returns each arm's measured positions per
/// cycle. Every arm is stopped when one controller stalls, leaves a safe
/// mode, or `cancel` is set.
pub fn follow(
    arms: &mut [&mut UrArm],
    targets: &[Vec<Vec<f64>>],
    cancel: &Cancel,
) -> Result<Vec<Vec<Vec<f64>>>, RobotError> {
    let run = |arms: &mut [&mut UrArm]| -> Result<Vec<Vec<Vec<f64>>>, RobotError> {
        for (arm, t) in arms.iter_mut().zip(targets) {
            let first = t
                .first()
                .ok_or_else(|| RobotError::Refused("no targets".into()))?;
            arm.rtde.start()?;
            arm.start_follower(first)?;
        }
        let cycles = targets.iter().map(Vec::len).min().unwrap_or(0);
        let mut measured = vec![Vec::with_capacity(cycles); arms.len()];
        let mut next: Vec<_> = targets.iter().map(|t| t.iter()).collect();
        for _ in 0..cycles {
            for ((arm, seen), rows) in arms.iter_mut().zip(&mut measured).zip(&mut next) {
                let state = arm.cycle(cancel)?;
                seen.push(state.actual_q);
                arm.counter += 1;
                let counter = arm.counter;
                arm.write(
                    rows.next().expect("every arm has `cycles` targets"),
                    counter,
                )?;
            }
        }
        Ok(measured)
    };
    let result = run(arms);
    // Done or failed, every follower ends, its arm holds still, and the
    // stream pauses.
    for arm in arms.iter_mut() {
        arm.stop();
    }
    result
}

/// The targets of one arm at every controller cycle of `t` (columns
/// `cols`), the last one held for [`SETTLE_S`].
fn resample(t: &Trajectory, cols: &[usize]) -> Vec<Vec<f64>> {
    let n = ((t.duration_s() + SETTLE_S) / PERIOD_S).ceil() as usize + 1;
    (0..n)
        .map(|k| {
            let row = t.sample((k as f64 * PERIOD_S).min(t.duration_s()));
            cols.iter().map(|&c| row[c]).collect()
        })
        .collect()
}

/// A robot of UR arms, one controller each, described by an embodiment whose
/// arms have six joints. Grippers are not driven (no gripper driver yet):
/// their columns are dropped, with a note in the execution report.
pub struct UrRobot {
    embodiment: Embodiment,
    arms: Vec<Option<UrArm>>,
    connections: Vec<UrConnection>,
    camera: ImageSource,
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
        camera: ImageSource,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        let mut robot = Self::new(e, connections, camera, speed_scale, cancel)?;
        for (a, c) in robot.connections.iter().enumerate() {
            robot.arms[a] = Some(UrArm::connect(c.clone())?);
        }
        Ok(robot)
    }

    /// A dry run: checks every trajectory as a real run would and prints
    /// what would be sent, without a connection; the robot "is" at the
    /// embodiment's ready pose and "reaches" every accepted target.
    pub fn dry_run(
        e: &Embodiment,
        connections: Vec<UrConnection>,
        camera: ImageSource,
        speed_scale: f64,
    ) -> Result<Self, RobotError> {
        let mut robot = Self::new(e, connections, camera, speed_scale, Cancel::new())?;
        robot.dry_joints = Some(e.ready_joints());
        Ok(robot)
    }

    fn new(
        e: &Embodiment,
        connections: Vec<UrConnection>,
        camera: ImageSource,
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
            connections,
            camera,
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
            let arm = arm.as_mut().expect("connected");
            let state = arm.fresh_state()?;
            let o = self.embodiment.arm_offset(a);
            q[o..o + 6].copy_from_slice(&state.actual_q);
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
        Ok(Observation {
            image: self.camera.frame().map_err(pa_core::Error::from)?,
            joints: JointState {
                names: self.embodiment.joint_names(),
                positions,
            },
        })
    }

    fn execute(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let e = self.embodiment.clone();
        let measured = self.joints().map_err(pa_core::Error::from)?;
        // Refuse before anything moves: every arm's columns are checked first.
        let limits = e.joint_limits();
        let mut plans = Vec::new();
        for a in 0..e.arms.len() {
            let o = e.arm_offset(a);
            let cols: Vec<usize> = (o..o + 6).collect();
            if let Some(why) = refusal_of_columns(t, &cols, &limits, self.speed_scale, &measured) {
                return Err(pa_core::Error::Robot(format!(
                    "refused, nothing sent: {why}"
                )));
            }
            plans.push(resample(t, &cols));
        }
        let mut events = vec![
            "grippers are not driven by the UR RTDE driver; their targets were dropped".to_string(),
        ];
        if self.dry_joints.is_some() {
            let program = script::follower(&self.connections[0].follower);
            for (a, targets) in plans.iter().enumerate() {
                tracing::info!(
                    "dry run, {}: would send the follower program ({} lines) and {} targets at {:.0} Hz, from {:?} to {:?}",
                    self.connections[a].host,
                    program.lines().count(),
                    targets.len(),
                    1.0 / PERIOD_S,
                    targets.first(),
                    targets.last()
                );
            }
            events.push("dry run: nothing was sent".into());
            let end = t.positions.last().cloned().unwrap_or_default();
            self.dry_joints = Some(end);
            return Ok(ExecutionReport {
                executed: t.clone(),
                events,
            });
        }
        let mut arms: Vec<&mut UrArm> = self
            .arms
            .iter_mut()
            .map(|a| a.as_mut().expect("connected"))
            .collect();
        let per_arm = follow(&mut arms, &plans, &self.cancel)
            .map_err(|err| pa_core::Error::Robot(err.to_string()))?;
        let cycles = per_arm.iter().map(Vec::len).min().unwrap_or(0);
        let times: Vec<f64> = (0..cycles).map(|k| k as f64 * PERIOD_S).collect();
        let executed_rows: Vec<Vec<f64>> = (0..cycles)
            .map(|k| {
                let mut row = measured.clone();
                for (a, m) in per_arm.iter().enumerate() {
                    let o = e.arm_offset(a);
                    row[o..o + 6].copy_from_slice(&m[k]);
                }
                row
            })
            .collect();
        events.push(format!("{} controller cycles", times.len()));
        Ok(ExecutionReport {
            executed: Trajectory {
                joint_names: e.joint_names(),
                times_s: times,
                positions: executed_rows,
            },
            events,
        })
    }
}
