//! Data collection for the adapter, as the paper does it on the real robot:
//! random joint configurations within limits and near the table, each saved
//! with its camera frame, its joint positions and the 2D keypoints projected
//! from forward kinematics through the calibrated camera. The layout of a
//! collection folder (CSVs, frames, `collection.json`) and its writer are
//! here; the simulator's sampler (`pa_sim::collection`) and the real-robot
//! recorder ([`crate::record`]) hand their samples to it.

use std::f64::consts::PI;
use std::fs;
use std::io::Write;
use std::path::Path;

use glam::{DMat4, DQuat, DVec3};
use pa_core::embodiment::NamedCamera;
use pa_core::ik::{solve_tcp, tcp_pointing_down};
use pa_core::{Embodiment, PinholeCamera};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::detector::MarkerDetector;
use crate::features::feature_names;
use crate::AdapterError;

/// Settings of a collection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollectOptions {
    /// Number of samples.
    pub samples: usize,
    /// Seed of the random configurations.
    pub seed: u64,
    /// Fraction of samples written to `test.csv`.
    pub test_fraction: f64,
    /// Camera view the frames are taken from.
    pub view: String,
    /// Save every frame as PNG (needed to train a pose model on them later).
    pub save_frames: bool,
    /// Draw the keypoint markers. Without them the features are those of
    /// the projected keypoints in view (a perfect detector's), until a
    /// learned detector's replace them (`adapter train --keypoints DIR`).
    #[serde(default = "markers_by_default")]
    pub markers: bool,
}

fn markers_by_default() -> bool {
    true
}

impl Default for CollectOptions {
    fn default() -> Self {
        Self {
            samples: 10_000,
            seed: 0,
            test_fraction: 0.2,
            view: "third-person".into(),
            save_frames: true,
            markers: true,
        }
    }
}

/// One collected sample.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Features from the keypoints detected in the frame (NaN where missing).
    pub features: Vec<f32>,
    /// Joint positions (radians; gripper openings in metres).
    pub joints: Vec<f64>,
    /// Keypoints projected from forward kinematics: pixel position and
    /// whether the projection falls inside the image.
    pub projected: Vec<([f64; 2], bool)>,
    /// Keypoints the detector found.
    pub detected: Vec<Option<[f64; 2]>>,
    /// Keypoints seen in the frame: in view and hidden by nothing (where
    /// that cannot be known, every keypoint in view).
    pub seen: Vec<bool>,
}

/// How `collection.json` names the three visibility levels; a collection
/// without it has only 0 (outside) and 1 (in view).
pub const VISIBILITY_LEVELS: &str = "0 outside the frame, 1 hidden, 2 seen";

/// A keypoint's visibility in a collection's `*_keypoints.csv`, as
/// Ultralytics labels it: 0 outside the frame, 1 in it but hidden, 2 seen.
pub fn visibility_level(in_view: bool, seen: bool) -> u8 {
    match (in_view, seen) {
        (false, _) => 0,
        (true, false) => 1,
        (true, true) => 2,
    }
}

/// The marker detector matching the simulator's renderer for `e`.
pub fn marker_detector(e: &Embodiment) -> MarkerDetector {
    let n = e.keypoints.len();
    MarkerDetector::new(
        (0..n)
            .map(|k| crate::detector::marker_color(k, n))
            .collect(),
    )
}

/// Projects every keypoint of joint vector `q` through `camera`.
pub fn project_keypoints(
    e: &Embodiment,
    camera: &PinholeCamera,
    q: &[f64],
) -> Vec<([f64; 2], bool)> {
    e.keypoints_world(q)
        .into_iter()
        .map(|p| match camera.project(p) {
            Some((px, _)) => ([px.x, px.y], camera.in_image(px)),
            None => ([f64::NAN, f64::NAN], false),
        })
        .collect()
}

fn sample_arm(e: &Embodiment, arm: usize, seed_q: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
    let a = &e.arms[arm];
    if rng.random_bool(0.75) {
        // A tool pose over the table, mostly pointing down, solved by IK.
        let b = &e.collection_box;
        let p = DVec3::new(
            rng.random_range(b.min_m[0]..b.max_m[0]),
            rng.random_range(b.min_m[1]..b.max_m[1]),
            // Denser near the table, where grasps happen.
            b.min_m[2] + (b.max_m[2] - b.min_m[2]) * rng.random_range(0.0f64..1.0).powf(1.5),
        );
        let tilt = DMat4::from_quat(DQuat::from_euler(
            glam::EulerRot::XYZ,
            rng.random_range(-0.15..0.15),
            rng.random_range(-0.15..0.15),
            0.0,
        ));
        // Finger travel within a quarter turn either way of the ready pose's,
        // which lies across the camera's line of sight, as the tasks use it.
        let ready_y = e.tcp(arm, seed_q).y_axis;
        let ready_yaw = ready_y.y.atan2(ready_y.x);
        let yaw = ready_yaw + rng.random_range(-PI / 2.0..PI / 2.0);
        let target = tcp_pointing_down(p, yaw) * tilt;
        if let Some(mut q) = solve_tcp(e, arm, &target, seed_q) {
            // N(0, 0.04), drawn as `Normal` draws it.
            for (j, v) in q.iter_mut().enumerate() {
                *v = (*v + 0.04 * rng.sample::<f64, _>(StandardNormal))
                    .clamp(a.limits[j].lower, a.limits[j].upper);
            }
            return q;
        }
    }
    (0..a.joint_names.len())
        .map(|j| {
            let c = a.collection_centre_rad[j];
            let h = a.collection_half_range_rad[j];
            rng.random_range(c - h..c + h)
                .clamp(a.limits[j].lower, a.limits[j].upper)
        })
        .collect()
}

