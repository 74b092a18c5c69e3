//! Trained adapters kept under a data folder, one per embodiment and view
//! (`adapters/NAME/VIEW/`), each made once when missing: a collection, then
//! the model trained on it. Each model records what it was made from
//! ([`MadeFrom`]: the embodiment's whole description, the collection's
//! settings, the keypoint source); when any of it changes, the collection
//! or the model is made again, and the note says what changed.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use pa_core::Embodiment;
use serde::{Deserialize, Serialize};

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
        let data = dir.join("collection");
        let options = CollectOptions {
            samples,
            view: view.to_string(),
            ..Default::default()
        };
        let made_from = MadeFrom::new(e, &options, &KeypointSource::Markers);
        if let Some(m) = reusable(&model_path, &made_from, progress) {
            return Ok(cached(m));
        }
        ensure_collection(&data, e, &options, collector, progress)?;
        (progress.note)(&format!("training the adapter on {} ...", data.display()));
        let (model, metrics) = crate::train(e, view, &data, GbmParams::default())?;
        save_trained(&model, &metrics, &model_path)?;
        made_from.save(&model_path)?;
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
        let made_from = MadeFrom::new(e, &options, &source);
        if let Some(m) = reusable(&model_path, &made_from, progress) {
            return Ok(cached(m));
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
        made_from.save(&model_path)?;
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
    let stale = match CollectionInfo::read(data) {
        Ok(info) if data.join("test.csv").exists() => {
            let changes = info.changes(e, options);
            if changes.is_empty() {
                return Ok(false);
            }
            Some(changes.join("; "))
        }
        _ => None,
    };
    let what = format!(
        "{} samples{}",
        options.samples,
        if options.markers {
            ""
        } else {
            " without markers"
        }
    );
    (progress.note)(&match stale {
        Some(why) => format!(
            "{} was collected for other settings ({why}): collecting {what} again",
            data.display()
        ),
        None => format!(
            "no {}adapter for {} ({}) yet: collecting {what} into {} (once; cached after)",
            if options.markers { "" } else { "marker-free " },
            e.name,
            options.view,
            data.display()
        ),
    });
    collector.collect(e, options, data)?;
    Ok(true)
}

/// What a cached adapter was made from. It is used again only while all of
/// it is the same; a retraining says what changed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MadeFrom {
    /// The embodiment's whole description: its chains as read from its
    /// URDFs, limits, keypoints, cameras and collection ranges.
    pub embodiment: serde_json::Value,
    /// How its collection was made (samples, seed, split, view, markers).
    pub collection: CollectOptions,
    /// Where the adapter's keypoints came from.
    pub keypoints: String,
    /// Trained by hand (`adapter train`) on a collection of the user's:
    /// used whatever sample count a run would collect.
    #[serde(default)]
    pub by_hand: bool,
}

/// The file beside `model.json` that holds its [`MadeFrom`].
pub const MADE_FROM_FILE: &str = "made_from.json";

impl MadeFrom {
    /// What an adapter of `e` collected with `options`, reading keypoints
    /// from `source`, is made from.
    pub fn new(e: &Embodiment, options: &CollectOptions, source: &KeypointSource) -> Self {
        Self {
            embodiment: serde_json::to_value(e).unwrap_or_default(),
            collection: CollectOptions {
                save_frames: true,
                ..options.clone()
            },
            keypoints: source.recorded(),
            by_hand: false,
        }
    }

    /// What an adapter trained by hand on the collection in `data` with
    /// keypoints from `source` is made from; `None` for a collection older
    /// than the embodiment's description in `collection.json`.
    pub fn of_collection(data: &Path, source: &KeypointSource) -> Option<Self> {
        let info = CollectionInfo::read(data).ok()?;
        let options = CollectOptions {
            samples: info.samples.unwrap_or(0) as usize,
            seed: info.seed.unwrap_or(0),
            view: info.view.clone(),
            markers: info.markers,
            ..Default::default()
        };
        Some(Self {
            by_hand: true,
            ..Self::new(info.embodiment.as_ref()?, &options, source)
        })
    }

    /// What differs from `now`, in words (empty when nothing does).
    pub fn changes(&self, now: &MadeFrom) -> Vec<String> {
        let mut out = embodiment_changes(&self.embodiment, &now.embodiment);
        let mut was = self.collection.clone();
        if self.by_hand {
            // The user's own collection: its size and seed are theirs.
            was.samples = now.collection.samples;
            was.seed = now.collection.seed;
            was.test_fraction = now.collection.test_fraction;
        }
        out.extend(field_changes(
            "collection",
            "changed",
            &serde_json::to_value(&was).unwrap_or_default(),
            &serde_json::to_value(&now.collection).unwrap_or_default(),
        ));
        if self.keypoints != now.keypoints {
            out.push(format!(
                "keypoints from {} instead of {}",
                now.keypoints, self.keypoints
            ));
        }
        out
    }

