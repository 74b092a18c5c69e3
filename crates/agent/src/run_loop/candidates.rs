//! Candidate videos of one step: their requests (the same seeds whether
//! generated now or ahead), each read by the adapter, conditioned and
//! checked, and the best accepted one chosen.

use pa_core::{
    Adapter, CandidateJudge, CandidateView, Evidence, JudgeContext, Subtask, Trajectory, Verifier,
    VideoRequest,
};

use super::LoopSettings;
use crate::conditioning::{condition, JointModel};

/// The video requests of `subtask`'s candidates in `attempt` (and its
/// `round` of regeneration, from 0): the same seeds whether they are
/// generated now or ahead.
pub(super) fn candidate_requests(
    settings: &LoopSettings,
    attempt: usize,
    round: usize,
    subtask: &Subtask,
    prompt: &str,
    first_frame: &pa_core::Image,
    after: Option<&Trajectory>,
) -> Vec<VideoRequest> {
    let base_seed = settings
        .seed
        .wrapping_mul(1_000_003)
        .wrapping_add(record_seed(attempt, subtask))
        .wrapping_add((round as u64).wrapping_mul(0xd1b5_4a32_d192_ed03));
    (0..settings.candidates.max(1))
        .map(|c| VideoRequest {
            prompt: prompt.to_string(),
            subtask: subtask.clone(),
            first_frame: first_frame.clone(),
            seed: base_seed.wrapping_add((c as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)),
            after: after.cloned(),
        })
        .collect()
}

/// One candidate video and what became of it.
pub(super) struct Candidate {
    pub(super) seed: u64,
    pub(super) outcome: CandidateOutcome,
    /// The candidate judge's score, when there is a judge.
    pub(super) score: Option<f64>,
    /// Why the judge scored it so.
    pub(super) reason: Option<String>,
    /// Whether the judge refused it (its score under the judge's threshold).
    pub(super) refused_by_judge: bool,
}

pub(super) enum CandidateOutcome {
    /// The world model or the adapter failed on it.
    Failed(String),
    /// Read into a trajectory and checked.
    Read(Box<ReadCandidate>),
}

/// A candidate the adapter read.
pub(super) struct ReadCandidate {
    pub(super) video: pa_core::Video,
    pub(super) read: pa_core::AdapterOutput,
    pub(super) trajectory: pa_core::Trajectory,
    pub(super) notes: Vec<String>,
    pub(super) report: pa_core::VerificationReport,
}

impl Candidate {
    pub(super) fn summary(&self) -> serde_json::Value {
        match &self.outcome {
            CandidateOutcome::Failed(e) => {
                serde_json::json!({"seed": self.seed, "accepted": false, "error": e})
            }
            CandidateOutcome::Read(c) => serde_json::json!({
                "seed": self.seed,
                "accepted": c.report.accepted,
                "findings": c.report.findings,
                "missing_keypoints": missing_fraction(&c.read),
                "score": self.score,
                "reason": self.reason,
                "refused_by_judge": self.refused_by_judge,
            }),
        }
    }
}

/// Reads `video` into a trajectory from `start`, conditions and checks it.
pub(super) fn evaluate_candidate(
    video: pa_core::Result<pa_core::Video>,
    seed: u64,
    adapter: &dyn Adapter,
    verifier: &dyn Verifier,
    start: &[f64],
    model: &JointModel,
    settings: &LoopSettings,
) -> Candidate {
    let outcome = match video {
        Err(e) => CandidateOutcome::Failed(format!("the world model failed: {e}")),
        Ok(video) => match adapter.video_to_trajectory(&video) {
            Err(e) => CandidateOutcome::Failed(format!("the adapter failed: {e}")),
            Ok(read) => {
                let (trajectory, notes) =
                    condition(&read.trajectory, start, model, &settings.conditioning);
                let frame_size_px = video
                    .frames
                    .first()
                    .map(|f| [f.width, f.height])
                    .unwrap_or([0, 0]);
                let mut report = verifier.check(
                    &trajectory,
                    &Evidence {
                        keypoints_px: &read.keypoints_px,
                        frame_size_px,
                        fps: video.fps,
                    },
                );
                report
                    .findings
                    .extend(found_nowhere(&read.keypoints_px, adapter, frame_size_px));
                CandidateOutcome::Read(Box::new(ReadCandidate {
                    video,
                    read,
                    trajectory,
                    notes,
                    report,
                }))
            }
        },
    };
    Candidate {
        seed,
        outcome,
        score: None,
        reason: None,
        refused_by_judge: false,
    }
}

/// When not one keypoint was found in any frame: what looked for them (a
/// pose model's file and the input size it ran the frames at, as the
/// adapter says) found the robot in no frame. A model run at another size
/// than it was trained at, or made for another robot, finds nothing, and
/// the percentage of keypoints missing alone does not say which model.
fn found_nowhere(
    keypoints_px: &[Vec<Option<[f64; 2]>>],
    adapter: &dyn Adapter,
    frame_px: [u32; 2],
) -> Option<String> {
    let mut all = keypoints_px.iter().flatten().peekable();
    if all.peek().is_none() || !all.all(Option::is_none) {
        return None;
    }
    let source = adapter.keypoint_source(frame_px)?;
    Some(format!(
        "{source} found the robot in no frame of the video ({} frames of {}x{} px)",
        keypoints_px.len(),
        frame_px[0],
        frame_px[1]
    ))
}

