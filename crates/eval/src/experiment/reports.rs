//! The reports and plots of Experiments 1 and 2 on our own runs, beside
//! the paper's published numbers.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::paper::TrialSummary;
use crate::plots;
use crate::stats::{
    defined_or_why, mean_t_interval, one_way_anova, show, wilson, Anova, Interval, NotDefined,
    Stat, SurvivalStep,
};

use super::{grouped, rates, EpisodeResult, Outcome, Result};

/// One task's episodes in one configuration.
#[derive(Clone, Debug, Serialize)]
pub struct TaskStatistics {
    /// Task id.
    pub task: String,
    /// Episodes run.
    pub episodes: usize,
    /// Episodes that ended in an error (left out of `success`).
    pub errors: usize,
    /// Episodes that succeeded.
    pub successes: usize,
    /// Success over the episodes that did not error, 95% Wilson interval.
    #[serde(with = "defined_or_why")]
    pub success: Stat<Interval>,
}

/// One configuration (method, embodiment, view) of Experiment 1.
#[derive(Clone, Debug, Serialize)]
pub struct ConfigurationStatistics {
    /// Method name.
    pub method: String,
    /// Embodiment.
    pub embodiment: String,
    /// View.
    pub view: String,
    /// Per task, in the order of the report's columns.
    pub tasks: Vec<TaskStatistics>,
    /// Mean of the per-task rates, percent, with a 95% t interval.
    #[serde(with = "defined_or_why")]
    pub mean_over_tasks: Stat<Interval>,
}

/// Everything Experiment 1 computes from its episodes (`statistics.json`),
/// each statistic defined or saying why not.
#[derive(Clone, Debug, Serialize)]
pub struct Exp1Statistics {
    /// The tasks, in column order.
    pub tasks: Vec<String>,
    /// Per configuration.
    pub configurations: Vec<ConfigurationStatistics>,
    /// One-way ANOVA of per-task success by configuration.
    #[serde(with = "defined_or_why")]
    pub anova: Stat<Anova>,
    /// Episodes that ended in an error, in all.
    pub errors: usize,
}

