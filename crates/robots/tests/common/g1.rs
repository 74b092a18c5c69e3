//! Helpers shared by the G1 driver's tests.

use pa_core::Cancel;
use pa_core::Trajectory;
use pa_robots::camera::Cameras;
use pa_robots::dds::DdsNetwork;
use pa_robots::g1::{G1Robot, G1Settings};

/// The shipped G1 description.
pub fn g1() -> pa_core::Embodiment {
    pa_embodiment::shipped("g1").unwrap()
}

/// The ready pose by vendor index.
pub fn ready_vendor(e: &pa_core::Embodiment) -> [f32; 35] {
    let names = e.joint_names();
    let ready = e.ready_joints();
    let mut q = [0.0f32; 35];
    for (k, v) in pa_robots::g1::VENDOR_ARM_SDK_NAMES.iter().enumerate() {
        let c = names.iter().position(|n| n == v).unwrap();
        q[12 + k] = ready[c] as f32;
    }
    q
}

/// A still 4 x 3 frame for the driver's camera.
pub fn camera(dir: &tempfile::TempDir) -> Cameras {
    super::still_camera(dir.path(), 4, 3)
}

/// The driver on `domain` of the loopback network, 0.2 s ramps, kp 40.
pub fn settings(domain: u16) -> G1Settings {
    G1Settings {
        network: DdsNetwork::loopback(domain),
        ramp_s: 0.2,
        kp: 40.0,
        ..Default::default()
    }
}

/// A smooth move of the left shoulder pitch by `delta_rad`.
pub fn move_left_shoulder(
    e: &pa_core::Embodiment,
    start: &[f64],
    delta_rad: f64,
    duration_s: f64,
) -> Trajectory {
    let k = e
        .joint_names()
        .iter()
        .position(|n| n == "left_shoulder_pitch_joint")
        .unwrap();
    let mut delta = vec![0.0; start.len()];
    delta[k] = delta_rad;
    super::smooth_by(e.joint_names(), start, &delta, duration_s, 21)
}

/// Why the driver will not connect to the robot on `domain` (it waits 1 s).
pub fn connect_refusal(e: &pa_core::Embodiment, domain: u16, dir: &tempfile::TempDir) -> String {
    let mut s = settings(domain);
    s.connect_timeout_s = 1.0;
    G1Robot::connect(e, s, camera(dir), 0.25, Cancel::new())
        .err()
        .unwrap()
        .to_string()
}
