//! The paper's two experiments and the first-attempt comparison as data:
//! what one episode's outcome is (`results.json`, `results.csv`), the
//! method grammar, and the reports, plots and comparisons made from a set
//! of outcomes. Running the episodes is the caller's (it needs the
//! simulator and the agent); everything computed from them is here.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::plots;

mod first_attempt;
mod reports;

pub use first_attempt::{
    break_even, compare_methods, plot_critic_accuracy, report_first_attempt, BreakEven,
    LatencyNote, MethodComparison,
};
pub use reports::{plot_exp1, plot_exp2, published_curves, report_exp1, report_exp2};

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
    /// Videos generated (candidates, regenerations, made ahead); 0 in
    /// results from before it was recorded.
    #[serde(default)]
    pub videos_generated: usize,
    /// Wall time, seconds.
    pub wall_time_s: f64,
    /// The episode's run folder.
    pub run_dir: PathBuf,
}

/// Which critic judges a method's candidates (`+critic`, `+critic@P`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CriticChoice {
    /// A VLM critic over the configured reasoner.
    Vlm,
    /// The embedded world's stand-in, right with probability `accuracy`.
    StandIn {
        /// Probability that it reports what rehearsal would say.
        accuracy: f64,
    },
}

impl std::fmt::Display for CriticChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Vlm => f.write_str("vlm"),
            Self::StandIn { accuracy } => write!(f, "standin@{accuracy}"),
        }
    }
}

impl std::str::FromStr for CriticChoice {
    type Err = ExperimentError;

    /// `vlm`, or `standin@P` with P from 0 to 1.
    fn from_str(s: &str) -> Result<Self> {
        match s.split_once('@') {
            None if s == "vlm" => Ok(Self::Vlm),
            Some(("standin", p)) => Ok(Self::StandIn {
                accuracy: accuracy(p).ok_or_else(|| {
                    ExperimentError::Method(format!(
                        "critic \"{s}\": the accuracy \"{p}\" is not a number from 0 to 1"
                    ))
                })?,
            }),
            _ => Err(ExperimentError::Method(format!(
                "critic \"{s}\": vlm or standin@P (P, the accuracy, from 0 to 1)"
            ))),
        }
    }
}

fn accuracy(text: &str) -> Option<f64> {
    text.parse().ok().filter(|p: &f64| (0.0..=1.0).contains(p))
}

/// A method: an attempt budget, optionally candidates per step, rehearsal
/// or a critic, generating ahead and its own world-model noise (`single`,
/// `iterative`, `iterative+k4+rehearsal+ahead`, `iterative+k4+critic@0.8`,
/// `single@2`).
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
    /// Candidates judged by a critic (`+critic`: a VLM; `+critic@P`: the
    /// stand-in of accuracy P), which refuses those under its threshold.
    pub critic: Option<CriticChoice>,
    /// Next step's videos generated ahead (`+ahead`).
    pub ahead: bool,
    /// Another policy acting instead of the agent (`policy@ws://HOST:PORT`,
    /// an openpi policy server; its address is [`policy_address`]).
    pub policy: bool,
}

/// The policy server's address of a `policy@ws://HOST:PORT` method.
pub fn policy_address(method: &str) -> Option<&str> {
    method
        .strip_prefix("policy@")
        .filter(|a| a.starts_with("ws://"))
}

