//! Data collection on a real robot, as the paper collected it: the robot
//! moves through safe poses (random ones like the simulator's collection,
//! or the user's), and at each it records the camera frame, the measured
//! joints and the keypoints projected from forward kinematics through the
//! calibrated camera. The features are those of the projected keypoints (a
//! perfect detector's), so the adapter learns the geometry and a pose model
//! supplies the keypoints at run time.

use std::path::Path;

use indicatif::ProgressBar;
use pa_core::{Cancel, Embodiment, JointLimits, Robot, Trajectory};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::collect::{
    project_keypoints, random_configuration, save_frame, splits, write_collection, Sample,
};
use crate::features::features;
use crate::AdapterError;

/// Where the robot goes for its samples.
#[derive(Clone, Debug, PartialEq)]
pub enum Poses {
    /// Random configurations within the embodiment's collection ranges,
    /// every keypoint above the table.
    Random {
        /// How many.
        samples: usize,
        /// Their seed.
        seed: u64,
    },
    /// These joint vectors, in order (the embodiment's joint order).
    Given(Vec<Vec<f64>>),
}

/// Settings of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordOptions {
    /// The poses.
    pub poses: Poses,
    /// Fraction of samples written to `test.csv`.
    pub test_fraction: f64,
    /// Camera view the frames are taken from.
    pub view: String,
    /// Fraction of the speed and acceleration limits the moves use.
    pub speed_scale: f64,
}

/// The sample rate of the moves between poses, Hz.
const MOVE_RATE_HZ: f64 = 50.0;

/// A rest-to-rest move from `from` to `to` (a smooth cubic in time), as
/// short as `limits` scaled by `speed_scale` allow, with a 20% margin.
pub fn move_between(
    names: &[String],
    from: &[f64],
    to: &[f64],
    limits: &[JointLimits],
    speed_scale: f64,
) -> Trajectory {
    // s(u) = 3u^2 - 2u^3 peaks at 1.5 d / T in speed and 6 d / T^2 in acceleration.
    let duration_s = from
        .iter()
        .zip(to)
        .zip(limits)
        .map(|((a, b), l)| {
            let d = (b - a).abs();
            (1.5 * d / (l.velocity * speed_scale))
                .max((6.0 * d / (l.acceleration * speed_scale)).sqrt())
        })
        .fold(0.5f64, f64::max)
        * 1.2;
    let n = (duration_s * MOVE_RATE_HZ).ceil() as usize + 1;
    Trajectory {
        joint_names: names.to_vec(),
        times_s: (0..n)
            .map(|i| duration_s * i as f64 / (n - 1) as f64)
            .collect(),
        positions: (0..n)
            .map(|i| {
                let u = i as f64 / (n - 1) as f64;
                let s = 3.0 * u * u - 2.0 * u * u * u;
                from.iter().zip(to).map(|(a, b)| a + (b - a) * s).collect()
            })
            .collect(),
    }
}

