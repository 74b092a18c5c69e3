//! The paper's two experiments and the first-attempt comparison as data:
//! what one episode's outcome is (`results.json`, `results.csv`), the
//! method grammar, and the reports, plots and comparisons made from a set
//! of outcomes. Running the episodes is the caller's (it needs the
//! simulator and the agent); everything computed from them is here.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::paper::TrialSummary;
use crate::plots;
use crate::stats::SurvivalStep;
use crate::stats::{mean_t_interval, one_way_anova, wilson};

/// Why an experiment's outputs could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A method name that does not parse.
    #[error("{0}")]
    Method(String),
    /// Writing results.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What happened.
        source: std::io::Error,
    },
    /// A plot.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
}

type Result<T> = std::result::Result<T, ExperimentError>;

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|source| ExperimentError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Injected model waits the first-attempt report states.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LatencyNote {
    /// Seconds each video generation takes at least.
    pub world_model_s: f64,
    /// Seconds each reasoner call takes at least.
    pub reasoner_s: f64,
    /// Whether the robot moved in real time.
    pub real_time: bool,
}

/// One episode's outcome, as `results.json` and `results.csv` hold it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Method name.
    pub method: String,
    /// Task id.
    pub task: String,
    /// Embodiment.
    pub embodiment: String,
    /// View.
    pub view: String,
    /// Seed.
    pub seed: u64,
    /// Whether the task succeeded.
    pub success: bool,
    /// Attempts used.
    pub attempts: usize,
    /// Success in the first attempt.
    pub first_attempt_success: bool,
    /// Trajectories executed.
    pub executions: usize,
    /// Executions whose step was not judged done.
    #[serde(default)]
    pub wasted_executions: usize,
    /// Batches of videos generated ahead and not used.
    #[serde(default)]
    pub ahead_dropped: usize,
    /// Wall time, seconds.
    pub wall_time_s: f64,
    /// The episode's run folder.
    pub run_dir: PathBuf,
}

/// A method: an attempt budget, optionally candidates per step, rehearsal,
/// generating ahead and its own world-model noise (`single`, `iterative`,
/// `iterative+k4+rehearsal+ahead`, `single@2`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Method {
    /// Most attempts per episode.
    pub max_attempts: usize,
    /// Its own world-model noise, when given (`@NOISE`).
    pub noise: Option<f64>,
    /// Candidate videos per step (`+kN`).
    pub candidates: usize,
    /// Candidates ranked by rehearsal (`+rehearsal`).
    pub rehearse: bool,
    /// Next step's videos generated ahead (`+ahead`).
    pub ahead: bool,
}

/// Parses a method name (`single`, `iterative+k4+rehearsal`, `single@2`).
pub fn parse_method(name: &str) -> Result<Method> {
    let (base, noise) = match name.split_once('@') {
        Some((b, n)) => {
            let level: f64 = n
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| {
                    ExperimentError::Method(format!(
                        "method \"{name}\": noise \"{n}\" is not a non-negative number"
                    ))
                })?;
            (b, Some(level))
        }
        None => (name, None),
    };
    let mut parts = base.split('+');
    let base = parts.next().unwrap_or("");
    let (mut candidates, mut rehearse, mut ahead) = (1, false, false);
    for modifier in parts {
        match modifier.strip_prefix('k') {
            Some(k) => {
                candidates = k.parse().ok().filter(|k| *k >= 1).ok_or_else(|| {
                    ExperimentError::Method(format!(
                        "method \"{name}\": \"+k{k}\" needs a whole number of candidates, at least 1"
                    ))
                })?
            }
            None if modifier == "rehearsal" => rehearse = true,
            None if modifier == "ahead" => ahead = true,
            None => {
                return Err(ExperimentError::Method(format!(
                "method \"{name}\": unknown modifier \"+{modifier}\" (known: +kN, +rehearsal, +ahead)"
            )))
            }
        }
    }
    let max_attempts = match base {
        "single" => 1,
        "iterative" => 10,
        other => {
            return Err(ExperimentError::Method(format!("unknown method \"{other}\"; known: single, iterative (each optionally +kCANDIDATES, +rehearsal, +ahead and @NOISE)")))
        }
    };
    Ok(Method {
        max_attempts,
        noise,
        candidates,
        rehearse,
        ahead,
    })
}

/// The items of a comma-separated list, trimmed, empty ones dropped.
pub fn list(text: &str) -> Vec<String> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect()
}

