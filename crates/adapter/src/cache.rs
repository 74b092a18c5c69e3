//! Trained adapters kept under a data folder, one per embodiment and view
//! (`adapters/NAME/VIEW/`), each made once when missing: a collection, then
//! the model trained on it. A cached model made for another description of
//! the embodiment, or with another feature layout, is made again.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use pa_core::Embodiment;

use crate::regressor::GbmParams;
use crate::source::KeypointSource;
use crate::{AdapterError, AdapterModel, CollectOptions, TrainMetrics};

/// Makes a training set when the cache has none: the simulator's sampler
/// (or anything else that writes a collection into `out`).
pub trait Collector {
    /// Writes a collection of `options.samples` samples for `e` into `out`.
    fn collect(
        &self,
        e: &Embodiment,
        options: &CollectOptions,
        out: &Path,
    ) -> Result<(), AdapterError>;
}

/// How the cache tells what it is doing: a line of text, and a progress
/// bar for a long stage.
pub struct Progress<'a> {
    /// Shows a line (a cache miss, a retraining and why).
    pub note: &'a dyn Fn(&str),
    /// A progress bar labelled for a stage ("collecting", "detecting").
    pub bar: &'a dyn Fn(&str) -> ProgressBar,
}

impl Progress<'_> {
    /// No output at all.
    pub fn silent() -> Progress<'static> {
        Progress {
            note: &|_| {},
            bar: &|_| ProgressBar::hidden(),
        }
    }
}

/// A trained adapter and where its keypoints come from.
#[derive(Clone, Debug)]
pub struct CachedAdapter {
    /// The model.
    pub model: AdapterModel,
    /// Its file, for the run record.
    pub model_path: PathBuf,
    /// The detector it was trained on.
    pub source: KeypointSource,
}

/// The adapters kept under one data folder.
#[derive(Clone, Debug)]
pub struct AdapterCache {
    root: PathBuf,
}

impl AdapterCache {
    /// The cache under `root` (created on first use).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// Where the adapter of `e` seen from `view` lives.
    pub fn dir(&self, e: &Embodiment, view: &str) -> PathBuf {
        self.root.join("adapters").join(&e.name).join(view)
    }

    /// The adapter that reads the simulator's markers, made first when
    /// missing (a collection of `samples` samples, then training).
    pub fn marker_adapter(
        &self,
        e: &Embodiment,
        view: &str,
        samples: usize,
        collector: &dyn Collector,
        progress: &Progress<'_>,
    ) -> Result<CachedAdapter, AdapterError> {
        let dir = self.dir(e, view);
        let model_path = dir.join("model.json");
        let cached = |model: AdapterModel| CachedAdapter {
            model,
            model_path: model_path.clone(),
            source: KeypointSource::Markers,
        };
        if model_path.exists() {
            match AdapterModel::load(&model_path) {
                Ok(m) if fits(&m, e, view) => return Ok(cached(m)),
                Ok(_) => (progress.note)(&format!(
                    "{} is for another embodiment, or another description of {}; retraining",
                    model_path.display(),
                    e.name
                )),
                Err(err) => {
                    (progress.note)(&format!("cached adapter unusable ({err}); retraining"))
                }
            }
        }
        let data = dir.join("collection");
        let options = CollectOptions {
            samples,
            view: view.to_string(),
            ..Default::default()
        };
        ensure_collection(&data, e, &options, collector, progress)?;
        (progress.note)(&format!("training the adapter on {} ...", data.display()));
        let (model, metrics) = crate::train(e, view, &data, GbmParams::default())?;
        save_trained(&model, &metrics, &model_path)?;
        (progress.note)(metrics.table().trim_end());
        Ok(cached(model))
    }

