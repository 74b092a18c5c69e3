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

/// Why a URDF does not give the chain or transform asked for.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// A link named in the embodiment file is not in the URDF.
    #[error("the URDF has no link \"{name}\" (links: {links})")]
    NoLink {
        /// The link asked for.
        name: String,
        /// The URDF's links, sorted, comma-separated.
        links: String,
    },
    /// No chain of joints leads from `base` down to `tip`.
    #[error("link \"{tip}\" does not hang below \"{base}\" in the URDF")]
    NotBelow {
        /// The lower link.
        tip: String,
        /// The upper link.
        base: String,
    },
    /// Following parents never reaches the base.
    #[error("the URDF's joints form a loop")]
    Loop,
    /// Two composed URDFs share a name.
    #[error("\"{0}\" is in more than one of the composed URDFs: give them different `prefix`es")]
    Collision(String),
    /// A revolute joint without an axis.
    #[error("joint \"{0}\" has a zero axis")]
    ZeroAxis(String),
    /// A joint type a chain cannot take (prismatic, floating, planar).
    #[error("joint \"{joint}\" between \"{base}\" and \"{tip}\" is {kind}; arm and torso chains take revolute, continuous and fixed joints (describe a gripper under [arms.gripper])")]
    Unsupported {
        /// The joint.
        joint: String,
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
        /// Its type, as urdf-rs names it.
        kind: String,
    },
    /// Only fixed joints between the two links.
    #[error("no moving joint between \"{base}\" and \"{tip}\"")]
    NoMovingJoint {
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
    },
    /// A joint that moves lies between links that must be fixed together.
    #[error("joint \"{joint}\" between \"{from}\" and \"{to}\" moves; \"{to}\" must be fixed to \"{from}\"")]
    Moves {
        /// The joint.
        joint: String,
        /// The upper link.
        from: String,
        /// The lower link.
        to: String,
    },
    /// Every link is some joint's child.
    #[error("the URDF has no root link")]
    NoRoot,
    /// Several links are no joint's child.
    #[error("the URDF has several root links: {0}")]
    SeveralRoots(String),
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

/// The link that composed URDFs hang from.
pub const COMPOSED_ROOT: &str = "composed_root";

/// Several URDFs as one robot: each one's link and joint names prefixed,
/// its root fixed to a new root link ([`COMPOSED_ROOT`]) at its mounting
/// pose (`mount`: the transform from the composed root to its root).
/// Names that still collide are refused.
pub fn compose<'a>(
    name: &str,
    parts: impl IntoIterator<Item = (&'a Robot, &'a str, DMat4)>,
) -> Result<Robot, UrdfError> {
    let mut links = vec![urdf_rs::Link {
        name: COMPOSED_ROOT.into(),
        inertial: Default::default(),
        visual: Vec::new(),
        collision: Vec::new(),
    }];
    let mut joints = Vec::new();
    for (robot, prefix, mount) in parts {
        let root = root(robot)?;
        let named = |n: &str| format!("{prefix}{n}");
        for l in &robot.links {
            links.push(urdf_rs::Link {
                name: named(&l.name),
                ..l.clone()
            });
        }
        for j in &robot.joints {
            let mut j = j.clone();
            j.name = named(&j.name);
            j.parent.link = named(&j.parent.link);
            j.child.link = named(&j.child.link);
            if let Some(m) = &mut j.mimic {
                m.joint = named(&m.joint);
            }
            joints.push(j);
        }
        let (_, rotation, translation) = mount.to_scale_rotation_translation();
        // Fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
        let (yaw, pitch, roll) = rotation.to_euler(glam::EulerRot::ZYX);
        joints.push(Joint {
            name: named("mount"),
            joint_type: JointType::Fixed,
            origin: urdf_rs::Pose {
                xyz: urdf_rs::Vec3(translation.to_array()),
                rpy: urdf_rs::Vec3([roll, pitch, yaw]),
            },
            parent: urdf_rs::LinkName {
                link: COMPOSED_ROOT.into(),
            },
            child: urdf_rs::LinkName { link: named(root) },
            axis: Default::default(),
            limit: Default::default(),
            calibration: None,
            dynamics: None,
            mimic: None,
            safety_controller: None,
        });
    }
    for names in [
        links.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(),
        joints.iter().map(|j| j.name.as_str()).collect(),
    ] {
        let mut sorted = names.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(UrdfError::Collision(w[0].to_string()));
        }
    }
    Ok(Robot {
        name: name.into(),
        version: None,
        links,
        joints,
        materials: Vec::new(),
    })
}

/// The joints from `base` down to `tip`, base first, or a message saying why
/// there is no such path.
fn path<'a>(robot: &'a Robot, base: &str, tip: &str) -> Result<Vec<&'a Joint>, UrdfError> {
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
                return Err(UrdfError::NotBelow {
                    tip: tip.into(),
                    base: base.into(),
                })
            }
        }
        if joints.len() > robot.joints.len() {
            return Err(UrdfError::Loop);
        }
    }
    joints.reverse();
    Ok(joints)
}

fn link_exists(robot: &Robot, name: &str) -> Result<(), UrdfError> {
    if robot.links.iter().any(|l| l.name == name) {
        Ok(())
    } else {
        let mut names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        names.sort_unstable();
        Err(UrdfError::NoLink {
            name: name.into(),
            links: names.join(", "),
        })
    }
}

/// The revolute chain from `base` to `tip`: fixed joints are folded into the
/// next origin (or the tip); any other joint type is refused. The limits are
/// the URDF's as written (a continuous joint's position limits are one turn
/// either way; a joint without `<limit>` has zeros), checked by the caller
/// once the embodiment file's own limits are applied.
pub fn chain(robot: &Robot, base: &str, tip: &str) -> Result<ChainWithLimits, UrdfError> {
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
                    return Err(UrdfError::ZeroAxis(j.name.clone()));
                }
                let (lower, upper) = if matches!(j.joint_type, JointType::Continuous) {
                    (-std::f64::consts::TAU, std::f64::consts::TAU)
                } else {
                    (j.limit.lower, j.limit.upper)
                };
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
                return Err(UrdfError::Unsupported {
                    joint: j.name.clone(),
                    base: base.into(),
                    tip: tip.into(),
                    kind: format!("{other:?}"),
                })
            }
        }
    }
    if joints.is_empty() {
        return Err(UrdfError::NoMovingJoint {
            base: base.into(),
            tip: tip.into(),
        });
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
pub fn fixed(robot: &Robot, from: &str, to: &str) -> Result<DMat4, UrdfError> {
    let mut acc = DMat4::IDENTITY;
    for j in path(robot, from, to)? {
        if !matches!(j.joint_type, JointType::Fixed) {
            return Err(UrdfError::Moves {
                joint: j.name.clone(),
                from: from.into(),
                to: to.into(),
            });
        }
        acc *= pose(&j.origin);
    }
    Ok(acc)
}

/// The URDF's root link: the one link that is no joint's child.
pub fn root(robot: &Robot) -> Result<&str, UrdfError> {
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !robot.joints.iter().any(|j| j.child.link == *l))
        .collect();
    match roots.as_slice() {
        [one] => Ok(one),
        [] => Err(UrdfError::NoRoot),
        many => Err(UrdfError::SeveralRoots(many.join(", "))),
    }
}
