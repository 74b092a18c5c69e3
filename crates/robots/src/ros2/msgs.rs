//! The ROS 2 messages the driver sends and reads, field for field as their
//! `.msg` files declare them, so that their CDR encoding (serde through
//! RustDDS) is the bytes a ROS 2 node sends.

use serde::{Deserialize, Serialize};

use pa_core::Image as Frame;

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the Unix epoch.
    pub fn from_ns(ns: i64) -> Self {
        Self {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// Nanoseconds after the Unix epoch.
    pub fn as_ns(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

/// `builtin_interfaces/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Duration {
    /// `seconds` (not negative) as seconds and nanoseconds.
    pub fn from_seconds(seconds: f64) -> Self {
        let ns = (seconds.max(0.0) * 1e9).round() as i64;
        Self {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// The duration in seconds.
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time stamp; zero on a trajectory means "start now".
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: String,
}

/// `trajectory_msgs/JointTrajectoryPoint`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Radians (or metres for a prismatic joint), per joint.
    pub positions: Vec<f64>,
    /// Per joint, or empty.
    pub velocities: Vec<f64>,
    /// Per joint, or empty.
    pub accelerations: Vec<f64>,
    /// Per joint, or empty.
    pub effort: Vec<f64>,
    /// When this point is reached, counted from the trajectory's start.
    pub time_from_start: Duration,
}

/// `trajectory_msgs/JointTrajectory`: what a `joint_trajectory_controller`
/// follows on its `~/joint_trajectory` topic.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Stamp zero: start on receipt.
    pub header: Header,
    /// The controller's joint names, in the order of each point's values.
    pub joint_names: Vec<String>,
    /// The points, in time order.
    pub points: Vec<JointTrajectoryPoint>,
}

/// `sensor_msgs/JointState`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// When the state was measured.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, per name.
    pub position: Vec<f64>,
    /// Velocities, per name, or empty.
    pub velocity: Vec<f64>,
    /// Efforts, per name, or empty.
    pub effort: Vec<f64>,
}

/// `sensor_msgs/Image`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// When the frame was taken.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8` are read).
    pub encoding: String,
    /// Byte order of multi-byte channels.
    pub is_bigendian: u8,
    /// Bytes per row, padding included.
    pub step: u32,
    /// The pixels, row after row.
    pub data: Vec<u8>,
}

impl Image {
    /// The frame as RGB, or why it cannot be read.
    pub fn to_frame(&self) -> Result<Frame, String> {
        let (channels, order): (usize, [usize; 3]) = match self.encoding.as_str() {
            "rgb8" => (3, [0, 1, 2]),
            "bgr8" => (3, [2, 1, 0]),
            "rgba8" => (4, [0, 1, 2]),
            "bgra8" => (4, [2, 1, 0]),
            "mono8" => (1, [0, 0, 0]),
            other => {
                return Err(format!(
                    "image encoding \"{other}\" is not read (rgb8, bgr8, rgba8, bgra8, mono8 are)"
                ))
            }
        };
        let (w, h, step) = (
            self.width as usize,
            self.height as usize,
            self.step as usize,
        );
        if w == 0
            || h == 0
            || step < w * channels
            || self.data.len() < step * (h - 1) + w * channels
        {
            return Err(format!(
                "a {w} x {h} {} image with step {step} needs more than its {} bytes",
                self.encoding,
                self.data.len()
            ));
        }
        let mut rgb = Vec::with_capacity(w * h * 3);
        for row in self.data.chunks(step).take(h) {
            for px in row[..w * channels].chunks_exact(channels) {
                rgb.extend(order.iter().map(|&c| px[c]));
            }
        }
        Ok(Frame {
            width: self.width,
            height: self.height,
            rgb,
        })
    }
}