    /// The adapter that reads frames without markers: a collection drawn
    /// without them, a keypoint network trained on it, and the adapter
    /// trained on what that network finds; each made once, when missing.
    #[cfg(feature = "keypoint-net")]
    pub fn learned_adapter(
        &self,
        e: &Embodiment,
        view: &str,
        samples: usize,
        collector: &dyn Collector,
        progress: &Progress<'_>,
    ) -> Result<CachedAdapter, AdapterError> {
        use crate::keypoint_net::{train_keypoint_net, DESCRIPTION_FILE};
        let dir = self.dir(e, view).join("learned");
        let data = dir.join("collection");
        let model_path = dir.join("model.json");
        let options = CollectOptions {
            samples,
            view: view.to_string(),
            markers: false,
            ..Default::default()
        };
        if ensure_collection(&data, e, &options, collector, progress)? {
            // What was made from an older collection is stale.
            let _ = std::fs::remove_file(&model_path);
            let _ = std::fs::remove_file(dir.join(DESCRIPTION_FILE));
        }
        let source = KeypointSource::KeypointNet(dir.clone());
        let detector = match source.detector(e) {
            Ok(d) => d,
            Err(_) => {
                (progress.note)(&format!(
                    "training a keypoint network on the frames of {} ...",
                    data.display()
                ));
                let d = train_keypoint_net(
                    e,
                    view,
                    &data,
                    &Default::default(),
                    &dir,
                    &(progress.bar)("training"),
                )?;
                (progress.note)(d.report().trim_end());
                let _ = std::fs::remove_file(&model_path);
                source.detector(e)?
            }
        };
        let cached = |model: AdapterModel| CachedAdapter {
            model,
            model_path: model_path.clone(),
            source: source.clone(),
        };
        if let Ok(m) = AdapterModel::load(&model_path) {
            if fits(&m, e, view) {
                return Ok(cached(m));
            }
        }
        (progress.note)(&format!(
            "training the adapter on the keypoints the network finds in {} ...",
            data.display()
        ));
        let (model, metrics) = crate::train::train_with_detector(
            e,
            view,
            &data,
            GbmParams::default(),
            detector.as_ref(),
            &(progress.bar)("detecting"),
        )?;
        save_trained(&model, &metrics, &model_path)?;
        (progress.note)(metrics.table().trim_end());
        Ok(cached(model))
    }
}

/// Collects into `data` unless it holds a collection of `e` from the
/// same view already; says whether it collected.
fn ensure_collection(
    data: &Path,
    e: &Embodiment,
    options: &CollectOptions,
    collector: &dyn Collector,
    progress: &Progress<'_>,
) -> Result<bool, AdapterError> {
    if CollectionInfo::holds(data, e, &options.view) {
        return Ok(false);
    }
    (progress.note)(&format!(
        "no {}adapter for {} ({}) yet: collecting {} samples{} into {} (once; cached after)",
        if options.markers { "" } else { "marker-free " },
        e.name,
        options.view,
        options.samples,
        if options.markers {
            ""
        } else {
            " without markers"
        },
        data.display()
    ));
    collector.collect(e, options, data)?;
    Ok(true)
}

/// Whether a saved model reads `e` from `view`: same embodiment, joints and
/// feature layout.
fn fits(m: &AdapterModel, e: &Embodiment, view: &str) -> bool {
    m.embodiment == e.name
        && m.view == view
        && m.joint_names == e.joint_names()
        && m.feature_names.len() == e.feature_count()
}

/// Writes a trained model to `out` and its `metrics.json` beside it.
pub fn save_trained(
    model: &AdapterModel,
    metrics: &TrainMetrics,
    out: &Path,
) -> Result<(), AdapterError> {
    model.save(out)?;
    std::fs::write(
        out.with_file_name("metrics.json"),
        serde_json::to_string_pretty(metrics)?,
    )?;
    Ok(())
}

/// What a collection folder was made for, from its `collection.json`.
#[derive(Clone, Debug)]
pub struct CollectionInfo {
    /// The embodiment's name.
    pub embodiment_name: String,
    /// Its whole description (collections made since embodiments became
    /// files carry it; older ones only the name of a shipped embodiment).
    pub embodiment: Option<Embodiment>,
    /// The camera view.
    pub view: String,
}

impl CollectionInfo {
    /// Reads `data/collection.json`.
    pub fn read(data: &Path) -> Result<Self, AdapterError> {
        let path = data.join("collection.json");
        let text = std::fs::read(&path).map_err(|_| {
            AdapterError::Data(format!(
                "{} is not a collection (no collection.json)",
                data.display()
            ))
        })?;
        let meta: serde_json::Value = serde_json::from_slice(&text)
            .map_err(|err| AdapterError::Data(format!("reading {}: {err}", path.display())))?;
        let embodiment = match meta.get("embodiment_description") {
            Some(d) => Some(serde_json::from_value(d.clone()).map_err(|err| {
                AdapterError::Data(format!(
                    "reading the embodiment in {}: {err}",
                    path.display()
                ))
            })?),
            None => None,
        };
        Ok(Self {
            embodiment_name: meta["embodiment"]
                .as_str()
                .unwrap_or("ur3-bimanual")
                .to_string(),
            embodiment,
            view: meta["view"].as_str().unwrap_or("third-person").to_string(),
        })
    }

    /// Whether `data` holds a complete collection of `e` (this very
    /// description) seen from `view`.
    pub fn holds(data: &Path, e: &Embodiment, view: &str) -> bool {
        data.join("test.csv").exists()
            && Self::read(data).is_ok_and(|c| {
                c.view == view
                    && match &c.embodiment {
                        Some(made_for) => made_for == e,
                        None => c.embodiment_name == e.name,
                    }
            })
    }
}
