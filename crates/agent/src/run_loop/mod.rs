//! The Perceive -> Plan -> Reason -> Act loop with the paper's attempt
//! accounting: an attempt runs the plan's subtasks in turn; a `retry` or
//! `replan` verdict (or a video that cannot be used) ends the attempt and
//! starts the next; `abort` ends the run; at most `max_attempts` attempts.

mod candidates;
mod step;

use pa_core::{
    Adapter, Cancel, CandidateJudge, Embodiment, ModelCall, Plan, Reasoner, Robot, VerdictKind,
    Verifier, WorldModel,
};
use serde::{Deserialize, Serialize};

use crate::ahead::Ahead;
use crate::conditioning::{ConditioningSettings, JointModel};
use crate::operator::Operator;
use pa_record::{slug, Ending, RecordError, RunRecord, RunSummary, StepRecord};
use step::{run_step, Broke, Lookahead, StepAt, StepContext, StepOutcome};

/// The stages the loop drives, as trait objects.
pub struct Stages<'a> {
    /// Plans, prompts and judges.
    pub reasoner: &'a mut dyn Reasoner,
    /// Imagines videos.
    pub world_model: &'a mut dyn WorldModel,
    /// Turns videos into trajectories.
    pub adapter: &'a dyn Adapter,
    /// Checks trajectories before execution.
    pub verifier: &'a dyn Verifier,
    /// Executes them.
    pub robot: &'a mut dyn Robot,
    /// Ranks candidate videos when there are several (optional; the
    /// verifier's reading decides otherwise).
    pub candidate_judge: Option<&'a mut dyn CandidateJudge>,
    /// A person who confirms each execution (optional: none executes
    /// whatever the verifier accepts).
    pub operator: Option<&'a mut dyn Operator>,
}

/// Settings of one run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LoopSettings {
    /// Most attempts at the task (the paper uses 10).
    pub max_attempts: usize,
    /// Seed from which each video request's seed is derived.
    pub seed: u64,
    /// Smoothing and speed scale of trajectories.
    #[serde(skip)]
    pub conditioning: ConditioningSettings,
    /// Set when the user stops the run (Ctrl-C): the loop ends before the
    /// next step and waiting stages give up.
    #[serde(skip)]
    pub cancel: Cancel,
    /// Candidate videos generated per step (concurrently); the best accepted
    /// one is executed. 1 is the paper's behaviour.
    pub candidates: usize,
    /// Generate the next subtask's candidates while the robot executes the
    /// current one and it is judged (see [`crate::ahead`]).
    #[serde(default)]
    pub generate_ahead: bool,
    /// When a critic refuses every candidate of a step, how many times new
    /// ones are made from a prompt with its reasons before the attempt is
    /// spent.
    #[serde(default = "two")]
    pub regeneration_rounds: usize,
}

fn two() -> usize {
    2
}

impl Default for LoopSettings {
    fn default() -> Self {
        Self {
            max_attempts: 10,
            seed: 0,
            conditioning: ConditioningSettings::default(),
            cancel: Cancel::new(),
            candidates: 1,
            generate_ahead: false,
            regeneration_rounds: 2,
        }
    }
}

