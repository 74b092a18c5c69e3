//! Generating ahead: while the robot executes a step and the reasoner judges
//! it, the candidates of the plan's next subtask are generated from a
//! predicted start (the chosen video's last frame, and the trajectory that
//! leads there). They are used only if the step is judged done and the
//! robot stands where the prediction said; otherwise they are dropped.

use pa_core::{Result, Subtask, Video, VideoRequest};

use crate::conditioning::JointModel;

/// Largest difference between a predicted and a measured arm joint for
/// videos generated ahead to be used, radians.
pub const START_TOLERANCE_RAD: f64 = 0.05;

/// Candidates generated ahead for a step that has not started yet.
pub struct Ahead {
    /// The subtask they show.
    pub subtask: Subtask,
    /// The prompt they were generated from (written from the predicted frame).
    pub prompt: String,
    /// The requests, in candidate order.
    pub requests: Vec<VideoRequest>,
    /// The videos, one per request.
    pub videos: Vec<Result<Video>>,
    /// The joints the robot was predicted to have when the step starts.
    pub predicted_joints: Vec<f64>,
    /// Seconds the loop waited for them after the previous step was judged.
    pub waited_s: f64,
}

impl Ahead {
    /// Why these videos cannot start `subtask` from `measured_joints`, if
    /// they cannot: another subtask, or the arms elsewhere than predicted.
    /// Gripper openings are not compared: a closed gripper's opening is the
    /// width of what it holds, which no prediction knows exactly.
    pub fn mismatch(
        &self,
        subtask: &Subtask,
        measured_joints: &[f64],
        model: &JointModel,
    ) -> Option<String> {
        if self.subtask.name != subtask.name {
            return Some(format!(
                "they show \"{}\", the step is \"{}\"",
                self.subtask.name, subtask.name
            ));
        }
        if measured_joints.len() != self.predicted_joints.len() {
            return Some("the joint vector changed length".into());
        }
        let (joint, error) = measured_joints
            .iter()
            .zip(&self.predicted_joints)
            .enumerate()
            .filter(|(j, _)| !model.is_gripper(*j))
            .map(|(j, (m, p))| (j, (m - p).abs()))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        (error > START_TOLERANCE_RAD).then(|| {
            format!(
                "joint {joint} is {error:.3} rad from where it was predicted (tolerance {START_TOLERANCE_RAD} rad)"
            )
        })
    }
}
