//! `adapter collect` and `adapter train`, and the adapter cache `run` uses.

use std::path::Path;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use pa_adapter::cache::{save_trained, CollectionInfo, MadeFrom};
use pa_adapter::regressor::GbmParams;
use pa_adapter::source::KeypointSource;
use pa_adapter::{AdapterModel, CollectOptions};
use pa_core::Embodiment;

use crate::registry;

/// A bar for a long stage (collecting, training): drawn on a terminal, a
/// line every 10 s off one.
pub fn progress(label: &str) -> ProgressBar {
    crate::progress::bar(label, 0, std::time::Duration::from_secs(10))
}

/// Collects a dataset for `embodiment` into `out`.
pub fn collect(
    embodiment: &str,
    view: &str,
    samples: usize,
    seed: u64,
    out: &Path,
    frames: bool,
    markers: bool,
) -> Result<()> {
    let e = registry::embodiment(embodiment)?;
    let options = CollectOptions {
        samples,
        seed,
        view: view.to_string(),
        save_frames: frames,
        markers,
        ..Default::default()
    };
    pa_sim::collection::collect(
        &e,
        &e.ready_joints(),
        &options,
        out,
        &progress("collecting"),
    )
    .with_context(|| format!("collecting into {}", out.display()))?;
    println!(
        "collected {samples} samples for {embodiment} ({view}) in {}",
        out.display()
    );
    Ok(())
}

/// Records a collection on a real robot: `samples` random poses (or those
/// of `poses`), each move checked by the verifier before it is sent.
#[allow(clippy::too_many_arguments)]
pub fn record(
    embodiment: &str,
    view: &str,
    samples: usize,
    seed: u64,
    out: &Path,
    robot: &pa_episode::RobotChoice,
    poses: Option<&Path>,
    speed_scale: Option<f64>,
) -> Result<()> {
    use pa_core::Verifier;
    let e = registry::embodiment(embodiment)?;
    let speed_scale = speed_scale.unwrap_or_else(|| robot.default_speed_scale());
    if !(speed_scale > 0.0 && speed_scale <= 1.0) {
        anyhow::bail!("--speed-scale must be in (0, 1], got {speed_scale}");
    }
    let poses = match poses {
        Some(p) => pa_adapter::record::Poses::Given(
            serde_json::from_str(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            )
            .with_context(|| format!("{}: expected a JSON array of joint vectors", p.display()))?,
        ),
        None => pa_adapter::record::Poses::Random { samples, seed },
    };
    let cancel = pa_core::Cancel::new();
    let flag = cancel.clone();
    if let Err(err) = ctrlc::set_handler(move || flag.cancel()) {
        tracing::warn!("Ctrl-C will not stop the recording cleanly: {err}");
    }
    let Some(mut driver) = robot.connect(&e, speed_scale, &cancel)? else {
        anyhow::bail!("recording a collection needs a real robot (--robot); the simulator's is `adapter collect`");
    };
    let verifier = pa_agent::SafetyVerifier::new(&e, speed_scale);
    let check = |t: &pa_core::Trajectory| -> std::result::Result<(), String> {
        let evidence = pa_core::Evidence {
            keypoints_px: &[],
            frame_size_px: [0, 0],
            fps: 0.0,
        };
        let report = verifier.check(t, &evidence);
        if report.accepted {
            Ok(())
        } else {
            Err(report.findings.join("; "))
        }
    };
    let options = pa_adapter::record::RecordOptions {
        poses,
        test_fraction: 0.2,
        view: view.to_string(),
        speed_scale,
    };
    let n = pa_adapter::record::record_on_robot(
        driver.as_mut(),
        &e,
        &options,
        &check,
        out,
        &cancel,
        &indicatif::ProgressBar::new(0),
    )?;
    println!(
        "recorded {n} samples on {} for {embodiment} ({view}) in {}",
        driver.name(),
        out.display()
    );
    Ok(())
}

/// The embodiment and view a collection was made for.
fn collection_of(data: &Path) -> Result<(Embodiment, String)> {
    let info = CollectionInfo::read(data)?;
    let e = match info.embodiment {
        Some(e) => e,
        None => registry::embodiment(&info.embodiment_name)?,
    };
    Ok((e, info.view))
}

/// Trains on `data` and writes the model to `out` and metrics.json beside it.
/// With a detector other than the markers, the features are what it finds
/// in the collection's frames.
pub fn train(data: &Path, out: &Path, max_bins: usize, source: &KeypointSource) -> Result<()> {
    let (e, view) = collection_of(data)?;
    let view = view.as_str();
    let params = GbmParams {
        max_bins,
        ..Default::default()
    };
    let (model, metrics) = match source {
        KeypointSource::Markers => {
            eprintln!("training the adapter on {} ...", data.display());
            pa_adapter::train(&e, view, data, params)
        }
        other => pa_adapter::train::train_with_detector(
            &e,
            view,
            data,
            params,
            other.detector(&e)?.as_ref(),
            &progress("detecting"),
        ),
    }
    .with_context(|| format!("training on {}", data.display()))?;
    save_trained(&model, &metrics, out)?;
    // What it was made from, so that the adapter cache uses it (written
    // under data/adapters/NAME/VIEW/) until the embodiment changes.
    if let Some(made_from) = MadeFrom::of_collection(data, source) {
        made_from.save(out)?;
    }
    print!("{}", metrics.table());
    println!("model written to {}", out.display());
    Ok(())
}

