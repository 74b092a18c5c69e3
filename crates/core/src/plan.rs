//! Plans, subtasks and the monitor's verdicts.

use serde::{Deserialize, Serialize};

/// One atomic step of a task, as the reasoner names and describes it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Subtask {
    /// Short name, e.g. "grasp the cube".
    pub name: String,
    /// What the step must achieve, in words.
    pub description: String,
}

/// The ordered subtasks the reasoner made of an instruction.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Plan {
    /// The instruction the plan was made for.
    pub instruction: String,
    /// Subtasks in execution order.
    pub subtasks: Vec<Subtask>,
}

/// What the monitor recommends after an execution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VerdictKind {
    /// The subtask is done: go on with the next one (or finish).
    Continue,
    /// The subtask failed but can be tried again as it is.
    Retry,
    /// The plan no longer fits the scene: plan again from the current image.
    Replan,
    /// An irrecoverable failure: stop the task.
    Abort,
}

impl VerdictKind {
    /// The lowercase word used in prompts and records.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Continue => "continue",
            Self::Retry => "retry",
            Self::Replan => "replan",
            Self::Abort => "abort",
        }
    }
}

/// The monitor's recommendation and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Verdict {
    /// The recommendation.
    pub kind: VerdictKind,
    /// The reason, in words, kept in the run record.
    pub reason: String,
}

impl Verdict {
    /// A verdict of `kind` with `reason`.
    pub fn new(kind: VerdictKind, reason: impl Into<String>) -> Self {
        Self {
            kind,
            reason: reason.into(),
        }
    }
}
