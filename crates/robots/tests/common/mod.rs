//! Helpers shared by the drivers' tests; each test file uses some of them.
#![allow(dead_code)]

pub mod g1;

use std::path::Path;

use pa_core::Trajectory;
use pa_robots::camera::Cameras;

/// `CYCLONEDDS_URI` for a Cyclone DDS peer: its defaults, on 127.0.0.1 only.
pub const CYCLONE_ON_LOOPBACK: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces></General></Domain></CycloneDDS>";

/// `n` points over `duration_s` moving each joint from `start` by its
/// `delta_rad`, with a smooth start and stop (s(u) = 3u^2 - 2u^3).
pub fn smooth_by(
    joint_names: Vec<String>,
    start: &[f64],
    delta_rad: &[f64],
    duration_s: f64,
    n: usize,
) -> Trajectory {
    Trajectory {
        joint_names,
        times_s: (0..n)
            .map(|i| duration_s * i as f64 / (n - 1) as f64)
            .collect(),
        positions: (0..n)
            .map(|i| {
                let u = i as f64 / (n - 1) as f64;
                let s = 3.0 * u * u - 2.0 * u * u * u;
                start
                    .iter()
                    .zip(delta_rad)
                    .map(|(q, d)| q + d * s)
                    .collect()
            })
            .collect(),
    }
}

/// A smooth move of every arm joint (not the grippers) by `delta_rad`.
pub fn smooth_move(
    e: &pa_core::Embodiment,
    start: &[f64],
    delta_rad: f64,
    duration_s: f64,
) -> Trajectory {
    let grippers: Vec<usize> = (0..e.arms.len())
        .map(|a| e.arm_offset(a) + e.arms[a].joint_names.len())
        .collect();
    let delta: Vec<f64> = (0..start.len())
        .map(|k| {
            if grippers.contains(&k) {
                0.0
            } else {
                delta_rad
            }
        })
        .collect();
    smooth_by(e.joint_names(), start, &delta, duration_s, 31)
}

/// `t` with every arm's gripper open at `open_m` before `close_at_s` and
/// closed after it: a grasp during the motion.
pub fn closing_at(
    e: &pa_core::Embodiment,
    mut t: Trajectory,
    open_m: f64,
    close_at_s: f64,
) -> Trajectory {
    for (time, row) in t.times_s.iter().zip(&mut t.positions) {
        for a in 0..e.arms.len() {
            row[e.gripper_index(a)] = if *time < close_at_s { open_m } else { 0.0 };
        }
    }
    t
}

/// The fault an execution that had to fail ended in, and how long after
/// its arm's gripper was sent "close" it came, seconds.
pub fn fault_after_close(
    result: pa_core::Result<pa_core::ExecutionReport>,
) -> (pa_core::ExecutionFault, f64) {
    let report = match result {
        Err(pa_core::Error::Execution(r)) => r,
        other => panic!("the execution did not fail: {other:?}"),
    };
    let fault = report.fault.unwrap();
    let arm = fault.arm.clone().unwrap();
    let sent_at: f64 = report
        .events
        .iter()
        .find_map(|l| {
            l.strip_prefix(&format!("the {arm} gripper was sent \"close\" at t = "))?
                .strip_suffix(" s")
        })
        .unwrap_or_else(|| panic!("{:#?}", report.events))
        .parse()
        .unwrap();
    let after = fault.at_s.unwrap() - sent_at;
    eprintln!(
        "{}: {after:.2} s after the close was sent",
        fault.kind.as_str()
    );
    (fault, after)
}

/// A camera that always shows one grey `width` x `height` frame, written
/// into `dir`.
pub fn still_camera(dir: &Path, width: u32, height: u32) -> Cameras {
    let path = dir.join("frame.png");
    let grey = vec![90u8; (width * height * 3) as usize];
    image::save_buffer(&path, &grey, width, height, image::ExtendedColorType::Rgb8).unwrap();
    Cameras::files(&path, "third-person").unwrap()
}

/// The ROS 2 driver's cameras as its settings name them (its
/// `image_topic`), standing for the third-person view.
#[allow(dead_code)]
pub fn ros2_cameras(s: &pa_robots::ros2::Ros2Settings) -> Cameras {
    Cameras::open(
        &s.camera_settings("third-person"),
        Some("third-person"),
        &s.network,
    )
    .unwrap()
}
