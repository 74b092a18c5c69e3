//! Universal Robots arms over their own interfaces: RTDE (port 30004) streams
//! the joint state and carries joint targets into input registers; a
//! URScript follower sent on the secondary interface (port 30002) servoes
//! to them and stops the arm when they stop arriving. Two arms are two
//! controllers, two connections.

pub mod rtde;
pub mod script;

use std::collections::VecDeque;
use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use pa_core::{
    Cancel, Embodiment, ExecutionFault, ExecutionMonitor, ExecutionReport, FaultKind, JointState,
    MonitoredJoint, Observation, Robot, Tolerances, Trajectory,
};

use crate::camera::ImageSource;
use crate::safety::{refusal_of_columns, FIRST_USE_SPEED_SCALE};
use crate::stream;
use crate::RobotError;
use rtde::{Recipe, RtdeClient};
use script::{FollowerSettings, PERIOD_S};

/// The secondary interface port, which takes URScript programs.
pub const SCRIPT_PORT: u16 = 30002;

/// Outputs read every cycle (the follower's echo register and, where the
/// controller has it, `safety_status` follow).
const OUTPUTS: [&str; 6] = [
    "timestamp",
    "actual_q",
    "target_q",
    "robot_mode",
    "safety_mode",
    "runtime_state",
];

/// `robot_mode` in which the arm moves.
const ROBOT_MODE_RUNNING: i32 = 7;
/// `runtime_state` while a program plays.
const RUNTIME_PLAYING: u32 = 2;
/// `safety_mode` and `safety_status` values in which the arm may move (normal, reduced).
const SAFE_MODES: [i32; 2] = [1, 2];

/// How to reach one controller and how to drive it.
#[derive(Clone, Debug)]
pub struct UrConnection {
    /// Controller address.
    pub host: String,
    /// RTDE port (30004 on a real controller).
    pub rtde_port: u16,
    /// Secondary interface port (30002).
    pub script_port: u16,
    /// Longest wait for the controller while connecting and reading a state.
    pub timeout: Duration,
    /// Longest gap in the 125 Hz stream during a motion before the stop path
    /// (the follower's own watchdog stops the arm after 96 ms).
    pub stall_timeout: Duration,
    /// Longest wait for the follower program to run after it was sent.
    pub program_start_timeout: Duration,
    /// Longest a counter sent may go unechoed by the follower before the
    /// stop path. Judged by the time since it was sent, not by how many
    /// cycles were read since: a client that was late reads a burst of
    /// buffered cycles whose echoes all predate its newest writes.
    pub echo_timeout: Duration,
    /// The follower program's settings.
    pub follower: FollowerSettings,
    /// How closely the arm must follow.
    pub tolerances: Tolerances,
}

impl UrConnection {
    /// A controller at `host` on the standard ports.
    pub fn new(host: &str) -> Self {
        Self {
            host: host.to_string(),
            rtde_port: rtde::PORT,
            script_port: SCRIPT_PORT,
            timeout: Duration::from_millis(500),
            stall_timeout: Duration::from_millis(100),
            program_start_timeout: Duration::from_secs(1),
            echo_timeout: Duration::from_millis(100),
            follower: FollowerSettings::default(),
            tolerances: Tolerances::default(),
        }
    }
}

/// One arm's controller, connected and streaming.
pub struct UrArm {
    connection: UrConnection,
    /// The embodiment's name of the arm, named in every fault.
    arm: String,
    rtde: RtdeClient,
    outputs: Recipe,
    inputs: Recipe,
    has_safety_status: bool,
    /// The last counter written (or seen echoed).
    counter: i32,
    /// The last target written.
    last_target: Option<Vec<f64>>,
    /// Counters written during a motion and not yet echoed, with when.
    unechoed: VecDeque<(i32, Instant)>,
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
    /// `robot_mode` (7 running; 3 power off, 5 idle, ...).
    pub robot_mode: i32,
    /// `safety_mode` (1 normal, 2 reduced; others stop motion).
    pub safety_mode: i32,
    /// `safety_status`, where the controller has it.
    pub safety_status: Option<i32>,
    /// `runtime_state` (2 playing; 1 stopped, 4 paused, ...).
    pub runtime_state: u32,
    /// The counter the follower program last echoed.
    pub echo: i32,
}

