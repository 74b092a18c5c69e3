//! The agent: the Perceive -> Plan -> Reason -> Act loop ([`run_loop`]),
//! trajectory conditioning ([`conditioning`]), the limits [`verifier`], and
//! the run record ([`record`]).

pub mod ahead;
pub mod conditioning;
pub mod latency;
pub mod operator;
pub mod record;
pub mod run_loop;
pub mod verifier;

pub use conditioning::{ConditioningSettings, JointModel};
pub use latency::{RealTime, ReasonerWithLatency, WithLatency};
pub use operator::{Decision, Operator, PendingExecution};
pub use record::RunRecord;
pub use run_loop::{run_task, Ending, LoopSettings, RunContext, RunSummary, Stages, StepRecord};
pub use verifier::{LimitsVerifier, SafetyVerifier, VideoRules, Workspace};
