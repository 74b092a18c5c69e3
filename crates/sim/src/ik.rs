//! Inverse kinematics, from `pa_core::ik` (the adapter's pose sampling
//! uses it too); tested here on the shipped UR3.

pub use pa_core::ik::*;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ur3;
    use glam::DVec3;

    #[test]
    fn reaches_a_point_over_the_table_pointing_down() {
        let e = ur3::embodiment();
        let seed = e.ready_joints();
        for arm in 0..2 {
            let y = if arm == 0 { 0.15 } else { -0.15 };
            let target = tcp_pointing_down(DVec3::new(0.35, y, 0.05), 0.3);
            let q = solve_tcp(&e, arm, &target, &seed).expect("solution");
            let mut full = seed.clone();
            let o = e.arm_offset(arm);
            full[o..o + 6].copy_from_slice(&q);
            let reached = e.tcp(arm, &full);
            assert!((reached.w_axis.truncate() - target.w_axis.truncate()).length() < 2e-3);
            assert!(reached.z_axis.truncate().dot(DVec3::NEG_Z) > 0.999);
        }
    }
}