/// Writes `results.json` and `results.csv` into `out`.
pub fn write_results(out: &Path, results: &[EpisodeResult]) -> Result<()> {
    let json = serde_json::to_string_pretty(results).unwrap_or_else(|_| "[]".into());
    write_file(&out.join("results.json"), &json)?;
    let mut csv = String::from(
        "method,task,embodiment,view,seed,success,attempts,first_attempt_success,executions,wall_time_s,run_dir\n",
    );
    for r in results {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{:.3},{}",
            r.method,
            r.task,
            r.embodiment,
            r.view,
            r.seed,
            r.success,
            r.attempts,
            r.first_attempt_success,
            r.executions,
            r.wall_time_s,
            r.run_dir.display()
        );
    }
    write_file(&out.join("results.csv"), &csv)?;
    Ok(())
}

/// Groups results by (method, embodiment, view) and then task, in order.
pub fn grouped(
    results: &[EpisodeResult],
) -> BTreeMap<(String, String, String), BTreeMap<String, Vec<&EpisodeResult>>> {
    let mut g: BTreeMap<_, BTreeMap<_, Vec<_>>> = BTreeMap::new();
    for r in results {
        g.entry((r.method.clone(), r.embodiment.clone(), r.view.clone()))
            .or_default()
            .entry(r.task.clone())
            .or_default()
            .push(r);
    }
    g
}

/// Experiment 1's report (Markdown): success per task beside the paper's.
///
/// `short_name` gives a task id's short name as the paper's table has it
/// (`push box`), to set the published row beside ours.
pub fn report_exp1(
    results: &[EpisodeResult],
    short_name: &dyn Fn(&str) -> Option<String>,
) -> String {
    let mut s = String::from("# Experiment 1: success per task\n\n");
    s.push_str("Our runs (success rate with 95% Wilson interval):\n\n");
    let groups = grouped(results);
    let tasks: Vec<String> = groups
        .values()
        .flat_map(|t| t.keys().cloned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let _ = writeln!(
        s,
        "| method | embodiment | view | {} | mean over tasks (95% t CI) |",
        tasks.join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|{}---|", "---|".repeat(tasks.len()));
    let mut rates_by_method: Vec<Vec<f64>> = Vec::new();
    for ((method, e, view), by_task) in &groups {
        let mut cells = Vec::new();
        let mut rates = Vec::new();
        for t in &tasks {
            match by_task.get(t) {
                Some(eps) => {
                    let k = eps.iter().filter(|r| r.success).count();
                    let w = wilson(k, eps.len(), 0.95).expect("episodes > 0");
                    rates.push(100.0 * w.estimate);
                    cells.push(format!(
                        "{:.0}% [{:.0}, {:.0}]",
                        100.0 * w.estimate,
                        100.0 * w.lower,
                        100.0 * w.upper
                    ));
                }
                None => cells.push("-".into()),
            }
        }
        let mean = match mean_t_interval(&rates, 0.95) {
            // A t interval on rates can pass 0 or 100; show it within them.
            Some(i) => format!(
                "{:.1}% [{:.1}, {:.1}]",
                i.estimate,
                i.lower.max(0.0),
                i.upper.min(100.0)
            ),
            None => format!(
                "{:.1}%",
                rates.iter().sum::<f64>() / rates.len().max(1) as f64
            ),
        };
        let _ = writeln!(
            s,
            "| {method} | {e} | {view} | {} | {mean} |",
            cells.join(" | ")
        );
        rates_by_method.push(rates);
    }
    // The paper's rows for the same tasks, matched by the paper's short names.
    let columns: Vec<Option<usize>> = tasks
        .iter()
        .map(|t| {
            let short = short_name(t)?;
            crate::published::RLBENCH2_TASKS
                .iter()
                .position(|c| *c == short)
        })
        .collect();
    if columns.iter().any(Option::is_some) {
        for (platform, rates) in crate::published::TABLE_II {
            let cells: Vec<String> = columns
                .iter()
                .map(|c| c.map_or("-".into(), |i| format!("{:.0}%", rates[i])))
                .collect();
            let _ = writeln!(
                s,
                "| paper: PhysicalAgent | {platform} | - | {} | - |",
                cells.join(" | ")
            );
        }
    }
    match one_way_anova(&rates_by_method) {
        Some(a) => {
            let _ = writeln!(
                s,
                "\nOne-way ANOVA of per-task success by configuration: F({}, {}) = {:.2}, p = {:.4}\n",
                a.df_between, a.df_within, a.f, a.p
            );
        }
        None => s.push_str(
            "\n(ANOVA needs two configurations or more, with more tasks than configurations.)\n\n",
        ),
    }
    s.push_str("Published rows (Table I of the paper, RLBench2 tasks; not re-run here):\n\n");
    let _ = writeln!(
        s,
        "| method | {} |",
        crate::published::RLBENCH2_TASKS.join(" | ")
    );
    let _ = writeln!(s, "|---|{}", "---|".repeat(13));
    for (name, row) in crate::published::TABLE_I {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.0}%")).collect();
        let _ = writeln!(s, "| {name} (published) | {} |", cells.join(" | "));
    }
    s
}

/// Experiment 2's report (Markdown): iterative trials and attempts.
pub fn report_exp2(results: &[EpisodeResult]) -> String {
    let mut s = String::from("# Experiment 2: iterative trials\n\n");
    for ((method, e, view), by_task) in grouped(results) {
        let _ = writeln!(s, "## {method}, {e}, {view}\n");
        s.push_str("| task | episodes | result (attempt of success per episode, F = failed) |\n|---|---|---|\n");
        let mut all = Vec::new();
        let budget = by_task
            .values()
            .flatten()
            .map(|r| r.attempts)
            .max()
            .unwrap_or(10)
            .max(10) as u32;
        for (task, eps) in &by_task {
            let cells: Vec<String> = eps
                .iter()
                .map(|r| {
                    if r.success {
                        format!("S {}", r.attempts)
                    } else {
                        "F".into()
                    }
                })
                .collect();
            let _ = writeln!(s, "| {task} | {} | {} |", eps.len(), cells.join(", "));
            all.extend(eps.iter().map(|r| r.success.then_some(r.attempts as u32)));
        }
        let t = TrialSummary::from_attempts(&e, &all, budget);
        let _ = writeln!(
            s,
            "\nFinal success {}/{}; first-attempt success {}/{}; mean attempts over successes {:.2}\n",
            t.successes, t.tasks, t.first_attempt_successes, t.tasks, t.mean_attempts_over_successes
        );
        s.push_str("Fraction still unsolved after n attempts (Kaplan-Meier, 95% band):\n\n| n | at risk | solved | unsolved | band |\n|---|---|---|---|---|\n");
        for k in &t.survival {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.2} | [{:.2}, {:.2}] |",
                k.time, k.at_risk, k.events, k.survival, k.lower, k.upper
            );
        }
        s.push('\n');
    }
    s.push_str("Published (Table III of the paper, physical trials, not re-run here):\n\n");
    for t in crate::paper::recompute().trials {
        let _ = writeln!(
            s,
            "- {}: final success {}/{}, first-attempt {}/{}, mean attempts over successes {:.2}",
            t.platform,
            t.successes,
            t.tasks,
            t.first_attempt_successes,
            t.tasks,
            t.mean_attempts_over_successes
        );
    }
    s
}

