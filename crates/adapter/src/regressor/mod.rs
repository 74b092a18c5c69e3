//! Multi-output histogram gradient boosting: one boosted ensemble of
//! regression trees per output, with the bins shared by all outputs and the
//! outputs fitted in parallel.
//!
//! Written here rather than taken from a crate: of the crates measured on this
//! machine (`../shared/reference/crates.md`) none fits several outputs on
//! shared bins, and the fastest single-output ones were still slower than
//! scikit-learn. The settings mirror scikit-learn's
//! `HistGradientBoostingRegressor` (squared error, best-first trees, early
//! stopping on a held-out fraction) so results compare directly.

pub mod binning;
pub mod tree;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use binning::BinMapper;
pub use tree::{Tree, TreeParams};

/// Settings of the regressor; the defaults are the paper's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GbmParams {
    /// Most boosting iterations per output.
    pub max_iter: usize,
    /// Shrinkage of each tree.
    pub learning_rate: f64,
    /// Most leaves per tree.
    pub max_leaf_nodes: usize,
    /// Fewest training rows per leaf.
    pub min_samples_leaf: usize,
    /// L2 penalty on leaf values.
    pub l2_regularization: f64,
    /// Most bins per feature (at most 255).
    pub max_bins: usize,
    /// Stop when the validation loss stalls.
    pub early_stopping: bool,
    /// Fraction of rows held out for early stopping.
    pub validation_fraction: f64,
    /// Iterations without improvement before stopping.
    pub n_iter_no_change: usize,
    /// Smallest improvement that counts.
    pub tol: f64,
    /// Seed of the validation split.
    pub seed: u64,
}

impl Default for GbmParams {
    fn default() -> Self {
        Self {
            max_iter: 500,
            learning_rate: 0.1,
            max_leaf_nodes: 31,
            min_samples_leaf: 20,
            l2_regularization: 0.0,
            max_bins: 255,
            early_stopping: true,
            validation_fraction: 0.1,
            n_iter_no_change: 10,
            tol: 1e-7,
            seed: 0,
        }
    }
}

/// The ensemble for one output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoostedOutput {
    /// Starting prediction (the training mean).
    pub baseline: f64,
    /// Trees in boosting order.
    pub trees: Vec<Tree>,
}

impl BoostedOutput {
    fn predict(&self, x: &[f32]) -> f64 {
        self.baseline + self.trees.iter().map(|t| t.predict(x) as f64).sum::<f64>()
    }
}

/// A fitted multi-output regressor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MultiOutputGbm {
    /// Settings it was fitted with.
    pub params: GbmParams,
    /// Bins shared by all outputs.
    pub bins: BinMapper,
    /// One ensemble per output.
    pub outputs: Vec<BoostedOutput>,
}

/// Why fitting failed.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// Rows or columns do not line up.
    #[error("bad training data: {0}")]
    Shape(String),
}

/// Whether scikit-learn's early-stopping rule says stop: none of the last
/// `n` scores beat the score `n + 1` back by more than `tol`.
fn should_stop(scores: &[f64], n: usize, tol: f64) -> bool {
    if scores.len() < n + 1 {
        return false;
    }
    let reference = scores[scores.len() - n - 1] + tol;
    !scores[scores.len() - n..].iter().any(|s| *s > reference)
}

fn fit_output(
    params: &GbmParams,
    bins: &BinMapper,
    train_binned: &[u8],
    val_binned: &[u8],
    y_train: &[f64],
    y_val: &[f64],
) -> BoostedOutput {
    let features = bins.feature_count();
    let baseline = y_train.iter().sum::<f64>() / y_train.len().max(1) as f64;
    let mut raw = vec![baseline; y_train.len()];
    let mut raw_val = vec![baseline; y_val.len()];
    let thresholds = |f: usize, b: u8| bins.threshold(f, b);
    let mut grower = tree::Grower::new(
        train_binned,
        features,
        bins.edges.iter().map(|e| e.len() + 1).collect(),
        &thresholds,
        TreeParams {
            max_leaf_nodes: params.max_leaf_nodes,
            min_samples_leaf: params.min_samples_leaf,
            l2_regularization: params.l2_regularization,
            learning_rate: params.learning_rate,
        },
    );
    let val_loss = |raw_val: &[f64]| {
        -raw_val
            .iter()
            .zip(y_val)
            .map(|(p, y)| 0.5 * (p - y) * (p - y))
            .sum::<f64>()
            / y_val.len().max(1) as f64
    };
    let mut scores = vec![val_loss(&raw_val)];
    let mut trees = Vec::new();
    let mut grad = vec![0.0f32; y_train.len()];
    for _ in 0..params.max_iter {
        for ((g, p), y) in grad.iter_mut().zip(&raw).zip(y_train) {
            *g = (p - y) as f32;
        }
        let tree = grower.grow(&grad, &mut raw);
        if tree.nodes.len() == 1 && tree.nodes[0].value.abs() < 1e-12 {
            break;
        }
        if params.early_stopping && !y_val.is_empty() {
            for (k, p) in raw_val.iter_mut().enumerate() {
                *p += tree.predict_binned(&val_binned[k * features..(k + 1) * features]) as f64;
            }
            trees.push(tree);
            scores.push(val_loss(&raw_val));
            if should_stop(&scores, params.n_iter_no_change, params.tol) {
                break;
            }
        } else {
            trees.push(tree);
        }
    }
    BoostedOutput { baseline, trees }
}