/// `sensor_msgs/CompressedImage`, as `image_transport`'s compressed plugin
/// publishes it on `<image>/compressed`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// When the frame was taken, on the camera machine's clock.
    pub header: Header,
    /// The encoding, e.g. `jpeg`, `png` or `rgb8; jpeg compressed bgr8`.
    pub format: String,
    /// The compressed image.
    pub data: Vec<u8>,
}

impl CompressedImage {
    /// The frame as RGB, or why it cannot be read (JPEG and PNG are).
    pub fn to_frame(&self) -> Result<Frame, String> {
        if self.format.contains("compressedDepth") {
            return Err(format!(
                "\"{}\" is a depth image: a colour topic is needed",
                self.format
            ));
        }
        let img = image::load_from_memory(&self.data)
            .map_err(|e| {
                format!(
                    "a \"{}\" image of {} bytes: {e}",
                    self.format,
                    self.data.len()
                )
            })?
            .to_rgb8();
        Ok(Frame {
            width: img.width(),
            height: img.height(),
            rgb: img.into_raw(),
        })
    }
}

/// `geometry_msgs/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// Metres (or metres per second, radians per second in a twist).
    pub x: f64,
    /// As `x`.
    pub y: f64,
    /// As `x`.
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// Vector part.
    pub x: f64,
    /// Vector part.
    pub y: f64,
    /// Vector part.
    pub z: f64,
    /// Scalar part.
    pub w: f64,
}

/// `geometry_msgs/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Metres.
    pub translation: Vector3,
    /// Unit quaternion.
    pub rotation: Quaternion,
}

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Metres per second.
    pub linear: Vector3,
    /// Radians per second.
    pub angular: Vector3,
}

/// `trajectory_msgs/MultiDOFJointTrajectoryPoint` (the driver sends none;
/// it is part of the action's layout).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectoryPoint {
    /// Per joint.
    pub transforms: Vec<Transform>,
    /// Per joint, or empty.
    pub velocities: Vec<Twist>,
    /// Per joint, or empty.
    pub accelerations: Vec<Twist>,
    /// From the trajectory's start.
    pub time_from_start: Duration,
}

/// `trajectory_msgs/MultiDOFJointTrajectory`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectory {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<MultiDofJointTrajectoryPoint>,
}

/// `control_msgs/JointTolerance`: how far a joint may be from its command
/// before the controller aborts (0 leaves the controller's default, -1 no
/// limit).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTolerance {
    /// The controller's joint name.
    pub name: String,
    /// Radians.
    pub position: f64,
    /// Radians per second.
    pub velocity: f64,
    /// Radians per second squared.
    pub acceleration: f64,
}

/// `control_msgs/JointComponentTolerance` (multi-DOF joints; none sent).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointComponentTolerance {
    /// The joint.
    pub joint_name: String,
    /// Which component (translation, rotation, ...).
    pub component: u16,
    /// Position tolerance.
    pub position: f64,
    /// Velocity tolerance.
    pub velocity: f64,
    /// Acceleration tolerance.
    pub acceleration: f64,
}

/// The goal of `control_msgs/action/FollowJointTrajectory`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGoal {
    /// What to follow.
    pub trajectory: JointTrajectory,
    /// Empty.
    pub multi_dof_trajectory: MultiDofJointTrajectory,
    /// Per joint, along the motion.
    pub path_tolerance: Vec<JointTolerance>,
    /// Empty.
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    /// Per joint, at the end.
    pub goal_tolerance: Vec<JointTolerance>,
    /// Empty.
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    /// How long after the trajectory's end the goal tolerance may take.
    pub goal_time_tolerance: Duration,
}

/// The result of `control_msgs/action/FollowJointTrajectory`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryResult {
    /// 0 successful; see [`error_code_name`].
    pub error_code: i32,
    /// The controller's words.
    pub error_string: String,
}

/// `error_code` of a [`FollowJointTrajectoryResult`] in words.
pub fn error_code_name(code: i32) -> &'static str {
    match code {
        0 => "successful",
        -1 => "invalid goal",
        -2 => "invalid joints",
        -3 => "old header timestamp",
        -4 => "path tolerance violated",
        -5 => "goal tolerance violated",
        _ => "unknown error code",
    }
}

