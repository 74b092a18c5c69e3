//! What the adapter and the loop need to know about a robot: its arms and
//! joints, limits, keypoints and skeleton, and the cameras that watch it.

use glam::{DMat4, DVec3};
use serde::{Deserialize, Serialize};

use crate::kinematics::JointChain;
use crate::{JointLimits, PinholeCamera};

/// A parallel gripper at the end of an arm, driven as one prismatic joint whose
/// position is the finger opening in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GripperDescription {
    /// Name of the opening joint, e.g. "left_gripper".
    pub joint_name: String,
    /// Widest opening between the fingers, metres.
    pub max_opening_m: f64,
    /// Distance from the flange to the fingertips along the tool axis, metres.
    pub finger_length_m: f64,
    /// Distance from the flange to the grasp centre along the tool axis, metres.
    pub tcp_offset_m: f64,
    /// Thickness of each finger along the closing direction, metres.
    pub finger_thickness_m: f64,
    /// Width of each finger across the closing direction, metres.
    pub finger_width_m: f64,
    /// Opening and closing speed, metres per second.
    pub speed_m_per_s: f64,
}

/// One arm: a chain of revolute joints mounted on the world (or on the
/// torso, when the robot has one), with a gripper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmDescription {
    /// "left" or "right" (the robot's own sides).
    pub name: String,
    /// Names of the arm joints, base outwards.
    pub joint_names: Vec<String>,
    /// Kinematics of the arm, base link to tip (flange) link. The tip frame's
    /// z axis is the tool's approach direction, its y axis the finger travel.
    pub chain: JointChain,
    /// Mounting pose of the arm's base link: in the world, or in the torso's
    /// tip frame when the embodiment has a torso.
    pub world_from_base: DMat4,
    /// Limits of each arm joint.
    pub limits: Vec<JointLimits>,
    /// Ready pose, and the centre of the range sampled for adapter data
    /// collection, radians.
    pub collection_centre_rad: Vec<f64>,
    /// Half-width of that range per joint, radians.
    pub collection_half_range_rad: Vec<f64>,
    /// The gripper.
    pub gripper: GripperDescription,
    /// Radius of the capsules between consecutive kinematic frames that
    /// stand for the links in collision checks, metres.
    #[serde(default = "default_link_radius_m")]
    pub link_radius_m: f64,
    /// The description's link at each kinematic frame (base, each joint's
    /// child, tip), for messages; empty where the arm was not read from one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub link_names: Vec<String>,
}

fn default_link_radius_m() -> f64 {
    0.03
}

/// Joints between the world and the arms (a humanoid's waist): they move
/// both arms' bases together. Their positions come first in the joint vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TorsoDescription {
    /// Names of the torso joints, base outwards.
    pub joint_names: Vec<String>,
    /// Kinematics from the robot's root to the link the arms hang from.
    pub chain: JointChain,
    /// The torso's base link in the world.
    pub world_from_base: DMat4,
    /// Limits of each torso joint.
    pub limits: Vec<JointLimits>,
    /// Ready pose and centre of the collection range, radians.
    pub collection_centre_rad: Vec<f64>,
    /// Half-width of the collection range per joint, radians.
    pub collection_half_range_rad: Vec<f64>,
    /// Radius of the capsules standing for the torso's links, metres.
    #[serde(default = "default_link_radius_m")]
    pub link_radius_m: f64,
}

/// The box, in world coordinates, in which adapter data collection places
/// the tool centre point (then solves for joints), metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollectionBox {
    /// Lower corner, metres.
    pub min_m: [f64; 3],
    /// Upper corner, metres.
    pub max_m: [f64; 3],
}

impl Default for CollectionBox {
    fn default() -> Self {
        Self {
            min_m: [0.10, -0.38, 0.0],
            max_m: [0.50, 0.38, 0.34],
        }
    }
}
/// Where on the robot a keypoint sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KeypointSite {
    /// Origin of frame `k` of the arm's chain (see [`JointChain::frames`]):
    /// 0 is the base link, `k` in `1..=dof` the child link of joint `k`, and
    /// `dof + 1` the tip link.
    Frame(usize),
    /// The outer face of the first finger's tip, which moves with the opening.
    Fingertip,
    /// The outer face of the second finger's tip: with the first, it shows
    /// the hand's turn about its own axis (useful for wrists of 7-DoF arms).
    SecondFingertip,
}