impl MultiOutputGbm {
    /// Fits one ensemble per column of `y` on the rows of `x`.
    pub fn fit(x: &[Vec<f32>], y: &[Vec<f64>], params: GbmParams) -> Result<Self, FitError> {
        if x.len() != y.len() || x.is_empty() {
            return Err(FitError::Shape(format!(
                "{} feature rows, {} target rows",
                x.len(),
                y.len()
            )));
        }
        let features = x[0].len();
        let outputs = y[0].len();
        if x.iter().any(|r| r.len() != features) || y.iter().any(|r| r.len() != outputs) {
            return Err(FitError::Shape("rows of different lengths".into()));
        }
        let mut order: Vec<usize> = (0..x.len()).collect();
        let n_val = if params.early_stopping {
            ((x.len() as f64) * params.validation_fraction).round() as usize
        } else {
            0
        };
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(params.seed));
        let (val_idx, train_idx) = order.split_at(n_val);
        let pick = |idx: &[usize]| idx.iter().map(|&i| x[i].clone()).collect::<Vec<_>>();
        let (x_train, x_val) = (pick(train_idx), pick(val_idx));
        let bins = BinMapper::fit(&x_train, features, params.max_bins);
        let train_binned = bins.transform(&x_train);
        let val_binned = bins.transform(&x_val);
        let fitted = (0..outputs)
            .into_par_iter()
            .map(|o| {
                let yt: Vec<f64> = train_idx.iter().map(|&i| y[i][o]).collect();
                let yv: Vec<f64> = val_idx.iter().map(|&i| y[i][o]).collect();
                fit_output(&params, &bins, &train_binned, &val_binned, &yt, &yv)
            })
            .collect();
        Ok(Self {
            params,
            bins,
            outputs: fitted,
        })
    }

    /// Predicts every output for one row of raw features.
    pub fn predict(&self, x: &[f32]) -> Vec<f64> {
        self.outputs.iter().map(|o| o.predict(x)).collect()
    }

    /// Iterations kept per output (after early stopping).
    pub fn iterations(&self) -> Vec<usize> {
        self.outputs.iter().map(|o| o.trees.len()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize, seed: u64) -> (Vec<Vec<f32>>, Vec<Vec<f64>>) {
        use rand::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut x = Vec::new();
        let mut y = Vec::new();
        for _ in 0..n {
            let r: Vec<f32> = (0..5).map(|_| rng.random_range(-1.0..1.0)).collect();
            let a = (r[0] as f64 * 2.0).sin() + r[1] as f64 * r[2] as f64;
            let b = (r[3] as f64).powi(2) - r[4] as f64;
            x.push(r);
            y.push(vec![a, b]);
        }
        (x, y)
    }

    #[test]
    fn learns_smooth_targets_far_better_than_the_mean() {
        let (x, y) = data(4000, 1);
        let (xt, yt) = data(1000, 2);
        let model = MultiOutputGbm::fit(&x, &y, GbmParams::default()).unwrap();
        for o in 0..2 {
            let mean = y.iter().map(|r| r[o]).sum::<f64>() / y.len() as f64;
            let mae_model: f64 = xt
                .iter()
                .zip(&yt)
                .map(|(r, t)| (model.predict(r)[o] - t[o]).abs())
                .sum::<f64>()
                / 1000.0;
            let mae_mean: f64 = yt.iter().map(|t| (mean - t[o]).abs()).sum::<f64>() / 1000.0;
            assert!(
                mae_model < 0.2 * mae_mean,
                "output {o}: {mae_model} vs {mae_mean}"
            );
        }
        // Early stopping ended some outputs before the cap or all ran to it.
        assert!(model.iterations().iter().all(|&n| n > 10 && n <= 500));
    }

    #[test]
    fn leaves_hold_at_least_min_samples() {
        let (x, y) = data(500, 3);
        let params = GbmParams {
            max_iter: 5,
            early_stopping: false,
            ..Default::default()
        };
        let model = MultiOutputGbm::fit(&x, &y, params).unwrap();
        let bins = model.bins.transform(&x);
        for tree in &model.outputs[0].trees {
            let mut counts = std::collections::HashMap::new();
            for r in bins.chunks(5) {
                let mut i = 0;
                while tree.nodes[i].left != 0 {
                    let n = tree.nodes[i];
                    i = if r[n.feature as usize] <= n.bin {
                        n.left
                    } else {
                        n.right
                    } as usize;
                }
                *counts.entry(i).or_insert(0) += 1;
            }
            assert!(counts.values().all(|&c| c >= 20), "{counts:?}");
            assert!(counts.len() <= 31);
        }
    }

    #[test]
    fn early_stopping_rule_matches_scikit_learn() {
        assert!(!should_stop(&[-3.0, -2.0, -1.0], 2, 0.0));
        assert!(should_stop(&[-1.0, -1.0, -1.0], 2, 0.0));
        assert!(!should_stop(&[-1.0, -1.0, -0.5], 2, 0.0));
    }

    #[test]
    fn rejects_mismatched_rows() {
        assert!(MultiOutputGbm::fit(&[vec![1.0]], &[], GbmParams::default()).is_err());
    }
}