/// The feedback of `control_msgs/action/FollowJointTrajectory`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedback {
    /// When.
    pub header: Header,
    /// The controller's joints.
    pub joint_names: Vec<String>,
    /// Where they should be.
    pub desired: JointTrajectoryPoint,
    /// Where they are.
    pub actual: JointTrajectoryPoint,
    /// `desired - actual`.
    pub error: JointTrajectoryPoint,
    /// Empty.
    pub multi_dof_joint_names: Vec<String>,
    /// Empty.
    pub multi_dof_desired: MultiDofJointTrajectoryPoint,
    /// Empty.
    pub multi_dof_actual: MultiDofJointTrajectoryPoint,
    /// Empty.
    pub multi_dof_error: MultiDofJointTrajectoryPoint,
}

/// `control_msgs/GripperCommand`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperCommand {
    /// The opening (metres) or finger angle (radians) to go to.
    pub position: f64,
    /// The largest effort to apply; 0 or less for no limit.
    pub max_effort: f64,
}

/// `control_msgs/action/GripperCommand` goal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperCommandGoal {
    /// Where to go.
    pub command: GripperCommand,
}

/// `control_msgs/action/GripperCommand` result and feedback.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperCommandResult {
    /// Where the gripper is.
    pub position: f64,
    /// The effort it applies.
    pub effort: f64,
    /// It stopped without reaching the goal (on an object, or blocked).
    pub stalled: bool,
    /// It is within the goal tolerance.
    pub reached_goal: bool,
}

/// `control_msgs/action/ParallelGripperCommand` goal.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParallelGripperCommandGoal {
    /// The finger joint's name and target (position; velocity and effort
    /// as the largest allowed, where given).
    pub command: JointState,
}

/// `control_msgs/action/ParallelGripperCommand` result and feedback.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParallelGripperCommandResult {
    /// The finger joint's state.
    pub state: JointState,
    /// It stopped without reaching the goal.
    pub stalled: bool,
    /// It is within the goal tolerance.
    pub reached_goal: bool,
}

impl ros2_client::Message for ParallelGripperCommandGoal {}
impl ros2_client::Message for ParallelGripperCommandResult {}
impl ros2_client::Message for GripperCommandGoal {}
impl ros2_client::Message for GripperCommandResult {}
impl ros2_client::Message for FollowJointTrajectoryGoal {}
impl ros2_client::Message for FollowJointTrajectoryResult {}
impl ros2_client::Message for FollowJointTrajectoryFeedback {}

#[cfg(test)]
mod tests {
    use super::*;

    /// CDR (little-endian, XCDR1) written out by hand: every primitive aligned
    /// to its size from the start of the payload, strings with their NUL
    /// counted, sequences prefixed by their length.
    #[derive(Default)]
    struct Cdr(Vec<u8>);

    impl Cdr {
        fn align(&mut self, n: usize) {
            while !self.0.len().is_multiple_of(n) {
                self.0.push(0);
            }
        }
        fn u32(&mut self, v: u32) {
            self.align(4);
            self.0.extend_from_slice(&v.to_le_bytes());
        }
        fn f64(&mut self, v: f64) {
            self.align(8);
            self.0.extend_from_slice(&v.to_le_bytes());
        }
        fn string(&mut self, s: &str) {
            self.u32(s.len() as u32 + 1);
            self.0.extend_from_slice(s.as_bytes());
            self.0.push(0);
        }
        fn f64s(&mut self, v: &[f64]) {
            self.u32(v.len() as u32);
            for x in v {
                self.f64(*x);
            }
        }
    }

