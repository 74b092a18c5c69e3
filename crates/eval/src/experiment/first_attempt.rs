//! The first-attempt comparison: K candidates and generating ahead against
//! one video per step, on the same seeds.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::stats::wilson;

use super::{parse_method, EpisodeResult};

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