    /// Writes it beside the model at `model_path`.
    pub fn save(&self, model_path: &Path) -> Result<(), AdapterError> {
        std::fs::write(
            model_path.with_file_name(MADE_FROM_FILE),
            serde_json::to_string_pretty(self)?,
        )?;
        Ok(())
    }
}

/// The embodiment's top-level fields that differ, named.
fn embodiment_changes(was: &serde_json::Value, now: &serde_json::Value) -> Vec<String> {
    field_changes("the embodiment's", "changed in its description", was, now)
}

/// The fields of two JSON objects that differ, as "`what` FIELD `changed`"
/// (with both values when they are short).
fn field_changes(
    what: &str,
    changed: &str,
    was: &serde_json::Value,
    now: &serde_json::Value,
) -> Vec<String> {
    let empty = serde_json::Map::new();
    let (a, b) = (
        was.as_object().unwrap_or(&empty),
        now.as_object().unwrap_or(&empty),
    );
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| {
            let show =
                |v: Option<&serde_json::Value>| v.map_or("nothing".to_string(), |v| v.to_string());
            let (x, y) = (show(a.get(k)), show(b.get(k)));
            if x.len() + y.len() <= 60 {
                format!("{what} {k} {changed} ({x} -> {y})")
            } else {
                format!("{what} {k} {changed}")
            }
        })
        .collect()
}

/// The model at `model_path` when it was made from `made_from`; otherwise
/// `None`, having said why it is not used.
fn reusable(
    model_path: &Path,
    made_from: &MadeFrom,
    progress: &Progress<'_>,
) -> Option<AdapterModel> {
    if !model_path.exists() {
        return None;
    }
    let model = match AdapterModel::load(model_path) {
        Ok(m) => m,
        Err(err) => {
            (progress.note)(&format!("cached adapter unusable ({err}); retraining"));
            return None;
        }
    };
    let recorded = std::fs::read(model_path.with_file_name(MADE_FROM_FILE))
        .ok()
        .and_then(|t| serde_json::from_slice::<MadeFrom>(&t).ok());
    let why = match recorded {
        Some(was) => {
            let changes = was.changes(made_from);
            if changes.is_empty() {
                return Some(model);
            }
            changes.join("; ")
        }
        None => format!("{MADE_FROM_FILE} is missing: it was made before adapters recorded what they were made from"),
    };
    (progress.note)(&format!(
        "retraining the adapter {}: {why}",
        model_path.display()
    ));
    None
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
    /// Samples collected, and the seed (unknown in old collections).
    pub samples: Option<u64>,
    /// The seed of the random configurations.
    pub seed: Option<u64>,
    /// Whether the markers were drawn.
    pub markers: bool,
    /// Whether its keypoint files hold three visibility levels (0 outside
    /// the frame, 1 hidden, 2 seen) rather than 0 and 1 (in view).
    pub visibility_levels: bool,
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
            samples: meta["samples"].as_u64(),
            seed: meta["seed"].as_u64(),
            markers: meta["markers"].as_bool().unwrap_or(true),
            visibility_levels: meta["keypoint_visibility"] == crate::collect::VISIBILITY_LEVELS,
        })
    }

    /// What makes `data` not a collection of `e` (this very description)
    /// made with `options`, in words; empty when it is one.
    pub fn changes(&self, e: &Embodiment, options: &CollectOptions) -> Vec<String> {
        let mut out = Vec::new();
        if self.view != options.view {
            out.push(format!("view {} instead of {}", self.view, options.view));
        }
        match &self.embodiment {
            Some(made_for) if made_for != e => out.extend(embodiment_changes(
                &serde_json::to_value(made_for).unwrap_or_default(),
                &serde_json::to_value(e).unwrap_or_default(),
            )),
            None if self.embodiment_name != e.name => {
                out.push(format!("made for {}", self.embodiment_name))
            }
            _ => {}
        }
        for (what, was, now) in [
            ("samples", self.samples, Some(options.samples as u64)),
            ("seed", self.seed, Some(options.seed)),
        ] {
            if was.is_some_and(|w| Some(w) != now) {
                out.push(format!(
                    "{what} {} instead of {}",
                    was.unwrap_or(0),
                    now.unwrap_or(0)
                ));
            }
        }
        if self.markers != options.markers {
            out.push(format!(
                "drawn {} markers",
                if self.markers { "with" } else { "without" }
            ));
        }
        out
    }
}
