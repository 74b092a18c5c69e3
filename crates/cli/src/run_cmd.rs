//! `physical-agent run`: one task in the embedded world, end to end.

use std::path::PathBuf;

use std::io::IsTerminal;

use anyhow::{bail, Result};
use clap::Args;
use pa_adapter::cache::CachedAdapter;
use pa_agent::RunSummary;
use pa_core::Cancel;
pub use pa_episode::Latency;
use pa_episode::{run_episode, CriticChoice, Episode};
use pa_record::RecordDetail;
use pa_sim::Task;

use crate::keypoints_args::KeypointArgs;
use crate::models_args::ModelArgs;
use crate::registry;
use crate::robot_args::RobotArgs;

/// Arguments of `run`.
#[derive(Args)]
pub struct RunArgs {
    /// The instruction, or a task id (see `physical-agent tasks`).
    #[arg(long)]
    task: String,
    /// How much the run folder keeps: `full` (the videos, their keypoint
    /// overlays and the report page) or `minimal` (no videos; `physical-agent
    /// report DIR` builds the page later).
    #[arg(long, value_name = "full|minimal", default_value = "full")]
    record: RecordDetail,
    /// Refine each frame's joints by reprojection: the adapter's joints moved
    /// until the robot's keypoints, seen through the calibrated camera, land
    /// where they were detected (not in the paper's pipeline; helps arms
    /// whose joint errors add up along a long chain).
    #[arg(long)]
    refine_joints: bool,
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
    /// Fraction of the joint speed and acceleration limits to use (1 in
    /// the simulator, 0.25 on a real robot unless given).
    #[arg(long)]
    speed_scale: Option<f64>,
    /// The robot and the camera view.
    #[command(flatten)]
    scene: registry::EmbodimentArgs,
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
    /// Rank candidates by rehearsing each in a clone of the simulated world
    /// (simulation only; with --candidates 2 or more).
    #[arg(long, conflicts_with = "critic")]
    rehearse: bool,
    /// Judge candidates by a video critic, which refuses those it scores
    /// under --critic-threshold and has new ones made from a prompt with
    /// its reasons: `vlm` (the configured reasoner watches them) or, in the
    /// embedded world, `standin@P` (right with probability P).
    #[arg(long, value_name = "vlm|standin@P")]
    critic: Option<CriticChoice>,
    /// The critic's score (0 to 100) a candidate needs.
    #[arg(
        long,
        value_name = "SCORE",
        default_value_t = 80.0,
        requires = "critic"
    )]
    critic_threshold: f64,
    /// Rounds of new candidates when the critic refused them all, before
    /// the attempt is spent.
    #[arg(long, value_name = "N", default_value_t = 2, requires = "critic")]
    regeneration_rounds: usize,
    /// Generate the next subtask's videos while the robot executes and the
    /// reasoner judges the current one.
    #[arg(long)]
    generate_ahead: bool,
    /// Waits that make the stand-ins as slow as real models and robots.
    #[command(flatten)]
    latency: LatencyArgs,
    /// Also write the run as a Rerun recording (needs `--features rerun`).
    #[arg(long, value_name = "FILE.rrd")]
    rerun: Option<PathBuf>,
    /// Which robot executes.
    #[command(flatten)]
    robot: RobotArgs,
    /// Stop before each execution, show what is about to happen and ask:
    /// execute, reject with a reason, write a new video prompt, or abort.
    /// The default on a real robot (not in a dry run).
    #[arg(long, conflicts_with = "no_confirm")]
    confirm: bool,
    /// Execute whatever the verifier accepts, without asking (on a real
    /// robot, where asking is the default).
    #[arg(long)]
    no_confirm: bool,
    /// Where the adapter finds the robot's keypoints in the videos.
    #[command(flatten)]
    keypoints: KeypointArgs,
}