/// A point of the robot that the pose detector looks for in every frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Keypoint {
    /// Name, e.g. "left_elbow".
    pub name: String,
    /// Index into [`Embodiment::arms`].
    pub arm: usize,
    /// Where on that arm.
    pub site: KeypointSite,
    /// For a frame's keypoint: the point in that frame, metres (so two
    /// frames at one place can carry keypoints apart).
    #[serde(default, skip_serializing_if = "is_origin")]
    pub offset_m: [f64; 3],
}

fn is_origin(p: &[f64; 3]) -> bool {
    *p == [0.0; 3]
}

/// A link between two keypoints; its image length is one adapter feature.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkeletonEdge {
    /// Keypoint index at one end.
    pub from: usize,
    /// Keypoint index at the other end.
    pub to: usize,
}

/// What a camera is fixed to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraMount {
    /// The world (a tripod, a fixed mount): the pose is in world coordinates.
    #[default]
    World,
    /// The torso's tip link (a humanoid's head): the pose is in that frame,
    /// so the camera moves with the torso joints.
    Torso,
}

/// A camera of the embodiment's rig, by view name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NamedCamera {
    /// "third-person" or "egocentric".
    pub view: String,
    /// The calibrated camera; its `world_from_camera` is relative to `mount`.
    pub camera: PinholeCamera,
    /// What the camera is fixed to.
    #[serde(default)]
    pub mount: CameraMount,
    /// The frame the embodiment file gives the camera's `eye_m`, `target_m`
    /// and `up` in, relative to `mount`: the camera link's frame, or the
    /// world at the ready pose (`frame = "world"`); identity for a camera
    /// given in world coordinates on a world mount. Where to write a
    /// calibrated camera back, not part of the robot: left out of records
    /// (so adapters cached before it are still used).
    #[serde(skip)]
    pub mount_from_file_frame: glam::DMat4,
}

/// Everything embodiment-specific the pipeline needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Embodiment {
    /// Name, e.g. "ur3-bimanual".
    pub name: String,
    /// The robot in a sentence, for prompts ("two UR3 arms with parallel
    /// grippers on a table"); empty to have one made from the structure.
    #[serde(default)]
    pub description: String,
    /// Joints that carry the arms (a waist), if any; first in the joint vector.
    #[serde(default)]
    pub torso: Option<TorsoDescription>,
    /// The arms, in joint-vector order.
    pub arms: Vec<ArmDescription>,
    /// Keypoints the detector finds.
    pub keypoints: Vec<Keypoint>,
    /// Edges between keypoints whose lengths are features.
    pub skeleton: Vec<SkeletonEdge>,
    /// Cameras by view.
    pub cameras: Vec<NamedCamera>,
    /// Where adapter data collection puts the tool.
    #[serde(default)]
    pub collection_box: CollectionBox,
}

impl Embodiment {
    /// All joint names in vector order: the torso's, then each arm's joints
    /// followed by its gripper.
    pub fn joint_names(&self) -> Vec<String> {
        let torso = self
            .torso
            .iter()
            .flat_map(|t| t.joint_names.iter().cloned());
        torso
            .chain(self.arms.iter().flat_map(|a| {
                a.joint_names
                    .iter()
                    .cloned()
                    .chain(std::iter::once(a.gripper.joint_name.clone()))
            }))
            .collect()
    }

    /// Limits of every joint in vector order (grippers from 0 to their widest opening).
    pub fn joint_limits(&self) -> Vec<JointLimits> {
        let torso = self.torso.iter().flat_map(|t| t.limits.iter().copied());
        torso
            .chain(self.arms.iter().flat_map(|a| {
                a.limits.iter().copied().chain(std::iter::once(JointLimits {
                    lower: 0.0,
                    upper: a.gripper.max_opening_m,
                    velocity: a.gripper.speed_m_per_s,
                    acceleration: a.gripper.speed_m_per_s * 10.0,
                }))
            }))
            .collect()
    }

