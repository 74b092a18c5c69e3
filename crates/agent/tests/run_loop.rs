//! The loop's handling of each verdict and of failing stages, with scripted
//! fakes of every stage, and the run record it leaves.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use pa_agent::operator::{Decision, Operator, PendingExecution};
use pa_agent::*;
use pa_core::embodiment::GripperDescription;
use pa_core::*;

/// Verdicts to give, in order, and a log of what the loop asked.
#[derive(Default)]
struct Script {
    verdicts: VecDeque<VerdictKind>,
    plans: usize,
    judged: Vec<String>,
    executed: usize,
    fail_video_at: Vec<usize>,
    videos: usize,
    /// Stops the run (as Ctrl-C does) after this many executions.
    cancel_after_executions: Option<usize>,
    /// Execution requests (counted from 1) the robot fails, and how: a
    /// driver's refusal (nothing sent) or a stall.
    robot_fails_at: Vec<(usize, RobotFailure)>,
    /// Executions (counted from 1) whose grasp closes on nothing.
    grasp_misses_at: Vec<usize>,
    cancel: Cancel,
    /// Model calls the fakes report, as real models do.
    calls: Vec<ModelCall>,
    /// What the loop told the reasoner about refused attempts.
    feedback: Vec<String>,
    /// The robot ends where its trajectory ends (else it reports zero).
    track_executions: bool,
    /// Where the robot's joint is, radians.
    joint_rad: f64,
    /// The video requests made: subtask, and whether its start was predicted.
    requests: Vec<(String, bool)>,
    /// For each video prompt: the subtask and the first pixel of the frame
    /// it was written from.
    prompted_from: Vec<(String, [u8; 3])>,
}

/// Orders the fakes' calls as timestamps would.
static CLOCK: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn call(purpose: &str) -> ModelCall {
    ModelCall {
        provider: "fake".into(),
        model: "m".into(),
        purpose: purpose.into(),
        started_utc: format!(
            "{:020}",
            CLOCK.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
        ),
        request: serde_json::json!({}),
        answer: serde_json::json!("ok"),
        latency_s: 0.0,
        cached: false,
        error: None,
    }
}

type Shared = Arc<Mutex<Script>>;

struct FakeReasoner(Shared);
impl Reasoner for FakeReasoner {
    fn name(&self) -> String {
        "fake".into()
    }
    fn plan(&mut self, instruction: &str, _now: &Observation) -> Result<Plan> {
        self.0.lock().unwrap().plans += 1;
        Ok(Plan {
            instruction: instruction.into(),
            subtasks: ["reach", "grasp"]
                .map(|n| Subtask {
                    name: n.into(),
                    description: format!("{n} it"),
                })
                .to_vec(),
        })
    }
    fn video_prompt(&mut self, _i: &str, subtask: &Subtask, now: &Observation) -> Result<String> {
        self.0
            .lock()
            .unwrap()
            .prompted_from
            .push((subtask.name.clone(), now.image.pixel(0, 0)));
        Ok(format!("a robot does: {}", subtask.description))
    }
    fn judge(
        &mut self,
        _i: &str,
        subtask: &Subtask,
        _b: &Observation,
        _a: &Observation,
    ) -> Result<Verdict> {
        let mut s = self.0.lock().unwrap();
        s.judged.push(subtask.name.clone());
        let kind = s.verdicts.pop_front().unwrap_or(VerdictKind::Continue);
        s.calls.push(call("judge"));
        Ok(Verdict::new(kind, format!("scripted {}", kind.as_str())))
    }
    fn feedback(&mut self, subtask: &Subtask, text: &str) {
        self.0
            .lock()
            .unwrap()
            .feedback
            .push(format!("{}: {text}", subtask.name));
    }
    fn drain_calls(&mut self) -> Vec<ModelCall> {
        let mut s = self.0.lock().unwrap();
        let (mine, theirs) = s.calls.drain(..).partition(|c| c.purpose != "generate");
        s.calls = theirs;
        mine
    }
}

