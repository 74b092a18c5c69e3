//! The Unitree G1's arms over its SDK topics on DDS: `LowCmd_` on
//! `rt/arm_sdk` (the arms taken over while the locomotion controller keeps
//! balance, by a blend weight ramped up before the first motion), `LowState_`
//! read from `rt/lowstate`. A sender thread publishes every 20 ms, and
//! between motions keeps the arms where the last one ended (a grasp held
//! across subtasks). The stop path (a stalled state, Ctrl-C, the driver
//! dropped) ramps the weight down, handing the arms back to the robot's own
//! controller, which is how the arm SDK lets go.

pub mod command;
pub mod hand;
mod sender;
mod settings;
pub mod state;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pa_core::{
    Cancel, Embodiment, ExecutionFault, ExecutionMonitor, ExecutionReport, FaultKind, JointState,
    MonitoredJoint, Observation, Robot, RobotFailure, Trajectory,
};

pub use command::*;
use sender::{lock, sender, Command, Link, Shared};
pub use settings::G1Settings;

use crate::camera::Cameras;
use crate::dds::{now_ns, seconds_between};
use crate::gripper::{GripperLink, GripperRun};
use crate::safety::{refusal_of_columns, FIRST_USE_SPEED_SCALE};
use crate::stream;
use crate::RobotError;

/// A Unitree G1's waist and arms as a [`Robot`].
pub struct G1Robot {
    embodiment: Embodiment,
    settings: G1Settings,
    link: Option<Link>,
    cameras: Cameras,
    speed_scale: f64,
    cancel: Cancel,
    /// Per arm SDK slot, the embodiment column with that joint.
    columns: [Option<usize>; ARM_SDK_JOINTS],
    /// The joint vector as last measured.
    joints: Vec<f64>,
    /// The arm SDK joints as last measured, vendor order.
    measured: [f64; ARM_SDK_JOINTS],
    /// The blend weight and targets of the last command planned.
    last: Command,
    /// Per arm, its Dex3 hand, when the settings name one.
    grippers: Vec<Option<GripperLink>>,
}

impl G1Robot {
    /// Joins the robot's DDS domain and waits for its state and for its
    /// `rt/arm_sdk` reader.
    pub fn connect(
        e: &Embodiment,
        settings: G1Settings,
        cameras: Cameras,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        if let Some(why) = settings.tolerances.problem() {
            return Err(RobotError::Config(why));
        }
        let mut robot = Self::new(e, settings, cameras, speed_scale, cancel)?;
        let mut node = robot.settings.network.node("physical_agent_g1")?;
        for (arm, hand) in robot.settings.hands.clone() {
            let a = e.arms.iter().position(|x| x.name == arm).ok_or_else(|| {
                RobotError::Config(format!("hands: {} has no arm \"{arm}\"", e.name))
            })?;
            let mut device =
                hand::Dex3Hand::new(&mut node, &arm, hand, e.arms[a].gripper.max_opening_m)?;
            device.wait_for_state(robot.settings.connect_timeout_s)?;
            robot.grippers[a] = Some(
                GripperLink::start(Box::new(device))
                    .map_err(|err| RobotError::Connection(format!("the {arm} hand: {err}")))?,
            );
        }
        let commands = node.publisher("/arm_sdk", "unitree_hg", "LowCmd")?;
        let states = node.subscription("/lowstate", "unitree_hg", "LowState")?;
        let gains = Gains {
            kp: robot.settings.kp,
            kd: robot.settings.kd,
        };
        let shared = Arc::new(Mutex::new(Shared::new((robot.measured, 0.0), gains)));
        let (o, check, timeout, ramp) = (
            shared.clone(),
            robot.settings.check_state_crc,
            robot.settings.timeout_s,
            robot.settings.ramp_s,
        );
        let sender = std::thread::Builder::new()
            .name("g1-arm-sdk".into())
            .spawn(move || sender(commands, states, o, check, timeout, ramp))?;
        robot.link = Some(Link {
            node,
            shared,
            sender: Some(sender),
        });
        let wait = robot.settings.connect_timeout_s;
        robot.fresh_state(wait)?;
        robot
            .link
            .as_ref()
            .ok_or_else(|| RobotError::Connection("not connected".into()))?
            .node
            .wait_for_reader(
                "/arm_sdk",
                wait,
                "is the robot's locomotion controller running?",
            )?;
        Ok(robot)
    }

