//! The UR driver's settings file (`--robot-config`): per arm, its gripper
//! and how closely it must follow. Without one every arm has no gripper
//! and the default tolerances.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use pa_core::{Embodiment, Tolerances};

use super::UrConnection;
use crate::gripper::robotiq::RobotiqSettings;
use crate::gripper::GripperTolerances;
use crate::RobotError;

/// One arm's settings (`[arms.left]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrArmSettings {
    /// A Robotiq 2F gripper on the controller's URCap (`[arms.left.robotiq]`).
    #[serde(default)]
    pub robotiq: Option<RobotiqSettings>,
    /// How the gripper's motions are judged (`[arms.left.gripper_tolerances]`).
    #[serde(default)]
    pub gripper_tolerances: GripperTolerances,
    /// How closely the arm's joints must follow (`[arms.left.tolerances]`).
    #[serde(default)]
    pub tolerances: Option<Tolerances>,
    /// The controller's RTDE port where it is not 30004 (a simulator
    /// behind a port mapping).
    #[serde(default)]
    pub rtde_port: Option<u16>,
    /// Its script port (the secondary interface) where it is not 30002.
    #[serde(default)]
    pub script_port: Option<u16>,
    /// Longest gap in the 125 Hz state stream, and longest a target may go
    /// unechoed, during a motion before the stop path, seconds (0.1 by
    /// default; the follower's own watchdog stops the arm after 96 ms
    /// whatever this says). Raise it only for a simulator on a loaded machine.
    #[serde(default)]
    pub stall_timeout_s: Option<f64>,
}

/// The UR driver's settings: per arm, by the embodiment's arm names.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrSettings {
    /// Per arm.
    #[serde(default)]
    pub arms: BTreeMap<String, UrArmSettings>,
    /// The cameras (`[cameras.NAME]`: source, view, timings).
    #[serde(default)]
    pub cameras: BTreeMap<String, crate::camera::CameraSettings>,
}

impl UrSettings {
    /// Reads a settings file, checked against `e`'s arms.
    pub fn load(path: &std::path::Path, e: &Embodiment) -> Result<Self, RobotError> {
        let bad = |why: String| RobotError::Config(format!("{}: {why}", path.display()));
        let text = std::fs::read_to_string(path).map_err(|err| bad(err.to_string()))?;
        let s: Self = toml::from_str(&text).map_err(|err| bad(err.to_string()))?;
        for (name, arm) in &s.arms {
            if !e.arms.iter().any(|a| &a.name == name) {
                let names: Vec<&str> = e.arms.iter().map(|a| a.name.as_str()).collect();
                return Err(bad(format!(
                    "{} has no arm \"{name}\" (its arms: {})",
                    e.name,
                    names.join(", ")
                )));
            }
            if let Some(why) = arm.robotiq.as_ref().and_then(RobotiqSettings::problem) {
                return Err(bad(format!("arms.{name}.robotiq: {why}")));
            }
            if let Some(why) = arm.tolerances.as_ref().and_then(Tolerances::problem) {
                return Err(bad(format!("arms.{name}: {why}")));
            }
            if arm
                .stall_timeout_s
                .is_some_and(|t| !(t.is_finite() && t > 0.0 && t <= 2.0))
            {
                return Err(bad(format!(
                    "arms.{name}.stall_timeout_s must be above 0 and at most 2 s"
                )));
            }
        }
        Ok(s)
    }

    /// Sets each arm's connection (one per arm of `e`, in its order).
    pub fn apply(&self, e: &Embodiment, connections: &mut [UrConnection]) {
        for (arm, c) in e.arms.iter().zip(connections) {
            if let Some(s) = self.arms.get(&arm.name) {
                c.robotiq = s.robotiq.clone();
                c.gripper_tolerances = s.gripper_tolerances;
                if let Some(t) = &s.tolerances {
                    c.tolerances = t.clone();
                }
                c.rtde_port = s.rtde_port.unwrap_or(c.rtde_port);
                if let Some(t) = s.stall_timeout_s {
                    c.stall_timeout = std::time::Duration::from_secs_f64(t);
                    c.echo_timeout = c.stall_timeout;
                }
                c.script_port = s.script_port.unwrap_or(c.script_port);
            }
        }
    }

    /// Each arm's RTDE port, for the preflight.
    pub fn rtde_ports(&self, e: &Embodiment) -> Vec<u16> {
        e.arms
            .iter()
            .map(|arm| {
                self.arms
                    .get(&arm.name)
                    .and_then(|s| s.rtde_port)
                    .unwrap_or(super::rtde::PORT)
            })
            .collect()
    }

    /// The grippers' addresses, host and port, for the preflight.
    pub fn gripper_addresses(&self, e: &Embodiment, hosts: &[String]) -> Vec<(String, u16)> {
        e.arms
            .iter()
            .zip(hosts)
            .filter_map(|(arm, host)| {
                let r = self.arms.get(&arm.name)?.robotiq.as_ref()?;
                Some((r.host.clone().unwrap_or_else(|| host.clone()), r.port))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_settings_file_gives_each_named_arm_its_gripper() {
        let e = pa_embodiment::shipped("ur3-bimanual").unwrap();
        let dir = std::env::temp_dir().join(format!("pa-ur-settings-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ur.toml");
        std::fs::write(
            &path,
            "[arms.left.robotiq]\nstroke_m = 0.14\nclosed_count = 228\n[arms.left.gripper_tolerances]\nstart_s = 0.3\n",
        )
        .unwrap();
        let s = UrSettings::load(&path, &e).unwrap();
        let mut c = vec![UrConnection::new("a"), UrConnection::new("b")];
        s.apply(&e, &mut c);
        let r = c[0].robotiq.as_ref().unwrap();
        assert_eq!((r.stroke_m, r.closed_count, r.port), (0.14, 228, 63352));
        assert_eq!(c[0].gripper_tolerances.start_s, 0.3);
        assert!(c[1].robotiq.is_none());
        assert_eq!(
            s.gripper_addresses(&e, &["a".into(), "b".into()]),
            [("a".to_string(), 63352)]
        );
        std::fs::write(&path, "[arms.middle.robotiq]\n").unwrap();
        let err = UrSettings::load(&path, &e).unwrap_err().to_string();
        assert!(err.contains("no arm \"middle\""), "{err}");
        std::fs::write(&path, "[arms.left.robotiq]\nstrok_m = 1\n").unwrap();
        assert!(UrSettings::load(&path, &e).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
