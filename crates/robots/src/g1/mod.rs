//! The Unitree G1's arms over its SDK topics on DDS: `LowCmd_` on
//! `rt/arm_sdk` (the arms taken over while the locomotion controller keeps
//! balance, by a blend weight ramped up before the first motion), `LowState_`
//! read from `rt/lowstate`. A sender thread publishes every 20 ms, and
//! between motions keeps the arms where the last one ended (a grasp held
//! across subtasks). The stop path (a stalled state, Ctrl-C, the driver
//! dropped) ramps the weight down, handing the arms back to the robot's own
//! controller, which is how the arm SDK lets go.

pub mod command;
pub mod state;

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use ros2_client::{Publisher, Subscription};
use serde::{Deserialize, Serialize};

use pa_core::{Cancel, Embodiment, ExecutionReport, JointState, Observation, Robot, Trajectory};

pub use command::*;
use state::LowState;

use crate::camera::ImageSource;
use crate::dds::{DdsNetwork, DdsNode};
use crate::safety::{refusal_of_columns, FIRST_USE_SPEED_SCALE};
use crate::RobotError;

/// The G1 driver's settings (a TOML file, `--robot-config`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct G1Settings {
    /// DDS domain (0 on the robot) and the interface on the robot's network.
    #[serde(default, flatten)]
    pub network: DdsNetwork,
    /// Position gain of the arm joints.
    #[serde(default = "default_kp")]
    pub kp: f32,
    /// Velocity gain of the arm joints.
    #[serde(default = "default_kd")]
    pub kd: f32,
    /// How long the blend weight takes to go from 0 to 1 or back, seconds.
    #[serde(default = "default_ramp")]
    pub ramp_s: f64,
    /// Longest gap in `rt/lowstate` before the stop path, seconds.
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// Longest wait for the robot's state and its `rt/arm_sdk` reader, seconds.
    #[serde(default = "default_connect_timeout")]
    pub connect_timeout_s: f64,
    /// Drop states whose CRC is wrong.
    #[serde(default = "default_true")]
    pub check_state_crc: bool,
    /// Hand the arms back after every motion (the vendor examples' pattern)
    /// instead of holding them until the run ends.
    #[serde(default)]
    pub release_after_each_motion: bool,
}

fn default_kp() -> f32 {
    Gains::default().kp
}
fn default_kd() -> f32 {
    Gains::default().kd
}
fn default_ramp() -> f64 {
    1.0
}
fn default_timeout() -> f64 {
    0.5
}
fn default_connect_timeout() -> f64 {
    10.0
}
fn default_true() -> bool {
    true
}

impl Default for G1Settings {
    fn default() -> Self {
        Self {
            network: DdsNetwork::default(),
            kp: default_kp(),
            kd: default_kd(),
            ramp_s: default_ramp(),
            timeout_s: default_timeout(),
            connect_timeout_s: default_connect_timeout(),
            check_state_crc: true,
            release_after_each_motion: false,
        }
    }
}

impl G1Settings {
    /// Reads a settings file.
    pub fn load(path: &std::path::Path) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RobotError::Config(format!("{}: {e}", path.display())))?;
        toml::from_str(&text).map_err(|e| RobotError::Config(format!("{}: {e}", path.display())))
    }
}

/// One period's command: the arm SDK targets (vendor order) and the weight.
type Command = ([f64; ARM_SDK_JOINTS], f64);

/// What the sender thread publishes: queued commands one per period, then
/// the last one again while its weight is above zero.
struct Outbox {
    queue: VecDeque<Command>,
    last: Command,
    mode_machine: u8,
    gains: Gains,
    quit: bool,
    error: Option<String>,
}

/// The DDS side: the SDK's topics are ROS-style names (`rt/` prefix, type
/// `unitree_hg::msg::dds_::LowCmd_`), so a ROS 2 node carries them.
struct Link {
    node: DdsNode,
    states: Subscription<LowState>,
    outbox: Arc<Mutex<Outbox>>,
    sender: Option<JoinHandle<()>>,
}

/// Publishes the outbox every period until told to quit with the arms released.
fn sender(commands: Publisher<LowCmdWire>, outbox: Arc<Mutex<Outbox>>) {
    let start = Instant::now();
    for k in 0.. {
        pace(start, k);
        let mut o = outbox.lock().expect("outbox");
        if let Some(next) = o.queue.pop_front() {
            o.last = next;
        } else if o.last.1 <= 0.0 {
            if o.quit {
                return;
            }
            continue;
        }
        let cmd = arm_sdk_command(&o.last.0, o.last.1, o.gains, o.mode_machine);
        if let Err(e) = commands.publish(LowCmdWire::from(&cmd)) {
            o.error = Some(format!("rt/arm_sdk: {e:?}"));
        }
    }
}

