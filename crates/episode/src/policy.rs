//! Another policy on the same tasks: an openpi policy server acting in the
//! embedded world, with the agent's seeds, success checks, verifier and
//! run record, so the two are compared in one world. Each step sends the
//! camera frame, the joints and the instruction, and executes the action
//! chunk that comes back (absolute joint targets, one per control period);
//! the episode ends when the task is done or the chunks run out.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use pa_agent::{JointModel, LimitsVerifier, RunRecord, RunSummary};
use pa_core::{Embodiment, Evidence, Robot, Trajectory, Verdict, VerdictKind, Verifier};
use pa_policy::{Array, Field, PolicyClient};
use pa_record::{Ending, RecordDetail, RunConfig, StepRecord, StepTrajectory};
use pa_sim::render::RenderOptions;
use pa_sim::robot::lock;
use pa_sim::{SimRobot, Task};

use crate::EpisodeError;

/// One episode of a policy.
#[derive(Clone, Debug)]
pub struct PolicyEpisode {
    /// The task.
    pub task: Task,
    /// Seed of the scene.
    pub seed: u64,
    /// Camera view the policy sees.
    pub view: String,
    /// The server, `ws://HOST:PORT`.
    pub address: String,
    /// Most action chunks per episode.
    pub max_chunks: usize,
    /// Seconds between two actions of a chunk.
    pub control_period_s: f64,
    /// Longest wait for the server, seconds.
    pub timeout_s: f64,
    /// How much the run folder keeps.
    pub record: RecordDetail,
}

impl PolicyEpisode {
    /// An episode of `task` at `seed` with the server at `address`: by
    /// default 20 chunks at most, 10 actions a second and 30 s for an
    /// answer, each settable in the address's query
    /// (`ws://HOST:PORT?chunks=40&period_s=0.05&timeout_s=10`).
    pub fn new(
        task: Task,
        seed: u64,
        view: &str,
        address: &str,
        record: RecordDetail,
    ) -> Result<Self, EpisodeError> {
        let (server, query) = address.split_once('?').unwrap_or((address, ""));
        let mut episode = Self {
            task,
            seed,
            view: view.to_string(),
            address: server.to_string(),
            max_chunks: 20,
            control_period_s: 0.1,
            timeout_s: 30.0,
            record,
        };
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let bad = || EpisodeError::PolicyOption(pair.to_string());
            let (key, value) = pair.split_once('=').ok_or_else(bad)?;
            let number: f64 = value
                .parse()
                .ok()
                .filter(|v: &f64| *v > 0.0 && v.is_finite())
                .ok_or_else(bad)?;
            match key {
                "chunks" => episode.max_chunks = number as usize,
                "period_s" => episode.control_period_s = number,
                "timeout_s" => episode.timeout_s = number,
                _ => return Err(bad()),
            }
        }
        Ok(episode)
    }
}

