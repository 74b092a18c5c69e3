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
) -> Result<()> {
    let e = registry::embodiment(embodiment)?;
    collect_for(&e, view, samples, seed, out, frames)?;
    println!(
        "collected {samples} samples for {embodiment} ({view}) in {}",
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
    let ready = pa_sim::ur3::ready_joints(e);
    pa_adapter::collect(e, &ready, &options, out, &progress("collecting"))
        .with_context(|| format!("collecting into {}", out.display()))
}

/// Trains on `data` and writes the model to `out` and metrics.json beside it.
pub fn train(data: &Path, out: &Path, max_bins: usize) -> Result<()> {
    let meta: serde_json::Value = serde_json::from_slice(
        &std::fs::read(data.join("collection.json")).with_context(|| {
            format!(
                "{} is not a collection (no collection.json)",
                data.display()
            )
        })?,
    )
    .with_context(|| format!("reading {}", data.join("collection.json").display()))?;
    let name = meta["embodiment"].as_str().unwrap_or(pa_sim::ur3::NAME);
    let view = meta["view"].as_str().unwrap_or("third-person");
    let e = registry::embodiment(name)?;
    let params = GbmParams {
        max_bins,
        ..Default::default()
    };
    let metrics = train_for(&e, view, data, out, params)?;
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
            Ok(m) if m.embodiment == e.name && m.view == view => return Ok(m),
            Ok(_) => eprintln!(
                "{} is for another embodiment; retraining",
                model_path.display()
            ),
            Err(err) => eprintln!("cached adapter unusable ({err}); retraining"),
        }
    }
    let data = dir.join("collection");
    let collected = data.join("collection.json").exists() && data.join("test.csv").exists();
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