    /// The ready pose: torso and arms at their collection centres, grippers open.
    pub fn ready_joints(&self) -> Vec<f64> {
        let torso = self
            .torso
            .iter()
            .flat_map(|t| t.collection_centre_rad.iter().copied());
        torso
            .chain(self.arms.iter().flat_map(|a| {
                a.collection_centre_rad
                    .iter()
                    .copied()
                    .chain(std::iter::once(a.gripper.max_opening_m))
            }))
            .collect()
    }

    /// Number of torso joints (0 without a torso).
    pub fn torso_dof(&self) -> usize {
        self.torso.as_ref().map_or(0, |t| t.joint_names.len())
    }

    /// Length of the joint vector.
    pub fn dof(&self) -> usize {
        self.arm_offset(self.arms.len())
    }

    /// Index of the first entry of arm `arm` in the joint vector.
    pub fn arm_offset(&self, arm: usize) -> usize {
        self.torso_dof()
            + self.arms[..arm]
                .iter()
                .map(|a| a.joint_names.len() + 1)
                .sum::<usize>()
    }

    /// The torso's chain frames (see [`JointChain::frames`]) in the world;
    /// empty without a torso.
    pub fn torso_frames(&self, q: &[f64]) -> Vec<DMat4> {
        match &self.torso {
            Some(t) => t.chain.frames(t.world_from_base, &q[..t.joint_names.len()]),
            None => Vec::new(),
        }
    }

    /// The frame everything on the torso hangs from: the torso's tip in the
    /// world, or the world itself without a torso.
    pub fn torso_tip(&self, q: &[f64]) -> DMat4 {
        match &self.torso {
            Some(t) => t
                .chain
                .tip_frame(t.world_from_base, &q[..t.joint_names.len()]),
            None => DMat4::IDENTITY,
        }
    }

    /// The base frame of `arm` in the world.
    pub fn arm_base(&self, arm: usize, q: &[f64]) -> DMat4 {
        self.torso_tip(q) * self.arms[arm].world_from_base
    }

    /// The chain frames of `arm` in the world (see [`JointChain::frames`]).
    pub fn arm_frames(&self, arm: usize, q: &[f64]) -> Vec<DMat4> {
        self.arms[arm]
            .chain
            .frames(self.arm_base(arm, q), self.arm_joints(arm, q))
    }

