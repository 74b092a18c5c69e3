//! What a YOLO-Pose model needs around it: the letterbox that fits a frame
//! into its square input (aspect kept, grey 114 padding, RGB, CHW, 0..1),
//! and the decoding of its `[1, 4 + classes + 3K, N]` output (boxes, class
//! scores, per keypoint x, y and a visibility score) with a score threshold
//! and non-maximum suppression, mapped back to the frame's pixels. Pure
//! arithmetic, independent of the runtime that runs the model.

use image::imageops::FilterType;
use image::RgbImage;
use pa_core::Image;

use crate::detector::Keypoints;

/// Thresholds of the decoding (Ultralytics' defaults for the first two).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSettings {
    /// Lowest class score a detection may have.
    pub score_threshold: f32,
    /// Overlap above which the weaker of two boxes is dropped.
    pub iou_threshold: f32,
    /// Lowest visibility score of a keypoint reported as seen.
    pub keypoint_threshold: f32,
}

impl Default for PoseSettings {
    fn default() -> Self {
        Self {
            score_threshold: 0.25,
            iou_threshold: 0.7,
            keypoint_threshold: 0.5,
        }
    }
}

/// The grey of the letterbox's padding, as Ultralytics pads.
pub const PAD_VALUE: u8 = 114;

/// How a frame was fitted into the model's input: scaled by `scale`, then
/// offset by `pad_x_px`, `pad_y_px` (input pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Letterbox {
    /// Input pixels per frame pixel.
    pub scale: f64,
    /// Padding left of the scaled frame, input pixels.
    pub pad_x_px: f64,
    /// Padding above the scaled frame, input pixels.
    pub pad_y_px: f64,
    /// The scaled frame's size, input pixels.
    pub scaled: (u32, u32),
    /// The model's input size, pixels.
    pub input: (u32, u32),
}

impl Letterbox {
    /// The fit of a `frame` (width, height) into `input` (width, height).
    pub fn fit(frame: (u32, u32), input: (u32, u32)) -> Self {
        let scale = (input.0 as f64 / frame.0 as f64).min(input.1 as f64 / frame.1 as f64);
        let scaled = (
            ((frame.0 as f64 * scale).round() as u32).clamp(1, input.0),
            ((frame.1 as f64 * scale).round() as u32).clamp(1, input.1),
        );
        Self {
            scale,
            pad_x_px: ((input.0 - scaled.0) / 2) as f64,
            pad_y_px: ((input.1 - scaled.1) / 2) as f64,
            scaled,
            input,
        }
    }

    /// A point of the input in frame pixels.
    pub fn to_frame(&self, x: f64, y: f64) -> [f64; 2] {
        [
            (x - self.pad_x_px) / self.scale,
            (y - self.pad_y_px) / self.scale,
        ]
    }

    /// The model's input for `frame`: `[3, height, width]` values in 0..1,
    /// channel after channel (the batch of one is the caller's).
    pub fn tensor(&self, frame: &Image) -> Vec<f32> {
        let (w, h) = self.input;
        let plane = (w * h) as usize;
        let mut out = vec![PAD_VALUE as f32 / 255.0; 3 * plane];
        let Some(src) = RgbImage::from_raw(frame.width, frame.height, frame.rgb.clone()) else {
            return out;
        };
        let scaled =
            image::imageops::resize(&src, self.scaled.0, self.scaled.1, FilterType::Triangle);
        let (x0, y0) = (self.pad_x_px as u32, self.pad_y_px as u32);
        for (x, y, px) in scaled.enumerate_pixels() {
            let at = ((y + y0) * w + x + x0) as usize;
            for c in 0..3 {
                out[c * plane + at] = px[c] as f32 / 255.0;
            }
        }
        out
    }
}

/// One detected robot (or object of another class).
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// The class with the highest score.
    pub class: usize,
    /// That score.
    pub score: f32,
    /// The box, `[x0, y0, x1, y1]`, input pixels.
    pub box_px: [f64; 4],
    /// Per keypoint: `[x, y]` in input pixels and its visibility score.
    pub keypoints: Vec<([f64; 2], f32)>,
}