/// The paper's Table III curves, labelled as published.
pub fn published_curves() -> Vec<(String, Vec<SurvivalStep>)> {
    crate::paper::recompute()
        .trials
        .into_iter()
        .map(|t| (format!("{} (published)", t.platform), t.survival))
        .collect()
}

/// Per configuration, per-task success rates in percent.
pub fn rates(results: &[EpisodeResult]) -> Vec<((String, String, String), Vec<f64>)> {
    grouped(results)
        .into_iter()
        .map(|(key, by_task)| {
            let r = by_task
                .values()
                .map(|eps| {
                    100.0 * eps.iter().filter(|r| r.success).count() as f64 / eps.len() as f64
                })
                .collect();
            (key, r)
        })
        .collect()
}

/// Experiment 1's plots: success by configuration and by platform.
pub fn plot_exp1(out: &Path, results: &[EpisodeResult]) -> Result<()> {
    let per_config = rates(results);
    let bars: Vec<(String, crate::stats::Interval)> = per_config
        .iter()
        .map(|((m, e, v), r)| {
            let mean = r.iter().sum::<f64>() / r.len().max(1) as f64;
            let i = mean_t_interval(r, 0.95).unwrap_or(crate::stats::Interval {
                estimate: mean,
                lower: mean,
                upper: mean,
            });
            (format!("{m}, {e}, {v}"), i)
        })
        .collect();
    plots::success_with_ci(
        &out.join("success_by_method"),
        "Success by configuration, mean over tasks, 95% CI",
        &bars,
    )?;
    let mut by_platform: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for ((_, e, v), r) in per_config {
        by_platform
            .entry(format!("{e}, {v}"))
            .or_default()
            .extend(r);
    }
    let boxes: Vec<(String, Vec<f64>)> = by_platform.into_iter().collect();
    plots::success_boxes(
        &out.join("success_by_platform"),
        "Success per task by platform",
        &boxes,
    )?;
    Ok(())
}