/// Parses a method name (`single`, `iterative+k4+rehearsal`, `single@2`,
/// `iterative+k4+critic@0.8`). An `@` after `critic` is its accuracy; any
/// other `@` (after the base or a modifier) is the method's noise.
pub fn parse_method(name: &str) -> Result<Method> {
    if name.starts_with("policy@") {
        return match policy_address(name) {
            // One attempt: the policy acts until the task is done or its
            // chunks run out.
            Some(_) => Ok(Method {
                max_attempts: 1,
                candidates: 1,
                policy: true,
                ..Default::default()
            }),
            None => Err(ExperimentError::Method(format!(
                "method \"{name}\": a policy is policy@ws://HOST:PORT"
            ))),
        };
    }
    let bad = |what: String| ExperimentError::Method(format!("method \"{name}\": {what}"));
    let mut noise: Option<f64> = None;
    let mut set_noise = |n: &str| -> Result<()> {
        let level: f64 = n
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| bad(format!("noise \"{n}\" is not a non-negative number")))?;
        if noise.replace(level).is_some() {
            return Err(bad("the noise is given twice".into()));
        }
        Ok(())
    };
    let mut parts = name.split('+');
    let base = match parts.next().unwrap_or("").split_once('@') {
        Some((b, n)) => {
            set_noise(n)?;
            b
        }
        None => name.split('+').next().unwrap_or(""),
    };
    let (mut candidates, mut rehearse, mut ahead, mut critic) = (1, false, false, None);
    for part in parts {
        if let Some(rest) = part.strip_prefix("critic") {
            let mut at = rest.split('@');
            if at.next() != Some("") {
                return Err(bad(format!("unknown modifier \"+{part}\"")));
            }
            critic = Some(match at.next() {
                None => CriticChoice::Vlm,
                Some(p) => CriticChoice::StandIn {
                    accuracy: accuracy(p).ok_or_else(|| {
                        bad(format!(
                            "the critic's accuracy \"{p}\" is not a number from 0 to 1"
                        ))
                    })?,
                },
            });
            if let Some(n) = at.next() {
                set_noise(n)?;
            }
            continue;
        }
        let modifier = match part.split_once('@') {
            Some((m, n)) => {
                set_noise(n)?;
                m
            }
            None => part,
        };
        match modifier.strip_prefix('k') {
            Some(k) => {
                candidates = k.parse().ok().filter(|k| *k >= 1).ok_or_else(|| {
                    bad(format!(
                        "\"+k{k}\" needs a whole number of candidates, at least 1"
                    ))
                })?
            }
            None if modifier == "rehearsal" => rehearse = true,
            None if modifier == "ahead" => ahead = true,
            None => {
                return Err(bad(format!(
                    "unknown modifier \"+{modifier}\" (known: +kN, +rehearsal, +critic, +critic@P, +ahead)"
                )))
            }
        }
    }
    if rehearse && critic.is_some() {
        return Err(bad(
            "+rehearsal and +critic both judge the candidates: choose one".into(),
        ));
    }
    let max_attempts = match base {
        "single" => 1,
        "iterative" => 10,
        other => {
            return Err(ExperimentError::Method(format!("unknown method \"{other}\"; known: single, iterative (each optionally +kCANDIDATES, +rehearsal or +critic[@P], +ahead and @NOISE)")))
        }
    };
    Ok(Method {
        max_attempts,
        noise,
        candidates,
        rehearse,
        critic,
        ahead,
        policy: false,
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
            videos_generated: 1,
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
        // The critic's accuracy is its own; a noise may still follow.
        let m = parse_method("iterative+k4+critic@0.8").unwrap();
        assert_eq!(m.critic, Some(CriticChoice::StandIn { accuracy: 0.8 }));
        assert_eq!(m.noise, None);
        let m = parse_method("iterative+k4+critic@0.8@2").unwrap();
        assert_eq!(m.noise, Some(2.0));
        assert_eq!(
            parse_method("iterative+k4+critic").unwrap().critic,
            Some(CriticChoice::Vlm)
        );
        assert!(parse_method("iterative+k4+critic@1.5").is_err());
        assert!(parse_method("iterative+k4+critical").is_err());
        assert!(parse_method("iterative+k4+rehearsal+critic@0.5").is_err());
        assert!(parse_method("iterative@1+k4@2").is_err(), "noise twice");
        assert_eq!(
            "standin@0.6".parse::<CriticChoice>().unwrap(),
            CriticChoice::StandIn { accuracy: 0.6 }
        );
        assert!("standin".parse::<CriticChoice>().is_err());
        let p = parse_method("policy@ws://127.0.0.1:8000").unwrap();
        assert!(p.policy && p.max_attempts == 1);
        assert_eq!(
            policy_address("policy@ws://127.0.0.1:8000"),
            Some("ws://127.0.0.1:8000")
        );
        assert!(parse_method("policy@http://x").is_err());
    }
}
