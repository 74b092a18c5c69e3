//! One step of an attempt: Perceive -> Reason (the video prompt) -> imagine
//! -> read and check -> confirm -> Act -> judge.

use pa_core::{
    JointState, JudgeContext, Observation, RobotFailure, Subtask, Trajectory, Verdict, VerdictKind,
    Video,
};

use super::candidates::{
    best_candidate, candidate_requests, evaluate_candidate, judge_candidates, judge_reasons,
    unusable_reasons, Candidate, CandidateOutcome, ReadCandidate,
};
use super::{LoopSettings, Stages};
use crate::ahead::Ahead;
use crate::conditioning::JointModel;
use crate::operator::{peak_speed_fractions, Decision, PendingExecution};
use pa_record::{files, CameraShot, ErrorStage, RecordError, RunRecord, StepTrajectory};

/// What every step of a run works with.
pub(super) struct StepContext<'c, 's> {
    /// The stages the loop drives.
    pub(super) stages: &'c mut Stages<'s>,
    /// The embodiment's joints and limits.
    pub(super) model: &'c JointModel,
    /// Keypoint pairs drawn as the skeleton in the overlay video.
    pub(super) skeleton: &'c [(usize, usize)],
    /// The run's settings.
    pub(super) settings: &'c LoopSettings,
    /// The task's instruction.
    pub(super) instruction: &'c str,
    /// Where everything is written.
    pub(super) record: &'c mut RunRecord,
    /// (subtask, prompt) the operator wrote: used instead of the reasoner's
    /// at the subtask's next attempt.
    pub(super) edited_prompt: &'c mut Option<(String, String)>,
    /// Videos generated in the run so far (candidates, regenerations and
    /// those made ahead, used or not).
    pub(super) videos_generated: &'c mut usize,
}

/// Which step of the run this is.
pub(super) struct StepAt<'c> {
    /// The subtask it works on.
    pub(super) subtask: &'c Subtask,
    /// The attempt, from 1.
    pub(super) attempt: usize,
    /// Its folder in the run record.
    pub(super) folder: &'c str,
}

/// How a step ended, for the loop.
pub(super) enum StepOutcome {
    /// The verdict, whether the robot moved, and whether the videos were
    /// generated ahead.
    Judged(Verdict, bool, bool),
    /// The loop cannot go on: why, and where it broke.
    Fatal(String, Broke),
    /// The robot moved and did not follow (or was stopped): the loop ends,
    /// the step is recorded as executed.
    Faulted(String),
}

/// Why a step stopped early.
enum Stop {
    /// The loop cannot go on (the robot or the reasoner failed): why, and
    /// where it broke.
    Fatal(String, Broke),
    /// This attempt failed before the robot moved; the next one may work.
    Retry(String),
    /// The robot did not follow what it was sent (what it executed is recorded).
    Execution(String),
    /// The robot moved and its grasp closed on nothing: the attempt failed,
    /// the next one may catch the object.
    Missed(String),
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
    move |e| Stop::Fatal(format!("{what} failed: {e}"), Broke::of(&e))
}

/// Where the loop broke, for the run's summary: the stage, and how the
/// robot failed when it was the robot.
#[derive(Clone, Copy, Debug)]
pub(super) struct Broke {
    pub(super) stage: ErrorStage,
    pub(super) robot: Option<RobotFailure>,
}

impl Broke {
    /// Where `e` broke the loop.
    pub(super) fn of(e: &pa_core::Error) -> Self {
        Self {
            stage: ErrorStage::of(e),
            robot: robot_kind(e),
        }
    }

    fn reasoner() -> Self {
        Self {
            stage: ErrorStage::Reasoner,
            robot: None,
        }
    }
}

/// How the robot failed, when `e` is the robot's error.
pub(super) fn robot_kind(e: &pa_core::Error) -> Option<RobotFailure> {
    match e {
        pa_core::Error::Robot { kind, .. } => Some(*kind),
        _ => None,
    }
}

/// What a step knows of generating ahead: the videos generated for it
/// during the previous step, and the subtask to generate for next.
pub(super) struct Lookahead<'a> {
    pub(super) previous: Option<Ahead>,
    pub(super) next_subtask: Option<&'a Subtask>,
    pub(super) dropped: &'a mut usize,
}

/// The robot's own camera frames of observation `o`, taken at `moment`:
/// each a PNG beside the loop's image, their stamps added to `shots` and
/// written as the step's `cameras.json`.
fn record_cameras(
    record: &RunRecord,
    folder: &str,
    moment: &str,
    o: &Observation,
    shots: &mut Vec<CameraShot>,
) -> Result<(), RecordError> {
    if o.cameras.is_empty() {
        return Ok(());
    }
    for f in &o.cameras {
        let file = files::step::camera_frame(moment, &f.camera);
        record.write_png(&format!("{folder}/{file}"), &f.image)?;
        shots.push(CameraShot {
            moment: moment.into(),
            camera: f.camera.clone(),
            view: f.view.clone(),
            file,
            captured_ns: f.captured_ns,
            arrived_ns: f.arrived_ns,
            fresh_after_ns: f.fresh_after_ns,
            latency_s: f.latency_s(),
            rate_hz: f.rate_hz,
        });
    }
    record.write_cameras(folder, shots)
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
        cameras: Vec::new(),
    }
}

