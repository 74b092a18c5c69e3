//! What a YOLO-Pose model needs around it: the letterbox that fits a frame
//! into its square input (aspect kept, grey 114 padding, RGB, CHW, 0..1),
//! and the decoding of its `[1, 4 + classes + 3K, N]` output (boxes, class
//! scores, per keypoint x, y and a visibility score) with a score threshold
//! and non-maximum suppression, mapped back to the frame's pixels. Pure
//! arithmetic, independent of the runtime that runs the model.

use pa_core::Image;

use super::resize::resize_linear;
use crate::detector::Keypoints;

/// Thresholds of the decoding (Ultralytics' defaults), and the input size
/// of a model that leaves it open.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSettings {
    /// A detection's class score must exceed this.
    pub score_threshold: f32,
    /// Overlap above which the weaker of two boxes is dropped.
    pub iou_threshold: f32,
    /// Lowest visibility score of a keypoint reported as seen (Ultralytics
    /// zeroes keypoints under 0.5).
    pub keypoint_threshold: f32,
    /// The longer side a model with an open input size is run at, pixels
    /// (the predictor's `imgsz`); the other side is padded only to a
    /// multiple of the model's stride, as Ultralytics does. `None` (the
    /// default): the size the model was exported at (the longer side of its
    /// metadata's `imgsz`, which is what it was trained at), or
    /// [`DEFAULT_OPEN_INPUT_PX`] when the metadata does not say. A size
    /// given here wins over the metadata; a fixed input ignores it.
    pub open_input_px: Option<u32>,
}

impl Default for PoseSettings {
    fn default() -> Self {
        Self {
            score_threshold: 0.25,
            iou_threshold: 0.7,
            keypoint_threshold: 0.5,
            open_input_px: None,
        }
    }
}

/// The longer side an open input is run at when neither the settings nor
/// the export's metadata say (Ultralytics' predictor's default `imgsz`).
pub const DEFAULT_OPEN_INPUT_PX: u32 = 640;

/// Where the side an open input is run at came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpenSideFrom {
    /// [`PoseSettings::open_input_px`], given by the caller.
    Given,
    /// The export's metadata (`imgsz`).
    Export,
    /// Neither: [`DEFAULT_OPEN_INPUT_PX`].
    Default,
}

impl PoseSettings {
    /// The longer side a model with an open input is run at, pixels, and
    /// where it came from: the one given in the settings, else the longer
    /// side of the export's `imgsz`, else [`DEFAULT_OPEN_INPUT_PX`].
    pub fn open_side(&self, facts: &ExportFacts) -> (u32, OpenSideFrom) {
        if let Some(side) = self.open_input_px.filter(|s| *s > 0) {
            return (side, OpenSideFrom::Given);
        }
        match facts.image_size.map(|(h, w)| h.max(w)).filter(|s| *s > 0) {
            Some(side) => (side, OpenSideFrom::Export),
            None => (DEFAULT_OPEN_INPUT_PX, OpenSideFrom::Default),
        }
    }
}

/// The grey of the letterbox's padding, as Ultralytics pads.
pub const PAD_VALUE: u8 = 114;

/// How a frame was fitted into the model's input, as Ultralytics'
/// `LetterBox` fits it: scaled with the aspect kept (each side rounded),
/// then padded with grey, half on each side (the odd pixel right and
/// below).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Letterbox {
    /// The frame's size (width, height), pixels.
    pub frame: (u32, u32),
    /// The scaled frame's size, input pixels.
    pub scaled: (u32, u32),
    /// Padding left of and above the scaled frame, input pixels.
    pub pad_px: (u32, u32),
    /// The model's input size (width, height), pixels.
    pub input: (u32, u32),
}