/// Has `judge` score the candidates the verifier accepted (in one call),
/// and marks those under its threshold as refused.
pub(super) fn judge_candidates(
    judge: &mut dyn CandidateJudge,
    at: &JudgeContext<'_>,
    candidates: &mut [Candidate],
) -> Result<(), String> {
    let accepted: Vec<usize> = (0..candidates.len())
        .filter(
            |i| matches!(&candidates[*i].outcome, CandidateOutcome::Read(r) if r.report.accepted),
        )
        .collect();
    if accepted.is_empty() {
        return Ok(());
    }
    let scores = {
        let views: Vec<CandidateView> = accepted
            .iter()
            .filter_map(|i| match &candidates[*i].outcome {
                CandidateOutcome::Read(r) => Some(CandidateView {
                    video: &r.video,
                    trajectory: &r.trajectory,
                }),
                CandidateOutcome::Failed(_) => None,
            })
            .collect();
        judge.judge(at, &views).map_err(|e| e.to_string())?
    };
    if scores.len() != accepted.len() {
        return Err(format!(
            "{} answered for {} of {} candidates",
            judge.name(),
            scores.len(),
            accepted.len()
        ));
    }
    let threshold = judge.threshold();
    for (i, s) in accepted.into_iter().zip(scores) {
        let c = &mut candidates[i];
        c.refused_by_judge = threshold.is_some_and(|t| s.score < t);
        c.score = Some(s.score);
        c.reason = Some(s.reason);
    }
    Ok(())
}

/// The judge's reasons for the candidates it refused, for a new prompt.
pub(super) fn judge_reasons(candidates: &[Candidate]) -> String {
    candidates
        .iter()
        .enumerate()
        .filter(|(_, c)| c.refused_by_judge)
        .map(|(i, c)| {
            format!(
                "video {}: {}",
                i + 1,
                c.reason.as_deref().unwrap_or("no reason")
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Why each candidate could not be executed, for the reasoner.
pub(super) fn unusable_reasons(candidates: &[Candidate]) -> String {
    candidates
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let why = match &c.outcome {
                CandidateOutcome::Failed(e) => e.clone(),
                CandidateOutcome::Read(r) if !r.report.accepted => {
                    format!("the verifier refused it: {}", r.report.findings.join("; "))
                }
                CandidateOutcome::Read(_) => format!(
                    "the critic refused it: {}",
                    c.reason.as_deref().unwrap_or("no reason")
                ),
            };
            format!("video {}: {why}", i + 1)
        })
        .collect::<Vec<_>>()
        .join("; ")
}

fn missing_fraction(read: &pa_core::AdapterOutput) -> f64 {
    crate::verifier::video::missing_fraction(&read.keypoints_px)
}

/// The accepted candidate (by the verifier, and by the judge where it has a
/// threshold) the judge scored highest, then the one the adapter read most
/// completely (the first on a tie), or none.
pub(super) fn best_candidate(candidates: &[Candidate]) -> Option<usize> {
    candidates
        .iter()
        .enumerate()
        .filter_map(|(i, c)| match &c.outcome {
            CandidateOutcome::Read(r) if r.report.accepted && !c.refused_by_judge => {
                Some((i, c.score.unwrap_or(0.0), missing_fraction(&r.read)))
            }
            _ => None,
        })
        .min_by(|a, b| {
            b.1.total_cmp(&a.1)
                .then(a.2.total_cmp(&b.2))
                .then(a.0.cmp(&b.0))
        })
        .map(|(i, _, _)| i)
}

/// A seed component that differs per attempt and subtask.
fn record_seed(attempt: usize, subtask: &Subtask) -> u64 {
    let h = subtask.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x1000_0000_01b3)
    });
    h ^ (attempt as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An adapter that only says what finds its keypoints.
    struct Said(Option<&'static str>);

    impl Adapter for Said {
        fn video_to_trajectory(
            &self,
            _: &pa_core::Video,
        ) -> pa_core::Result<pa_core::AdapterOutput> {
            Err(pa_core::Error::Adapter("not read here".into()))
        }

        fn keypoint_source(&self, frame_px: [u32; 2]) -> Option<String> {
            self.0
                .map(|name| format!("pose model {name} at {}x{} px", frame_px[0] / 2, 384))
        }
    }

    #[test]
    fn a_robot_found_in_no_frame_is_said_with_the_model_and_its_input_size() {
        let model = Said(Some("yolo.onnx"));
        let none = vec![vec![None; 3]; 4];
        let note = found_nowhere(&none, &model, [1280, 720]).unwrap();
        assert_eq!(
            note,
            "pose model yolo.onnx at 640x384 px found the robot in no frame of the video (4 frames of 1280x720 px)"
        );
        // One keypoint in one frame is a robot found: the verifier's
        // percentage says the rest.
        let mut one = none.clone();
        one[2][1] = Some([10.0, 20.0]);
        assert_eq!(found_nowhere(&one, &model, [1280, 720]), None);
        // No frames or no keypoints: nothing looked; an adapter that does
        // not say what looks adds nothing.
        assert_eq!(found_nowhere(&[], &model, [1280, 720]), None);
        assert_eq!(found_nowhere(&[vec![]], &model, [1280, 720]), None);
        assert_eq!(found_nowhere(&none, &Said(None), [1280, 720]), None);
    }
}
