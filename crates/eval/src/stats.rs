//! The statistics of the paper's evaluation: binomial and mean confidence
//! intervals, one-way ANOVA, and the Kaplan-Meier survival estimate.
//!
//! Every statistic is defined or says why not ([`NotDefined`]): all
//! successes, one group, one episode, zero variance and empty input are
//! ordinary results of small experiments, never a panic.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, FisherSnedecor, Normal, StudentsT};

/// Why a statistic is not defined for the data it was given (the words
/// the report and `statistics.json` show).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("not defined ({why})")]
pub struct NotDefined {
    /// Why, in a few words ("no variance within groups").
    pub why: String,
}

impl NotDefined {
    fn new(why: impl Into<String>) -> Self {
        Self { why: why.into() }
    }
}

/// A statistic, or why it is not defined.
pub type Stat<T> = Result<T, NotDefined>;

/// A statistic as text: `shown` of its value, or "not defined (why)".
pub fn show<T>(stat: &Stat<T>, shown: impl FnOnce(&T) -> String) -> String {
    match stat {
        Ok(v) => shown(v),
        Err(e) => e.to_string(),
    }
}

/// Serialises a [`Stat`] as its value, or as `{"not_defined": WHY}`
/// (`#[serde(with = "pa_eval::stats::defined_or_why")]`).
pub mod defined_or_why {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use super::{NotDefined, Stat};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Shown<T> {
        Why { not_defined: String },
        Value(T),
    }

    /// Writes the value, or `{"not_defined": WHY}`.
    pub fn serialize<T: Serialize, S: Serializer>(stat: &Stat<T>, s: S) -> Result<S::Ok, S::Error> {
        match stat {
            Ok(v) => Shown::Value(v).serialize(s),
            Err(e) => Shown::<&T>::Why {
                not_defined: e.why.clone(),
            }
            .serialize(s),
        }
    }

    /// Reads what [`serialize`] wrote.
    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Stat<T>, D::Error> {
        Ok(match Shown::deserialize(d)? {
            Shown::Value(v) => Ok(v),
            Shown::Why { not_defined } => Err(NotDefined { why: not_defined }),
        })
    }
}

/// A point estimate with a two-sided confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// The estimate.
    pub estimate: f64,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
}

/// The standard normal quantile for a two-sided interval of `confidence`.
fn z(confidence: f64) -> Stat<f64> {
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(NotDefined::new(format!(
            "a confidence of {confidence} is not between 0 and 1"
        )));
    }
    Ok(Normal::standard().inverse_cdf(0.5 + confidence / 2.0))
}

fn all_finite(values: &[f64]) -> Stat<()> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(NotDefined::new(format!("a value is {v}"))),
        None => Ok(()),
    }
}

/// Wilson score interval for `successes` out of `trials`; sound at 0 and
/// at `trials` successes, where the normal approximation is not.
pub fn wilson(successes: usize, trials: usize, confidence: f64) -> Stat<Interval> {
    if trials == 0 {
        return Err(NotDefined::new("no episodes"));
    }
    if successes > trials {
        return Err(NotDefined::new(format!(
            "{successes} successes of {trials} trials"
        )));
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z = z(confidence)?;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Ok(Interval {
        estimate: p,
        lower: (centre - half).clamp(0.0, p),
        upper: (centre + half).clamp(p, 1.0),
    })
}

/// Mean with a Student-t confidence interval (needs two values or more;
/// values that are all equal give an interval of no width).
pub fn mean_t_interval(values: &[f64], confidence: f64) -> Stat<Interval> {
    let n = values.len();
    if n < 2 {
        return Err(NotDefined::new(format!(
            "a t interval needs two values or more, got {n}"
        )));
    }
    all_finite(values)?;
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    z(confidence)?;
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .map_err(|e| NotDefined::new(e.to_string()))?
        .inverse_cdf(0.5 + confidence / 2.0);
    let half = t * (var / n as f64).sqrt();
    if !(mean.is_finite() && half.is_finite()) {
        return Err(NotDefined::new("the values are too large to sum"));
    }
    Ok(Interval {
        estimate: mean,
        lower: mean - half,
        upper: mean + half,
    })
}

/// The mean of `values`, when there is one.
pub fn mean(values: &[f64]) -> Stat<f64> {
    if values.is_empty() {
        return Err(NotDefined::new("no values"));
    }
    all_finite(values)?;
    let m = values.iter().sum::<f64>() / values.len() as f64;
    if !m.is_finite() {
        return Err(NotDefined::new("the values are too large to sum"));
    }
    Ok(m)
}

/// A one-way analysis of variance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Anova {
    /// The F statistic.
    pub f: f64,
    /// Degrees of freedom between groups.
    pub df_between: usize,
    /// Degrees of freedom within groups.
    pub df_within: usize,
    /// Upper-tail probability of `f` under the F distribution.
    pub p: f64,
}

