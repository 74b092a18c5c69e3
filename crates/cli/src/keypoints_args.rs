//! `--keypoints SOURCE`: the one way every command chooses where the
//! adapter finds the robot's keypoints (`run`, the experiments, `adapter
//! train`, `adapter eval`, `calibrate`), with `--pose-imgsz` for the size
//! a pose model's open input runs at. The flags it replaces (`--detector`,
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
    /// With `--keypoints FILE.onnx` exported with an open input
    /// (`dynamic=True`): the longer side it runs at, pixels (the other
    /// padded to the stride's multiple). Without it an open input runs at
    /// its metadata's `imgsz`, the size it was exported and trained at (640
    /// when the metadata does not say). An export with a fixed input runs
    /// at its own size only: a size given for one is refused.
    #[arg(long = "pose-imgsz", value_name = "PIXELS", value_parser = pose_imgsz)]
    pub pose_imgsz: Option<u32>,
}

/// `--pose-imgsz`: a side in pixels, more than 0.
fn pose_imgsz(text: &str) -> Result<u32, String> {
    match text.parse::<u32>() {
        Ok(0) => Err(
            "a pose model cannot run at 0 px; give the longer side of its input, e.g. 640".into(),
        ),
        Ok(px) => Ok(px),
        Err(_) => Err(format!(
            "expected the longer side in pixels, e.g. 640, not {text:?}"
        )),
    }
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
        let is_pose_model = Path::new(text)
            .extension()
            .is_some_and(|x| x.eq_ignore_ascii_case("onnx"));
        match self.pose_imgsz {
            Some(px) if !is_pose_model => bail!(
                "--pose-imgsz {px} is the size a pose model runs at; give one with --keypoints FILE.onnx (here --keypoints {text})"
            ),
            Some(0) => bail!("--pose-imgsz 0: a pose model cannot run at 0 px; give the longer side of its input, e.g. 640"),
            _ => {}
        }
        Ok(match text {
            "markers" => KeypointChoice::Source(KeypointSource::Markers),
            "learned" => {
                if !cfg!(feature = "learned-detector") {
                    bail!(pa_adapter::source::NEEDS_KEYPOINT_NET);
                }
                KeypointChoice::Learned
            }
            _ if is_pose_model => {
                if !cfg!(feature = "onnx") {
                    bail!(pa_adapter::source::NEEDS_ONNX);
                }
                KeypointChoice::Source(KeypointSource::PoseModel {
                    path: PathBuf::from(text),
                    open_input_px: self.pose_imgsz,
                })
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
            KeypointChoice::Source(source @ KeypointSource::PoseModel { .. }) => {
                // A model that does not load, or does not fit (or is given
                // a size its fixed input cannot take), is found before any
                // adapter is trained.
                source.detector(e)?;
                let cached = cache.marker_adapter(e, view, adapter_samples, &collector, &progress)?;
                Ok(CachedAdapter { source, ..cached })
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
            pose_imgsz: None,
        }
    }

    /// The flags as a command takes them.
    #[derive(clap::Parser, Debug)]
    struct Command {
        #[command(flatten)]
        keypoints: KeypointArgs,
    }

    fn parsed(flags: &[&str]) -> Result<KeypointArgs, String> {
        use clap::Parser;
        Command::try_parse_from(std::iter::once("cmd").chain(flags.iter().copied()))
            .map(|c| c.keypoints)
            .map_err(|e| e.to_string())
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
                KeypointChoice::Source(KeypointSource::pose_model("best.onnx"))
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

    #[test]
    fn pose_imgsz_is_the_size_a_pose_model_runs_at_and_is_refused_elsewhere() {
        let given = parsed(&["--keypoints", "best.onnx", "--pose-imgsz", "640"]).unwrap();
        assert_eq!(given.pose_imgsz, Some(640));
        let choice = given.choice();
        if cfg!(feature = "onnx") {
            assert_eq!(
                choice.unwrap(),
                KeypointChoice::Source(KeypointSource::PoseModel {
                    path: "best.onnx".into(),
                    open_input_px: Some(640),
                })
            );
            // Not given: as the export says.
            assert_eq!(
                parsed(&["--pose-model", "best.onnx"])
                    .unwrap()
                    .source()
                    .unwrap(),
                KeypointSource::pose_model("best.onnx")
            );
        } else {
            assert!(choice.unwrap_err().to_string().contains("--features onnx"));
        }
        // Without a pose model it names nothing that runs at a size.
        for keypoints in [
            &["--pose-imgsz", "640"][..],
            &["--keypoints", "markers", "--pose-imgsz", "640"],
            &["--keypoints", "learned", "--pose-imgsz", "640"],
        ] {
            let err = parsed(keypoints).unwrap().choice().unwrap_err().to_string();
            assert!(
                err.contains("--pose-imgsz 640") && err.contains("--keypoints FILE.onnx"),
                "{err}"
            );
        }
        // 0 px, or no number, is refused as the flags are read.
        let err = parsed(&["--keypoints", "best.onnx", "--pose-imgsz", "0"]).unwrap_err();
        assert!(err.contains("cannot run at 0 px"), "{err}");
        let err = parsed(&["--keypoints", "best.onnx", "--pose-imgsz", "big"]).unwrap_err();
        assert!(err.contains("the longer side in pixels"), "{err}");
        // And by the choice, when the flags are made in code.
        let zero = KeypointArgs {
            pose_imgsz: Some(0),
            ..args("best.onnx")
        };
        let err = zero.choice().unwrap_err().to_string();
        assert!(err.contains("cannot run at 0 px"), "{err}");
    }
}
