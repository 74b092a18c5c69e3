//! A candidate judge for the embedded world: the candidate's trajectory is
//! played on a clone of the current world and the subtask's own completion
//! check says whether it worked. Only a simulator can do this (a real robot
//! would need a digital twin), so it is named for what it is.

use pa_core::{CandidateJudge, Result, Subtask, Trajectory, Video};

use crate::robot::{lock, play, SharedWorld};
use crate::tasks::{step_for, Task};
use crate::world::SimWorld;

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
}

impl CandidateJudge for Rehearsal {
    fn name(&self) -> String {
        "rehearsal in the simulator".into()
    }

    fn score(&mut self, subtask: &Subtask, _video: &Video, trajectory: &Trajectory) -> Result<f64> {
        let (embodiment, scene) = {
            let w = lock(&self.world)?;
            (w.embodiment().clone(), w.snapshot())
        };
        let Some(step) = step_for(subtask, &self.task.steps()) else {
            return Ok(0.5);
        };
        let mut clone = SimWorld::new(embodiment, scene);
        play(&mut clone, trajectory)?;
        let after = clone.snapshot();
        Ok(if self.task.irrecoverable(&after).is_some() {
            0.0
        } else if self.task.step_done(step, &after) {
            1.0
        } else {
            0.2
        })
    }
}