fn sample_gripper(max_opening_m: f64, rng: &mut ChaCha8Rng) -> f64 {
    match rng.random_range(0..10) {
        0..4 => max_opening_m,
        4..6 => 0.0,
        _ => rng.random_range(0.0..max_opening_m),
    }
}

/// A random joint vector of `e` within limits with nothing below the table.
pub fn random_configuration(e: &Embodiment, ready: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut q = ready.to_vec();
    for _ in 0..50 {
        if let Some(t) = &e.torso {
            for (j, v) in q[..t.joint_names.len()].iter_mut().enumerate() {
                let (c, h) = (t.collection_centre_rad[j], t.collection_half_range_rad[j]);
                *v = rng
                    .random_range(c - h..=c + h)
                    .clamp(t.limits[j].lower, t.limits[j].upper);
            }
        }
        let seed = q.clone();
        for arm in 0..e.arms.len() {
            let o = e.arm_offset(arm);
            let n = e.arms[arm].joint_names.len();
            let qa = sample_arm(e, arm, &seed, rng);
            q[o..o + n].copy_from_slice(&qa);
            q[o + n] = sample_gripper(e.arms[arm].gripper.max_opening_m, rng);
        }
        let above = e.keypoints_world(&q).iter().all(|p| p.z >= -0.005)
            && (0..e.arms.len()).all(|a| e.tcp(a, &q).w_axis.z >= -0.01);
        if above {
            return q;
        }
    }
    ready.to_vec()
}

fn csv_field(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// Writes `frame` as a collection's `frames/{split}_{k:05}.png`.
pub fn save_frame(
    out: &Path,
    split: &str,
    k: usize,
    frame: &pa_core::Image,
) -> Result<(), AdapterError> {
    image::save_buffer(
        out.join("frames").join(format!("{split}_{k:05}.png")),
        &frame.rgb,
        frame.width,
        frame.height,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|err| AdapterError::Io(std::io::Error::other(err.to_string())))
}

/// Reads row `k`'s frame of `split` back from the collection in `data`;
/// the error names the file and how frames come to be missing.
pub fn load_frame(data: &Path, split: &str, k: usize) -> Result<pa_core::Image, AdapterError> {
    let path = data.join("frames").join(format!("{split}_{k:05}.png"));
    let img = image::open(&path)
        .map_err(|err| {
            AdapterError::Data(format!(
                "{}: {err} (this needs the collection's frames: was it collected with --no-frames?)",
                path.display()
            ))
        })?
        .to_rgb8();
    Ok(pa_core::Image {
        width: img.width(),
        height: img.height(),
        rgb: img.into_raw(),
    })
}

/// Which split each collected sample is in: `test_fraction` of `samples`
/// (at least one, at most all but one) chosen by `seed`; with each sample's
/// split name and its row within the split.
pub fn splits(samples: usize, test_fraction: f64, seed: u64) -> Vec<(&'static str, usize)> {
    let mut order: Vec<usize> = (0..samples).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x7e57));
    let n_test = ((samples as f64 * test_fraction).round() as usize).clamp(1, samples.max(2) - 1);
    let mut is_test = vec![false; samples];
    for &i in order.iter().take(n_test) {
        is_test[i] = true;
    }
    let mut next = [0usize; 2];
    is_test
        .iter()
        .map(|&t| {
            let k = next[t as usize];
            next[t as usize] += 1;
            (if t { "test" } else { "train" }, k)
        })
        .collect()
}

