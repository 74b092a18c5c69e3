//! The first-attempt comparison: K candidates and generating ahead against
//! one video per step, on the same seeds.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::stats::{defined_or_why, mean, show, wilson, Stat};

use super::{parse_method, CriticChoice, EpisodeResult};

/// Injected model waits the first-attempt report states.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyNote {
    /// Seconds each video generation takes at least.
    pub world_model_s: f64,
    /// Seconds each reasoner call takes at least.
    pub reasoner_s: f64,
    /// Whether the robot moved in real time.
    pub real_time: bool,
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
    /// Episodes run and judged (those that ended in an error apart).
    pub episodes: usize,
    /// Episodes that ended in an error: left out of every number below.
    pub errors: usize,
    /// Fraction that succeeded in their first attempt, with a 95% Wilson
    /// interval: [estimate, lower, upper].
    #[serde(with = "defined_or_why")]
    pub first_attempt_success: Stat<[f64; 3]>,
    /// Fraction that succeeded at all, with a 95% Wilson interval.
    #[serde(with = "defined_or_why")]
    pub final_success: Stat<[f64; 3]>,
    /// Mean attempts per episode.
    #[serde(with = "defined_or_why")]
    pub mean_attempts: Stat<f64>,
    /// Executions whose step was not judged done, in all.
    pub wasted_executions: usize,
    /// Batches of videos generated ahead and not used, in all.
    pub ahead_dropped: usize,
    /// Mean wall time of an episode, seconds.
    #[serde(with = "defined_or_why")]
    pub mean_wall_time_s: Stat<f64>,
    /// Mean wall time of the successful episodes, seconds.
    pub mean_time_to_success_s: Option<f64>,
    /// Videos generated in all (candidates, regenerations, made ahead).
    pub videos_generated: usize,
    /// Mean seconds a successful episode waited on the world model:
    /// generation rounds (videos over K, each round one concurrent batch)
    /// times the world model's latency. What a hosted model costs, apart
    /// from this machine's CPU (which imagines K videos here, not there).
    pub mean_model_wait_to_success_s: Option<f64>,
    /// The stand-in critic's accuracy, for `+critic@P`.
    pub critic_accuracy: Option<f64>,
}

/// The first-attempt comparison, one row per method, in the order given;
/// `world_model_s` is the latency each generation round waits.
pub fn compare_methods(
    methods: &[String],
    results: &[EpisodeResult],
    world_model_s: f64,
) -> Vec<MethodComparison> {
    methods
        .iter()
        .map(|m| {
            let all = results.iter().filter(|r| &r.method == m);
            let errors = all.clone().filter(|r| r.errored()).count();
            let eps: Vec<&EpisodeResult> = all.filter(|r| !r.errored()).collect();
            let n = eps.len();
            let rate = |k: usize| wilson(k, n, 0.95).map(|w| [w.estimate, w.lower, w.upper]);
            let successes: Vec<&&EpisodeResult> = eps.iter().filter(|r| r.success).collect();
            let mean_of = |v: &mut dyn Iterator<Item = f64>| mean(&v.collect::<Vec<_>>());

            let parsed = parse_method(m).unwrap_or_default();
            MethodComparison {
                method: m.clone(),
                candidates: parsed.candidates.max(1),
                generate_ahead: parsed.ahead,
                episodes: n,
                errors,
                first_attempt_success: rate(eps.iter().filter(|r| r.first_attempt_success).count()),
                final_success: rate(successes.len()),
                mean_attempts: mean_of(&mut eps.iter().map(|r| r.attempts as f64)),
                wasted_executions: eps.iter().map(|r| r.wasted_executions).sum(),
                ahead_dropped: eps.iter().map(|r| r.ahead_dropped).sum(),
                mean_wall_time_s: mean_of(&mut eps.iter().map(|r| r.wall_time_s)),
                mean_time_to_success_s: mean_of(&mut successes.iter().map(|r| r.wall_time_s)).ok(),
                videos_generated: eps.iter().map(|r| r.videos_generated).sum(),
                mean_model_wait_to_success_s: {
                    let k = parsed.candidates.max(1) as f64;
                    mean_of(
                        &mut successes
                            .iter()
                            .map(|r| r.videos_generated as f64 / k * world_model_s),
                    )
                    .ok()
                },
                critic_accuracy: match parsed.critic {
                    Some(CriticChoice::StandIn { accuracy }) => Some(accuracy),
                    _ => None,
                },
            }
        })
        .collect()
}

