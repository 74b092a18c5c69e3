//! The ROS 2 driver's settings file: the DDS network, the interface, topics,
//! controllers, joint names, timeouts and tolerances.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use pa_core::{Embodiment, Tolerances};

use super::action::{ControlInterface, Rmw};
use super::gripper::Ros2GripperSettings;
use crate::dds::DdsNetwork;
use crate::gripper::GripperTolerances;
use crate::RobotError;

/// One `joint_trajectory_controller`: its command topic and the embodiment
/// joints it drives.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerTopic {
    /// The controller's trajectory topic, e.g. `/left_joint_trajectory_controller/joint_trajectory`.
    pub topic: String,
    /// Its `FollowJointTrajectory` action; by default the topic's, with
    /// `follow_joint_trajectory` for `joint_trajectory`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action: Option<String>,
    /// The embodiment's names of the joints it drives (a gripper column may
    /// be one, in the units the controller expects).
    pub joints: Vec<String>,
}

impl ControllerTopic {
    /// The controller's action name.
    pub fn action_name(&self) -> String {
        self.action
            .clone()
            .unwrap_or_else(|| match self.topic.strip_suffix("/joint_trajectory") {
                Some(controller) => format!("{controller}/follow_joint_trajectory"),
                None => format!("{}/follow_joint_trajectory", self.topic),
            })
    }
}

/// The ROS 2 driver's settings (a TOML file, `--robot-config`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Settings {
    /// DDS domain and interface.
    #[serde(default, flatten)]
    pub network: DdsNetwork,
    /// Goals on each controller's action (the default) or its topic.
    #[serde(default)]
    pub control: ControlInterface,
    /// The middleware the robot's nodes run (`fastrtps` or `cyclonedds`):
    /// how the action's service replies are paired with requests.
    #[serde(default)]
    pub rmw: Rmw,
    /// The joint state topic.
    #[serde(default = "default_joint_states")]
    pub joint_states_topic: String,
    /// A `sensor_msgs/Image` topic for the observation's frame (a camera
    /// standing for the run's view; `[cameras.NAME]` names more, and
    /// compressed ones).
    #[serde(default)]
    pub image_topic: Option<String>,
    /// The cameras (`[cameras.NAME]`: source, view, timings).
    #[serde(default)]
    pub cameras: BTreeMap<String, crate::camera::CameraSettings>,
    /// The controllers; by default one per arm,
    /// `/{arm}_joint_trajectory_controller/joint_trajectory`, driving its
    /// joints (not the gripper).
    #[serde(default)]
    pub controllers: Vec<ControllerTopic>,
    /// The robot's names for the embodiment's joints where they differ
    /// (`left_shoulder_pan = "left_shoulder_pan_joint"`).
    #[serde(default)]
    pub ros_names: BTreeMap<String, String>,
    /// Longest gap in the joint state stream before the stop path, seconds.
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// How closely the joints must follow (the `[tolerances]` table).
    #[serde(default)]
    pub tolerances: Tolerances,
    /// Longest wait for discovery: the joint state and every controller's
    /// subscription, seconds.
    #[serde(default = "default_connect_timeout")]
    pub connect_timeout_s: f64,
    /// How far ahead of sending every controller's trajectory is stamped to
    /// start (all with one stamp on the robot's clock, read off the joint
    /// state's stamps, so that the arms start together), seconds. It must
    /// cover sending every goal and their acceptance.
    #[serde(default = "default_start_lead")]
    pub start_lead_s: f64,
    /// The arms' gripper controllers (`[[grippers]]`), each driven through
    /// its `GripperCommand` action; an arm without one has its opening
    /// targets dropped.
    #[serde(default)]
    pub grippers: Vec<Ros2GripperSettings>,
    /// How the grippers' motions are judged (`[gripper_tolerances]`); its
    /// `settle_s` (2 s here) must exceed the controllers' `stall_timeout`
    /// (1 s by default), after which a grasp's goal ends stalled.
    #[serde(default = "default_gripper_tolerances")]
    pub gripper_tolerances: GripperTolerances,
}

fn default_joint_states() -> String {
    "/joint_states".into()
}
fn default_timeout() -> f64 {
    0.25
}
fn default_connect_timeout() -> f64 {
    10.0
}
fn default_start_lead() -> f64 {
    0.1
}
fn default_gripper_tolerances() -> GripperTolerances {
    GripperTolerances {
        settle_s: 2.0,
        ..Default::default()
    }
}

impl Ros2Settings {
    /// The cameras these settings name: `[cameras]`, and `image_topic` (as
    /// camera `image_topic`, standing for `view`, its first frame awaited
    /// as long as discovery).
    pub fn camera_settings(&self, view: &str) -> BTreeMap<String, crate::camera::CameraSettings> {
        let mut cameras = self.cameras.clone();
        if let Some(topic) = &self.image_topic {
            let mut c = crate::camera::CameraSettings::new(&format!("ros2:{topic}"), view);
            c.first_frame_timeout_s = self.connect_timeout_s;
            cameras.entry("image_topic".into()).or_insert(c);
        }
        cameras
    }

    /// The defaults for `e`: one controller per arm.
    pub fn for_embodiment(e: &Embodiment) -> Self {
        Self {
            network: DdsNetwork::default(),
            control: ControlInterface::default(),
            rmw: Rmw::default(),
            joint_states_topic: default_joint_states(),
            image_topic: None,
            cameras: BTreeMap::new(),
            controllers: default_controllers(e),
            ros_names: BTreeMap::new(),
            timeout_s: default_timeout(),
            tolerances: Tolerances::default(),
            connect_timeout_s: default_connect_timeout(),
            start_lead_s: default_start_lead(),
            grippers: Vec::new(),
            gripper_tolerances: default_gripper_tolerances(),
        }
    }

    /// Reads a settings file; controllers left out get the defaults for `e`.
    pub fn load(path: &std::path::Path, e: &Embodiment) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path)
            .map_err(|err| RobotError::Config(format!("{}: {err}", path.display())))?;
        let mut s: Self = toml::from_str(&text)
            .map_err(|err| RobotError::Config(format!("{}: {err}", path.display())))?;
        if s.controllers.is_empty() {
            s.controllers = default_controllers(e);
        }
        if let Some(why) = s.tolerances.problem() {
            return Err(RobotError::Config(format!("{}: {why}", path.display())));
        }
        if !(s.start_lead_s.is_finite() && (0.01..=2.0).contains(&s.start_lead_s)) {
            return Err(RobotError::Config(format!(
                "{}: start_lead_s must be within 0.01 to 2 s, got {}",
                path.display(),
                s.start_lead_s
            )));
        }
        Ok(s)
    }

    /// The robot's name for embodiment joint `name`.
    pub fn ros_name<'a>(&'a self, name: &'a str) -> &'a str {
        self.ros_names.get(name).map_or(name, String::as_str)
    }
}

fn default_controllers(e: &Embodiment) -> Vec<ControllerTopic> {
    let torso = e.torso.iter().map(|t| ControllerTopic {
        topic: "/torso_joint_trajectory_controller/joint_trajectory".into(),
        joints: t.joint_names.clone(),
        action: None,
    });
    torso
        .chain(e.arms.iter().map(|a| ControllerTopic {
            topic: format!("/{}_joint_trajectory_controller/joint_trajectory", a.name),
            joints: a.joint_names.clone(),
            action: None,
        }))
        .collect()
}
