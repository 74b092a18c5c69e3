//! A person in the loop: before each execution the loop shows what is about
//! to happen (the imagined video, the keypoints found in it, the motion's
//! duration and speeds, the verifier's findings) and the [`Operator`]
//! decides. The paper presents the imagined videos as an inspectable layer
//! for human correction; on a real robot this is the default.

use serde::{Deserialize, Serialize};

use pa_core::{JointLimits, Trajectory};

/// What is about to be executed, for the operator to judge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PendingExecution {
    /// Attempt number, from 1.
    pub attempt: usize,
    /// The subtask.
    pub subtask: String,
    /// The prompt the video was imagined from.
    pub prompt: String,
    /// The step's folder (absolute): the imagined video, the overlay of the
    /// keypoints found in it, the trajectory and the verifier's report.
    pub folder: std::path::PathBuf,
    /// How long the motion takes, seconds.
    pub duration_s: f64,
    /// Per joint, the peak speed as a fraction of its velocity limit.
    pub peak_speed_fraction: Vec<(String, f64)>,
    /// The verifier's findings (it accepted the trajectory).
    pub findings: Vec<String>,
}

impl PendingExecution {
    /// The fastest joint and its peak speed as a fraction of its limit.
    pub fn fastest(&self) -> Option<&(String, f64)> {
        self.peak_speed_fraction
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// Per joint of `t`, the peak speed over its points as a fraction of the
/// joint's velocity limit.
pub fn peak_speed_fractions(t: &Trajectory, limits: &[JointLimits]) -> Vec<(String, f64)> {
    t.joint_names
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let peak = t
                .positions
                .windows(2)
                .zip(t.times_s.windows(2))
                .map(|(p, s)| ((p[1][j] - p[0][j]) / (s[1] - s[0])).abs())
                .fold(0.0, f64::max);
            let limit = limits.get(j).map_or(f64::INFINITY, |l| l.velocity);
            (name.clone(), peak / limit)
        })
        .collect()
}

/// What the operator decided.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "decision", content = "text")]
pub enum Decision {
    /// Run it.
    Execute,
    /// Do not run it; the reason goes to the reasoner as a verifier
    /// refusal's does, and the attempt is spent.
    Reject(String),
    /// Do not run it; the next attempt imagines the subtask from this
    /// prompt instead of the reasoner's.
    EditPrompt(String),
    /// End the run.
    Abort,
}

/// Decides, before each execution, whether it runs.
pub trait Operator: Send {
    /// The decision on `pending`; an error (the operator went away) aborts.
    fn decide(&mut self, pending: &PendingExecution) -> std::io::Result<Decision>;
}
