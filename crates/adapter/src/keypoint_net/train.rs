//! Fitting the keypoint network on a collection: its training frames with
//! their projected keypoints as labels, AdamW with a cosine schedule, then
//! the pixel error of the trained network on the held-out frames.
//!
//! The loss per keypoint in view: the cross-entropy of the heatmap against
//! a Gaussian at the label (it makes the heatmap one sharp peak) plus the
//! L1 distance of the heatmap's mean from the label (sub-cell precision);
//! and for every keypoint, the logistic loss of its presence.

use std::path::Path;
use std::time::Instant;

use candle_core::{DType, Device, Tensor, D};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use indicatif::ProgressBar;
use pa_core::{Embodiment, Image};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::net::{self, KeypointNet, NetShape, STRIDE};
use super::{candle_error, resize_rgb, KeypointNetDescription, KeypointNetDetector};
use crate::evaluate::{keypoint_errors, read_keypoints_csv, KeypointError, Truth};
use crate::AdapterError;

/// Width of the Gaussian the heatmap is trained toward, cells.
const TARGET_SIGMA_CELLS: f64 = 1.0;

/// How to train.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeypointNetTraining {
    /// Most training frames used (the first ones of the training split).
    pub max_train_frames: usize,
    /// Most held-out frames the report is computed on.
    pub max_test_frames: usize,
    /// Passes over the training frames.
    pub epochs: usize,
    /// Frames per step.
    pub batch: usize,
    /// Peak learning rate (cosine decay to a tenth of it).
    pub learning_rate: f64,
    /// Side of the square network input, pixels (a multiple of 8).
    pub input_px: usize,
    /// Channels at stride 2, 4 and 8.
    pub widths: [usize; 3],
    /// Seed of the initial weights and of the batch order.
    pub seed: u64,
}

impl Default for KeypointNetTraining {
    fn default() -> Self {
        Self {
            max_train_frames: 4000,
            max_test_frames: 500,
            epochs: 8,
            batch: 32,
            learning_rate: 2e-3,
            input_px: 96,
            widths: [16, 32, 64],
            seed: 0,
        }
    }
}

/// How the training went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// The settings.
    pub settings: KeypointNetTraining,
    /// Frames trained on.
    pub train_frames: usize,
    /// Passes made.
    pub epochs: usize,
    /// Held-out frames evaluated.
    pub test_frames: usize,
    /// Wall time of the training, seconds.
    pub fit_time_s: f64,
    /// Mean loss of each epoch.
    pub epoch_losses: Vec<f64>,
    /// Mean pixel error over every detected keypoint in view, held-out frames.
    pub test_mean_px: f64,
    /// Fraction of the keypoints in view that were detected, held-out frames.
    pub test_detected_fraction: f64,
    /// Per keypoint, on the held-out frames.
    pub test_keypoints: Vec<KeypointError>,
}

/// A split of a collection, loaded for training: inputs resized to the
/// network's side, the original frames' size, and the labels.
struct Split {
    inputs: Vec<Vec<u8>>,
    frames: Vec<Image>,
    truth: Vec<Truth>,
}

/// A frame resized for the network, and the frame itself when kept.
type LoadedFrame = (Vec<u8>, Option<Image>);

fn load_split(
    data: &Path,
    split: &str,
    keypoints: usize,
    limit: usize,
    side: usize,
    keep_frames: bool,
) -> Result<Split, AdapterError> {
    let mut truth = read_keypoints_csv(&data.join(format!("{split}_keypoints.csv")), keypoints)?;
    truth.truncate(limit);
    let loaded: Vec<Result<LoadedFrame, AdapterError>> = (0..truth.len())
        .into_par_iter()
        .map(|k| {
            let frame = crate::collect::load_frame(data, split, k)?;
            let input = resize_rgb(&frame, side);
            Ok((input, keep_frames.then_some(frame)))
        })
        .collect();
    let mut split = Split {
        inputs: Vec::with_capacity(truth.len()),
        frames: Vec::new(),
        truth,
    };
    for item in loaded {
        let (input, frame) = item?;
        split.inputs.push(input);
        split.frames.extend(frame);
    }
    Ok(split)
}