/// One-way ANOVA over `groups`: at least two, none empty, more values
/// than groups, and some variance within the groups (without it F is
/// infinite or 0/0: every episode of a group ending alike, say).
pub fn one_way_anova(groups: &[Vec<f64>]) -> Stat<Anova> {
    let k = groups.len();
    let n: usize = groups.iter().map(Vec::len).sum();
    if k < 2 {
        return Err(NotDefined::new(format!(
            "ANOVA needs two groups or more, got {k}"
        )));
    }
    if groups.iter().any(Vec::is_empty) {
        return Err(NotDefined::new("a group has no values"));
    }
    if n <= k {
        return Err(NotDefined::new(format!(
            "ANOVA needs more values than groups, got {n} values in {k} groups"
        )));
    }
    for g in groups {
        all_finite(g)?;
    }
    let grand = groups.iter().flatten().sum::<f64>() / n as f64;
    let (mut between, mut within) = (0.0, 0.0);
    for g in groups {
        let m = g.iter().sum::<f64>() / g.len() as f64;
        between += g.len() as f64 * (m - grand).powi(2);
        within += g.iter().map(|v| (v - m).powi(2)).sum::<f64>();
    }
    // Sums of squares this small relative to the values are rounding.
    let scale = groups.iter().flatten().map(|v| v * v).sum::<f64>().max(1.0);
    if !(scale.is_finite() && within.is_finite() && between.is_finite()) {
        return Err(NotDefined::new("the values are too large to sum"));
    }
    if within <= scale * 1e-12 {
        return Err(NotDefined::new(if between <= scale * 1e-12 {
            "every value is the same"
        } else {
            "no variance within groups"
        }));
    }
    let (df_b, df_w) = (k - 1, n - k);
    let f = (between / df_b as f64) / (within / df_w as f64);
    if !f.is_finite() {
        return Err(NotDefined::new("the values are too large to sum"));
    }
    let p = FisherSnedecor::new(df_b as f64, df_w as f64)
        .map_err(|e| NotDefined::new(e.to_string()))?
        .sf(f);
    Ok(Anova {
        f,
        df_between: df_b,
        df_within: df_w,
        p,
    })
}

/// One step of a Kaplan-Meier curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SurvivalStep {
    /// Time of the step (here: the attempt number).
    pub time: f64,
    /// Subjects still at risk just before `time`.
    pub at_risk: usize,
    /// Events at `time` (here: tasks solved at that attempt).
    pub events: usize,
    /// Estimated survival (fraction still unsolved) just after `time`.
    pub survival: f64,
    /// Lower bound of the pointwise confidence band.
    pub lower: f64,
    /// Upper bound of the band.
    pub upper: f64,
}

