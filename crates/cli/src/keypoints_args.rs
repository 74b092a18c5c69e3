//! `--keypoints SOURCE`: the one way every command chooses where the
//! adapter finds the robot's keypoints (`run`, the experiments, `adapter
//! train`, `adapter eval`). The flags it replaces (`--detector`,
//! `--pose-model`, `--keypoint-net`) still work as aliases.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::Args;
use pa_adapter::cache::{AdapterCache, CachedAdapter};
use pa_adapter::source::KeypointSource;
use pa_core::Embodiment;

use crate::adapter_cmd;

/// Where the keypoints come from.
#[derive(Args, Clone, Debug)]
pub struct KeypointArgs {
    /// `markers`: the simulator draws coloured joint markers, found by
    /// colour. `learned`: drawn without them, a keypoint network trained
    /// here (once, cached beside the adapter) finds the joints (feature
    /// `learned-detector`). `FILE.onnx`: a YOLO-Pose model (feature
    /// `onnx`). `DIR`: a keypoint network from `adapter train-detector`.
    #[arg(
        long = "keypoints",
        value_name = "SOURCE",
        default_value = "markers",
        alias = "detector",
        alias = "pose-model",
        alias = "keypoint-net"
    )]
    pub keypoints: String,
}

/// What `--keypoints` names.
#[derive(Clone, Debug, PartialEq)]
pub enum KeypointChoice {
    /// The network trained and cached here for the simulator without markers.
    Learned,
    /// A detector given by name or file.
    Source(KeypointSource),
}

impl KeypointArgs {
    /// The choice, with the build features it needs checked.
    pub fn choice(&self) -> Result<KeypointChoice> {
        let text = self.keypoints.as_str();
        Ok(match text {
            "markers" => KeypointChoice::Source(KeypointSource::Markers),
            "learned" => {
                if !cfg!(feature = "learned-detector") {
                    bail!(pa_adapter::source::NEEDS_KEYPOINT_NET);
                }
                KeypointChoice::Learned
            }
            _ if Path::new(text)
                .extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("onnx")) =>
            {
                if !cfg!(feature = "onnx") {
                    bail!(pa_adapter::source::NEEDS_ONNX);
                }
                KeypointChoice::Source(KeypointSource::PoseModel(PathBuf::from(text)))
            }
            _ if Path::new(text).is_dir() => {
                if !cfg!(feature = "learned-detector") {
                    bail!(pa_adapter::source::NEEDS_KEYPOINT_NET);
                }
                KeypointChoice::Source(KeypointSource::KeypointNet(PathBuf::from(text)))
            }
            _ => bail!(
                "--keypoints {text:?}: expected markers, learned, a pose model FILE.onnx or the folder of a keypoint network"
            ),
        })
    }

    /// A detector given by name or file, for commands that read a
    /// collection (`adapter train`, `adapter eval`), where `learned` (a
    /// network cached for the embedded world) names nothing.
    pub fn source(&self) -> Result<KeypointSource> {
        match self.choice()? {
            KeypointChoice::Source(s) => Ok(s),
            KeypointChoice::Learned => bail!(
                "--keypoints learned is the network `run` trains and caches; here give its folder (data/adapters/NAME/VIEW/learned) or one from `adapter train-detector`"
            ),
        }
    }

    /// The adapter for the embedded world and where its keypoints come
    /// from, made first when missing (`adapter_samples` samples): the
    /// marker adapter (also under a pose model, which replaces the marker
    /// detector), or the learned one.
    pub fn adapter(
        &self,
        root: &Path,
        e: &Embodiment,
        view: &str,
        adapter_samples: usize,
    ) -> Result<CachedAdapter> {
        let cache = AdapterCache::new(root);
        let progress = adapter_cmd::cache_progress();
        let collector = adapter_cmd::sim_collector();
        match self.choice()? {
            KeypointChoice::Source(KeypointSource::Markers) => {
                Ok(cache.marker_adapter(e, view, adapter_samples, &collector, &progress)?)
            }
            KeypointChoice::Source(KeypointSource::PoseModel(path)) => {
                // A model that does not load, or does not fit, is found
                // before any adapter is trained.
                KeypointSource::PoseModel(path.clone()).detector(e)?;
                let cached = cache.marker_adapter(e, view, adapter_samples, &collector, &progress)?;
                Ok(CachedAdapter {
                    source: KeypointSource::PoseModel(path),
                    ..cached
                })
            }
            KeypointChoice::Source(KeypointSource::KeypointNet(dir)) => bail!(
                "--keypoints {}: a keypoint network's folder is for `adapter train` and `adapter eval`; in the embedded world give `learned` (trained and cached here)",
                dir.display()
            ),
            #[cfg(feature = "learned-detector")]
            KeypointChoice::Learned => {
                Ok(cache.learned_adapter(e, view, adapter_samples, &collector, &progress)?)
            }
            #[cfg(not(feature = "learned-detector"))]
            KeypointChoice::Learned => bail!(pa_adapter::source::NEEDS_KEYPOINT_NET),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> KeypointArgs {
        KeypointArgs {
            keypoints: s.into(),
        }
    }

    #[test]
    fn a_source_is_read_from_one_flag_and_a_wrong_one_is_named() {
        assert_eq!(
            args("markers").choice().unwrap(),
            KeypointChoice::Source(KeypointSource::Markers)
        );
        let err = args("colours").choice().unwrap_err().to_string();
        assert!(err.contains("expected markers, learned"), "{err}");
        let onnx = args("best.onnx").choice();
        if cfg!(feature = "onnx") {
            assert_eq!(
                onnx.unwrap(),
                KeypointChoice::Source(KeypointSource::PoseModel("best.onnx".into()))
            );
        } else {
            assert!(onnx.unwrap_err().to_string().contains("--features onnx"));
        }
        if cfg!(feature = "learned-detector") {
            let err = args("learned").source().unwrap_err().to_string();
            assert!(err.contains("give its folder"), "{err}");
        } else {
            let err = args("learned").choice().unwrap_err().to_string();
            assert!(err.contains("--features learned-detector"), "{err}");
        }
    }
}
