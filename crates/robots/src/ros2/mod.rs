//! Any robot under ros2_control, over DDS with a pure-Rust ROS 2 client
//! (no ROS installation needed): trajectories go to each
//! `joint_trajectory_controller` as `FollowJointTrajectory` goals (or, as an
//! option, on its `~/joint_trajectory` topic), the joint state comes from
//! `/joint_states`; its cameras ([`crate::camera`]) from its settings'
//! `image_topic` and `[cameras]`. The stop path cancels every goal (the controller holds), or
//! on the topic interface sends every controller a trajectory that holds the
//! last measured position.

pub mod action;
pub mod gripper;
pub mod msgs;
mod observe;
mod settings;

use std::time::{Duration, Instant};

use ros2_client::{Publisher, Subscription};

use pa_core::{
    Cancel, Embodiment, ExecutionFault, ExecutionMonitor, ExecutionReport, FaultKind, JointState,
    MonitoredJoint, Observation, Robot, RobotFailure, Trajectory,
};

use action::{ActiveGoal, TrajectoryAction};
pub use action::{ControlInterface, Rmw};
pub use settings::{ControllerTopic, Ros2Settings};

use crate::camera::Cameras;
use crate::dds::{now_ns, seconds_between, DdsNode};
use crate::gripper::{GripperLink, GripperRun};
use crate::safety::{refusal_of_columns, FIRST_USE_SPEED_SCALE};
use crate::stream::{self, SmoothPath};
use crate::RobotError;

/// How long the stop's hold trajectory takes to reach the held position, seconds.
pub const STOP_DURATION_S: f64 = 0.2;

/// The control period at which the smooth path sent to a controller is
/// checked against the limits (ros2_control's usual 100 Hz), seconds.
pub const CHECK_PERIOD_S: f64 = 0.01;

/// Waits up to `wait_s` for every service of action `name` to have a
/// server: a reader of its requests and a writer of its replies.
fn wait_for_action(node: &DdsNode, name: &str, wait_s: f64, hint: &str) -> Result<(), RobotError> {
    for service in action::SERVICES {
        let request = action::request_topic(name, service);
        let reply = action::reply_topic(name, service);
        let missing = if !node.wait_for_dds_reader(&request, wait_s) {
            Some(format!("nothing reads {request}"))
        } else if !node.wait_for_dds_writer(&reply, wait_s) {
            Some(format!("nothing writes {reply}"))
        } else {
            None
        };
        if let Some(what) = missing {
            return Err(RobotError::Connection(format!(
                "no action server {name} after {wait_s} s ({what}): {hint}"
            )));
        }
    }
    Ok(())
}

/// The live DDS side of the driver.
struct Link {
    node: DdsNode,
    /// Per controller, on the topic interface.
    publishers: Vec<Publisher<msgs::JointTrajectory>>,
    /// Per controller, on the action interface.
    actions: Vec<TrajectoryAction>,
    joint_states: Subscription<msgs::JointState>,
}

/// A robot under ros2_control as a [`Robot`].
pub struct Ros2Robot {
    embodiment: Embodiment,
    settings: Ros2Settings,
    /// Per controller, the embodiment columns it drives.
    columns: Vec<Vec<usize>>,
    link: Option<Link>,
    cameras: Cameras,
    speed_scale: f64,
    cancel: Cancel,
    /// The joint vector as last measured (columns the robot does not
    /// report keep their last commanded value).
    joints: Vec<f64>,
    /// Which columns the joint state has reported.
    reported: Vec<bool>,
    /// When the newest joint state arrived, ns since the Unix epoch.
    last_state_ns: Option<i64>,
    /// Every message published, in order (for records and tests).
    sent: Vec<(String, msgs::JointTrajectory)>,
    /// The goals of the motion under way (action interface).
    goals: Vec<ActiveGoal>,
    /// Per arm, its gripper controller, when the settings name one.
    grippers: Vec<Option<GripperLink>>,
    /// The robot's clock minus this machine's, from the stamps of the
    /// joint state (less its transport), ns; unknown while unstamped.
    clock_offset_ns: Option<i64>,
}