/// Every candidate of a model output over the score threshold. `output`
/// holds `shape` = `[1, channels, anchors]` (Ultralytics' export) or
/// `[1, anchors, channels]`; channels must be `4 + classes + 3 * keypoints`.
pub fn decode(
    output: &[f32],
    shape: &[usize],
    keypoints: usize,
    settings: &PoseSettings,
) -> Result<Vec<Detection>, String> {
    let (a, b) = match shape {
        [1, a, b] | [a, b] => (*a, *b),
        _ => {
            return Err(format!(
                "a pose model's output is [1, 4 + classes + 3K, N]; this one is {shape:?}"
            ))
        }
    };
    if output.len() != a * b {
        return Err(format!(
            "an output of shape {shape:?} with {} values",
            output.len()
        ));
    }
    let fits = |c: usize| c > 4 + 3 * keypoints;
    // The channel axis is the one that can hold a class and the keypoints;
    // where both can, the shorter (Ultralytics puts channels first).
    let channels_first = match (fits(a), fits(b)) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => a <= b,
        (false, false) => {
            return Err(format!(
                "an output of shape {shape:?} has no axis of 4 + classes + 3 x {keypoints} channels"
            ))
        }
    };
    let (channels, anchors) = if channels_first { (a, b) } else { (b, a) };
    let classes = channels - 4 - 3 * keypoints;
    let at = |c: usize, i: usize| {
        if channels_first {
            output[c * anchors + i]
        } else {
            output[i * channels + c]
        }
    };
    let mut found = Vec::new();
    for i in 0..anchors {
        let (class, score) =
            (0..classes)
                .map(|k| (k, at(4 + k, i)))
                .fold(
                    (0, f32::NEG_INFINITY),
                    |best, c| if c.1 > best.1 { c } else { best },
                );
        // A NaN score is no detection.
        if score.is_nan() || score < settings.score_threshold {
            continue;
        }
        let (cx, cy, w, h) = (
            at(0, i) as f64,
            at(1, i) as f64,
            at(2, i) as f64,
            at(3, i) as f64,
        );
        let base = 4 + classes;
        found.push(Detection {
            class,
            score,
            box_px: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
            keypoints: (0..keypoints)
                .map(|k| {
                    let c = base + 3 * k;
                    ([at(c, i) as f64, at(c + 1, i) as f64], at(c + 2, i))
                })
                .collect(),
        });
    }
    Ok(found)
}

