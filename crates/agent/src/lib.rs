//! The agent: the Perceive -> Plan -> Reason -> Act loop ([`run_loop`]),
//! trajectory conditioning ([`conditioning`]), the limits [`verifier`], and
//! the record it writes through [`pa_record`].
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod ahead;
pub mod conditioning;
pub mod latency;
pub mod operator;
pub mod run_loop;
pub mod twin;
pub mod verifier;

pub use conditioning::{ConditioningSettings, JointModel};
pub use latency::{RealTime, ReasonerWithLatency, WithLatency};
pub use operator::{Decision, Operator, PendingExecution};
pub use pa_record::{Ending, RecordError, RunRecord, RunSummary, StepRecord};
pub use run_loop::{run_task, LoopSettings, RunContext, Stages};
pub use twin::{TwinRobot, TWIN_TOLERANCE_RAD};
pub use verifier::{LimitsVerifier, SafetyVerifier, VideoRules, Workspace};