/// Experiment 2's plot: survival curves beside the published ones.
pub fn plot_exp2(out: &Path, results: &[EpisodeResult]) -> Result<()> {
    let mut curves = Vec::new();
    for ((method, e, view), by_task) in grouped(results) {
        let attempts: Vec<Option<u32>> = by_task
            .values()
            .flatten()
            .map(|r| r.success.then_some(r.attempts as u32))
            .collect();
        let t = TrialSummary::from_attempts(&e, &attempts, 10);
        curves.push((format!("{e}, {view} ({method})"), t.survival));
    }
    curves.extend(published_curves());
    plots::survival_curves(
        &out.join("survival"),
        "Fraction of tasks unsolved after n attempts",
        &curves,
        10.0,
    )?;
    Ok(())
}

/// One method's numbers in the first-attempt comparison.
#[derive(Clone, Debug, Serialize)]
pub struct MethodComparison {
    /// Method name.
    pub method: String,
    /// Candidate videos per step.
    pub candidates: usize,
    /// Whether the next subtask's videos were generated ahead.
    pub generate_ahead: bool,
    /// Episodes run.
    pub episodes: usize,
    /// Fraction that succeeded in their first attempt, with a 95% Wilson interval.
    pub first_attempt_success: [f64; 3],
    /// Fraction that succeeded at all, with a 95% Wilson interval.
    pub final_success: [f64; 3],
    /// Mean attempts per episode.
    pub mean_attempts: f64,
    /// Executions whose step was not judged done, in all.
    pub wasted_executions: usize,
    /// Batches of videos generated ahead and not used, in all.
    pub ahead_dropped: usize,
    /// Mean wall time of an episode, seconds.
    pub mean_wall_time_s: f64,
    /// Mean wall time of the successful episodes, seconds.
    pub mean_time_to_success_s: Option<f64>,
}

/// The first-attempt comparison, one row per method, in the order given.
pub fn compare_methods(methods: &[String], results: &[EpisodeResult]) -> Vec<MethodComparison> {
    methods
        .iter()
        .map(|m| {
            let eps: Vec<&EpisodeResult> = results.iter().filter(|r| &r.method == m).collect();
            let n = eps.len();
            let rate = |k: usize| {
                wilson(k, n, 0.95)
                    .map(|w| [w.estimate, w.lower, w.upper])
                    .unwrap_or([0.0; 3])
            };
            let successes: Vec<&&EpisodeResult> = eps.iter().filter(|r| r.success).collect();
            let mean = |v: &mut dyn Iterator<Item = f64>, count: usize| {
                v.sum::<f64>() / count.max(1) as f64
            };
            let parsed = parse_method(m).unwrap_or_default();
            MethodComparison {
                method: m.clone(),
                candidates: parsed.candidates.max(1),
                generate_ahead: parsed.ahead,
                episodes: n,
                first_attempt_success: rate(eps.iter().filter(|r| r.first_attempt_success).count()),
                final_success: rate(successes.len()),
                mean_attempts: mean(&mut eps.iter().map(|r| r.attempts as f64), n),
                wasted_executions: eps.iter().map(|r| r.wasted_executions).sum(),
                ahead_dropped: eps.iter().map(|r| r.ahead_dropped).sum(),
                mean_wall_time_s: mean(&mut eps.iter().map(|r| r.wall_time_s), n),
                mean_time_to_success_s: (!successes.is_empty()).then(|| {
                    mean(
                        &mut successes.iter().map(|r| r.wall_time_s),
                        successes.len(),
                    )
                }),
            }
        })
        .collect()
}

