//! The run folder. One module owns every file a run writes: [`files`] says
//! what each holds, as types; [`RunRecord`] writes them as the run goes (a
//! crash loses nothing already done); [`RunFolder`] reads them back, for
//! the report page and `report DIR`. Folders carry a format version: older
//! ones still load (fields added since have defaults), a newer or broken
//! one is a clear error naming the file.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod files;
pub mod folder;
pub mod writer;

pub use files::{
    CameraShot, Ending, ErrorStage, Keypoints, Latency, ModelCallLine, RecordDetail, RunConfig,
    RunSummary, StepRecord, StepTrajectory,
};
pub use folder::{RunFolder, StepFolder};
pub use writer::{slug, RunRecord};

/// The layout version this build writes and the newest it reads.
pub const FORMAT_VERSION: u32 = 2;

/// Why a run folder could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// File system.
    #[error("run record: {0}")]
    Io(#[from] std::io::Error),
    /// JSON encoding.
    #[error("run record: {0}")]
    Json(#[from] serde_json::Error),
    /// PNG or MP4 encoding.
    #[error("run record: {0}")]
    Media(String),
    /// A folder that is not a run folder.
    #[error("{0} is not a run folder (no config.json or summary.json)")]
    NotARun(std::path::PathBuf),
    /// A file that does not hold what its name says.
    #[error("{path}: {message}")]
    Broken {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A folder written by a newer PhysicalAgent.
    #[error("{path} has format version {found}; this build reads up to {FORMAT_VERSION}: update physical-agent")]
    TooNew {
        /// The file carrying the version.
        path: std::path::PathBuf,
        /// Its version.
        found: u32,
    },
}
