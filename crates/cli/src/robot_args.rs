//! `--robot`: which robot executes the loop's trajectories. The simulated
//! world by default; a real driver (ROS 2, UR over RTDE, the G1's SDK) by
//! name, connected or as a dry run. With the embedded stand-in models the
//! simulated world stays the models' world and becomes the real robot's
//! twin: every trajectory goes to the real robot first, then to the twin.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use pa_core::{
    Cancel, Embodiment, ExecutionFault, ExecutionReport, FaultKind, Observation, Robot, Trajectory,
};
use pa_robots::camera::ImageSource;
use pa_robots::g1::{G1Robot, G1Settings};
use pa_robots::ros2::{Ros2Robot, Ros2Settings};
use pa_robots::safety::{FIRST_USE_SPEED_SCALE, START_TOLERANCE_RAD};
use pa_robots::ur::{UrConnection, UrRobot};

/// The flags that choose the robot.
#[derive(Args, Clone, Debug, Default)]
pub struct RobotArgs {
    /// The robot that executes: sim (the embedded world), ros2 (any robot
    /// under ros2_control), ur-rtde://HOST[,HOST...] (one UR controller per
    /// arm) or g1-dds (a Unitree G1's arm SDK).
    #[arg(long, default_value = "sim")]
    pub robot: String,
    /// The driver's settings file (TOML): for ros2 its topics, joint names
    /// and DDS domain; for g1-dds its gains, ramp and network interface.
    #[arg(long, value_name = "FILE")]
    pub robot_config: Option<PathBuf>,
    /// A PNG file or folder of PNGs for the robot's camera frames (when no
    /// image topic is configured, and in dry runs).
    #[arg(long, value_name = "PATH")]
    pub camera: Option<PathBuf>,
    /// Check every trajectory as the driver would and log what would be
    /// sent, without connecting to the robot.
    #[arg(long)]
    pub dry_run: bool,
}

/// A robot chosen by `--robot`.
#[derive(Clone, Debug, PartialEq)]
pub enum RobotTarget {
    /// The embedded simulated world.
    Sim,
    /// A robot under ros2_control.
    Ros2,
    /// UR controllers, one per arm, at these hosts.
    UrRtde(Vec<String>),
    /// A Unitree G1 over its SDK topics.
    G1Dds,
}

impl RobotTarget {
    /// Reads `--robot`.
    pub fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "sim" => Self::Sim,
            "ros2" => Self::Ros2,
            "g1-dds" => Self::G1Dds,
            _ => match s.strip_prefix("ur-rtde://") {
                Some(hosts) if !hosts.is_empty() => {
                    Self::UrRtde(hosts.split(',').map(|h| h.trim().to_string()).collect())
                }
                _ => bail!("--robot {s:?}: expected sim, ros2, ur-rtde://HOST[,HOST...] or g1-dds"),
            },
        })
    }
}

/// The robot of a run, resolved from the flags.
#[derive(Clone, Debug)]
pub struct RobotChoice {
    /// Which robot.
    pub target: RobotTarget,
    /// The driver's settings file.
    pub config: Option<PathBuf>,
    /// Camera frames from files.
    pub camera: Option<PathBuf>,
    /// Check and log, never send.
    pub dry_run: bool,
}

impl Default for RobotChoice {
    fn default() -> Self {
        Self {
            target: RobotTarget::Sim,
            config: None,
            camera: None,
            dry_run: false,
        }
    }
}

impl RobotArgs {
    /// The choice, or an error naming the flag that does not fit.
    pub fn resolve(&self) -> Result<RobotChoice> {
        let target = RobotTarget::parse(&self.robot)?;
        if target == RobotTarget::Sim
            && (self.dry_run || self.robot_config.is_some() || self.camera.is_some())
        {
            bail!("--dry-run, --robot-config and --camera are for a real robot (--robot ros2, ur-rtde://HOST or g1-dds)");
        }
        if matches!(target, RobotTarget::UrRtde(_)) && self.robot_config.is_some() {
            bail!(
                "--robot-config is for ros2 and g1-dds; the UR driver takes its hosts in --robot"
            );
        }
        Ok(RobotChoice {
            target,
            config: self.robot_config.clone(),
            camera: self.camera.clone(),
            dry_run: self.dry_run,
        })
    }
}

impl RobotChoice {
    /// Whether a real driver executes.
    pub fn is_real(&self) -> bool {
        self.target != RobotTarget::Sim
    }

    /// The speed scale when none is given: the limits in full in the
    /// simulator, a quarter of them on a real robot.
    pub fn default_speed_scale(&self) -> f64 {
        if self.is_real() {
            FIRST_USE_SPEED_SCALE
        } else {
            1.0
        }
    }