/// Runs `episode` on embodiment `e`, writing its run folder under `out`.
pub fn run_policy_episode(
    episode: &PolicyEpisode,
    e: &Embodiment,
    out: &Path,
) -> Result<(RunSummary, PathBuf), EpisodeError> {
    let started = Instant::now();
    let task = episode.task;
    let camera = e
        .camera_for(&episode.view)
        .map_err(EpisodeError::Camera)?
        .clone();
    let world = pa_sim::shared_world(e.clone(), task, episode.seed);
    let instruction = lock(&world)
        .map(|w| task.instruction_in(&w.snapshot()))
        .unwrap_or_else(|_| task.instruction().to_string());
    lock(&world)?.settle(30);
    // The policy sees the scene as a camera does: no keypoint markers.
    let mut robot = SimRobot::new(
        world.clone(),
        camera.clone(),
        RenderOptions { markers: false },
    );
    if episode.record == RecordDetail::Full {
        robot = robot.filming(pa_sim::imagination::VIDEO_FPS);
    }
    let mut client =
        PolicyClient::connect(&episode.address, Duration::from_secs_f64(episode.timeout_s))?;
    let verifier = LimitsVerifier::new(JointModel::of(e), 1.0);
    let limits = e.joint_limits();
    let mut record = RunRecord::create(out, task.id())?.with_detail(episode.record);
    record.write_config(&RunConfig {
        format_version: pa_record::FORMAT_VERSION,
        task: task.id().to_string(),
        instruction: instruction.clone(),
        requested: task.id().to_string(),
        seed: episode.seed,
        noise: 0.0,
        max_attempts: 1,
        speed_scale: 1.0,
        embodiment: e.name.clone(),
        joints: e.joint_names(),
        view: episode.view.clone(),
        camera: serde_json::to_value(&camera)?,
        reasoner: format!("policy server {}", episode.address),
        world_model: "none (a policy acts directly)".into(),
        models: serde_json::json!({"policy": episode.address, "metadata": format!("{}", client.metadata())}),
        candidates: 1,
        candidate_judge: "none".into(),
        generate_ahead: false,
        latency: Default::default(),
        robot: robot.name(),
        adapter: PathBuf::new(),
        keypoint_detector: "none".into(),
        record: episode.record,
    })?;
    let done = || {
        lock(&world)
            .map(|w| task.success(&w.snapshot()))
            .unwrap_or(false)
    };
    let mut history = Vec::new();
    let mut error = None;
    let mut error_stage = None;
    let mut success = false;
    for chunk in 1..=episode.max_chunks {
        let t0 = Instant::now();
        let folder = format!("attempt_01/step_{chunk}_chunk");
        let outcome = step(
            episode,
            &limits,
            &mut robot,
            &mut client,
            &verifier,
            &instruction,
            &mut record,
            &folder,
        );
        let (verdict, executed) = match outcome {
            Ok(()) => {
                success = done();
                let verdict = if success {
                    Verdict::new(
                        VerdictKind::Continue,
                        "the task is done (the simulator's check)",
                    )
                } else {
                    Verdict::new(VerdictKind::Retry, "the task is not done yet")
                };
                (verdict, true)
            }
            Err(StepError::Before(why)) => {
                error = Some(format!("chunk {chunk}: {why}"));
                error_stage = Some(pa_record::ErrorStage::Policy);
                (Verdict::new(VerdictKind::Abort, why), false)
            }
            Err(StepError::After(e)) => {
                error = Some(format!("chunk {chunk}: {e}"));
                error_stage = Some(pa_record::ErrorStage::Execution);
                (Verdict::new(VerdictKind::Abort, e.clone()), true)
            }
        };
        record.write_verdict(&folder, &verdict)?;
        record.event(
            "policy_chunk",
            serde_json::json!({"chunk": chunk, "executed": executed, "verdict": verdict}),
        )?;
        history.push(StepRecord {
            attempt: 1,
            subtask: format!("chunk {chunk}"),
            verdict: verdict.kind,
            reason: verdict.reason.clone(),
            executed,
            folder,
            wall_time_s: t0.elapsed().as_secs_f64(),
            started_s: (t0 - started).as_secs_f64(),
            stage_times_s: Vec::new(),
            from_ahead: false,
        });
        if success || error.is_some() {
            break;
        }
    }
    let executions = history.iter().filter(|h| h.executed).count();
    let summary = RunSummary {
        task: task.id().to_string(),
        instruction,
        embodiment: e.name.clone(),
        seed: episode.seed,
        success,
        attempts: 1,
        first_attempt_success: success,
        executions,
        ending: match (&error, success) {
            (_, true) => Ending::PlanCompleted,
            (Some(_), false) => Ending::Error,
            (None, false) => Ending::OutOfAttempts,
        },
        error,
        error_stage,
        robot_failure: None,
        history,
        wall_time_s: started.elapsed().as_secs_f64(),
        ahead_dropped: 0,
        videos_generated: 0,
    };
    record.write_summary(&summary)?;
    Ok((summary, record.dir().to_path_buf()))
}

enum StepError {
    /// Nothing moved: the server failed, or the verifier refused the chunk.
    Before(String),
    /// The robot moved and failed (or its record could not be written).
    After(String),
}