/// Trains a network for `e` on the collection in `data` (made with frames)
/// and saves it in `out` (see [`super`]). Returns what it saved.
pub fn train_keypoint_net(
    e: &Embodiment,
    view: &str,
    data: &Path,
    settings: &KeypointNetTraining,
    out: &Path,
    progress: &ProgressBar,
) -> Result<KeypointNetDescription, AdapterError> {
    let side = settings.input_px;
    if side < 16 || !side.is_multiple_of(2 * STRIDE) {
        return Err(AdapterError::Config(format!(
            "the network's input side must be a multiple of {} of at least 16 pixels, got {side}",
            2 * STRIDE
        )));
    }
    if settings.epochs == 0 || settings.batch == 0 || settings.max_train_frames == 0 {
        return Err(AdapterError::Config(
            "train with at least one epoch, one frame and a batch of one".into(),
        ));
    }
    let k = e.keypoints.len();
    let train = load_split(data, "train", k, settings.max_train_frames, side, false)?;
    let test = load_split(data, "test", k, settings.max_test_frames, side, true)?;
    let Some(first) = test.frames.first() else {
        return Err(AdapterError::Data(format!(
            "{}: no held-out frames to evaluate on",
            data.display()
        )));
    };
    let frame_size = [first.width, first.height];
    let shape = NetShape {
        input_px: side,
        widths: settings.widths,
        keypoints: k,
    };
    let vars = VarMap::new();
    let net = KeypointNet::new(
        shape.clone(),
        VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu),
    )
    .map_err(candle_error)?;
    initialise(&vars, settings.seed).map_err(candle_error)?;
    let labels = Labels::new(&train.truth, frame_size, &shape);
    let mut optimiser = AdamW::new(
        vars.all_vars(),
        ParamsAdamW {
            lr: settings.learning_rate,
            weight_decay: 1e-4,
            ..Default::default()
        },
    )
    .map_err(candle_error)?;
    let steps_per_epoch = train.inputs.len().div_ceil(settings.batch);
    let total_steps = steps_per_epoch * settings.epochs;
    progress.set_length(total_steps as u64);
    let mut order: Vec<usize> = (0..train.inputs.len()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed ^ 0x6b70);
    let started = Instant::now();
    let mut epoch_losses = Vec::new();
    let mut step = 0;
    for _ in 0..settings.epochs {
        order.shuffle(&mut rng);
        let mut sum = 0.0;
        for batch in order.chunks(settings.batch) {
            let progress_fraction = step as f64 / total_steps.max(1) as f64;
            let lr = settings.learning_rate
                * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * progress_fraction).cos()));
            optimiser.set_learning_rate(lr);
            let loss =
                batch_loss(&net, &train.inputs, &labels, batch, side).map_err(candle_error)?;
            optimiser.backward_step(&loss).map_err(candle_error)?;
            sum += loss.to_scalar::<f32>().map_err(candle_error)? as f64;
            step += 1;
            progress.inc(1);
        }
        epoch_losses.push(sum / steps_per_epoch as f64);
    }
    let fit_time_s = started.elapsed().as_secs_f64();
    progress.finish();
    let mut description = KeypointNetDescription {
        embodiment: e.name.clone(),
        view: view.to_string(),
        keypoints: e.keypoints.iter().map(|k| k.name.clone()).collect(),
        shape,
        training: TrainReport {
            settings: settings.clone(),
            train_frames: train.inputs.len(),
            epochs: settings.epochs,
            test_frames: test.frames.len(),
            fit_time_s,
            epoch_losses,
            test_mean_px: f64::NAN,
            test_detected_fraction: 0.0,
            test_keypoints: Vec::new(),
        },
    };
    let detector = KeypointNetDetector {
        net,
        description: description.clone(),
        _vars: vars,
    };
    let frames: Vec<&Image> = test.frames.iter().collect();
    let mut detected = Vec::with_capacity(frames.len());
    for chunk in frames.chunks(64) {
        detected.extend(detector.detect_all(chunk)?);
    }
    let errors = keypoint_errors(&description.keypoints, &detected, &test.truth);
    let (mut weighted, mut found, mut visible) = (0.0, 0.0, 0usize);
    for err in &errors {
        let n = err.detected_fraction * err.visible as f64;
        if n > 0.0 {
            weighted += err.mean_px * n;
            found += n;
        }
        visible += err.visible;
    }
    description.training.test_mean_px = if found > 0.0 {
        weighted / found
    } else {
        f64::NAN
    };
    description.training.test_detected_fraction = found / visible.max(1) as f64;
    description.training.test_keypoints = errors;
    std::fs::create_dir_all(out)?;
    detector
        ._vars
        .save(out.join(super::WEIGHTS_FILE))
        .map_err(candle_error)?;
    std::fs::write(
        out.join(super::DESCRIPTION_FILE),
        serde_json::to_string_pretty(&description)?,
    )?;
    Ok(description)
}

/// Weights drawn from a seeded generator (He normal), biases zero, in the
/// variables' name order: the same seed trains the same network.
fn initialise(vars: &VarMap, seed: u64) -> candle_core::Result<()> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data = vars
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("the network's variables were poisoned".into()))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for name in names {
        let var = &data[name];
        let dims = var.dims().to_vec();
        let count: usize = dims.iter().product();
        let values: Vec<f32> = if name.ends_with("bias") {
            vec![0.0; count]
        } else {
            let fan_in: usize = dims[1..].iter().product();
            let normal = Normal::new(0.0, (2.0 / fan_in.max(1) as f64).sqrt())
                .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
            (0..count).map(|_| normal.sample(&mut rng) as f32).collect()
        };
        var.set(&Tensor::from_vec(values, dims, &Device::Cpu)?)?;
    }
    Ok(())
}