impl Letterbox {
    /// The fit of a `frame` (width, height) into `target` (width, height).
    /// With `stride`, the target bounds the scale only and the input is the
    /// smallest multiple of the stride around the scaled frame (Ultralytics'
    /// `auto`, for a model with an open input size).
    pub fn fit(frame: (u32, u32), target: (u32, u32), stride: Option<u32>) -> Self {
        let (fw, fh) = (frame.0.max(1) as f64, frame.1.max(1) as f64);
        let scale = (target.0 as f64 / fw).min(target.1 as f64 / fh);
        // Python's round: half to even.
        let side = |v: f64, most: u32| ((v * scale).round_ties_even() as u32).clamp(1, most.max(1));
        let scaled = (side(fw, target.0), side(fh, target.1));
        let mut pad = (target.0 - scaled.0, target.1 - scaled.1);
        if let Some(s) = stride.filter(|s| *s > 0) {
            pad = (pad.0 % s, pad.1 % s);
        }
        Self {
            frame: (fw as u32, fh as u32),
            scaled,
            pad_px: (pad.0 / 2, pad.1 / 2),
            input: (scaled.0 + pad.0, scaled.1 + pad.1),
        }
    }

    /// A point of the input in frame pixels, clipped to the frame, as
    /// Ultralytics' `scale_coords` maps keypoints back (its scale and
    /// padding recomputed from the input's and the frame's sizes).
    pub fn to_frame(&self, x: f64, y: f64) -> [f64; 2] {
        let (fw, fh) = (self.frame.0 as f64, self.frame.1 as f64);
        let (iw, ih) = (self.input.0 as f64, self.input.1 as f64);
        let gain = (ih / fh).min(iw / fw);
        let side = |v: f64| (v * gain).round_ties_even().max(1.0);
        let (nw, nh) = (side(fw), side(fh));
        let pad = |free: f64| (free / 2.0 - 0.1).round_ties_even();
        [
            ((x - pad(iw - nw)) / (nw / fw)).clamp(0.0, fw),
            ((y - pad(ih - nh)) / (nh / fh)).clamp(0.0, fh),
        ]
    }

    /// The model's input for `frame`: `[3, height, width]` values in 0..1,
    /// channel after channel (the batch of one is the caller's), the frame
    /// resized as OpenCV's bilinear filter does.
    pub fn tensor(&self, frame: &Image) -> Vec<f32> {
        let (w, h) = self.input;
        let plane = (w * h) as usize;
        let mut out = vec![PAD_VALUE as f32 / 255.0; 3 * plane];
        if frame.rgb.len() != (frame.width * frame.height * 3) as usize {
            return out;
        }
        let scaled = resize_linear(frame, self.scaled.0, self.scaled.1);
        let (x0, y0) = self.pad_px;
        for (i, px) in scaled.rgb.chunks_exact(3).enumerate() {
            let (x, y) = (i as u32 % scaled.width, i as u32 / scaled.width);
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

/// How a pose model's output is laid out, as Ultralytics exports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputLayout {
    /// `[1, 4 + classes + D K, anchors]`: per anchor a box (centre, size),
    /// class scores and the keypoints, before suppression.
    Anchors {
        /// Class scores per anchor.
        classes: usize,
        /// Channels come first (Ultralytics' order) rather than anchors.
        channels_first: bool,
        /// Boxes are corners (x0, y0, x1, y1) rather than centre and size:
        /// the tensor inside an export with NMS, read before its suppression.
        corners: bool,
    },
    /// `[1, N, 6 + D K]`, suppressed already (an export with `nms=True`,
    /// or an end-to-end model such as YOLO26): per row a box (corners),
    /// the score, the class, the keypoints; unused rows score 0.
    EndToEnd,
}

/// What a pose model finds: its output's layout and its keypoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PoseHead {
    /// The output's layout.
    pub layout: OutputLayout,
    /// Keypoints per detection.
    pub keypoints: usize,
    /// Values per keypoint: 3 (x, y, visibility) or 2 (x, y, always seen).
    pub keypoint_dims: usize,
}

/// What an Ultralytics export says of itself in its metadata.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExportFacts {
    /// `kpt_shape`: keypoints and values per keypoint.
    pub keypoint_shape: Option<(usize, usize)>,
    /// Number of class `names`.
    pub classes: Option<usize>,
    /// Boxes come out suppressed (`end2end`, or `nms` among the export's args).
    pub end_to_end: Option<bool>,
    /// The largest stride, pixels.
    pub stride: Option<u32>,
    /// `imgsz` at export (height, width), pixels.
    pub image_size: Option<(u32, u32)>,
    /// The score threshold and IoU of the suppression inside an export
    /// with `nms=True` (its `conf` and `iou` args).
    pub suppression: Option<(f32, f32)>,
}