impl Ros2Robot {
    /// Joins the DDS domain and waits for the robot: a joint state with
    /// every driven joint, and a subscriber on every controller's topic.
    pub fn connect(
        e: &Embodiment,
        settings: Ros2Settings,
        cameras: Cameras,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        let mut robot = Self::new(e, settings, cameras, speed_scale, cancel)?;
        let s = &robot.settings;
        let mut node = s.network.node("physical_agent")?;
        let mut publishers = Vec::new();
        let mut actions = Vec::new();
        for c in &s.controllers {
            match s.control {
                ControlInterface::Topic => publishers.push(node.publisher(
                    &c.topic,
                    "trajectory_msgs",
                    "JointTrajectory",
                )?),
                ControlInterface::Action => {
                    actions.push(TrajectoryAction::new(&mut node, &c.action_name(), s.rmw)?)
                }
            }
        }
        let joint_states = node.subscription(&s.joint_states_topic, "sensor_msgs", "JointState")?;
        robot.link = Some(Link {
            node,
            publishers,
            actions,
            joint_states,
        });
        let wait = robot.settings.connect_timeout_s;
        robot.fresh_joints(wait)?;
        let link = robot
            .link
            .as_ref()
            .ok_or_else(|| RobotError::Connection("not connected".into()))?;
        for c in &robot.settings.controllers {
            match robot.settings.control {
                ControlInterface::Topic => {
                    link.node
                        .wait_for_reader(&c.topic, wait, "is the controller running?")?
                }
                ControlInterface::Action => wait_for_action(
                    &link.node,
                    &c.action_name(),
                    wait,
                    "is the controller loaded? (`control = \"topic\"` in the robot config uses its topic instead)",
                )?,
            }
        }
        let gripper_settings = robot.settings.grippers.clone();
        if let Some(link) = robot.link.as_mut() {
            for g in gripper_settings {
                let a = e
                    .arms
                    .iter()
                    .position(|arm| arm.name == g.arm)
                    .ok_or_else(|| {
                        RobotError::Config(format!("grippers: {} has no arm \"{}\"", e.name, g.arm))
                    })?;
                let action = g.action.clone();
                let mut device = gripper::Ros2Gripper::new(
                    &mut link.node,
                    g,
                    robot.settings.rmw,
                    &robot.settings.joint_states_topic,
                )?;
                wait_for_action(
                    &link.node,
                    &action,
                    wait,
                    "is the gripper controller loaded?",
                )?;
                device.wait_for_state(wait)?;
                let started = GripperLink::start(Box::new(device)).map_err(|err| {
                    RobotError::Connection(format!("the {} arm's gripper: {err}", e.arms[a].name))
                })?;
                robot.grippers[a] = Some(started);
            }
        }
        if robot.settings.control == ControlInterface::Action {
            std::thread::sleep(Duration::from_secs_f64(action::DISCOVERY_SETTLE_S));
        }
        Ok(robot)
    }

    /// A dry run: every trajectory is checked as a real run would check it
    /// and the messages are logged, never sent; the robot "is" at the ready
    /// pose and "reaches" every accepted target.
    pub fn dry_run(
        e: &Embodiment,
        settings: Ros2Settings,
        cameras: Cameras,
        speed_scale: f64,
    ) -> Result<Self, RobotError> {
        Self::new(e, settings, cameras, speed_scale, Cancel::new())
    }