struct FakeWorldModel(Shared);
impl WorldModel for FakeWorldModel {
    fn name(&self) -> String {
        "fake".into()
    }
    fn generate(&mut self, r: &VideoRequest) -> Result<Video> {
        let mut s = self.0.lock().unwrap();
        s.videos += 1;
        s.requests.push((r.subtask.name.clone(), r.after.is_some()));
        s.calls.push(call("generate"));
        if s.fail_video_at.contains(&s.videos) {
            return Err(Error::WorldModel("service unavailable".into()));
        }
        Ok(Video {
            frames: vec![Image::filled(16, 16, [10, 20, 30]); 4],
            fps: 16.0,
        })
    }
    fn drain_calls(&mut self) -> Vec<ModelCall> {
        let mut s = self.0.lock().unwrap();
        let (mine, theirs) = s.calls.drain(..).partition(|c| c.purpose == "generate");
        s.calls = theirs;
        mine
    }
}

/// Regresses a small motion, or an impossible one when `wild` is set.
struct FakeAdapter {
    wild: bool,
}
impl Adapter for FakeAdapter {
    fn video_to_trajectory(&self, video: &Video) -> Result<AdapterOutput> {
        let n = video.frames.len();
        let value = if self.wild { f64::NAN } else { 0.1 };
        Ok(AdapterOutput {
            keypoints_px: vec![vec![Some([1.0, 2.0]), None]; n],
            trajectory: Trajectory {
                joint_names: vec!["j".into(), "g".into()],
                times_s: (0..n).map(|k| k as f64 / video.fps).collect(),
                positions: (0..n).map(|k| vec![value * k as f64, 0.0]).collect(),
            },
        })
    }
}

struct FakeRobot(Shared);
impl Robot for FakeRobot {
    fn name(&self) -> String {
        "fake".into()
    }
    fn joint_names(&self) -> Vec<String> {
        vec!["j".into(), "g".into()]
    }
    fn observe(&mut self) -> Result<Observation> {
        let joint_rad = self.0.lock().unwrap().joint_rad;
        Ok(Observation {
            image: Image::filled(16, 16, [200, 0, 0]),
            joints: JointState {
                names: self.joint_names(),
                positions: vec![joint_rad, 0.1],
            },
            cameras: Vec::new(),
        })
    }
    fn execute(&mut self, t: &Trajectory) -> Result<ExecutionReport> {
        let mut s = self.0.lock().unwrap();
        s.executed += 1;
        let n = s.executed;
        if let Some((_, kind)) = s.robot_fails_at.iter().find(|(k, _)| *k == n) {
            return Err(Error::robot(*kind, format!("the fake says {kind:?}")));
        }
        if s.grasp_misses_at.contains(&n) {
            let fault =
                ExecutionFault::new(FaultKind::GraspMissed, "the only gripper closed on nothing")
                    .on_arm("only");
            return Err(ExecutionReport::failed(t.clone(), vec![], fault));
        }
        if s.track_executions {
            s.joint_rad = t.positions.last().map_or(0.0, |p| p[0]);
        }
        if s.cancel_after_executions == Some(s.executed) {
            s.cancel.cancel();
        }
        Ok(ExecutionReport::completed(t.clone(), vec![]))
    }
}

fn embodiment() -> Embodiment {
    Embodiment {
        name: "fake-arm".into(),
        description: String::new(),
        torso: None,
        arms: vec![ArmDescription {
            name: "only".into(),
            joint_names: vec!["j".into()],
            chain: JointChain::from_dh(
                &DhChain {
                    links: vec![DhLink {
                        d_m: 0.0,
                        a_m: 0.3,
                        alpha_rad: 0.0,
                        theta_offset_rad: 0.0,
                    }],
                },
                &["j".to_string()],
            ),
            world_from_base: glam::DMat4::IDENTITY,
            limits: vec![JointLimits {
                lower: -1.0,
                upper: 1.0,
                velocity: 1.0,
                acceleration: 10.0,
            }],
            collection_centre_rad: vec![0.0],
            collection_half_range_rad: vec![1.0],
            gripper: GripperDescription {
                joint_name: "g".into(),
                max_opening_m: 0.1,
                finger_length_m: 0.1,
                tcp_offset_m: 0.08,
                finger_thickness_m: 0.01,
                finger_width_m: 0.02,
                speed_m_per_s: 0.2,
            },
            link_radius_m: 0.03,
            link_names: Vec::new(),
        }],
        keypoints: vec![],
        skeleton: vec![],
        cameras: vec![],
        collection_box: Default::default(),
    }
}

struct Outcome {
    summary: RunSummary,
    script: Shared,
    dir: std::path::PathBuf,
    _root: tempfile::TempDir,
}

