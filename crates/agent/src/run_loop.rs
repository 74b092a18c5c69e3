//! The Perceive -> Plan -> Reason -> Act loop with the paper's attempt
//! accounting: an attempt runs the plan's subtasks in turn; a `retry` or
//! `replan` verdict (or a video that cannot be used) ends the attempt and
//! starts the next; `abort` ends the run; at most `max_attempts` attempts.

use pa_core::{
    Adapter, Cancel, CandidateJudge, Embodiment, Evidence, JointState, ModelCall, Observation,
    Plan, Reasoner, Robot, Subtask, Trajectory, Verdict, VerdictKind, Verifier, Video,
    VideoRequest, WorldModel,
};
use serde::{Deserialize, Serialize};

use crate::ahead::Ahead;
use crate::conditioning::{condition, ConditioningSettings, JointModel};
use crate::operator::{peak_speed_fractions, Decision, Operator, PendingExecution};
use pa_record::{slug, Ending, RecordError, RunRecord, RunSummary, StepRecord, StepTrajectory};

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

enum StepOutcome {
    /// The verdict, whether the robot moved, and whether the videos were
    /// generated ahead.
    Judged(Verdict, bool, bool),
    Fatal(String),
    /// The robot moved and did not follow (or was stopped): the loop ends,
    /// the step is recorded as executed.
    Faulted(String),
}