/// `robot_mode` in words.
pub fn robot_mode_name(mode: i32) -> &'static str {
    match mode {
        -1 => "no controller",
        0 => "disconnected",
        1 => "confirm safety",
        2 => "booting",
        3 => "power off",
        4 => "power on",
        5 => "idle (brakes engaged)",
        6 => "backdrive",
        7 => "running",
        8 => "updating firmware",
        _ => "unknown",
    }
}

/// `safety_mode` or `safety_status` in words.
pub fn safety_mode_name(mode: i32) -> &'static str {
    match mode {
        1 => "normal",
        2 => "reduced",
        3 => "protective stop",
        4 => "recovery",
        5 => "safeguard stop",
        6 => "system emergency stop",
        7 => "robot emergency stop",
        8 => "violation",
        9 => "fault",
        10 => "automatic mode safeguard stop",
        11 => "three-position enabling stop",
        _ => "unknown",
    }
}

/// `runtime_state` in words.
pub fn runtime_state_name(state: u32) -> &'static str {
    match state {
        0 => "stopping",
        1 => "stopped",
        2 => "playing",
        3 => "pausing",
        4 => "paused",
        5 => "resuming",
        _ => "unknown",
    }
}

impl ArmState {
    /// Why the arm cannot move now: not running, or stopped for safety.
    pub fn blocker(&self) -> Option<(FaultKind, String)> {
        for mode in std::iter::once(self.safety_mode).chain(self.safety_status) {
            if !SAFE_MODES.contains(&mode) {
                return Some((
                    FaultKind::SafetyStop,
                    format!(
                        "the controller is in safety mode {mode} ({})",
                        safety_mode_name(mode)
                    ),
                ));
            }
        }
        if self.robot_mode != ROBOT_MODE_RUNNING {
            return Some((
                FaultKind::ControllerNotRunning,
                format!(
                    "the arm is in robot mode {} ({}), not running: power it on and release the brakes",
                    self.robot_mode,
                    robot_mode_name(self.robot_mode)
                ),
            ));
        }
        None
    }
}

impl UrArm {
    /// Connects: protocol version 2, output recipe at 125 Hz, the input
    /// recipe of the follower's registers. The output stream runs only while
    /// the driver reads it (a motion, or one fresh state): left running, the
    /// socket would fill with packages and the next read would be stale.
    pub fn connect(connection: UrConnection, arm: &str) -> Result<Self, RobotError> {
        let host = connection.host.clone();
        let mut rtde =
            RtdeClient::connect(&connection.host, connection.rtde_port, connection.timeout)?;
        rtde.negotiate(2)?;
        let version = rtde.controller_version()?;
        tracing::info!("UR controller at {host}: version {version:?}");
        let b = connection.follower.register_base;
        let echo = format!("output_int_register_{b}");
        let mut names: Vec<&str> = OUTPUTS.to_vec();
        names.push(&echo);
        names.push("safety_status");
        // Older controllers lack safety_status: then safety_mode alone.
        let (outputs, has_safety_status) = match rtde.setup_outputs(1.0 / PERIOD_S, &names) {
            Ok(r) => (r, true),
            Err(RobotError::Protocol(why)) if why.contains("\"safety_status\"") => {
                names.pop();
                (rtde.setup_outputs(1.0 / PERIOD_S, &names)?, false)
            }
            Err(e) => return Err(e),
        };
        let inputs: Vec<String> = (0..6)
            .map(|k| format!("input_double_register_{}", b + k))
            .chain(std::iter::once(format!("input_int_register_{b}")))
            .collect();
        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let inputs = rtde.setup_inputs(&inputs)?;
        let mut arm = Self {
            connection,
            arm: arm.to_string(),
            rtde,
            outputs,
            inputs,
            has_safety_status,
            counter: 0,
            last_target: None,
            unechoed: VecDeque::new(),
        };
        let now = arm.fresh_state()?;
        arm.counter = now.echo.max(0);
        Ok(arm)
    }

