//! Helpers shared by the ROS 2 driver's tests.

use pa_core::Trajectory;

/// A smooth move of every arm joint (not the grippers) by `delta_rad`.
pub fn smooth_move(
    e: &pa_core::Embodiment,
    start: &[f64],
    delta_rad: f64,
    duration_s: f64,
) -> Trajectory {
    let n = 31;
    let grippers: Vec<usize> = (0..e.arms.len())
        .map(|a| e.arm_offset(a) + e.arms[a].joint_names.len())
        .collect();
    Trajectory {
        joint_names: e.joint_names(),
        times_s: (0..n)
            .map(|i| duration_s * i as f64 / (n - 1) as f64)
            .collect(),
        positions: (0..n)
            .map(|i| {
                let u = i as f64 / (n - 1) as f64;
                let s = 3.0 * u * u - 2.0 * u * u * u;
                start
                    .iter()
                    .enumerate()
                    .map(|(k, q)| {
                        if grippers.contains(&k) {
                            *q
                        } else {
                            q + delta_rad * s
                        }
                    })
                    .collect()
            })
            .collect(),
    }
}