    /// A dry run: trajectories are checked as a real run checks them and
    /// the commands are logged, never sent; the robot "is" at the ready
    /// pose and "reaches" every accepted target.
    pub fn dry_run(
        e: &Embodiment,
        settings: G1Settings,
        cameras: Cameras,
        speed_scale: f64,
    ) -> Result<Self, RobotError> {
        Self::new(e, settings, cameras, speed_scale, Cancel::new())
    }

    fn new(
        e: &Embodiment,
        settings: G1Settings,
        cameras: Cameras,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        let names = e.joint_names();
        let columns = VENDOR_ARM_SDK_NAMES.map(|v| names.iter().position(|n| n == v));
        if columns.iter().all(Option::is_none) {
            return Err(RobotError::Config(format!(
                "{} has none of the G1's arm SDK joints ({}, ...)",
                e.name, VENDOR_ARM_SDK_NAMES[3]
            )));
        }
        let joints = e.ready_joints();
        let measured = columns.map(|c| c.map_or(0.0, |k| joints[k]));
        Ok(Self {
            embodiment: e.clone(),
            settings,
            link: None,
            cameras,
            speed_scale,
            cancel,
            columns,
            joints,
            measured,
            last: (measured, 0.0),
            grippers: e.arms.iter().map(|_| None).collect(),
        })
    }

    /// The speed scale a first run should use.
    pub fn first_use_speed_scale() -> f64 {
        FIRST_USE_SPEED_SCALE
    }

    /// Takes the states the sender read: each one's arrival and the joint
    /// vector after it; the newest becomes the measured state.
    fn drain(&mut self) -> Vec<(i64, Vec<f64>)> {
        let Some(link) = &self.link else {
            return Vec::new();
        };
        let states = {
            let mut o = lock(&link.shared);
            let states = std::mem::take(&mut o.states);
            if let Some((_, mode_machine, _)) = states.last() {
                o.mode_machine = *mode_machine;
            }
            states
        };
        states
            .into_iter()
            .map(|(at, _, q)| {
                self.measured = q;
                for (slot, col) in self.columns.iter().enumerate() {
                    if let Some(k) = col {
                        self.joints[*k] = q[slot];
                    }
                }
                (at, self.joints.clone())
            })
            .collect()
    }

    /// Seconds since the newest valid state arrived, and the CRC rejects so far.
    fn state_age_s(&self) -> (f64, usize) {
        self.link.as_ref().map_or((0.0, 0), |l| {
            let o = lock(&l.shared);
            (
                o.newest_state_ns
                    .map_or(f64::INFINITY, |t| seconds_between(t, now_ns()).max(0.0)),
                o.crc_rejects,
            )
        })
    }

    /// The sender's fault (a stop path it took), taken once.
    fn sender_fault(&self) -> Option<String> {
        self.link
            .as_ref()
            .and_then(|l| lock(&l.shared).fault.take())
    }

