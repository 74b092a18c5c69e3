//! `physical-agent eval`: the paper's statistics from its tables, and its two
//! experiments run on our own agent.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Result};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use pa_eval::experiment::{
    compare_methods, list, parse_method, plot_exp1, plot_exp2, published_curves, report_exp1,
    report_exp2, report_first_attempt, write_results, EpisodeResult, LatencyNote,
};
use pa_eval::plots;
use rayon::prelude::*;

use crate::keypoints_args::KeypointArgs;
use crate::registry;
use crate::run_cmd::LatencyArgs;
use pa_episode::{run_episode, Episode};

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
    out: PathBuf,
    /// Folder of cached adapters.
    #[arg(long, env = "PHYSICAL_AGENT_DATA", default_value = "data")]
    data: PathBuf,
    /// Samples to collect when an adapter must be trained first.
    #[arg(long, default_value_t = 10_000)]
    adapter_samples: usize,
    /// Waits that make the stand-ins as slow as real models and robots.
    #[command(flatten)]
    latency: LatencyArgs,
    /// How the adapter finds the robot's keypoints.
    #[command(flatten)]
    keypoints: KeypointArgs,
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
    if episodes == 0 || tasks.is_empty() || methods.is_empty() {
        bail!("nothing to run: give at least one task, method and episode");
    }
    let mut models = BTreeMap::new();
    let embodiments = match &args.embodiments {
        Some(e) => list(e),
        None => vec![pa_sim::ur3::NAME.to_string()],
    };
    for name in embodiments {
        let e = registry::embodiment(&name)?;
        for view in list(&args.views) {
            let cached = args
                .keypoints
                .adapter(&args.data, &e, &view, args.adapter_samples)?;
            models.insert(
                (name.clone(), view.clone()),
                (
                    e.clone(),
                    Arc::new(cached.model),
                    cached.model_path,
                    cached.source,
                ),
            );
        }
    }
    let mut plan = Vec::new();
    for method in &methods {
        for (name, view) in models.keys() {
            for task in &tasks {
                for k in 0..episodes {
                    plan.push((
                        method.clone(),
                        name.clone(),
                        view.clone(),
                        *task,
                        k as u64 + 1,
                    ));
                }
            }
        }
    }
    let done_dir = args.out.join("episodes");
    std::fs::create_dir_all(&done_dir)?;
    let bar = ProgressBar::new(plan.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message("episodes");
    let results: Vec<Result<EpisodeResult>> = plan
        .par_iter()
        .map(|(method, name, view, task, seed)| {
            let key = format!("{method}__{name}__{view}__{}__{seed}", task.id());
            let done = done_dir.join(format!("{key}.json"));
            if let Ok(text) = std::fs::read_to_string(&done) {
                if let Ok(r) = serde_json::from_str::<EpisodeResult>(&text) {
                    bar.inc(1);
                    return Ok(r);
                }
            }
            let (e, model, adapter_path, keypoints) = &models[&(name.clone(), view.clone())];
            let m = parse_method(method)?;
            let episode = Episode {
                task: *task,
                requested: task.id().into(),
                seed: *seed,
                noise: m.noise.unwrap_or(args.noise),
                max_attempts: m.max_attempts,
                speed_scale: 1.0,
                view: view.clone(),
                adapter_path: adapter_path.clone(),
                models: Default::default(),
                cancel: Default::default(),
                candidates: m.candidates,
                rehearse: m.rehearse,
                generate_ahead: m.ahead,
                latency,
                robot: Default::default(),
                keypoints: keypoints.clone(),
            };
            let runs = args.out.join("runs").join(method).join(name).join(view);
            let (s, dir) = run_episode(&episode, e, (**model).clone(), &runs, None)?;
            let r = EpisodeResult {
                method: method.clone(),
                task: s.task,
                embodiment: s.embodiment,
                view: view.clone(),
                seed: *seed,
                success: s.success,
                attempts: s.attempts,
                first_attempt_success: s.first_attempt_success,
                executions: s.executions,
                wasted_executions: s
                    .history
                    .iter()
                    .filter(|h| h.executed && h.verdict != pa_core::VerdictKind::Continue)
                    .count(),
                ahead_dropped: s.ahead_dropped,
                wall_time_s: s.wall_time_s,
                run_dir: dir,
            };
            // Written last and whole: a stopped run resumes from here.
            let tmp = done.with_extension("partial");
            std::fs::write(&tmp, serde_json::to_string_pretty(&r)?)?;
            std::fs::rename(&tmp, &done)?;
            bar.inc(1);
            Ok(r)
        })
        .collect();
    bar.finish();
    let results: Vec<EpisodeResult> = results.into_iter().collect::<Result<_>>()?;
    write_results(&args.out, &results)?;
    let report = match which {
        Experiment::One => {
            plot_exp1(&args.out, &results)?;
            report_exp1(&results, &|id| {
                pa_sim::Task::find(id).map(|t| t.info().short.to_string())
            })
        }
        Experiment::Two => {
            plot_exp2(&args.out, &results)?;
            report_exp2(&results)
        }
        Experiment::FirstAttempt => {
            let comparison = compare_methods(&methods, &results);
            std::fs::write(
                args.out.join("comparison.json"),
                serde_json::to_string_pretty(&comparison)?,
            )?;
            report_first_attempt(
                &comparison,
                LatencyNote {
                    world_model_s: latency.world_model_s,
                    reasoner_s: latency.reasoner_s,
                    real_time: latency.real_time,
                },
            )
        }
    };
    std::fs::write(args.out.join("report.md"), &report)?;
    pa_report::write_eval_report(&args.out, &crate::registry::skeleton)?;
    print!("{report}");
    let wall = started.elapsed().as_secs_f64();
    println!(
        "{} episodes in {:.1} s ({:.2} episodes/s); results in {}",
        results.len(),
        wall,
        results.len() as f64 / wall,
        args.out.display()
    );
    Ok(())
}
