//! The error type shared by the stage traits.

/// What can go wrong in a stage. Each variant names the stage so a run record
/// says where the loop broke.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The reasoner (a VLM or its stand-in) failed or answered something unusable.
    #[error("reasoner: {0}")]
    Reasoner(String),
    /// The world model could not produce a video.
    #[error("world model: {0}")]
    WorldModel(String),
    /// The adapter could not turn the video into a trajectory.
    #[error("adapter: {0}")]
    Adapter(String),
    /// The robot refused or failed to execute.
    #[error("robot: {0}")]
    Robot(String),
    /// The robot did not follow what it was sent, or was stopped while
    /// moving: the fault, and the part of the motion executed before it.
    #[error("execution: {}", .0.fault.as_ref().map_or_else(|| "failed".to_string(), |f| f.to_string()))]
    Execution(Box<crate::ExecutionReport>),
    /// Input that does not fit the expected shape (sizes, names, ranges).
    #[error("invalid input: {0}")]
    Invalid(String),
    /// File or stream I/O.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

/// Result with the shared [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