/// A Unitree G1's waist and arms as a [`Robot`].
pub struct G1Robot {
    embodiment: Embodiment,
    settings: G1Settings,
    link: Option<Link>,
    camera: ImageSource,
    speed_scale: f64,
    cancel: Cancel,
    /// Per arm SDK slot, the embodiment column with that joint.
    columns: [Option<usize>; ARM_SDK_JOINTS],
    /// The joint vector as last measured.
    joints: Vec<f64>,
    /// The arm SDK joints as last measured, vendor order.
    measured: [f64; ARM_SDK_JOINTS],
    mode_machine: u8,
    last_state_at: Option<Instant>,
    crc_rejects: usize,
    /// The blend weight and targets of the last command planned.
    last: Command,
}

impl G1Robot {
    /// Joins the robot's DDS domain and waits for its state and for its
    /// `rt/arm_sdk` reader.
    pub fn connect(
        e: &Embodiment,
        settings: G1Settings,
        camera: ImageSource,
        speed_scale: f64,
        cancel: Cancel,
    ) -> Result<Self, RobotError> {
        let mut robot = Self::new(e, settings, camera, speed_scale, cancel)?;
        let mut node = robot.settings.network.node("physical_agent_g1")?;
        let commands = node.publisher("/arm_sdk", "unitree_hg", "LowCmd")?;
        let states = node.subscription("/lowstate", "unitree_hg", "LowState")?;
        let outbox = Arc::new(Mutex::new(Outbox {
            queue: VecDeque::new(),
            last: (robot.measured, 0.0),
            mode_machine: 0,
            gains: Gains {
                kp: robot.settings.kp,
                kd: robot.settings.kd,
            },
            quit: false,
            error: None,
        }));
        let o = outbox.clone();
        let sender = std::thread::Builder::new()
            .name("g1-arm-sdk".into())
            .spawn(move || sender(commands, o))?;
        robot.link = Some(Link {
            node,
            states,
            outbox,
            sender: Some(sender),
        });
        let wait = robot.settings.connect_timeout_s;
        robot.fresh_state(wait)?;
        robot
            .link
            .as_ref()
            .expect("connected")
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
        camera: ImageSource,
        speed_scale: f64,
    ) -> Result<Self, RobotError> {
        Self::new(e, settings, camera, speed_scale, Cancel::new())
    }

