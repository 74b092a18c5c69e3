//! Whether the video itself can be trusted: enough of the robot's keypoints
//! found, and no keypoint jumping between frames faster than a robot moves.

use pa_core::Evidence;
use serde::{Deserialize, Serialize};

/// Thresholds of the video rules.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VideoRules {
    /// Largest fraction of keypoints (over all frames) that may be missing.
    pub max_missing_fraction: f64,
    /// Largest move of a keypoint between consecutive frames, as a fraction
    /// of the frame's larger side, per 1/16 s.
    pub max_jump_fraction: f64,
}

impl Default for VideoRules {
    fn default() -> Self {
        Self {
            max_missing_fraction: 0.3,
            max_jump_fraction: 0.12,
        }
    }
}

/// Fraction of keypoints not found over all frames (0 when there are none).
pub fn missing_fraction(keypoints_px: &[Vec<Option<[f64; 2]>>]) -> f64 {
    let total: usize = keypoints_px.iter().map(Vec::len).sum();
    let missing = keypoints_px
        .iter()
        .flatten()
        .filter(|p| p.is_none())
        .count();
    missing as f64 / total.max(1) as f64
}

/// What makes the video untrustworthy, one line per rule broken.
pub fn findings(evidence: &Evidence, names: &[String], rules: &VideoRules) -> Vec<String> {
    let mut out = Vec::new();
    let frames = evidence.keypoints_px;
    let total: usize = frames.iter().map(Vec::len).sum();
    if total == 0 {
        return out;
    }
    let fraction = missing_fraction(frames);
    if fraction > rules.max_missing_fraction {
        out.push(format!(
            "{:.0}% of the keypoints were not found in the video (at most {:.0}% allowed): it cannot be trusted",
            100.0 * fraction,
            100.0 * rules.max_missing_fraction
        ));
    }
    let side = evidence.frame_size_px[0].max(evidence.frame_size_px[1]) as f64;
    let per_frame = rules.max_jump_fraction * side * (16.0 / evidence.fps.max(1e-6));
    let mut worst: Option<(f64, usize, usize)> = None;
    for (k, pair) in frames.windows(2).enumerate() {
        for (j, (a, b)) in pair[0].iter().zip(&pair[1]).enumerate() {
            if let (Some(a), Some(b)) = (a, b) {
                let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                if d > per_frame && worst.is_none_or(|w| d > w.0) {
                    worst = Some((d, j, k));
                }
            }
        }
    }
    if let Some((d, j, k)) = worst {
        out.push(format!(
            "{} jumps {d:.0} px between frames {k} and {} (at most {per_frame:.0} px): the video is not a continuous motion",
            names.get(j).map(String::as_str).unwrap_or("a keypoint"),
            k + 1
        ));
    }
    out
}
