//! What the adapter and the loop need to know about a robot: its arms and
//! joints, limits, keypoints and skeleton, and the cameras that watch it.

use glam::{DMat4, DVec3};
use serde::{Deserialize, Serialize};

use crate::kinematics::origin;
use crate::{DhChain, JointLimits, PinholeCamera};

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

/// One arm: a DH chain mounted somewhere in the world, with a gripper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmDescription {
    /// "left" or "right" (the robot's own sides).
    pub name: String,
    /// Names of the arm joints, base outwards.
    pub joint_names: Vec<String>,
    /// Kinematics of the arm.
    pub chain: DhChain,
    /// Mounting pose: arm base frame in world coordinates.
    pub world_from_base: DMat4,
    /// Limits of each arm joint.
    pub limits: Vec<JointLimits>,
    /// Centre of the range sampled for adapter data collection, radians.
    pub collection_centre_rad: Vec<f64>,
    /// Half-width of that range per joint, radians.
    pub collection_half_range_rad: Vec<f64>,
    /// The gripper.
    pub gripper: GripperDescription,
    /// Radius of the capsules between consecutive kinematic frames that
    /// stand for the links in collision checks, metres.
    #[serde(default = "default_link_radius_m")]
    pub link_radius_m: f64,
}

fn default_link_radius_m() -> f64 {
    0.03
}

/// Where on the robot a keypoint sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KeypointSite {
    /// Origin of DH frame `k` of the arm (0 is the base), which lies on the
    /// axis of joint `k + 1`.
    Frame(usize),
    /// The outer face of the first finger's tip, which moves with the opening.
    Fingertip,
}

/// A point of the robot that the pose detector looks for in every frame.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Keypoint {
    /// Name, e.g. "left_elbow".
    pub name: String,
    /// Index into [`Embodiment::arms`].
    pub arm: usize,
    /// Where on that arm.
    pub site: KeypointSite,
}

/// A link between two keypoints; its image length is one adapter feature.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkeletonEdge {
    /// Keypoint index at one end.
    pub from: usize,
    /// Keypoint index at the other end.
    pub to: usize,
}

/// A camera of the embodiment's rig, by view name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NamedCamera {
    /// "third-person" or "egocentric".
    pub view: String,
    /// The calibrated camera.
    pub camera: PinholeCamera,
}

/// Everything embodiment-specific the pipeline needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Embodiment {
    /// Name, e.g. "ur3-bimanual".
    pub name: String,
    /// The arms, in joint-vector order.
    pub arms: Vec<ArmDescription>,
    /// Keypoints the detector finds.
    pub keypoints: Vec<Keypoint>,
    /// Edges between keypoints whose lengths are features.
    pub skeleton: Vec<SkeletonEdge>,
    /// Cameras by view.
    pub cameras: Vec<NamedCamera>,
}

impl Embodiment {
    /// All joint names in vector order: each arm's joints, then its gripper.
    pub fn joint_names(&self) -> Vec<String> {
        self.arms
            .iter()
            .flat_map(|a| {
                a.joint_names
                    .iter()
                    .cloned()
                    .chain(std::iter::once(a.gripper.joint_name.clone()))
            })
            .collect()
    }

    /// Limits of every joint in vector order (grippers from 0 to their widest opening).
    pub fn joint_limits(&self) -> Vec<JointLimits> {
        self.arms
            .iter()
            .flat_map(|a| {
                a.limits.iter().copied().chain(std::iter::once(JointLimits {
                    lower: 0.0,
                    upper: a.gripper.max_opening_m,
                    velocity: a.gripper.speed_m_per_s,
                    acceleration: a.gripper.speed_m_per_s * 10.0,
                }))
            })
            .collect()
    }

    /// Index of the first entry of arm `arm` in the joint vector.
    pub fn arm_offset(&self, arm: usize) -> usize {
        self.arms[..arm]
            .iter()
            .map(|a| a.joint_names.len() + 1)
            .sum()
    }

    /// The arm joints of `arm` taken from a full joint vector.
    pub fn arm_joints<'a>(&self, arm: usize, q: &'a [f64]) -> &'a [f64] {
        let o = self.arm_offset(arm);
        &q[o..o + self.arms[arm].joint_names.len()]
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
        let a = &self.arms[arm];
        a.chain.flange(a.world_from_base, self.arm_joints(arm, q))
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
            .map(|i| {
                let a = &self.arms[i];
                a.chain.frames(a.world_from_base, self.arm_joints(i, q))
            })
            .collect();
        self.keypoints
            .iter()
            .map(|k| match k.site {
                KeypointSite::Frame(f) => origin(&frames[k.arm][f]),
                KeypointSite::Fingertip => {
                    let arm = &self.arms[k.arm];
                    let flange = frames[k.arm].last().expect("chain has links");
                    let g = &arm.gripper;
                    flange.transform_point3(DVec3::new(
                        0.0,
                        self.gripper_opening(k.arm, q) / 2.0 + g.finger_thickness_m,
                        g.finger_length_m,
                    ))
                }
            })
            .collect()
    }

    /// Length of the adapter's feature vector: two image coordinates per
    /// keypoint plus one image length per skeleton edge.
    pub fn feature_count(&self) -> usize {
        2 * self.keypoints.len() + self.skeleton.len()
    }

    /// The skeleton as keypoint index pairs, for drawing it.
    pub fn skeleton_edges(&self) -> Vec<(usize, usize)> {
        self.skeleton.iter().map(|s| (s.from, s.to)).collect()
    }

    /// The camera for `view`, if the rig has one.
    pub fn camera(&self, view: &str) -> Option<&PinholeCamera> {
        self.cameras
            .iter()
            .find(|c| c.view == view)
            .map(|c| &c.camera)
    }
}
