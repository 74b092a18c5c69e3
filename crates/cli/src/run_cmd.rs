//! `physical-agent run`: one task in the embedded world, end to end.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use pa_adapter::AdapterModel;
use pa_agent::RunSummary;
use pa_agent::{
    run_task, ConditioningSettings, LoopSettings, RunContext, RunRecord, SafetyVerifier, Stages,
};
use pa_core::{Cancel, Embodiment, Reasoner, WorldModel};
use pa_models::ModelsConfig;
use pa_sim::render::RenderOptions;
use pa_sim::robot::lock;
use pa_sim::{DemoNoise, ImaginationWorldModel, OracleReasoner, SimRobot, Task};

use crate::models_args::ModelArgs;
use crate::{adapter_cmd, registry};

/// Arguments of `run`.
#[derive(Args)]
pub struct RunArgs {
    /// The instruction, or a task id (see `physical-agent tasks`).
    #[arg(long)]
    task: String,
    /// Seed of the scene and of the imagined videos.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder under which the run folder is created.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// Imperfection of the imagined videos (0 = perfect demonstrations).
    #[arg(long, default_value_t = 1.0)]
    noise: f64,
    /// Most attempts at the task.
    #[arg(long, default_value_t = 10)]
    max_attempts: usize,
    /// Fraction of the joint speed and acceleration limits to use.
    #[arg(long, default_value_t = 1.0)]
    speed_scale: f64,
    /// Embodiment.
    #[arg(long, default_value = pa_sim::ur3::NAME)]
    embodiment: String,
    /// Camera view.
    #[arg(long, default_value = "third-person")]
    view: String,
    /// Folder of cached adapters and their data.
    #[arg(long, env = "PHYSICAL_AGENT_DATA", default_value = "data")]
    data: PathBuf,
    /// Samples to collect when the adapter must be trained first.
    #[arg(long, default_value_t = 10_000)]
    adapter_samples: usize,
    /// Which models plan, judge and imagine.
    #[command(flatten)]
    models: ModelArgs,
    /// Candidate videos generated per step (concurrently); the best one the
    /// verifier accepts is executed.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
    candidates: u32,
    /// Seconds each video generation takes at least, as with a real API.
    #[arg(long, default_value_t = 0.0)]
    world_model_latency: f64,
    /// Rank candidates by rehearsing each in a clone of the simulated world
    /// (simulation only; with --candidates 2 or more).
    #[arg(long)]
    rehearse: bool,
    /// Also write the run as a Rerun recording (needs `--features rerun`).
    #[arg(long, value_name = "FILE.rrd")]
    rerun: Option<PathBuf>,
}

/// Runs the task and prints the run folder's path last.
pub fn run(args: RunArgs) -> Result<()> {
    if !(args.noise >= 0.0 && args.noise.is_finite()) {
        bail!("--noise must be a non-negative number, got {}", args.noise);
    }
    if !(args.speed_scale > 0.0 && args.speed_scale <= 1.0) {
        bail!("--speed-scale must be in (0, 1], got {}", args.speed_scale);
    }
    if args.max_attempts == 0 {
        bail!("--max-attempts must be at least 1");
    }
    if !(args.world_model_latency >= 0.0 && args.world_model_latency.is_finite()) {
        bail!("--world-model-latency must be a non-negative number of seconds");
    }
    if args.rerun.is_some() && !cfg!(feature = "rerun") {
        bail!("--rerun needs a build with Rerun: cargo run --release --features rerun -- run ...");
    }
    let task = registry::task(&args.task)?;
    let e = registry::embodiment(&args.embodiment)?;
    // Keys, prompt files and workflows are checked before any work starts.
    let models = args.models.resolve(&args.data)?;
    models
        .check(&pa_models::config::process_env)
        .map_err(|e| anyhow::anyhow!(e))?;
    let cancel = stop_on_ctrl_c();
    let model = adapter_cmd::cached_model(&args.data, &e, &args.view, args.adapter_samples)?;
    let episode = Episode {
        task,
        requested: args.task.clone(),
        seed: args.seed,
        noise: args.noise,
        max_attempts: args.max_attempts,
        speed_scale: args.speed_scale,
        view: args.view.clone(),
        adapter_path: adapter_cmd::cache_dir(&args.data, &e, &args.view).join("model.json"),
        models,
        cancel,
        candidates: args.candidates as usize,
        world_model_latency_s: args.world_model_latency,
        rehearse: args.rehearse,
    };
    eprintln!(
        "running \"{}\" (seed {}) ...",
        task.instruction(),
        args.seed
    );
    let (summary, dir) = run_episode(&episode, &e, model, &args.out)?;
    for s in &summary.history {
        println!(
            "attempt {:>2}  {:<36} {:<8} {}",
            s.attempt,
            s.subtask,
            s.verdict.as_str(),
            s.reason
        );
    }
    println!(
        "{}: {} after {} attempt(s), {} execution(s), {:.1} s",
        task.id(),
        match (summary.ending, summary.success) {
            (pa_agent::Ending::Cancelled, _) => "stopped by the user",
            (_, true) => "success",
            (_, false) => "failure",
        },
        summary.attempts,
        summary.executions,
        summary.wall_time_s
    );
    #[cfg(feature = "rerun")]
    if let Some(rrd) = &args.rerun {
        crate::rerun_export::write(&dir, &e, rrd)?;
        println!(
            "rerun recording: {} (open with `rerun {}`)",
            rrd.display(),
            rrd.display()
        );
    }
    println!("report: {}", dir.join("report.html").display());
    println!("{}", dir.display());
    Ok(())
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
    /// Seconds each video generation takes at least.
    pub world_model_latency_s: f64,
    /// Rank candidates by rehearsal in the simulator.
    pub rehearse: bool,
}

