//! Pages a person reads to see what the agent did: `report.html` in every
//! run folder (instruction, plan, per step the prompt, the imagined video
//! and the keypoints read from it, regressed against executed joints, the
//! verifier's findings, before and after, the verdict; a timeline), and an
//! index page for an evaluation. Both open from disk with no server and no
//! network: videos and images are embedded.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod eval_page;
pub mod html;
pub mod run_page;
pub mod svg;

pub use eval_page::{write_eval_report, RunPages};
pub use run_page::{run_page, write_run_report};

use std::path::{Path, PathBuf};

/// Why a page could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The folder is not a run folder.
    #[error("{0} is not a run folder (no config.json or summary.json)")]
    NotARun(PathBuf),
    /// The folder is not an evaluation folder.
    #[error("{0} is not an evaluation folder (no results.json)")]
    NotAnEvaluation(PathBuf),
    /// File access.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What happened.
        source: std::io::Error,
    },
    /// A run folder's file that could not be read.
    #[error(transparent)]
    Record(#[from] pa_record::RecordError),
    /// A file that does not hold what its name says.
    #[error("{path}: {message}")]
    Broken {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A video could not be read or written.
    #[error("overlay video: {0}")]
    Media(String),
}

impl ReportError {
    fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