    fn new(
        e: &Embodiment,
        settings: Ros2Settings,
        cameras: Cameras,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        let names = e.joint_names();
        let mut columns = Vec::new();
        let mut driven = vec![false; names.len()];
        for c in &settings.controllers {
            let mut cols = Vec::new();
            for j in &c.joints {
                let k = names.iter().position(|n| n == j).ok_or_else(|| {
                    RobotError::Config(format!(
                        "controller {} drives \"{j}\", which {} does not have (its joints: {})",
                        c.topic,
                        e.name,
                        names.join(", ")
                    ))
                })?;
                if std::mem::replace(&mut driven[k], true) {
                    return Err(RobotError::Config(format!(
                        "\"{j}\" is driven by two controllers"
                    )));
                }
                cols.push(k);
            }
            columns.push(cols);
        }
        Ok(Self {
            joints: e.ready_joints(),
            embodiment: e.clone(),
            settings,
            columns,
            link: None,
            cameras,
            speed_scale,
            cancel,
            reported: vec![false; names.len()],
            last_state_ns: None,
            sent: Vec::new(),
            goals: Vec::new(),
            grippers: e.arms.iter().map(|_| None).collect(),
            clock_offset_ns: None,
        })
    }

    /// The speed scale a first run should use.
    pub fn first_use_speed_scale() -> f64 {
        FIRST_USE_SPEED_SCALE
    }

    /// Every trajectory message published so far, with its topic.
    pub fn sent(&self) -> &[(String, msgs::JointTrajectory)] {
        &self.sent
    }

    /// The message for controller `c`: every knot of `path` (over the
    /// columns `driven`) after its start, with the spline's velocities and
    /// accelerations, so that the controller's quintic interpolation
    /// follows the same smooth path; its start stamp is set when it is sent.
    fn message(&self, c: usize, path: &SmoothPath, driven: &[usize]) -> msgs::JointTrajectory {
        let at: Vec<usize> = self.columns[c]
            .iter()
            .filter_map(|k| driven.iter().position(|d| d == k))
            .collect();
        let pick = |v: &[f64]| -> Vec<f64> { at.iter().map(|&i| v[i]).collect() };
        msgs::JointTrajectory {
            header: msgs::Header::default(),
            joint_names: self.ros_joint_names(c),
            points: path
                .knot_times_s()
                .iter()
                .filter(|time| **time > 0.0)
                .map(|&time| {
                    let p = path.at(time);
                    msgs::JointTrajectoryPoint {
                        positions: pick(&p.position),
                        velocities: pick(&p.velocity),
                        accelerations: pick(&p.acceleration),
                        time_from_start: msgs::Duration::from_seconds(time),
                        ..Default::default()
                    }
                })
                .collect(),
        }
    }

    fn ros_joint_names(&self, c: usize) -> Vec<String> {
        self.settings.controllers[c]
            .joints
            .iter()
            .map(|j| self.settings.ros_name(j).to_string())
            .collect()
    }

    /// Sends every controller its motion, all stamped to start at
    /// `start_ns` (ns since the Unix epoch): on the action interface every
    /// goal goes out before any answer is awaited, and every answer is
    /// awaited (so that a goal accepted beside a refused one is known, and
    /// cancelled by the stop path). Returns when the last answer came; the
    /// first controller's fault, with its index, if one failed.
    fn send_all(
        &mut self,
        messages: Vec<msgs::JointTrajectory>,
    ) -> Result<Option<Instant>, (usize, ExecutionFault)> {
        if self.settings.control == ControlInterface::Topic {
            for (c, m) in messages.into_iter().enumerate() {
                self.publish(c, m).map_err(|e| {
                    let fault = ExecutionFault::new(FaultKind::ConnectionLost, e.to_string())
                        .seen_on(self.settings.controllers[c].topic.clone());
                    (c, fault)
                })?;
            }
            return Ok(None);
        }
        let Some(link) = self.link.as_ref() else {
            let fault = ExecutionFault::new(FaultKind::ConnectionLost, "not connected");
            return Err((0, fault));
        };
        let mut first_fault = None;
        let mut sent = Vec::new();
        for (c, m) in messages.into_iter().enumerate() {
            let goal = self.goal(c, m.clone());
            match link.actions[c].send(c, goal) {
                Ok(g) => {
                    self.sent.push((link.actions[c].name.clone(), m));
                    sent.push(g);
                }
                Err(f) => {
                    first_fault.get_or_insert((c, f));
                    break;
                }
            }
        }
        let mut last_answer = None;
        for g in sent {
            let c = g.controller;
            match link.actions[c].accepted(g) {
                Ok((accepted, at)) => {
                    self.goals.push(accepted);
                    last_answer = Some(at);
                }
                Err(f) => {
                    first_fault.get_or_insert((c, f));
                }
            }
        }
        match first_fault {
            Some(f) => Err(f),
            None => Ok(last_answer),
        }
    }

