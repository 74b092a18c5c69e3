//! Whether the video itself can be trusted: enough of the robot's keypoints
//! found (of those the camera could see), and no keypoint jumping between
//! frames faster than a robot moves.

use pa_core::embodiment::NamedCamera;
use pa_core::{Embodiment, Evidence, Workspace};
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

/// Per row of joints, per keypoint: whether `camera` (placed by those
/// joints: a head camera moves with the torso) could see the keypoint: it
/// projects inside the image, in front of the camera, and the table top
/// (when `table` is given) does not stand between. The robot's own links
/// hide no keypoint (as the renderer draws the markers); objects are not
/// known here, so a keypoint behind one counts as one the camera could see.
pub fn keypoints_in_view(
    e: &Embodiment,
    camera: &NamedCamera,
    rows: &[Vec<f64>],
    table: Option<&Workspace>,
) -> Vec<Vec<bool>> {
    rows.iter()
        .map(|q| {
            let cam = e.place_camera(camera, q);
            let eye = pa_core::kinematics::origin(&cam.world_from_camera);
            e.keypoints_world(q)
                .into_iter()
                .map(|p| {
                    let in_image = cam.project(p).is_some_and(|(px, _)| cam.in_image(px));
                    in_image && !table.is_some_and(|w| behind_table(w, eye, p))
                })
                .collect()
        })
        .collect()
}

/// Whether the table top hides `p` from a camera at `eye`: the line of
/// sight crosses the table top's rectangle.
fn behind_table(w: &Workspace, eye: glam::DVec3, p: glam::DVec3) -> bool {
    let z = w.table_top_z_m;
    if !z.is_finite() || (eye.z - z) * (p.z - z) >= 0.0 {
        return false;
    }
    let at = eye + (p - eye) * ((z - eye.z) / (p.z - eye.z));
    (w.table_x_m.0..=w.table_x_m.1).contains(&at.x)
        && (w.table_y_m.0..=w.table_y_m.1).contains(&at.y)
}

/// What makes the video untrustworthy, one line per rule broken. With
/// `in_view` (per frame, per keypoint: whether the camera could see it,
/// [`keypoints_in_view`]), only keypoints the camera could see count as
/// missing when not found; without it, every keypoint does.
pub fn findings(
    evidence: &Evidence,
    names: &[String],
    rules: &VideoRules,
    in_view: Option<&[Vec<bool>]>,
) -> Vec<String> {
    let mut out = Vec::new();
    let frames = evidence.keypoints_px;
    let total: usize = frames.iter().map(Vec::len).sum();
    if total == 0 {
        return out;
    }
    let (fraction, unseen) = match in_view {
        Some(view) => {
            // A keypoint found counts as seen wherever the joints say it is.
            let (mut expected, mut missing) = (0usize, 0usize);
            for (k, frame) in frames.iter().enumerate() {
                for (j, p) in frame.iter().enumerate() {
                    let seeable = view.get(k).and_then(|r| r.get(j)).copied().unwrap_or(true);
                    if seeable || p.is_some() {
                        expected += 1;
                    }
                    if seeable && p.is_none() {
                        missing += 1;
                    }
                }
            }
            (missing as f64 / expected.max(1) as f64, total - expected)
        }
        None => (missing_fraction(frames), 0),
    };
    if fraction > rules.max_missing_fraction {
        let left_out = if unseen > 0 {
            format!(
                "; {:.0}% were out of the camera's view and not counted",
                100.0 * unseen as f64 / total as f64
            )
        } else {
            String::new()
        };
        out.push(format!(
            "{:.0}% of the keypoints {}were not found in the video (at most {:.0}% allowed{left_out}): it cannot be trusted",
            100.0 * fraction,
            if in_view.is_some() { "the camera could see " } else { "" },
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