/// Names and ground truth the record needs beyond the stages.
pub struct RunContext<'a> {
    /// Task identifier for the record.
    pub task: String,
    /// The embodiment being driven.
    pub embodiment: &'a Embodiment,
    /// Ground-truth success, available in simulation only.
    pub success_check: Option<&'a dyn Fn() -> bool>,
}
/// Runs `instruction` to its end, writing everything into `record`.
pub fn run_task(
    mut stages: Stages<'_>,
    settings: &LoopSettings,
    context: RunContext<'_>,
    instruction: &str,
    record: &mut RunRecord,
) -> Result<RunSummary, RecordError> {
    let started = std::time::Instant::now();
    // A prompt the operator wrote, for the next attempt at its subtask.
    let mut edited_prompt: Option<(String, String)> = None;
    let model = JointModel::of(context.embodiment);
    let skeleton = context.embodiment.skeleton_edges();
    record.event(
        "run_started",
        serde_json::json!({
            "instruction": instruction,
            "reasoner": stages.reasoner.name(),
            "world_model": stages.world_model.name(),
            "robot": stages.robot.name(),
            "seed": settings.seed,
            "max_attempts": settings.max_attempts,
        }),
    )?;
    let mut history: Vec<StepRecord> = Vec::new();
    let mut executions = 0;
    let mut attempt = 1;
    let mut plans = 0;
    let mut fatal: Option<String> = None;
    let mut broke: Option<Broke> = None;

    let mut make_plan = |reasoner: &mut dyn Reasoner,
                         robot: &mut dyn Robot,
                         record: &mut RunRecord|
     -> Result<Result<Plan, pa_core::Error>, RecordError> {
        let plan = robot
            .observe()
            .and_then(|now| reasoner.plan(instruction, &now));
        record_calls(record, "plans", reasoner.drain_calls())?;
        if let Ok(p) = &plan {
            plans += 1;
            let names: Vec<&str> = p.subtasks.iter().map(|s| s.name.as_str()).collect();
            tracing::info!("plan {plans}: {}", names.join(" -> "));
            record.write_plan(plans, p)?;
            record.event("plan", serde_json::to_value(p)?)?;
        }
        Ok(plan)
    };

    let mut plan = match make_plan(&mut *stages.reasoner, &mut *stages.robot, record)? {
        Ok(p) => p,
        Err(e) => {
            fatal = Some(format!("planning failed: {e}"));
            broke = Some(Broke::of(&e));
            Plan::default()
        }
    };
    let mut next = 0;
    let mut ending = Ending::Error;
    // A robot that did not follow what it was sent: the task is not done,
    // whatever its twin or the scene says.
    let mut robot_faulted = false;
    let mut ahead: Option<Ahead> = None;
    let mut ahead_dropped = 0;
    let mut videos_generated = 0;
    while fatal.is_none() {
        if settings.cancel.is_cancelled() {
            ending = Ending::Cancelled;
            break;
        }
        if next >= plan.subtasks.len() {
            ending = Ending::PlanCompleted;
            break;
        }
        let subtask = plan.subtasks[next].clone();
        let folder = format!(
            "attempt_{attempt:02}/step_{}_{}",
            next + 1,
            slug(&subtask.name)
        );
        let t0 = std::time::Instant::now();
        let started_s = started.elapsed().as_secs_f64();
        let mut stage_times_s = Vec::new();
        let next_subtask = plan
            .subtasks
            .get(next + 1)
            .filter(|_| settings.generate_ahead);
        let (outcome, ahead_next) = run_step(
            StepContext {
                stages: &mut stages,
                model: &model,
                skeleton: &skeleton,
                settings,
                instruction,
                record,
                edited_prompt: &mut edited_prompt,
                videos_generated: &mut videos_generated,
            },
            StepAt {
                subtask: &subtask,
                attempt,
                folder: &folder,
            },
            &mut stage_times_s,
            Lookahead {
                previous: ahead.take(),
                next_subtask,
                dropped: &mut ahead_dropped,
            },
        )?;
        let mut calls = stages.reasoner.drain_calls();
        calls.extend(stages.world_model.drain_calls());
        if let Some(judge) = stages.candidate_judge.as_deref_mut() {
            calls.extend(judge.drain_calls());
        }
        calls.sort_by(|a, b| a.started_utc.cmp(&b.started_utc));
        record_calls(record, &folder, calls)?;
        let (verdict, executed, from_ahead) = match outcome {
            // Stopped before the robot moved: nothing to record as a step.
            StepOutcome::Judged(_, false, _) | StepOutcome::Fatal(..)
                if settings.cancel.is_cancelled() =>
            {
                ending = Ending::Cancelled;
                break;
            }
            StepOutcome::Judged(v, e, a) => (v, e, a),
            StepOutcome::Fatal(e, kind) => {
                fatal = Some(e);
                broke = Some(kind);
                break;
            }
            StepOutcome::Faulted(reason) => {
                executions += 1;
                history.push(StepRecord {
                    attempt,
                    subtask: subtask.name.clone(),
                    verdict: VerdictKind::Abort,
                    reason: reason.clone(),
                    executed: true,
                    folder: folder.clone(),
                    wall_time_s: t0.elapsed().as_secs_f64(),
                    started_s,
                    stage_times_s,
                    from_ahead: false,
                });
                robot_faulted = true;
                if settings.cancel.is_cancelled() {
                    ending = Ending::Cancelled;
                } else {
                    fatal = Some(reason);
                }
                break;
            }
        };
        executions += executed as usize;
        if let Some(a) = ahead_next {
            if verdict.kind == VerdictKind::Continue {
                ahead = Some(a);
            } else {
                ahead_dropped += 1;
                record.event(
                    "ahead_dropped",
                    serde_json::json!({"subtask": a.subtask.name, "why": format!("the step was judged {}", verdict.kind.as_str())}),
                )?;
            }
        }
        tracing::info!(
            "attempt {attempt}, {}: {} ({})",
            subtask.name,
            verdict.kind.as_str(),
            verdict.reason
        );
        record.write_verdict(&folder, &verdict)?;
        record.event(
            "verdict",
            serde_json::json!({"attempt": attempt, "subtask": subtask.name, "verdict": verdict}),
        )?;
        history.push(StepRecord {
            attempt,
            subtask: subtask.name.clone(),
            verdict: verdict.kind,
            reason: verdict.reason.clone(),
            executed,
            folder: folder.clone(),
            wall_time_s: t0.elapsed().as_secs_f64(),
            started_s,
            stage_times_s,
            from_ahead,
        });
        match verdict.kind {
            VerdictKind::Continue => next += 1,
            VerdictKind::Abort => {
                ending = Ending::Aborted;
                break;
            }
            VerdictKind::Retry | VerdictKind::Replan => {
                if attempt >= settings.max_attempts {
                    ending = Ending::OutOfAttempts;
                    break;
                }
                attempt += 1;
                if verdict.kind == VerdictKind::Replan {
                    match make_plan(&mut *stages.reasoner, &mut *stages.robot, record)? {
                        Ok(p) => plan = p,
                        Err(e) => {
                            fatal = Some(format!("replanning failed: {e}"));
                            broke = Some(Broke::of(&e));
                        }
                    }
                    next = 0;
                }
            }
        }
    }
    let plan_done = ending == Ending::PlanCompleted;
    let success = !robot_faulted
        && match context.success_check {
            Some(check) => check(),
            None => plan_done,
        };
    let summary = RunSummary {
        task: context.task,
        instruction: instruction.to_string(),
        embodiment: context.embodiment.name.clone(),
        seed: settings.seed,
        success,
        attempts: attempt,
        first_attempt_success: success && attempt == 1,
        executions,
        ending,
        error_stage: fatal
            .as_ref()
            .map(|_| broke.map_or(pa_record::ErrorStage::Execution, |b| b.stage)),
        error: fatal,
        robot_failure: broke.and_then(|b| b.robot),
        history,
        wall_time_s: started.elapsed().as_secs_f64(),
        ahead_dropped,
        videos_generated,
    };
    record.write_summary(&summary)?;
    record.event(
        "run_finished",
        serde_json::json!({"success": summary.success, "attempts": summary.attempts, "ending": summary.ending}),
    )?;
    Ok(summary)
}

/// Appends each model call to `model_calls.jsonl` and the journal, with the
/// folder of the step that made it.
fn record_calls(
    record: &mut RunRecord,
    folder: &str,
    calls: Vec<ModelCall>,
) -> Result<(), RecordError> {
    for call in calls {
        record.append_model_call(&pa_record::ModelCallLine {
            folder: folder.to_string(),
            call: call.clone(),
        })?;
        record.event(
            "model_call",
            serde_json::json!({
                "folder": folder,
                "provider": call.provider,
                "model": call.model,
                "purpose": call.purpose,
                "latency_s": call.latency_s,
                "cached": call.cached,
                "error": call.error,
            }),
        )?;
    }
    Ok(())
}