/// Evaluates the detector and the model on a collection's test split:
/// keypoint pixel errors against the projected ground truth, joint MAE from
/// the detected keypoints, and `overlay.mp4` of the first `frames` test
/// frames with detections (white rings) and ground truth (red crosses).
pub fn eval(
    data: &Path,
    model_path: &Path,
    out: &Path,
    frames: usize,
    source: &KeypointSource,
) -> Result<()> {
    use pa_video::overlay::{overlay_video, Layer, Mark, DETECTED, GROUND_TRUTH};
    let (e, view) = collection_of(data)?;
    let model = AdapterModel::load(model_path)
        .with_context(|| format!("reading {}", model_path.display()))?;
    if model.embodiment != e.name || model.view != view {
        anyhow::bail!(
            "{} is for {} ({}), the collection for {} ({view})",
            model_path.display(),
            model.embodiment,
            model.view,
            e.name
        );
    }
    let detector = source.detector(&e)?;
    let score =
        pa_adapter::evaluate::score_collection(&e, data, &model, detector.as_ref(), frames)?;
    let (detected, truth, errors) = (&score.detected, &score.truth, &score.keypoints);
    let images = score.shown.clone();
    std::fs::create_dir_all(out)?;
    let edges = e.skeleton_edges();
    let shown = images.len();
    let truth_px: Vec<Vec<Option<[f64; 2]>>> = truth[..shown]
        .iter()
        .map(|t| t.iter().map(|&(p, v)| v.then_some(p)).collect())
        .collect();
    if shown > 0 {
        let video = pa_core::Video {
            frames: images,
            fps: 4.0,
        };
        let overlay = overlay_video(
            &video,
            // The truth's crosses on top, so both show where they agree.
            &[
                Layer {
                    keypoints_px: &detected[..shown],
                    edges: &edges,
                    colour: DETECTED,
                    mark: Mark::Ring,
                },
                Layer {
                    keypoints_px: &truth_px,
                    edges: &[],
                    colour: GROUND_TRUTH,
                    mark: Mark::Cross,
                },
            ],
        );
        pa_video::write_mp4(&overlay, &out.join("overlay.mp4"))?;
    }
    let report = serde_json::json!({
        "collection": data,
        "model": model_path,
        "detector": detector.describe(),
        "test_frames": truth.len(),
        "keypoints": errors,
        "joint_mae": score.joint_mae.iter().map(|(n, v)| serde_json::json!({"joint": n, "mae": v})).collect::<Vec<_>>(),
        "overlay": {"file": "overlay.mp4", "frames": shown, "detected": "white rings", "ground_truth": "red crosses"},
    });
    std::fs::write(
        out.join("eval.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    println!(
        "{:<22} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "keypoint", "visible", "detected", "mean px", "median", "p95"
    );
    for k in errors {
        println!(
            "{:<22} {:>8} {:>8.1}% {:>9.2} {:>9.2} {:>9.2}",
            k.name,
            k.visible,
            100.0 * k.detected_fraction,
            k.mean_px,
            k.median_px,
            k.p95_px
        );
    }
    println!("\n{:<22} {:>9}", "joint", "test MAE");
    for (n, v) in &score.joint_mae {
        println!("{n:<22} {v:>9.4}");
    }
    println!(
        "written: {} and {}",
        out.join("eval.json").display(),
        out.join("overlay.mp4").display()
    );
    Ok(())
}

/// Pose-model dataset formats `adapter export` writes.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ExportFormat {
    /// Ultralytics YOLO-Pose: `images/`, `labels/`, `data.yaml`.
    Ultralytics,
}

/// Exports the collection in `data` as a pose dataset under `out`.
pub fn export(format: ExportFormat, data: &Path, out: &Path) -> Result<()> {
    let (e, view) = collection_of(data)?;
    match format {
        ExportFormat::Ultralytics => {
            let s = pa_adapter::export::export_ultralytics(&e, data, out)
                .with_context(|| format!("exporting {} to {}", data.display(), out.display()))?;
            println!(
                "{} ({view}): {} training and {} validation images ({} with the robot out of frame) in {}",
                e.name,
                s.train_images,
                s.val_images,
                s.background_images,
                out.display()
            );
            println!("dataset: {}", s.data_yaml.display());
            println!(
                "train a pose model on it (the paper's recipe; needs `pip install ultralytics`):"
            );
            println!("  {}", s.train_command);
        }
    }
    Ok(())
}

/// How the adapter cache reports on the terminal: lines and progress bars
/// on standard error.
pub fn cache_progress() -> pa_adapter::cache::Progress<'static> {
    pa_adapter::cache::Progress {
        note: &|line| eprintln!("{line}"),
        bar: &progress,
    }
}

/// Collects in the embedded simulator, with a progress bar.
pub fn sim_collector() -> pa_sim::collection::SimCollector {
    pa_sim::collection::SimCollector {
        progress: progress("collecting"),
    }
}

/// Trains a keypoint network on the frames of the collection `data` and
/// saves it in the folder `out`.
#[cfg(feature = "learned-detector")]
pub fn train_detector(
    data: &Path,
    out: &Path,
    settings: &pa_adapter::keypoint_net::KeypointNetTraining,
) -> Result<()> {
    let (e, view) = collection_of(data)?;
    eprintln!(
        "training a keypoint network on the frames of {} ...",
        data.display()
    );
    let d = pa_adapter::keypoint_net::train_keypoint_net(
        &e,
        &view,
        data,
        settings,
        out,
        &progress("training"),
    )
    .with_context(|| format!("training a keypoint network on {}", data.display()))?;
    print!("{}", d.report());
    println!("keypoint network written to {}", out.display());
    Ok(())
}
