//! Where an adapter's keypoints come from: the simulator's markers, a
//! YOLO-Pose model in ONNX, or a keypoint network trained here. One way to
//! name them for every command that reads videos.

use std::path::PathBuf;

use pa_core::Embodiment;

use crate::{AdapterError, KeypointDetector};

/// Where an episode's keypoints come from.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum KeypointSource {
    /// The simulator's markers, found by colour (frames drawn with markers).
    #[default]
    Markers,
    /// A YOLO-Pose model in ONNX (feature `onnx`).
    PoseModel(PathBuf),
    /// A keypoint network trained here, its folder (feature `keypoint-net`).
    KeypointNet(PathBuf),
}

impl KeypointSource {
    /// Whether the simulator draws the keypoint markers for it: only the
    /// marker detector needs them; learned detectors see the robot bare.
    pub fn markers_drawn(&self) -> bool {
        matches!(self, KeypointSource::Markers)
    }

    /// The detector, loaded and checked against `e` (a network trained for
    /// another robot is refused here, not after an adapter was trained).
    pub fn detector(&self, e: &Embodiment) -> Result<Box<dyn KeypointDetector>, AdapterError> {
        match self {
            KeypointSource::Markers => Ok(Box::new(crate::marker_detector(e))),
            KeypointSource::KeypointNet(dir) => keypoint_net(e, dir),
            KeypointSource::PoseModel(path) => pose_model(e, path),
        }
    }
}

#[cfg(feature = "keypoint-net")]
fn keypoint_net(
    e: &Embodiment,
    dir: &std::path::Path,
) -> Result<Box<dyn KeypointDetector>, AdapterError> {
    use crate::keypoint_net::{description_path, KeypointNetDetector};
    let net = KeypointNetDetector::load(dir)?;
    let d = net.description();
    let names = e.keypoints.iter().map(|k| &k.name);
    if d.embodiment != e.name || d.keypoints.iter().ne(names) {
        return Err(AdapterError::Config(format!(
            "{} finds the keypoints of {}, not of {}",
            description_path(dir).display(),
            d.embodiment,
            e.name
        )));
    }
    Ok(Box::new(net))
}

#[cfg(not(feature = "keypoint-net"))]
fn keypoint_net(
    _: &Embodiment,
    _: &std::path::Path,
) -> Result<Box<dyn KeypointDetector>, AdapterError> {
    Err(AdapterError::Config(NEEDS_KEYPOINT_NET.into()))
}

/// Why a learned keypoint network cannot be used in this build.
pub const NEEDS_KEYPOINT_NET: &str = "a learned keypoint detector needs a build with it: cargo run --release --features learned-detector -- ...";

/// Why an ONNX pose model cannot be used in this build.
pub const NEEDS_ONNX: &str =
    "a pose model (--keypoints FILE.onnx) needs a build with ONNX: cargo run --release --features onnx -- ...";

#[cfg(feature = "onnx")]
fn pose_model(
    e: &Embodiment,
    path: &std::path::Path,
) -> Result<Box<dyn KeypointDetector>, AdapterError> {
    Ok(Box::new(crate::pose::OnnxPoseDetector::load(
        path,
        e.keypoints.len(),
        crate::pose::PoseSettings::default(),
    )?))
}

#[cfg(not(feature = "onnx"))]
fn pose_model(
    _: &Embodiment,
    _: &std::path::Path,
) -> Result<Box<dyn KeypointDetector>, AdapterError> {
    Err(AdapterError::Config(NEEDS_ONNX.into()))
}