/// "70% [55, 82]": a rate and its interval, in percent.
fn percent_with_interval(r: &Stat<[f64; 3]>) -> String {
    show(r, |r| {
        format!(
            "{:.0}% [{:.0}, {:.0}]",
            100.0 * r[0],
            100.0 * r[1],
            100.0 * r[2]
        )
    })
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
    s.push_str("| method | K | ahead | episodes | errors | first-attempt success | final success | mean attempts | wasted executions | videos generated | ahead dropped | mean wall time | mean time to success |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.method,
            r.candidates,
            if r.generate_ahead { "on" } else { "off" },
            r.episodes,
            r.errors,
            percent_with_interval(&r.first_attempt_success),
            percent_with_interval(&r.final_success),
            show(&r.mean_attempts, |m| format!("{m:.2}")),
            r.wasted_executions,
            r.videos_generated,
            r.ahead_dropped,
            show(&r.mean_wall_time_s, |t| format!("{t:.1} s")),
            r.mean_time_to_success_s
                .map(|t| format!("{t:.1} s"))
                .unwrap_or_else(|| "-".into())
        );
    }
    if let Some(a) = rows.first() {
        s.push('\n');
        for b in &rows[1..] {
            let _ = write!(s, "- {} against {}: wall time ", b.method, a.method);
            match (&b.mean_wall_time_s, &a.mean_wall_time_s) {
                (Ok(tb), Ok(ta)) => {
                    let _ = write!(s, "{:.2}x", tb / ta.max(1e-9));
                }
                _ => s.push_str("not defined (a method has no judged episodes)"),
            }
            if let (Some(tb), Some(ta)) = (b.mean_time_to_success_s, a.mean_time_to_success_s) {
                let _ = write!(s, ", time to success {:.2}x", tb / ta.max(1e-9));
            }
            s.push_str(".\n");
        }
    }
    s.push_str("\n`+rehearsal` ranks the candidates by playing each on a clone of the simulated world: only a simulator (or a digital twin) can do that. `+ahead` generates the next subtask's candidates from the predicted start while the robot executes and the step is judged; they are dropped when the step is not judged done or the robot stands elsewhere than predicted.\n");
    if let Some(section) = critic_section(rows) {
        s.push_str(&section);
    }
    s
}

/// Where K candidates judged by a critic of accuracy P start to pay,
/// measured against one candidate per step (`baseline`): the lowest
/// accuracy from which first-attempt success is at least the baseline's,
/// and from which time to success is at most the baseline's, each by
/// linear interpolation between the measured accuracies.
#[derive(Clone, Debug, Serialize)]
pub struct BreakEven {
    /// The method compared against (K = 1).
    pub baseline: String,
    /// Accuracy from which first-attempt success is no lower.
    pub first_attempt_success: Option<f64>,
    /// Accuracy from which the mean time to success is no longer.
    pub time_to_success: Option<f64>,
    /// Accuracy from which the mean wait on the world model until success
    /// is no longer.
    pub model_wait_to_success: Option<f64>,
}