impl ExportFacts {
    /// Reads the metadata properties (key, value) of an ONNX file as
    /// Ultralytics writes them (Python literals); other keys are ignored.
    pub fn from_properties<'a>(properties: impl IntoIterator<Item = (&'a str, &'a str)>) -> Self {
        let mut facts = Self::default();
        let mut nms = false;
        for (key, value) in properties {
            let numbers = integers(value);
            match key {
                "kpt_shape" => {
                    if let [k, d] = numbers[..] {
                        facts.keypoint_shape = Some((k, d));
                    }
                }
                "names" => facts.classes = Some(value.matches(':').count()),
                "end2end" => facts.end_to_end = Some(value.trim() == "True"),
                "stride" => facts.stride = numbers.first().map(|s| *s as u32),
                "imgsz" => {
                    facts.image_size = match numbers[..] {
                        [h, w] => Some((h as u32, w as u32)),
                        [s] => Some((s as u32, s as u32)),
                        _ => None,
                    }
                }
                "args" => {
                    let args = value.replace(' ', "");
                    nms = args.contains("'nms':True");
                    let number = |key: &str| -> Option<f32> {
                        let rest = &args[args.find(key)? + key.len()..];
                        let end = rest.find([',', '}']).unwrap_or(rest.len());
                        rest[..end].parse().ok()
                    };
                    if nms {
                        facts.suppression = Some((
                            number("'conf':").unwrap_or(0.25),
                            number("'iou':").unwrap_or(0.7),
                        ));
                    }
                }
                _ => {}
            }
        }
        if nms {
            facts.end_to_end = Some(true);
        }
        facts
    }
}

impl ExportFacts {
    /// Whether the model's `kpt_shape`, where the metadata has one, fits a
    /// robot of `keypoints` keypoints; the refusal says what to do.
    pub fn check_keypoints(&self, keypoints: usize) -> Result<(), String> {
        match self.keypoint_shape {
            Some((k, d)) if k != keypoints => Err(format!(
                "the model finds {k} keypoints (kpt_shape [{k}, {d}] in its metadata) but the robot has \
                 {keypoints}: train one on this embodiment's `adapter export`"
            )),
            Some((k, d)) if d != 2 && d != 3 => {
                Err(format!("kpt_shape [{k}, {d}]: a keypoint has 2 or 3 values"))
            }
            _ => Ok(()),
        }
    }
}

/// The non-negative integers in `text`, in order.
fn integers(text: &str) -> Vec<usize> {
    text.split(|c: char| !c.is_ascii_digit())
        .filter(|t| !t.is_empty())
        .filter_map(|t| t.parse().ok())
        .collect()
}

