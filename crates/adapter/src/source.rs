//! Where an adapter's keypoints come from: the simulator's markers, a
//! YOLO-Pose model in ONNX, or a keypoint network trained here. One way to
//! name them for every command that reads videos.

use std::path::{Path, PathBuf};

use pa_core::Embodiment;

use crate::{AdapterError, KeypointDetector};

/// Where an episode's keypoints come from.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum KeypointSource {
    /// The simulator's markers, found by colour (frames drawn with markers).
    #[default]
    Markers,
    /// A YOLO-Pose model in ONNX (feature `onnx`).
    PoseModel {
        /// The model's file.
        path: PathBuf,
        /// The longer side an export with an open input is run at, pixels
        /// ([`crate::pose::PoseSettings::open_input_px`]); `None`: its
        /// metadata's `imgsz`. Refused for an export with a fixed input.
        open_input_px: Option<u32>,
    },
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
            KeypointSource::PoseModel {
                path,
                open_input_px,
            } => pose_model(e, path, *open_input_px),
        }
    }

    /// A pose model at `path` run as its export says (an open input at its
    /// metadata's `imgsz`).
    pub fn pose_model(path: impl Into<PathBuf>) -> Self {
        KeypointSource::PoseModel {
            path: path.into(),
            open_input_px: None,
        }
    }

    /// The source as an adapter's `made_from.json` records it, compared
    /// as text when the cache decides whether an adapter is still the
    /// one asked for: `Markers`, `PoseModel("FILE")`, `KeypointNet("DIR")`
    /// as before sizes were given (so adapters made then are used still),
    /// `PoseModel("FILE", open input at N px)` with a size.
    pub fn recorded(&self) -> String {
        match self {
            KeypointSource::Markers => "Markers".into(),
            KeypointSource::PoseModel {
                path,
                open_input_px: None,
            } => format!("PoseModel({path:?})"),
            KeypointSource::PoseModel {
                path,
                open_input_px: Some(px),
            } => format!("PoseModel({path:?}, open input at {px} px)"),
            KeypointSource::KeypointNet(dir) => format!("KeypointNet({dir:?})"),
        }
    }
}

#[cfg(feature = "keypoint-net")]
fn keypoint_net(e: &Embodiment, dir: &Path) -> Result<Box<dyn KeypointDetector>, AdapterError> {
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
fn keypoint_net(_: &Embodiment, _: &Path) -> Result<Box<dyn KeypointDetector>, AdapterError> {
    Err(AdapterError::Config(NEEDS_KEYPOINT_NET.into()))
}

/// Why a learned keypoint network cannot be used in this build.
pub const NEEDS_KEYPOINT_NET: &str = "a learned keypoint detector needs a build with it: cargo run --release --features learned-detector -- ...";

/// Why an ONNX pose model cannot be used in this build.
pub const NEEDS_ONNX: &str =
    "a pose model (--keypoints FILE.onnx) needs a build with ONNX: cargo run --release --features onnx -- ...";

/// The pose model at `path`, an open input run with its longer side at
/// `open_input_px` when given; a size given for an export whose input is
/// fixed is refused, naming the size it has.
#[cfg(feature = "onnx")]
fn pose_model(
    e: &Embodiment,
    path: &Path,
    open_input_px: Option<u32>,
) -> Result<Box<dyn KeypointDetector>, AdapterError> {
    if open_input_px == Some(0) {
        return Err(AdapterError::Config(format!(
            "{}: a pose model cannot run at 0 px; give the longer side of its input, e.g. 640",
            path.display()
        )));
    }
    let model = crate::pose::OnnxPoseDetector::load(
        path,
        e.keypoints.len(),
        crate::pose::PoseSettings {
            open_input_px,
            ..crate::pose::PoseSettings::default()
        },
    )?;
    if let (Some(px), Some((w, h))) = (open_input_px, model.fixed_input_size()) {
        return Err(AdapterError::Config(format!(
            "{}: its input is fixed at {w} x {h} px by its export, so it cannot run at {px} px; \
             a size is for an export with an open input (yolo export ... dynamic=True), or \
             export it again at imgsz={px}",
            path.display()
        )));
    }
    Ok(Box::new(model))
}

#[cfg(not(feature = "onnx"))]
fn pose_model(
    _: &Embodiment,
    _: &Path,
    _: Option<u32>,
) -> Result<Box<dyn KeypointDetector>, AdapterError> {
    Err(AdapterError::Config(NEEDS_ONNX.into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cache::MadeFrom;

    #[test]
    fn a_source_is_recorded_as_before_sizes_were_given_and_a_size_is_part_of_it() {
        // What `format!("{source:?}")` wrote into made_from.json before.
        assert_eq!(KeypointSource::Markers.recorded(), "Markers");
        assert_eq!(
            KeypointSource::pose_model("models/best.onnx").recorded(),
            r#"PoseModel("models/best.onnx")"#
        );
        assert_eq!(
            KeypointSource::KeypointNet("data/net".into()).recorded(),
            r#"KeypointNet("data/net")"#
        );
        // An adapter made from a pose model before: its made_from.json
        // reads the same as the model given without a size now.
        let was: MadeFrom = serde_json::from_value(serde_json::json!({
            "embodiment": null,
            "collection": crate::CollectOptions::default(),
            "keypoints": "PoseModel(\"models/best.onnx\")",
            "by_hand": true,
        }))
        .unwrap();
        let now = |open_input_px| MadeFrom {
            keypoints: KeypointSource::PoseModel {
                path: "models/best.onnx".into(),
                open_input_px,
            }
            .recorded(),
            ..was.clone()
        };
        assert!(was.changes(&now(None)).is_empty());
        let changes = was.changes(&now(Some(640)));
        assert_eq!(
            changes,
            [
                r#"keypoints from PoseModel("models/best.onnx", open input at 640 px) instead of PoseModel("models/best.onnx")"#
            ]
        );
        assert_ne!(now(Some(640)), now(Some(320)));
    }
}