fn run(
    verdicts: &[VerdictKind],
    fail_video_at: &[usize],
    wild: bool,
    max_attempts: usize,
) -> Outcome {
    run_script(
        Script {
            verdicts: verdicts.iter().copied().collect(),
            fail_video_at: fail_video_at.to_vec(),
            ..Default::default()
        },
        wild,
        max_attempts,
    )
}

fn run_script(script: Script, wild: bool, max_attempts: usize) -> Outcome {
    run_candidates(script, wild, max_attempts, 1)
}

fn run_candidates(script: Script, wild: bool, max_attempts: usize, candidates: usize) -> Outcome {
    run_judged(script, wild, max_attempts, candidates, None)
}

/// Scores candidates in the order it sees them (0 once its scores run
/// out), refusing those under its threshold when it has one.
#[derive(Default)]
struct FakeJudge {
    scores: Vec<f64>,
    threshold: Option<f64>,
    /// Answers one score too few, as a malformed critic answer would.
    short: bool,
    /// How many candidates each call saw, and the prompt it saw.
    calls: Vec<(usize, String)>,
}

impl FakeJudge {
    fn ranking(scores: &[f64]) -> Self {
        Self {
            scores: scores.to_vec(),
            ..Default::default()
        }
    }

    fn critic(scores: &[f64], threshold: f64) -> Self {
        Self {
            scores: scores.to_vec(),
            threshold: Some(threshold),
            ..Default::default()
        }
    }
}