impl PoseHead {
    /// The head of a model with output `shape` that must find `keypoints`
    /// keypoints, from the export's `facts` where it has them, else from
    /// the shape alone. A model that does not fit is refused with the
    /// shapes in the message.
    pub fn of(shape: &[usize], keypoints: usize, facts: &ExportFacts) -> Result<Self, String> {
        let [1, a, b] = shape[..] else {
            return Err(format!(
                "a pose model's output is [1, 4 + classes + 3K, anchors] or [1, N, 6 + 3K]; this one is {shape:?}"
            ));
        };
        let dims = facts.keypoint_shape.map_or(3, |(_, d)| d);
        facts
            .check_keypoints(keypoints)
            .map_err(|e| format!("{e} (output {shape:?})"))?;
        let kp = dims * keypoints;
        let end_to_end = 6 + kp;
        let head = |layout| Self {
            layout,
            keypoints,
            keypoint_dims: dims,
        };
        // A layout with more classes than anchors is a misreading (3,024
        // anchors taken for channels), not a model.
        let anchors = |channels: usize, channels_first: bool| {
            let count = if channels_first { b } else { a };
            let classes = channels
                .checked_sub(4 + kp)
                .filter(|c| *c >= 1 && *c <= count)?;
            facts.classes.is_none_or(|n| n == classes).then(|| {
                head(OutputLayout::Anchors {
                    classes,
                    channels_first,
                    corners: false,
                })
            })
        };
        let found = match facts.end_to_end {
            Some(true) => (b == end_to_end).then(|| head(OutputLayout::EndToEnd)),
            Some(false) => anchors(a, true),
            // No metadata: channels on the shorter axis first (anchors
            // outnumber channels in every YOLO), then the rows of an
            // end-to-end output, then channels on the longer axis.
            None => {
                let rows = || (b == end_to_end).then(|| head(OutputLayout::EndToEnd));
                if a <= b {
                    anchors(a, true).or_else(rows).or_else(|| anchors(b, false))
                } else {
                    rows()
                        .or_else(|| anchors(b, false))
                        .or_else(|| anchors(a, true))
                }
            }
        };
        found.ok_or_else(|| {
            let classes = facts
                .classes
                .map_or("classes".to_string(), |n| n.to_string());
            format!(
                "the output {shape:?} does not fit {keypoints} keypoints: it needs {dims} x {keypoints} = {kp} \
                 keypoint channels, i.e. [1, 4 + {classes} + {kp}, anchors] or, suppressed, [1, N, {end_to_end}]; \
                 a model trained for another keypoint count or robot does not fit"
            )
        })
    }
}

/// Whether a score exceeds the threshold (Ultralytics keeps `score > conf`;
/// a NaN score is no detection).
fn exceeds(score: f32, threshold: f32) -> bool {
    score.partial_cmp(&threshold) == Some(std::cmp::Ordering::Greater)
}

