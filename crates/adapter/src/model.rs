//! The trained adapter as a file: which embodiment and view it is for, the
//! imputer and the regressor.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::imputer::MeanImputer;
use crate::regressor::MultiOutputGbm;
use crate::AdapterError;

/// Everything needed to map features to joints, saved as JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdapterModel {
    /// Embodiment the model was trained for.
    pub embodiment: String,
    /// Camera view it was trained on.
    pub view: String,
    /// Feature names, in input order.
    pub feature_names: Vec<String>,
    /// Joint names, in output order.
    pub joint_names: Vec<String>,
    /// Mean imputation of missing features.
    pub imputer: MeanImputer,
    /// The regressor.
    pub regressor: MultiOutputGbm,
}

impl AdapterModel {
    /// Joint positions for one frame's features (NaN where missing).
    pub fn predict(&self, features: &[f32]) -> Vec<f64> {
        let mut row = features.to_vec();
        self.imputer.apply(&mut row);
        self.regressor.predict(&row)
    }

    /// Writes the model to `path`.
    pub fn save(&self, path: &Path) -> Result<(), AdapterError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = path.with_extension("json.partial");
        std::fs::write(&tmp, serde_json::to_vec(self)?)?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    }

    /// Reads a model written by [`AdapterModel::save`].
    pub fn load(path: &Path) -> Result<Self, AdapterError> {
        let bytes = std::fs::read(path)
            .map_err(|err| AdapterError::Data(format!("{}: {err}", path.display())))?;
        let model: Self = serde_json::from_slice(&bytes).map_err(|err| {
            AdapterError::Data(format!("{} is not an adapter model: {err}", path.display()))
        })?;
        if model.regressor.outputs.len() != model.joint_names.len()
            || model.imputer.means.len() != model.feature_names.len()
            || model.regressor.bins.feature_count() != model.feature_names.len()
        {
            return Err(AdapterError::Data(format!(
                "{}: model sizes disagree with its joint and feature names",
                path.display()
            )));
        }
        // Every split must test a real feature and point at real nodes, so a
        // damaged file cannot make prediction index out of bounds.
        let features = model.feature_names.len();
        for output in &model.regressor.outputs {
            for tree in &output.trees {
                let n = tree.nodes.len();
                let sound = n > 0
                    && tree.nodes.iter().all(|node| {
                        node.left == 0
                            || ((node.feature as usize) < features
                                && (node.left as usize) < n
                                && (node.right as usize) < n)
                    });
                if !sound {
                    return Err(AdapterError::Data(format!(
                        "{}: a tree refers to a feature or node that does not exist",
                        path.display()
                    )));
                }
            }
        }
        Ok(model)
    }
}
