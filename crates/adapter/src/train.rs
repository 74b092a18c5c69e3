//! Training and evaluation of the adapter on a collection.

use std::path::Path;
use std::time::Instant;

use pa_core::Embodiment;
use serde::{Deserialize, Serialize};

use indicatif::ProgressBar;
use rayon::prelude::*;

use crate::collect::{read_csv, CsvRows};
use crate::detector::KeypointDetector;
use crate::features::{feature_names, features};
use crate::imputer::MeanImputer;
use crate::model::AdapterModel;
use crate::regressor::{GbmParams, MultiOutputGbm};
use crate::AdapterError;

/// Test error of one joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointError {
    /// Joint name.
    pub joint: String,
    /// Mean absolute error on the test set (radians; metres for grippers).
    pub mae: f64,
    /// Unit of the error.
    pub unit: String,
    /// Boosting iterations kept for this joint.
    pub iterations: usize,
}

/// What `metrics.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainMetrics {
    /// Embodiment trained for.
    pub embodiment: String,
    /// View trained on.
    pub view: String,
    /// Rows used for fitting (the regressor holds out its own validation part).
    pub train_samples: usize,
    /// Rows evaluated.
    pub test_samples: usize,
    /// Wall time of fitting the imputer and regressor, seconds.
    pub fit_time_s: f64,
    /// Regressor settings.
    pub params: GbmParams,
    /// Test error per joint.
    pub joints: Vec<JointError>,
    /// Mean of the revolute joints' test MAE, radians.
    pub mean_revolute_mae_rad: f64,
}

/// Fits the adapter on `data/train.csv`, evaluates it on `data/test.csv`.
pub fn train(
    e: &Embodiment,
    view: &str,
    data: &Path,
    params: GbmParams,
) -> Result<(AdapterModel, TrainMetrics), AdapterError> {
    let joint_names = e.joint_names();
    let train_rows = read_csv(&data.join("train.csv"), &joint_names)?;
    let test_rows = read_csv(&data.join("test.csv"), &joint_names)?;
    fit(e, view, data, train_rows, test_rows, params)
}

/// Fits like [`train`], with every row's features taken from what
/// `detector` finds in the row's frame rather than from the CSV files: the
/// adapter learns from the keypoints it will be given at run time.
pub fn train_with_detector(
    e: &Embodiment,
    view: &str,
    data: &Path,
    params: GbmParams,
    detector: &dyn KeypointDetector,
    progress: &ProgressBar,
) -> Result<(AdapterModel, TrainMetrics), AdapterError> {
    let joint_names = e.joint_names();
    let (_, y) = read_csv(&data.join("train.csv"), &joint_names)?;
    let (_, yt) = read_csv(&data.join("test.csv"), &joint_names)?;
    progress.set_length((y.len() + yt.len()) as u64);
    let x = detected_features(e, data, "train", y.len(), detector, progress)?;
    let xt = detected_features(e, data, "test", yt.len(), detector, progress)?;
    progress.finish();
    fit(e, view, data, (x, y), (xt, yt), params)
}

/// Features of the `rows` frames of a collection's split, as `detector`
/// finds their keypoints.
pub fn detected_features(
    e: &Embodiment,
    data: &Path,
    split: &str,
    rows: usize,
    detector: &dyn KeypointDetector,
    progress: &ProgressBar,
) -> Result<Vec<Vec<f32>>, AdapterError> {
    (0..rows)
        .into_par_iter()
        .map(|k| {
            let frame = crate::collect::load_frame(data, split, k)?;
            let keypoints = detector
                .detect(&frame)
                .map_err(|err| AdapterError::Data(format!("{split}_{k:05}.png: {err}")))?;
            progress.inc(1);
            Ok(features(&keypoints, &e.skeleton))
        })
        .collect()
}

fn fit(
    e: &Embodiment,
    view: &str,
    data: &Path,
    (x, y): CsvRows,
    (xt, yt): CsvRows,
    params: GbmParams,
) -> Result<(AdapterModel, TrainMetrics), AdapterError> {
    let joint_names = e.joint_names();
    let names = feature_names(e);
    if x[0].len() != names.len() {
        return Err(AdapterError::Data(format!(
            "{} has {} feature columns; {} needs {}",
            data.join("train.csv").display(),
            x[0].len(),
            e.name,
            names.len()
        )));
    }
    let started = Instant::now();
    let imputer = MeanImputer::fit(&x);
    let filled: Vec<Vec<f32>> = x
        .into_iter()
        .map(|mut r| {
            imputer.apply(&mut r);
            r
        })
        .collect();
    let regressor = MultiOutputGbm::fit(&filled, &y, params)
        .map_err(|err| AdapterError::Data(err.to_string()))?;
    let fit_time_s = started.elapsed().as_secs_f64();
    let model = AdapterModel {
        embodiment: e.name.clone(),
        view: view.to_string(),
        feature_names: names,
        joint_names: joint_names.clone(),
        imputer,
        regressor,
    };
    let mut abs_err = vec![0.0; joint_names.len()];
    for (row, target) in xt.iter().zip(&yt) {
        for (k, (p, t)) in model.predict(row).iter().zip(target).enumerate() {
            abs_err[k] += (p - t).abs();
        }
    }
    let grippers: Vec<&str> = e
        .arms
        .iter()
        .map(|a| a.gripper.joint_name.as_str())
        .collect();
    let iterations = model.regressor.iterations();
    let joints: Vec<JointError> = joint_names
        .iter()
        .enumerate()
        .map(|(k, j)| JointError {
            joint: j.clone(),
            mae: abs_err[k] / yt.len() as f64,
            unit: if grippers.contains(&j.as_str()) {
                "m"
            } else {
                "rad"
            }
            .into(),
            iterations: iterations[k],
        })
        .collect();
    let revolute: Vec<f64> = joints
        .iter()
        .filter(|j| j.unit == "rad")
        .map(|j| j.mae)
        .collect();
    let metrics = TrainMetrics {
        embodiment: e.name.clone(),
        view: view.to_string(),
        train_samples: filled.len(),
        test_samples: yt.len(),
        fit_time_s,
        params,
        mean_revolute_mae_rad: revolute.iter().sum::<f64>() / revolute.len().max(1) as f64,
        joints,
    };
    Ok((model, metrics))
}

impl TrainMetrics {
    /// The per-joint table printed after training.
    pub fn table(&self) -> String {
        let mut s = format!(
            "adapter for {} ({}): fit {:.2} s on {} samples, tested on {}\n{:<24} {:>10} {:>6}\n",
            self.embodiment,
            self.view,
            self.fit_time_s,
            self.train_samples,
            self.test_samples,
            "joint",
            "test MAE",
            "iters"
        );
        for j in &self.joints {
            s.push_str(&format!(
                "{:<24} {:>7.4} {:<3}{:>5}\n",
                j.joint, j.mae, j.unit, j.iterations
            ));
        }
        let below = self
            .joints
            .iter()
            .filter(|j| j.unit == "rad" && j.mae < 0.1)
            .count();
        let total = self.joints.iter().filter(|j| j.unit == "rad").count();
        s.push_str(&format!(
            "mean revolute MAE {:.4} rad; {below} of {total} revolute joints below 0.1 rad\n",
            self.mean_revolute_mae_rad
        ));
        s
    }
}
