//! `physical-agent eval`: the paper's statistics from its tables, and its two
//! experiments run on our own agent.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Result};
use clap::{Args, Subcommand};
use pa_eval::experiment::{
    break_even, compare_methods, list, parse_method, plot_critic_accuracy, plot_exp1, plot_exp2,
    published_curves, report_exp1, report_exp2, report_first_attempt, write_results, EpisodeResult,
    LatencyNote,
};
use pa_eval::plots;
use pa_eval::sweep::{Shard, ShardManifest, SweepConfig};

use crate::keypoints_args::KeypointArgs;
use crate::models_args::ModelArgs;
use crate::registry;
use crate::run_cmd::LatencyArgs;
use pa_episode::sweep::{run_sweep, Cell, SweepOptions};
use pa_record::RecordDetail;
use pa_report::RunPages;

/// The eval subcommands.
#[derive(Subcommand)]
pub enum EvalCommand {
    /// Recomputes the paper's ANOVAs, means and Table III from its published tables.
    Paper {
        /// Also write the numbers to DIR/paper.json.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Experiment 1: success per task and method over many episodes, one video each.
    Exp1(ExperimentArgs),
    /// Experiment 2: iterative trials (up to 10 attempts) per task and embodiment.
    Exp2(ExperimentArgs),
    /// Beyond the paper: K = 1 against K = 4 candidate videos per step, and
    /// generating ahead off and on, on the same seeds, with injected model
    /// latencies; writes comparison.json and report.md.
    FirstAttempt(ExperimentArgs),
    /// Merges the folders of an experiment's shards (`--shard I/N`) into
    /// one: results, report and plots as one unsharded run writes them.
    Merge {
        /// The merged experiment's folder.
        #[arg(long)]
        out: PathBuf,
        /// The shards' output folders.
        #[arg(required = true, value_name = "SHARD_DIR")]
        shards: Vec<PathBuf>,
    },
}

/// What an experiment runs.
#[derive(Args, Clone)]
pub struct ExperimentArgs {
    /// Comma-separated tasks (names, instructions or suites); by default
    /// the rlbench2 suite for exp1, the physical suite for exp2, and push
    /// cube, pick cube and lift ball for first-attempt.
    #[arg(long)]
    tasks: Option<String>,
    /// Comma-separated embodiments (shipped names or files); the UR3 pair by default.
    #[arg(long)]
    embodiments: Option<String>,
    /// Comma-separated camera views.
    #[arg(long, default_value = "third-person")]
    views: String,
    /// Episodes per task, embodiment, view and method (30 for exp1, 1 for exp2
    /// when not given).
    #[arg(long)]
    episodes: Option<usize>,
    /// Comma-separated methods: `single` (one attempt, as the paper scores
    /// each video) and `iterative` (up to 10 attempts), each optionally with
    /// its own world-model noise, e.g. `single@2`.
    #[arg(long)]
    methods: Option<String>,
    /// Imperfection of the imagined videos.
    #[arg(long, default_value_t = 1.0)]
    noise: f64,
    /// Output folder (episodes, results, report).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Runs one part of the experiment's episodes, I of N (from 0): on
    /// other machines or as a cluster's job array; `eval merge` puts the
    /// shards' folders together.
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Runs the experiment's shards as jobs of the Ray cluster whose
    /// dashboard is at URL (`http://HEAD:8265`), shows their progress and
    /// merges them into --out; --out and --data must be on storage every
    /// node sees, and this program at the same path on every node. Run
    /// again, it finds its jobs and resumes those that did not finish.
    #[arg(
        long,
        value_name = "URL",
        conflicts_with = "shard",
        requires = "shards"
    )]
    pub(crate) ray: Option<String>,
    /// How many shards (jobs) --ray cuts the experiment into.
    #[arg(long, value_name = "N", requires = "ray")]
    pub(crate) shards: Option<usize>,
    /// Custom resources each Ray job reserves, `NAME=AMOUNT,...`: the jobs
    /// go to the nodes that have them (a worker node started with
    /// `ray start --resources '{"NAME": 4}'`).
    #[arg(long, value_name = "NAME=AMOUNT,...", requires = "ray")]
    pub(crate) ray_resources: Option<String>,
    /// CPUs each Ray job reserves on its node.
    #[arg(long, value_name = "N", default_value_t = 1.0)]
    pub(crate) ray_cpus: f64,
    /// Folder of cached adapters.
    #[arg(long, env = "PHYSICAL_AGENT_DATA", default_value = "data")]
    pub(crate) data: PathBuf,
    /// Samples to collect when an adapter must be trained first.
    #[arg(long, default_value_t = 10_000)]
    adapter_samples: usize,
    /// Episodes in flight at once (by default one per CPU thread): more
    /// than the cores when episodes mostly wait, on hosted models or with
    /// injected latencies.
    #[arg(long, value_name = "N")]
    concurrency: Option<usize>,
    /// How much each episode's run folder keeps: `minimal` (no videos, no
    /// page; `physical-agent report DIR` builds one when wanted) or `full`
    /// (videos, overlays and every run's page, linked from index.html).
    #[arg(long, value_name = "full|minimal", default_value = "minimal")]
    record: RecordDetail,
    /// Waits that make the stand-ins as slow as real models and robots.
    #[command(flatten)]
    latency: LatencyArgs,
    /// How the adapter finds the robot's keypoints.
    #[command(flatten)]
    keypoints: KeypointArgs,
    /// The reasoner and world model (the embedded stand-ins by default):
    /// hosted ones are judged in the embedded world on the same seeds.
    #[command(flatten)]
    models: ModelArgs,
}