/// Runs `instruction` to its end, writing everything into `record`.
pub fn run_task(
    stages: Stages<'_>,
    settings: &LoopSettings,
    context: RunContext<'_>,
    instruction: &str,
    record: &mut RunRecord,
) -> Result<RunSummary, RecordError> {
    let started = std::time::Instant::now();
    let Stages {
        reasoner,
        world_model,
        adapter,
        verifier,
        robot,
        mut candidate_judge,
        mut operator,
    } = stages;
    // A prompt the operator wrote, for the next attempt at its subtask.
    let mut edited_prompt: Option<(String, String)> = None;
    let model = JointModel::of(context.embodiment);
    let skeleton = context.embodiment.skeleton_edges();
    record.event(
        "run_started",
        serde_json::json!({
            "instruction": instruction,
            "reasoner": reasoner.name(),
            "world_model": world_model.name(),
            "robot": robot.name(),
            "seed": settings.seed,
            "max_attempts": settings.max_attempts,
        }),
    )?;
    let mut history: Vec<StepRecord> = Vec::new();
    let mut executions = 0;
    let mut attempt = 1;
    let mut plans = 0;
    let mut fatal: Option<String> = None;

    let mut make_plan = |reasoner: &mut dyn Reasoner,
                         robot: &mut dyn Robot,
                         record: &mut RunRecord|
     -> Result<Result<Plan, String>, RecordError> {
        let plan = robot
            .observe()
            .and_then(|now| reasoner.plan(instruction, &now))
            .map_err(|e| e.to_string());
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

    let mut plan = match make_plan(reasoner, robot, record)? {
        Ok(p) => p,
        Err(e) => {
            fatal = Some(format!("planning failed: {e}"));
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
            reasoner,
            world_model,
            adapter,
            verifier,
            robot,
            &model,
            &skeleton,
            settings,
            instruction,
            &subtask,
            attempt,
            &folder,
            record,
            &mut stage_times_s,
            candidate_judge.as_deref_mut(),
            Lookahead {
                previous: ahead.take(),
                next_subtask,
                dropped: &mut ahead_dropped,
            },
            Confirmation {
                operator: operator.as_deref_mut(),
                edited_prompt: &mut edited_prompt,
            },
        )?;
        let mut calls = reasoner.drain_calls();
        calls.extend(world_model.drain_calls());
        calls.sort_by(|a, b| a.started_utc.cmp(&b.started_utc));
        record_calls(record, &folder, calls)?;
        let (verdict, executed, from_ahead) = match outcome {
            // Stopped before the robot moved: nothing to record as a step.
            StepOutcome::Judged(_, false, _) | StepOutcome::Fatal(_)
                if settings.cancel.is_cancelled() =>
            {
                ending = Ending::Cancelled;
                break;
            }
            StepOutcome::Judged(v, e, a) => (v, e, a),
            StepOutcome::Fatal(e) => {
                fatal = Some(e);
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
                    match make_plan(reasoner, robot, record)? {
                        Ok(p) => plan = p,
                        Err(e) => fatal = Some(format!("replanning failed: {e}")),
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
        error: fatal,
        history,
        wall_time_s: started.elapsed().as_secs_f64(),
        ahead_dropped,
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

/// Why a step stopped early.
enum Stop {
    /// The loop cannot go on (the robot or the reasoner failed).
    Fatal(String),
    /// This attempt failed before the robot moved; the next one may work.
    Retry(String),
    /// The robot did not follow what it was sent (what it executed is recorded).
    Execution(String),
    /// The operator ended the run before the robot moved.
    Abort,
    /// The record could not be written.
    Record(RecordError),
}

impl From<RecordError> for Stop {
    fn from(e: RecordError) -> Self {
        Stop::Record(e)
    }
}

fn fatal(what: &'static str) -> impl Fn(pa_core::Error) -> Stop {
    move |e| Stop::Fatal(format!("{what} failed: {e}"))
}

/// The person in the loop, and the prompt they wrote for a subtask.
struct Confirmation<'a, 'o> {
    operator: Option<&'a mut (dyn Operator + 'o)>,
    /// (subtask, prompt): used instead of the reasoner's at its next attempt.
    edited_prompt: &'a mut Option<(String, String)>,
}

/// What a step knows of generating ahead: the videos generated for it
/// during the previous step, and the subtask to generate for next.
struct Lookahead<'a> {
    previous: Option<Ahead>,
    next_subtask: Option<&'a Subtask>,
    dropped: &'a mut usize,
}

/// The video requests of `subtask`'s candidates in `attempt`: the same seeds
/// whether they are generated now or ahead.
fn candidate_requests(
    settings: &LoopSettings,
    attempt: usize,
    subtask: &Subtask,
    prompt: &str,
    first_frame: &pa_core::Image,
    after: Option<&Trajectory>,
) -> Vec<VideoRequest> {
    let base_seed = settings
        .seed
        .wrapping_mul(1_000_003)
        .wrapping_add(record_seed(attempt, subtask));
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

/// The observation the robot is predicted to make after executing
/// `trajectory`, which `video` shows: the video's last frame and the
/// trajectory's last point.
fn predicted_observation(
    before: &Observation,
    video: &Video,
    trajectory: &Trajectory,
) -> Observation {
    Observation {
        image: video
            .frames
            .last()
            .cloned()
            .unwrap_or_else(|| before.image.clone()),
        joints: JointState {
            names: before.joints.names.clone(),
            positions: trajectory
                .positions
                .last()
                .cloned()
                .unwrap_or_else(|| before.joints.positions.clone()),
        },
    }
}

#[allow(clippy::too_many_arguments)]
fn run_step(
    reasoner: &mut dyn Reasoner,
    world_model: &mut dyn WorldModel,
    adapter: &dyn Adapter,
    verifier: &dyn Verifier,
    robot: &mut dyn Robot,
    model: &JointModel,
    skeleton: &[(usize, usize)],
    settings: &LoopSettings,
    instruction: &str,
    subtask: &Subtask,
    attempt: usize,
    folder: &str,
    record: &mut RunRecord,
    stage_times_s: &mut Vec<(String, f64)>,
    mut candidate_judge: Option<&mut (dyn CandidateJudge + '_)>,
    lookahead: Lookahead<'_>,
    confirmation: Confirmation<'_, '_>,
) -> Result<(StepOutcome, Option<Ahead>), RecordError> {
    let Confirmation {
        mut operator,
        edited_prompt,
    } = confirmation;
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &str| {
        stage_times_s.push((name.to_string(), clock.elapsed().as_secs_f64()));
        clock = std::time::Instant::now();
    };
    let Lookahead {
        mut previous,
        next_subtask,
        dropped,
    } = lookahead;
    let mut from_ahead = false;
    let mut ahead_out: Option<Ahead> = None;
    let mut step = || -> Result<Verdict, Stop> {
        let before = robot.observe().map_err(fatal("observing the robot"))?;
        record.write_png(&format!("{folder}/before.png"), &before.image)?;
        record.event(
            "perceive",
            serde_json::json!({"attempt": attempt, "subtask": subtask.name, "joints": before.joints}),
        )?;
        lap("perceive");
        // Videos generated ahead are used if the robot stands where they start.
        let usable = match previous.take() {
            Some(a) => match a.mismatch(subtask, &before.joints.positions, model) {
                None => Some(a),
                Some(why) => {
                    *dropped += 1;
                    record.event(
                        "ahead_dropped",
                        serde_json::json!({"subtask": a.subtask.name, "why": why}),
                    )?;
                    None
                }
            },
            None => None,
        };
        let k = settings.candidates.max(1);
        // The operator's prompt replaces the reasoner's (and any made ahead).
        let edited = edited_prompt
            .take_if(|(name, _)| *name == subtask.name)
            .map(|(_, p)| p);
        let usable = if edited.is_some() { None } else { usable };
        let (prompt, requests, videos) = match usable {
            Some(a) => {
                from_ahead = true;
                record.event(
                    "ahead_used",
                    serde_json::json!({"attempt": attempt, "subtask": subtask.name, "waited_s": a.waited_s}),
                )?;
                (a.prompt, a.requests, a.videos)
            }
            None => {
                let prompt = match edited {
                    Some(p) => p,
                    None => reasoner
                        .video_prompt(instruction, subtask, &before)
                        .map_err(fatal("writing the video prompt"))?,
                };
                lap("prompt");
                let requests =
                    candidate_requests(settings, attempt, subtask, &prompt, &before.image, None);
                let videos = if k == 1 {
                    vec![world_model.generate(&requests[0])]
                } else {
                    world_model.generate_batch(&requests)
                };
                lap("generate");
                (prompt, requests, videos)
            }
        };
        record.write_text(&format!("{folder}/prompt.txt"), &prompt)?;
        record.event(
            "prompt",
            serde_json::json!({"attempt": attempt, "prompt": prompt, "generated_ahead": from_ahead}),
        )?;
        // Each candidate through the adapter, the conditioning and the verifier.
        let mut candidates: Vec<Candidate> = videos
            .into_iter()
            .zip(&requests)
            .map(|(video, request)| {
                evaluate_candidate(
                    video,
                    request.seed,
                    adapter,
                    verifier,
                    &before.joints.positions,
                    model,
                    settings,
                )
            })
            .collect();
        lap("adapter and verify");
        if k > 1 {
            if let Some(judge) = candidate_judge.as_deref_mut() {
                for c in candidates.iter_mut() {
                    if let CandidateOutcome::Read(r) = &c.outcome {
                        if r.report.accepted {
                            c.score = judge.score(subtask, &r.video, &r.trajectory).ok();
                        }
                    }
                }
                lap("judge candidates");
            }
            record.write_json(
                &format!("{folder}/candidates.json"),
                &candidates
                    .iter()
                    .map(Candidate::summary)
                    .collect::<Vec<_>>(),
            )?;
        }
        let Some(best) = best_candidate(&candidates) else {
            // Nothing usable: the first failure says why.
            return Err(match &candidates[0].outcome {
                CandidateOutcome::Failed(reason) => Stop::Retry(reason.clone()),
                CandidateOutcome::Read(c) => {
                    let findings = c.report.findings.join("; ");
                    reasoner.feedback(
                        subtask,
                        &format!("the last video was refused before execution: {findings}"),
                    );
                    record.write_video(&format!("{folder}/video.mp4"), &c.video)?;
                    record.write_keypoints(folder, &c.read.keypoints_px)?;
                    record.write_verifier(folder, &c.report)?;
                    record.event(
                        "verify",
                        serde_json::to_value(&c.report).map_err(RecordError::from)?,
                    )?;
                    Stop::Retry(format!("the verifier refused the trajectory: {findings}"))
                }
            });
        };
        let CandidateOutcome::Read(chosen) = &candidates[best].outcome else {
            unreachable!("the best candidate was read");
        };
        let ReadCandidate {
            video,
            read,
            trajectory,
            notes,
            report,
        } = chosen.as_ref();
        // The next subtask's prompt (written from the predicted frame) and
        // its videos, made in another thread while this step executes.
        let reasoner = std::sync::Mutex::new(&mut *reasoner);
        std::thread::scope(|scope| {
            let pending = next_subtask.map(|next| {
                let predicted = predicted_observation(&before, video, trajectory);
                let job = world_model.prepare();
                let reasoner = &reasoner;
                scope.spawn(move || -> Option<Ahead> {
                    let prompt = reasoner
                        .lock()
                        .ok()?
                        .video_prompt(instruction, next, &predicted)
                        .map_err(|e| {
                            tracing::warn!("no videos generated ahead: the prompt failed: {e}")
                        })
                        .ok()?;
                    let requests = candidate_requests(
                        settings,
                        attempt,
                        next,
                        &prompt,
                        &predicted.image,
                        Some(trajectory),
                    );
                    let videos = job(requests.clone());
                    Some(Ahead {
                        subtask: next.clone(),
                        prompt,
                        requests,
                        videos,
                        predicted_joints: predicted.joints.positions,
                        waited_s: 0.0,
                    })
                })
            });
            let verdict = (|| -> Result<Verdict, Stop> {
                record.write_video(&format!("{folder}/video.mp4"), video)?;
                record.event(
                    "video",
                    serde_json::json!({"attempt": attempt, "frames": video.frames.len(), "fps": video.fps, "candidate": best, "candidates": k}),
                )?;
                record.write_keypoints(folder, &read.keypoints_px)?;
                let overlay = pa_video::overlay::overlay_video(
                    video,
                    &[pa_video::overlay::Layer {
                        keypoints_px: &read.keypoints_px,
                        edges: skeleton,
                        colour: pa_video::overlay::DETECTED,
                        mark: pa_video::overlay::Mark::Ring,
                    }],
                );
                record.write_video(&format!("{folder}/overlay.mp4"), &overlay)?;
                record.write_trajectory(
                    folder,
                    &StepTrajectory {
                        regressed: read.trajectory.clone(),
                        conditioned: trajectory.clone(),
                        conditioning: notes.clone(),
                    },
                )?;
                record.write_verifier(folder, report)?;
                record.event(
                    "verify",
                    serde_json::to_value(report).map_err(RecordError::from)?,
                )?;
                lap("record");
                if let Some(op) = operator.as_deref_mut() {
                    let pending = PendingExecution {
                        attempt,
                        subtask: subtask.name.clone(),
                        prompt: prompt.clone(),
                        folder: std::path::absolute(record.dir().join(folder))
                            .unwrap_or_else(|_| record.dir().join(folder)),
                        duration_s: trajectory.duration_s(),
                        // Grippers open and close in one step: not a speed.
                        peak_speed_fraction: peak_speed_fractions(trajectory, &model.limits)
                            .into_iter()
                            .enumerate()
                            .filter(|(j, _)| !model.is_gripper(*j))
                            .map(|(_, f)| f)
                            .collect(),
                        findings: report.findings.clone(),
                    };
                    let decision = op.decide(&pending).unwrap_or(Decision::Abort);
                    lap("confirm");
                    record.event(
                        "confirm",
                        serde_json::json!({"attempt": attempt, "subtask": subtask.name, "decision": decision}),
                    )?;
                    match decision {
                        Decision::Execute => {}
                        Decision::Reject(reason) => {
                            reasoner
                                .lock()
                                .map_err(|_| Stop::Fatal("the reasoner panicked".into()))?
                                .feedback(
                                    subtask,
                                    &format!("a person rejected the last video before execution: {reason}"),
                                );
                            return Err(Stop::Retry(format!(
                                "rejected by the operator before execution: {reason}"
                            )));
                        }
                        Decision::EditPrompt(p) => {
                            *edited_prompt = Some((subtask.name.clone(), p));
                            return Err(Stop::Retry(
                                "the operator wrote a new video prompt; not executed".into(),
                            ));
                        }
                        Decision::Abort => return Err(Stop::Abort),
                    }
                }
                let execution = match robot.execute(trajectory) {
                    Ok(e) => e,
                    Err(pa_core::Error::Execution(partial)) => {
                        lap("execute");
                        record.write_executed(folder, &partial)?;
                        let fault = partial
                            .fault
                            .as_ref()
                            .map_or_else(|| "failed".to_string(), |f| f.to_string());
                        record.event(
                            "act",
                            serde_json::json!({"attempt": attempt, "events": partial.events, "duration_s": partial.executed.duration_s(), "fault": partial.fault}),
                        )?;
                        return Err(Stop::Execution(format!("execution failed: {fault}")));
                    }
                    Err(e) => return Err(fatal("execution")(e)),
                };
                lap("execute");
                record.write_executed(folder, &execution)?;
                record.event(
                    "act",
                    serde_json::json!({"attempt": attempt, "events": execution.events, "duration_s": execution.executed.duration_s()}),
                )?;
                let after = robot.observe().map_err(fatal("observing the robot"))?;
                record.write_png(&format!("{folder}/after.png"), &after.image)?;
                let verdict = reasoner
                    .lock()
                    .map_err(|_| {
                        Stop::Fatal("the reasoner panicked while generating ahead".into())
                    })?
                    .judge(instruction, subtask, &before, &after)
                    .map_err(fatal("judging the attempt"));
                lap("judge");
                verdict
            })();
            if let Some(handle) = pending {
                let waited = std::time::Instant::now();
                ahead_out = handle.join().ok().flatten().map(|a| Ahead {
                    waited_s: waited.elapsed().as_secs_f64(),
                    ..a
                });
                lap("wait for ahead");
            }
            verdict
        })
    };
    let outcome = match step() {
        Ok(verdict) => StepOutcome::Judged(verdict, true, from_ahead),
        Err(Stop::Retry(reason)) => {
            StepOutcome::Judged(Verdict::new(VerdictKind::Retry, reason), false, from_ahead)
        }
        Err(Stop::Fatal(reason)) => StepOutcome::Fatal(reason),
        Err(Stop::Execution(reason)) => StepOutcome::Faulted(reason),
        Err(Stop::Abort) => StepOutcome::Judged(
            Verdict::new(
                VerdictKind::Abort,
                "aborted by the operator before execution",
            ),
            false,
            from_ahead,
        ),
        Err(Stop::Record(e)) => return Err(e),
    };
    Ok((outcome, ahead_out))
}

/// One candidate video and what became of it.
struct Candidate {
    seed: u64,
    outcome: CandidateOutcome,
    /// The candidate judge's score, when there is a judge.
    score: Option<f64>,
}

enum CandidateOutcome {
    /// The world model or the adapter failed on it.
    Failed(String),
    /// Read into a trajectory and checked.
    Read(Box<ReadCandidate>),
}

/// A candidate the adapter read.
struct ReadCandidate {
    video: pa_core::Video,
    read: pa_core::AdapterOutput,
    trajectory: pa_core::Trajectory,
    notes: Vec<String>,
    report: pa_core::VerificationReport,
}

impl Candidate {
    fn summary(&self) -> serde_json::Value {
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
            }),
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn evaluate_candidate(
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
                let report = verifier.check(
                    &trajectory,
                    &Evidence {
                        keypoints_px: &read.keypoints_px,
                        frame_size_px,
                        fps: video.fps,
                    },
                );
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
    }
}

fn missing_fraction(read: &pa_core::AdapterOutput) -> f64 {
    crate::verifier::video::missing_fraction(&read.keypoints_px)
}

/// The accepted candidate the judge scored highest, then the one the
/// adapter read most completely (the first on a tie), or none.
fn best_candidate(candidates: &[Candidate]) -> Option<usize> {
    candidates
        .iter()
        .enumerate()
        .filter_map(|(i, c)| match &c.outcome {
            CandidateOutcome::Read(r) if r.report.accepted => {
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
