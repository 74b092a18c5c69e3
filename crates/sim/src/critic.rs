//! A video critic of known accuracy for the embedded world, labelled as
//! what it is: it knows what rehearsal would say of each candidate and
//! reports it truly with probability `accuracy`, the opposite otherwise.
//! It stands in for a VLM critic so that how accurate a critic must be
//! before K candidates pay can be measured, which no real critic allows.

use pa_core::{CandidateJudge, CandidateScore, CandidateView, JudgeContext, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::rehearsal::{Rehearsal, Rehearsed};
use crate::robot::SharedWorld;
use crate::tasks::Task;

/// The score the stand-in gives a candidate it says will do its step.
pub const SAYS_DONE: f64 = 0.9;
/// The score it gives one it says will not.
pub const SAYS_NOT_DONE: f64 = 0.2;

/// A critic that is right with probability `accuracy`.
pub struct StandInCritic {
    rehearsal: Rehearsal,
    accuracy: f64,
    threshold: f64,
    rng: ChaCha8Rng,
}

impl StandInCritic {
    /// A critic of `task` in `world`, right with probability `accuracy`
    /// (clamped to 0..1), accepting scores of `threshold` and more; its
    /// mistakes follow from `seed`.
    pub fn new(world: SharedWorld, task: Task, accuracy: f64, threshold: f64, seed: u64) -> Self {
        Self {
            rehearsal: Rehearsal::new(world, task),
            accuracy: accuracy.clamp(0.0, 1.0),
            threshold,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_c417_1c00_0000),
        }
    }
}

impl CandidateJudge for StandInCritic {
    fn name(&self) -> String {
        format!(
            "stand-in critic of accuracy {} (rehearsal reported truly with that probability)",
            self.accuracy
        )
    }

    fn judge(
        &mut self,
        at: &JudgeContext<'_>,
        candidates: &[CandidateView<'_>],
    ) -> Result<Vec<CandidateScore>> {
        candidates
            .iter()
            .map(|c| {
                let truth = self.rehearsal.rehearse(at.subtask, c.trajectory)?;
                let truly = self.rng.random::<f64>() < self.accuracy;
                let says_done = (truth == Rehearsed::Done) == truly;
                Ok(CandidateScore {
                    score: if says_done { SAYS_DONE } else { SAYS_NOT_DONE },
                    reason: format!(
                        "{} (stand-in critic; rehearsal: {})",
                        if says_done {
                            "the video shows the subtask done"
                        } else {
                            "the video does not show the subtask done"
                        },
                        truth.describe()
                    ),
                })
            })
            .collect()
    }

    fn threshold(&self) -> Option<f64> {
        Some(self.threshold)
    }
}
