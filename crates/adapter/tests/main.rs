//! The crate's integration tests, one binary: each file beside this
//! one is a module (one link on CI instead of one per file).

mod adapter;
mod cache;
mod export;
mod keypoint_net;
mod onnx_pose;
mod opencv_resize;
mod refine;
#[cfg(feature = "onnx")]
mod support;
mod ultralytics_pose;
