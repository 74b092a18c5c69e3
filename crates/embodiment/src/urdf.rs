//! Reading kinematics out of a URDF: serial chains between two links, and
//! the fixed transform between links no moving joint separates.

use glam::{DMat4, DVec3};
use pa_core::{ChainJoint, JointChain};
use urdf_rs::{Joint, JointType, Robot};

/// A chain's kinematics and the URDF's limits of its joints.
pub struct ChainWithLimits {
    /// The chain.
    pub chain: JointChain,
    /// Per joint: lower and upper position (radians), velocity (rad/s).
    pub limits: Vec<(f64, f64, f64)>,
    /// Links whose origins are chain frames, with the frame index (see
    /// [`JointChain::frames`]).
    pub frame_links: Vec<(String, usize)>,
}

/// The transform of a URDF `<origin>`: translation, then fixed-axis roll,
/// pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).
pub fn pose(p: &urdf_rs::Pose) -> DMat4 {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    DMat4::from_translation(DVec3::new(x, y, z))
        * DMat4::from_rotation_z(yaw)
        * DMat4::from_rotation_y(pitch)
        * DMat4::from_rotation_x(roll)
}

/// The joints from `base` down to `tip`, base first, or a message saying why
/// there is no such path.
fn path<'a>(robot: &'a Robot, base: &str, tip: &str) -> Result<Vec<&'a Joint>, String> {
    link_exists(robot, base)?;
    link_exists(robot, tip)?;
    let mut joints = Vec::new();
    let mut link = tip;
    while link != base {
        match robot.joints.iter().find(|j| j.child.link == link) {
            Some(j) => {
                joints.push(j);
                link = &j.parent.link;
            }
            None => {
                return Err(format!(
                    "link \"{tip}\" does not hang below \"{base}\" in the URDF"
                ))
            }
        }
        if joints.len() > robot.joints.len() {
            return Err("the URDF's joints form a loop".into());
        }
    }
    joints.reverse();
    Ok(joints)
}

fn link_exists(robot: &Robot, name: &str) -> Result<(), String> {
    if robot.links.iter().any(|l| l.name == name) {
        Ok(())
    } else {
        let mut names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        names.sort_unstable();
        Err(format!(
            "the URDF has no link \"{name}\" (links: {})",
            names.join(", ")
        ))
    }
}

/// The revolute chain from `base` to `tip`: fixed joints are folded into the
/// next origin (or the tip); any other joint type is refused.
pub fn chain(robot: &Robot, base: &str, tip: &str) -> Result<ChainWithLimits, String> {
    let mut joints = Vec::new();
    let mut limits = Vec::new();
    let mut frame_links = vec![(base.to_string(), 0)];
    let mut acc = DMat4::IDENTITY;
    for j in path(robot, base, tip)? {
        acc *= pose(&j.origin);
        match &j.joint_type {
            JointType::Fixed => {}
            JointType::Revolute | JointType::Continuous => {
                let axis = DVec3::from_array(j.axis.xyz.0);
                if axis.length() < 1e-9 {
                    return Err(format!("joint \"{}\" has a zero axis", j.name));
                }
                let (lower, upper) = if matches!(j.joint_type, JointType::Continuous) {
                    (-std::f64::consts::TAU, std::f64::consts::TAU)
                } else {
                    (j.limit.lower, j.limit.upper)
                };
                if lower >= upper || j.limit.velocity <= 0.0 {
                    return Err(format!(
                        "joint \"{}\" needs <limit lower < upper and velocity > 0> (found {lower}, {upper}, {})",
                        j.name, j.limit.velocity
                    ));
                }
                joints.push(ChainJoint {
                    name: j.name.clone(),
                    origin: acc,
                    axis: axis.normalize(),
                });
                limits.push((lower, upper, j.limit.velocity));
                frame_links.push((j.child.link.clone(), joints.len()));
                acc = DMat4::IDENTITY;
            }
            other => {
                return Err(format!(
                    "joint \"{}\" between \"{base}\" and \"{tip}\" is {other:?}; arm and torso chains take revolute, continuous and fixed joints (describe a gripper under [arms.gripper])",
                    j.name
                ))
            }
        }
    }
    if joints.is_empty() {
        return Err(format!("no moving joint between \"{base}\" and \"{tip}\""));
    }
    frame_links.push((tip.to_string(), joints.len() + 1));
    Ok(ChainWithLimits {
        chain: JointChain { joints, tip: acc },
        limits,
        frame_links,
    })
}

/// The transform from link `from` to link `to` when only fixed joints lie
/// between them.
pub fn fixed(robot: &Robot, from: &str, to: &str) -> Result<DMat4, String> {
    let mut acc = DMat4::IDENTITY;
    for j in path(robot, from, to)? {
        if !matches!(j.joint_type, JointType::Fixed) {
            return Err(format!(
                "joint \"{}\" between \"{from}\" and \"{to}\" moves; \"{to}\" must be fixed to \"{from}\"",
                j.name
            ));
        }
        acc *= pose(&j.origin);
    }
    Ok(acc)
}

/// The URDF's root link: the one link that is no joint's child.
pub fn root(robot: &Robot) -> Result<&str, String> {
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !robot.joints.iter().any(|j| j.child.link == *l))
        .collect();
    match roots.as_slice() {
        [one] => Ok(one),
        [] => Err("the URDF has no root link".into()),
        many => Err(format!(
            "the URDF has several root links: {}",
            many.join(", ")
        )),
    }
}