/// The critic rows (`+critic@P`) in order of accuracy.
fn critic_rows(rows: &[MethodComparison]) -> Vec<&MethodComparison> {
    let mut c: Vec<&MethodComparison> = rows
        .iter()
        .filter(|r| r.critic_accuracy.is_some())
        .collect();
    c.sort_by(|a, b| {
        a.critic_accuracy
            .partial_cmp(&b.critic_accuracy)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    c
}

/// The break-even accuracies against the first K = 1 method without a
/// critic, when there are critic rows and such a method.
pub fn break_even(rows: &[MethodComparison]) -> Option<BreakEven> {
    let critics = critic_rows(rows);
    let baseline = rows
        .iter()
        .find(|r| r.candidates == 1 && r.critic_accuracy.is_none() && !r.generate_ahead)?;
    if critics.is_empty() {
        return None;
    }
    let points = |f: &dyn Fn(&MethodComparison) -> Option<f64>| -> Vec<(f64, f64)> {
        critics
            .iter()
            .filter_map(|r| Some((r.critic_accuracy?, f(r)?)))
            .collect()
    };
    // Higher is better for success, lower for time: both as "margin >= 0".
    let success = crossing(&points(&|r| {
        Some(
            r.first_attempt_success.as_ref().ok()?[0]
                - baseline.first_attempt_success.as_ref().ok()?[0],
        )
    }));
    let time = baseline
        .mean_time_to_success_s
        .and_then(|t0| crossing(&points(&|r| r.mean_time_to_success_s.map(|t| t0 - t))));
    let wait = baseline
        .mean_model_wait_to_success_s
        .and_then(|t0| crossing(&points(&|r| r.mean_model_wait_to_success_s.map(|t| t0 - t))));
    Some(BreakEven {
        baseline: baseline.method.clone(),
        first_attempt_success: success,
        time_to_success: time,
        model_wait_to_success: wait,
    })
}

/// The lowest x from which `margin` stays at or above 0, interpolating
/// linearly where it crosses; `None` when it never gets there.
fn crossing(points: &[(f64, f64)]) -> Option<f64> {
    let from = points.iter().rposition(|(_, m)| *m < 0.0);
    match from {
        None => points.first().map(|(x, _)| *x),
        Some(i) if i + 1 < points.len() => {
            let ((x0, m0), (x1, m1)) = (points[i], points[i + 1]);
            Some(x0 + (x1 - x0) * (-m0) / (m1 - m0))
        }
        Some(_) => None,
    }
}

fn critic_section(rows: &[MethodComparison]) -> Option<String> {
    let critics = critic_rows(rows);
    if critics.is_empty() {
        return None;
    }
    let mut s = String::from("\n## How accurate must a critic be?\n\n");
    s.push_str("`+critic@P` is a stand-in critic labelled as such: it knows what rehearsal would say of each candidate and reports it truly with probability P (score 90 for \"will do the step\", 20 otherwise); candidates under 80 are refused, and when every candidate is refused its reasons go into a new video prompt and K new candidates are made, up to 2 rounds, before the attempt is spent.\n\n");
    s.push_str("| critic accuracy | first-attempt success | final success | wasted executions | videos generated | wait on the world model to success | mean time to success |\n|---|---|---|---|---|---|---|\n");
    let seconds = |t: Option<f64>| t.map(|t| format!("{t:.1} s")).unwrap_or_else(|| "-".into());
    // The other methods first, for reference, then the critics by accuracy.
    let references = rows.iter().filter(|r| r.critic_accuracy.is_none());
    for r in references.chain(critics.iter().copied()) {
        let name = match r.critic_accuracy {
            Some(p) => p.to_string(),
            None => format!("({})", r.method),
        };
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {} | {} | {} | {} |",
            percent_with_interval(&r.first_attempt_success),
            percent_with_interval(&r.final_success),
            r.wasted_executions,
            r.videos_generated,
            seconds(r.mean_model_wait_to_success_s),
            seconds(r.mean_time_to_success_s)
        );
    }
    s.push_str("\nThe wait on the world model is the generation rounds of a successful episode (its videos over K: each round is one concurrent batch) times the world model's latency: what a hosted model makes a robot wait. The time to success is measured here, where the embedded world also imagines the K videos on this machine's CPU, which a hosted model would not.\n");
    if let Some(b) = break_even(rows) {
        let said = |x: Option<f64>| match x {
            Some(x) => format!("{x:.2}"),
            None => "not reached at any accuracy measured".into(),
        };
        let _ = writeln!(
            s,
            "\nAgainst `{}` (one video per step), K = 4 candidates start to pay at a critic accuracy of {} for first-attempt success, {} for the wait on the world model until success, and {} for the time to success measured here (linear between the accuracies measured; the intervals above say how sure that is).",
            b.baseline,
            said(b.first_attempt_success),
            said(b.model_wait_to_success),
            said(b.time_to_success)
        );
    }
    s.push_str("\nThe plot `critic_accuracy.png` shows first-attempt success against the critic's accuracy, with the other methods as lines.\n");
    Some(s)
}

/// Draws `critic_accuracy.png` and `.svg` into `dir` when `rows` have
/// critic rows: first-attempt success against the critic's accuracy.
pub fn plot_critic_accuracy(
    dir: &std::path::Path,
    rows: &[MethodComparison],
) -> Result<(), crate::plots::PlotError> {
    let critics = critic_rows(rows);
    if critics.is_empty() {
        return Ok(());
    }
    let interval = |r: &[f64; 3]| crate::stats::Interval {
        estimate: 100.0 * r[0],
        lower: 100.0 * r[1],
        upper: 100.0 * r[2],
    };
    // Rows without a defined rate (no judged episodes) are left out.
    let points: Vec<(f64, crate::stats::Interval)> = critics
        .iter()
        .filter_map(|r| {
            Some((
                r.critic_accuracy.unwrap_or_default(),
                interval(r.first_attempt_success.as_ref().ok()?),
            ))
        })
        .collect();
    let references: Vec<(String, f64)> = rows
        .iter()
        .filter(|r| r.critic_accuracy.is_none())
        .filter_map(|r| {
            Some((
                r.method.clone(),
                100.0 * r.first_attempt_success.as_ref().ok()?[0],
            ))
        })
        .collect();
    crate::plots::against_accuracy(
        &dir.join("critic_accuracy"),
        "First-attempt success, K = 4 with a critic of known accuracy",
        "first-attempt success (%)",
        &points,
        &references,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, first: f64, time: Option<f64>) -> MethodComparison {
        let m = parse_method(method).unwrap();
        MethodComparison {
            method: method.into(),
            candidates: m.candidates,
            generate_ahead: m.ahead,
            episodes: 40,
            errors: 0,
            first_attempt_success: Ok([first, first - 0.1, first + 0.1]),
            final_success: Ok([0.9, 0.8, 1.0]),
            mean_attempts: Ok(1.5),
            wasted_executions: 3,
            ahead_dropped: 0,
            mean_wall_time_s: Ok(20.0),
            mean_time_to_success_s: time,
            videos_generated: 100,
            mean_model_wait_to_success_s: time,
            critic_accuracy: match m.critic {
                Some(CriticChoice::StandIn { accuracy }) => Some(accuracy),
                _ => None,
            },
        }
    }

    #[test]
    fn the_break_even_accuracy_is_where_the_critic_rows_cross_the_baseline() {
        let rows = vec![
            row("iterative", 0.6, Some(30.0)),
            row("iterative+k4+rehearsal", 0.95, Some(20.0)),
            row("iterative+k4+critic@0.5", 0.4, Some(50.0)),
            row("iterative+k4+critic@0.7", 0.5, Some(40.0)),
            row("iterative+k4+critic@0.9", 0.7, Some(20.0)),
            row("iterative+k4+critic@1.0", 0.9, Some(18.0)),
        ];
        let b = break_even(&rows).unwrap();
        assert_eq!(b.baseline, "iterative");
        // 0.5 at 0.7 and 0.7 at 0.9: 0.6 is crossed at 0.8.
        assert!((b.first_attempt_success.unwrap() - 0.8).abs() < 1e-9);
        // 40 s at 0.7 and 20 s at 0.9: 30 s at 0.8.
        assert!((b.time_to_success.unwrap() - 0.8).abs() < 1e-9);
        assert!((b.model_wait_to_success.unwrap() - 0.8).abs() < 1e-9);
        let report = report_first_attempt(&rows, LatencyNote::default());
        assert!(
            report.contains("## How accurate must a critic be?"),
            "{report}"
        );
        assert!(
            report.contains("critic accuracy of 0.80 for first-attempt success"),
            "{report}"
        );
        let dir = tempfile::tempdir().unwrap();
        plot_critic_accuracy(dir.path(), &rows).unwrap();
        assert!(dir.path().join("critic_accuracy.png").exists());
    }

    #[test]
    fn a_critic_that_never_catches_up_is_said_to_never_pay() {
        let rows = vec![
            row("iterative", 0.9, Some(10.0)),
            row("iterative+k4+critic@0.5", 0.4, Some(50.0)),
            row("iterative+k4+critic@1.0", 0.8, Some(20.0)),
        ];
        let b = break_even(&rows).unwrap();
        assert_eq!((b.first_attempt_success, b.time_to_success), (None, None));
        assert_eq!(b.model_wait_to_success, None);
        assert!(report_first_attempt(&rows, LatencyNote::default())
            .contains("not reached at any accuracy measured"));
        // Without critic rows there is no section.
        assert!(break_even(&rows[..1]).is_none());
    }
}