    /// The arm joints of `arm` taken from a full joint vector.
    pub fn arm_joints<'a>(&self, arm: usize, q: &'a [f64]) -> &'a [f64] {
        let o = self.arm_offset(arm);
        &q[o..o + self.arms[arm].joint_names.len()]
    }

    /// The name of the part that column `k` of the joint vector moves: its
    /// arm's name (the gripper included), or "torso".
    pub fn part_of_column(&self, k: usize) -> String {
        (0..self.arms.len())
            .find(|&a| (self.arm_offset(a)..=self.gripper_index(a)).contains(&k))
            .map_or_else(|| "torso".to_string(), |a| self.arms[a].name.clone())
    }

    /// Index of the gripper joint of `arm` in the joint vector.
    pub fn gripper_index(&self, arm: usize) -> usize {
        self.arm_offset(arm) + self.arms[arm].joint_names.len()
    }

    /// The gripper opening of `arm` taken from a full joint vector, metres.
    pub fn gripper_opening(&self, arm: usize, q: &[f64]) -> f64 {
        q[self.gripper_index(arm)]
    }

    /// The flange frame of `arm` in the world.
    pub fn flange(&self, arm: usize, q: &[f64]) -> DMat4 {
        self.arms[arm]
            .chain
            .tip_frame(self.arm_base(arm, q), self.arm_joints(arm, q))
    }

    /// The grasp centre (tool centre point) frame of `arm` in the world; its z
    /// axis is the approach direction, its y axis the finger travel.
    pub fn tcp(&self, arm: usize, q: &[f64]) -> DMat4 {
        self.flange(arm, q)
            * DMat4::from_translation(DVec3::new(0.0, 0.0, self.arms[arm].gripper.tcp_offset_m))
    }

    /// World positions of every keypoint for the joint vector `q`.
    pub fn keypoints_world(&self, q: &[f64]) -> Vec<DVec3> {
        let frames: Vec<Vec<DMat4>> = (0..self.arms.len())
            .map(|i| self.arm_frames(i, q))
            .collect();
        self.keypoints
            .iter()
            .map(|k| match k.site {
                KeypointSite::Frame(f) => {
                    frames[k.arm][f].transform_point3(DVec3::from_array(k.offset_m))
                }
                KeypointSite::Fingertip | KeypointSite::SecondFingertip => {
                    let arm = &self.arms[k.arm];
                    // Frames end with the tip frame (never empty).
                    let flange = &frames[k.arm].last().copied().unwrap_or_default();
                    let g = &arm.gripper;
                    let side = if k.site == KeypointSite::Fingertip {
                        1.0
                    } else {
                        -1.0
                    };
                    flange.transform_point3(DVec3::new(
                        0.0,
                        side * (self.gripper_opening(k.arm, q) / 2.0 + g.finger_thickness_m),
                        g.finger_length_m,
                    ))
                }
            })
            .collect()
    }

    /// The robot in words for prompts: the file's description, or one made
    /// from the arms and joints.
    pub fn describe(&self) -> String {
        if !self.description.is_empty() {
            return self.description.clone();
        }
        let arms = self.arms.len();
        let joints = self.arms.first().map_or(0, |a| a.joint_names.len());
        let sides = if arms == 2 { " (left and right)" } else { "" };
        let torso = if self.torso.is_some() {
            " on a torso that can turn"
        } else {
            ""
        };
        format!(
            "\"{}\": {arms} robot arm{}{sides} with {joints} revolute joints each{torso}, each ending in a parallel-jaw gripper, at a table",
            self.name,
            if arms == 1 { "" } else { "s" },
        )
    }

    /// Length of the adapter's feature vector: two image coordinates per
    /// keypoint plus one image length per skeleton edge.
    pub fn feature_count(&self) -> usize {
        2 * self.keypoints.len() + self.skeleton.len()
    }

    /// For each keypoint, the index of its mirror image across the robot's
    /// left-right plane: the keypoint whose name has "left" and "right"
    /// swapped, or itself (what a pose model's left-right flip needs).
    pub fn mirrored_keypoints(&self) -> Vec<usize> {
        let swap = |name: &str| {
            name.replace("left", "\u{0}")
                .replace("right", "left")
                .replace('\u{0}', "right")
        };
        self.keypoints
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let other = swap(&k.name);
                self.keypoints
                    .iter()
                    .position(|m| m.name == other)
                    .unwrap_or(i)
            })
            .collect()
    }

    /// The skeleton as keypoint index pairs, for drawing it.
    pub fn skeleton_edges(&self) -> Vec<(usize, usize)> {
        self.skeleton.iter().map(|s| (s.from, s.to)).collect()
    }

    /// The rig's camera for `view`, its pose relative to its mount.
    pub fn named_camera(&self, view: &str) -> Option<&NamedCamera> {
        self.cameras.iter().find(|c| c.view == view)
    }

    /// The rig's camera for `view`, or a message naming the views there are.
    pub fn camera_for(&self, view: &str) -> std::result::Result<&NamedCamera, String> {
        self.named_camera(view).ok_or_else(|| {
            format!(
                "{} has no \"{view}\" camera (views: {})",
                self.name,
                self.views().join(", ")
            )
        })
    }

    /// Names of the views the rig has.
    pub fn views(&self) -> Vec<&str> {
        self.cameras.iter().map(|c| c.view.as_str()).collect()
    }

    /// The camera for `view` placed in the world for joint vector `q` (a
    /// torso-mounted camera moves with the torso).
    pub fn camera_at(&self, view: &str, q: &[f64]) -> Option<PinholeCamera> {
        self.named_camera(view).map(|c| self.place_camera(c, q))
    }

    /// `camera` placed in the world for joint vector `q`.
    pub fn place_camera(&self, camera: &NamedCamera, q: &[f64]) -> PinholeCamera {
        let mut placed = camera.camera.clone();
        if camera.mount == CameraMount::Torso {
            placed.world_from_camera = self.torso_tip(q) * camera.camera.world_from_camera;
        }
        placed
    }
}
