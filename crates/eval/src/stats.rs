//! The statistics of the paper's evaluation: binomial and mean confidence
//! intervals, one-way ANOVA, and the Kaplan-Meier survival estimate.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, FisherSnedecor, Normal, StudentsT};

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
fn z(confidence: f64) -> f64 {
    Normal::standard().inverse_cdf(0.5 + confidence / 2.0)
}

/// Wilson score interval for `successes` out of `trials`; sound at 0 and
/// at `trials` successes, where the normal approximation is not.
pub fn wilson(successes: usize, trials: usize, confidence: f64) -> Option<Interval> {
    if trials == 0 || successes > trials {
        return None;
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z = z(confidence);
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(Interval {
        estimate: p,
        lower: (centre - half).max(0.0),
        upper: (centre + half).min(1.0),
    })
}

/// Mean with a Student-t confidence interval (needs two values or more).
pub fn mean_t_interval(values: &[f64], confidence: f64) -> Option<Interval> {
    let n = values.len();
    if n < 2 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .ok()?
        .inverse_cdf(0.5 + confidence / 2.0);
    let half = t * (var / n as f64).sqrt();
    Some(Interval {
        estimate: mean,
        lower: mean - half,
        upper: mean + half,
    })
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

/// One-way ANOVA over `groups` (at least two, with more values than groups).
pub fn one_way_anova(groups: &[Vec<f64>]) -> Option<Anova> {
    let k = groups.len();
    let n: usize = groups.iter().map(Vec::len).sum();
    if k < 2 || n <= k || groups.iter().any(Vec::is_empty) {
        return None;
    }
    let grand = groups.iter().flatten().sum::<f64>() / n as f64;
    let (mut between, mut within) = (0.0, 0.0);
    for g in groups {
        let m = g.iter().sum::<f64>() / g.len() as f64;
        between += g.len() as f64 * (m - grand).powi(2);
        within += g.iter().map(|v| (v - m).powi(2)).sum::<f64>();
    }
    let (df_b, df_w) = (k - 1, n - k);
    let f = (between / df_b as f64) / (within / df_w as f64);
    let p = FisherSnedecor::new(df_b as f64, df_w as f64).ok()?.sf(f);
    Some(Anova {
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
pub fn kaplan_meier(observations: &[(f64, bool)], confidence: f64) -> Vec<SurvivalStep> {
    let mut times: Vec<f64> = observations.iter().filter(|o| o.1).map(|o| o.0).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let z = z(confidence);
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
    steps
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
        assert!(wilson(1, 0, 0.95).is_none());
        assert!(wilson(3, 2, 0.95).is_none());
    }

    #[test]
    fn t_interval_matches_scipy() {
        // scipy.stats.t.interval(0.95, 4, loc=3, scale=sem([1,2,3,4,5]))
        let i = mean_t_interval(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.95).unwrap();
        assert!(close(i.estimate, 3.0, 1e-12));
        assert!(close(i.lower, 1.036757, 1e-5), "{i:?}");
        assert!(close(i.upper, 4.963243, 1e-5), "{i:?}");
        assert!(mean_t_interval(&[1.0], 0.95).is_none());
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
        assert!(one_way_anova(&[vec![1.0]]).is_none());
    }

    #[test]
    fn kaplan_meier_matches_the_hand_computation() {
        // Solved at attempts 1, 1, 1, 2, 3, 3, 3, 4; two never (censored at 10).
        let obs: Vec<(f64, bool)> = [1, 1, 1, 2, 3, 3, 3, 4]
            .iter()
            .map(|&t| (t as f64, true))
            .chain([(10.0, false), (10.0, false)])
            .collect();
        let km = kaplan_meier(&obs, 0.95);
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
}
