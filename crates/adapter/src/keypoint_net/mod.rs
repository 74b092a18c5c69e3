//! A keypoint network learned here, on CPU, from a collection's frames and
//! projected keypoints (candle): the detector for frames without markers
//! when no pose model from elsewhere is at hand, and the measure of how the
//! adapter behaves with a learned detector instead of the markers.
//!
//! [`net`] is the network, [`train`] fits it; [`KeypointNetDetector`] runs a
//! saved one as a [`KeypointDetector`]. A saved network is a folder with
//! `keypoint_net.json` (what it is for, its shape, its training report) and
//! `keypoint_net.safetensors` (the weights).

pub mod net;
pub mod track;
pub mod train;

use std::path::{Path, PathBuf};

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use pa_core::Image;
use serde::{Deserialize, Serialize};

use crate::detector::{KeypointDetector, Keypoints};
use crate::AdapterError;
use net::{KeypointNet, NetShape, STRIDE};
pub use train::{train_keypoint_net, KeypointNetTraining, TrainReport};

/// File of the description, in a network's folder.
pub const DESCRIPTION_FILE: &str = "keypoint_net.json";
/// File of the weights, in a network's folder.
pub const WEIGHTS_FILE: &str = "keypoint_net.safetensors";

/// Presence probability under which a keypoint is reported missing.
pub const PRESENCE_THRESHOLD: f32 = 0.5;

/// Half-width of the window around the strongest cell whose probabilities
/// give the sub-cell position, cells.
const REFINE_RADIUS_CELLS: usize = 2;

/// Frames of a video run through the network at once.
const VIDEO_BATCH_FRAMES: usize = 32;

/// What `keypoint_net.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeypointNetDescription {
    /// Embodiment it finds.
    pub embodiment: String,
    /// Camera view it was trained on.
    pub view: String,
    /// Keypoint names, in output order.
    pub keypoints: Vec<String>,
    /// The network's shape.
    pub shape: NetShape,
    /// How it was trained and how well it did on the held-out frames.
    pub training: TrainReport,
}

impl KeypointNetDescription {
    /// The training summary and the held-out error per keypoint, as a table.
    pub fn report(&self) -> String {
        let t = &self.training;
        let mut report = format!(
            "keypoint network for {} ({}): {} frames x {} epochs in {:.0} s; on {} held-out frames {:.1}% of the keypoints in view found, {:.2} px mean error\n",
            self.embodiment,
            self.view,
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
}

/// A trained keypoint network as a detector.
pub struct KeypointNetDetector {
    net: KeypointNet,
    description: KeypointNetDescription,
    // Holds the weights the layers were built from.
    _vars: VarMap,
}

impl KeypointNetDetector {
    /// Reads the network saved in `dir`.
    pub fn load(dir: &Path) -> Result<Self, AdapterError> {
        let path = dir.join(DESCRIPTION_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            AdapterError::Data(format!(
                "{}: {e} (train one with `adapter train-detector`)",
                path.display()
            ))
        })?;
        let description: KeypointNetDescription = serde_json::from_str(&text)
            .map_err(|e| AdapterError::Data(format!("{}: {e}", path.display())))?;
        if description.keypoints.len() != description.shape.keypoints
            || description.shape.input_px < 2 * STRIDE * 2
            || !description.shape.input_px.is_multiple_of(2 * STRIDE)
        {
            return Err(AdapterError::Data(format!(
                "{}: the shape {:?} does not fit {} keypoints (input a multiple of {})",
                path.display(),
                description.shape,
                description.keypoints.len(),
                2 * STRIDE
            )));
        }
        let mut vars = VarMap::new();
        let net = KeypointNet::new(
            description.shape.clone(),
            VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu),
        )
        .map_err(candle_error)?;
        let weights = dir.join(WEIGHTS_FILE);
        vars.load(&weights)
            .map_err(|e| AdapterError::Data(format!("{}: {e}", weights.display())))?;
        Ok(Self {
            net,
            description,
            _vars: vars,
        })
    }