    /// The controller's host.
    pub fn host(&self) -> &str {
        &self.connection.host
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
            robot_mode: f[3][0] as i32,
            safety_mode: f[4][0] as i32,
            runtime_state: f[5][0] as u32,
            echo: f[6][0] as i32,
            safety_status: self.has_safety_status.then(|| f[7][0] as i32),
        })
    }

    fn write(&mut self, q: &[f64], counter: i32) -> Result<(), RobotError> {
        let mut values: Vec<Vec<f64>> = q.iter().map(|v| vec![*v]).collect();
        values.push(vec![counter as f64]);
        self.rtde.send_inputs(&self.inputs, &values)?;
        self.last_target = Some(q.to_vec());
        Ok(())
    }

    /// Tells the follower to stop the arm (its `stopj`, decelerating within
    /// the limits), the last target kept in the registers; then pauses the
    /// stream. Best effort, as the connection may be what failed: the
    /// follower's watchdog stops the arm anyway when targets stop arriving.
    pub fn stop(&mut self) {
        // Nothing written yet (refused before the program was sent): no
        // follower to stop, and no made-up target to leave in the registers.
        if let Some(hold) = self.last_target.clone() {
            if let Err(e) = self.write(&hold, -1) {
                tracing::warn!(
                    "could not send the stop to {}: {e}; the follower's watchdog stops the arm",
                    self.connection.host
                );
                return;
            }
        }
        if let Err(e) = self.rtde.pause() {
            tracing::warn!("{}: the stream did not pause: {e}", self.connection.host);
        }
    }

    /// Writes the hold target with a new session counter and sends the
    /// follower program; returns the session counter it must echo.
    fn start_follower(
        &mut self,
        hold: &[f64],
        settings: &FollowerSettings,
    ) -> Result<i32, RobotError> {
        self.counter += 1;
        let session = self.counter;
        self.write(hold, session)?;
        let program = script::follower(settings);
        let addr = (self.connection.host.as_str(), self.connection.script_port);
        let mut s = TcpStream::connect(addr).map_err(|e| {
            RobotError::Connection(format!("script port {}:{}: {e}", addr.0, addr.1))
        })?;
        s.set_write_timeout(Some(self.connection.timeout))?;
        s.write_all(program.as_bytes())?;
        Ok(session)
    }

    /// A fault on this arm, seen on its controller.
    fn fault(&self, kind: FaultKind, message: impl Into<String>) -> ExecutionFault {
        ExecutionFault::new(kind, message)
            .on_arm(&self.arm)
            .seen_on(format!("UR controller {}", self.connection.host))
    }

    /// A failed read or write as a fault on this arm.
    fn lost(&self, e: RobotError) -> ExecutionFault {
        let kind = match e {
            RobotError::Stalled(_) => FaultKind::StaleState,
            _ => FaultKind::ConnectionLost,
        };
        self.fault(kind, e.to_string())
    }

    /// One cycle's state, checked: the arm may move, the user did not stop.
    fn cycle(&mut self, cancel: &Cancel) -> Result<ArmState, ExecutionFault> {
        let state = self.state().map_err(|e| self.lost(e))?;
        if let Some((kind, why)) = state.blocker() {
            return Err(self.fault(kind, why));
        }
        if cancel.is_cancelled() {
            return Err(self.fault(FaultKind::Cancelled, "stopped by the user"));
        }
        Ok(state)
    }
}

/// One arm's part of a motion: its samples (one row of six per controller
/// cycle) and the monitor of its joints.
pub struct ArmMotion {
    /// The targets, one per cycle.
    pub samples: Vec<Vec<f64>>,
    /// Watches the arm follow them.
    pub monitor: ExecutionMonitor,
    /// The follower program's settings for this motion.
    pub follower: FollowerSettings,
}

/// What [`follow`] measured: per cycle, each arm's positions; and the fault
/// that ended it early, if one did.
pub struct Followed {
    /// Seconds from the first streamed target, one per cycle.
    pub times_s: Vec<f64>,
    /// Per arm, per cycle, the measured joints.
    pub measured: Vec<Vec<Vec<f64>>>,
    /// Why it stopped before the end.
    pub fault: Option<ExecutionFault>,
}

