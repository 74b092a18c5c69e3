//! Serial-chain forward kinematics: chains of revolute joints as a URDF
//! describes them (a fixed origin, then a rotation about an axis), and the
//! Denavit-Hartenberg parameters vendors publish, used to check them.

use glam::{DMat4, DVec3};
use serde::{Deserialize, Serialize};

/// One revolute joint of a chain: its frame in the parent link's frame at
/// zero position, and the axis it turns about in that frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainJoint {
    /// Joint name, as in the robot description.
    pub name: String,
    /// Parent link frame to joint frame at zero position (metres).
    pub origin: DMat4,
    /// Unit rotation axis in the joint frame.
    pub axis: DVec3,
}

/// A serial chain of revolute joints from a base link to a tip link, as
/// read from a URDF (fixed joints folded into the origins).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointChain {
    /// Joints from the base outwards.
    pub joints: Vec<ChainJoint>,
    /// Frame of the last joint's child link to the tip frame (metres).
    pub tip: DMat4,
}

impl JointChain {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Frames in the coordinates `base` is given in, for joint positions
    /// `q_rad` (one per joint): the base, then each joint's frame (its
    /// origin is the origin of the joint's child link), then the tip.
    /// `dof() + 2` frames in all.
    pub fn frames(&self, base: DMat4, q_rad: &[f64]) -> Vec<DMat4> {
        let mut out = Vec::with_capacity(self.joints.len() + 2);
        out.push(base);
        let mut t = base;
        for (joint, q) in self.joints.iter().zip(q_rad) {
            t *= joint.origin;
            out.push(t);
            t *= DMat4::from_axis_angle(joint.axis, *q);
        }
        out.push(t * self.tip);
        out
    }

    /// The tip frame.
    pub fn tip_frame(&self, base: DMat4, q_rad: &[f64]) -> DMat4 {
        self.joints.iter().zip(q_rad).fold(base, |t, (joint, q)| {
            t * joint.origin * DMat4::from_axis_angle(joint.axis, *q)
        }) * self.tip
    }

    /// The same kinematics as a DH chain (each DH link becomes a joint about
    /// z whose origin is the previous link's fixed part), for robots whose
    /// vendors publish DH tables.
    pub fn from_dh(chain: &DhChain, names: &[String]) -> Self {
        let mut joints = Vec::with_capacity(chain.links.len());
        let mut origin = DMat4::IDENTITY;
        for (link, name) in chain.links.iter().zip(names) {
            joints.push(ChainJoint {
                name: name.clone(),
                origin: origin * DMat4::from_rotation_z(link.theta_offset_rad),
                axis: DVec3::Z,
            });
            origin = DMat4::from_translation(DVec3::new(link.a_m, 0.0, link.d_m))
                * DMat4::from_rotation_x(link.alpha_rad);
        }
        Self {
            joints,
            tip: origin,
        }
    }
}

/// One link in the standard DH convention: `Rz(theta) Tz(d) Tx(a) Rx(alpha)`,
/// with `theta = q + theta_offset_rad`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DhLink {
    /// Offset along the previous z axis, metres.
    pub d_m: f64,
    /// Length along the new x axis, metres.
    pub a_m: f64,
    /// Twist about the new x axis, radians.
    pub alpha_rad: f64,
    /// Added to the joint position, radians.
    pub theta_offset_rad: f64,
}

impl DhLink {
    /// The transform from frame i-1 to frame i for joint position `q_rad`.
    pub fn transform(&self, q_rad: f64) -> DMat4 {
        let (st, ct) = (q_rad + self.theta_offset_rad).sin_cos();
        let (sa, ca) = self.alpha_rad.sin_cos();
        DMat4::from_cols_array(&[
            ct,
            st,
            0.0,
            0.0,
            -st * ca,
            ct * ca,
            sa,
            0.0,
            st * sa,
            -ct * sa,
            ca,
            0.0,
            self.a_m * ct,
            self.a_m * st,
            self.d_m,
            1.0,
        ])
    }
}

/// A chain of revolute DH links.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DhChain {
    /// Links from the base outwards.
    pub links: Vec<DhLink>,
}

impl DhChain {
    /// The UR3 (CB3) arm, from the vendor's published DH table.
    pub fn ur3() -> Self {
        use std::f64::consts::FRAC_PI_2;
        let d = [0.1519, 0.0, 0.0, 0.11235, 0.08535, 0.0819];
        let a = [0.0, -0.24365, -0.21325, 0.0, 0.0, 0.0];
        let alpha = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
        Self {
            links: (0..6)
                .map(|i| DhLink {
                    d_m: d[i],
                    a_m: a[i],
                    alpha_rad: alpha[i],
                    theta_offset_rad: 0.0,
                })
                .collect(),
        }
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.links.len()
    }

