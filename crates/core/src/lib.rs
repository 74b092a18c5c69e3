//! The vocabulary every stage of PhysicalAgent speaks.
//!
//! Plain data types (images, videos, joint states, trajectories, plans, verdicts,
//! embodiments) and the five stage traits: [`Reasoner`], [`WorldModel`],
//! [`Adapter`], [`Verifier`] and [`Robot`]. Units: metres, radians, seconds,
//! pixels. No I/O lives here.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod camera;
pub mod cancel;
pub mod embodiment;
pub mod error;
pub mod execution;
pub mod ik;
pub mod image;
pub mod kinematics;
pub mod plan;
pub mod stages;
pub mod trajectory;
pub mod workspace;

pub use camera::PinholeCamera;
pub use cancel::Cancel;
pub use embodiment::{ArmDescription, Embodiment, Keypoint, SkeletonEdge};
pub use error::{Error, Result, RobotFailure};
pub use execution::{
    ExecutionFault, ExecutionMonitor, FaultKind, JointTolerance, MonitoredJoint, Tolerances,
};
pub use image::{Image, Video};
pub use kinematics::{ChainJoint, DhChain, DhLink, JointChain};
pub use plan::{Plan, Subtask, Verdict, VerdictKind};
pub use stages::{
    in_parallel, Adapter, AdapterOutput, CameraFrame, CandidateJudge, CandidateScore,
    CandidateView, Evidence, ExecutionReport, JudgeContext, ModelCall, Observation, Reasoner,
    Robot, VerificationReport, Verifier, VideoJob, VideoRequest, WorldModel,
};
pub use trajectory::{JointLimits, JointState, Trajectory};
pub use workspace::Workspace;