/// Streams each arm's motion to its controller, all arms together, paced by
/// the controllers' output streams. Before the first target: each arm must
/// be running and safe, and its follower program must echo its session
/// counter. Every cycle: each controller's modes, its program playing and
/// echoing the counters sent, the arm within its path tolerance; after the
/// last target the arms hold it until each reaches its goal tolerance. Any
/// fault, and the end, stop every arm.
pub fn follow(arms: &mut [&mut UrArm], motions: &[ArmMotion], cancel: &Cancel) -> Followed {
    let mut out = Followed {
        times_s: Vec::new(),
        measured: vec![Vec::new(); arms.len()],
        fault: None,
    };
    let run = |arms: &mut [&mut UrArm], out: &mut Followed| -> Result<(), ExecutionFault> {
        let mut sessions = Vec::new();
        for (arm, m) in arms.iter_mut().zip(motions) {
            let first = m.samples.first().cloned().unwrap_or_default();
            arm.rtde
                .set_read_timeout(arm.connection.stall_timeout)
                .map_err(|e| arm.lost(e))?;
            arm.rtde.start().map_err(|e| arm.lost(e))?;
            let now = arm.cycle(cancel)?;
            arm.counter = arm.counter.max(now.echo);
            sessions.push(
                arm.start_follower(&first, &m.follower)
                    .map_err(|e| arm.lost(e))?,
            );
        }
        // The programs run before anything moves.
        let sent_at = Instant::now();
        let mut running = vec![false; arms.len()];
        while running.iter().any(|r| !r) {
            for (a, arm) in arms.iter_mut().enumerate() {
                let s = arm.cycle(cancel)?;
                running[a] = s.echo == sessions[a] && s.runtime_state == RUNTIME_PLAYING;
                if !running[a] && sent_at.elapsed() > arm.connection.program_start_timeout {
                    return Err(arm.fault(
                        FaultKind::ControllerNotRunning,
                        format!(
                            "the follower program did not start within {:.1} s (runtime state {}, {}; it echoes {}, not {}): is the controller in remote control?",
                            arm.connection.program_start_timeout.as_secs_f64(),
                            s.runtime_state,
                            runtime_state_name(s.runtime_state),
                            s.echo,
                            sessions[a]
                        ),
                    ));
                }
            }
        }
        for arm in arms.iter_mut() {
            arm.unechoed.clear();
        }
        let cycles = motions.iter().map(|m| m.samples.len()).max().unwrap_or(0);
        let deadline = motions
            .iter()
            .map(|m| m.monitor.deadline_s())
            .fold(0.0, f64::max);
        for k in 0.. {
            let t = k as f64 * PERIOD_S;
            let mut done = true;
            for (a, (arm, m)) in arms.iter_mut().zip(motions).enumerate() {
                let s = arm.cycle(cancel)?;
                if s.runtime_state != RUNTIME_PLAYING {
                    return Err(arm
                        .fault(
                            FaultKind::ControllerNotRunning,
                            format!(
                                "the follower program is not running (runtime state {}, {})",
                                s.runtime_state,
                                runtime_state_name(s.runtime_state)
                            ),
                        )
                        .at(t));
                }
                while arm.unechoed.front().is_some_and(|&(c, _)| c <= s.echo) {
                    arm.unechoed.pop_front();
                }
                if let Some(&(oldest, sent)) = arm.unechoed.front() {
                    if sent.elapsed() > arm.connection.echo_timeout {
                        return Err(arm
                            .fault(
                                FaultKind::ControllerNotRunning,
                                format!(
                                    "the follower stopped following: it echoes counter {}; {oldest} was sent {:.0} ms ago, {} since",
                                    s.echo,
                                    sent.elapsed().as_secs_f64() * 1e3,
                                    arm.counter
                                ),
                            )
                            .at(t));
                    }
                }
                out.measured[a].push(s.actual_q.clone());
                done &= m.monitor.check(t, &s.actual_q)?;
                let target = &m.samples[k.min(m.samples.len() - 1)];
                arm.counter += 1;
                let counter = arm.counter;
                arm.write(target, counter).map_err(|e| arm.lost(e))?;
                arm.unechoed.push_back((counter, Instant::now()));
            }
            out.times_s.push(t);
            if done && k + 1 >= cycles {
                return Ok(());
            }
            if t > deadline + 1.0 {
                return Ok(());
            }
        }
        Ok(())
    };
    let result = run(arms, &mut out);
    // Done or failed, every follower ends, its arm holds still, and the
    // stream pauses.
    for arm in arms.iter_mut() {
        arm.stop();
        let _ = arm.rtde.set_read_timeout(arm.connection.timeout);
    }
    let rows = out.measured.iter().map(Vec::len).min().unwrap_or(0);
    out.times_s.truncate(rows);
    for m in &mut out.measured {
        m.truncate(rows);
    }
    out.fault = result.err();
    out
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
            if let Some(why) = c.tolerances.problem() {
                return Err(RobotError::Config(format!("{}: {why}", c.host)));
            }
            let arm = UrArm::connect(c.clone(), &e.arms[a].name).map_err(|err| {
                RobotError::Connection(format!("the {} arm's controller: {err}", e.arms[a].name))
            })?;
            robot.arms[a] = Some(arm);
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
        // Refuse before anything moves: every arm's columns are checked
        // first, then the stream that would be sent, sample by sample.
        let limits = e.joint_limits();
        let arm_cols: Vec<Vec<usize>> = (0..e.arms.len())
            .map(|a| (e.arm_offset(a)..e.arm_offset(a) + 6).collect())
            .collect();
        for cols in &arm_cols {
            if let Some(why) = refusal_of_columns(t, cols, &limits, self.speed_scale, &measured) {
                return Err(pa_core::Error::Robot(format!(
                    "refused, nothing sent: {why}"
                )));
            }
        }
        let all: Vec<usize> = arm_cols.iter().flatten().copied().collect();
        let all_limits: Vec<_> = all.iter().map(|&c| limits[c]).collect();
        let planned = stream::plan(t, &all, &all_limits, self.speed_scale, PERIOD_S)
            .map_err(|why| pa_core::Error::Robot(format!("refused, nothing sent: {why}")))?;
        let mut events = vec![
            "grippers are not driven by the UR RTDE driver; their targets were dropped".to_string(),
        ];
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
                    positions: samples.clone(),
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
                let slowest = cols
                    .iter()
                    .map(|&col| limits[col].acceleration)
                    .fold(f64::INFINITY, f64::min);
                ArmMotion {
                    samples,
                    monitor: ExecutionMonitor::new(&commanded, joints, &c.tolerances),
                    follower: FollowerSettings {
                        stop_deceleration_rad_s2: (slowest * self.speed_scale * 1e3).round() / 1e3,
                        ..c.follower
                    },
                }
            })
            .collect();
        if self.dry_joints.is_some() {
            for (a, m) in motions.iter().enumerate() {
                let program = script::follower(&m.follower);
                tracing::info!(
                    "dry run, {}: would send the follower program ({} lines) and {} targets at {:.0} Hz, from {:?} to {:?}",
                    self.connections[a].host,
                    program.lines().count(),
                    m.samples.len(),
                    1.0 / PERIOD_S,
                    m.samples.first(),
                    m.samples.last()
                );
            }
            events.push("dry run: nothing was sent".into());
            let end = t.positions.last().cloned().unwrap_or_default();
            self.dry_joints = Some(end);
            return Ok(ExecutionReport::completed(t.clone(), events));
        }
        let mut arms: Vec<&mut UrArm> = self
            .arms
            .iter_mut()
            .map(|a| a.as_mut().expect("connected"))
            .collect();
        let followed = follow(&mut arms, &motions, &self.cancel);
        let executed_rows: Vec<Vec<f64>> = (0..followed.times_s.len())
            .map(|k| {
                let mut row = measured.clone();
                for (a, m) in followed.measured.iter().enumerate() {
                    let o = e.arm_offset(a);
                    row[o..o + 6].copy_from_slice(&m[k]);
                }
                row
            })
            .collect();
        events.push(format!("{} controller cycles", followed.times_s.len()));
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
