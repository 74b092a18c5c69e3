//! `adapter collect` and `adapter train`, and the adapter cache `run` uses.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use pa_adapter::regressor::GbmParams;
use pa_adapter::{AdapterModel, CollectOptions, TrainMetrics};
use pa_core::Embodiment;

use crate::registry;

fn progress(label: &str) -> ProgressBar {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    bar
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
    pa_adapter::collect(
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
    robot: &crate::robot_args::RobotChoice,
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
    let mut driver = robot.driver(&e, speed_scale, &cancel)?;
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

fn collect_for(
    e: &Embodiment,
    view: &str,
    samples: usize,
    seed: u64,
    out: &Path,
    frames: bool,
) -> Result<()> {
    let options = CollectOptions {
        samples,
        seed,
        view: view.to_string(),
        save_frames: frames,
        ..Default::default()
    };
    pa_adapter::collect(e, &e.ready_joints(), &options, out, &progress("collecting"))
        .with_context(|| format!("collecting into {}", out.display()))
}

/// The embodiment and view a collection was made for.
fn collection_of(data: &Path) -> Result<(Embodiment, String)> {
    let meta: serde_json::Value = serde_json::from_slice(
        &std::fs::read(data.join("collection.json")).with_context(|| {
            format!(
                "{} is not a collection (no collection.json)",
                data.display()
            )
        })?,
    )
    .with_context(|| format!("reading {}", data.join("collection.json").display()))?;
    let view = meta["view"].as_str().unwrap_or("third-person").to_string();
    // Collections made since embodiments became files carry their whole
    // description; older ones only the name of a shipped embodiment.
    if let Some(description) = meta.get("embodiment_description") {
        let e = serde_json::from_value(description.clone()).with_context(|| {
            format!(
                "reading the embodiment in {}",
                data.join("collection.json").display()
            )
        })?;
        return Ok((e, view));
    }
    let name = meta["embodiment"].as_str().unwrap_or(pa_sim::ur3::NAME);
    Ok((registry::embodiment(name)?, view))
}

/// Trains on `data` and writes the model to `out` and metrics.json beside it.
/// With `keypoint_net`, the features are what that network finds in the
/// collection's frames.
pub fn train(data: &Path, out: &Path, max_bins: usize, keypoint_net: Option<&Path>) -> Result<()> {
    let (e, view) = collection_of(data)?;
    let view = view.as_str();
    let params = GbmParams {
        max_bins,
        ..Default::default()
    };
    let metrics = match keypoint_net {
        None => train_for(&e, view, data, out, params)?,
        Some(dir) => {
            let detector = keypoint_detector(&e, &KeypointSource::KeypointNet(dir.to_path_buf()))?;
            let (model, metrics) = pa_adapter::train::train_with_detector(
                &e,
                view,
                data,
                params,
                detector.as_ref(),
                &progress("detecting"),
            )
            .with_context(|| format!("training on {}", data.display()))?;
            model.save(out)?;
            std::fs::write(
                out.with_file_name("metrics.json"),
                serde_json::to_string_pretty(&metrics)?,
            )?;
            metrics
        }
    };
    print!("{}", metrics.table());
    println!("model written to {}", out.display());
    Ok(())
}

fn train_for(
    e: &Embodiment,
    view: &str,
    data: &Path,
    out: &Path,
    params: GbmParams,
) -> Result<TrainMetrics> {
    eprintln!("training the adapter on {} ...", data.display());
    let (model, metrics) = pa_adapter::train(e, view, data, params)
        .with_context(|| format!("training on {}", data.display()))?;
    model.save(out)?;
    let metrics_path = out.with_file_name("metrics.json");
    std::fs::write(&metrics_path, serde_json::to_string_pretty(&metrics)?)?;
    Ok(metrics)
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
    let truth = pa_adapter::evaluate::read_keypoints_csv(
        &data.join("test_keypoints.csv"),
        e.keypoints.len(),
    )?;
    let (_, joints) = pa_adapter::collect::read_csv(&data.join("test.csv"), &e.joint_names())?;
    if truth.len() != joints.len() {
        anyhow::bail!("test.csv and test_keypoints.csv have different row counts");
    }
    let detector = keypoint_detector(&e, source)?;
    let mut detected = Vec::with_capacity(truth.len());
    let mut images = Vec::new();
    for k in 0..truth.len() {
        let frame = pa_adapter::collect::load_frame(data, "test", k)?;
        detected.push(detector.detect(&frame)?);
        if k < frames {
            images.push(frame);
        }
    }
    let names: Vec<String> = e.keypoints.iter().map(|k| k.name.clone()).collect();
    let errors = pa_adapter::evaluate::keypoint_errors(&names, &detected, &truth);
    let joint_names = e.joint_names();
    let mut abs_error = vec![0.0; joint_names.len()];
    for (kps, target) in detected.iter().zip(&joints) {
        let predicted = model.predict(&pa_adapter::features::features(kps, &e.skeleton));
        for (j, (p, t)) in predicted.iter().zip(target).enumerate() {
            abs_error[j] += (p - t).abs() / joints.len() as f64;
        }
    }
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
        "joint_mae": joint_names.iter().zip(&abs_error).map(|(n, v)| serde_json::json!({"joint": n, "mae": v})).collect::<Vec<_>>(),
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
    for k in &errors {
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
    for (n, v) in joint_names.iter().zip(&abs_error) {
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

/// Where the cached adapter of an embodiment and view lives.
pub fn cache_dir(root: &Path, e: &Embodiment, view: &str) -> PathBuf {
    root.join("adapters").join(&e.name).join(view)
}

/// The cached adapter model, collected and trained first if missing.
pub fn cached_model(
    root: &Path,
    e: &Embodiment,
    view: &str,
    samples: usize,
) -> Result<AdapterModel> {
    let dir = cache_dir(root, e, view);
    let model_path = dir.join("model.json");
    if model_path.exists() {
        match AdapterModel::load(&model_path) {
            Ok(m)
                if m.embodiment == e.name
                    && m.view == view
                    && m.joint_names == e.joint_names()
                    && m.feature_names.len() == e.feature_count() =>
            {
                return Ok(m)
            }
            Ok(_) => eprintln!(
                "{} is for another embodiment, or another description of {}; retraining",
                model_path.display(),
                e.name
            ),
            Err(err) => eprintln!("cached adapter unusable ({err}); retraining"),
        }
    }
    let data = dir.join("collection");
    let collected = data.join("test.csv").exists()
        && collection_of(&data).is_ok_and(|(made_for, v)| made_for == *e && v == view);
    if !collected {
        eprintln!(
            "no adapter for {} ({view}) yet: collecting {samples} samples into {} (once; cached after)",
            e.name,
            data.display()
        );
        collect_for(e, view, samples, 0, &data, true)?;
    }
    let metrics = train_for(e, view, &data, &model_path, GbmParams::default())?;
    eprint!("{}", metrics.table());
    AdapterModel::load(&model_path).map_err(Into::into)
}

/// Where an episode's keypoints come from.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum KeypointSource {
    /// The simulator's markers, found by colour (frames drawn with markers).
    #[default]
    Markers,
    /// A YOLO-Pose model in ONNX (feature `onnx`).
    PoseModel(PathBuf),
    /// A keypoint network trained here (its folder).
    KeypointNet(PathBuf),
}

impl KeypointSource {
    /// Whether the simulator draws the keypoint markers for it: only the
    /// marker detector needs them; learned detectors see the robot bare.
    pub fn markers_drawn(&self) -> bool {
        matches!(self, KeypointSource::Markers)
    }
}

/// The keypoint detector of `source`.
pub fn keypoint_detector(
    e: &Embodiment,
    source: &KeypointSource,
) -> Result<Box<dyn pa_adapter::KeypointDetector>> {
    match source {
        KeypointSource::Markers => Ok(Box::new(pa_adapter::marker_detector(e))),
        KeypointSource::KeypointNet(dir) => {
            let net = pa_adapter::keypoint_net::KeypointNetDetector::load(dir)?;
            let d = net.description();
            let names: Vec<&String> = e.keypoints.iter().map(|k| &k.name).collect();
            if d.embodiment != e.name || d.keypoints.iter().ne(names.iter().copied()) {
                anyhow::bail!(
                    "{} finds the keypoints of {}, not of {}",
                    pa_adapter::keypoint_net::description_path(dir).display(),
                    d.embodiment,
                    e.name
                );
            }
            Ok(Box::new(net))
        }
        #[cfg(feature = "onnx")]
        KeypointSource::PoseModel(path) => Ok(Box::new(pa_adapter::pose::OnnxPoseDetector::load(
            path,
            e.keypoints.len(),
            pa_adapter::pose::PoseSettings::default(),
        )?)),
        #[cfg(not(feature = "onnx"))]
        KeypointSource::PoseModel(_) => anyhow::bail!(
            "--pose-model needs a build with ONNX: cargo run --release --features onnx -- ..."
        ),
    }
}

/// Trains a keypoint network on the frames of the collection `data` and
/// saves it in the folder `out`.
pub fn train_detector(
    data: &Path,
    out: &Path,
    settings: &pa_adapter::keypoint_net::KeypointNetTraining,
) -> Result<()> {
    let (e, view) = collection_of(data)?;
    let d = train_detector_for(&e, &view, data, out, settings)?;
    print!("{}", detector_report(&d));
    println!("keypoint network written to {}", out.display());
    Ok(())
}

fn train_detector_for(
    e: &Embodiment,
    view: &str,
    data: &Path,
    out: &Path,
    settings: &pa_adapter::keypoint_net::KeypointNetTraining,
) -> Result<pa_adapter::keypoint_net::KeypointNetDescription> {
    eprintln!(
        "training a keypoint network on the frames of {} ...",
        data.display()
    );
    pa_adapter::keypoint_net::train_keypoint_net(
        e,
        view,
        data,
        settings,
        out,
        &progress("training"),
    )
    .with_context(|| format!("training a keypoint network on {}", data.display()))
}

/// The network's training summary and its held-out error per keypoint.
fn detector_report(d: &pa_adapter::keypoint_net::KeypointNetDescription) -> String {
    let t = &d.training;
    let mut report = format!(
        "keypoint network for {} ({}): {} frames x {} epochs in {:.0} s; on {} held-out frames {:.1}% of the keypoints in view found, {:.2} px mean error\n",
        d.embodiment,
        d.view,
        t.train_frames,
        t.epochs,
        t.fit_time_s,
        t.test_frames,
        100.0 * t.test_detected_fraction,
        t.test_mean_px
    );
    report.push_str(&format!(
        "{:<22} {:>9} {:>9} {:>9}\n",
        "keypoint", "found", "mean px", "p95 px"
    ));
    for k in &t.test_keypoints {
        report.push_str(&format!(
            "{:<22} {:>8.1}% {:>9.2} {:>9.2}\n",
            k.name,
            100.0 * k.detected_fraction,
            k.mean_px,
            k.p95_px
        ));
    }
    report
}

/// The cached adapter that reads frames without markers: a collection drawn
/// without them, a keypoint network trained on it, and the adapter trained
/// on what that network finds; each made once, when missing. Returns the
/// adapter and the network's folder.
pub fn cached_learned_model(
    root: &Path,
    e: &Embodiment,
    view: &str,
    samples: usize,
) -> Result<(AdapterModel, PathBuf)> {
    let dir = cache_dir(root, e, view).join("learned");
    let data = dir.join("collection");
    let model_path = dir.join("model.json");
    let collected = data.join("test.csv").exists()
        && collection_of(&data).is_ok_and(|(made_for, v)| made_for == *e && v == view);
    if !collected {
        eprintln!(
            "no marker-free adapter for {} ({view}) yet: collecting {samples} samples without markers into {} (once; cached after)",
            e.name,
            data.display()
        );
        let options = CollectOptions {
            samples,
            view: view.to_string(),
            markers: false,
            ..Default::default()
        };
        pa_adapter::collect(
            e,
            &e.ready_joints(),
            &options,
            &data,
            &progress("collecting"),
        )
        .with_context(|| format!("collecting into {}", data.display()))?;
        // What was made from an older collection is stale.
        let _ = std::fs::remove_file(&model_path);
        let _ = std::fs::remove_file(dir.join(pa_adapter::keypoint_net::DESCRIPTION_FILE));
    }
    let source = KeypointSource::KeypointNet(dir.clone());
    let detector = match keypoint_detector(e, &source) {
        Ok(d) => d,
        Err(_) => {
            let d = train_detector_for(e, view, &data, &dir, &Default::default())?;
            eprint!("{}", detector_report(&d));
            let _ = std::fs::remove_file(&model_path);
            keypoint_detector(e, &source)?
        }
    };
    if let Ok(m) = AdapterModel::load(&model_path) {
        if m.embodiment == e.name && m.view == view && m.joint_names == e.joint_names() {
            return Ok((m, dir));
        }
    }
    eprintln!(
        "training the adapter on the keypoints the network finds in {} ...",
        data.display()
    );
    let (model, metrics) = pa_adapter::train::train_with_detector(
        e,
        view,
        &data,
        GbmParams::default(),
        detector.as_ref(),
        &progress("detecting"),
    )
    .with_context(|| format!("training on {}", data.display()))?;
    model.save(&model_path)?;
    std::fs::write(
        dir.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)?,
    )?;
    eprint!("{}", metrics.table());
    Ok((model, dir))
}