/// One chunk: observe, ask, check, execute, record.
/// How far past a limit a float32 round trip can put a target.
const FLOAT32_SLACK: f64 = 1e-5;

#[allow(clippy::too_many_arguments)]
fn step(
    episode: &PolicyEpisode,
    robot_limits: &[pa_core::JointLimits],
    robot: &mut SimRobot,
    client: &mut PolicyClient,
    verifier: &LimitsVerifier,
    instruction: &str,
    record: &mut RunRecord,
    folder: &str,
) -> Result<(), StepError> {
    let before_moving = |e: &dyn std::fmt::Display| StepError::Before(e.to_string());
    let failed = |e: &dyn std::fmt::Display| StepError::After(e.to_string());
    let before = robot.observe().map_err(|e| before_moving(&e))?;
    record
        .write_png(&format!("{folder}/before.png"), &before.image)
        .map_err(|e| before_moving(&e))?;
    let image = &before.image;
    let state: Vec<f32> = before.joints.positions.iter().map(|q| *q as f32).collect();
    let actions = client
        .infer(&[
            (
                "observation/image",
                Field::Array(Array::U8 {
                    data: image.rgb.clone(),
                    shape: vec![image.height as usize, image.width as usize, 3],
                }),
            ),
            (
                "observation/state",
                Field::Array(Array::F32 {
                    shape: vec![state.len()],
                    data: state,
                }),
            ),
            ("prompt", Field::Text(instruction.to_string())),
        ])
        .map_err(|e| before_moving(&e))?;
    let joints = before.joints.positions.len();
    if let Some(row) = actions.iter().find(|a| a.len() != joints) {
        return Err(StepError::Before(format!(
            "the policy answered actions of {} joints; the robot has {joints}",
            row.len()
        )));
    }
    // From where the robot stands, one action per control period. A target
    // past a limit by no more than float32 rounding (a gripper sent back
    // its fully open width) is that limit; beyond, the verifier refuses it.
    let limits = robot_limits;
    let mut positions = vec![before.joints.positions.clone()];
    positions.extend(actions.into_iter().map(|row| {
        row.into_iter()
            .zip(limits)
            .map(|(q, l)| {
                if q > l.upper && q - l.upper < FLOAT32_SLACK {
                    l.upper
                } else if q < l.lower && l.lower - q < FLOAT32_SLACK {
                    l.lower
                } else {
                    q
                }
            })
            .collect()
    }));
    let trajectory = Trajectory {
        joint_names: before.joints.names.clone(),
        times_s: (0..positions.len())
            .map(|k| k as f64 * episode.control_period_s)
            .collect(),
        positions,
    };
    let report = verifier.check(
        &trajectory,
        &Evidence {
            keypoints_px: &[],
            frame_size_px: [image.width, image.height],
            fps: 1.0 / episode.control_period_s,
        },
    );
    let keep = |r: Result<(), pa_record::RecordError>| r.map_err(|e| failed(&e));
    let keep_before = |r: Result<(), pa_record::RecordError>| r.map_err(|e| before_moving(&e));
    keep_before(record.write_verifier(folder, &report))?;
    keep_before(record.write_trajectory(
        folder,
        &StepTrajectory {
            regressed: trajectory.clone(),
            conditioned: trajectory.clone(),
            conditioning: vec!["the policy's action chunk, as sent".into()],
        },
    ))?;
    if !report.accepted {
        return Err(StepError::Before(format!(
            "the verifier refused the policy's actions: {}",
            report.findings.join("; ")
        )));
    }
    let execution = robot.execute(&trajectory).map_err(|e| failed(&e))?;
    keep(record.write_executed(folder, &execution))?;
    if let Some(film) = robot.take_execution_video() {
        keep(record.write_video(
            &format!("{folder}/{}", pa_record::files::step::EXECUTED_VIDEO),
            &film,
        ))?;
    }
    let after = robot.observe().map_err(|e| failed(&e))?;
    keep(record.write_png(&format!("{folder}/after.png"), &after.image))
}