/// A stop flag set by the first Ctrl-C (the run ends after the current
/// stage, cancelling remote generations); a second Ctrl-C quits at once.
fn stop_on_ctrl_c() -> Cancel {
    let cancel = Cancel::new();
    let flag = cancel.clone();
    let installed = ctrlc::set_handler(move || {
        if flag.is_cancelled() {
            eprintln!("\nquitting");
            std::process::exit(130);
        }
        eprintln!("\nstopping after the current stage (Ctrl-C again to quit now)");
        flag.cancel();
    });
    if let Err(e) = installed {
        tracing::warn!("Ctrl-C will not stop the run cleanly: {e}");
    }
    cancel
}

/// Runs `episode` with the stand-in models and the simulated robot, writing
/// its run folder under `out`. Returns the summary and the folder.
pub fn run_episode(
    episode: &Episode,
    e: &Embodiment,
    model: AdapterModel,
    out: &Path,
) -> Result<(RunSummary, PathBuf)> {
    let task = episode.task;
    let camera = e
        .camera(&episode.view)
        .with_context(|| format!("{} has no \"{}\" camera", e.name, episode.view))?
        .clone();
    let adapter = pa_adapter::KeypointAdapter::new(e, pa_adapter::marker_detector(e), model)?;
    let world = pa_sim::shared_world(e.clone(), task, episode.seed);
    lock(&world)?.settle(30);
    let mut robot = SimRobot::new(world.clone(), camera.clone(), RenderOptions::default());
    let env = pa_models::config::process_env;
    let models = &episode.models;
    let mut reasoner: Box<dyn Reasoner> = match models
        .build_reasoner(e, &episode.cancel, &env)
        .map_err(anyhow::Error::msg)?
    {
        Some(vlm) => Box::new(vlm),
        None => Box::new(OracleReasoner::new(world.clone())),
    };
    let mut world_model: Box<dyn WorldModel> = match models
        .build_world_model(&episode.cancel, &env)
        .map_err(anyhow::Error::msg)?
    {
        Some(remote) => Box::new(remote),
        None => Box::new(ImaginationWorldModel::new(
            world.clone(),
            camera.clone(),
            DemoNoise {
                level: episode.noise,
            },
        )),
    };
    if episode.world_model_latency_s > 0.0 {
        world_model = Box::new(pa_agent::WithLatency::new(
            world_model,
            episode.world_model_latency_s,
            episode.cancel.clone(),
        ));
    }
    let mut rehearsal = episode
        .rehearse
        .then(|| pa_sim::Rehearsal::new(world.clone(), task));
    let verifier =
        SafetyVerifier::new(e, episode.speed_scale).with_workspace(registry::sim_workspace());
    let settings = LoopSettings {
        max_attempts: episode.max_attempts,
        seed: episode.seed,
        conditioning: ConditioningSettings {
            speed_scale: episode.speed_scale,
            ..Default::default()
        },
        cancel: episode.cancel.clone(),
        candidates: episode.candidates,
    };
    let mut record = RunRecord::create(out, task.id())?;
    record.write_json(
        "config.json",
        &serde_json::json!({
            "task": task.id(),
            "instruction": task.instruction(),
            "requested": episode.requested,
            "seed": episode.seed,
            "noise": episode.noise,
            "max_attempts": episode.max_attempts,
            "speed_scale": episode.speed_scale,
            "embodiment": e.name,
            "view": episode.view,
            "camera": camera,
            "reasoner": reasoner.name(),
            "world_model": world_model.name(),
            "models": models,
            "candidates": episode.candidates,
            "candidate_judge": if episode.rehearse { "rehearsal in the simulator" } else { "verifier" },
            "world_model_latency_s": episode.world_model_latency_s,
            "robot": "simulated",
            "adapter": episode.adapter_path,
        }),
    )?;
    let success_world = world.clone();
    let success = move || {
        lock(&success_world)
            .map(|w| task.success(&w.snapshot()))
            .unwrap_or(false)
    };
    let summary = run_task(
        Stages {
            reasoner: reasoner.as_mut(),
            world_model: world_model.as_mut(),
            adapter: &adapter,
            verifier: &verifier,
            robot: &mut robot,
            candidate_judge: rehearsal
                .as_mut()
                .map(|r| r as &mut dyn pa_core::CandidateJudge),
        },
        &settings,
        RunContext {
            task: task.id().to_string(),
            embodiment: e,
            success_check: Some(&success),
        },
        task.instruction(),
        &mut record,
    )?;
    let skeleton = e.skeleton_edges();
    if let Err(err) = pa_report::write_run_report(record.dir(), Some(&skeleton)) {
        tracing::warn!("the run's report page could not be written: {err}");
    }
    Ok((summary, record.dir().to_path_buf()))
}