    /// Waits up to `wait_s` for a state newer than the timeout.
    fn fresh_state(&mut self, wait_s: f64) -> Result<Vec<f64>, RobotError> {
        if self.link.is_none() {
            return Ok(self.joints.clone());
        }
        if let Some(why) = self.sender_fault() {
            self.last.1 = 0.0;
            return Err(RobotError::Stalled(why));
        }
        let start = Instant::now();
        loop {
            self.drain();
            let (age, crc_rejects) = self.state_age_s();
            if age <= self.settings.timeout_s {
                return Ok(self.joints.clone());
            }
            if start.elapsed().as_secs_f64() > wait_s {
                let crc = if crc_rejects > 0 {
                    format!(" ({crc_rejects} states dropped for a wrong CRC)")
                } else {
                    String::new()
                };
                return Err(RobotError::Stalled(format!(
                    "no valid message on rt/lowstate for {wait_s} s{crc}"
                )));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Queues `commands` for the sender, one per period.
    fn queue(&mut self, commands: &[Command]) {
        if let Some(last) = commands.last() {
            self.last = *last;
        }
        if let Some(link) = &self.link {
            lock(&link.shared).queue.extend(commands.iter().copied());
        }
    }

    /// Commands queued and not yet sent.
    fn pending(&self) -> usize {
        self.link
            .as_ref()
            .map_or(0, |l| lock(&l.shared).queue.len())
    }

    /// Hands the arms back: whatever is queued is dropped and the weight
    /// ramps from where it is to 0, holding the present target; then waits
    /// (up to the ramp's length and a second) for the ramp to be sent.
    pub fn release(&mut self) {
        self.last.1 = 0.0;
        let Some(link) = &self.link else {
            return;
        };
        let ramp = {
            let mut o = lock(&link.shared);
            let (hold, from) = o.last;
            if from <= 0.0 && o.queue.iter().all(|c| c.1 <= 0.0) {
                return;
            }
            // Ramping down already (the sender's stop path): let it finish.
            let down = o.queue.back().is_some_and(|c| c.1 <= 0.0);
            if !down {
                o.queue.clear();
                let ramp: Vec<Command> = weight_ramp(from, 0.0, self.settings.ramp_s * from)
                    .into_iter()
                    .map(|w| (hold, w))
                    .collect();
                o.queue.extend(ramp.iter().copied());
            }
            o.queue.len()
        };
        let deadline = Instant::now() + Duration::from_secs_f64(ramp as f64 * PERIOD_S + 1.0);
        while self.pending() > 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_secs_f64(crate::dds::LINGER_S));
    }

    /// The per-period commands of a motion: the weight up holding the start
    /// (unless the arms are held already), the smooth stream's samples, and,
    /// if so set, the weight down holding its end.
    fn commands(&self, samples: &[Vec<f64>], cols: &[usize]) -> Vec<Command> {
        let at = |row: &[f64]| -> [f64; ARM_SDK_JOINTS] {
            std::array::from_fn(|s| {
                self.columns[s]
                    .and_then(|k| cols.iter().position(|c| *c == k))
                    .and_then(|i| row.get(i).copied())
                    .unwrap_or(self.measured[s])
            })
        };
        let start = self.measured;
        let end = samples.last().map_or(start, |r| at(r));
        let from = self.last.1;
        let up = if from < 1.0 {
            weight_ramp(from, 1.0, self.settings.ramp_s * (1.0 - from))
        } else {
            Vec::new()
        };
        let motion = samples.iter().skip(1).map(|r| (at(r), 1.0));
        let down = if self.settings.release_after_each_motion {
            weight_ramp(1.0, 0.0, self.settings.ramp_s)
        } else {
            Vec::new()
        };
        up.into_iter()
            .map(|w| (start, w))
            .chain(motion)
            .chain(down.into_iter().map(|w| (end, w)))
            .collect()
    }

    /// The monitor of the driven joints over `plan` (one command a period).
    fn monitor(&self, plan: &[Command]) -> ExecutionMonitor {
        let names = self.embodiment.joint_names();
        let e = &self.embodiment;
        let commanded = Trajectory {
            joint_names: names.clone(),
            times_s: (0..plan.len()).map(|k| k as f64 * PERIOD_S).collect(),
            positions: plan
                .iter()
                .map(|(q, _)| {
                    let mut row = self.joints.clone();
                    for (slot, col) in self.columns.iter().enumerate() {
                        if let Some(k) = col {
                            row[*k] = q[slot];
                        }
                    }
                    row
                })
                .collect(),
        };
        let joints = self
            .columns
            .iter()
            .flatten()
            .map(|&k| MonitoredJoint {
                column: k,
                name: names[k].clone(),
                arm: e.part_of_column(k),
                source: "rt/lowstate".into(),
                tolerance: self.settings.tolerances.of(&names[k]),
            })
            .collect();
        ExecutionMonitor::new(&commanded, joints, &self.settings.tolerances)
    }
}

/// Sleeps until period `k` after `start`.
fn pace(start: Instant, k: usize) {
    let due = start + Duration::from_secs_f64(k as f64 * PERIOD_S);
    if let Some(wait) = due.checked_duration_since(Instant::now()) {
        std::thread::sleep(wait);
    }
}

impl Robot for G1Robot {
    fn name(&self) -> String {
        let dry = if self.link.is_none() {
            " (dry run)"
        } else {
            ""
        };
        format!(
            "Unitree G1 arm SDK, DDS domain {}{dry}",
            self.settings.network.domain_id
        )
    }

    fn joint_names(&self) -> Vec<String> {
        self.embodiment.joint_names()
    }

    fn observe(&mut self) -> pa_core::Result<Observation> {
        let mut positions = self.fresh_state(self.settings.timeout_s * 4.0)?;
        for (a, g) in self.grippers.iter().enumerate() {
            if let Some((reading, _)) = g.as_ref().and_then(|g| g.latest().reading) {
                positions[self.embodiment.gripper_index(a)] = reading.opening_m;
            }
        }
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

impl G1Robot {
    /// Streams `t` to the arms and follows it to its end (the trait's
    /// `execute`).
    fn execute_motion(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let measured = self.fresh_state(self.settings.timeout_s * 4.0)?;
        let cols: Vec<usize> = self.columns.iter().flatten().copied().collect();
        let limits = self.embodiment.joint_limits();
        if let Some(why) = refusal_of_columns(t, &cols, &limits, self.speed_scale, &measured) {
            return Err(pa_core::Error::robot(
                RobotFailure::Refused,
                format!("refused, nothing sent: {why}"),
            ));
        }
        let col_limits: Vec<_> = cols.iter().map(|&k| limits[k]).collect();
        let planned =
            stream::plan(t, &cols, &col_limits, self.speed_scale, PERIOD_S).map_err(|why| {
                pa_core::Error::robot(
                    RobotFailure::Refused,
                    format!("refused, nothing sent: {why}"),
                )
            })?;
        let handed: Vec<usize> = (0..self.embodiment.arms.len())
            .filter(|&a| self.grippers[a].is_some())
            .map(|a| self.embodiment.gripper_index(a))
            .collect();
        let undriven: Vec<&str> = t
            .joint_names
            .iter()
            .enumerate()
            .filter(|(k, _)| !cols.contains(k) && !handed.contains(k))
            .map(|(_, n)| n.as_str())
            .collect();
        let mut events = Vec::new();
        if !undriven.is_empty() {
            events.push(format!(
                "the arm SDK drives no hand or joint for {}; their targets were dropped",
                undriven.join(", ")
            ));
        }
        if planned.slowed_by > 1.0 {
            events.push(format!(
                "slowed to {:.2} times the planned duration so that every 20 ms command keeps within {:.0}% of the limits",
                planned.slowed_by,
                self.speed_scale * 100.0
            ));
        }
        let plan = self.commands(&planned.samples, &cols);
        if self.link.is_none() {
            tracing::info!(
                "dry run: would send {} rt/arm_sdk commands at {:.0} Hz (kp {}, kd {}): the weight up over {} s, the motion, the weight down; ending at {:?}",
                plan.len(),
                1.0 / PERIOD_S,
                self.settings.kp,
                self.settings.kd,
                self.settings.ramp_s,
                plan.last().map(|p| p.0)
            );
            events.push("dry run: nothing was sent".into());
            self.queue(&plan);
            if let Some(end) = t.positions.last() {
                for &k in &cols {
                    self.joints[k] = end[k];
                }
                self.measured = self.columns.map(|c| c.map_or(0.0, |k| self.joints[k]));
            }
            return Ok(ExecutionReport::completed(t.clone(), events));
        }
        // With the arms handed back after each motion the last commands
        // ramp the weight down, and the arms go where the robot's own
        // controller holds them: only the motion is monitored.
        let released = if self.settings.release_after_each_motion {
            weight_ramp(1.0, 0.0, self.settings.ramp_s).len()
        } else {
            0
        };
        let monitor = self.monitor(&plan[..plan.len() - released.min(plan.len())]);
        self.drain();
        let start_ns = now_ns();
        self.queue(&plan);
        let mut executed = Trajectory {
            joint_names: self.embodiment.joint_names(),
            ..Default::default()
        };
        let links = std::mem::take(&mut self.grippers);
        let e = self.embodiment.clone();
        let tolerances = self.settings.gripper_tolerances;
        let mut grippers = GripperRun::new(&links, &e, t, planned.slowed_by, |_| tolerances);
        let fault = loop {
            std::thread::sleep(Duration::from_millis(2));
            let now_s = seconds_between(start_ns, now_ns());
            if let Err(f) = grippers.cycle(now_s) {
                break Some(f);
            }
            if let Err(f) = crate::camera::watch(&self.cameras, now_s) {
                break Some(f);
            }
            if self.cancel.is_cancelled() {
                break Some(
                    ExecutionFault::new(FaultKind::Cancelled, "stopped by the user").at(now_s),
                );
            }
            if let Some(why) = self.sender_fault() {
                break Some(
                    ExecutionFault::new(FaultKind::StaleState, why)
                        .seen_on("rt/lowstate")
                        .at(now_s),
                );
            }
            let mut end = Ok(false);
            for (at, q) in self.drain() {
                let t_s = seconds_between(start_ns, at).max(0.0);
                if executed.times_s.last().is_none_or(|l| t_s > *l) {
                    let mut row = q.clone();
                    grippers.fill(&mut row);
                    executed.times_s.push(t_s);
                    executed.positions.push(row);
                }
                end = monitor.check(t_s, &q);
                if !matches!(end, Ok(false)) {
                    break;
                }
            }
            match end {
                Ok(true) => {
                    // The ramp down, if any, is sent before the next motion.
                    let until =
                        Instant::now() + Duration::from_secs_f64(self.settings.ramp_s + 1.0);
                    while self.pending() > 0 && Instant::now() < until {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                    break None;
                }
                Err(f) => break Some(f),
                Ok(false) => {}
            }
            let (age, _) = self.state_age_s();
            if let Err(f) = monitor.check_fresh(now_s, age, self.settings.timeout_s, "rt/lowstate")
            {
                break Some(f);
            }
        };
        // The arms reached their goal; the hands finish their last command.
        let end_s = executed.times_s.last().copied().unwrap_or(0.0);
        let fault = grippers.finish(fault, end_s, &self.cancel, &mut events);
        self.grippers = links;
        match fault {
            // A grasp that missed leaves the arms where they are, held.
            Some(f) if f.kind == FaultKind::GraspMissed => {
                Err(ExecutionReport::failed(executed, events, f))
            }
            None => {
                events.push(format!(
                    "{} rt/arm_sdk commands, {} states recorded; every driven joint reached its goal",
                    plan.len(),
                    executed.times_s.len()
                ));
                Ok(ExecutionReport::completed(executed, events))
            }
            Some(mut fault) => {
                self.release();
                if !fault.message.contains("handed back") {
                    fault.message.push_str("; the arms were handed back");
                }
                Err(ExecutionReport::failed(executed, events, fault))
            }
        }
    }
}

impl Drop for G1Robot {
    /// The arms are handed back before the connection goes.
    fn drop(&mut self) {
        self.release();
        if let Some(link) = self.link.as_mut() {
            lock(&link.shared).quit = true;
            if let Some(h) = link.sender.take() {
                let _ = h.join();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lock_poisoned_by_a_panic_still_serves_the_stop_path() {
        let shared = Arc::new(Mutex::new(Shared::new(
            ([0.0; ARM_SDK_JOINTS], 1.0),
            Gains::default(),
        )));
        let s = shared.clone();
        let _ = std::thread::spawn(move || {
            let _held = s.lock().unwrap();
            panic!("a panic while holding the lock");
        })
        .join();
        assert!(shared.is_poisoned());
        // The ramp down can still be queued and read.
        lock(&shared).queue.push_back(([0.0; ARM_SDK_JOINTS], 0.0));
        assert_eq!(lock(&shared).queue.len(), 1);
        assert_eq!(lock(&shared).last.1, 1.0);
    }
}