/// Overlap of two boxes: intersection over union.
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let area = |r: &[f64; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Non-maximum suppression per class: strongest first, dropping every box
/// that overlaps a kept one of its class by more than `iou_threshold`.
pub fn nms(mut found: Vec<Detection>, iou_threshold: f32) -> Vec<Detection> {
    found.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Detection> = Vec::new();
    for d in found {
        if kept
            .iter()
            .all(|k| k.class != d.class || iou(&k.box_px, &d.box_px) <= iou_threshold as f64)
        {
            kept.push(d);
        }
    }
    kept
}

/// The robot's keypoints in frame pixels: those of the strongest detection
/// after suppression, a keypoint under the visibility threshold (or outside
/// the frame) missing; all missing when nothing was detected.
pub fn robot_keypoints(
    kept: &[Detection],
    letterbox: &Letterbox,
    frame: (u32, u32),
    keypoints: usize,
    settings: &PoseSettings,
) -> Keypoints {
    let Some(best) = kept.first() else {
        return vec![None; keypoints];
    };
    best.keypoints
        .iter()
        .map(|(p, v)| {
            let q = letterbox.to_frame(p[0], p[1]);
            let inside =
                q[0] >= 0.0 && q[1] >= 0.0 && q[0] <= frame.0 as f64 && q[1] <= frame.1 as f64;
            (*v >= settings.keypoint_threshold && inside).then_some(q)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `[1, 4 + 1 + 3K, N]` output, channels first, from per-anchor rows.
    fn output(rows: &[Vec<f32>]) -> (Vec<f32>, Vec<usize>) {
        let c = rows[0].len();
        let n = rows.len();
        let mut out = vec![0.0; c * n];
        for (i, r) in rows.iter().enumerate() {
            for (k, v) in r.iter().enumerate() {
                out[k * n + i] = *v;
            }
        }
        (out, vec![1, c, n])
    }

    #[test]
    fn the_letterbox_keeps_the_aspect_and_maps_back() {
        // A 320 x 240 frame into 640 x 640: scale 2, 80 px of padding above and below.
        let lb = Letterbox::fit((320, 240), (640, 640));
        assert_eq!((lb.scale, lb.pad_x_px, lb.pad_y_px), (2.0, 0.0, 80.0));
        assert_eq!(lb.scaled, (640, 480));
        assert_eq!(lb.to_frame(100.0, 80.0), [50.0, 0.0]);
        assert_eq!(lb.to_frame(640.0, 560.0), [320.0, 240.0]);
        // A uniform frame: its value inside, the padding's grey outside.
        let frame = Image {
            width: 4,
            height: 2,
            rgb: [255u8, 0, 51].repeat(8),
        };
        let lb = Letterbox::fit((4, 2), (8, 8));
        let t = lb.tensor(&frame);
        assert_eq!(t.len(), 3 * 64);
        let pad = 114.0 / 255.0;
        assert_eq!(t[0], pad, "the top rows are padding");
        assert_eq!(t[2 * 8 + 3], 1.0, "red channel inside the frame");
        assert_eq!(t[64 + 2 * 8 + 3], 0.0, "green channel");
        assert_eq!(t[128 + 5 * 8], 0.2, "blue channel");
        assert_eq!(t[128 + 7 * 8 + 7], pad);
    }

    #[test]
    fn detections_are_thresholded_suppressed_and_mapped_to_the_frame() {
        let s = PoseSettings::default();
        // Two keypoints. Anchor 0: strong; 1: a weaker near-copy (suppressed);
        // 2: under the score threshold; 3: elsewhere, weaker, kept.
        let row = |cx: f32, score: f32, v2: f32| {
            vec![
                cx,
                200.0,
                100.0,
                50.0,
                score,
                cx - 10.0,
                190.0,
                0.9,
                cx + 10.0,
                210.0,
                v2,
            ]
        };
        let (out, shape) = output(&[
            row(300.0, 0.9, 0.8),
            row(302.0, 0.8, 0.8),
            row(100.0, 0.2, 0.8),
            row(500.0, 0.5, 0.1),
        ]);
        let found = decode(&out, &shape, 2, &s).unwrap();
        assert_eq!(found.len(), 3, "anchor 2 is under the threshold");
        assert_eq!(found[0].box_px, [250.0, 175.0, 350.0, 225.0]);
        let kept = nms(found, s.iou_threshold);
        assert_eq!(kept.len(), 2);
        assert_eq!((kept[0].score, kept[1].score), (0.9, 0.5));
        // A 320 x 240 frame letterboxed into 640 x 640.
        let lb = Letterbox::fit((320, 240), (640, 640));
        let k = robot_keypoints(&kept, &lb, (320, 240), 2, &s);
        assert_eq!(k, vec![Some([145.0, 55.0]), Some([155.0, 65.0])]);
        // The weaker detection's second keypoint is not visible enough.
        let k = robot_keypoints(&kept[1..], &lb, (320, 240), 2, &s);
        assert_eq!(k[1], None);
        assert_eq!(
            robot_keypoints(&[], &lb, (320, 240), 2, &s),
            vec![None, None]
        );
        // The same output laid out anchors first decodes the same.
        let c = shape[1];
        let n = shape[2];
        let mut t = vec![0.0; c * n];
        for ch in 0..c {
            for i in 0..n {
                t[i * c + ch] = out[ch * n + i];
            }
        }
        let again = decode(&t, &[1, n, c], 2, &s).unwrap();
        assert_eq!(again, decode(&out, &shape, 2, &s).unwrap());
    }

    #[test]
    fn an_output_of_the_wrong_shape_is_an_error() {
        let s = PoseSettings::default();
        assert!(decode(&[0.0; 12], &[1, 3, 4], 2, &s)
            .unwrap_err()
            .contains("no axis"));
        assert!(decode(&[0.0; 12], &[1, 2, 2, 3], 2, &s).is_err());
        assert!(decode(&[0.0; 11], &[1, 11, 2], 2, &s)
            .unwrap_err()
            .contains("values"));
    }

    #[test]
    fn iou_of_boxes() {
        let a = [0.0, 0.0, 2.0, 2.0];
        assert_eq!(iou(&a, &a), 1.0);
        assert_eq!(iou(&a, &[1.0, 0.0, 3.0, 2.0]), 2.0 / 6.0);
        assert_eq!(iou(&a, &[5.0, 5.0, 6.0, 6.0]), 0.0);
    }
}
