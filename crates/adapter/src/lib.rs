//! The adapter: from a video of the robot to joint commands, as in the paper.
//!
//! Keypoints per frame ([`detector`]) -> 40 features ([`features`]) -> mean
//! imputation ([`imputer`]) -> multi-output gradient boosting ([`regressor`]).
//! [`collect`] is the training set's format (the simulator's sampler,
//! `pa_sim::collection`, and [`record`] on a real robot write it); [`train`] fits
//! and evaluates the model; [`model`] is the saved file; [`video`] applies it
//! to a whole video as a [`pa_core::Adapter`]; [`pose`] runs a learned pose
//! model in place of the markers (feature `onnx`); `keypoint_net` learns
//! a keypoint network here, for frames without markers (feature
//! `keypoint-net`); [`source`] picks one of them by name and [`cache`]
//! keeps a trained adapter per embodiment and view.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod cache;
pub mod calibrate;
pub mod collect;
pub mod detector;
pub mod evaluate;
pub mod export;
pub mod features;
pub mod imputer;
#[cfg(feature = "keypoint-net")]
pub mod keypoint_net;
pub mod least_squares;
pub mod model;
pub mod pose;
pub mod record;
pub mod refine;
pub mod regressor;
pub mod source;
pub mod train;
pub mod video;

pub use collect::{marker_detector, CollectOptions};
pub use detector::KeypointDetector;
pub use model::AdapterModel;
pub use train::{train, TrainMetrics};
pub use video::KeypointAdapter;

/// Why an adapter operation failed.
#[derive(Debug, thiserror::Error)]
pub enum AdapterError {
    /// Reading or writing files.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
    /// A file whose content is not what it should be.
    #[error("{0}")]
    Data(String),
    /// Settings that cannot work.
    #[error("{0}")]
    Config(String),
    /// JSON encoding.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}