/// Experiment 1's statistics from its episodes.
pub fn exp1_statistics(results: &[EpisodeResult]) -> Exp1Statistics {
    let groups = grouped(results);
    let tasks: Vec<String> = groups
        .values()
        .flat_map(|t| t.keys().cloned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut configurations = Vec::new();
    let mut rates_by_method: Vec<Vec<f64>> = Vec::new();
    for ((method, embodiment, view), by_task) in &groups {
        let mut per_task = Vec::new();
        for (task, eps) in by_task {
            let errors = eps.iter().filter(|r| r.errored()).count();
            let successes = eps.iter().filter(|r| r.success && !r.errored()).count();
            let success = wilson(successes, eps.len() - errors, 0.95).map_err(|e| {
                if errors > 0 && errors == eps.len() {
                    NotDefined {
                        why: "every episode ended in an error".into(),
                    }
                } else {
                    e
                }
            });
            per_task.push(TaskStatistics {
                task: task.clone(),
                episodes: eps.len(),
                errors,
                successes,
                success,
            });
        }
        let rates: Vec<f64> = per_task
            .iter()
            .filter_map(|t| t.success.as_ref().ok().map(|w| 100.0 * w.estimate))
            .collect();
        configurations.push(ConfigurationStatistics {
            method: method.clone(),
            embodiment: embodiment.clone(),
            view: view.clone(),
            tasks: per_task,
            mean_over_tasks: mean_t_interval(&rates, 0.95),
        });
        rates_by_method.push(rates);
    }
    Exp1Statistics {
        tasks,
        configurations,
        anova: one_way_anova(&rates_by_method),
        errors: results.iter().filter(|r| r.errored()).count(),
    }
}

/// Experiment 1's report (Markdown): success per task beside the paper's.
///
/// `short_name` gives a task id's short name as the paper's table has it
/// (`push box`), to set the published row beside ours.
pub fn report_exp1(
    results: &[EpisodeResult],
    short_name: &dyn Fn(&str) -> Option<String>,
) -> String {
    let stats = exp1_statistics(results);
    let mut s = String::from("# Experiment 1: success per task\n\n");
    s.push_str("Our runs (success rate with 95% Wilson interval; episodes that ended in an error are left out of the rates and counted apart):\n\n");
    let tasks = &stats.tasks;
    let _ = writeln!(
        s,
        "| method | embodiment | view | {} | mean over tasks (95% t CI) |",
        tasks.join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|{}---|", "---|".repeat(tasks.len()));
    for c in &stats.configurations {
        let cells: Vec<String> = tasks
            .iter()
            .map(|t| match c.tasks.iter().find(|x| &x.task == t) {
                Some(x) => {
                    let rate = show(&x.success, |w| {
                        format!(
                            "{:.0}% [{:.0}, {:.0}]",
                            100.0 * w.estimate,
                            100.0 * w.lower,
                            100.0 * w.upper
                        )
                    });
                    match x.errors {
                        0 => rate,
                        1 => format!("{rate} (1 error)"),
                        n => format!("{rate} ({n} errors)"),
                    }
                }
                None => "-".into(),
            })
            .collect();
        // A t interval on rates can pass 0 or 100; show it within them.
        let mean = match &c.mean_over_tasks {
            Ok(i) => format!(
                "{:.1}% [{:.1}, {:.1}]",
                i.estimate,
                i.lower.max(0.0),
                i.upper.min(100.0)
            ),
            Err(why) => {
                let rates: Vec<f64> = c
                    .tasks
                    .iter()
                    .filter_map(|t| t.success.as_ref().ok().map(|w| 100.0 * w.estimate))
                    .collect();
                match crate::stats::mean(&rates) {
                    Ok(m) => format!("{m:.1}% (interval {why})"),
                    Err(_) => why.to_string(),
                }
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {mean} |",
            c.method,
            c.embodiment,
            c.view,
            cells.join(" | ")
        );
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
    let _ = writeln!(
        s,
        "\nOne-way ANOVA of per-task success by configuration: {}\n",
        show(&stats.anova, crate::paper::anova_text)
    );
    errors_section(&mut s, results);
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

/// The episodes that ended in an error, listed apart (nothing when none).
fn errors_section(s: &mut String, results: &[EpisodeResult]) {
    let lines = super::error_lines(results);
    if lines.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "## Episodes that ended in an error ({} of {}; left out of every rate above)\n",
        lines.len(),
        results.len()
    );
    for l in lines {
        let _ = writeln!(s, "- {l}");
    }
    s.push('\n');
}

/// One configuration of Experiment 2: its trials over the episodes that
/// did not error.
#[derive(Clone, Debug, Serialize)]
pub struct TrialStatistics {
    /// Method name.
    pub method: String,
    /// View.
    pub view: String,
    /// Episodes that ended in an error (left out of `trials`).
    pub errors: usize,
    /// Final and first-attempt success, mean attempts, survival.
    pub trials: TrialSummary,
}

/// Experiment 2's statistics from its episodes (`statistics.json`).
pub fn exp2_statistics(results: &[EpisodeResult]) -> Vec<TrialStatistics> {
    grouped(results)
        .into_iter()
        .map(|((method, e, view), by_task)| {
            let eps: Vec<&EpisodeResult> = by_task.values().flatten().copied().collect();
            let budget = eps.iter().map(|r| r.attempts).max().unwrap_or(10).max(10) as u32;
            let judged: Vec<Option<u32>> = eps
                .iter()
                .filter(|r| !r.errored())
                .map(|r| r.success.then_some(r.attempts as u32))
                .collect();
            TrialStatistics {
                method,
                view,
                errors: eps.len() - judged.len(),
                trials: TrialSummary::from_attempts(&e, &judged, budget),
            }
        })
        .collect()
}

/// Experiment 2's report (Markdown): iterative trials and attempts.
pub fn report_exp2(results: &[EpisodeResult]) -> String {
    let mut s = String::from("# Experiment 2: iterative trials\n\n");
    let stats = exp2_statistics(results);
    for (((method, e, view), by_task), st) in grouped(results).into_iter().zip(&stats) {
        let _ = writeln!(s, "## {method}, {e}, {view}\n");
        s.push_str("| task | episodes | result (attempt of success per episode, F = failed, E = ended in an error) |\n|---|---|---|\n");
        for (task, eps) in &by_task {
            let cells: Vec<String> = eps
                .iter()
                .map(|r| match r.outcome() {
                    Outcome::Success => format!("S {}", r.attempts),
                    Outcome::Failure => "F".into(),
                    Outcome::Error { .. } => "E".into(),
                })
                .collect();
            let _ = writeln!(s, "| {task} | {} | {} |", eps.len(), cells.join(", "));
        }
        let t = &st.trials;
        let _ = writeln!(
            s,
            "\nFinal success {}/{}; first-attempt success {}/{}; mean attempts over successes {}{}\n",
            t.successes,
            t.tasks,
            t.first_attempt_successes,
            t.tasks,
            show(&t.mean_attempts_over_successes, |m| format!("{m:.2}")),
            match st.errors {
                0 => String::new(),
                n => format!("; {n} episodes ended in an error and are left out"),
            }
        );
        match &t.survival {
            Ok(steps) => {
                s.push_str("Fraction still unsolved after n attempts (Kaplan-Meier, 95% band):\n\n| n | at risk | solved | unsolved | band |\n|---|---|---|---|---|\n");
                for k in steps {
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {:.2} | [{:.2}, {:.2}] |",
                        k.time, k.at_risk, k.events, k.survival, k.lower, k.upper
                    );
                }
            }
            Err(why) => {
                let _ = writeln!(s, "Fraction still unsolved after n attempts: {why}");
            }
        }
        s.push('\n');
    }
    errors_section(&mut s, results);
    s.push_str("Published (Table III of the paper, physical trials, not re-run here):\n\n");
    for t in crate::paper::recompute().trials {
        let _ = writeln!(s, "- {}: {}", t.platform, t.outcome_text());
    }
    s
}

/// The paper's Table III curves, labelled as published.
pub fn published_curves() -> Vec<(String, Vec<SurvivalStep>)> {
    crate::paper::recompute()
        .trials
        .into_iter()
        .map(|t| {
            (
                format!("{} (published)", t.platform),
                t.survival.unwrap_or_default(),
            )
        })
        .collect()
}

/// Experiment 1's plots: success by configuration and by platform.
pub fn plot_exp1(out: &Path, results: &[EpisodeResult]) -> Result<()> {
    let per_config = rates(results);
    let bars: Vec<(String, Interval)> = per_config
        .iter()
        .map(|((m, e, v), r)| {
            let mean = crate::stats::mean(r).unwrap_or(0.0);
            let i = mean_t_interval(r, 0.95).unwrap_or(Interval {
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
    for st in exp2_statistics(results) {
        let t = st.trials;
        curves.push((
            format!("{}, {} ({})", t.platform, st.view, st.method),
            t.survival.unwrap_or_default(),
        ));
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
