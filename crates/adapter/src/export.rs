//! A collection as an Ultralytics YOLO-Pose dataset, so a pose model can be
//! trained on it with the tool users know (the paper fine-tunes YOLO11-Pose).

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use pa_core::Embodiment;

use crate::cache::CollectionInfo;
use crate::evaluate::read_keypoint_levels;
use crate::AdapterError;

/// Margin added around the keypoints' extent for the box, as a fraction of
/// the extent, and at least this many pixels (a marker's radius or so).
const BOX_MARGIN_FRACTION: f64 = 0.08;
const BOX_MARGIN_MIN_PX: f64 = 12.0;

/// What an export wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExportSummary {
    /// Images (and label files) in the training split.
    pub train_images: usize,
    /// Images in the validation split (the collection's test split).
    pub val_images: usize,
    /// Images whose robot lies wholly outside the frame (empty label file).
    pub background_images: usize,
    /// The `data.yaml` written.
    pub data_yaml: PathBuf,
    /// The command that fine-tunes a pose model on it with the paper's recipe.
    pub train_command: String,
}

/// The label line of one image: class 0 (the robot), its box around the
/// keypoints in the image and every keypoint with its visibility level (0
/// outside, 1 hidden, 2 seen), all normalised to 0..1; `None` when no
/// keypoint is in the image.
pub fn label_line(projected: &[([f64; 2], u8)], width_px: f64, height_px: f64) -> Option<String> {
    let inside: Vec<[f64; 2]> = projected
        .iter()
        .filter(|(_, v)| *v > 0)
        .map(|(p, _)| *p)
        .collect();
    if inside.is_empty() {
        return None;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &inside {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let size = [width_px, height_px];
    for k in 0..2 {
        let margin = ((hi[k] - lo[k]) * BOX_MARGIN_FRACTION).max(BOX_MARGIN_MIN_PX);
        lo[k] = (lo[k] - margin).max(0.0);
        hi[k] = (hi[k] + margin).min(size[k]);
    }
    let mut line = format!(
        "0 {:.6} {:.6} {:.6} {:.6}",
        (lo[0] + hi[0]) / 2.0 / width_px,
        (lo[1] + hi[1]) / 2.0 / height_px,
        (hi[0] - lo[0]) / width_px,
        (hi[1] - lo[1]) / height_px
    );
    for &(p, v) in projected {
        let (x, y) = if v == 0 {
            (0.0, 0.0)
        } else {
            (p[0] / width_px, p[1] / height_px)
        };
        let _ = write!(line, " {x:.6} {y:.6} {v}");
    }
    Some(line)
}

/// The YAML dataset file: paths, `kpt_shape`, `flip_idx` and the class name.
pub fn data_yaml(e: &Embodiment, root: &Path) -> String {
    let flip: Vec<String> = e
        .mirrored_keypoints()
        .iter()
        .map(|k| k.to_string())
        .collect();
    let names: Vec<&str> = e.keypoints.iter().map(|k| k.name.as_str()).collect();
    format!(
        "# {name}: Ultralytics YOLO-Pose dataset exported by physical-agent\n\
         path: {root}\n\
         train: images/train\n\
         val: images/val\n\
         kpt_shape: [{k}, 3]\n\
         # keypoint i becomes flip_idx[i] in a left-right flipped image\n\
         flip_idx: [{flip}]\n\
         names:\n  0: robot\n\
         # keypoints, in order: {names}\n",
        name = e.name,
        root = root.display(),
        k = e.keypoints.len(),
        flip = flip.join(", "),
        names = names.join(", "),
    )
}

/// The paper's fine-tuning recipe as an Ultralytics command line.
pub fn train_command(data_yaml: &Path) -> String {
    format!(
        "yolo pose train model=yolo11n-pose.pt data={} epochs=150 batch=8 imgsz=1280 patience=50 \
         lr0=0.01 momentum=0.937 weight_decay=0.0005 warmup_epochs=3 freeze=10 \
         fliplr=0.0 mosaic=0.0 hsv_h=0.0 hsv_s=0.0 hsv_v=0.0 translate=0.0 scale=0.0",
        data_yaml.display()
    )
}

/// Writes the collection in `data` (made by `collect` with frames) as an
/// Ultralytics pose dataset under `out`: `images/{train,val}`,
/// `labels/{train,val}`, `data.yaml` and `train_command.txt`.
pub fn export_ultralytics(
    e: &Embodiment,
    data: &Path,
    out: &Path,
) -> Result<ExportSummary, AdapterError> {
    let out = std::path::absolute(out)?;
    let n = e.keypoints.len();
    let three_levels = CollectionInfo::read(data).is_ok_and(|c| c.visibility_levels);
    let mut summary = ExportSummary {
        train_images: 0,
        val_images: 0,
        background_images: 0,
        data_yaml: out.join("data.yaml"),
        train_command: String::new(),
    };
    for (split, dest) in [("train", "train"), ("test", "val")] {
        let truth = read_keypoint_levels(&data.join(format!("{split}_keypoints.csv")), n)?;
        let images = out.join("images").join(dest);
        let labels = out.join("labels").join(dest);
        fs::create_dir_all(&images)?;
        fs::create_dir_all(&labels)?;
        for (k, projected) in truth.iter().enumerate() {
            let stem = format!("{split}_{k:05}");
            let frame = data.join("frames").join(format!("{stem}.png"));
            let (width, height) = image::image_dimensions(&frame).map_err(|err| {
                AdapterError::Data(format!(
                    "{}: {err} (collect with frames to export them)",
                    frame.display()
                ))
            })?;
            fs::copy(&frame, images.join(format!("{stem}.png")))?;
            let levels: Vec<([f64; 2], u8)> = projected
                .iter()
                // A collection of two levels knows "in view" only.
                .map(|&(p, v)| (p, if three_levels || v == 0 { v } else { 2 }))
                .collect();
            let line = label_line(&levels, width as f64, height as f64);
            if line.is_none() {
                summary.background_images += 1;
            }
            let mut text = line.unwrap_or_default();
            if !text.is_empty() {
                text.push('\n');
            }
            fs::write(labels.join(format!("{stem}.txt")), text)?;
        }
        if dest == "train" {
            summary.train_images = truth.len();
        } else {
            summary.val_images = truth.len();
        }
    }
    fs::write(&summary.data_yaml, data_yaml(e, &out))?;
    summary.train_command = train_command(&summary.data_yaml);
    fs::write(
        out.join("train_command.txt"),
        format!("{}\n", summary.train_command),
    )?;
    Ok(summary)
}
