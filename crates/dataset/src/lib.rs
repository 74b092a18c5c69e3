//! Runs as datasets. Every run that executed is a demonstration of its
//! task: the camera's frames while the robot moved, the measured joints and
//! the commanded ones. [`lerobot::export`] writes run and experiment
//! folders as a LeRobotDataset (its v3.0 layout), which ACT, Diffusion
//! Policy, pi0 or SmolVLA train from. The data come from what was executed
//! (`executed.json`, `trajectory.json`, `executed.mp4`), never from the
//! imagined videos.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod lerobot;
pub mod parquet_table;

use std::path::{Path, PathBuf};

/// Why a dataset could not be written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// Which.
        path: PathBuf,
        /// What happened.
        source: std::io::Error,
    },
    /// A run folder that cannot be read.
    #[error(transparent)]
    Record(#[from] pa_record::RecordError),
    /// A Parquet file could not be written.
    #[error("{}: {message}", path.display())]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The writer's message.
        message: String,
    },
    /// A video could not be read or written.
    #[error("{}: {message}", path.display())]
    Video {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Nothing to export, or runs that cannot share one dataset.
    #[error("{0}")]
    Refused(String),
    /// A bug: the writer's own bookkeeping disagrees.
    #[error("internal: {0}")]
    Internal(String),
}

impl DatasetError {
    fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
