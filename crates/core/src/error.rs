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
    /// The robot refused or failed to execute; `kind` says which way, so
    /// the loop can tell a refusal (nothing sent) from a stall.
    #[error("robot: {message}")]
    Robot {
        /// Which way it failed.
        kind: RobotFailure,
        /// What the driver said, naming the arm or host where it can.
        message: String,
    },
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

impl Error {
    /// A robot failure of `kind`.
    pub fn robot(kind: RobotFailure, message: impl Into<String>) -> Self {
        Self::Robot {
            kind,
            message: message.into(),
        }
    }
}

/// Which way a robot failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotFailure {
    /// It could not be reached, or the connection dropped.
    Connection,
    /// It stopped answering within the timeout.
    Stalled,
    /// It sent something the driver does not understand.
    Protocol,
    /// The driver refused the command before sending anything (limits,
    /// a start away from the measured joints): the robot did not move.
    Refused,
    /// Motion was stopped (a safety stop, Ctrl-C).
    Stopped,
    /// The robot is not where a run can start (away from the ready pose
    /// its twin starts from): nothing moved, and trying again will not help.
    NotReady,
    /// The driver's settings do not fit the robot.
    Config,
    /// The camera failed.
    Camera,
    /// Socket or file I/O failed.
    Io,
    /// The driver itself failed (a simulator that panicked earlier).
    Internal,
}

/// Result with the shared [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