    /// What can be checked before any work starts (training an adapter
    /// takes minutes): the camera source a driver needs, and its settings
    /// file.
    pub fn preflight(&self, e: &Embodiment) -> Result<()> {
        if let Some(p) = &self.camera {
            ImageSource::open(p)?;
        }
        match &self.target {
            RobotTarget::Sim => {}
            RobotTarget::Ros2 => {
                let settings = match &self.config {
                    Some(p) => Ros2Settings::load(p, e)?,
                    None => Ros2Settings::for_embodiment(e),
                };
                if settings.image_topic.is_none() && self.camera.is_none() {
                    bail!("--camera PATH is needed: the ROS 2 settings name no image topic");
                }
                if self.dry_run && self.camera.is_none() {
                    bail!("--camera PATH is needed: a dry run reads no image topic");
                }
            }
            RobotTarget::UrRtde(_) | RobotTarget::G1Dds => {
                if let (RobotTarget::G1Dds, Some(p)) = (&self.target, &self.config) {
                    G1Settings::load(p)?;
                }
                if self.camera.is_none() {
                    bail!("--camera PATH is needed: this driver has no camera stream of its own");
                }
            }
        }
        Ok(())
    }

    /// Connects the driver (or sets up its dry run) for embodiment `e`.
    pub fn driver(
        &self,
        e: &Embodiment,
        speed_scale: f64,
        cancel: &Cancel,
    ) -> Result<Box<dyn Robot>> {
        let camera = match &self.camera {
            Some(p) => Some(ImageSource::open(p)?),
            None => None,
        };
        let needs_camera = |camera: Option<ImageSource>| {
            camera.ok_or_else(|| {
                anyhow::anyhow!(
                    "--camera PATH is needed: this driver has no camera stream of its own"
                )
            })
        };
        Ok(match &self.target {
            RobotTarget::Sim => bail!("the simulated robot is not a driver"),
            RobotTarget::Ros2 => {
                let settings = match &self.config {
                    Some(p) => Ros2Settings::load(p, e)?,
                    None => Ros2Settings::for_embodiment(e),
                };
                if self.dry_run {
                    Box::new(Ros2Robot::dry_run(e, settings, camera, speed_scale)?)
                } else {
                    Box::new(Ros2Robot::connect(
                        e,
                        settings,
                        camera,
                        speed_scale,
                        cancel.clone(),
                    )?)
                }
            }
            RobotTarget::UrRtde(hosts) => {
                let connections = hosts.iter().map(|h| UrConnection::new(h)).collect();
                let camera = needs_camera(camera)?;
                if self.dry_run {
                    Box::new(UrRobot::dry_run(e, connections, camera, speed_scale)?)
                } else {
                    Box::new(UrRobot::connect(
                        e,
                        connections,
                        camera,
                        speed_scale,
                        cancel.clone(),
                    )?)
                }
            }
            RobotTarget::G1Dds => {
                let settings = match &self.config {
                    Some(p) => G1Settings::load(p)?,
                    None => G1Settings::default(),
                };
                let camera = needs_camera(camera)?;
                if self.dry_run {
                    Box::new(G1Robot::dry_run(e, settings, camera, speed_scale)?)
                } else {
                    Box::new(G1Robot::connect(
                        e,
                        settings,
                        camera,
                        speed_scale,
                        cancel.clone(),
                    )?)
                }
            }
        })
    }
}

/// A real robot with the simulated world as its twin, for the embedded
/// stand-in models (which see and imagine the simulated scene): each
/// trajectory runs on the real robot first (its driver checks it and may
/// refuse it, ending the run), then in the twin. An observation is the
/// twin's frame with the real robot's joints (the grippers' from the twin,
/// as no driver reports them yet), so every trajectory starts where the
/// real robot is.
pub struct TwinRobot {
    real: Box<dyn Robot>,
    twin: Box<dyn Robot>,
    embodiment: Embodiment,
    /// Columns taken from the twin (the grippers).
    twin_columns: Vec<usize>,
    observed: bool,
}

/// Largest distance between the real robot's joints and its twin's after a
/// motion before the attempt is an execution failure, radians.
pub const TWIN_TOLERANCE_RAD: f64 = 0.1;

impl TwinRobot {
    /// `real`, mirrored by `twin`, for embodiment `e`.
    pub fn new(real: Box<dyn Robot>, twin: Box<dyn Robot>, e: &Embodiment) -> Self {
        let twin_columns = (0..e.arms.len())
            .map(|a| e.arm_offset(a) + e.arms[a].joint_names.len())
            .collect();
        Self {
            real,
            twin,
            embodiment: e.clone(),
            twin_columns,
            observed: false,
        }
    }
}

impl Robot for TwinRobot {
    fn name(&self) -> String {
        format!("{} (twin: {})", self.real.name(), self.twin.name())
    }

    fn joint_names(&self) -> Vec<String> {
        self.twin.joint_names()
    }