    /// Frames 0..=n in the coordinates of `base` (frame 0 is `base` itself).
    /// `q_rad` must have one entry per link.
    pub fn frames(&self, base: DMat4, q_rad: &[f64]) -> Vec<DMat4> {
        let mut out = Vec::with_capacity(self.links.len() + 1);
        let mut t = base;
        out.push(t);
        for (link, q) in self.links.iter().zip(q_rad) {
            t *= link.transform(*q);
            out.push(t);
        }
        out
    }

    /// The last frame (the flange).
    pub fn flange(&self, base: DMat4, q_rad: &[f64]) -> DMat4 {
        self.links
            .iter()
            .zip(q_rad)
            .fold(base, |t, (link, q)| t * link.transform(*q))
    }
}

/// Origin of a homogeneous transform.
pub fn origin(t: &DMat4) -> DVec3 {
    t.w_axis.truncate()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ur3_zero_pose_matches_dh_table() {
        // At q = 0 the UR arm lies stretched along -x of its base:
        // x = a2 + a3, y = -(d4 + d6), z = d1 - d5.
        let chain = DhChain::ur3();
        let p = origin(&chain.flange(DMat4::IDENTITY, &[0.0; 6]));
        let expected = DVec3::new(-0.24365 - 0.21325, -0.11235 - 0.0819, 0.1519 - 0.08535);
        assert!((p - expected).length() < 1e-12, "{p:?} vs {expected:?}");
    }

    #[test]
    fn ur3_shoulder_pan_rotates_about_base_z() {
        let chain = DhChain::ur3();
        let q0 = [0.0, -1.0, 1.2, -0.3, 0.4, 0.5];
        let mut q1 = q0;
        q1[0] = std::f64::consts::FRAC_PI_2;
        let p0 = origin(&chain.flange(DMat4::IDENTITY, &q0));
        let p1 = origin(&chain.flange(DMat4::IDENTITY, &q1));
        // A quarter turn of the pan joint maps (x, y, z) to (-y, x, z).
        assert!((p1 - DVec3::new(-p0.y, p0.x, p0.z)).length() < 1e-12);
        // Link lengths are conserved: elbow-to-shoulder distance is |a2|.
        let f = chain.frames(DMat4::IDENTITY, &q0);
        assert!(((origin(&f[2]) - origin(&f[1])).length() - 0.24365).abs() < 1e-12);
        assert!(((origin(&f[3]) - origin(&f[2])).length() - 0.21325).abs() < 1e-12);
    }

    #[test]
    fn joint_chain_from_dh_matches_dh_everywhere() {
        let dh = DhChain::ur3();
        let names: Vec<String> = (0..6).map(|i| format!("j{i}")).collect();
        let chain = JointChain::from_dh(&dh, &names);
        let base = DMat4::from_translation(DVec3::new(0.1, 0.2, 0.3)) * DMat4::from_rotation_z(1.0);
        for q in [
            [0.0; 6],
            [0.3, -1.2, 1.9, -0.4, 1.1, 2.5],
            [-2.0, 0.5, -0.7, 3.0, -1.5, 0.2],
        ] {
            let a = dh.frames(base, &q);
            let b = chain.frames(base, &q);
            assert_eq!(b.len(), 8);
            // Joint k's frame has the origin of DH frame k - 1; the tip is the flange.
            for k in 0..6 {
                assert!((origin(&a[k]) - origin(&b[k + 1])).length() < 1e-12);
            }
            assert!(a[6].abs_diff_eq(b[7], 1e-12));
            assert!(a[6].abs_diff_eq(chain.tip_frame(base, &q), 1e-12));
        }
    }

    #[test]
    fn ur3_elbow_bent_pose_by_hand() {
        // q2 = -pi/2 points the upper arm straight up: frame 2 sits |a2| above frame 1.
        let chain = DhChain::ur3();
        let f = chain.frames(
            DMat4::IDENTITY,
            &[0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0],
        );
        let p2 = origin(&f[2]);
        assert!(
            (p2 - DVec3::new(0.0, 0.0, 0.1519 + 0.24365)).length() < 1e-12,
            "{p2:?}"
        );
    }
}
