//! The simulator's sampler for adapter collections: random configurations
//! over the table (`pa_adapter::collect::random_configuration`), sometimes
//! an object held or in the way, each frame rendered (with or without the
//! keypoint markers), handed to the adapter's collection writer.

use std::fs;
use std::path::Path;

use glam::{DQuat, DVec3};
use indicatif::ProgressBar;
use pa_adapter::cache::Collector;
use pa_adapter::collect::{
    marker_detector, project_keypoints, random_configuration, save_frame, splits, write_collection,
    CollectOptions, Sample,
};
use pa_adapter::features::features;
use pa_adapter::AdapterError;
use pa_core::Embodiment;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::render::{keypoints_seen, render, RenderOptions};
use crate::scene::{SceneObject, SceneState};
use crate::tasks::{ball, cube, BALL_RADIUS_M, CUBE_HALF_M};

/// Collects in the simulator from the embodiment's ready pose, reporting
/// on `progress`: what the adapter cache calls on a miss.
pub struct SimCollector {
    /// Shows the samples collected.
    pub progress: ProgressBar,
}

impl Collector for SimCollector {
    fn collect(
        &self,
        e: &Embodiment,
        options: &CollectOptions,
        out: &Path,
    ) -> Result<(), AdapterError> {
        collect(e, &e.ready_joints(), options, out, &self.progress)
    }
}

/// Objects for a sample: sometimes a cube held in one gripper (its opening
/// set to the cube's width), sometimes an object on the table that may hide
/// part of the robot, sometimes nothing.
fn scene_objects(e: &Embodiment, q: &mut [f64], rng: &mut ChaCha8Rng) -> Vec<SceneObject> {
    let p = DVec3::new(
        rng.random_range(0.2..0.45),
        rng.random_range(-0.25..0.25),
        0.0,
    );
    match rng.random_range(0..8) {
        0 | 1 => {
            let arm = rng.random_range(0..e.arms.len());
            q[e.gripper_index(arm)] = 2.0 * CUBE_HALF_M;
            let tcp = e.tcp(arm, q);
            let (_, rotation, position) = tcp.to_scale_rotation_translation();
            vec![cube(position, rotation)]
        }
        2 | 3 => vec![cube(
            p + DVec3::Z * 0.02,
            DQuat::from_rotation_z(rng.random_range(-1.0..1.0)),
        )],
        4 | 5 => vec![ball(p + DVec3::Z * BALL_RADIUS_M)],
        _ => Vec::new(),
    }
}

/// Collects `options.samples` samples of `e` into `out`: `train.csv`,
/// `test.csv` (features then joints), `train_keypoints.csv` and
/// `test_keypoints.csv` (projected keypoints), `frames/{train,test}_NNNNN.png`
/// (row `k` of a CSV is frame `k` of the same split) and `collection.json`.
pub fn collect(
    e: &Embodiment,
    ready: &[f64],
    options: &CollectOptions,
    out: &Path,
    progress: &ProgressBar,
) -> Result<(), AdapterError> {
    let camera = e
        .camera_for(&options.view)
        .map_err(AdapterError::Config)?
        .clone();
    if options.samples < 2 {
        return Err(AdapterError::Config("collect at least 2 samples".into()));
    }
    fs::create_dir_all(out.join("frames"))?;
    let detector = marker_detector(e);
    progress.set_length(options.samples as u64);
    let split = splits(options.samples, options.test_fraction, options.seed);
    let samples: Vec<Result<Sample, AdapterError>> = (0..options.samples)
        .into_par_iter()
        .map(|i| {
            let mut rng =
                ChaCha8Rng::seed_from_u64(options.seed.wrapping_mul(1_000_003) ^ i as u64);
            let mut q = random_configuration(e, ready, &mut rng);
            let objects = scene_objects(e, &mut q, &mut rng);
            let scene = SceneState {
                objects,
                joints: q.clone(),
                gripper_closed: vec![false; e.arms.len()],
                ..Default::default()
            };
            let camera = e.place_camera(&camera, &q);
            let frame = render(
                e,
                &scene,
                &camera,
                RenderOptions {
                    markers: options.markers,
                },
            );
            let projected = project_keypoints(e, &camera, &q);
            let seen: Vec<bool> = keypoints_seen(e, &scene, &camera)
                .into_iter()
                .zip(&projected)
                .map(|(seen, (_, in_view))| seen && *in_view)
                .collect();
            let detected = if options.markers {
                detector.detect(&frame)
            } else {
                projected
                    .iter()
                    .map(|&(p, seen)| seen.then_some(p))
                    .collect()
            };
            if options.save_frames {
                let (name, k) = split[i];
                save_frame(out, name, k, &frame)?;
            }
            progress.inc(1);
            Ok(Sample {
                features: features(&detected, &e.skeleton),
                projected,
                detected,
                seen,
                joints: q,
            })
        })
        .collect();
    let samples: Vec<Sample> = samples.into_iter().collect::<Result<_, _>>()?;
    let names: Vec<&str> = split.iter().map(|(name, _)| *name).collect();
    write_collection(
        out,
        e,
        &camera,
        &samples,
        &names,
        serde_json::json!({"view": options.view, "seed": options.seed, "markers": options.markers}),
    )?;
    progress.finish();
    Ok(())
}
