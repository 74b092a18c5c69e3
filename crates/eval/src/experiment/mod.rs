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
pub use reports::{
    exp1_statistics, exp2_statistics, plot_exp1, plot_exp2, published_curves, report_exp1,
    report_exp2, ConfigurationStatistics, Exp1Statistics, TaskStatistics, TrialStatistics,
};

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
    /// How the episode ended; absent in results from before it was
    /// recorded (read as `success` says: see [`EpisodeResult::outcome`]).
    #[serde(default)]
    pub outcome: Option<Outcome>,
}

/// How an episode ended: a verdict on the task, or an error that left the
/// task unjudged (a model, the policy server, the robot, a connection).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The task was done.
    Success,
    /// The task was not done (out of attempts, aborted, judged failed).
    Failure,
    /// The episode ended in an error: neither a success nor a failure, so
    /// success rates leave it out.
    Error {
        /// Where it broke (`reasoner`, `world_model`, `robot`, `policy` ...).
        kind: String,
        /// What was said.
        message: String,
    },
}

impl EpisodeResult {
    /// How the episode ended (older results: as `success` says).
    pub fn outcome(&self) -> Outcome {
        match &self.outcome {
            Some(o) => o.clone(),
            None if self.success => Outcome::Success,
            None => Outcome::Failure,
        }
    }

    /// Whether the episode ended in an error rather than a verdict.
    pub fn errored(&self) -> bool {
        matches!(self.outcome, Some(Outcome::Error { .. }))
    }
}

/// The episodes that ended in an error, as lines for a report or a
/// message: `method, task, embodiment/view, seed S: KIND: MESSAGE`.
pub fn error_lines(results: &[EpisodeResult]) -> Vec<String> {
    results
        .iter()
        .filter_map(|r| match r.outcome() {
            Outcome::Error { kind, message } => Some(format!(
                "{}, {}, {}/{}, seed {}: {kind}: {message}",
                r.method, r.task, r.embodiment, r.view, r.seed
            )),
            _ => None,
        })
        .collect()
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
        "method,task,embodiment,view,seed,outcome,error_kind,error,success,attempts,first_attempt_success,executions,wall_time_s,run_dir\n",
    );
    for r in results {
        let (outcome, kind, message) = match r.outcome() {
            Outcome::Success => ("success", String::new(), String::new()),
            Outcome::Failure => ("failure", String::new(), String::new()),
            Outcome::Error { kind, message } => ("error", kind, message),
        };
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{outcome},{},{},{},{},{},{},{:.3},{}",
            r.method,
            r.task,
            r.embodiment,
            r.view,
            r.seed,
            csv_field(&kind),
            csv_field(&message),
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

/// A CSV field: quoted when it holds a comma, quote or line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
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

/// Per configuration, per-task success rates in percent over the episodes
/// that did not error (a task whose every episode errored has no rate).
pub fn rates(results: &[EpisodeResult]) -> Vec<((String, String, String), Vec<f64>)> {
    grouped(results)
        .into_iter()
        .map(|(key, by_task)| {
            let r = by_task
                .values()
                .filter_map(|eps| {
                    let judged: Vec<_> = eps.iter().filter(|r| !r.errored()).collect();
                    let done = judged.iter().filter(|r| r.success).count();
                    (!judged.is_empty()).then(|| 100.0 * done as f64 / judged.len() as f64)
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
            outcome: None,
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

    mod properties {
        use super::super::*;
        use proptest::prelude::*;

        fn outcome() -> impl Strategy<Value = Outcome> {
            prop_oneof![
                Just(Outcome::Success),
                Just(Outcome::Failure),
                Just(Outcome::Error {
                    kind: "policy".into(),
                    message: "no answer, \"quoted\", within 2 s".into()
                }),
            ]
        }

        /// Result sets as experiments give them, degenerate ones included:
        /// empty, one episode, all successes, all failures, all errors.
        fn results() -> impl Strategy<Value = Vec<EpisodeResult>> {
            let episode = (
                prop::sample::select(vec![
                    "single",
                    "iterative",
                    "iterative+k4",
                    "iterative+k4+critic@0.5",
                ]),
                prop::sample::select(vec!["pick_cube", "push_cube", "coordinated_lift_ball"]),
                prop::sample::select(vec!["third-person", "egocentric"]),
                1u64..4,
                outcome(),
                1usize..=10,
                prop_oneof![Just(0.0), 0.0..100.0f64],
            )
                .prop_map(|(method, task, view, seed, o, attempts, wall)| {
                    let success = o == Outcome::Success;
                    EpisodeResult {
                        method: method.into(),
                        task: task.into(),
                        embodiment: "ur3-bimanual".into(),
                        view: view.into(),
                        seed,
                        success,
                        attempts,
                        first_attempt_success: success && attempts == 1,
                        executions: attempts,
                        wasted_executions: attempts - 1,
                        ahead_dropped: 0,
                        videos_generated: attempts,
                        wall_time_s: wall,
                        run_dir: PathBuf::from("runs"),
                        outcome: Some(o),
                    }
                });
            prop::collection::vec(episode, 0..24)
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn every_report_is_written_and_counts_errors_apart(results in results()) {
                let short = |_: &str| None;
                let one = report_exp1(&results, &short);
                let two = report_exp2(&results);
                let stats = exp1_statistics(&results);
                prop_assert_eq!(stats.errors, results.iter().filter(|r| r.errored()).count());
                for c in &stats.configurations {
                    prop_assert!(one.contains(&c.method));
                    for t in &c.tasks {
                        prop_assert!(t.successes + t.errors <= t.episodes);
                        if let Ok(w) = &t.success {
                            prop_assert!((0.0..=1.0).contains(&w.estimate));
                        }
                    }
                }
                for t in exp2_statistics(&results) {
                    prop_assert!(two.contains(&t.method));
                    prop_assert!(t.trials.successes <= t.trials.tasks);
                }
                let methods: Vec<String> = results.iter().map(|r| r.method.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
                let rows = compare_methods(&methods, &results, 1.0);
                let first = report_first_attempt(&rows, LatencyNote::default());
                for r in &rows {
                    prop_assert!(first.contains(&r.method));
                }
                let _ = break_even(&rows);
                serde_json::to_string(&stats).map_err(|e| TestCaseError::fail(e.to_string()))?;
                serde_json::to_string(&rows).map_err(|e| TestCaseError::fail(e.to_string()))?;
                let dir = tempfile::tempdir().map_err(|e| TestCaseError::fail(e.to_string()))?;
                write_results(dir.path(), &results).map_err(|e| TestCaseError::fail(e.to_string()))?;
                let csv = std::fs::read_to_string(dir.path().join("results.csv")).map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert_eq!(csv.lines().count(), results.len() + 1);
            }
        }

        proptest! {
            // Drawing is slower: fewer cases.
            #![proptest_config(ProptestConfig::with_cases(8))]

            #[test]
            fn every_plot_is_drawn(results in results()) {
                let dir = tempfile::tempdir().map_err(|e| TestCaseError::fail(e.to_string()))?;
                plot_exp1(dir.path(), &results).map_err(|e| TestCaseError::fail(e.to_string()))?;
                plot_exp2(dir.path(), &results).map_err(|e| TestCaseError::fail(e.to_string()))?;
                let methods: Vec<String> = results.iter().map(|r| r.method.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
                plot_critic_accuracy(dir.path(), &compare_methods(&methods, &results, 1.0)).map_err(|e| TestCaseError::fail(e.to_string()))?;
            }
        }
    }
}
