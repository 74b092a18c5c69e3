//! A YOLO-Pose model in ONNX as a [`KeypointDetector`], run by tract (pure
//! Rust, CPU): each frame letterboxed into the model's input, the output
//! decoded, suppressed and mapped back to the frame.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use pa_core::Image;
/// The runtime, for callers that build or inspect models (tests).
pub use tract_onnx;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use super::yolo::{decode, nms, robot_keypoints, Letterbox, PoseSettings};
use crate::detector::{KeypointDetector, Keypoints};
use crate::AdapterError;

/// The input size used when the model leaves it open (Ultralytics' default).
pub const DEFAULT_INPUT_PX: usize = 640;

/// A loaded pose model.
pub struct OnnxPoseDetector {
    model: Arc<TypedRunnableModel>,
    input: (u32, u32),
    keypoints: usize,
    settings: PoseSettings,
    path: PathBuf,
}

impl OnnxPoseDetector {
    /// Loads the model at `path`, which must find `keypoints` keypoints
    /// (the embodiment's count); its input is `[1, 3, H, W]`, 640 x 640 when
    /// the file leaves it open.
    pub fn load(
        path: &Path,
        keypoints: usize,
        settings: PoseSettings,
    ) -> Result<Self, AdapterError> {
        let bad = |e: TractError| AdapterError::Data(format!("{}: {e}", path.display()));
        let mut model = tract_onnx::onnx().model_for_path(path).map_err(bad)?;
        let fact = model.input_fact(0).map_err(bad)?.clone();
        let dims: Option<Vec<usize>> = fact
            .shape
            .dims()
            .map(|d| {
                d.concretize()
                    .and_then(|d| d.as_i64())
                    .and_then(|d| usize::try_from(d).ok())
            })
            .collect();
        let shape = match dims {
            Some(d) if d.len() == 4 && d[0] == 1 && d[1] == 3 => d,
            _ => vec![1, 3, DEFAULT_INPUT_PX, DEFAULT_INPUT_PX],
        };
        model = model
            .with_input_fact(0, f32::fact(&shape).into())
            .map_err(bad)?;
        let model = model
            .into_optimized()
            .map_err(bad)?
            .into_runnable()
            .map_err(bad)?;
        let detector = Self {
            model,
            input: (shape[3] as u32, shape[2] as u32),
            keypoints,
            settings,
            path: path.to_path_buf(),
        };
        // One run on a blank frame: an output that cannot hold the
        // keypoints is found now, not in the middle of a run.
        let blank = Image {
            width: detector.input.0,
            height: detector.input.1,
            rgb: vec![0; (detector.input.0 * detector.input.1 * 3) as usize],
        };
        detector
            .raw(&blank)
            .map_err(|e| AdapterError::Data(format!("{}: {e}", path.display())))?;
        Ok(detector)
    }

    /// The model's input size (width, height), pixels.
    pub fn input_size(&self) -> (u32, u32) {
        self.input
    }

    /// The decoded keypoints of `frame`.
    fn raw(&self, frame: &Image) -> Result<Keypoints, String> {
        let lb = Letterbox::fit((frame.width, frame.height), self.input);
        let data = lb.tensor(frame);
        let (w, h) = (self.input.0 as usize, self.input.1 as usize);
        let input: Tensor = tract_ndarray::Array4::from_shape_vec((1, 3, h, w), data)
            .map_err(|e| e.to_string())?
            .into();
        let out = self
            .model
            .run(tvec!(input.into()))
            .map_err(|e| e.to_string())?;
        let view = out[0]
            .to_plain_array_view::<f32>()
            .map_err(|e| e.to_string())?;
        let shape = view.shape().to_vec();
        let values: Vec<f32> = view.iter().copied().collect();
        let found = decode(&values, &shape, self.keypoints, &self.settings)?;
        let kept = nms(found, self.settings.iou_threshold);
        Ok(robot_keypoints(
            &kept,
            &lb,
            (frame.width, frame.height),
            self.keypoints,
            &self.settings,
        ))
    }
}

impl KeypointDetector for OnnxPoseDetector {
    fn detect(&self, image: &Image) -> pa_core::Result<Keypoints> {
        self.raw(image).map_err(|e| {
            pa_core::Error::Adapter(format!("pose model {}: {e}", self.path.display()))
        })
    }

    fn describe(&self) -> String {
        format!(
            "ONNX pose model {} ({} x {} input, {} keypoints)",
            self.path.display(),
            self.input.0,
            self.input.1,
            self.keypoints
        )
    }
}