/// The Kaplan-Meier estimate from `(time, event)` pairs, where `event` is
/// false for a censored subject (a task not solved within the attempt
/// budget). The band is the log-log ("exponential Greenwood") interval.
/// No steps when nothing was solved (the curve stays at 1).
pub fn kaplan_meier(observations: &[(f64, bool)], confidence: f64) -> Stat<Vec<SurvivalStep>> {
    if observations.is_empty() {
        return Err(NotDefined::new("no episodes"));
    }
    if let Some(t) = observations.iter().find(|o| !o.0.is_finite()) {
        return Err(NotDefined::new(format!("a time is {}", t.0)));
    }
    let z = z(confidence)?;
    let mut times: Vec<f64> = observations.iter().filter(|o| o.1).map(|o| o.0).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let (mut survival, mut greenwood) = (1.0, 0.0);
    let mut steps = Vec::new();
    for t in times {
        let at_risk = observations.iter().filter(|o| o.0 >= t).count();
        let events = observations.iter().filter(|o| o.1 && o.0 == t).count();
        let (n, d) = (at_risk as f64, events as f64);
        survival *= 1.0 - d / n;
        if at_risk > events {
            greenwood += d / (n * (n - d));
        }
        let (lower, upper) = if survival > 0.0 && survival < 1.0 {
            let log_s = survival.ln();
            let se = greenwood.sqrt() / log_s.abs();
            let c = (-log_s).ln();
            ((-(c + z * se).exp()).exp(), (-(c - z * se).exp()).exp())
        } else {
            (survival, survival)
        };
        steps.push(SurvivalStep {
            time: t,
            at_risk,
            events,
            survival,
            lower,
            upper,
        });
    }
    Ok(steps)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference values: SciPy 1.17.1 (scipy.stats.f_oneway,
    // scipy.stats.t.interval) for the ANOVA and the t interval; the Wilson
    // bounds from a separate Python implementation of the score formula
    // (checked against the hand computation in the comment); Kaplan-Meier
    // worked by hand.

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn wilson_matches_the_formula_worked_by_hand() {
        // 8 of 10, 95%: centre (0.8 + 1.9208/10)/(1.38415) = 0.71674,
        // half 1.95996/1.38415 * sqrt(0.016 + 0.0096) = 0.22657.
        let w = wilson(8, 10, 0.95).unwrap();
        assert!(close(w.lower, 0.49016, 1e-4), "{w:?}");
        assert!(close(w.upper, 0.94331, 1e-4), "{w:?}");
        // No successes still gives a non-empty interval above 0.
        let zero = wilson(0, 30, 0.95).unwrap();
        assert!(close(zero.lower, 0.0, 1e-12));
        assert!(close(zero.upper, 0.11351, 1e-4), "{zero:?}");
        assert!(wilson(1, 0, 0.95).is_err());
        assert!(wilson(3, 2, 0.95).is_err());
    }

    #[test]
    fn t_interval_matches_scipy() {
        // scipy.stats.t.interval(0.95, 4, loc=3, scale=sem([1,2,3,4,5]))
        let i = mean_t_interval(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.95).unwrap();
        assert!(close(i.estimate, 3.0, 1e-12));
        assert!(close(i.lower, 1.036757, 1e-5), "{i:?}");
        assert!(close(i.upper, 4.963243, 1e-5), "{i:?}");
        assert!(mean_t_interval(&[1.0], 0.95).is_err());
    }

    #[test]
    fn anova_matches_scipy() {
        // scipy.stats.f_oneway([1,2,3], [2,3,4], [5,6,7]) -> F 13.0, p 0.006591
        let a = one_way_anova(&[
            vec![1.0, 2.0, 3.0],
            vec![2.0, 3.0, 4.0],
            vec![5.0, 6.0, 7.0],
        ])
        .unwrap();
        assert!(close(a.f, 13.0, 1e-9), "{a:?}");
        assert_eq!((a.df_between, a.df_within), (2, 6));
        assert!(close(a.p, 0.0065918, 1e-6), "{a:?}");
        assert!(one_way_anova(&[vec![1.0]]).is_err());
    }

    #[test]
    fn kaplan_meier_matches_the_hand_computation() {
        // Solved at attempts 1, 1, 1, 2, 3, 3, 3, 4; two never (censored at 10).
        let obs: Vec<(f64, bool)> = [1, 1, 1, 2, 3, 3, 3, 4]
            .iter()
            .map(|&t| (t as f64, true))
            .chain([(10.0, false), (10.0, false)])
            .collect();
        let km = kaplan_meier(&obs, 0.95).unwrap();
        let s: Vec<f64> = km.iter().map(|k| k.survival).collect();
        // 1 - 3/10 = 0.7; * (1 - 1/7) = 0.6; * (1 - 3/6) = 0.3; * (1 - 1/3) = 0.2.
        for (got, want) in s.iter().zip([0.7, 0.6, 0.3, 0.2]) {
            assert!(close(*got, want, 1e-12), "{s:?}");
        }
        assert_eq!(km[2].at_risk, 6);
        // Greenwood at t = 1: 3 / (10 * 7); log-log band around 0.7.
        let g: f64 = 3.0 / 70.0;
        let se = g.sqrt() / 0.7f64.ln().abs();
        let c = (-(0.7f64.ln())).ln();
        let z = 1.959964;
        assert!(close(km[0].lower, (-(c + z * se).exp()).exp(), 1e-5));
        assert!(close(km[0].upper, (-(c - z * se).exp()).exp(), 1e-5));
        assert!(km
            .iter()
            .all(|k| k.lower <= k.survival && k.survival <= k.upper));
    }

    #[test]
    fn degenerate_data_is_not_defined_and_says_why() {
        // Every episode of each group ended alike: the panic of issue 33.
        let a = one_way_anova(&[vec![100.0, 100.0], vec![100.0, 100.0]]).unwrap_err();
        assert_eq!(a.to_string(), "not defined (every value is the same)");
        let a = one_way_anova(&[vec![100.0, 100.0], vec![0.0, 0.0]]).unwrap_err();
        assert_eq!(a.why, "no variance within groups");
        assert!(one_way_anova(&[]).is_err());
        assert!(one_way_anova(&[vec![], vec![1.0, 2.0]]).is_err());
        assert!(one_way_anova(&[vec![1.0, f64::NAN], vec![1.0, 2.0]]).is_err());
        // Equal values: a defined interval of no width.
        let i = mean_t_interval(&[50.0, 50.0, 50.0], 0.95).unwrap();
        assert_eq!((i.lower, i.estimate, i.upper), (50.0, 50.0, 50.0));
        assert!(mean_t_interval(&[], 0.95).is_err());
        assert!(mean(&[]).is_err());
        assert!(wilson(2, 2, 1.0).is_err(), "a confidence of 1");
        assert!(kaplan_meier(&[], 0.95).is_err());
        // Nothing solved: no steps, the curve stays at 1.
        assert_eq!(kaplan_meier(&[(10.0, false)], 0.95).unwrap(), vec![]);
        // Everything solved at once.
        let all = kaplan_meier(&[(1.0, true), (1.0, true)], 0.95).unwrap();
        assert_eq!(
            (all[0].survival, all[0].lower, all[0].upper),
            (0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn not_defined_is_written_and_read_as_its_reason() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct S {
            #[serde(with = "defined_or_why")]
            anova: Stat<Anova>,
            #[serde(with = "defined_or_why")]
            mean: Stat<f64>,
        }
        let s = S {
            anova: one_way_anova(&[vec![1.0, 1.0], vec![1.0, 1.0]]),
            mean: Ok(2.5),
        };
        let json = serde_json::to_string(&s).unwrap();
        assert_eq!(
            json,
            r#"{"anova":{"not_defined":"every value is the same"},"mean":2.5}"#
        );
        assert_eq!(serde_json::from_str::<S>(&json).unwrap(), s);
    }

    mod properties {
        use super::super::*;
        use proptest::prelude::*;

        /// Values as experiments give them: rates in percent (often all 0
        /// or all 100), attempt counts, and now and then anything at all.
        fn value() -> impl Strategy<Value = f64> {
            prop_oneof![
                Just(0.0),
                Just(100.0),
                (0u32..=10).prop_map(f64::from),
                0.0..=100.0f64,
                any::<f64>(),
            ]
        }

        fn groups() -> impl Strategy<Value = Vec<Vec<f64>>> {
            prop::collection::vec(prop::collection::vec(value(), 0..6), 0..5)
        }

        proptest! {
            #[test]
            fn anova_is_defined_with_a_probability_or_says_why(g in groups()) {
                match one_way_anova(&g) {
                    Ok(a) => {
                        prop_assert!(a.f.is_finite() && a.f >= 0.0, "{a:?}");
                        prop_assert!((0.0..=1.0).contains(&a.p), "{a:?}");
                    }
                    Err(e) => prop_assert!(!e.why.is_empty()),
                }
            }

            #[test]
            fn t_interval_holds_its_mean_or_says_why(v in prop::collection::vec(value(), 0..8), c in prop_oneof![Just(0.95), any::<f64>()]) {
                match mean_t_interval(&v, c) {
                    Ok(i) => prop_assert!(i.lower <= i.estimate && i.estimate <= i.upper, "{i:?}"),
                    Err(e) => prop_assert!(!e.why.is_empty()),
                }
                if let Ok(m) = mean(&v) {
                    prop_assert!(m.is_finite());
                }
            }

            #[test]
            fn wilson_lies_within_zero_and_one_or_says_why(k in 0usize..40, n in 0usize..40) {
                match wilson(k, n, 0.95) {
                    Ok(w) => prop_assert!(0.0 <= w.lower && w.lower <= w.estimate && w.estimate <= w.upper && w.upper <= 1.0, "{w:?}"),
                    Err(_) => prop_assert!(n == 0 || k > n),
                }
            }

            #[test]
            fn kaplan_meier_falls_within_its_band_or_says_why(
                obs in prop::collection::vec((prop_oneof![(1u32..=10).prop_map(f64::from), any::<f64>()], any::<bool>()), 0..12)
            ) {
                match kaplan_meier(&obs, 0.95) {
                    Ok(steps) => {
                        let mut last = 1.0;
                        for s in &steps {
                            prop_assert!(s.survival <= last && s.survival >= 0.0, "{steps:?}");
                            prop_assert!(s.lower <= s.survival && s.survival <= s.upper, "{s:?}");
                            prop_assert!(s.events <= s.at_risk);
                            last = s.survival;
                        }
                    }
                    Err(e) => prop_assert!(!e.why.is_empty()),
                }
            }
        }
    }
}
