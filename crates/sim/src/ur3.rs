//! The embedded bimanual UR3: two CB3 arms on a table, side by side, facing
//! the camera, each with a parallel gripper, and the third-person camera.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use glam::{DMat4, DVec3};
use pa_core::embodiment::{GripperDescription, KeypointSite, NamedCamera};
use pa_core::{
    ArmDescription, DhChain, Embodiment, JointLimits, Keypoint, PinholeCamera, SkeletonEdge,
};

/// Name of this embodiment on the command line and in records.
pub const NAME: &str = "ur3-bimanual";

/// Height of the pedestal each arm stands on, above the table top, metres.
pub const PEDESTAL_HEIGHT_M: f64 = 0.05;

/// Lateral distance of each arm base from the table's centre line, metres.
pub const BASE_OFFSET_Y_M: f64 = 0.25;

/// Joint names of one UR arm, ROS convention, without the side prefix.
pub const UR_JOINTS: [&str; 6] = [
    "shoulder_pan",
    "shoulder_lift",
    "elbow",
    "wrist_1",
    "wrist_2",
    "wrist_3",
];

/// Ready pose of each arm: gripper pointing down over the table, fingers
/// closing across the camera's line of sight (so their opening shows), radians.
pub const READY_POSE_RAD: [f64; 6] = [0.0, -2.0, 1.9, -1.47, -FRAC_PI_2, FRAC_PI_2];

/// Acceleration limit we use for every UR joint, rad/s^2 (the vendor's
/// description gives none; this is a conservative value for first use).
pub const UR_ACCELERATION_RAD_S2: f64 = 8.0;

fn ur3_limits() -> Vec<JointLimits> {
    (0..6)
        .map(|i| {
            let range = if i == 2 { PI } else { TAU };
            JointLimits {
                lower: -range,
                upper: range,
                velocity: if i < 3 { PI } else { TAU },
                acceleration: UR_ACCELERATION_RAD_S2,
            }
        })
        .collect()
}

fn arm(side: &str, base_y_m: f64) -> ArmDescription {
    // The UR DH frames stretch the arm along -x of its base at q = 0; the
    // mount turns each base half a turn so q = 0 reaches over the table (+x).
    let world_from_base = DMat4::from_translation(DVec3::new(0.0, base_y_m, PEDESTAL_HEIGHT_M))
        * DMat4::from_rotation_z(PI);
    ArmDescription {
        name: side.to_string(),
        joint_names: UR_JOINTS.iter().map(|j| format!("{side}_{j}")).collect(),
        chain: DhChain::ur3(),
        world_from_base,
        limits: ur3_limits(),
        collection_centre_rad: READY_POSE_RAD.to_vec(),
        collection_half_range_rad: vec![0.9, 0.6, 0.7, 0.7, 0.5, 1.2],
        gripper: GripperDescription {
            joint_name: format!("{side}_gripper"),
            max_opening_m: 0.10,
            finger_length_m: 0.10,
            tcp_offset_m: 0.08,
            finger_thickness_m: 0.012,
            finger_width_m: 0.03,
            speed_m_per_s: 0.25,
        },
        link_radius_m: crate::world::LINK_RADIUS_M,
    }
}

/// Width and height of the camera frames, pixels. Markers a few pixels
/// across limit how well the wrist angles can be read: at 256 px the wrist
/// joints' test error was 0.11-0.12 rad, at 384 px it is lower.
pub const FRAME_SIZE_PX: u32 = 384;

/// The third-person camera: across the table from the robots, looking down at
/// the workspace.
pub fn third_person_camera() -> PinholeCamera {
    PinholeCamera::looking_at(
        FRAME_SIZE_PX,
        FRAME_SIZE_PX,
        58f64.to_radians(),
        DVec3::new(0.95, 0.0, 0.62),
        DVec3::new(0.18, 0.0, 0.16),
        DVec3::Z,
    )
}

/// The bimanual UR3 embodiment: 14 joints (6 + gripper per arm), 14 keypoints
/// (6 joints + gripper per arm) and 12 skeleton edges, so 40 adapter features.
pub fn embodiment() -> Embodiment {
    let arms = vec![arm("left", BASE_OFFSET_Y_M), arm("right", -BASE_OFFSET_Y_M)];
    let mut keypoints = Vec::new();
    let mut skeleton = Vec::new();
    for (a, arm) in arms.iter().enumerate() {
        // Joint k's keypoint lies on its axis: the origin of DH frame k - 1,
        // except wrist 3, whose axis also runs through the flange (frame 6),
        // which is nearer the fingers and so shows their opening better.
        for (f, joint) in arm.joint_names.iter().enumerate() {
            keypoints.push(Keypoint {
                name: joint.clone(),
                arm: a,
                site: KeypointSite::Frame(if f == 5 { 6 } else { f }),
            });
        }
        keypoints.push(Keypoint {
            name: arm.gripper.joint_name.clone(),
            arm: a,
            site: KeypointSite::Fingertip,
        });
        let first = a * 7;
        skeleton.extend((0..6).map(|k| SkeletonEdge {
            from: first + k,
            to: first + k + 1,
        }));
    }
    Embodiment {
        name: NAME.to_string(),
        arms,
        keypoints,
        skeleton,
        cameras: vec![NamedCamera {
            view: "third-person".into(),
            camera: third_person_camera(),
        }],
    }
}

/// The joint vector with both arms at the ready pose and grippers open.
pub fn ready_joints(e: &Embodiment) -> Vec<f64> {
    e.arms
        .iter()
        .flat_map(|a| {
            READY_POSE_RAD
                .iter()
                .copied()
                .chain(std::iter::once(a.gripper.max_opening_m))
        })
        .collect()
}
