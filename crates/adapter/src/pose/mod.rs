//! Learned pose models, for frames without markers (a real robot): a
//! YOLO-Pose model exported to ONNX by Ultralytics, trained on the data
//! `adapter export` writes. [`yolo`] is the model's pre- and post-processing;
//! [`onnx`] runs it with tract (feature `onnx`).

#[cfg(feature = "onnx")]
pub mod onnx;
pub mod resize;
pub mod yolo;

#[cfg(feature = "onnx")]
pub use onnx::OnnxPoseDetector;
pub use yolo::{
    ExportFacts, OpenSideFrom, OutputLayout, PoseHead, PoseSettings, DEFAULT_OPEN_INPUT_PX,
};
