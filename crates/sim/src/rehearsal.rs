//! A candidate judge for the embedded world: the candidate's trajectory is
//! played on a clone of the current world and the subtask's own completion
//! check says whether it worked. Only a simulator can do this (a real robot
//! would need a digital twin), so it is named for what it is.

use pa_core::Trajectory;
use pa_core::{CandidateJudge, CandidateScore, CandidateView, JudgeContext, Result, Subtask};

use crate::robot::{lock, play, SharedWorld};
use crate::tasks::{step_for, Task};
use crate::world::SimWorld;

/// What rehearsing one candidate showed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rehearsed {
    /// The subtask's step was done.
    Done,
    /// It was not done, and the task can still be done.
    NotDone,
    /// The task can no longer be done (something fell, broke).
    Irrecoverable,
    /// The subtask matches no step of the task.
    Unknown,
}

impl Rehearsed {
    /// The judge's score of this outcome (0 to 1).
    pub fn score(self) -> f64 {
        match self {
            Self::Done => 1.0,
            Self::NotDone => 0.2,
            Self::Irrecoverable => 0.0,
            Self::Unknown => 0.5,
        }
    }

    /// In words, for the record.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Done => "the step is done",
            Self::NotDone => "the step is not done",
            Self::Irrecoverable => "the task can no longer be done",
            Self::Unknown => "the subtask matches no step of the task",
        }
    }
}

/// Rehearses candidates of `task` in a clone of `world`.
pub struct Rehearsal {
    world: SharedWorld,
    task: Task,
}

impl Rehearsal {
    /// A judge of `task`'s subtasks in `world`.
    pub fn new(world: SharedWorld, task: Task) -> Self {
        Self { world, task }
    }

    /// Plays `trajectory` on a clone of the world as it is now.
    pub fn rehearse(&self, subtask: &Subtask, trajectory: &Trajectory) -> Result<Rehearsed> {
        let (embodiment, scene) = {
            let w = lock(&self.world)?;
            (w.embodiment().clone(), w.snapshot())
        };
        let Some(step) = step_for(subtask, &self.task.steps()) else {
            return Ok(Rehearsed::Unknown);
        };
        let mut clone = SimWorld::new(embodiment, scene);
        play(&mut clone, trajectory)?;
        let after = clone.snapshot();
        Ok(if self.task.irrecoverable(&after).is_some() {
            Rehearsed::Irrecoverable
        } else if self.task.step_done(step, &after) {
            Rehearsed::Done
        } else {
            Rehearsed::NotDone
        })
    }
}

impl CandidateJudge for Rehearsal {
    fn name(&self) -> String {
        "rehearsal in the simulator".into()
    }

    fn judge(
        &mut self,
        at: &JudgeContext<'_>,
        candidates: &[CandidateView<'_>],
    ) -> Result<Vec<CandidateScore>> {
        candidates
            .iter()
            .map(|c| {
                let r = self.rehearse(at.subtask, c.trajectory)?;
                Ok(CandidateScore {
                    score: r.score(),
                    reason: format!("rehearsed: {}", r.describe()),
                })
            })
            .collect()
    }
}