    fn cdr<T: Serialize>(m: &T) -> Vec<u8> {
        ros2_client::dds::rustdds::cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).unwrap()
    }

    #[test]
    fn a_joint_trajectory_is_encoded_as_ros_2_encodes_it() {
        let m = JointTrajectory {
            header: Header {
                stamp: Time { sec: 3, nanosec: 7 },
                frame_id: "base".into(),
            },
            joint_names: vec!["a".into(), "elbow".into()],
            points: vec![JointTrajectoryPoint {
                positions: vec![0.5, -1.25],
                velocities: vec![],
                accelerations: vec![],
                effort: vec![],
                time_from_start: Duration::from_seconds(1.5),
            }],
        };
        let mut w = Cdr::default();
        w.u32(3);
        w.u32(7);
        w.string("base");
        w.u32(2);
        w.string("a");
        w.string("elbow");
        w.u32(1);
        w.f64s(&[0.5, -1.25]);
        w.f64s(&[]);
        w.f64s(&[]);
        w.f64s(&[]);
        w.u32(1);
        w.u32(500_000_000);
        assert_eq!(cdr(&m), w.0);
    }

    #[test]
    fn a_joint_state_and_an_image_are_encoded_as_ros_2_encodes_them() {
        let s = JointState {
            header: Header::default(),
            name: vec!["j".into()],
            position: vec![0.25],
            velocity: vec![],
            effort: vec![],
        };
        let mut w = Cdr::default();
        w.u32(0);
        w.u32(0);
        w.string("");
        w.u32(1);
        w.string("j");
        w.f64s(&[0.25]);
        w.f64s(&[]);
        w.f64s(&[]);
        assert_eq!(cdr(&s), w.0);
        let i = Image {
            header: Header::default(),
            height: 1,
            width: 2,
            encoding: "mono8".into(),
            is_bigendian: 0,
            step: 2,
            data: vec![9, 8],
        };
        let mut w = Cdr::default();
        w.u32(0);
        w.u32(0);
        w.string("");
        w.u32(1);
        w.u32(2);
        w.string("mono8");
        w.0.push(0);
        w.u32(2);
        w.u32(2);
        w.0.extend_from_slice(&[9, 8]);
        assert_eq!(cdr(&i), w.0);
        let f = i.to_frame().unwrap();
        assert_eq!(f.rgb, vec![9, 9, 9, 8, 8, 8]);
    }

    #[test]
    fn a_follow_joint_trajectory_goal_is_encoded_as_ros_2_encodes_it() {
        let g = FollowJointTrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: vec!["j".into()],
                ..Default::default()
            },
            path_tolerance: vec![JointTolerance {
                name: "j".into(),
                position: 0.1,
                ..Default::default()
            }],
            goal_time_tolerance: Duration::from_seconds(0.5),
            ..Default::default()
        };
        let mut w = Cdr::default();
        // trajectory: header, one name, no points
        w.u32(0);
        w.u32(0);
        w.string("");
        w.u32(1);
        w.string("j");
        w.u32(0);
        // multi_dof_trajectory: header, no names, no points
        w.u32(0);
        w.u32(0);
        w.string("");
        w.u32(0);
        w.u32(0);
        // path_tolerance: one
        w.u32(1);
        w.string("j");
        w.f64(0.1);
        w.f64(0.0);
        w.f64(0.0);
        // component_path_tolerance, goal_tolerance, component_goal_tolerance
        w.u32(0);
        w.u32(0);
        w.u32(0);
        // goal_time_tolerance
        w.u32(0);
        w.u32(500_000_000);
        assert_eq!(cdr(&g), w.0);
    }

    #[test]
    fn an_image_too_short_or_in_an_unread_encoding_is_an_error() {
        let mut i = Image {
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            step: 6,
            data: vec![0; 11],
            ..Default::default()
        };
        assert!(i.to_frame().unwrap_err().contains("needs more"));
        i.data.push(0);
        assert!(i.to_frame().is_ok());
        i.encoding = "16UC1".into();
        assert!(i.to_frame().unwrap_err().contains("16UC1"));
    }
}