    fn new(
        e: &Embodiment,
        settings: G1Settings,
        camera: ImageSource,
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
            camera,
            speed_scale,
            cancel,
            columns,
            joints,
            measured,
            mode_machine: 0,
            last_state_at: None,
            crc_rejects: 0,
            last: (measured, 0.0),
        })
    }

    /// The speed scale a first run should use.
    pub fn first_use_speed_scale() -> f64 {
        FIRST_USE_SPEED_SCALE
    }

    /// Takes every state that arrived; whether a valid one did.
    fn drain(&mut self) -> Result<bool, RobotError> {
        let Some(link) = &self.link else {
            return Ok(false);
        };
        let mut newest = None;
        loop {
            match link.states.take() {
                Ok(Some((s, _))) => {
                    if self.settings.check_state_crc && s.crc != s.checksum() {
                        self.crc_rejects += 1;
                    } else {
                        newest = Some(s);
                    }
                }
                Ok(None) => break,
                Err(e) => return Err(RobotError::Protocol(format!("rt/lowstate: {e:?}"))),
            }
        }
        let Some(s) = newest else {
            return Ok(false);
        };
        self.mode_machine = s.mode_machine;
        for (slot, col) in self.columns.iter().enumerate() {
            let q = s.motor(FIRST_ARM_SDK_JOINT + slot).q as f64;
            self.measured[slot] = q;
            if let Some(k) = col {
                self.joints[*k] = q;
            }
        }
        self.last_state_at = Some(Instant::now());
        Ok(true)
    }

    /// Waits up to `wait_s` for a state newer than the timeout.
    fn fresh_state(&mut self, wait_s: f64) -> Result<Vec<f64>, RobotError> {
        if self.link.is_none() {
            return Ok(self.joints.clone());
        }
        let start = Instant::now();
        loop {
            self.drain()?;
            if self
                .last_state_at
                .is_some_and(|t| t.elapsed().as_secs_f64() <= self.settings.timeout_s)
            {
                return Ok(self.joints.clone());
            }
            if start.elapsed().as_secs_f64() > wait_s {
                let crc = if self.crc_rejects > 0 {
                    format!(" ({} states dropped for a wrong CRC)", self.crc_rejects)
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
            let mut o = link.outbox.lock().expect("outbox");
            o.mode_machine = self.mode_machine;
            o.queue.extend(commands.iter().copied());
        }
    }

    /// Commands queued and not yet sent, and the sender's error if any.
    fn pending(&self) -> (usize, Option<String>) {
        self.link.as_ref().map_or((0, None), |l| {
            let o = l.outbox.lock().expect("outbox");
            (o.queue.len(), o.error.clone())
        })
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
            let mut o = link.outbox.lock().expect("outbox");
            o.queue.clear();
            let (hold, from) = o.last;
            if from <= 0.0 {
                return;
            }
            let ramp: Vec<Command> = weight_ramp(from, 0.0, self.settings.ramp_s * from)
                .into_iter()
                .map(|w| (hold, w))
                .collect();
            o.queue.extend(ramp.iter().copied());
            ramp
        };
        let deadline = Instant::now() + Duration::from_secs_f64(ramp.len() as f64 * PERIOD_S + 1.0);
        while self.pending().0 > 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_secs_f64(crate::dds::LINGER_S));
    }

    /// The per-period commands of a motion: the weight up holding the start
    /// (unless the arms are held already), the trajectory, and, if so set,
    /// the weight down holding its end.
    fn commands(&self, t: &Trajectory) -> Vec<([f64; ARM_SDK_JOINTS], f64)> {
        let at = |row: &[f64]| -> [f64; ARM_SDK_JOINTS] {
            std::array::from_fn(|s| self.columns[s].map_or(self.measured[s], |k| row[k]))
        };
        let start = self.measured;
        let end = at(&t.sample(t.duration_s()));
        let from = self.last.1;
        let up = if from < 1.0 {
            weight_ramp(from, 1.0, self.settings.ramp_s * (1.0 - from))
        } else {
            Vec::new()
        };
        let n = (t.duration_s() / PERIOD_S).ceil() as usize;
        let motion = (1..=n).map(|k| {
            (
                at(&t.sample((k as f64 * PERIOD_S).min(t.duration_s()))),
                1.0,
            )
        });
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
        let positions = self.fresh_state(self.settings.timeout_s * 4.0)?;
        Ok(Observation {
            image: self.camera.frame()?,
            joints: JointState {
                names: self.embodiment.joint_names(),
                positions,
            },
        })
    }

    fn execute(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let measured = self.fresh_state(self.settings.timeout_s * 4.0)?;
        let cols: Vec<usize> = self.columns.iter().flatten().copied().collect();
        let limits = self.embodiment.joint_limits();
        if let Some(why) = refusal_of_columns(t, &cols, &limits, self.speed_scale, &measured) {
            return Err(pa_core::Error::Robot(format!(
                "refused, nothing sent: {why}"
            )));
        }
        let undriven: Vec<&str> = t
            .joint_names
            .iter()
            .enumerate()
            .filter(|(k, _)| !cols.contains(k))
            .map(|(_, n)| n.as_str())
            .collect();
        let mut events = Vec::new();
        if !undriven.is_empty() {
            events.push(format!(
                "the arm SDK does not drive {}; their targets were dropped",
                undriven.join(", ")
            ));
        }
        let plan = self.commands(t);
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
            return Ok(ExecutionReport {
                executed: t.clone(),
                events,
            });
        }
        self.queue(&plan);
        let start = Instant::now();
        let mut times = Vec::new();
        let mut rows = Vec::new();
        let mut last_state = Instant::now();
        let timeout = Duration::from_secs_f64(self.settings.timeout_s);
        loop {
            std::thread::sleep(Duration::from_millis(2));
            let (left, sender_error) = self.pending();
            let failure = if self.cancel.is_cancelled() {
                Some(RobotError::Stopped(
                    "stopped by the user; the arms were handed back".into(),
                ))
            } else if let Some(e) = sender_error {
                Some(RobotError::Connection(e))
            } else {
                match self.drain() {
                    Ok(true) => {
                        last_state = Instant::now();
                        times.push(start.elapsed().as_secs_f64());
                        rows.push(self.joints.clone());
                        None
                    }
                    Ok(false) if last_state.elapsed() > timeout => {
                        Some(RobotError::Stalled(format!(
                            "no valid message on rt/lowstate for {:.2} s during the motion",
                            last_state.elapsed().as_secs_f64()
                        )))
                    }
                    Ok(false) => None,
                    Err(e) => Some(e),
                }
            };
            if let Some(e) = failure {
                self.release();
                return Err(e.into());
            }
            if left == 0 {
                break;
            }
        }
        events.push(format!(
            "{} rt/arm_sdk commands, {} states recorded",
            plan.len(),
            times.len()
        ));
        Ok(ExecutionReport {
            executed: Trajectory {
                joint_names: self.embodiment.joint_names(),
                times_s: times,
                positions: rows,
            },
            events,
        })
    }
}

impl Drop for G1Robot {
    /// The arms are handed back before the connection goes.
    fn drop(&mut self) {
        self.release();
        if let Some(link) = self.link.as_mut() {
            link.outbox.lock().expect("outbox").quit = true;
            if let Some(h) = link.sender.take() {
                let _ = h.join();
            }
        }
    }
}