/// The training labels in the heatmap's cells: per frame and keypoint, its
/// position (column, row) and whether it is in view.
struct Labels {
    cells: usize,
    positions: Vec<Vec<Option<[f64; 2]>>>,
}

impl Labels {
    fn new(truth: &[Truth], frame_size: [u32; 2], shape: &NetShape) -> Self {
        let cells = shape.heatmap_cells();
        let to_cell =
            |p: f64, size: u32| p * shape.input_px as f64 / size as f64 / STRIDE as f64 - 0.5;
        Self {
            cells,
            positions: truth
                .iter()
                .map(|t| {
                    t.iter()
                        .map(|&(p, visible)| {
                            (visible && p[0].is_finite() && p[1].is_finite()).then(|| {
                                [to_cell(p[0], frame_size[0]), to_cell(p[1], frame_size[1])]
                            })
                        })
                        .collect()
                })
                .collect(),
        }
    }

    /// Targets of the frames `batch`: the Gaussian heatmaps `[B, K, cells²]`,
    /// the columns and rows `[B, K]`, and the in-view mask `[B, K]`.
    fn batch(&self, batch: &[usize]) -> candle_core::Result<[Tensor; 4]> {
        let k = self.positions[0].len();
        let n = self.cells * self.cells;
        let mut heat = vec![0f32; batch.len() * k * n];
        let (mut cols, mut rows, mut mask) = (
            vec![0f32; batch.len() * k],
            vec![0f32; batch.len() * k],
            vec![0f32; batch.len() * k],
        );
        for (b, &i) in batch.iter().enumerate() {
            for (j, p) in self.positions[i].iter().enumerate() {
                let Some([x, y]) = *p else { continue };
                let at = b * k + j;
                cols[at] = x as f32;
                rows[at] = y as f32;
                mask[at] = 1.0;
                let map = &mut heat[at * n..(at + 1) * n];
                let mut total = 0.0;
                for (c, v) in map.iter_mut().enumerate() {
                    let (dx, dy) = ((c % self.cells) as f64 - x, (c / self.cells) as f64 - y);
                    let g = (-(dx * dx + dy * dy) / (2.0 * TARGET_SIGMA_CELLS.powi(2))).exp();
                    *v = g as f32;
                    total += g;
                }
                if total > 0.0 {
                    map.iter_mut().for_each(|v| *v /= total as f32);
                }
            }
        }
        let dev = &Device::Cpu;
        Ok([
            Tensor::from_vec(heat, (batch.len(), k, n), dev)?,
            Tensor::from_vec(cols, (batch.len(), k), dev)?,
            Tensor::from_vec(rows, (batch.len(), k), dev)?,
            Tensor::from_vec(mask, (batch.len(), k), dev)?,
        ])
    }

    /// The column and row of every cell, `[1, 1, cells²]` each.
    fn grid(&self) -> candle_core::Result<(Tensor, Tensor)> {
        let n = self.cells * self.cells;
        let cols: Vec<f32> = (0..n).map(|c| (c % self.cells) as f32).collect();
        let rows: Vec<f32> = (0..n).map(|c| (c / self.cells) as f32).collect();
        Ok((
            Tensor::from_vec(cols, (1, 1, n), &Device::Cpu)?,
            Tensor::from_vec(rows, (1, 1, n), &Device::Cpu)?,
        ))
    }
}

fn batch_loss(
    net: &KeypointNet,
    inputs: &[Vec<u8>],
    labels: &Labels,
    batch: &[usize],
    side: usize,
) -> candle_core::Result<Tensor> {
    let images: Vec<&[u8]> = batch.iter().map(|&i| inputs[i].as_slice()).collect();
    let input = net::input_batch(&images, side)?;
    let [target, cols, rows, mask] = labels.batch(batch)?;
    let (grid_cols, grid_rows) = labels.grid()?;
    let (heat, presence) = net.forward(&input)?;
    let log_p = candle_nn::ops::log_softmax(&heat, D::Minus1)?;
    let p = log_p.exp()?;
    let cross_entropy = (target * &log_p)?.sum(D::Minus1)?.neg()?;
    let mean_col = p.broadcast_mul(&grid_cols)?.sum(D::Minus1)?;
    let mean_row = p.broadcast_mul(&grid_rows)?.sum(D::Minus1)?;
    let distance = ((mean_col - cols)?.abs()? + (mean_row - rows)?.abs()?)?;
    let in_view = mask.sum_all()?.maximum(1.0)?;
    let position = ((cross_entropy + distance)? * &mask)?
        .sum_all()?
        .broadcast_div(&in_view)?;
    // Presence is read where the heatmap points; it does not move the heatmap.
    let z = net::presence_logits(&p.detach(), &presence)?;
    let logistic = ((z.relu()? - (&z * &mask)?)? + (z.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
    position + logistic.mean_all()?
}
