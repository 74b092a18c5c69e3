//! `--robot`: which robot executes the loop's trajectories, parsed into a
//! [`RobotChoice`] (see `pa_episode` for how a driver and its twin are put
//! together).

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use pa_episode::RobotChoice;
use pa_robots::open::{DriverAddress, DriverRequest, ADDRESSES};

/// The flags that choose the robot.
#[derive(Args, Clone, Debug, Default)]
pub struct RobotArgs {
    /// The robot that executes: sim (the embedded world), ros2 (any robot
    /// under ros2_control), ur-rtde://HOST[,HOST...] (one UR controller per
    /// arm) or g1-dds (a Unitree G1's arm SDK).
    #[arg(long, default_value = "sim")]
    pub robot: String,
    /// The driver's settings file (TOML): for ros2 its topics, joint names
    /// and DDS domain; for ur-rtde each arm's gripper (a Robotiq on the
    /// URCap) and tolerances; for g1-dds its gains, ramp and network
    /// interface.
    #[arg(long, value_name = "FILE")]
    pub robot_config: Option<PathBuf>,
    /// A PNG file or folder of PNGs for the robot's camera frames, in
    /// place of the cameras its settings file names (offline runs).
    #[arg(long, value_name = "PATH")]
    pub camera: Option<PathBuf>,
    /// Check every trajectory as the driver would and log what would be
    /// sent, without connecting to the robot.
    #[arg(long)]
    pub dry_run: bool,
}

impl RobotArgs {
    /// The choice, or an error naming the flag that does not fit; the
    /// robot's camera standing for `view` is the loop's.
    pub fn resolve(&self, view: &str) -> Result<RobotChoice> {
        if self.robot == "sim" {
            if self.dry_run || self.robot_config.is_some() || self.camera.is_some() {
                bail!("--dry-run, --robot-config and --camera are for a real robot (--robot {ADDRESSES})");
            }
            return Ok(RobotChoice::default());
        }
        let Some(address) = DriverAddress::parse(&self.robot) else {
            bail!("--robot {:?}: expected sim, {ADDRESSES}", self.robot);
        };
        Ok(RobotChoice {
            driver: Some(DriverRequest {
                address,
                settings: self.robot_config.clone(),
                camera: self.camera.clone(),
                dry_run: self.dry_run,
                view: view.to_string(),
            }),
        })
    }
}