    fn observe(&mut self) -> pa_core::Result<Observation> {
        let real = self.real.observe()?;
        let mut twin = self.twin.observe()?;
        let apart = real
            .joints
            .positions
            .iter()
            .zip(&twin.joints.positions)
            .enumerate()
            .filter(|(k, _)| !self.twin_columns.contains(k))
            .map(|(k, (r, s))| (k, *r, *s))
            .max_by(|a, b| (a.1 - a.2).abs().total_cmp(&(b.1 - b.2).abs()));
        if let Some((k, r, s)) = apart.filter(|(_, r, s)| (r - s).abs() > START_TOLERANCE_RAD) {
            let name = &twin.joints.names[k];
            if !self.observed {
                return Err(pa_core::Error::Robot(format!(
                    "the robot's {name} is at {r:.3} rad, its simulated twin's at {s:.3}: move the robot to the embodiment's ready pose first"
                )));
            }
            tracing::warn!(
                "the robot and its twin differ by {:.3} rad at {name}",
                (r - s).abs()
            );
        }
        self.observed = true;
        for (k, q) in twin.joints.positions.iter_mut().enumerate() {
            if !self.twin_columns.contains(&k) {
                *q = real.joints.positions[k];
            }
        }
        Ok(twin)
    }

    /// The real robot first (a fault there ends the attempt before the
    /// twin moves), then the twin; robot and twin must end within
    /// [`TWIN_TOLERANCE_RAD`] of each other, or the attempt is an execution
    /// failure: the twin's scene no longer shows the robot's.
    fn execute(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let real = self.real.execute(t)?;
        let twin = self.twin.execute(t)?;
        let mut events: Vec<String> = twin.events;
        events.extend(real.events.iter().map(|e| format!("robot: {e}")));
        let executed = if real.executed.times_s.is_empty() {
            twin.executed.clone()
        } else {
            real.executed.clone()
        };
        let apart = match (
            real.executed.positions.last(),
            twin.executed.positions.last(),
        ) {
            (Some(r), Some(s)) => (0..r.len().min(s.len()))
                .filter(|k| !self.twin_columns.contains(k))
                .map(|k| (k, r[k], s[k]))
                .max_by(|a, b| (a.1 - a.2).abs().total_cmp(&(b.1 - b.2).abs())),
            _ => None,
        };
        if let Some((k, r, s)) = apart.filter(|(_, r, s)| (r - s).abs() > TWIN_TOLERANCE_RAD) {
            let e = &self.embodiment;
            let arm = (0..e.arms.len())
                .find(|&a| {
                    (e.arm_offset(a)..=e.arm_offset(a) + e.arms[a].joint_names.len()).contains(&k)
                })
                .map_or_else(|| "torso".to_string(), |a| e.arms[a].name.clone());
            let fault = ExecutionFault {
                kind: FaultKind::TwinMismatch,
                arm: Some(arm),
                source: Some(self.real.name()),
                joint: Some(t.joint_names[k].clone()),
                commanded_rad: Some(s),
                measured_rad: Some(r),
                at_s: Some(real.executed.duration_s()),
                message: format!(
                    "the robot and its simulated twin ended {:.3} rad apart (at most {TWIN_TOLERANCE_RAD} rad); the twin's scene no longer shows the robot's",
                    (r - s).abs()
                ),
            };
            return Err(ExecutionReport::failed(executed, events, fault));
        }
        Ok(ExecutionReport::completed(executed, events))
    }
}

/// Builds the loop's robot: the simulated one, the driver alone (with
/// remote models, which see the real camera), or the driver with the
/// simulated world as its twin (with the embedded models).
pub fn loop_robot(
    choice: &RobotChoice,
    e: &Embodiment,
    sim: Box<dyn Robot>,
    embedded_world_model: bool,
    speed_scale: f64,
    cancel: &Cancel,
) -> Result<Box<dyn Robot>> {
    if !choice.is_real() {
        return Ok(sim);
    }
    let driver = choice
        .driver(e, speed_scale, cancel)
        .with_context(|| format!("connecting to the robot ({})", describe(&choice.target)))?;
    Ok(if embedded_world_model {
        Box::new(TwinRobot::new(driver, sim, e))
    } else {
        driver
    })
}

fn describe(t: &RobotTarget) -> String {
    match t {
        RobotTarget::Sim => "sim".into(),
        RobotTarget::Ros2 => "ROS 2".into(),
        RobotTarget::UrRtde(h) => format!("UR RTDE at {}", h.join(", ")),
        RobotTarget::G1Dds => "G1 arm SDK".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_names_are_read_and_a_wrong_one_is_named() {
        assert_eq!(RobotTarget::parse("sim").unwrap(), RobotTarget::Sim);
        assert_eq!(RobotTarget::parse("ros2").unwrap(), RobotTarget::Ros2);
        assert_eq!(RobotTarget::parse("g1-dds").unwrap(), RobotTarget::G1Dds);
        assert_eq!(
            RobotTarget::parse("ur-rtde://10.0.0.2,10.0.0.3").unwrap(),
            RobotTarget::UrRtde(vec!["10.0.0.2".into(), "10.0.0.3".into()])
        );
        let err = RobotTarget::parse("ur-rtde://").unwrap_err().to_string();
        assert!(err.contains("ur-rtde://HOST"), "{err}");
        assert!(RobotTarget::parse("kuka").is_err());
    }
}