    fn publish(&mut self, c: usize, m: msgs::JointTrajectory) -> Result<(), RobotError> {
        let topic = self.settings.controllers[c].topic.clone();
        let link = self
            .link
            .as_ref()
            .ok_or_else(|| RobotError::Connection("not connected".into()))?;
        link.publishers[c]
            .publish(m.clone())
            .map_err(|e| RobotError::Connection(format!("{topic}: {e:?}")))?;
        self.sent.push((topic, m));
        Ok(())
    }

    /// The stop path: every goal still running is cancelled (the controller
    /// holds where its joints are), or on the topic interface every
    /// controller is sent a trajectory that holds the last measured
    /// position; best effort, as the link may be what failed.
    pub fn stop(&mut self) {
        if self.settings.control == ControlInterface::Action {
            let goals = std::mem::take(&mut self.goals);
            if let Some(link) = &self.link {
                for g in goals.iter().filter(|g| g.result.is_none()) {
                    link.actions[g.controller].cancel(g);
                }
            }
            return;
        }
        for c in 0..self.columns.len() {
            let m = msgs::JointTrajectory {
                header: msgs::Header::default(),
                joint_names: self.ros_joint_names(c),
                points: vec![msgs::JointTrajectoryPoint {
                    positions: self.columns[c].iter().map(|&k| self.joints[k]).collect(),
                    velocities: vec![0.0; self.columns[c].len()],
                    time_from_start: msgs::Duration::from_seconds(STOP_DURATION_S),
                    ..Default::default()
                }],
            };
            if let Err(e) = self.publish(c, m) {
                tracing::warn!("could not send the hold: {e}");
            }
        }
        std::thread::sleep(std::time::Duration::from_secs_f64(crate::dds::LINGER_S));
    }

    /// Controller `c`'s goal: trajectory `m` with the monitor's tolerances,
    /// so the controller aborts on what the monitor would stop for.
    fn goal(&self, c: usize, m: msgs::JointTrajectory) -> msgs::FollowJointTrajectoryGoal {
        let names = self.embodiment.joint_names();
        let tolerance = |k: usize, goal: bool| {
            let t = self.settings.tolerances.of(&names[k]);
            msgs::JointTolerance {
                name: self.settings.ros_name(&names[k]).to_string(),
                position: if goal { t.goal_rad } else { t.path_rad },
                ..Default::default()
            }
        };
        let cols = &self.columns[c];
        msgs::FollowJointTrajectoryGoal {
            trajectory: m,
            path_tolerance: cols.iter().map(|&k| tolerance(k, false)).collect(),
            goal_tolerance: cols.iter().map(|&k| tolerance(k, true)).collect(),
            goal_time_tolerance: msgs::Duration::from_seconds(self.settings.tolerances.settle_s),
            ..Default::default()
        }
    }

    /// Takes every goal's feedback and result: whether all have ended, or
    /// the fault of one that did not succeed. Always done on the topic
    /// interface (nothing answers).
    fn poll_goals(&mut self) -> Result<bool, ExecutionFault> {
        let Some(link) = &self.link else {
            return Ok(true);
        };
        for g in &mut self.goals {
            link.actions[g.controller].poll(g).map_err(|f| {
                f.on_arm(
                    self.embodiment
                        .part_of_column(self.columns[g.controller][0]),
                )
            })?;
        }
        Ok(self.goals.iter().all(|g| g.result.is_some()))
    }