    /// What it is for and how it was trained.
    pub fn description(&self) -> &KeypointNetDescription {
        &self.description
    }

    /// Keypoints of several frames at once (one forward pass), each frame
    /// on its own.
    pub fn detect_all(&self, frames: &[&Image]) -> Result<Vec<Keypoints>, AdapterError> {
        let maps = self.heatmaps(frames)?;
        let cells = self.net.shape().heatmap_cells();
        Ok(frames
            .iter()
            .zip(&maps)
            .map(|(frame, keypoints)| {
                keypoints
                    .iter()
                    .map(|k| {
                        k.present.then(|| {
                            let best = track::peak_candidates(&k.map, cells)[0].0;
                            self.frame_pixels(frame, refined_cell(&k.map, cells, best))
                        })
                    })
                    .collect()
            })
            .collect())
    }

    /// Keypoints of a video's frames, each keypoint kept on the same part
    /// from frame to frame (see [`track`]).
    pub fn detect_tracked(&self, frames: &[&Image]) -> Result<Vec<Keypoints>, AdapterError> {
        let mut maps = Vec::with_capacity(frames.len());
        for chunk in frames.chunks(VIDEO_BATCH_FRAMES) {
            maps.extend(self.heatmaps(chunk)?);
        }
        let cells = self.net.shape().heatmap_cells();
        let k = self.description.keypoints.len();
        let mut keypoints: Vec<Keypoints> = vec![vec![None; k]; frames.len()];
        for j in 0..k {
            let candidates: Vec<Vec<(usize, f32)>> = maps
                .iter()
                .map(|m| match m[j].present {
                    true => track::peak_candidates(&m[j].map, cells),
                    false => Vec::new(),
                })
                .collect();
            let path = track::smoothest_path(&candidates, cells);
            for (t, choice) in path.iter().enumerate() {
                if let Some(i) = *choice {
                    let cell = refined_cell(&maps[t][j].map, cells, candidates[t][i].0);
                    keypoints[t][j] = Some(self.frame_pixels(frames[t], cell));
                }
            }
        }
        Ok(keypoints)
    }

    /// Per frame and keypoint, its cell probabilities and whether it is in view.
    fn heatmaps(&self, frames: &[&Image]) -> Result<Vec<Vec<Heatmap>>, AdapterError> {
        if frames.is_empty() {
            return Ok(Vec::new());
        }
        let side = self.net.shape().input_px;
        let resized: Vec<Vec<u8>> = frames.iter().map(|f| resize_rgb(f, side)).collect();
        let views: Vec<&[u8]> = resized.iter().map(Vec::as_slice).collect();
        let input = net::input_batch(&views, side).map_err(candle_error)?;
        let (heat, presence) = self.net.forward(&input).map_err(candle_error)?;
        let probabilities = net::cell_probabilities(&heat).map_err(candle_error)?;
        let present = net::presence_logits(&probabilities, &presence).map_err(candle_error)?;
        let probabilities: Vec<Vec<Vec<f32>>> = probabilities.to_vec3().map_err(candle_error)?;
        let present: Vec<Vec<f32>> = present.to_vec2().map_err(candle_error)?;
        Ok(probabilities
            .into_iter()
            .zip(present)
            .map(|(maps, logits)| {
                maps.into_iter()
                    .zip(logits)
                    .map(|(map, logit)| Heatmap {
                        map,
                        present: sigmoid(logit) >= PRESENCE_THRESHOLD,
                    })
                    .collect()
            })
            .collect())
    }

    /// A heatmap position (column, row) in `frame`'s pixels.
    fn frame_pixels(&self, frame: &Image, [x, y]: [f64; 2]) -> [f64; 2] {
        let side = self.net.shape().input_px as f64;
        // Cell i's centre is input pixel (i + 0.5) * STRIDE.
        [
            (x + 0.5) * STRIDE as f64 * frame.width as f64 / side,
            (y + 0.5) * STRIDE as f64 * frame.height as f64 / side,
        ]
    }
}

