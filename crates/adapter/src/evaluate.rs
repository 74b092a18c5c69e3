//! How well the keypoint detector finds the robot: pixel error of detected
//! keypoints against the ground truth projected from the joint states, and
//! how often a visible keypoint is found at all.

use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize};

use crate::AdapterError;

/// Projected ground truth of one frame: per keypoint, pixel position and
/// whether it is in view and unoccluded.
pub type Truth = Vec<([f64; 2], bool)>;

/// One frame's keypoints as a collection stores them: pixel position and
/// visibility level (0 outside the frame, 1 hidden, 2 seen; a collection
/// of two levels has 1 for every keypoint in view).
pub type Levels = Vec<([f64; 2], u8)>;

/// One keypoint's detection quality over a set of frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeypointError {
    /// Keypoint name.
    pub name: String,
    /// Frames where it was visible.
    pub visible: usize,
    /// Fraction of those where it was detected.
    pub detected_fraction: f64,
    /// Mean distance of detections from the truth, pixels (NaN if never detected).
    #[serde(deserialize_with = "nan_when_null")]
    pub mean_px: f64,
    /// Median distance, pixels.
    #[serde(deserialize_with = "nan_when_null")]
    pub median_px: f64,
    /// 95th percentile distance, pixels.
    #[serde(deserialize_with = "nan_when_null")]
    pub p95_px: f64,
}

/// JSON writes NaN as `null`; read it back as NaN.
fn nan_when_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Detection quality per keypoint. Only frames where the keypoint is
/// visible count; a detection where it is not visible is ignored.
pub fn keypoint_errors(
    names: &[String],
    detected: &[Vec<Option<[f64; 2]>>],
    truth: &[Truth],
) -> Vec<KeypointError> {
    names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let mut distances = Vec::new();
            let mut visible = 0;
            for (d, t) in detected.iter().zip(truth) {
                let Some(&(p, true)) = t.get(k) else { continue };
                visible += 1;
                if let Some(Some(q)) = d.get(k) {
                    distances.push(((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt());
                }
            }
            distances.sort_by(f64::total_cmp);
            let quantile = |f: f64| {
                if distances.is_empty() {
                    f64::NAN
                } else {
                    distances[((distances.len() - 1) as f64 * f).round() as usize]
                }
            };
            KeypointError {
                name: name.clone(),
                visible,
                detected_fraction: if visible == 0 {
                    0.0
                } else {
                    distances.len() as f64 / visible as f64
                },
                mean_px: if distances.is_empty() {
                    f64::NAN
                } else {
                    distances.iter().sum::<f64>() / distances.len() as f64
                },
                median_px: quantile(0.5),
                p95_px: quantile(0.95),
            }
        })
        .collect()
}

/// Reads a `*_keypoints.csv` of a collection: `u, v, visible` per keypoint,
/// each keypoint in view where `visible` is 1 or more.
pub fn read_keypoints_csv(path: &Path, keypoints: usize) -> Result<Vec<Truth>, AdapterError> {
    Ok(read_keypoint_levels(path, keypoints)?
        .into_iter()
        .map(|row| row.into_iter().map(|(p, v)| (p, v >= 1)).collect())
        .collect())
}

/// Reads a `*_keypoints.csv` of a collection with each keypoint's
/// visibility level (0 outside the frame, 1 in it: hidden in a collection
/// that has three levels, 2 seen).
pub fn read_keypoint_levels(path: &Path, keypoints: usize) -> Result<Vec<Levels>, AdapterError> {
    let mut reader = csv::Reader::from_path(path)
        .map_err(|e| AdapterError::Data(format!("{}: {e}", path.display())))?;
    let mut rows = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(|e| AdapterError::Data(format!("{}: {e}", path.display())))?;
        if record.len() != 3 * keypoints {
            return Err(AdapterError::Data(format!(
                "{} row {}: {} fields, expected 3 per keypoint ({})",
                path.display(),
                line + 2,
                record.len(),
                3 * keypoints
            )));
        }
        let field = |i: usize| -> Result<f64, AdapterError> {
            let s = record.get(i).unwrap_or("").trim();
            if s.is_empty() {
                return Ok(f64::NAN);
            }
            s.parse().map_err(|_| {
                AdapterError::Data(format!(
                    "{} row {}: field {} is not a number: {s:?}",
                    path.display(),
                    line + 2,
                    i + 1
                ))
            })
        };
        rows.push(
            (0..keypoints)
                .map(|k| {
                    let level = field(3 * k + 2)?;
                    Ok((
                        [field(3 * k)?, field(3 * k + 1)?],
                        if level.is_finite() {
                            level.round().clamp(0.0, 2.0) as u8
                        } else {
                            0
                        },
                    ))
                })
                .collect::<Result<Vec<_>, AdapterError>>()?,
        );
    }
    Ok(rows)
}