/// Runs one step: perceive, prompt, imagine (or take what was generated
/// ahead), read and check the candidates, confirm, execute and judge.
pub(super) fn run_step(
    ctx: StepContext<'_, '_>,
    at: StepAt<'_>,
    stage_times_s: &mut Vec<(String, f64)>,
    lookahead: Lookahead<'_>,
) -> Result<(StepOutcome, Option<Ahead>), RecordError> {
    let StepContext {
        stages,
        model,
        skeleton,
        settings,
        instruction,
        record,
        edited_prompt,
        videos_generated,
    } = ctx;
    let Stages {
        reasoner,
        world_model,
        adapter,
        verifier,
        robot,
        candidate_judge,
        operator,
    } = stages;
    let (adapter, verifier) = (*adapter, *verifier);
    let StepAt {
        subtask,
        attempt,
        folder,
    } = at;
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
        record.write_png(&format!("{folder}/{}", files::step::BEFORE), &before.image)?;
        let mut shots = Vec::new();
        record_cameras(record, folder, "before", &before, &mut shots)?;
        record.event(
            "perceive",
            serde_json::json!({"attempt": attempt, "subtask": subtask.name, "joints": before.joints, "cameras": shots}),
        )?;
        lap("perceive");
        // Videos generated ahead are used if the robot stands where they start.
        let usable = match previous.take() {
            Some(a) => match a.mismatch(subtask, &before.joints.positions, model) {
                None => {
                    *videos_generated += a.videos.len();
                    Some(a)
                }
                Some(why) => {
                    *videos_generated += a.videos.len();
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
                    candidate_requests(settings, attempt, 0, subtask, &prompt, &before.image, None);
                let videos = if k == 1 {
                    vec![world_model.generate(&requests[0])]
                } else {
                    world_model.generate_batch(&requests)
                };
                *videos_generated += videos.len();
                lap("generate");
                (prompt, requests, videos)
            }
        };
        record.event(
            "prompt",
            serde_json::json!({"attempt": attempt, "prompt": prompt, "generated_ahead": from_ahead}),
        )?;
        // Each candidate through the adapter, the conditioning and the verifier.
        let evaluate = |videos: Vec<pa_core::Result<Video>>, requests: &[pa_core::VideoRequest]| {
            videos
                .into_iter()
                .zip(requests)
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
                .collect::<Vec<Candidate>>()
        };
        let mut candidates = evaluate(videos, &requests);
        lap("adapter and verify");
        // The judge scores the accepted candidates; a judge with a threshold
        // (a critic) refuses those under it, and when it refused every one,
        // its reasons go into a new prompt and K new candidates are made, up
        // to the settings' rounds, before the attempt is spent.
        let mut prompt = prompt;
        let mut rounds: Vec<serde_json::Value> = Vec::new();
        let judge_info = candidate_judge
            .as_deref()
            .map(|j| (j.name(), j.threshold()));
        let judged = k > 1 || judge_info.as_ref().is_some_and(|(_, t)| t.is_some());
        let mut round = 0;
        loop {
            if let (true, Some(judge)) = (judged, candidate_judge.as_deref_mut()) {
                let at = JudgeContext {
                    instruction,
                    subtask,
                    prompt: &prompt,
                    before: &before,
                };
                if let Err(why) = judge_candidates(judge, &at, &mut candidates) {
                    tracing::warn!("the candidate judge failed ({why}); ranking by the verifier");
                    record.event(
                        "judge_failed",
                        serde_json::json!({"attempt": attempt, "round": round, "error": why}),
                    )?;
                }
                lap("judge candidates");
            }
            rounds.push(serde_json::json!({
                "round": round,
                "prompt": prompt,
                "candidates": candidates.iter().map(Candidate::summary).collect::<Vec<_>>(),
            }));
            if judged {
                record.write_json(
                    &format!("{folder}/candidates.json"),
                    &serde_json::json!({
                        "judge": judge_info.as_ref().map(|(n, _)| n.clone()).unwrap_or_else(|| "verifier".into()),
                        "threshold": judge_info.as_ref().and_then(|(_, t)| *t),
                        "rounds": rounds,
                    }),
                )?;
            }
            let all_refused_by_judge = best_candidate(&candidates).is_none()
                && candidates.iter().any(|c| c.refused_by_judge);
            if !all_refused_by_judge || round >= settings.regeneration_rounds {
                break;
            }
            round += 1;
            let reasons = judge_reasons(&candidates);
            reasoner.feedback(
                subtask,
                &format!("a critic refused every video made from the last prompt: {reasons}"),
            );
            prompt = reasoner
                .video_prompt(instruction, subtask, &before)
                .map_err(fatal("writing the video prompt"))?;
            record.event(
                "regenerate",
                serde_json::json!({"attempt": attempt, "round": round, "prompt": prompt, "reasons": reasons}),
            )?;
            lap("prompt");
            let requests = candidate_requests(
                settings,
                attempt,
                round,
                subtask,
                &prompt,
                &before.image,
                None,
            );
            let videos = if k == 1 {
                vec![world_model.generate(&requests[0])]
            } else {
                world_model.generate_batch(&requests)
            };
            *videos_generated += videos.len();
            lap("generate");
            candidates = evaluate(videos, &requests);
            lap("adapter and verify");
        }
        record.write_text(&format!("{folder}/prompt.txt"), &prompt)?;
        let Some(best) = best_candidate(&candidates) else {
            // Nothing usable. One candidate: why it failed; several: every
            // one's reason, so the reasoner hears them all.
            let why = if candidates.len() == 1 {
                match &candidates[0].outcome {
                    CandidateOutcome::Failed(reason) => return Err(Stop::Retry(reason.clone())),
                    CandidateOutcome::Read(_) if candidates[0].refused_by_judge => format!(
                        "the critic refused it: {}",
                        candidates[0].reason.clone().unwrap_or_default()
                    ),
                    CandidateOutcome::Read(c) => {
                        format!(
                            "the verifier refused the trajectory: {}",
                            c.report.findings.join("; ")
                        )
                    }
                }
            } else {
                unusable_reasons(&candidates)
            };
            reasoner.feedback(
                subtask,
                &format!("the last video was refused before execution: {why}"),
            );
            if let Some(c) = candidates.iter().find_map(|c| match &c.outcome {
                CandidateOutcome::Read(r) => Some(r),
                CandidateOutcome::Failed(_) => None,
            }) {
                record.write_video(&format!("{folder}/video.mp4"), &c.video)?;
                record.write_keypoints(folder, &c.read.keypoints_px)?;
                record.write_verifier(folder, &c.report)?;
                record.event(
                    "verify",
                    serde_json::to_value(&c.report).map_err(RecordError::from)?,
                )?;
            }
            return Err(Stop::Retry(why));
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
        let reasoner = std::sync::Mutex::new(&mut **reasoner);
        // Why an attempt ends before the robot moved, for the reasoner.
        let tell = |text: &str| -> Result<(), Stop> {
            reasoner
                .lock()
                .map_err(|_| Stop::Fatal("the reasoner panicked".into(), Broke::reasoner()))?
                .feedback(subtask, text);
            Ok(())
        };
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
                        0,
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
                if record.keeps_videos() {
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
                }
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
                            tell(&format!(
                                "a person rejected the last video before execution: {reason}"
                            ))?;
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
                        // A grasp that closed on nothing failed the task,
                        // not the robot: the next attempt may catch it.
                        if partial
                            .fault
                            .as_ref()
                            .is_some_and(|f| f.kind == pa_core::FaultKind::GraspMissed)
                        {
                            tell(&format!("the last attempt's grasp missed: {fault}"))?;
                            return Err(Stop::Missed(format!("execution failed: {fault}")));
                        }
                        return Err(Stop::Execution(format!("execution failed: {fault}")));
                    }
                    Err(pa_core::Error::Robot {
                        kind: RobotFailure::Refused,
                        message,
                    }) => {
                        // Nothing was sent: the next video may be within
                        // what the driver accepts.
                        lap("execute");
                        record.event(
                            "act",
                            serde_json::json!({"attempt": attempt, "refused": message}),
                        )?;
                        tell(&format!(
                            "the robot refused the last trajectory before moving: {message}"
                        ))?;
                        return Err(Stop::Retry(format!(
                            "the robot refused the trajectory, nothing was sent: {message}"
                        )));
                    }
                    Err(e) => return Err(fatal("execution")(e)),
                };
                lap("execute");
                record.write_executed(folder, &execution)?;
                if let Some(film) = robot.take_execution_video() {
                    record.write_video(
                        &format!("{folder}/{}", pa_record::files::step::EXECUTED_VIDEO),
                        &film,
                    )?;
                }
                record.event(
                    "act",
                    serde_json::json!({"attempt": attempt, "events": execution.events, "duration_s": execution.executed.duration_s()}),
                )?;
                let after = robot.observe().map_err(fatal("observing the robot"))?;
                record.write_png(&format!("{folder}/{}", files::step::AFTER), &after.image)?;
                record_cameras(record, folder, "after", &after, &mut shots)?;
                let verdict = reasoner
                    .lock()
                    .map_err(|_| {
                        Stop::Fatal(
                            "the reasoner panicked while generating ahead".into(),
                            Broke::reasoner(),
                        )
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
        Err(Stop::Fatal(reason, kind)) => StepOutcome::Fatal(reason, kind),
        Err(Stop::Execution(reason)) => StepOutcome::Faulted(reason),
        Err(Stop::Missed(reason)) => {
            StepOutcome::Judged(Verdict::new(VerdictKind::Retry, reason), true, from_ahead)
        }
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
