//! The network: a small fully convolutional encoder (stride 8 for context,
//! back up to stride 4 with a skip) whose head gives, per keypoint, a
//! heatmap of where it is and a map of whether it is in view there.
//! Two coordinate channels join the colour ones, so left and right arms
//! (alike in look) are told apart by where they are in the frame.

use candle_core::{Result, Tensor, D};
use candle_nn::{conv2d, Conv2d, Conv2dConfig, Module, VarBuilder};
use serde::{Deserialize, Serialize};

/// Output cells per input pixel, along each axis: heatmaps are at 1/4 of
/// the input's resolution.
pub const STRIDE: usize = 4;

/// Input channels: RGB and the two coordinate ramps.
const INPUT_CHANNELS: usize = 5;

/// The network's shape, saved with its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetShape {
    /// Side of the square input the frame is resized to, pixels.
    pub input_px: usize,
    /// Channels at stride 2, 4 and 8.
    pub widths: [usize; 3],
    /// Keypoints it finds.
    pub keypoints: usize,
}

impl NetShape {
    /// Side of the output heatmaps, cells.
    pub fn heatmap_cells(&self) -> usize {
        self.input_px / STRIDE
    }
}

/// The layers.
pub struct KeypointNet {
    shape: NetShape,
    stride2: Conv2d,
    stride4: [Conv2d; 2],
    stride8: [Conv2d; 3],
    up: Conv2d,
    merged: Conv2d,
    head: Conv2d,
}

impl KeypointNet {
    /// Builds (or, from loaded variables, restores) the layers of `shape`.
    pub fn new(shape: NetShape, vb: VarBuilder) -> Result<Self> {
        let [w2, w4, w8] = shape.widths;
        let down = Conv2dConfig {
            stride: 2,
            padding: 1,
            ..Default::default()
        };
        let same = Conv2dConfig {
            padding: 1,
            ..Default::default()
        };
        Ok(Self {
            stride2: conv2d(INPUT_CHANNELS, w2, 3, down, vb.pp("stride2"))?,
            stride4: [
                conv2d(w2, w4, 3, down, vb.pp("stride4.0"))?,
                conv2d(w4, w4, 3, same, vb.pp("stride4.1"))?,
            ],
            stride8: [
                conv2d(w4, w8, 3, down, vb.pp("stride8.0"))?,
                conv2d(w8, w8, 3, same, vb.pp("stride8.1"))?,
                conv2d(w8, w8, 3, same, vb.pp("stride8.2"))?,
            ],
            up: conv2d(w8, w4, 1, Default::default(), vb.pp("up"))?,
            merged: conv2d(w4, w4, 3, same, vb.pp("merged"))?,
            head: conv2d(
                w4,
                2 * shape.keypoints,
                1,
                Default::default(),
                vb.pp("head"),
            )?,
            shape,
        })
    }

    /// The shape it was built with.
    pub fn shape(&self) -> &NetShape {
        &self.shape
    }

    /// For a batch `[B, 5, S, S]`: heatmap logits and presence logits, each
    /// `[B, K, S/4 * S/4]` (cells in row-major order).
    pub fn forward(&self, input: &Tensor) -> Result<(Tensor, Tensor)> {
        let h = self.stride2.forward(input)?.relu()?;
        let h = self.stride4[0].forward(&h)?.relu()?;
        let skip = self.stride4[1].forward(&h)?.relu()?;
        let mut h = skip.clone();
        for layer in &self.stride8 {
            h = layer.forward(&h)?.relu()?;
        }
        let (_, _, rows, cols) = h.dims4()?;
        let h = self
            .up
            .forward(&h.upsample_nearest2d(2 * rows, 2 * cols)?)?;
        let h = self.merged.forward(&(h + skip)?)?.relu()?;
        let out = self.head.forward(&h)?.flatten_from(2)?;
        let k = self.shape.keypoints;
        Ok((
            out.narrow(1, 0, k)?.contiguous()?,
            out.narrow(1, k, k)?.contiguous()?,
        ))
    }
}

/// Per-cell probabilities from heatmap logits `[B, K, cells]`.
pub fn cell_probabilities(heat_logits: &Tensor) -> Result<Tensor> {
    candle_nn::ops::softmax_last_dim(heat_logits)
}

/// Presence logit per keypoint: its presence map read where its heatmap
/// puts it, `[B, K]`.
pub fn presence_logits(probabilities: &Tensor, presence: &Tensor) -> Result<Tensor> {
    (probabilities * presence)?.sum(D::Minus1)
}

/// The input tensor of a batch of resized RGB images (each `S * S * 3`
/// bytes, row-major): colours in -0.5..0.5, then x and y ramps in -1..1.
pub fn input_batch(images: &[&[u8]], side_px: usize) -> Result<Tensor> {
    let plane = side_px * side_px;
    let mut data = vec![0f32; images.len() * INPUT_CHANNELS * plane];
    for (b, rgb) in images.iter().enumerate() {
        let base = b * INPUT_CHANNELS * plane;
        for (p, px) in rgb.chunks_exact(3).enumerate() {
            for c in 0..3 {
                data[base + c * plane + p] = px[c] as f32 / 255.0 - 0.5;
            }
            let (x, y) = (p % side_px, p / side_px);
            let ramp = |i: usize| (i as f32 + 0.5) / side_px as f32 * 2.0 - 1.0;
            data[base + 3 * plane + p] = ramp(x);
            data[base + 4 * plane + p] = ramp(y);
        }
    }
    Tensor::from_vec(
        data,
        (images.len(), INPUT_CHANNELS, side_px, side_px),
        &candle_core::Device::Cpu,
    )
}