    /// Checks the driven columns of `t` against the limits; the reason it is refused.
    fn refusal(&self, t: &Trajectory, measured: &[f64]) -> Option<String> {
        let cols: Vec<usize> = self.columns.iter().flatten().copied().collect();
        let limits = self.embodiment.joint_limits();
        refusal_of_columns(t, &cols, &limits, self.speed_scale, measured)
    }

    /// The monitor of the driven joints following `commanded` (over all
    /// columns).
    fn monitor(&self, commanded: &Trajectory) -> ExecutionMonitor {
        let names = self.embodiment.joint_names();
        let joints = self
            .columns
            .iter()
            .enumerate()
            .flat_map(|(c, cols)| cols.iter().map(move |&k| (c, k)))
            .map(|(c, k)| MonitoredJoint {
                column: k,
                name: names[k].clone(),
                arm: self.arm_of(k),
                source: self.settings.controllers[c].topic.clone(),
                tolerance: self.settings.tolerances.of(&names[k]),
            })
            .collect();
        ExecutionMonitor::new(commanded, joints, &self.settings.tolerances)
    }

    /// The arm (or torso) of embodiment column `k`.
    fn arm_of(&self, k: usize) -> String {
        self.embodiment.part_of_column(k)
    }

    /// Records the joint state along the motion, each state checked by the
    /// monitor at its arrival time and the stream's freshness at every
    /// period, until every joint is at its goal. On a fault, a stall or a
    /// cancel the stop path runs (goals cancelled, or holds sent).
    fn follow(
        &mut self,
        monitor: &ExecutionMonitor,
        start_ns: i64,
        events: &mut Vec<String>,
        grippers: &mut GripperRun,
    ) -> (Trajectory, Option<ExecutionFault>) {
        let mut executed = Trajectory {
            joint_names: self.embodiment.joint_names(),
            ..Default::default()
        };
        let topic = self.settings.joint_states_topic.clone();
        let mut reached_at: Option<Instant> = None;
        let result = (|| -> Result<(), ExecutionFault> {
            loop {
                let t_s = seconds_between(start_ns, now_ns()).max(0.0);
                grippers.cycle(t_s)?;
                crate::camera::watch(&self.cameras, t_s)?;
                let ended = self.poll_goals()?;
                if let Some(at) = reached_at {
                    if ended {
                        return Ok(());
                    }
                    if at.elapsed().as_secs_f64() > action::RESULT_WAIT_S {
                        events.push(format!(
                            "the joints reached their goal but no controller result came within {} s",
                            action::RESULT_WAIT_S
                        ));
                        return Ok(());
                    }
                    std::thread::sleep(Duration::from_millis(2));
                    continue;
                }
                let now_s = seconds_between(start_ns, now_ns());
                if self.cancel.is_cancelled() {
                    return Err(
                        ExecutionFault::new(FaultKind::Cancelled, "stopped by the user").at(now_s),
                    );
                }
                let states = self.drain_joint_states().map_err(|e| {
                    ExecutionFault::new(FaultKind::ConnectionLost, e.to_string()).seen_on(&topic)
                })?;
                for (at_ns, q) in states {
                    let t = seconds_between(start_ns, at_ns).max(0.0);
                    // Samples of one take may share a time: keep time increasing.
                    if executed.times_s.last().is_none_or(|last| t > *last) {
                        let mut row = q.clone();
                        grippers.fill(&mut row);
                        executed.times_s.push(t);
                        executed.positions.push(row);
                    }
                    if monitor.check(t, &q)? {
                        reached_at = Some(Instant::now());
                        break;
                    }
                }
                if reached_at.is_some() {
                    continue;
                }
                monitor.check_fresh(now_s, self.state_age_s(), self.settings.timeout_s, &topic)?;
                if now_s > monitor.deadline_s() + self.settings.timeout_s {
                    // No state after the deadline to judge the goal by.
                    let q = executed.positions.last().cloned().unwrap_or_default();
                    monitor.check_goal(f64::INFINITY, &q)?;
                    reached_at = Some(Instant::now());
                    continue;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        })();
        if result.is_err() {
            self.stop();
        }
        (executed, result.err())
    }
}

impl Robot for Ros2Robot {
    fn name(&self) -> String {
        let dry = if self.link.is_none() {
            " (dry run)"
        } else {
            ""
        };
        format!("ROS 2 domain {}{dry}", self.settings.network.domain_id)
    }

    fn joint_names(&self) -> Vec<String> {
        self.embodiment.joint_names()
    }

    fn observe(&mut self) -> pa_core::Result<Observation> {
        let positions = self.fresh_joints(self.settings.timeout_s * 4.0)?;
        let (image, cameras) = self.cameras.observe()?;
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

impl Ros2Robot {
    /// Sends `t` and follows it to its end (the trait's `execute`).
    fn execute_motion(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let measured = self.fresh_joints(self.settings.timeout_s * 4.0)?;
        if let Some(why) = self.refusal(t, &measured) {
            return Err(pa_core::Error::robot(
                RobotFailure::Refused,
                format!("refused, nothing sent: {why}"),
            ));
        }
        let driven: Vec<usize> = self.columns.iter().flatten().copied().collect();
        let limits = self.embodiment.joint_limits();
        let driven_limits: Vec<_> = driven.iter().map(|&k| limits[k]).collect();
        // The controller interpolates between the points; the spline is
        // checked as a 100 Hz controller would sample it.
        let planned = stream::plan(t, &driven, &driven_limits, self.speed_scale, CHECK_PERIOD_S)
            .map_err(|why| {
                pa_core::Error::robot(
                    RobotFailure::Refused,
                    format!("refused, nothing sent: {why}"),
                )
            })?;
        let messages: Vec<_> = (0..self.columns.len())
            .map(|c| self.message(c, &planned.path, &driven))
            .collect();
        let mut events = Vec::new();
        if planned.slowed_by > 1.0 {
            events.push(format!(
                "slowed to {:.2} times the planned duration to keep the smooth path within {:.0}% of the limits",
                planned.slowed_by,
                self.speed_scale * 100.0
            ));
        }
        let gripped: Vec<usize> = (0..self.embodiment.arms.len())
            .filter(|&a| self.grippers[a].is_some())
            .map(|a| self.embodiment.gripper_index(a))
            .collect();
        let undriven: Vec<&str> = t
            .joint_names
            .iter()
            .enumerate()
            .filter(|(k, _)| !driven.contains(k) && !gripped.contains(k))
            .map(|(_, n)| n.as_str())
            .collect();
        if !undriven.is_empty() {
            events.push(format!(
                "no controller drives {}; their targets were dropped",
                undriven.join(", ")
            ));
        }
        if self.link.is_none() {
            for (c, m) in messages.iter().enumerate() {
                tracing::info!(
                    "dry run: would publish {} points for {:?} on {}, ending at {:?} after {:.2} s",
                    m.points.len(),
                    m.joint_names,
                    self.settings.controllers[c].topic,
                    m.points.last().map(|p| &p.positions),
                    m.points.last().map_or(0.0, |p| p.time_from_start.seconds())
                );
            }
            events.push("dry run: nothing was sent".into());
            if let Some(end) = t.positions.last() {
                self.joints = end.clone();
            }
            return Ok(ExecutionReport::completed(t.clone(), events));
        }
        // The commanded motion over every column: the spline on the driven
        // ones, the others where the trajectory has them.
        let commanded = {
            let mut c = planned.as_trajectory(Vec::new());
            c.joint_names = t.joint_names.clone();
            c.positions = c
                .times_s
                .iter()
                .zip(&planned.samples)
                .map(|(time, row)| {
                    let mut full = t.sample(t.times_s[0] + time / planned.slowed_by);
                    for (i, &k) in driven.iter().enumerate() {
                        full[k] = row[i];
                    }
                    full
                })
                .collect();
            c
        };
        let monitor = self.monitor(&commanded);
        // One start for every controller, a little ahead so that every goal
        // is in before it, on the robot's clock (read off its joint state's
        // stamps). A robot whose state is unstamped starts each on receipt.
        let sent_at = Instant::now();
        let lead_ns = (self.settings.start_lead_s * 1e9) as i64;
        let start_ns = now_ns()
            + if self.clock_offset_ns.is_some() {
                lead_ns
            } else {
                0
            };
        let stamp = match self.clock_offset_ns {
            Some(offset) => msgs::Time::from_ns(start_ns + offset),
            None => msgs::Time::default(),
        };
        let messages: Vec<msgs::JointTrajectory> = messages
            .into_iter()
            .map(|mut m| {
                m.header.stamp = stamp;
                m
            })
            .collect();
        self.goals.clear();
        match self.send_all(messages) {
            Err((c, fault)) => {
                self.stop();
                let fault = fault.on_arm(self.arm_of(self.columns[c][0]));
                return Err(ExecutionReport::failed(
                    Trajectory::default(),
                    events,
                    fault,
                ));
            }
            Ok(answered) => {
                let lead_s = self.settings.start_lead_s;
                let accepted = answered.map_or(String::new(), |at| {
                    format!(
                        "; the last goal was accepted {:.1} ms after sending",
                        (at - sent_at).as_secs_f64() * 1e3
                    )
                });
                events.push(match self.clock_offset_ns {
                    Some(offset) => format!(
                        "every controller's trajectory starts at one stamp, {lead_s:.3} s after sending on the robot's clock ({:+.3} s from this machine's; start skew 0 ms){accepted}",
                        offset as f64 * 1e-9
                    ),
                    None => format!(
                        "the joint state carries no stamps, so the robot's clock is not known: each controller starts on receipt of its trajectory{accepted}"
                    ),
                });
                if answered.is_some_and(|at| (at - sent_at).as_secs_f64() > lead_s) {
                    events.push(format!(
                        "a goal was accepted after its start stamp: the controllers started late; raise start_lead_s above {lead_s} s in the robot config"
                    ));
                }
            }
        }
        let links = std::mem::take(&mut self.grippers);
        let e = self.embodiment.clone();
        let tolerances = self.settings.gripper_tolerances;
        let mut grippers = GripperRun::new(&links, &e, t, planned.slowed_by, |_| tolerances);
        let (executed, fault) = self.follow(&monitor, start_ns, &mut events, &mut grippers);
        let arms_stopped = fault.is_some();
        // The arms reached their goal; the grippers finish their last command.
        let end_s = executed.times_s.last().copied().unwrap_or(0.0);
        let fault = grippers.finish(fault, end_s, &self.cancel, &mut events);
        self.grippers = links;
        if let Some(link) = &self.link {
            for g in self.goals.drain(..) {
                if g.feedback > 0 {
                    events.push(format!(
                        "{} feedback messages from {}",
                        g.feedback, link.actions[g.controller].name
                    ));
                }
            }
        }
        match fault {
            None => {
                events.push(format!(
                    "{} joint states recorded; every driven joint reached its goal",
                    executed.times_s.len()
                ));
                Ok(ExecutionReport::completed(executed, events))
            }
            Some(fault) if !arms_stopped => Err(ExecutionReport::failed(executed, events, fault)),
            Some(mut fault) => {
                fault.message.push_str(match self.settings.control {
                    ControlInterface::Action => {
                        "; every goal still running was cancelled (its controller holds)"
                    }
                    ControlInterface::Topic => "; every controller was sent a hold",
                });
                Err(ExecutionReport::failed(executed, events, fault))
            }
        }
    }
}
