//! Robots as description files. An embodiment file (TOML) names a URDF and
//! says which of its links make the arms, the torso, the keypoints and the
//! camera mounts; everything else the pipeline needs follows from it. Adding
//! a robot is writing such a file, not code.
//!
//! The three robots of the paper ship with the crate: `ur3-bimanual`, `g1`
//! and `gr1` (files under `robots/`).
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod file;
mod urdf;

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3};
use pa_core::embodiment::{
    CameraMount, CollectionBox, GripperDescription, KeypointSite, NamedCamera, TorsoDescription,
};
use pa_core::{
    ArmDescription, Embodiment, JointChain, JointLimits, Keypoint, PinholeCamera, SkeletonEdge,
};

pub use file::EmbodimentFile;

/// Why an embodiment could not be loaded; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum EmbodimentError {
    /// The file could not be read.
    #[error("{file}: cannot read it: {error}")]
    Io {
        /// The file.
        file: PathBuf,
        /// What the system said (shown once, not as a cause).
        error: std::io::Error,
    },
    /// The file is not valid TOML or URDF, or has the wrong shape.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// What was wrong, with the line where the parser knows it.
        message: String,
    },
    /// A field has a value that cannot work.
    #[error("{file}: {field}: {message}")]
    Field {
        /// The file.
        file: PathBuf,
        /// The field, as a TOML path (`arms[0].ready_rad`).
        field: String,
        /// What was expected.
        message: String,
    },
    /// Neither a shipped name nor an existing file.
    #[error("unknown embodiment \"{0}\": shipped ones are {shipped}; or give the path of an embodiment file (.toml)", shipped = SHIPPED.join(", "))]
    Unknown(String),
}

/// Result of loading.
pub type Result<T> = std::result::Result<T, EmbodimentError>;

/// Names of the shipped embodiments.
pub const SHIPPED: [&str; 3] = ["ur3-bimanual", "g1", "gr1"];

const SHIPPED_FILES: [(&str, &str, &str, &str); 3] = [
    (
        "ur3-bimanual",
        include_str!("../robots/ur3-bimanual/embodiment.toml"),
        "ur3_bimanual.urdf",
        include_str!("../robots/ur3-bimanual/ur3_bimanual.urdf"),
    ),
    (
        "g1",
        include_str!("../robots/g1/embodiment.toml"),
        "g1_upper_body.urdf",
        include_str!("../robots/g1/g1_upper_body.urdf"),
    ),
    (
        "gr1",
        include_str!("../robots/gr1/embodiment.toml"),
        "gr1_upper_body.urdf",
        include_str!("../robots/gr1/gr1_upper_body.urdf"),
    ),
];

/// A shipped embodiment by name.
pub fn shipped(name: &str) -> Result<Embodiment> {
    let (_, toml_text, urdf_name, urdf_text) = SHIPPED_FILES
        .iter()
        .find(|(n, ..)| *n == name)
        .ok_or_else(|| EmbodimentError::Unknown(name.to_string()))?;
    let label = PathBuf::from(format!("robots/{name}/embodiment.toml"));
    from_text(toml_text, &label, &|requested: &Path| {
        if requested.file_name().and_then(|f| f.to_str()) == Some(urdf_name) {
            Ok(urdf_text.to_string())
        } else {
            Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "not shipped",
            ))
        }
    })
}

/// A shipped embodiment's name, or the path of an embodiment file.
pub fn find(name_or_path: &str) -> Result<Embodiment> {
    if SHIPPED.contains(&name_or_path) {
        return shipped(name_or_path);
    }
    let path = Path::new(name_or_path);
    // What looks like a path is read as one, so a missing file says so.
    let looks_like_a_path = path.extension().is_some() || path.components().count() > 1;
    if path.is_file() || looks_like_a_path {
        return load(path);
    }
    Err(EmbodimentError::Unknown(name_or_path.to_string()))
}