/// Records `options.poses` on `robot` into `out` in the simulator
/// collection's layout (CSVs, `frames/{train,test}_NNNNN.png`,
/// `collection.json`), so `adapter train` and `adapter export` read it
/// alike. Every move is first passed to `check` (the verifier); a refused
/// pose is skipped, with its reason printed. Ends back at the start.
/// Returns the number of samples recorded.
pub fn record_on_robot(
    robot: &mut dyn Robot,
    e: &Embodiment,
    options: &RecordOptions,
    check: &dyn Fn(&Trajectory) -> Result<(), String>,
    out: &Path,
    cancel: &Cancel,
    progress: &ProgressBar,
) -> Result<usize, AdapterError> {
    let camera = e
        .camera_for(&options.view)
        .map_err(AdapterError::Config)?
        .clone();
    let names = e.joint_names();
    let limits = e.joint_limits();
    let robot_err = |err: pa_core::Error| AdapterError::Data(format!("the robot: {err}"));
    let start = robot.observe().map_err(robot_err)?.joints.positions;
    let targets: Vec<Vec<f64>> = match &options.poses {
        Poses::Random { samples, seed } => {
            let mut rng = ChaCha8Rng::seed_from_u64(*seed);
            (0..*samples)
                .map(|_| random_configuration(e, &start, &mut rng))
                .collect()
        }
        Poses::Given(poses) => poses.clone(),
    };
    if let Some(p) = targets.iter().find(|p| p.len() != names.len()) {
        return Err(AdapterError::Config(format!(
            "a pose has {} values; {} has {} joints",
            p.len(),
            e.name,
            names.len()
        )));
    }
    std::fs::create_dir_all(out.join("frames"))?;
    progress.set_length(targets.len() as u64);
    let mut here = start.clone();
    let mut recorded: Vec<(Sample, pa_core::Image)> = Vec::new();
    for (i, target) in targets.iter().enumerate() {
        if cancel.is_cancelled() {
            break;
        }
        let t = move_between(&names, &here, target, &limits, options.speed_scale);
        if let Err(why) = check(&t) {
            eprintln!("pose {i} skipped: {why}");
            progress.inc(1);
            continue;
        }
        robot.execute(&t).map_err(robot_err)?;
        let seen = robot.observe().map_err(robot_err)?;
        here = seen.joints.positions.clone();
        let placed = e.place_camera(&camera, &here);
        let projected = project_keypoints(e, &placed, &here);
        let visible: Vec<Option<[f64; 2]>> =
            projected.iter().map(|(p, v)| v.then_some(*p)).collect();
        // What hides a keypoint from a real camera is not known here.
        let in_view = projected.iter().map(|(_, v)| *v).collect();
        recorded.push((
            Sample {
                features: features(&visible, &e.skeleton),
                joints: here.clone(),
                projected,
                detected: visible,
                seen: in_view,
            },
            seen.image,
        ));
        progress.inc(1);
    }
    // Back to where it started.
    let back = move_between(&names, &here, &start, &limits, options.speed_scale);
    if check(&back).is_ok() {
        robot.execute(&back).map_err(robot_err)?;
    }
    progress.finish();
    if recorded.len() < 2 {
        return Err(AdapterError::Data(format!(
            "{} of {} poses recorded; a collection needs at least 2",
            recorded.len(),
            targets.len()
        )));
    }
    let split = splits(recorded.len(), options.test_fraction, 0);
    for ((_, frame), (name, k)) in recorded.iter().zip(&split) {
        save_frame(out, name, *k, frame)?;
    }
    let samples: Vec<Sample> = recorded.into_iter().map(|(s, _)| s).collect();
    let names: Vec<&str> = split.iter().map(|(n, _)| *n).collect();
    write_collection(
        out,
        e,
        &camera,
        &samples,
        &names,
        serde_json::json!({"view": options.view, "robot": robot.name(), "recorded_on_robot": true}),
    )?;
    Ok(samples.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_move_keeps_within_the_scaled_limits_and_ends_at_rest() {
        let l = vec![
            JointLimits {
                lower: -3.0,
                upper: 3.0,
                velocity: 1.0,
                acceleration: 2.0,
            };
            2
        ];
        let t = move_between(
            &["a".into(), "b".into()],
            &[0.0, 0.0],
            &[1.0, -0.2],
            &l,
            0.5,
        );
        assert_eq!(t.positions.last().unwrap(), &vec![1.0, -0.2]);
        let dt = t.times_s[1] - t.times_s[0];
        let v: Vec<f64> = t
            .positions
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]) / dt)
            .collect();
        assert!(
            v.iter().all(|v| v.abs() <= 0.5 + 1e-9),
            "within half the speed limit"
        );
        assert!(
            v[0].abs() < 0.05 && v.last().unwrap().abs() < 0.05,
            "from and to rest"
        );
        let a = v
            .windows(2)
            .map(|w| (w[1] - w[0]) / dt)
            .fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(a <= 1.0 + 0.05, "within half the acceleration limit: {a}");
    }
}
