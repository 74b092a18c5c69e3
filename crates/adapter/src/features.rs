//! The adapter's feature vector: two image coordinates per keypoint, then one
//! image length per skeleton edge. Missing values are NaN until imputed.

use pa_core::{Embodiment, SkeletonEdge};

/// Names of the features, in order: `<keypoint>_x`, `<keypoint>_y`, ...,
/// then `<from>__<to>_length` (see [`features`] for what each holds).
pub fn feature_names(e: &Embodiment) -> Vec<String> {
    let mut names: Vec<String> = e
        .keypoints
        .iter()
        .flat_map(|k| [format!("{}_x", k.name), format!("{}_y", k.name)])
        .collect();
    names.extend(e.skeleton.iter().map(|s| {
        format!(
            "{}__{}_length",
            e.keypoints[s.from].name, e.keypoints[s.to].name
        )
    }));
    names
}

/// The features of one frame's keypoints (pixels); NaN where a keypoint, or
/// an end of an edge, is missing.
///
/// A keypoint that is the far end of a skeleton edge is given relative to
/// the edge's near end (its parent); a keypoint with no parent in image
/// coordinates. The relative form hands the regressor each link's image
/// direction, which a tree ensemble cannot form from absolute coordinates;
/// see `ARCHITECTURE.md` for what it changed on the bimanual UR3.
pub fn features(keypoints: &[Option<[f64; 2]>], skeleton: &[SkeletonEdge]) -> Vec<f32> {
    let mut out = Vec::with_capacity(keypoints.len() * 2 + skeleton.len());
    for (k, point) in keypoints.iter().enumerate() {
        let parent = skeleton
            .iter()
            .find(|s| s.to == k)
            .map(|s| keypoints[s.from]);
        let xy = match (point, parent) {
            (Some(p), None) => Some(*p),
            (Some(p), Some(Some(q))) => Some([p[0] - q[0], p[1] - q[1]]),
            _ => None,
        };
        match xy {
            Some([x, y]) => out.extend([x as f32, y as f32]),
            None => out.extend([f32::NAN, f32::NAN]),
        }
    }
    for s in skeleton {
        out.push(match (keypoints[s.from], keypoints[s.to]) {
            (Some(a), Some(b)) => ((a[0] - b[0]).hypot(a[1] - b[1])) as f32,
            _ => f32::NAN,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bimanual_ur3_gives_the_papers_forty_features() {
        let e = pa_sim::ur3::embodiment();
        assert_eq!(e.keypoints.len(), 14);
        assert_eq!(e.skeleton.len(), 12);
        assert_eq!(e.feature_count(), 40);
        assert_eq!(feature_names(&e).len(), 40);
        let kp: Vec<Option<[f64; 2]>> = (0..14).map(|i| Some([i as f64, 2.0 * i as f64])).collect();
        let f = features(&kp, &e.skeleton);
        assert_eq!(f.len(), 40);
        // The arm's root in image coordinates, its children relative to their parents.
        assert_eq!(&f[..4], &[0.0, 0.0, 1.0, 2.0]);
        assert_eq!(&f[14..16], &[7.0, 14.0]);
        // Consecutive keypoints are (1, 2) apart: length sqrt(5).
        assert!((f[28] - 5f32.sqrt()).abs() < 1e-6);
    }

    #[test]
    fn missing_keypoints_leave_nan_in_their_coordinates_and_edges() {
        let e = pa_sim::ur3::embodiment();
        let mut kp: Vec<Option<[f64; 2]>> = (0..14).map(|i| Some([i as f64, 0.0])).collect();
        kp[2] = None;
        let f = features(&kp, &e.skeleton);
        // Keypoint 2's coordinates, and keypoint 3's (given relative to 2).
        assert!(f[4].is_nan() && f[5].is_nan() && f[6].is_nan() && f[7].is_nan());
        // Edges 1-2 and 2-3 touch keypoint 2.
        assert!(f[29].is_nan() && f[30].is_nan());
        assert_eq!(f.iter().filter(|v| v.is_nan()).count(), 6);
        // Everything else is there: keypoint 4 relative to 3 is (1, 0).
        assert_eq!(&f[8..10], &[1.0, 0.0]);
    }
}
