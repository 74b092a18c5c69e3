//! An episode: its description, and the stages assembled from it.

use std::path::{Path, PathBuf};

use pa_adapter::source::KeypointSource;
use pa_adapter::{AdapterError, AdapterModel};
use pa_agent::{
    run_task, ConditioningSettings, LoopSettings, Operator, RecordError, RunContext, RunRecord,
    RunSummary, SafetyVerifier, Stages,
};
use pa_core::{Cancel, CandidateJudge, Embodiment, Reasoner, Robot, WorldModel};
use pa_eval::experiment::CriticChoice;
use pa_models::ModelsConfig;
use pa_record::{Latency, RecordDetail, RunConfig};
use pa_robots::RobotError;
use pa_sim::render::RenderOptions;
use pa_sim::robot::lock;
use pa_sim::{DemoNoise, ImaginationWorldModel, OracleReasoner, SimRobot, StandInCritic, Task};

use crate::robot::{loop_robot, RobotChoice};

/// Why an episode could not run (a run the loop ended with an error still
/// returns its summary, which says why).
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The embodiment has no such camera view.
    #[error("{0}")]
    Camera(String),
    /// The keypoint source could not be opened.
    #[error(transparent)]
    Keypoints(#[from] AdapterError),
    /// A stage could not be set up (the adapter, the simulated world).
    #[error(transparent)]
    Stage(#[from] pa_core::Error),
    /// The reasoner or world model named could not be built.
    #[error(transparent)]
    Models(#[from] pa_models::config::ConfigError),
    /// The oracle judges the simulated scene, which a remote world model
    /// on a real robot does not imagine in.
    #[error("the oracle reasoner judges the simulated scene; on a real robot with a remote world model, give a real reasoner (--reasoner)")]
    OracleOffScene,
    /// The robot's driver could not connect.
    #[error("connecting to the robot ({address}): {source}")]
    Connect {
        /// The driver's address.
        address: String,
        /// What the driver said.
        source: RobotError,
    },
    /// The policy server could not be asked.
    #[error(transparent)]
    Policy(#[from] pa_policy::PolicyError),
    /// A policy address's option that is not known or not a positive number.
    #[error(
        "policy option \"{0}\": known are chunks, period_s and timeout_s, each a positive number"
    )]
    PolicyOption(String),
    /// A VLM critic was asked for without a VLM to ask.
    #[error("the VLM critic asks the configured reasoner, and the oracle has no eyes: give a real reasoner (--reasoner), or in the embedded world the stand-in (--critic standin@P)")]
    CriticNeedsReasoner,
    /// The run folder could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The configuration could not be put in the record.
    #[error("writing config.json: {0}")]
    Json(#[from] serde_json::Error),
}

/// One run of a task in the embedded world.
#[derive(Clone, Debug)]
pub struct Episode {
    /// The task.
    pub task: Task,
    /// How the user named it.
    pub requested: String,
    /// Seed of the scene and the videos.
    pub seed: u64,
    /// Imperfection of the imagined videos.
    pub noise: f64,
    /// Most attempts.
    pub max_attempts: usize,
    /// Fraction of the speed and acceleration limits.
    pub speed_scale: f64,
    /// Camera view.
    pub view: String,
    /// Where the adapter model was read from, for the record.
    pub adapter_path: PathBuf,
    /// The reasoner and world model (the oracle and the imagination by default).
    pub models: ModelsConfig,
    /// Stops the run when set.
    pub cancel: Cancel,
    /// Candidate videos per step.
    pub candidates: usize,
    /// Rank candidates by rehearsal in the simulator.
    pub rehearse: bool,
    /// Judge candidates by a critic, which refuses those under
    /// `critic_threshold` (instead of rehearsal).
    pub critic: Option<CriticChoice>,
    /// The score (0 to 1) a critic's candidate needs.
    pub critic_threshold: f64,
    /// New candidates made when a critic refused them all, before the
    /// attempt is spent.
    pub regeneration_rounds: usize,
    /// Generate the next subtask's videos during execution and judging.
    pub generate_ahead: bool,
    /// Waits injected to make the stand-ins as slow as real models and robots.
    pub latency: Latency,
    /// The robot that executes (the simulated one unless chosen).
    pub robot: RobotChoice,
    /// Where the adapter's keypoints come from (markers drawn or not).
    pub keypoints: KeypointSource,
    /// How much the run folder keeps (without videos, no report page either).
    pub record: RecordDetail,
    /// Each frame's joints refined by reprojection through the view's
    /// camera ([`pa_adapter::refine`]).
    pub refine_joints: bool,
}

/// Runs `episode` on embodiment `e` with the adapter `model`, writing its
/// run folder (and report page) under `out`; `operator`, when given,
/// confirms each execution. Returns the summary and the folder (with its
/// `report.html` when the record is full).
pub fn run_episode(
    episode: &Episode,
    e: &Embodiment,
    model: AdapterModel,
    out: &Path,
    operator: Option<&mut dyn Operator>,
) -> Result<(RunSummary, PathBuf), EpisodeError> {
    let task = episode.task;
    let camera = e
        .camera_for(&episode.view)
        .map_err(EpisodeError::Camera)?
        .clone();
    let detector = episode.keypoints.detector(e)?;
    let render_options = RenderOptions {
        markers: episode.keypoints.markers_drawn(),
    };
    let mut detector_name = detector.describe();
    let mut adapter = pa_adapter::KeypointAdapter::with_detector(e, detector, model)?;
    if episode.refine_joints {
        let refiner = pa_adapter::refine::JointRefiner::new(e, &episode.view)
            .map_err(EpisodeError::Camera)?;
        adapter = adapter.refined_by(refiner);
        detector_name.push_str("; joints refined by reprojection");
    }
    let world = pa_sim::shared_world(e.clone(), task, episode.seed);
    // The instruction names what the scene's variation chose (which drawer).
    let instruction = pa_sim::robot::lock(&world)
        .map(|w| task.instruction_in(&w.snapshot()))
        .unwrap_or_else(|_| task.instruction().to_string());
    lock(&world)?.settle(30);
    let mut sim = SimRobot::new(world.clone(), camera.clone(), render_options);
    if episode.record == RecordDetail::Full {
        // What the camera saw while executing: the dataset export's frames.
        sim = sim.filming(pa_sim::imagination::VIDEO_FPS);
    }
    let mut sim_robot: Box<dyn Robot> = Box::new(sim);
    let latency = episode.latency;
    if latency.real_time && !episode.robot.is_real() {
        sim_robot = Box::new(pa_agent::RealTime::new(sim_robot, episode.cancel.clone()));
    }
    let env = pa_models::config::process_env;
    let models = &episode.models;
    let remote_reasoner = models
        .build_reasoner(e, &episode.cancel, &env)
        .map_err(EpisodeError::Models)?;
    let embedded_reasoner = remote_reasoner.is_none();
    let mut reasoner: Box<dyn Reasoner> = match remote_reasoner {
        Some(vlm) => Box::new(vlm),
        None => Box::new(OracleReasoner::new(world.clone())),
    };
    let remote_world_model = models
        .build_world_model(&episode.cancel, &env)
        .map_err(EpisodeError::Models)?;
    let embedded_world_model = remote_world_model.is_none();
    if episode.robot.is_real() && !embedded_world_model && embedded_reasoner {
        return Err(EpisodeError::OracleOffScene);
    }
    let mut world_model: Box<dyn WorldModel> = match remote_world_model {
        Some(remote) => Box::new(remote),
        None => Box::new(
            ImaginationWorldModel::new(
                world.clone(),
                camera.clone(),
                DemoNoise {
                    level: episode.noise,
                },
            )
            .with_render_options(render_options),
        ),
    };
    if latency.world_model_s > 0.0 {
        world_model = Box::new(pa_agent::WithLatency::new(
            world_model,
            latency.world_model_s,
            episode.cancel.clone(),
        ));
    }
    if latency.reasoner_s > 0.0 {
        reasoner = Box::new(pa_agent::ReasonerWithLatency::new(
            reasoner,
            latency.reasoner_s,
            episode.cancel.clone(),
        ));
    }
    let mut robot = loop_robot(
        &episode.robot,
        e,
        sim_robot,
        embedded_world_model,
        episode.speed_scale,
        &episode.cancel,
    )?;
    let mut judge: Option<Box<dyn CandidateJudge>> = match (episode.rehearse, episode.critic) {
        (true, _) => Some(Box::new(pa_sim::Rehearsal::new(world.clone(), task))),
        (false, None) => None,
        (false, Some(CriticChoice::StandIn { accuracy })) => Some(Box::new(StandInCritic::new(
            world.clone(),
            task,
            accuracy,
            episode.critic_threshold,
            episode.seed,
        ))),
        (false, Some(CriticChoice::Vlm)) => Some(Box::new(
            models
                .build_critic(e, &episode.cancel, &env, episode.critic_threshold)?
                .ok_or(EpisodeError::CriticNeedsReasoner)?,
        )),
    };
    let verifier = SafetyVerifier::new(e, episode.speed_scale)
        .with_workspace(pa_sim::scene::workspace())
        .with_camera(camera.clone());
    let settings = LoopSettings {
        max_attempts: episode.max_attempts,
        seed: episode.seed,
        conditioning: ConditioningSettings {
            speed_scale: episode.speed_scale,
            ..Default::default()
        },
        cancel: episode.cancel.clone(),
        candidates: episode.candidates,
        generate_ahead: episode.generate_ahead,
        regeneration_rounds: episode.regeneration_rounds,
    };
    let mut record = RunRecord::create(out, task.id())?.with_detail(episode.record);
    record.write_config(&RunConfig {
        format_version: pa_record::FORMAT_VERSION,
        task: task.id().to_string(),
        instruction: instruction.clone(),
        requested: episode.requested.clone(),
        seed: episode.seed,
        noise: episode.noise,
        max_attempts: episode.max_attempts,
        speed_scale: episode.speed_scale,
        embodiment: e.name.clone(),
        joints: e.joint_names(),
        view: episode.view.clone(),
        camera: serde_json::to_value(&camera)?,
        reasoner: reasoner.name(),
        world_model: world_model.name(),
        models: serde_json::to_value(models)?,
        candidates: episode.candidates,
        candidate_judge: judge
            .as_ref()
            .map_or_else(|| "verifier".to_string(), |j| j.name()),
        generate_ahead: episode.generate_ahead,
        latency,
        robot: robot.name(),
        adapter: episode.adapter_path.clone(),
        keypoint_detector: detector_name,
        record: episode.record,
    })?;
    let success_world = world.clone();
    let success = move || {
        lock(&success_world)
            .map(|w| task.success(&w.snapshot()))
            .unwrap_or(false)
    };
    // The simulated world knows whether the task succeeded while it is the
    // scene (alone, or as a real robot's twin); a real robot seen only
    // through its camera has only the reasoner's word.
    let sim_tracks = !episode.robot.is_real() || embedded_world_model;
    let summary = run_task(
        Stages {
            reasoner: reasoner.as_mut(),
            world_model: world_model.as_mut(),
            adapter: &adapter,
            verifier: &verifier,
            robot: robot.as_mut(),
            candidate_judge: judge
                .as_mut()
                .map(|j| j.as_mut() as &mut dyn CandidateJudge),
            operator: operator.map(|o| o as &mut dyn Operator),
        },
        &settings,
        RunContext {
            task: task.id().to_string(),
            embodiment: e,
            success_check: sim_tracks.then_some(&success as &dyn Fn() -> bool),
        },
        &instruction,
        &mut record,
    )?;
    if episode.record == RecordDetail::Full {
        let skeleton = e.skeleton_edges();
        if let Err(err) = pa_report::write_run_report(record.dir(), Some(&skeleton)) {
            tracing::warn!("the run's report page could not be written: {err}");
        }
    }
    Ok((summary, record.dir().to_path_buf()))
}
