//! Mean imputation of missing features, as scikit-learn's `SimpleImputer`.

use serde::{Deserialize, Serialize};

/// The training mean of every feature, used in place of missing values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanImputer {
    /// Mean per feature over the rows where it was present (0 if never).
    pub means: Vec<f32>,
}

impl MeanImputer {
    /// Learns the means from training rows (NaN marks a missing value).
    pub fn fit(rows: &[Vec<f32>]) -> Self {
        let n = rows.first().map_or(0, Vec::len);
        let means = (0..n)
            .map(|f| {
                let (sum, count) = rows
                    .iter()
                    .map(|r| r[f])
                    .filter(|v| v.is_finite())
                    .fold((0.0f64, 0usize), |(s, c), v| (s + v as f64, c + 1));
                if count == 0 {
                    0.0
                } else {
                    (sum / count as f64) as f32
                }
            })
            .collect();
        Self { means }
    }

    /// Replaces the missing values of `row` with the means.
    pub fn apply(&self, row: &mut [f32]) {
        for (v, m) in row.iter_mut().zip(&self.means) {
            if !v.is_finite() {
                *v = *m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_missing_values_with_training_means() {
        let rows = vec![
            vec![1.0, f32::NAN, f32::NAN],
            vec![3.0, 4.0, f32::NAN],
            vec![f32::NAN, 8.0, f32::NAN],
        ];
        let imp = MeanImputer::fit(&rows);
        assert_eq!(imp.means, vec![2.0, 6.0, 0.0]);
        let mut r = vec![f32::NAN, 1.0, f32::NAN];
        imp.apply(&mut r);
        assert_eq!(r, vec![2.0, 1.0, 0.0]);
    }
}
