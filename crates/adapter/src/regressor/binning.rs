//! Quantile binning shared by every output: each feature is cut into at most
//! 255 bins once, and all trees split on bin indices.

use serde::{Deserialize, Serialize};

/// Largest number of bins per feature (bin indices fit a byte).
pub const MAX_BINS: usize = 255;

/// Per-feature bin edges: a value `x` falls in bin `b` when
/// `edges[b - 1] < x <= edges[b]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BinMapper {
    /// Ascending upper edges of every bin but the last, per feature.
    pub edges: Vec<Vec<f32>>,
}

impl BinMapper {
    /// Fits at most `max_bins` (2 to [`MAX_BINS`]) bins per column of `rows`.
    pub fn fit(rows: &[Vec<f32>], feature_count: usize, max_bins: usize) -> Self {
        let max_bins = max_bins.clamp(2, MAX_BINS);
        let edges = (0..feature_count)
            .map(|f| {
                let mut v: Vec<f32> = rows
                    .iter()
                    .map(|r| r[f])
                    .filter(|x| x.is_finite())
                    .collect();
                v.sort_by(f32::total_cmp);
                v.dedup();
                if v.len() <= max_bins {
                    v.windows(2).map(|w| w[0] + (w[1] - w[0]) / 2.0).collect()
                } else {
                    let mut e: Vec<f32> = (1..max_bins)
                        .map(|k| {
                            let i = k * v.len() / max_bins;
                            v[i - 1] + (v[i] - v[i - 1]) / 2.0
                        })
                        .collect();
                    e.dedup();
                    e
                }
            })
            .collect();
        Self { edges }
    }

    /// Number of features.
    pub fn feature_count(&self) -> usize {
        self.edges.len()
    }

    /// Bin index of `x` for feature `f`.
    #[inline]
    pub fn bin(&self, f: usize, x: f32) -> u8 {
        self.edges[f].partition_point(|&e| e < x) as u8
    }

    /// Bins every row into one row-major byte matrix (`rows.len() * features`).
    pub fn transform(&self, rows: &[Vec<f32>]) -> Vec<u8> {
        let n = self.feature_count();
        let mut out = Vec::with_capacity(rows.len() * n);
        for r in rows {
            out.extend((0..n).map(|f| self.bin(f, r[f])));
        }
        out
    }

    /// The value a split at bin `b` of feature `f` compares against.
    pub fn threshold(&self, f: usize, b: u8) -> f32 {
        self.edges[f]
            .get(b as usize)
            .copied()
            .unwrap_or(f32::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_respect_edges() {
        let rows: Vec<Vec<f32>> = (0..1000).map(|i| vec![i as f32, (i % 3) as f32]).collect();
        let m = BinMapper::fit(&rows, 2, MAX_BINS);
        assert!(m.edges[0].len() < MAX_BINS);
        assert_eq!(m.edges[1], vec![0.5, 1.5]);
        for r in &rows {
            for (f, &x) in r.iter().enumerate() {
                let b = m.bin(f, x);
                assert!(x <= m.threshold(f, b));
                if b > 0 {
                    assert!(x > m.threshold(f, b - 1));
                }
            }
        }
    }
}