/// Runs the task and prints the run folder's path last.
pub fn run(args: RunArgs) -> Result<()> {
    if !(args.noise >= 0.0 && args.noise.is_finite()) {
        bail!("--noise must be a non-negative number, got {}", args.noise);
    }
    let robot = args.robot.resolve(&args.scene.view)?;
    let speed_scale = args
        .speed_scale
        .unwrap_or_else(|| robot.default_speed_scale());
    if !(speed_scale > 0.0 && speed_scale <= 1.0) {
        bail!("--speed-scale must be in (0, 1], got {speed_scale}");
    }
    if args.max_attempts == 0 {
        bail!("--max-attempts must be at least 1");
    }
    if !(0.0..=100.0).contains(&args.critic_threshold) {
        bail!(
            "--critic-threshold is a score from 0 to 100, got {}",
            args.critic_threshold
        );
    }
    let latency = args.latency.resolve()?;
    // A source this build lacks, or that names nothing, is refused first.
    args.keypoints.choice()?;
    if args.rerun.is_some() && !cfg!(feature = "rerun") {
        bail!("--rerun needs a build with Rerun: cargo run --release --features rerun -- run ...");
    }
    let tasks = registry::tasks(&args.task)?;
    if tasks.len() > 1 && robot.is_real() {
        bail!(
            "a real robot runs one task at a time; give a task, not the suite \"{}\"",
            args.task
        );
    }
    if tasks.len() > 1 && args.rerun.is_some() {
        bail!(
            "--rerun records one task; give a task, not the suite \"{}\"",
            args.task
        );
    }
    let e = registry::embodiment(&args.scene.embodiment)?;
    robot.preflight(&e)?;
    let confirm = args.confirm || (robot.is_real() && !robot.dry_run() && !args.no_confirm);
    if confirm && !args.confirm && !std::io::stdin().is_terminal() {
        bail!(
            "a real robot's run asks before each execution, and standard input is not a terminal: run it in a terminal, give --confirm to answer on standard input, or --no-confirm to execute whatever the verifier accepts"
        );
    }
    // Keys, prompt files and workflows are checked before any work starts.
    let models = args.models.resolve(&args.data)?;
    models.check(&pa_models::config::process_env)?;
    if args.critic == Some(CriticChoice::Vlm)
        && models.reasoner.provider == pa_models::ReasonerProvider::Oracle
    {
        bail!(pa_episode::EpisodeError::CriticNeedsReasoner);
    }
    let cancel = stop_on_ctrl_c();
    let CachedAdapter {
        model,
        model_path: adapter_path,
        source: keypoints,
    } = args
        .keypoints
        .adapter(&args.data, &e, &args.scene.view, args.adapter_samples)?;
    let mut outcomes = Vec::new();
    for task in &tasks {
        if cancel.is_cancelled() {
            break;
        }
        let episode = Episode {
            task: *task,
            requested: args.task.clone(),
            seed: args.seed,
            noise: args.noise,
            max_attempts: args.max_attempts,
            speed_scale,
            view: args.scene.view.clone(),
            adapter_path: adapter_path.clone(),
            models: models.clone(),
            cancel: cancel.clone(),
            candidates: args.candidates as usize,
            rehearse: args.rehearse,
            critic: args.critic,
            critic_threshold: args.critic_threshold / 100.0,
            regeneration_rounds: args.regeneration_rounds,
            generate_ahead: args.generate_ahead,
            latency,
            robot: robot.clone(),
            keypoints: keypoints.clone(),
            record: args.record,
            refine_joints: args.refine_joints,
        };
        eprintln!(
            "running \"{}\" (seed {}) ...",
            task.instruction(),
            args.seed
        );
        let mut operator = confirm.then(|| {
            crate::confirm::TerminalOperator::new(
                std::io::BufReader::new(std::io::stdin()),
                std::io::stderr(),
            )
        });
        let (summary, dir) = run_episode(
            &episode,
            &e,
            model.clone(),
            &args.out,
            operator.as_mut().map(|o| o as &mut dyn pa_agent::Operator),
        )?;
        print_summary(*task, &summary);
        #[cfg(feature = "rerun")]
        if let Some(rrd) = &args.rerun {
            crate::rerun_export::write(&dir, &e, rrd)?;
            println!(
                "rerun recording: {} (open with `rerun {}`)",
                rrd.display(),
                rrd.display()
            );
        }
        match args.record {
            RecordDetail::Full => println!("report: {}", dir.join("report.html").display()),
            RecordDetail::Minimal => println!(
                "run folder: {} (its page: physical-agent report {})",
                dir.display(),
                dir.display()
            ),
        }
        outcomes.push((*task, summary, dir));
    }
    if outcomes.len() > 1 {
        println!(
            "\n{:<24} {:<8} {:>8} {:>10}",
            "task", "result", "attempts", "executions"
        );
        for (task, s, _) in &outcomes {
            println!(
                "{:<24} {:<8} {:>8} {:>10}",
                task.id(),
                if s.success { "success" } else { "failure" },
                s.attempts,
                s.executions
            );
        }
        let done = outcomes.iter().filter(|(_, s, _)| s.success).count();
        println!("{done} of {} tasks succeeded", outcomes.len());
    }
    // The run folder last (of the last task), for scripts.
    if let Some((_, _, dir)) = outcomes.last() {
        println!("{}", dir.display());
    }
    // A run that an error ended (a robot that stopped answering, a refused
    // trajectory) is not a task failure: the exit status says so.
    let errors: Vec<String> = outcomes
        .iter()
        .filter_map(|(task, s, _)| s.error.as_ref().map(|e| format!("{}: {e}", task.id())))
        .collect();
    if !errors.is_empty() {
        bail!(
            "the run ended with an error; what was recorded is in the run folder\n{}",
            errors.join("\n")
        );
    }
    // Stopped by the user (Ctrl-C): not a finished run either.
    if outcomes
        .iter()
        .any(|(_, s, _)| s.ending == pa_agent::Ending::Cancelled)
    {
        bail!("the run was stopped by the user; what was recorded is in the run folder");
    }
    Ok(())
}

fn print_summary(task: Task, summary: &RunSummary) {
    for s in &summary.history {
        println!(
            "attempt {:>2}  {:<36} {:<8} {}",
            s.attempt,
            s.subtask,
            s.verdict.as_str(),
            s.reason
        );
    }
    if let Some(err) = &summary.error {
        println!("ended by an error: {err}");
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
}

/// The flags that make the stand-ins as slow as real models and robots,
/// shared by `run` and the experiments.
#[derive(Args, Clone, Debug)]
pub struct LatencyArgs {
    /// Seconds each video generation takes at least, as with a real API.
    #[arg(long, default_value_t = 0.0)]
    world_model_latency: f64,
    /// Seconds each reasoner call takes at least, as with a real API.
    #[arg(long, default_value_t = 0.0)]
    reasoner_latency: f64,
    /// Let the simulated robot take as long as a real one: each execution
    /// lasts its trajectory's duration in wall time.
    #[arg(long)]
    real_time: bool,
}

impl LatencyArgs {
    /// The waits, or an error naming a flag that is not a non-negative
    /// number of seconds.
    pub fn resolve(&self) -> Result<Latency> {
        for (flag, value) in [
            ("--world-model-latency", self.world_model_latency),
            ("--reasoner-latency", self.reasoner_latency),
        ] {
            if !(value >= 0.0 && value.is_finite()) {
                bail!("{flag} must be a non-negative number of seconds, got {value}");
            }
        }
        Ok(Latency {
            world_model_s: self.world_model_latency,
            reasoner_s: self.reasoner_latency,
            real_time: self.real_time,
        })
    }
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