/// Writes samples as a collection: `train.csv` and `test.csv` (features
/// then joints), `train_keypoints.csv` and `test_keypoints.csv` (projected
/// keypoints), `collection.json` (`extra` merged into it). `split[i]` is
/// sample `i`'s split name; frames are the caller's.
pub fn write_collection(
    out: &Path,
    e: &Embodiment,
    camera: &NamedCamera,
    samples: &[Sample],
    split: &[&str],
    extra: serde_json::Value,
) -> Result<(), AdapterError> {
    let header: Vec<String> = feature_names(e)
        .into_iter()
        .chain(e.joint_names())
        .collect();
    let kp_header: Vec<String> = e
        .keypoints
        .iter()
        .flat_map(|k| {
            [
                format!("{}_u", k.name),
                format!("{}_v", k.name),
                format!("{}_visible", k.name),
            ]
        })
        .collect();
    for name in ["train", "test"] {
        let mut rows = fs::File::create(out.join(format!("{name}.csv")))?;
        let mut kps = fs::File::create(out.join(format!("{name}_keypoints.csv")))?;
        writeln!(rows, "{}", header.join(","))?;
        writeln!(kps, "{}", kp_header.join(","))?;
        for (s, _) in samples.iter().zip(split).filter(|(_, sp)| **sp == name) {
            let fields: Vec<String> = s
                .features
                .iter()
                .map(|v| csv_field(*v as f64))
                .chain(s.joints.iter().map(|v| csv_field(*v)))
                .collect();
            writeln!(rows, "{}", fields.join(","))?;
            let k: Vec<String> = s
                .projected
                .iter()
                .zip(&s.seen)
                .flat_map(|((p, in_view), seen)| {
                    [
                        csv_field(p[0]),
                        csv_field(p[1]),
                        visibility_level(*in_view, *seen).to_string(),
                    ]
                })
                .collect();
            writeln!(kps, "{}", k.join(","))?;
        }
    }
    let n_test = split.iter().filter(|s| **s == "test").count();
    let mut meta = serde_json::json!({
        "embodiment": e.name,
        "samples": samples.len(),
        "train_samples": samples.len() - n_test,
        "test_samples": n_test,
        "camera": camera,
        "keypoints": e.keypoints.iter().map(|k| &k.name).collect::<Vec<_>>(),
        "joints": e.joint_names(),
        // What `*_visible` in the keypoint files means (older collections: 0 or 1, in view).
        "keypoint_visibility": VISIBILITY_LEVELS,
        // The whole description, so that training needs no file but this folder.
        "embodiment_description": e,
    });
    if let (Some(m), serde_json::Value::Object(x)) = (meta.as_object_mut(), extra) {
        m.extend(x);
    }
    fs::write(
        out.join("collection.json"),
        serde_json::to_string_pretty(&meta)?,
    )?;
    Ok(())
}

/// Feature rows (NaN where missing) and joint rows of a collection's CSV.
pub type CsvRows = (Vec<Vec<f32>>, Vec<Vec<f64>>);

/// Reads a `train.csv` or `test.csv`: features (empty fields are missing)
/// and joint targets, split by the header's known joint names.
pub fn read_csv(path: &Path, joint_names: &[String]) -> Result<CsvRows, AdapterError> {
    let mut reader = csv::Reader::from_path(path)
        .map_err(|err| AdapterError::Data(format!("{}: {err}", path.display())))?;
    let header = reader
        .headers()
        .map_err(|err| AdapterError::Data(format!("{}: {err}", path.display())))?
        .clone();
    let n_joints = joint_names.len();
    if header.len() <= n_joints
        || header
            .iter()
            .skip(header.len() - n_joints)
            .ne(joint_names.iter().map(String::as_str))
    {
        return Err(AdapterError::Data(format!(
            "{}: the last {} columns must be the joints {:?}",
            path.display(),
            n_joints,
            joint_names
        )));
    }
    let n_features = header.len() - n_joints;
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (line, record) in reader.records().enumerate() {
        let record =
            record.map_err(|err| AdapterError::Data(format!("{}: {err}", path.display())))?;
        let parse = |k: usize| -> Result<f64, AdapterError> {
            let s = record.get(k).unwrap_or("").trim();
            if s.is_empty() || s.eq_ignore_ascii_case("nan") {
                return Ok(f64::NAN);
            }
            s.parse().map_err(|_| {
                AdapterError::Data(format!(
                    "{} row {}: column {} is not a number: {s:?}",
                    path.display(),
                    line + 2,
                    header.get(k).unwrap_or("?")
                ))
            })
        };
        if record.len() != header.len() {
            return Err(AdapterError::Data(format!(
                "{} row {}: {} fields, header has {}",
                path.display(),
                line + 2,
                record.len(),
                header.len()
            )));
        }
        x.push(
            (0..n_features)
                .map(|k| parse(k).map(|v| v as f32))
                .collect::<Result<_, _>>()?,
        );
        let joints: Vec<f64> = (n_features..header.len())
            .map(parse)
            .collect::<Result<_, _>>()?;
        if joints.iter().any(|v| !v.is_finite()) {
            return Err(AdapterError::Data(format!(
                "{} row {}: a joint value is missing",
                path.display(),
                line + 2
            )));
        }
        y.push(joints);
    }
    if x.is_empty() {
        return Err(AdapterError::Data(format!("{}: no rows", path.display())));
    }
    Ok((x, y))
}
