//! The paper's statistics recomputed from its published tables.

use serde::{Deserialize, Serialize};

use crate::published::{MAX_ATTEMPTS, TABLE_I, TABLE_II, TABLE_III};
use crate::stats::{
    defined_or_why, kaplan_meier, mean, mean_t_interval, one_way_anova, show, Anova, Interval,
    Stat, SurvivalStep,
};

/// Iterative-trial statistics of one platform (Table III).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialSummary {
    /// Platform name.
    pub platform: String,
    /// Tasks solved within the budget.
    pub successes: usize,
    /// Tasks tried.
    pub tasks: usize,
    /// Tasks solved at the first attempt.
    pub first_attempt_successes: usize,
    /// Mean attempts over the solved tasks (not defined when none was).
    #[serde(with = "defined_or_why")]
    pub mean_attempts_over_successes: Stat<f64>,
    /// Fraction of tasks still unsolved after each attempt.
    #[serde(with = "defined_or_why")]
    pub survival: Stat<Vec<SurvivalStep>>,
}

impl TrialSummary {
    /// Summarises attempts-to-success per task (`None`: not solved within
    /// `max_attempts`, censored there).
    pub fn from_attempts(platform: &str, attempts: &[Option<u32>], max_attempts: u32) -> Self {
        let solved: Vec<u32> = attempts.iter().flatten().copied().collect();
        let observations: Vec<(f64, bool)> = attempts
            .iter()
            .map(|a| match a {
                Some(n) => (*n as f64, true),
                None => (max_attempts as f64, false),
            })
            .collect();
        Self {
            platform: platform.to_string(),
            successes: solved.len(),
            tasks: attempts.len(),
            first_attempt_successes: solved.iter().filter(|&&n| n == 1).count(),
            mean_attempts_over_successes: mean(
                &solved.iter().map(|&n| f64::from(n)).collect::<Vec<_>>(),
            )
            .map_err(|_| crate::stats::NotDefined {
                why: "no task was solved".into(),
            }),
            survival: kaplan_meier(&observations, 0.95),
        }
    }
}

impl TrialSummary {
    /// "final success 8/10, first-attempt 3/10, mean attempts over
    /// successes 2.25".
    pub fn outcome_text(&self) -> String {
        format!(
            "final success {}/{}, first-attempt {}/{}, mean attempts over successes {}",
            self.successes,
            self.tasks,
            self.first_attempt_successes,
            self.tasks,
            show(&self.mean_attempts_over_successes, |m| format!("{m:.2}"))
        )
    }
}

/// Everything `eval paper` reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperStatistics {
    /// One-way ANOVA of success rate by method (Table I).
    #[serde(with = "defined_or_why")]
    pub method_effect: Stat<Anova>,
    /// One-way ANOVA of success rate by platform (Table II).
    #[serde(with = "defined_or_why")]
    pub platform_effect: Stat<Anova>,
    /// Mean success rate over tasks per method, with a t-based 95% CI (percent).
    pub method_means: Vec<(String, Interval)>,
    /// The same per platform.
    pub platform_means: Vec<(String, Interval)>,
    /// Table III per platform.
    pub trials: Vec<TrialSummary>,
}

/// Recomputes the paper's statistics from its tables.
pub fn recompute() -> PaperStatistics {
    let groups =
        |rows: &[(&str, [f64; 13])]| rows.iter().map(|(_, r)| r.to_vec()).collect::<Vec<_>>();
    // Thirteen published rates a row: every mean has its interval.
    let means = |rows: &[(&str, [f64; 13])]| {
        rows.iter()
            .filter_map(|(name, r)| Some((name.to_string(), mean_t_interval(r, 0.95).ok()?)))
            .collect()
    };
    PaperStatistics {
        method_effect: one_way_anova(&groups(&TABLE_I)),
        platform_effect: one_way_anova(&groups(&TABLE_II)),
        method_means: means(&TABLE_I),
        platform_means: means(&TABLE_II),
        trials: TABLE_III
            .iter()
            .map(|(p, a)| TrialSummary::from_attempts(p, a, MAX_ATTEMPTS))
            .collect(),
    }
}

impl PaperStatistics {
    /// The report printed by `eval paper`.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let anova = |name: &str, a: &Stat<Anova>| format!("{name}: {}\n", show(a, anova_text));
        s.push_str("One-way ANOVA over the 13 RLBench2 tasks (published success rates)\n");
        s.push_str(&anova("  method effect (Table I)", &self.method_effect));
        s.push_str(&anova(
            "  platform effect (Table II)",
            &self.platform_effect,
        ));
        s.push_str("\nMean success over tasks, percent, with 95% t interval\n");
        for (name, i) in self.method_means.iter().chain(&self.platform_means) {
            s.push_str(&format!(
                "  {name:<18} {:>5.1}  [{:>5.1}, {:>5.1}]\n",
                i.estimate, i.lower, i.upper
            ));
        }
        s.push_str("\nIterative physical trials (Table III)\n");
        for t in &self.trials {
            s.push_str(&format!("  {}: {}\n", t.platform, t.outcome_text()));
            s.push_str("    fraction unsolved after attempt n (95% band):");
            for k in t.survival.iter().flatten() {
                s.push_str(&format!(
                    " n={}: {:.2} [{:.2}, {:.2}];",
                    k.time, k.survival, k.lower, k.upper
                ));
            }
            s.push('\n');
        }
        s
    }
}

/// "F(4, 60) = 5.04, p = 0.0014".
pub fn anova_text(a: &Anova) -> String {
    format!(
        "F({}, {}) = {:.2}, p = {:.4}",
        a.df_between, a.df_within, a.f, a.p
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_the_papers_reported_statistics() {
        let p = recompute();
        let m = p.method_effect.clone().unwrap();
        assert_eq!((m.df_between, m.df_within), (4, 60));
        assert!((m.f - 5.04).abs() < 0.005, "{m:?}");
        assert!((m.p - 0.0014).abs() < 0.00005, "{m:?}");
        let pl = p.platform_effect.clone().unwrap();
        assert_eq!((pl.df_between, pl.df_within), (2, 36));
        assert!((pl.f - 2.01).abs() < 0.005, "{pl:?}");
        assert!((pl.p - 0.1485).abs() < 0.00005, "{pl:?}");
        let ur3 = &p.trials[0];
        assert_eq!((ur3.successes, ur3.first_attempt_successes), (8, 3));
        assert!((ur3.mean_attempts_over_successes.clone().unwrap() - 2.25).abs() < 1e-12);
        let g1 = &p.trials[1];
        assert_eq!((g1.successes, g1.first_attempt_successes), (8, 2));
        assert!((g1.mean_attempts_over_successes.clone().unwrap() - 2.75).abs() < 1e-12);
        // Two failures each: the curves end at 0.2 unsolved.
        assert!((ur3.survival.as_ref().unwrap().last().unwrap().survival - 0.2).abs() < 1e-12);
        assert!((g1.survival.as_ref().unwrap().last().unwrap().survival - 0.2).abs() < 1e-12);
        let text = p.text();
        assert!(text.contains("F(4, 60) = 5.04, p = 0.0014"), "{text}");
        assert!(text.contains("F(2, 36) = 2.01, p = 0.1485"), "{text}");
        assert!(text.contains("mean attempts over successes 2.25"));
        assert!(text.contains("mean attempts over successes 2.75"));
    }
}