/// A detector and a model scored on a collection's test split.
#[derive(Clone, Debug)]
pub struct CollectionScore {
    /// Detection quality per keypoint.
    pub keypoints: Vec<KeypointError>,
    /// Mean absolute error per joint of the model on what was detected
    /// (radians; gripper openings in metres), in the embodiment's order.
    pub joint_mae: Vec<(String, f64)>,
    /// Test frames scored.
    pub test_frames: usize,
    /// What the detector found in every test frame.
    pub detected: Vec<Vec<Option<[f64; 2]>>>,
    /// The projected truth of every test frame.
    pub truth: Vec<Truth>,
    /// The first test frames, kept for an overlay video.
    pub shown: Vec<pa_core::Image>,
}

/// Scores `detector` and `model` on the test split of the collection in
/// `data` (made for `e`): keypoint errors against the projected truth, and
/// the model's joint error on the detected keypoints. Keeps the first
/// `keep_frames` frames.
pub fn score_collection(
    e: &pa_core::Embodiment,
    data: &Path,
    model: &crate::AdapterModel,
    detector: &dyn crate::KeypointDetector,
    keep_frames: usize,
) -> Result<CollectionScore, AdapterError> {
    let truth = read_keypoints_csv(&data.join("test_keypoints.csv"), e.keypoints.len())?;
    let joint_names = e.joint_names();
    let (_, joints) = crate::collect::read_csv(&data.join("test.csv"), &joint_names)?;
    if truth.len() != joints.len() {
        return Err(AdapterError::Data(format!(
            "{}: test.csv and test_keypoints.csv have different row counts",
            data.display()
        )));
    }
    let mut detected = Vec::with_capacity(truth.len());
    let mut shown = Vec::new();
    for k in 0..truth.len() {
        let frame = crate::collect::load_frame(data, "test", k)?;
        let found = detector.detect(&frame).map_err(|err| {
            AdapterError::Data(format!(
                "detecting in test frame {k} of {}: {err}",
                data.display()
            ))
        })?;
        detected.push(found);
        if k < keep_frames {
            shown.push(frame);
        }
    }
    let names: Vec<String> = e.keypoints.iter().map(|k| k.name.clone()).collect();
    let keypoints = keypoint_errors(&names, &detected, &truth);
    let mut abs_error = vec![0.0; joint_names.len()];
    for (kps, target) in detected.iter().zip(&joints) {
        let predicted = model.predict(&crate::features::features(kps, &e.skeleton));
        for (j, (p, t)) in predicted.iter().zip(target).enumerate() {
            abs_error[j] += (p - t).abs() / joints.len() as f64;
        }
    }
    Ok(CollectionScore {
        keypoints,
        joint_mae: joint_names.into_iter().zip(abs_error).collect(),
        test_frames: truth.len(),
        detected,
        truth,
        shown,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_count_visible_keypoints_only() {
        let names = vec!["a".to_string(), "b".to_string()];
        let truth = vec![
            vec![([0.0, 0.0], true), ([5.0, 5.0], false)],
            vec![([10.0, 0.0], true), ([5.0, 5.0], true)],
        ];
        let detected = vec![
            vec![Some([3.0, 4.0]), Some([100.0, 100.0])],
            vec![None, Some([5.0, 6.0])],
        ];
        let e = keypoint_errors(&names, &detected, &truth);
        assert_eq!(
            (e[0].visible, e[0].detected_fraction, e[0].mean_px),
            (2, 0.5, 5.0)
        );
        assert_eq!(
            (e[1].visible, e[1].detected_fraction, e[1].mean_px),
            (1, 1.0, 1.0)
        );
    }

    #[test]
    fn keypoint_files_are_read_and_bad_rows_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.csv");
        std::fs::write(&p, "a_u,a_v,a_visible\n1.5,2,1\n,,0\n").unwrap();
        let rows = read_keypoints_csv(&p, 1).unwrap();
        assert_eq!(rows[0], vec![([1.5, 2.0], true)]);
        assert!(!rows[1][0].1);
        std::fs::write(&p, "a_u,a_v,a_visible\n1,x,1\n").unwrap();
        let e = read_keypoints_csv(&p, 1).unwrap_err().to_string();
        assert!(e.contains("row 2") && e.contains("\"x\""), "{e}");
    }
}