/// Every candidate of a model output (laid out as `head` says) whose score
/// exceeds the threshold, in input pixels.
pub fn decode(
    output: &[f32],
    shape: &[usize],
    head: &PoseHead,
    settings: &PoseSettings,
) -> Result<Vec<Detection>, String> {
    let [1, a, b] = shape[..] else {
        return Err(format!("an output of shape {shape:?}"));
    };
    if output.len() != a * b {
        return Err(format!(
            "an output of shape {shape:?} with {} values",
            output.len()
        ));
    }
    let d = head.keypoint_dims;
    let keypoints_from = |at: &dyn Fn(usize) -> f32, base: usize| -> Vec<([f64; 2], f32)> {
        (0..head.keypoints)
            .map(|k| {
                let c = base + d * k;
                let seen = if d == 3 { at(c + 2) } else { 1.0 };
                ([at(c) as f64, at(c + 1) as f64], seen)
            })
            .collect()
    };
    let mut found = Vec::new();
    match head.layout {
        OutputLayout::EndToEnd => {
            for row in output.chunks_exact(b) {
                let at = |c: usize| row[c];
                let score = row[4];
                if !exceeds(score, settings.score_threshold) {
                    continue;
                }
                found.push(Detection {
                    class: row[5].max(0.0) as usize,
                    score,
                    box_px: [row[0], row[1], row[2], row[3]].map(|v| v as f64),
                    keypoints: keypoints_from(&at, 6),
                });
            }
        }
        OutputLayout::Anchors {
            classes,
            channels_first,
            corners,
        } => {
            let (channels, anchors) = if channels_first { (a, b) } else { (b, a) };
            if channels != 4 + classes + d * head.keypoints {
                return Err(format!("an output of shape {shape:?}, not {head:?}"));
            }
            for i in 0..anchors {
                let at = |c: usize| {
                    if channels_first {
                        output[c * anchors + i]
                    } else {
                        output[i * channels + c]
                    }
                };
                let (class, score) =
                    (0..classes)
                        .map(|k| (k, at(4 + k)))
                        .fold(
                            (0, f32::NEG_INFINITY),
                            |best, c| if c.1 > best.1 { c } else { best },
                        );
                if !exceeds(score, settings.score_threshold) {
                    continue;
                }
                let [b0, b1, b2, b3] = [0, 1, 2, 3].map(|c| at(c) as f64);
                found.push(Detection {
                    class,
                    score,
                    box_px: if corners {
                        [b0, b1, b2, b3]
                    } else {
                        [b0 - b2 / 2.0, b1 - b3 / 2.0, b0 + b2 / 2.0, b1 + b3 / 2.0]
                    },
                    keypoints: keypoints_from(&at, 4 + classes),
                });
            }
        }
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
/// (after suppression, or as an end-to-end model ranks them), clipped to the
/// frame as Ultralytics clips them; one under the visibility threshold is
/// missing, and all are when nothing was detected.
pub fn robot_keypoints(
    kept: &[Detection],
    letterbox: &Letterbox,
    keypoints: usize,
    settings: &PoseSettings,
) -> Keypoints {
    let Some(best) = kept.first() else {
        return vec![None; keypoints];
    };
    best.keypoints
        .iter()
        .map(|(p, v)| (*v >= settings.keypoint_threshold).then(|| letterbox.to_frame(p[0], p[1])))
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

    fn anchors_head(keypoints: usize) -> PoseHead {
        PoseHead {
            layout: OutputLayout::Anchors {
                classes: 1,
                channels_first: true,
                corners: false,
            },
            keypoints,
            keypoint_dims: 3,
        }
    }

    #[test]
    fn the_letterbox_fits_as_ultralytics_fits() {
        // A 320 x 240 frame into 640 x 640: scale 2, 80 px of padding above and below.
        let lb = Letterbox::fit((320, 240), (640, 640), None);
        assert_eq!(
            (lb.scaled, lb.pad_px, lb.input),
            ((640, 480), (0, 80), (640, 640))
        );
        assert_eq!(lb.to_frame(100.0, 80.0), [50.0, 0.0]);
        assert_eq!(lb.to_frame(640.0, 560.0), [320.0, 240.0]);
        // Outside the frame: clipped to its border, as scale_coords clips.
        assert_eq!(lb.to_frame(-30.0, 600.0), [0.0, 240.0]);
        // An open input: 1280 x 720 at 640 is 640 x 360, padded to 384 (stride 32).
        let lb = Letterbox::fit((1280, 720), (640, 640), Some(32));
        assert_eq!(
            (lb.scaled, lb.pad_px, lb.input),
            ((640, 360), (0, 12), (640, 384))
        );
        assert_eq!(lb.to_frame(320.0, 12.0), [640.0, 0.0]);
        // An odd padding puts the extra pixel below: 1024 x 767 into 384.
        let lb = Letterbox::fit((1024, 767), (384, 384), None);
        assert_eq!((lb.scaled, lb.pad_px), ((384, 288), (0, 48)));
        // Sides are rounded half to even, as Python rounds: 8 x 5 into 4 x 4 is 4 x 2.5 -> 2.
        let lb = Letterbox::fit((8, 5), (4, 4), None);
        assert_eq!((lb.scaled, lb.pad_px), ((4, 2), (0, 1)));
        // A uniform frame: its value inside, the padding's grey outside.
        let frame = Image {
            width: 4,
            height: 2,
            rgb: [255u8, 0, 51].repeat(8),
        };
        let lb = Letterbox::fit((4, 2), (8, 8), None);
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
        let head = anchors_head(2);
        let found = decode(&out, &shape, &head, &s).unwrap();
        assert_eq!(found.len(), 3, "anchor 2 is under the threshold");
        assert_eq!(found[0].box_px, [250.0, 175.0, 350.0, 225.0]);
        let kept = nms(found, s.iou_threshold);
        assert_eq!(kept.len(), 2);
        assert_eq!((kept[0].score, kept[1].score), (0.9, 0.5));
        // A 320 x 240 frame letterboxed into 640 x 640.
        let lb = Letterbox::fit((320, 240), (640, 640), None);
        let k = robot_keypoints(&kept, &lb, 2, &s);
        assert_eq!(k, vec![Some([145.0, 55.0]), Some([155.0, 65.0])]);
        // The weaker detection's second keypoint is not visible enough.
        let k = robot_keypoints(&kept[1..], &lb, 2, &s);
        assert_eq!(k[1], None);
        assert_eq!(robot_keypoints(&[], &lb, 2, &s), vec![None, None]);
        // The same output laid out anchors first decodes the same.
        let (c, n) = (shape[1], shape[2]);
        let mut t = vec![0.0; c * n];
        for ch in 0..c {
            for i in 0..n {
                t[i * c + ch] = out[ch * n + i];
            }
        }
        let transposed = PoseHead::of(&[1, n, c], 2, &ExportFacts::default()).unwrap();
        assert_eq!(
            transposed.layout,
            OutputLayout::Anchors {
                classes: 1,
                channels_first: false,
                corners: false
            }
        );
        let again = decode(&t, &[1, n, c], &transposed, &s).unwrap();
        assert_eq!(again, decode(&out, &shape, &head, &s).unwrap());
    }

    #[test]
    fn suppressed_rows_are_taken_in_order_with_corner_boxes() {
        let s = PoseSettings::default();
        let head = PoseHead::of(&[1, 3, 12], 2, &ExportFacts::default()).unwrap();
        assert_eq!(head.layout, OutputLayout::EndToEnd);
        #[rustfmt::skip]
        let out = vec![
            10.0, 20.0, 30.0, 40.0, 0.8, 0.0, 11.0, 21.0, 0.9, 12.0, 22.0, 0.2,
            50.0, 60.0, 70.0, 80.0, 0.25, 0.0, 51.0, 61.0, 0.9, 52.0, 62.0, 0.9,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ];
        let found = decode(&out, &[1, 3, 12], &head, &s).unwrap();
        assert_eq!(
            found.len(),
            1,
            "a score equal to the threshold is no detection"
        );
        assert_eq!(found[0].box_px, [10.0, 20.0, 30.0, 40.0]);
        assert_eq!(found[0].keypoints[1], ([12.0, 22.0], 0.2));
    }

    #[test]
    fn a_model_for_another_keypoint_count_is_refused() {
        let none = ExportFacts::default();
        // 14 keypoints, one class: 47 channels over 3,024 anchors.
        let head = PoseHead::of(&[1, 47, 3024], 14, &none).unwrap();
        assert_eq!(
            head.layout,
            OutputLayout::Anchors {
                classes: 1,
                channels_first: true,
                corners: false
            }
        );
        // The same output cannot hold 16 keypoints on either axis.
        let err = PoseHead::of(&[1, 47, 3024], 16, &none).unwrap_err();
        assert!(
            err.contains("[1, 47, 3024]") && err.contains("16 keypoints"),
            "{err}"
        );
        // The metadata says which: 53 channels are 1 class + 16 keypoints or
        // 7 classes + 14; kpt_shape [16, 3] refuses a 14-keypoint robot.
        let facts = ExportFacts::from_properties([
            ("kpt_shape", "[16, 3]"),
            ("names", "{0: 'robot'}"),
            ("args", "{'batch': 1, 'nms': False}"),
        ]);
        assert_eq!(facts.keypoint_shape, Some((16, 3)));
        assert!(PoseHead::of(&[1, 53, 3024], 16, &facts).is_ok());
        let err = PoseHead::of(&[1, 53, 3024], 14, &facts).unwrap_err();
        assert!(
            err.contains("finds 16 keypoints") && err.contains("has 14"),
            "{err}"
        );
        // Suppressed outputs: [1, 300, 6 + 3K].
        let facts = ExportFacts::from_properties([
            ("kpt_shape", "[14, 3]"),
            (
                "args",
                "{'batch': 1, 'nms': True, 'dynamic': True, 'conf': 0.3, 'iou': 0.6}",
            ),
            ("end2end", "False"),
            ("imgsz", "[384, 640]"),
            ("stride", "32"),
        ]);
        assert_eq!(facts.end_to_end, Some(true));
        assert_eq!(facts.suppression, Some((0.3, 0.6)));
        assert_eq!(
            (facts.stride, facts.image_size),
            (Some(32), Some((384, 640)))
        );
        let head = PoseHead::of(&[1, 300, 48], 14, &facts).unwrap();
        assert_eq!(head.layout, OutputLayout::EndToEnd);
        assert!(PoseHead::of(&[1, 47, 3024], 14, &facts).is_err());
        assert!(PoseHead::of(&[1, 2, 3, 4], 14, &none).is_err());
    }

    #[test]
    fn an_open_input_runs_at_the_export_s_imgsz_unless_a_size_is_given() {
        let exported = |imgsz: &str| ExportFacts::from_properties([("imgsz", imgsz)]);
        let at_384 = exported("[384, 384]");
        let defaults = PoseSettings::default();
        assert_eq!(defaults.open_side(&at_384), (384, OpenSideFrom::Export));
        // The longer side of a rectangular imgsz (height, width).
        assert_eq!(
            defaults.open_side(&exported("[384, 640]")),
            (640, OpenSideFrom::Export)
        );
        assert_eq!(
            defaults.open_side(&exported("320")),
            (320, OpenSideFrom::Export)
        );
        // A size given wins over the metadata.
        let given = PoseSettings {
            open_input_px: Some(640),
            ..defaults
        };
        assert_eq!(given.open_side(&at_384), (640, OpenSideFrom::Given));
        // No imgsz in the metadata (or a zero one): the predictor's 640.
        assert_eq!(
            defaults.open_side(&ExportFacts::default()),
            (640, OpenSideFrom::Default)
        );
        assert_eq!(
            defaults.open_side(&exported("[0, 0]")),
            (640, OpenSideFrom::Default)
        );
        // The letterbox and stride padding are those of the side chosen:
        // a 1280 x 720 frame at 384 is 384 x 216, padded to 224 (stride 32).
        let lb = Letterbox::fit((1280, 720), (384, 384), Some(32));
        assert_eq!((lb.scaled, lb.input), ((384, 216), (384, 224)));
    }

    #[test]
    fn an_output_of_the_wrong_size_is_an_error() {
        let s = PoseSettings::default();
        let head = anchors_head(2);
        assert!(decode(&[0.0; 12], &[1, 2, 2, 3], &head, &s).is_err());
        assert!(decode(&[0.0; 11], &[1, 11, 2], &head, &s)
            .unwrap_err()
            .contains("values"));
        assert!(decode(&[0.0; 12], &[1, 12, 1], &head, &s).is_err());
    }

    #[test]
    fn iou_of_boxes() {
        let a = [0.0, 0.0, 2.0, 2.0];
        assert_eq!(iou(&a, &a), 1.0);
        assert_eq!(iou(&a, &[1.0, 0.0, 3.0, 2.0]), 2.0 / 6.0);
        assert_eq!(iou(&a, &[5.0, 5.0, 6.0, 6.0]), 0.0);
    }
}