/// The first-attempt comparison's report (Markdown).
pub fn report_first_attempt(rows: &[MethodComparison], latency: LatencyNote) -> String {
    let mut s =
        String::from("# First attempts and waiting: candidates per step, generating ahead\n\n");
    let _ = writeln!(
        s,
        "Same tasks and seeds for every method. Each video generation (or concurrent batch) takes at least {} s (`--world-model-latency`), each reasoner call at least {} s (`--reasoner-latency`); the robot {} (`--real-time`). Rates with 95% Wilson intervals.\n",
        latency.world_model_s,
        latency.reasoner_s,
        if latency.real_time {
            "moves in real time"
        } else {
            "moves as fast as the simulator runs"
        }
    );
    s.push_str("| method | K | ahead | episodes | first-attempt success | final success | mean attempts | wasted executions | ahead dropped | mean wall time | mean time to success |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    let pct = |r: &[f64; 3]| {
        format!(
            "{:.0}% [{:.0}, {:.0}]",
            100.0 * r[0],
            100.0 * r[1],
            100.0 * r[2]
        )
    };
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {:.1} s | {} |",
            r.method,
            r.candidates,
            if r.generate_ahead { "on" } else { "off" },
            r.episodes,
            pct(&r.first_attempt_success),
            pct(&r.final_success),
            r.mean_attempts,
            r.wasted_executions,
            r.ahead_dropped,
            r.mean_wall_time_s,
            r.mean_time_to_success_s
                .map(|t| format!("{t:.1} s"))
                .unwrap_or_else(|| "-".into())
        );
    }
    if let Some(a) = rows.first() {
        s.push('\n');
        for b in &rows[1..] {
            let _ = write!(
                s,
                "- {} against {}: wall time {:.2}x",
                b.method,
                a.method,
                b.mean_wall_time_s / a.mean_wall_time_s.max(1e-9)
            );
            if let (Some(tb), Some(ta)) = (b.mean_time_to_success_s, a.mean_time_to_success_s) {
                let _ = write!(s, ", time to success {:.2}x", tb / ta.max(1e-9));
            }
            s.push_str(".\n");
        }
    }
    s.push_str("\n`+rehearsal` ranks the candidates by playing each on a clone of the simulated world: only a simulator (or a digital twin) can do that. `+ahead` generates the next subtask's candidates from the predicted start while the robot executes and the step is judged; they are dropped when the step is not judged done or the robot stands elsewhere than predicted.\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn experiment_one_shows_the_papers_rate_beside_ours_for_the_same_task() {
        let episode = |task: &str, success: bool, seed: u64| EpisodeResult {
            method: "iterative".into(),
            task: task.into(),
            embodiment: "ur3-bimanual".into(),
            view: "third-person".into(),
            seed,
            success,
            attempts: 1,
            first_attempt_success: success,
            executions: 1,
            wasted_executions: 0,
            ahead_dropped: 0,
            wall_time_s: 1.0,
            run_dir: PathBuf::from("x"),
        };
        let results = vec![
            episode("coordinated_lift_ball", true, 1),
            episode("coordinated_lift_ball", false, 2),
            episode("pick_cube", true, 1),
        ];
        let short = |id: &str| (id == "coordinated_lift_ball").then(|| "ball".to_string());
        let report = report_exp1(&results, &short);
        assert!(
            report.contains(
                "| iterative | ur3-bimanual | third-person | 50% [9, 91] | 100% [21, 100] |"
            ),
            "{report}"
        );
        // The paper's ball column on each platform; no column for pick_cube.
        assert!(
            report.contains("| paper: PhysicalAgent | bimanual UR3 | - | 55% | - | - |"),
            "{report}"
        );
        assert!(
            report.contains("| paper: PhysicalAgent | Unitree G1 | - | 57% | - | - |"),
            "{report}"
        );
    }

    #[test]
    fn methods_name_a_budget_and_an_optional_noise() {
        assert_eq!(
            parse_method("single").unwrap(),
            Method {
                max_attempts: 1,
                noise: None,
                candidates: 1,
                ..Default::default()
            }
        );
        assert_eq!(
            parse_method("iterative@2.5").unwrap(),
            Method {
                max_attempts: 10,
                noise: Some(2.5),
                candidates: 1,
                ..Default::default()
            }
        );
        assert_eq!(
            parse_method("iterative+k4@0.5").unwrap(),
            Method {
                max_attempts: 10,
                noise: Some(0.5),
                candidates: 4,
                ..Default::default()
            }
        );
        assert!(parse_method("iterative+k4+rehearsal").unwrap().rehearse);
        let ahead = parse_method("iterative+k4+ahead").unwrap();
        assert!(ahead.ahead && !ahead.rehearse && ahead.candidates == 4);
        assert!(parse_method("iterative+fast").is_err());
        assert!(parse_method("single+k0").is_err());
        assert!(parse_method("single+kx").is_err());
        assert!(parse_method("single@-1").is_err());
        assert!(parse_method("greedy").is_err());
    }
}
