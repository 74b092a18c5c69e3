//! The G1 driver's settings file: DDS network, gains, ramp, timeouts and
//! tolerances.

use serde::{Deserialize, Serialize};

use pa_core::Tolerances;

use std::collections::BTreeMap;

use super::command::Gains;
use super::hand::Dex3Settings;
use crate::dds::DdsNetwork;
use crate::gripper::GripperTolerances;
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
    /// Longest gap in `rt/lowstate` before the stop path, seconds (the
    /// robot publishes at 500 Hz), between motions too.
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// How closely the arms must follow (the `[tolerances]` table).
    #[serde(default)]
    pub tolerances: Tolerances,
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
    /// The Dex3-1 hands, by arm (`[hands.left]`, `[hands.right]`; an empty
    /// table takes the defaults); an arm without one has its opening
    /// targets dropped.
    #[serde(default)]
    pub hands: BTreeMap<String, Dex3Settings>,
    /// How the hands' motions are judged (`[gripper_tolerances]`).
    #[serde(default)]
    pub gripper_tolerances: GripperTolerances,
    /// The cameras (`[cameras.NAME]`: source, view, timings), the head
    /// camera among them.
    #[serde(default)]
    pub cameras: BTreeMap<String, crate::camera::CameraSettings>,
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
    0.1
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
            tolerances: Tolerances::default(),
            connect_timeout_s: default_connect_timeout(),
            check_state_crc: true,
            release_after_each_motion: false,
            hands: BTreeMap::new(),
            gripper_tolerances: GripperTolerances::default(),
            cameras: BTreeMap::new(),
        }
    }
}

impl G1Settings {
    /// Reads a settings file.
    pub fn load(path: &std::path::Path) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RobotError::Config(format!("{}: {e}", path.display())))?;
        let s: Self = toml::from_str(&text)
            .map_err(|e| RobotError::Config(format!("{}: {e}", path.display())))?;
        if let Some(why) = s.tolerances.problem() {
            return Err(RobotError::Config(format!("{}: {why}", path.display())));
        }
        Ok(s)
    }
}