impl ExperimentArgs {
    /// Whether the index page builds every run's page: only when the runs
    /// kept their videos (a minimal record builds pages on demand).
    pub(crate) fn run_pages(&self) -> RunPages {
        match self.record {
            RecordDetail::Full => RunPages::BuildMissing,
            RecordDetail::Minimal => RunPages::LinkExisting,
        }
    }
}

/// Runs the eval subcommand.
pub fn run(command: EvalCommand) -> Result<()> {
    match command {
        EvalCommand::Paper { out } => {
            let stats = pa_eval::paper::recompute();
            print!("{}", stats.text());
            if let Some(dir) = out {
                std::fs::create_dir_all(&dir)?;
                std::fs::write(
                    dir.join("paper.json"),
                    serde_json::to_string_pretty(&stats)?,
                )?;
                plots::success_with_ci(
                    &dir.join("published_success_by_method"),
                    "Published success by method (Table I), mean over 13 tasks, 95% CI",
                    &stats.method_means,
                )?;
                let boxes: Vec<(String, Vec<f64>)> = pa_eval::published::TABLE_II
                    .iter()
                    .map(|(n, r)| (n.to_string(), r.to_vec()))
                    .collect();
                plots::success_boxes(
                    &dir.join("published_success_by_platform"),
                    "Published success by platform (Table II), per task",
                    &boxes,
                )?;
                plots::survival_curves(
                    &dir.join("published_survival"),
                    "Published: fraction of tasks unsolved after n attempts (Table III)",
                    &published_curves(),
                    10.0,
                )?;
                println!("numbers and plots written to {}", dir.display());
            }
            Ok(())
        }
        EvalCommand::Exp1(args) => experiment(args, Experiment::One),
        EvalCommand::Exp2(args) => experiment(args, Experiment::Two),
        EvalCommand::FirstAttempt(args) => experiment(args, Experiment::FirstAttempt),
        EvalCommand::Merge { out, shards } => {
            // The merged folder gets a manifest of its own: it must not be a shard's.
            if let Ok(o) = std::fs::canonicalize(&out) {
                if shards
                    .iter()
                    .any(|s| std::fs::canonicalize(s).is_ok_and(|s| s == o))
                {
                    bail!(
                        "--out {} is one of the shards: merge into a folder of its own",
                        out.display()
                    );
                }
            }
            let (config, results) = pa_eval::sweep::merge(&shards)?;
            std::fs::create_dir_all(&out)?;
            ShardManifest::new(&config, Shard::WHOLE, &config.grid()).write(&out)?;
            // Pages are not built for every run here: `report DIR` does.
            finish(&config, &out, &results, RunPages::LinkExisting, None)
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Experiment {
    One,
    Two,
    FirstAttempt,
}

fn experiment(args: ExperimentArgs, which: Experiment) -> Result<()> {
    let started = std::time::Instant::now();
    let tasks = match &args.tasks {
        Some(t) => {
            let mut tasks = Vec::new();
            for name in list(t) {
                for task in registry::tasks(&name)? {
                    if !tasks.contains(&task) {
                        tasks.push(task);
                    }
                }
            }
            tasks
        }
        None => match which {
            Experiment::One => pa_sim::Suite::Rlbench2.tasks(),
            Experiment::Two => pa_sim::Suite::Physical.tasks(),
            Experiment::FirstAttempt => {
                vec![
                    pa_sim::Task::PushCube,
                    pa_sim::Task::PickCube,
                    pa_sim::Task::LiftBall,
                ]
            }
        },
    };
    let methods = list(args.methods.as_deref().unwrap_or(match which {
        Experiment::One => "single,iterative",
        Experiment::Two => "iterative",
        Experiment::FirstAttempt => {
            "iterative,iterative+k4,iterative+k4+rehearsal,iterative+ahead,iterative+k4+rehearsal+ahead"
        }
    }));
    for m in &methods {
        parse_method(m)?;
    }
    if !(args.noise >= 0.0 && args.noise.is_finite()) {
        bail!("--noise must be a non-negative number, got {}", args.noise);
    }
    let latency = args.latency.resolve()?;
    let episodes = args.episodes.unwrap_or(match which {
        Experiment::One => 30,
        Experiment::Two => 1,
        Experiment::FirstAttempt => 10,
    });
    if args.concurrency == Some(0) {
        bail!("--concurrency must be at least 1");
    }
    if episodes == 0 || tasks.is_empty() || methods.is_empty() {
        bail!("nothing to run: give at least one task, method and episode");
    }
    let embodiments = match &args.embodiments {
        Some(e) => list(e),
        None => vec![pa_sim::ur3::NAME.to_string()],
    };
    // The (embodiment, view) cells in run order, as the adapters are kept.
    let cells: Vec<(String, String)> = embodiments
        .iter()
        .flat_map(|e| list(&args.views).into_iter().map(move |v| (e.clone(), v)))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    // Keys, prompt files and workflows are checked before any work starts.
    let models = args.models.resolve(&args.data)?;
    models.check(&pa_models::config::process_env)?;
    let vlm_critic = methods.iter().any(|m| {
        parse_method(m).is_ok_and(|m| m.critic == Some(pa_eval::experiment::CriticChoice::Vlm))
    });
    if vlm_critic && models.reasoner.provider == pa_models::ReasonerProvider::Oracle {
        bail!(pa_episode::EpisodeError::CriticNeedsReasoner);
    }
    let mut settings = BTreeMap::from([
        ("keypoints".to_string(), args.keypoints.keypoints.clone()),
        (
            "adapter_samples".to_string(),
            args.adapter_samples.to_string(),
        ),
    ]);
    // A pose model run at another size finds other keypoints (none given
    // adds nothing, so older folders still resume).
    if let Some(px) = args.keypoints.pose_imgsz {
        settings.insert("pose_imgsz".to_string(), px.to_string());
    }
    // Episodes judged with other models are other episodes (the stand-ins
    // add nothing, so older folders still resume).
    if models.reasoner.provider != pa_models::ReasonerProvider::Oracle
        || models.world_model.provider != pa_models::WorldModelProvider::Sim
    {
        settings.insert(
            "models".to_string(),
            serde_json::json!({"reasoner": models.reasoner, "world_model": models.world_model})
                .to_string(),
        );
    }
    let config = SweepConfig {
        experiment: match which {
            Experiment::One => "exp1",
            Experiment::Two => "exp2",
            Experiment::FirstAttempt => "first-attempt",
        }
        .into(),
        methods: methods.clone(),
        cells,
        tasks: tasks.iter().map(|t| t.id().to_string()).collect(),
        episodes,
        noise: args.noise,
        latency: LatencyNote {
            world_model_s: latency.world_model_s,
            reasoner_s: latency.reasoner_s,
            real_time: latency.real_time,
        },
        settings,
    };
    if args.shards == Some(0) {
        bail!("--shards must be at least 1");
    }
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let plan = config.shard(shard)?;
    // Refused before any adapter is trained.
    pa_eval::sweep::check_resume(&args.out, &config)?;
    if let Some(url) = &args.ray {
        if args.shards.is_none() {
            bail!("--ray needs --shards N: how many jobs to cut the experiment into");
        }
        crate::ray_cmd::check_cluster(&args, url)?;
    }
    let mut cells = BTreeMap::new();
    for (name, view) in &config.cells {
        let e = registry::embodiment(name)?;
        let cached = args
            .keypoints
            .adapter(&args.data, &e, view, args.adapter_samples)?;
        cells.insert(
            (name.clone(), view.clone()),
            Cell {
                embodiment: e,
                model: Arc::new(cached.model),
                adapter_path: cached.model_path,
                keypoints: cached.source,
            },
        );
    }
    // The adapters are trained (above) before any job starts, so that
    // shards never train the same one at once.
    if let (Some(url), Some(count)) = (&args.ray, args.shards) {
        return crate::ray_cmd::run_on_ray(&args, &config, url, count, started);
    }
    std::fs::create_dir_all(&args.out)?;
    ShardManifest::new(&config, shard, &plan).write(&args.out)?;
    // Off a terminal, a line per finished episode.
    let bar = crate::progress::Progress::new("episodes", plan.len() as u64, Duration::ZERO);
    let options = SweepOptions {
        in_flight: args.concurrency,
        record: args.record,
        models,
    };
    let results = run_sweep(&config, &plan, &cells, &args.out, &options, &|| bar.inc())?;
    bar.finish();
    if shard.count > 1 {
        println!(
            "shard {shard}: {} in {}; when every shard is done: physical-agent eval merge --out DIR SHARD_DIR...",
            crate::progress::episodes_in(results.len(), Some(started.elapsed())),
            args.out.display()
        );
        // A shard's job succeeds (so Ray does not run it again); the merge
        // exits 1 naming these.
        for line in pa_eval::experiment::error_lines(&results) {
            eprintln!("ended in an error: {line}");
        }
        return Ok(());
    }
    finish(
        &config,
        &args.out,
        &results,
        args.run_pages(),
        Some(started.elapsed()),
    )
}

/// Writes an experiment's results, plots, report and index page, and prints
/// the report: the same for an unsharded run and for merged shards.
pub(crate) fn finish(
    config: &SweepConfig,
    out: &std::path::Path,
    results: &[EpisodeResult],
    pages: RunPages,
    ran: Option<Duration>,
) -> Result<()> {
    write_results(out, results)?;
    let report = match config.experiment.as_str() {
        "exp1" => {
            plot_exp1(out, results)?;
            std::fs::write(
                out.join("statistics.json"),
                serde_json::to_string_pretty(&pa_eval::experiment::exp1_statistics(results))?,
            )?;
            report_exp1(results, &|id| {
                pa_sim::Task::find(id).map(|t| t.info().short.to_string())
            })
        }
        "exp2" => {
            plot_exp2(out, results)?;
            std::fs::write(
                out.join("statistics.json"),
                serde_json::to_string_pretty(&pa_eval::experiment::exp2_statistics(results))?,
            )?;
            report_exp2(results)
        }
        "first-attempt" => {
            let comparison =
                compare_methods(&config.methods, results, config.latency.world_model_s);
            std::fs::write(
                out.join("comparison.json"),
                serde_json::to_string_pretty(&comparison)?,
            )?;
            plot_critic_accuracy(out, &comparison)?;
            if let Some(b) = break_even(&comparison) {
                std::fs::write(
                    out.join("break_even.json"),
                    serde_json::to_string_pretty(&b)?,
                )?;
            }
            report_first_attempt(&comparison, config.latency)
        }
        other => bail!("{}: unknown experiment \"{other}\"", out.display()),
    };
    std::fs::write(out.join("report.md"), &report)?;
    pa_report::write_eval_report(out, &crate::registry::skeleton, pages)?;
    print!("{report}");
    println!(
        "{}; results in {}",
        crate::progress::episodes_in(results.len(), ran),
        out.display()
    );
    let errors = pa_eval::experiment::error_lines(results);
    if !errors.is_empty() {
        bail!(
            "{} of {} episodes ended in an error (left out of the rates; the report lists them):\n  {}",
            errors.len(),
            results.len(),
            errors.join("\n  ")
        );
    }
    Ok(())
}
