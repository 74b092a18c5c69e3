//! The reports and plots of Experiments 1 and 2 on our own runs, beside
//! the paper's published numbers.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::paper::TrialSummary;
use crate::plots;
use crate::stats::SurvivalStep;
use crate::stats::{mean_t_interval, one_way_anova, wilson};

use super::{grouped, rates, EpisodeResult, Result};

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
