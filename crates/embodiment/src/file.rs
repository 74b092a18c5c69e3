//! The embodiment file as written by a person: plain TOML tables, every
//! unknown key refused (a typo is an error, not a silent default).

use serde::Deserialize;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmbodimentFile {
    /// Name on the command line and in records.
    pub name: String,
    /// The robot in a sentence, for prompts.
    #[serde(default)]
    pub description: String,
    /// The URDF, relative to this file (or `urdfs`).
    pub urdf: Option<String>,
    /// Several URDFs made one robot, each under a name prefix at a mounting
    /// pose (two vendor arm files as a pair), instead of `urdf`.
    #[serde(default)]
    pub urdfs: Vec<UrdfSource>,
    /// Keypoint name pairs whose image lengths are features.
    #[serde(default)]
    pub skeleton: Vec<[String; 2]>,
    /// Where the URDF's root link stands in the world.
    #[serde(default)]
    pub root: Placement,
    /// Joints that carry the arms (a waist).
    pub torso: Option<ChainFile>,
    /// The arms, left first.
    pub arms: Vec<ChainFile>,
    /// The points the pose detector finds.
    pub keypoints: Vec<KeypointFile>,
    /// The cameras, one per view.
    pub cameras: Vec<CameraFile>,
    /// Where data collection puts the tool.
    pub collection_box: Option<BoxFile>,
}

/// One of several URDFs composed into the robot.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrdfSource {
    /// The URDF, relative to the embodiment file.
    pub file: String,
    /// Put before each of its link and joint names (`"left_"`), so two
    /// copies of one vendor file do not collide.
    #[serde(default)]
    pub prefix: String,
    /// Where its root link stands relative to the composed robot's root.
    #[serde(default)]
    pub mount: Placement,
}

/// A pose: translation in metres, fixed-axis roll, pitch, yaw in radians.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Translation, metres.
    #[serde(default)]
    pub xyz_m: [f64; 3],
    /// Roll, pitch, yaw, radians.
    #[serde(default)]
    pub rpy_rad: [f64; 3],
}

/// A chain of joints between two URDF links, with what the URDF lacks: the
/// torso, or an arm (which also has a name and a gripper).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainFile {
    /// An arm's side, "left" or "right".
    pub name: Option<String>,
    /// An arm's gripper.
    pub gripper: Option<GripperFile>,
    /// The link the chain starts from.
    pub base_link: String,
    /// The link it ends at (for an arm, the flange: z along the tool, y the
    /// finger travel).
    pub tip_link: String,
    /// Ready pose, radians, one per joint.
    pub ready_rad: Vec<f64>,
    /// Half-width of the range collection samples around the ready pose.
    pub collection_half_range_rad: Vec<f64>,
    /// Acceleration limit of every joint (URDF has none), rad/s^2.
    pub acceleration_rad_s2: f64,
    /// Capsule radius standing for the links in collision checks, metres.
    pub link_radius_m: Option<f64>,
    /// Per-joint limits replacing the URDF's, by joint name.
    #[serde(default)]
    pub limits: std::collections::BTreeMap<String, LimitFile>,
    /// An arm's tool frame relative to its tip link, where the vendor's
    /// flange is oriented otherwise: z along the tool, y the finger travel.
    pub tool: Option<Placement>,
}

/// Replacement limits of one joint; omitted fields keep the URDF's.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitFile {
    /// Lower position, radians.
    pub lower_rad: Option<f64>,
    /// Upper position, radians.
    pub upper_rad: Option<f64>,
    /// Velocity, rad/s.
    pub velocity_rad_s: Option<f64>,
    /// Acceleration, rad/s^2.
    pub acceleration_rad_s2: Option<f64>,
}

/// A parallel gripper (or a hand used as one).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperFile {
    /// Name of the opening "joint" in the joint vector.
    pub joint: String,
    /// Widest opening, metres.
    pub max_opening_m: f64,
    /// Flange to fingertips, metres.
    pub finger_length_m: f64,
    /// Flange to grasp centre, metres.
    pub tcp_offset_m: f64,
    /// Finger thickness along the closing direction, metres.
    pub finger_thickness_m: f64,
    /// Finger width across it, metres.
    pub finger_width_m: f64,
    /// Opening and closing speed, m/s.
    pub speed_m_per_s: f64,
}

/// A keypoint: the origin of a link, or an arm's fingertip.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeypointFile {
    /// Name, unique in the file.
    pub name: String,
    /// A link of an arm chain whose origin this is.
    pub link: Option<String>,
    /// The arm (by name) whose fingertip this is.
    pub fingertip: Option<String>,
    /// Which finger's tip, 1 (default) or 2.
    pub finger: Option<u8>,
    /// With `link`: the point in that link's frame, metres (default its
    /// origin).
    pub offset_m: Option<[f64; 3]>,
}

/// A pinhole camera looking from `eye_m` at `target_m`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// "third-person" or "egocentric" (or a name of your own).
    pub view: String,
    /// The link it is fixed to; the world when omitted. Must be fixed to the
    /// URDF's root or to the torso's tip link.
    pub link: Option<String>,
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Horizontal field of view, degrees.
    pub horizontal_fov_deg: f64,
    /// The frame `eye_m`, `target_m` and `up` are in: "link" (the default),
    /// the frame of `link` (the world without one), or "world", world
    /// coordinates with the robot at its ready pose, converted here into
    /// the link's frame (so a camera on a tilted head link is placed where
    /// it is seen to be).
    pub frame: Option<CameraFrame>,
    /// Camera position, metres (in `frame`).
    pub eye_m: [f64; 3],
    /// A point it looks at, metres (in `frame`).
    pub target_m: [f64; 3],
    /// The direction that is up in the image (in `frame`; default +z).
    pub up: Option<[f64; 3]>,
}

/// The frame a camera's position is written in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraFrame {
    /// The frame of the camera's `link`.
    #[default]
    Link,
    /// The world, with the robot at its ready pose.
    World,
}

/// An axis-aligned box in the world, metres.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxFile {
    /// Lower corner.
    pub min_m: [f64; 3],
    /// Upper corner.
    pub max_m: [f64; 3],
}