impl CandidateJudge for FakeJudge {
    fn name(&self) -> String {
        "fake judge".into()
    }
    fn judge(
        &mut self,
        at: &JudgeContext<'_>,
        candidates: &[CandidateView<'_>],
    ) -> Result<Vec<CandidateScore>> {
        self.calls.push((candidates.len(), at.prompt.to_string()));
        let n = candidates.len() - usize::from(self.short);
        Ok((0..n)
            .map(|_| {
                let score = if self.scores.is_empty() {
                    0.0
                } else {
                    self.scores.remove(0)
                };
                CandidateScore {
                    score,
                    reason: format!("scored {score}"),
                }
            })
            .collect())
    }
    fn threshold(&self) -> Option<f64> {
        self.threshold
    }
}

fn run_judged(
    script: Script,
    wild: bool,
    max_attempts: usize,
    candidates: usize,
    judge: Option<&mut dyn CandidateJudge>,
) -> Outcome {
    run_with(script, wild, max_attempts, candidates, judge, false, None)
}

fn run_with(
    script: Script,
    wild: bool,
    max_attempts: usize,
    candidates: usize,
    judge: Option<&mut dyn CandidateJudge>,
    generate_ahead: bool,
    operator: Option<&mut dyn Operator>,
) -> Outcome {
    let cancel = script.cancel.clone();
    let script: Shared = Arc::new(Mutex::new(script));
    let e = embodiment();
    let root = tempfile::tempdir().unwrap();
    let mut record = RunRecord::create(root.path(), "fake task").unwrap();
    let verifier = LimitsVerifier::new(JointModel::of(&e), 1.0);
    let (mut reasoner, mut world_model, adapter, mut robot) = (
        FakeReasoner(script.clone()),
        FakeWorldModel(script.clone()),
        FakeAdapter { wild },
        FakeRobot(script.clone()),
    );
    let summary = run_task(
        Stages {
            reasoner: &mut reasoner,
            world_model: &mut world_model,
            adapter: &adapter,
            verifier: &verifier,
            robot: &mut robot,
            candidate_judge: judge.map(|j| j as &mut dyn CandidateJudge),
            operator: operator.map(|o| o as &mut dyn Operator),
        },
        &LoopSettings {
            max_attempts,
            seed: 7,
            cancel,
            candidates,
            generate_ahead,
            ..Default::default()
        },
        RunContext {
            task: "fake".into(),
            embodiment: &e,
            success_check: None,
        },
        "do the fake task",
        &mut record,
    )
    .unwrap();
    Outcome {
        summary,
        script,
        dir: record.dir().to_path_buf(),
        _root: root,
    }
}

use VerdictKind::*;

#[test]
fn continue_moves_through_the_plan_in_one_attempt() {
    let o = run(&[Continue, Continue], &[], false, 10);
    let s = &o.summary;
    assert!(s.success && s.first_attempt_success);
    assert_eq!((s.attempts, s.executions), (1, 2));
    assert_eq!(s.ending, Ending::PlanCompleted);
    assert_eq!(o.script.lock().unwrap().judged, ["reach", "grasp"]);
}

#[test]
fn retry_repeats_the_same_subtask_in_a_new_attempt() {
    let o = run(&[Continue, Retry, Continue], &[], false, 10);
    let s = &o.summary;
    assert!(s.success && !s.first_attempt_success);
    assert_eq!(s.attempts, 2);
    assert_eq!(o.script.lock().unwrap().judged, ["reach", "grasp", "grasp"]);
    assert_eq!(o.script.lock().unwrap().plans, 1);
    let attempts: Vec<usize> = s.history.iter().map(|h| h.attempt).collect();
    assert_eq!(attempts, [1, 1, 2]);
}

#[test]
fn replan_asks_for_a_new_plan_and_starts_it_from_the_top() {
    let o = run(&[Continue, Replan, Continue, Continue], &[], false, 10);
    assert!(o.summary.success);
    assert_eq!(o.summary.attempts, 2);
    let s = o.script.lock().unwrap();
    assert_eq!(s.plans, 2);
    assert_eq!(s.judged, ["reach", "grasp", "reach", "grasp"]);
    assert!(o.dir.join("plans/plan_02.json").exists());
}

#[test]
fn abort_ends_the_run_at_once() {
    let o = run(&[Abort, Continue], &[], false, 10);
    assert!(!o.summary.success);
    assert_eq!(o.summary.ending, Ending::Aborted);
    assert_eq!(o.summary.executions, 1);
    assert_eq!(o.script.lock().unwrap().judged.len(), 1);
}

#[test]
fn the_attempt_budget_is_never_exceeded() {
    let o = run(&[Retry; 20], &[], false, 3);
    assert!(!o.summary.success);
    assert_eq!(o.summary.ending, Ending::OutOfAttempts);
    assert_eq!(o.summary.attempts, 3);
    assert_eq!(o.summary.executions, 3);
}

#[test]
fn a_failed_video_costs_an_attempt_but_moves_nothing() {
    let o = run(&[Continue, Continue], &[1], false, 10);
    let s = &o.summary;
    assert!(s.success);
    assert_eq!(s.attempts, 2);
    assert_eq!(s.executions, 2);
    assert!(!s.history[0].executed);
    assert!(s.history[0].reason.contains("service unavailable"));
}

#[test]
fn a_trajectory_the_verifier_refuses_is_never_executed() {
    let o = run(&[], &[], true, 2);
    assert_eq!(o.script.lock().unwrap().executed, 0);
    assert!(!o.summary.success);
    assert!(o
        .summary
        .history
        .iter()
        .all(|h| !h.executed && h.reason.contains("verifier")));
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(o.dir.join("attempt_01/step_1_reach/verifier.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(report["accepted"], false);
    // The reasoner hears why, for its next prompt.
    let feedback = &o.script.lock().unwrap().feedback;
    assert_eq!(feedback.len(), 2);
    assert!(
        feedback[0].starts_with("reach: the last video was refused"),
        "{feedback:?}"
    );
}

#[test]
fn the_run_record_holds_every_step() {
    let o = run(&[Retry, Continue, Continue], &[], false, 10);
    let d = &o.dir;
    for f in ["plan.json", "journal.jsonl", "summary.json"] {
        assert!(d.join(f).exists(), "{f} missing");
    }
    for step in [
        "attempt_01/step_1_reach",
        "attempt_02/step_1_reach",
        "attempt_02/step_2_grasp",
    ] {
        for f in [
            "prompt.txt",
            "video.mp4",
            "keypoints.json",
            "trajectory.json",
            "verifier.json",
            "executed.json",
            "before.png",
            "after.png",
            "verdict.json",
        ] {
            assert!(d.join(step).join(f).exists(), "{step}/{f} missing");
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["task"], "fake");
    assert_eq!(summary["embodiment"], "fake-arm");
    assert_eq!(summary["seed"], 7);
    assert_eq!(summary["success"], true);
    assert_eq!(summary["attempts"], 2);
    assert_eq!(summary["first_attempt_success"], false);
    let history = summary["history"].as_array().unwrap();
    assert_eq!(history.len(), 3);
    assert_eq!(history[0]["subtask"], "reach");
    assert_eq!(history[0]["verdict"], "retry");
    assert_eq!(history[0]["reason"], "scripted retry");
    let prompt = std::fs::read_to_string(d.join("attempt_01/step_1_reach/prompt.txt")).unwrap();
    assert_eq!(prompt, "a robot does: reach it");
    let journal = std::fs::read_to_string(d.join("journal.jsonl")).unwrap();
    let events: Vec<String> = journal
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["event"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(events.first().unwrap(), "run_started");
    assert_eq!(events.last().unwrap(), "run_finished");
    assert_eq!(events.iter().filter(|e| *e == "verdict").count(), 3);
    let traj: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("attempt_01/step_1_reach/trajectory.json")).unwrap(),
    )
    .unwrap();
    // The conditioned trajectory starts from where the robot is.
    assert_eq!(traj["conditioned"]["positions"][0][0], 0.0);
    // The MP4 plays back as H.264 with the video's frames.
    let video = pa_video::read_mp4(&d.join("attempt_01/step_1_reach/video.mp4")).unwrap();
    assert_eq!(video.frames.len(), 4);
}

#[test]
fn a_stopped_run_ends_after_the_step_in_progress() {
    let o = run_script(
        Script {
            verdicts: [Retry, Retry, Retry].into(),
            cancel_after_executions: Some(2),
            ..Default::default()
        },
        false,
        10,
    );
    let s = &o.summary;
    assert_eq!(s.ending, Ending::Cancelled);
    assert!(!s.success);
    // The step that was executing is recorded; nothing starts after it.
    assert_eq!((s.executions, s.history.len()), (2, 2));
    assert_eq!(o.script.lock().unwrap().videos, 2);
}

#[test]
fn model_calls_are_recorded_with_the_step_that_made_them() {
    let o = run(&[Continue, Continue], &[], false, 10);
    let text = std::fs::read_to_string(o.dir.join("model_calls.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let got: Vec<(String, String)> = lines
        .iter()
        .map(|l| {
            (
                l["folder"].as_str().unwrap().to_string(),
                l["call"]["purpose"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let step = |n: usize, name: &str| format!("attempt_01/step_{n}_{name}");
    assert_eq!(
        got,
        [
            (step(1, "reach"), "generate".to_string()),
            (step(1, "reach"), "judge".to_string()),
            (step(2, "grasp"), "generate".to_string()),
            (step(2, "grasp"), "judge".to_string()),
        ]
    );
    let journal = std::fs::read_to_string(o.dir.join("journal.jsonl")).unwrap();
    assert_eq!(journal.matches("\"model_call\"").count(), 4);
}

#[test]
fn with_candidates_a_failed_video_is_replaced_by_another_in_the_same_attempt() {
    let script = || Script {
        fail_video_at: vec![1],
        ..Default::default()
    };
    // One candidate: the failed video costs the first attempt.
    let one = run_script(script(), false, 10);
    assert_eq!(one.summary.attempts, 2);
    // Two: the second candidate is executed and the first attempt succeeds.
    let two = run_candidates(script(), false, 10, 2);
    assert!(
        two.summary.first_attempt_success,
        "{:?}",
        two.summary.history
    );
    assert_eq!(two.summary.executions, 2);
    assert_eq!(two.script.lock().unwrap().videos, 4);
    let candidates: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(two.dir.join("attempt_01/step_1_reach/candidates.json")).unwrap(),
    )
    .unwrap();
    let c = candidates["rounds"][0]["candidates"].as_array().unwrap();
    assert_eq!(c.len(), 2);
    assert_eq!(c[0]["accepted"], false);
    assert!(c[0]["error"]
        .as_str()
        .unwrap()
        .contains("service unavailable"));
    assert_eq!(c[1]["accepted"], true);
    assert_ne!(c[0]["seed"], c[1]["seed"], "candidates differ by seed");
}

#[test]
fn the_judge_picks_the_candidate_it_scores_highest() {
    let mut judge = FakeJudge::ranking(&[0.1, 0.9, 0.4, 0.2, 0.3, 0.8]);
    let o = run_judged(Script::default(), false, 10, 3, Some(&mut judge));
    assert!(o.summary.success);
    let journal = std::fs::read_to_string(o.dir.join("journal.jsonl")).unwrap();
    let chosen: Vec<u64> = journal
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|e| e["event"] == "video")
        .map(|e| e["data"]["candidate"].as_u64().unwrap())
        .collect();
    assert_eq!(chosen, [1, 2]);
    let c: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(o.dir.join("attempt_01/step_1_reach/candidates.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(c["rounds"][0]["candidates"][1]["score"], 0.9);
    assert_eq!(
        c["rounds"].as_array().unwrap().len(),
        1,
        "a ranking judge never regenerates"
    );
    assert_eq!(o.summary.videos_generated, 6);
}

fn feedback_of(o: &Outcome) -> Vec<String> {
    o.script.lock().unwrap().feedback.clone()
}

#[test]
fn a_critic_that_refuses_every_candidate_gets_new_ones_from_a_prompt_with_its_reasons() {
    // Round 0 of "reach": both under 0.8; round 1: the first passes.
    let mut critic = FakeJudge::critic(&[0.3, 0.5, 0.9, 0.1, 0.85, 0.2], 0.8);
    let o = run_judged(Script::default(), false, 10, 2, Some(&mut critic));
    let s = &o.summary;
    assert!(s.success && s.first_attempt_success, "{:?}", s.history);
    assert_eq!(
        s.videos_generated, 6,
        "2 + 2 regenerated for reach, 2 for grasp"
    );
    let feedback = feedback_of(&o);
    assert_eq!(feedback.len(), 1, "{feedback:?}");
    assert!(
        feedback[0].contains("a critic refused every video")
            && feedback[0].contains("video 1: scored 0.3")
            && feedback[0].contains("video 2: scored 0.5"),
        "{feedback:?}"
    );
    // The video prompt was written again after the refusal.
    let prompts: Vec<String> = o
        .script
        .lock()
        .unwrap()
        .prompted_from
        .iter()
        .map(|(n, _)| n.clone())
        .collect();
    assert_eq!(prompts, ["reach", "reach", "grasp"]);
    let c: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(o.dir.join("attempt_01/step_1_reach/candidates.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(c["threshold"], 0.8);
    let rounds = c["rounds"].as_array().unwrap();
    assert_eq!(rounds.len(), 2);
    assert_eq!(rounds[0]["candidates"][0]["refused_by_judge"], true);
    assert_eq!(rounds[1]["candidates"][0]["refused_by_judge"], false);
    assert_ne!(
        rounds[0]["candidates"][0]["seed"], rounds[1]["candidates"][0]["seed"],
        "regenerated candidates have seeds of their own"
    );
    assert_eq!(critic.calls.len(), 3);
}

#[test]
fn after_its_rounds_a_refusing_critic_spends_the_attempt_and_the_reasoner_hears_every_reason() {
    // Everything scores 0: two rounds of regeneration, then a new attempt.
    let mut critic = FakeJudge::critic(&[], 0.8);
    let o = run_judged(Script::default(), false, 2, 2, Some(&mut critic));
    let s = &o.summary;
    assert!(!s.success);
    assert_eq!(s.executions, 0, "nothing the critic refused was executed");
    assert_eq!(s.attempts, 2);
    assert_eq!(
        s.videos_generated, 12,
        "3 rounds of 2 in each of 2 attempts"
    );
    let last = feedback_of(&o).last().cloned().unwrap();
    assert!(
        last.contains("refused before execution")
            && last.contains("video 1: the critic refused it: scored 0")
            && last.contains("video 2: the critic refused it"),
        "{last}"
    );
    assert!(
        s.history[0].reason.contains("video 2"),
        "{:?}",
        s.history[0]
    );
}

#[test]
fn a_critic_answer_that_does_not_fit_is_set_aside_and_the_verifier_ranks() {
    let mut critic = FakeJudge {
        short: true,
        ..FakeJudge::critic(&[0.1], 0.8)
    };
    let o = run_judged(Script::default(), false, 10, 2, Some(&mut critic));
    assert!(o.summary.success && o.summary.first_attempt_success);
    let journal = std::fs::read_to_string(o.dir.join("journal.jsonl")).unwrap();
    assert!(journal.contains("\"judge_failed\""), "{journal}");
    assert!(journal.contains("answered for 1 of 2 candidates"));
}

#[test]
fn when_every_candidate_is_refused_the_reasoner_hears_each_ones_findings() {
    let o = run_candidates(Script::default(), true, 1, 3);
    let feedback = feedback_of(&o);
    let first = &feedback[0];
    for k in 1..=3 {
        assert!(
            first.contains(&format!("video {k}: the verifier refused it")),
            "{first}"
        );
    }
}

fn run_ahead(verdicts: &[VerdictKind], track_executions: bool) -> Outcome {
    run_with(
        Script {
            verdicts: verdicts.iter().copied().collect(),
            track_executions,
            ..Default::default()
        },
        false,
        10,
        1,
        None,
        true,
        None,
    )
}

#[test]
fn generated_ahead_the_next_subtask_starts_from_the_predicted_frame() {
    let o = run_ahead(&[Continue, Continue], true);
    let s = &o.summary;
    assert!(s.success && s.first_attempt_success);
    assert_eq!(s.ahead_dropped, 0);
    let steps: Vec<bool> = s.history.iter().map(|h| h.from_ahead).collect();
    assert_eq!(steps, [false, true]);
    let script = o.script.lock().unwrap();
    // The grasp's video was asked for once, ahead, with a predicted start.
    assert_eq!(
        script.requests,
        [("reach".to_string(), false), ("grasp".to_string(), true)]
    );
    // Its prompt was written from the reach video's last frame, not the camera's.
    assert_eq!(
        script.prompted_from,
        [
            ("reach".to_string(), [200, 0, 0]),
            ("grasp".to_string(), [10, 20, 30])
        ]
    );
    let journal = std::fs::read_to_string(o.dir.join("journal.jsonl")).unwrap();
    assert!(journal.contains("\"ahead_used\""));
}

#[test]
fn videos_generated_ahead_are_dropped_when_the_step_is_not_done() {
    let o = run_ahead(&[Retry, Continue, Continue], true);
    let s = &o.summary;
    assert!(s.success);
    assert_eq!(s.ahead_dropped, 1);
    let script = o.script.lock().unwrap();
    // Reach (with grasp ahead), reach again (with grasp ahead), then the
    // second grasp ahead is used.
    let names: Vec<&str> = script.requests.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(names, ["reach", "grasp", "reach", "grasp"]);
    assert_eq!(
        s.history.iter().map(|h| h.from_ahead).collect::<Vec<_>>(),
        [false, false, true]
    );
}

#[test]
fn videos_generated_ahead_are_dropped_when_the_robot_is_elsewhere() {
    // The robot reports it never moved: the predicted start is wrong.
    let o = run_ahead(&[Continue, Continue], false);
    let s = &o.summary;
    assert!(s.success);
    assert_eq!(s.ahead_dropped, 1);
    assert!(s.history.iter().all(|h| !h.from_ahead));
    let script = o.script.lock().unwrap();
    assert_eq!(script.requests.len(), 3, "the grasp is generated again");
    assert!(!script.requests[2].1);
    let journal = std::fs::read_to_string(o.dir.join("journal.jsonl")).unwrap();
    assert!(journal.contains("from where it was predicted"), "{journal}");
}

/// Decides as scripted, and keeps what it was shown.
struct ScriptedOperator {
    decisions: VecDeque<Decision>,
    shown: Vec<PendingExecution>,
}

impl Operator for ScriptedOperator {
    fn decide(&mut self, pending: &PendingExecution) -> std::io::Result<Decision> {
        self.shown.push(pending.clone());
        Ok(self.decisions.pop_front().unwrap_or(Decision::Execute))
    }
}

fn operated(decisions: Vec<Decision>) -> (Outcome, ScriptedOperator) {
    let mut op = ScriptedOperator {
        decisions: decisions.into(),
        shown: Vec::new(),
    };
    let o = run_with(Script::default(), false, 10, 1, None, false, Some(&mut op));
    (o, op)
}

#[test]
fn the_operator_sees_each_step_before_it_runs_and_a_rejection_reaches_the_reasoner() {
    let (o, op) = operated(vec![
        Decision::Reject("too close to the table".into()),
        Decision::Execute,
        Decision::Execute,
    ]);
    assert!(o.summary.success);
    // Rejected: not executed, an attempt spent, the reason told to the reasoner.
    assert!(!o.summary.history[0].executed);
    assert!(o.summary.history[0]
        .reason
        .contains("too close to the table"));
    assert_eq!(o.summary.attempts, 2);
    assert_eq!(o.summary.executions, 2);
    let s = o.script.lock().unwrap();
    assert!(
        s.feedback
            .iter()
            .any(|f| f.contains("a person rejected") && f.contains("too close")),
        "{:?}",
        s.feedback
    );
    // What was shown: the step, its files, the motion's numbers.
    assert_eq!(op.shown.len(), 3);
    let p = &op.shown[0];
    assert_eq!((p.attempt, p.subtask.as_str()), (1, "reach"));
    assert!(p.folder.is_absolute() && p.folder.join("video.mp4").exists());
    assert!(p.folder.join("overlay.mp4").exists() && p.folder.join("verifier.json").exists());
    assert!(
        p.duration_s > 0.0 && p.fastest().is_some_and(|f| f.1 > 0.0 && f.1 <= 1.0),
        "{p:?}"
    );
    let journal = std::fs::read_to_string(o.dir.join("journal.jsonl")).unwrap();
    assert_eq!(journal.matches("\"event\":\"confirm\"").count(), 3);
}

#[test]
fn an_edited_prompt_is_imagined_at_the_next_attempt_and_abort_ends_the_run() {
    let (o, op) = operated(vec![
        Decision::EditPrompt("the arm reaches slowly from above".into()),
        Decision::Abort,
    ]);
    assert_eq!(op.shown.len(), 2);
    assert_eq!(op.shown[1].prompt, "the arm reaches slowly from above");
    assert_eq!(op.shown[1].attempt, 2);
    let prompt =
        std::fs::read_to_string(o.dir.join(&o.summary.history[1].folder).join("prompt.txt"))
            .unwrap();
    assert_eq!(prompt, "the arm reaches slowly from above");
    assert_eq!(o.summary.ending, Ending::Aborted);
    assert_eq!(o.summary.executions, 0, "nothing moved");
    assert!(!o.summary.success);
}

#[test]
fn a_trajectory_the_driver_refuses_costs_an_attempt_and_reaches_the_reasoner() {
    let o = run_script(
        Script {
            robot_fails_at: vec![(1, RobotFailure::Refused)],
            ..Default::default()
        },
        false,
        3,
    );
    assert!(o.summary.success, "{:?}", o.summary);
    assert_eq!(o.summary.attempts, 2);
    // Nothing moved at the refusal.
    assert_eq!(o.summary.executions, 2);
    assert!(!o.summary.history[0].executed);
    assert_eq!(o.summary.history[0].verdict, Retry);
    assert!(o.summary.history[0].reason.contains("refused"));
    assert_eq!(o.summary.robot_failure, None);
    let s = o.script.lock().unwrap();
    assert!(
        s.feedback.iter().any(|f| f.contains("the robot refused")),
        "{:?}",
        s.feedback
    );
}

#[test]
fn a_grasp_that_closed_on_nothing_ends_the_attempt_not_the_run() {
    let o = run_script(
        Script {
            grasp_misses_at: vec![1],
            ..Default::default()
        },
        false,
        3,
    );
    assert!(o.summary.success, "{:?}", o.summary);
    assert_eq!(o.summary.attempts, 2);
    // The robot moved at the missed grasp.
    assert!(o.summary.history[0].executed);
    assert_eq!(o.summary.history[0].verdict, Retry);
    assert!(
        o.summary.history[0].reason.contains("closed on nothing"),
        "{}",
        o.summary.history[0].reason
    );
    assert_eq!(o.summary.robot_failure, None);
    // What it executed is in the attempt's folder.
    let folder = o.dir.join(&o.summary.history[0].folder);
    assert!(folder.join("executed.json").exists());
}

#[test]
fn a_stalled_robot_ends_the_run_and_the_summary_says_it_stalled() {
    let o = run_script(
        Script {
            robot_fails_at: vec![(2, RobotFailure::Stalled)],
            ..Default::default()
        },
        false,
        3,
    );
    assert!(!o.summary.success);
    assert_eq!(o.summary.ending, pa_agent::Ending::Error);
    assert_eq!(o.summary.robot_failure, Some(RobotFailure::Stalled));
    assert!(o.summary.error.as_deref().unwrap().contains("Stalled"));
    let summary = std::fs::read_to_string(o.dir.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"robot_failure\": \"stalled\""),
        "{summary}"
    );
}