/// One keypoint's output for one frame.
struct Heatmap {
    map: Vec<f32>,
    present: bool,
}

impl KeypointDetector for KeypointNetDetector {
    fn detect(&self, image: &Image) -> pa_core::Result<Keypoints> {
        self.detect_all(&[image])
            .map(|mut k| k.remove(0))
            .map_err(|e| pa_core::Error::Adapter(format!("keypoint network: {e}")))
    }

    fn detect_video(&self, frames: &[Image]) -> pa_core::Result<Vec<Keypoints>> {
        let frames: Vec<&Image> = frames.iter().collect();
        self.detect_tracked(&frames)
            .map_err(|e| pa_core::Error::Adapter(format!("keypoint network: {e}")))
    }

    fn describe(&self) -> String {
        let t = &self.description.training;
        format!(
            "keypoint network learned here ({} keypoints, {} px input, {} frames x {} epochs; held-out mean error {:.2} px)",
            self.description.keypoints.len(),
            self.description.shape.input_px,
            t.train_frames,
            t.epochs,
            t.test_mean_px
        )
    }
}

/// Where a network's description is, for messages.
pub fn description_path(dir: &Path) -> PathBuf {
    dir.join(DESCRIPTION_FILE)
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Sub-cell position (column, row) of a heatmap's peak at cell `best`: the
/// probability-weighted mean of the cells near it, so a second bump
/// elsewhere does not pull it away.
fn refined_cell(map: &[f32], cells: usize, best: usize) -> [f64; 2] {
    let (bx, by) = (best % cells, best / cells);
    let r = REFINE_RADIUS_CELLS;
    let (mut sum, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
    for y in by.saturating_sub(r)..(by + r + 1).min(cells) {
        for x in bx.saturating_sub(r)..(bx + r + 1).min(cells) {
            let p = map[y * cells + x] as f64;
            sum += p;
            sx += p * x as f64;
            sy += p * y as f64;
        }
    }
    if sum > 0.0 {
        [sx / sum, sy / sum]
    } else {
        [bx as f64, by as f64]
    }
}

/// `image` resized to `side` x `side` (each axis scaled on its own), RGB bytes.
pub fn resize_rgb(image: &Image, side: usize) -> Vec<u8> {
    if image.width as usize == side && image.height as usize == side {
        return image.rgb.clone();
    }
    match image::RgbImage::from_raw(image.width, image.height, image.rgb.clone()) {
        Some(buffer) => image::imageops::resize(
            &buffer,
            side as u32,
            side as u32,
            image::imageops::FilterType::Triangle,
        )
        .into_raw(),
        // A frame whose bytes do not match its size: nothing to find in it.
        None => vec![0; side * side * 3],
    }
}

/// The error's message, without the backtrace candle appends to it.
fn candle_error(e: candle_core::Error) -> AdapterError {
    let text = e.to_string();
    let message = text.lines().next().unwrap_or("").trim();
    AdapterError::Data(format!("keypoint network: {message}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refinement_stays_near_the_strongest_cell() {
        let cells = 8;
        let mut map = vec![0.0f32; cells * cells];
        // A bump between columns 2 and 3 of row 4, and a weaker far one.
        map[4 * cells + 2] = 0.3;
        map[4 * cells + 3] = 0.3;
        map[7] = 0.25;
        let [x, y] = refined_cell(&map, cells, 4 * cells + 2);
        assert!((x - 2.5).abs() < 1e-9 && (y - 4.0).abs() < 1e-9, "{x} {y}");
    }

    #[test]
    fn a_frame_of_the_wrong_size_is_blank_not_a_panic() {
        let bad = Image {
            width: 10,
            height: 10,
            rgb: vec![1; 7],
        };
        assert_eq!(resize_rgb(&bad, 8), vec![0; 8 * 8 * 3]);
    }
}
