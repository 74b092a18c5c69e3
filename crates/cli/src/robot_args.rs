//! `--robot`: which robot executes the loop's trajectories. The simulated
//! world by default; a real driver (see `pa_robots::open`) by address,
//! connected or as a dry run. With the embedded stand-in models the
//! simulated world stays the models' world and becomes the real robot's
//! twin (`pa_agent::TwinRobot`).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use pa_agent::TwinRobot;
use pa_core::{Cancel, Embodiment, Robot};
use pa_robots::open::{DriverAddress, DriverRequest, ADDRESSES};
use pa_robots::safety::FIRST_USE_SPEED_SCALE;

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

/// The robot of a run, resolved from the flags: the simulated world
/// (`None`) or a real driver.
#[derive(Clone, Debug, Default)]
pub struct RobotChoice {
    /// The driver, when a real robot executes.
    pub driver: Option<DriverRequest>,
}

impl RobotArgs {
    /// The choice, or an error naming the flag that does not fit.
    pub fn resolve(&self) -> Result<RobotChoice> {
        if self.robot == "sim" {
            if self.dry_run || self.robot_config.is_some() || self.camera.is_some() {
                bail!("--dry-run, --robot-config and --camera are for a real robot (--robot {ADDRESSES})");
            }
            return Ok(RobotChoice::default());
        }
        let Some(address) = DriverAddress::parse(&self.robot) else {
            bail!("--robot {:?}: expected sim, {ADDRESSES}", self.robot);
        };
        if !address.takes_settings_file() && self.robot_config.is_some() {
            bail!(
                "--robot-config is for ros2 and g1-dds; the UR driver takes its hosts in --robot"
            );
        }
        Ok(RobotChoice {
            driver: Some(DriverRequest {
                address,
                settings: self.robot_config.clone(),
                camera: self.camera.clone(),
                dry_run: self.dry_run,
            }),
        })
    }
}

impl RobotChoice {
    /// Whether a real driver executes.
    pub fn is_real(&self) -> bool {
        self.driver.is_some()
    }

    /// Whether the real driver only checks and logs.
    pub fn dry_run(&self) -> bool {
        self.driver.as_ref().is_some_and(|d| d.dry_run)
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

    /// What can be checked before any work starts.
    pub fn preflight(&self, e: &Embodiment) -> Result<()> {
        if let Some(d) = &self.driver {
            d.preflight(e)?;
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
        match &self.driver {
            Some(d) => Ok(d.open(e, speed_scale, cancel)?),
            None => bail!("the simulated robot is not a driver"),
        }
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
    let driver = choice.driver(e, speed_scale, cancel).with_context(|| {
        let address = choice.driver.as_ref().map(|d| d.address.describe());
        format!("connecting to the robot ({})", address.unwrap_or_default())
    })?;
    Ok(if embedded_world_model {
        Box::new(TwinRobot::new(driver, sim, e))
    } else {
        driver
    })
}