/// Loads an embodiment file; its URDF is found relative to it.
pub fn load(path: &Path) -> Result<Embodiment> {
    let text = std::fs::read_to_string(path).map_err(|error| EmbodimentError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    from_text(&text, path, &|urdf: &Path| {
        std::fs::read_to_string(dir.join(urdf))
    })
}

/// Builds an embodiment from the text of a file called `file` (for messages),
/// reading the URDF it names with `read_urdf`.
pub fn from_text(
    text: &str,
    file: &Path,
    read_urdf: &dyn Fn(&Path) -> std::io::Result<String>,
) -> Result<Embodiment> {
    let mut parsed: EmbodimentFile = toml::from_str(text).map_err(|e| EmbodimentError::Parse {
        file: file.to_path_buf(),
        message: e.to_string(),
    })?;
    let sources: Vec<(String, file::UrdfSource)> = match (&parsed.urdf, parsed.urdfs.is_empty()) {
        (Some(one), true) => vec![(
            "urdf".to_string(),
            file::UrdfSource {
                file: one.clone(),
                prefix: String::new(),
                mount: Default::default(),
            },
        )],
        (None, false) => std::mem::take(&mut parsed.urdfs)
            .into_iter()
            .enumerate()
            .map(|(i, u)| (format!("urdfs[{i}].file"), u))
            .collect(),
        (Some(_), false) => {
            return Err(EmbodimentError::Field {
                file: file.to_path_buf(),
                field: "urdfs".into(),
                message: "give either `urdf` (one file) or `[[urdfs]]` (several), not both".into(),
            })
        }
        (None, true) => {
            return Err(EmbodimentError::Field {
                file: file.to_path_buf(),
                field: "urdf".into(),
                message: "missing: write urdf = \"robot.urdf\" (relative to this file), or one [[urdfs]] table per file to compose".into(),
            })
        }
    };
    let mut robots = Vec::new();
    for (field, source) in &sources {
        let urdf_file = file.parent().unwrap_or(Path::new("")).join(&source.file);
        let urdf_text = read_urdf(Path::new(&source.file)).map_err(|e| EmbodimentError::Field {
            file: file.to_path_buf(),
            field: field.clone(),
            message: format!("cannot read {}: {e}", urdf_file.display()),
        })?;
        let robot = urdf_rs::read_from_string(&urdf_text).map_err(|e| EmbodimentError::Parse {
            file: urdf_file.clone(),
            message: format!("not a readable URDF ({e}); is the file complete?"),
        })?;
        robots.push((robot, source));
    }
    let single = match robots.as_slice() {
        // One file, unprefixed and unmoved, is the robot as it is; with a
        // mount it is composed, so the mount moves it.
        [(robot, source)]
            if source.prefix.is_empty()
                && source.mount.xyz_m == [0.0; 3]
                && source.mount.rpy_rad == [0.0; 3] =>
        {
            Some(robot.clone())
        }
        _ => None,
    };
    let robot = if let Some(robot) = single {
        robot
    } else {
        urdf::compose(
            &parsed.name,
            robots
                .iter()
                .map(|(r, s)| (r, s.prefix.as_str(), placement(&s.mount))),
        )
        .map_err(|m| EmbodimentError::Field {
            file: file.to_path_buf(),
            field: "urdfs".into(),
            message: m.to_string(),
        })?
    };
    Builder {
        file: file.to_path_buf(),
        robot,
    }
    .build(parsed)
}

struct Builder {
    file: PathBuf,
    robot: urdf_rs::Robot,
}

/// A chain read from the URDF and completed by the file.
struct BuiltChain {
    names: Vec<String>,
    chain: JointChain,
    limits: Vec<JointLimits>,
    ready: Vec<f64>,
    half_range: Vec<f64>,
    link_radius_m: f64,
    frame_links: Vec<(String, usize)>,
}

impl Builder {
    fn err(&self, field: impl Into<String>, message: impl std::fmt::Display) -> EmbodimentError {
        EmbodimentError::Field {
            file: self.file.clone(),
            field: field.into(),
            message: message.to_string(),
        }
    }

    fn build(self, f: EmbodimentFile) -> Result<Embodiment> {
        let root = urdf::root(&self.robot).map_err(|m| self.err("urdf", m))?;
        let world_from_root = placement(&f.root);
        let torso = match &f.torso {
            Some(t) => {
                let built = self.chain("torso", t)?;
                let mount = urdf::fixed(&self.robot, root, &t.base_link)
                    .map_err(|m| self.err("torso.base_link", m))?;
                Some((built, world_from_root * mount, t.tip_link.clone()))
            }
            None => None,
        };
        if f.arms.is_empty() {
            return Err(self.err("arms", "at least one [[arms]] table is needed"));
        }
        let mut arms = Vec::new();
        let mut arm_frames = Vec::new();
        for (i, a) in f.arms.iter().enumerate() {
            let field = format!("arms[{i}]");
            let name = a
                .name
                .clone()
                .ok_or_else(|| self.err(format!("{field}.name"), "each arm needs a name"))?;
            let g = a.gripper.as_ref().ok_or_else(|| {
                self.err(
                    format!("{field}.gripper"),
                    "each arm needs a [arms.gripper] table",
                )
            })?;
            for (key, v) in [
                ("max_opening_m", g.max_opening_m),
                ("finger_length_m", g.finger_length_m),
                ("finger_thickness_m", g.finger_thickness_m),
                ("finger_width_m", g.finger_width_m),
                ("speed_m_per_s", g.speed_m_per_s),
            ] {
                if !positive(v) {
                    return Err(self.err(format!("{field}.gripper.{key}"), "must be above 0"));
                }
            }
            let built = self.chain(&field, a)?;
            let world_from_base = match &torso {
                Some((_, _, tip)) => urdf::fixed(&self.robot, tip, &a.base_link),
                None => urdf::fixed(&self.robot, root, &a.base_link).map(|m| world_from_root * m),
            }
            .map_err(|m| self.err(format!("{field}.base_link"), m))?;
            arm_frames.push((name.clone(), built.frame_links.clone()));
            let mut link_names: Vec<(usize, String)> = built
                .frame_links
                .iter()
                .map(|(link, frame)| (*frame, link.clone()))
                .collect();
            link_names.sort();
            link_names.dedup_by_key(|(frame, _)| *frame);
            arms.push(ArmDescription {
                link_names: link_names.into_iter().map(|(_, l)| l).collect(),
                name,
                joint_names: built.names,
                chain: built.chain,
                world_from_base,
                limits: built.limits,
                collection_centre_rad: built.ready,
                collection_half_range_rad: built.half_range,
                gripper: GripperDescription {
                    joint_name: g.joint.clone(),
                    max_opening_m: g.max_opening_m,
                    finger_length_m: g.finger_length_m,
                    tcp_offset_m: g.tcp_offset_m,
                    finger_thickness_m: g.finger_thickness_m,
                    finger_width_m: g.finger_width_m,
                    speed_m_per_s: g.speed_m_per_s,
                },
                link_radius_m: built.link_radius_m,
            });
        }
        let keypoints = self.keypoints(&f, &arm_frames)?;
        let skeleton = self.skeleton(&f, &keypoints)?;
        let torso_tip_link = torso.as_ref().map(|(_, _, tip)| tip.as_str());
        let cameras = self.cameras(&f, root, world_from_root, torso_tip_link)?;
        let collection_box = match &f.collection_box {
            Some(b) => {
                if (0..3).any(|k| b.min_m[k] >= b.max_m[k]) {
                    return Err(
                        self.err("collection_box", "min_m must be below max_m on every axis")
                    );
                }
                CollectionBox {
                    min_m: b.min_m,
                    max_m: b.max_m,
                }
            }
            None => CollectionBox::default(),
        };
        let mut names: Vec<String> = Vec::new();
        let torso = torso.map(|(t, world_from_base, _)| TorsoDescription {
            joint_names: t.names,
            chain: t.chain,
            world_from_base,
            limits: t.limits,
            collection_centre_rad: t.ready,
            collection_half_range_rad: t.half_range,
            link_radius_m: t.link_radius_m,
        });
        let mut e = Embodiment {
            name: f.name.clone(),
            description: f.description.trim().to_string(),
            torso,
            arms,
            keypoints,
            skeleton,
            cameras,
            collection_box,
        };
        for n in e.joint_names() {
            if names.contains(&n) {
                return Err(self.err("arms", format!("joint \"{n}\" appears twice")));
            }
            names.push(n);
        }
        // A torso camera given in the world: where the world stands seen
        // from the torso's tip at the ready pose.
        let tip_from_world = e.torso_tip(&e.ready_joints()).inverse();
        for (named, c) in e.cameras.iter_mut().zip(&f.cameras) {
            if c.frame == Some(file::CameraFrame::World) && named.mount == CameraMount::Torso {
                named.mount_from_file_frame = tip_from_world;
                named.camera.world_from_camera = tip_from_world * named.camera.world_from_camera;
            }
        }
        Ok(e)
    }

    fn chain(&self, field: &str, c: &file::ChainFile) -> Result<BuiltChain> {
        if field == "torso" && (c.name.is_some() || c.gripper.is_some() || c.tool.is_some()) {
            return Err(self.err(field, "the torso has no name, gripper or tool"));
        }
        let mut read = urdf::chain(&self.robot, &c.base_link, &c.tip_link)
            .map_err(|m| self.err(format!("{field}.tip_link"), m))?;
        if let Some(tool) = &c.tool {
            // The tool frame replaces the tip link's as the arm's last frame.
            read.chain.tip *= placement(tool);
        }
        let names: Vec<String> = read.chain.joints.iter().map(|j| j.name.clone()).collect();
        let dof = names.len();
        let describe = format!(
            "{dof} values, one per joint from \"{}\" to \"{}\" ({})",
            c.base_link,
            c.tip_link,
            names.join(", ")
        );
        for (key, v) in [
            ("ready_rad", &c.ready_rad),
            ("collection_half_range_rad", &c.collection_half_range_rad),
        ] {
            if v.len() != dof {
                return Err(self.err(
                    format!("{field}.{key}"),
                    format!("expected {describe}, found {}", v.len()),
                ));
            }
        }
        if !positive(c.acceleration_rad_s2) {
            return Err(self.err(format!("{field}.acceleration_rad_s2"), "must be above 0"));
        }
        for name in c.limits.keys() {
            if !names.contains(name) {
                return Err(self.err(
                    format!("{field}.limits.{name}"),
                    format!("no such joint in the chain ({})", names.join(", ")),
                ));
            }
        }
        let mut limits = Vec::with_capacity(dof);
        for (k, (lower, upper, velocity)) in read.limits.iter().enumerate() {
            let over = c.limits.get(&names[k]);
            let l = JointLimits {
                lower: over.and_then(|o| o.lower_rad).unwrap_or(*lower),
                upper: over.and_then(|o| o.upper_rad).unwrap_or(*upper),
                velocity: over.and_then(|o| o.velocity_rad_s).unwrap_or(*velocity),
                acceleration: over
                    .and_then(|o| o.acceleration_rad_s2)
                    .unwrap_or(c.acceleration_rad_s2),
            };
            if l.lower >= l.upper || l.velocity <= 0.0 || l.acceleration <= 0.0 {
                let name = &names[k];
                let table = if field == "torso" { "torso" } else { "arms" };
                let mut wrong = Vec::new();
                let mut give = Vec::new();
                if l.lower >= l.upper {
                    wrong.push(format!(
                        "lower {} rad is not below upper {} rad",
                        l.lower, l.upper
                    ));
                    give.push("lower_rad = -3.14, upper_rad = 3.14");
                }
                if l.velocity <= 0.0 {
                    wrong.push(format!("velocity {} rad/s", l.velocity));
                    give.push("velocity_rad_s = 3.0");
                }
                if l.acceleration <= 0.0 {
                    wrong.push(format!("acceleration {} rad/s^2", l.acceleration));
                    give.push("acceleration_rad_s2 = 5.0");
                }
                return Err(self.err(
                    format!("{field}.limits.{name}"),
                    format!(
                        "joint \"{name}\" has {} (from the URDF's <limit>, {}, and this file); \
                         give it here, e.g. [{table}.limits.{name}] {}",
                        wrong.join(", "),
                        if *lower == 0.0 && *upper == 0.0 && *velocity == 0.0 {
                            "which is missing".to_string()
                        } else {
                            format!("lower {lower}, upper {upper}, velocity {velocity}")
                        },
                        give.join(", ")
                    ),
                ));
            }
            if c.ready_rad[k] < l.lower || c.ready_rad[k] > l.upper {
                return Err(self.err(
                    format!("{field}.ready_rad"),
                    format!(
                        "{} = {} lies outside its limits [{}, {}]",
                        names[k], c.ready_rad[k], l.lower, l.upper
                    ),
                ));
            }
            limits.push(l);
        }
        Ok(BuiltChain {
            names,
            chain: read.chain,
            limits,
            ready: c.ready_rad.clone(),
            half_range: c.collection_half_range_rad.clone(),
            link_radius_m: c.link_radius_m.unwrap_or(0.03),
            frame_links: read.frame_links,
        })
    }

    fn keypoints(
        &self,
        f: &EmbodimentFile,
        arm_frames: &[(String, Vec<(String, usize)>)],
    ) -> Result<Vec<Keypoint>> {
        let mut out: Vec<Keypoint> = Vec::new();
        for (i, k) in f.keypoints.iter().enumerate() {
            let field = format!("keypoints[{i}]");
            if out.iter().any(|o| o.name == k.name) {
                return Err(self.err(
                    format!("{field}.name"),
                    format!("\"{}\" is used twice", k.name),
                ));
            }
            if k.finger.is_some() && k.fingertip.is_none() {
                return Err(self.err(format!("{field}.finger"), "`finger` goes with `fingertip`"));
            }
            let (arm, site) = match (&k.link, &k.fingertip) {
                (Some(link), None) => arm_frames
                    .iter()
                    .enumerate()
                    .find_map(|(a, (_, links))| {
                        links
                            .iter()
                            .find(|(l, _)| l == link)
                            .map(|(_, f)| (a, KeypointSite::Frame(*f)))
                    })
                    .ok_or_else(|| {
                        let known: Vec<&str> = arm_frames
                            .iter()
                            .flat_map(|(_, l)| l.iter().map(|(n, _)| n.as_str()))
                            .collect();
                        self.err(
                            format!("{field}.link"),
                            format!(
                                "\"{link}\" is not a frame of an arm chain; keypoint links are an arm's base link, the child link of one of its joints, or its tip link: {}",
                                known.join(", ")
                            ),
                        )
                    })?,
                (None, Some(side)) => {
                    let a = arm_frames.iter().position(|(n, _)| n == side).ok_or_else(|| {
                        self.err(format!("{field}.fingertip"), format!("no arm named \"{side}\""))
                    })?;
                    match k.finger.unwrap_or(1) {
                        1 => (a, KeypointSite::Fingertip),
                        2 => (a, KeypointSite::SecondFingertip),
                        other => {
                            return Err(self.err(
                                format!("{field}.finger"),
                                format!("a parallel gripper has fingers 1 and 2, not {other}"),
                            ))
                        }
                    }
                }
                _ => {
                    return Err(self.err(
                        field,
                        "give exactly one of `link` (a link's origin) or `fingertip` (an arm's name)",
                    ))
                }
            };
            if k.offset_m.is_some() && k.link.is_none() {
                return Err(self.err(
                    format!("{field}.offset_m"),
                    "`offset_m` is a point in the frame of `link`; a fingertip has none",
                ));
            }
            out.push(Keypoint {
                name: k.name.clone(),
                arm,
                site,
                offset_m: k.offset_m.unwrap_or_default(),
            });
        }
        if out.is_empty() {
            return Err(self.err("keypoints", "at least one keypoint is needed"));
        }
        Ok(out)
    }

    fn skeleton(&self, f: &EmbodimentFile, keypoints: &[Keypoint]) -> Result<Vec<SkeletonEdge>> {
        let index = |i: usize, name: &str| {
            keypoints
                .iter()
                .position(|k| k.name == name)
                .ok_or_else(|| {
                    self.err(
                        format!("skeleton[{i}]"),
                        format!("no keypoint named \"{name}\""),
                    )
                })
        };
        f.skeleton
            .iter()
            .enumerate()
            .map(|(i, [a, b])| {
                Ok(SkeletonEdge {
                    from: index(i, a)?,
                    to: index(i, b)?,
                })
            })
            .collect()
    }

    fn cameras(
        &self,
        f: &EmbodimentFile,
        root: &str,
        world_from_root: DMat4,
        torso_tip: Option<&str>,
    ) -> Result<Vec<NamedCamera>> {
        let mut out: Vec<NamedCamera> = Vec::new();
        for (i, c) in f.cameras.iter().enumerate() {
            let field = format!("cameras[{i}]");
            if out.iter().any(|o| o.view == c.view) {
                return Err(self.err(
                    format!("{field}.view"),
                    format!("\"{}\" is used twice", c.view),
                ));
            }
            if c.width_px == 0
                || c.height_px == 0
                || !(c.horizontal_fov_deg > 1.0 && c.horizontal_fov_deg < 179.0)
            {
                return Err(self.err(
                    field,
                    "needs width_px and height_px above 0 and horizontal_fov_deg between 1 and 179",
                ));
            }
            let eye = DVec3::from_array(c.eye_m);
            let target = DVec3::from_array(c.target_m);
            let up = DVec3::from_array(c.up.unwrap_or([0.0, 0.0, 1.0]));
            if (target - eye).length() < 1e-6 || (target - eye).cross(up).length() < 1e-6 {
                return Err(self.err(
                    field,
                    "eye_m and target_m must differ, and up must not point along the line of sight",
                ));
            }
            let (mount, mount_from_link) = match &c.link {
                None => (CameraMount::World, DMat4::IDENTITY),
                Some(link) => match urdf::fixed(&self.robot, root, link) {
                    Ok(m) => (CameraMount::World, world_from_root * m),
                    Err(first) => match torso_tip.map(|t| urdf::fixed(&self.robot, t, link)) {
                        Some(Ok(m)) => (CameraMount::Torso, m),
                        _ => {
                            return Err(self.err(
                                format!("{field}.link"),
                                format!("{first}; a camera is fixed to the world (the URDF's root) or to the torso's tip link"),
                            ))
                        }
                    },
                },
            };
            // In world coordinates: the mount's own frame on a world mount;
            // on the torso, converted once the torso's ready pose is known
            // (`build`).
            let mount_from_file_frame = match c.frame.unwrap_or_default() {
                file::CameraFrame::Link => mount_from_link,
                file::CameraFrame::World => DMat4::IDENTITY,
            };
            let mut camera = PinholeCamera::looking_at(
                c.width_px,
                c.height_px,
                c.horizontal_fov_deg.to_radians(),
                eye,
                target,
                up,
            );
            camera.world_from_camera = mount_from_file_frame * camera.world_from_camera;
            out.push(NamedCamera {
                view: c.view.clone(),
                camera,
                mount,
                mount_from_file_frame,
            });
        }
        if out.is_empty() {
            return Err(self.err("cameras", "at least one [[cameras]] table is needed"));
        }
        Ok(out)
    }
}

/// Above zero and finite (NaN is not).
fn positive(v: f64) -> bool {
    v > 0.0 && v.is_finite()
}

fn placement(p: &file::Placement) -> DMat4 {
    urdf::pose(&urdf_rs::Pose {
        xyz: urdf_rs::Vec3(p.xyz_m),
        rpy: urdf_rs::Vec3(p.rpy_rad),
    })
}

/// A shipped embodiment's files: its embodiment file's text, and its
/// URDF's file name and text (for writing a copy to edit).
pub fn shipped_source(name: &str) -> Option<(&'static str, &'static str, &'static str)> {
    SHIPPED_FILES
        .iter()
        .find(|(n, ..)| *n == name)
        .map(|&(_, toml_text, urdf_name, urdf_text)| (toml_text, urdf_name, urdf_text))
}

/// The embodiment file at `path` with the `view` camera's `eye_m`,
/// `target_m` and `up` replaced, and its `horizontal_fov_deg` when given
/// (everything else, comments included, kept), for writing at `out`: URDF
/// paths are made absolute when `out` lies in another folder.
pub fn with_camera(
    path: &Path,
    view: &str,
    look: ([f64; 3], [f64; 3], [f64; 3]),
    horizontal_fov_deg: Option<f64>,
    out: &Path,
) -> Result<String> {
    let text = std::fs::read_to_string(path).map_err(|error| EmbodimentError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    text_with_camera(&text, path, view, look, horizontal_fov_deg, out)
}

/// [`with_camera`] on an embodiment file's `text`, read from `path`.
pub fn text_with_camera(
    text: &str,
    path: &Path,
    view: &str,
    (eye_m, target_m, up): ([f64; 3], [f64; 3], [f64; 3]),
    horizontal_fov_deg: Option<f64>,
    out: &Path,
) -> Result<String> {
    let parse_err = |message: String| EmbodimentError::Parse {
        file: path.to_path_buf(),
        message,
    };
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| parse_err(e.to_string()))?;
    let array = |v: [f64; 3]| {
        let mut a = toml_edit::Array::new();
        for x in v {
            a.push((x * 1e6).round() / 1e6);
        }
        toml_edit::value(a)
    };
    let cameras = doc
        .get_mut("cameras")
        .and_then(|c| c.as_array_of_tables_mut())
        .ok_or_else(|| parse_err("no [[cameras]]".into()))?;
    let camera = cameras
        .iter_mut()
        .find(|c| c.get("view").and_then(|v| v.as_str()) == Some(view))
        .ok_or_else(|| parse_err(format!("no [[cameras]] with view = \"{view}\"")))?;
    camera["eye_m"] = array(eye_m);
    camera["target_m"] = array(target_m);
    camera["up"] = array(up);
    if let Some(fov) = horizontal_fov_deg {
        camera["horizontal_fov_deg"] = toml_edit::value((fov * 1e6).round() / 1e6);
    }
    let from = path.parent().unwrap_or(Path::new("."));
    let to = out.parent().unwrap_or(Path::new("."));
    let same_folder = std::path::absolute(from).ok() == std::path::absolute(to).ok();
    if !same_folder {
        let absolute = |rel: &str| {
            std::path::absolute(from.join(rel))
                .map(|p| p.display().to_string())
                .unwrap_or_else(|_| rel.to_string())
        };
        if let Some(u) = doc.get("urdf").and_then(|u| u.as_str()).map(absolute) {
            doc["urdf"] = toml_edit::value(u);
        }
        if let Some(list) = doc
            .get_mut("urdfs")
            .and_then(|u| u.as_array_of_tables_mut())
        {
            for t in list.iter_mut() {
                if let Some(f) = t.get("file").and_then(|f| f.as_str()).map(absolute) {
                    t["file"] = toml_edit::value(f);
                }
            }
        }
    }
    Ok(doc.to_string())
}
