//! `physical-agent calibrate`: where a camera really is, from the robot
//! itself. The robot visits random poses within its collection ranges
//! (each move checked by the verifier on a real robot), the keypoints are
//! detected in each frame, the camera's pose is fitted to them
//! (`pa_adapter::calibrate`), and the embodiment file is written again with
//! that camera, with `calibration.json` (reprojection error per pose)
//! beside it. In the simulator `--sim-camera-error` renders from a camera
//! displaced from the file's, so calibration can be rehearsed and tested.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use glam::{DMat4, DVec3};
use pa_adapter::calibrate::{eye_target_up, fit_camera, poses_of_collection};
use pa_adapter::source::KeypointSource;
use pa_adapter::CollectOptions;
use serde_json::json;

use crate::{adapter_cmd, keypoints_args, robot_args};

/// `calibrate`'s arguments.
#[derive(Args)]
pub struct CalibrateArgs {
    /// The embodiment whose camera is calibrated: a shipped name
    /// (`ur3-bimanual`, `g1`, `gr1`) or an embodiment file.
    #[arg(long)]
    embodiment: String,
    /// The camera view to calibrate.
    #[arg(long, default_value = "third-person")]
    view: String,
    /// The robot that moves.
    #[command(flatten)]
    robot: robot_args::RobotArgs,
    /// Where the keypoints come from (the simulator's markers by default; a
    /// pose model or keypoint network on a real robot).
    #[command(flatten)]
    keypoints: keypoints_args::KeypointArgs,
    /// Poses to visit.
    #[arg(long, default_value_t = 24)]
    poses: usize,
    /// On a real robot, the fraction of the joint speed and acceleration
    /// limits the moves between poses may use (0.25 unless given).
    #[arg(long)]
    speed_scale: Option<f64>,
    /// Seed of the random poses.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// In the simulator: render from a camera moved DX,DY,DZ metres (in its
    /// mount's frame) and panned DEG degrees about its own vertical axis,
    /// and optionally with a horizontal field of view DFOV degrees wider.
    #[arg(long, value_name = "DX,DY,DZ,DEG[,DFOV]", allow_hyphen_values = true)]
    sim_camera_error: Option<String>,
    /// Fit the focal length too (written back as `horizontal_fov_deg`);
    /// otherwise the file's is kept.
    #[arg(long)]
    refine_focal_length: bool,
    /// The embodiment file to write, with the calibrated camera;
    /// `calibration.json` and the poses' collection go beside it.
    #[arg(long)]
    out: PathBuf,
}

/// The camera displaced as `--sim-camera-error` says.
fn displaced(mount_from_camera: &DMat4, error: &[f64; 4]) -> DMat4 {
    DMat4::from_translation(DVec3::new(error[0], error[1], error[2]))
        * *mount_from_camera
        * DMat4::from_rotation_y(error[3].to_radians())
}

/// Angle between two rotations, degrees.
fn angle_deg(a: &DMat4, b: &DMat4) -> f64 {
    let qa = glam::DQuat::from_mat4(a);
    let qb = glam::DQuat::from_mat4(b);
    qa.angle_between(qb).to_degrees()
}

/// Runs `calibrate`.
pub fn run(args: CalibrateArgs) -> Result<()> {
    let e = pa_embodiment::find(&args.embodiment)?;
    let camera = e
        .camera_for(&args.view)
        .map_err(anyhow::Error::msg)?
        .clone();
    let file_pose = camera.camera.world_from_camera;
    let base = args.out.with_extension("");
    let folder = base.with_file_name(format!(
        "{}.calibration",
        base.file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("camera")
    ));
    let collection = folder.join("collection");
    if collection.exists() {
        std::fs::remove_dir_all(&collection)
            .with_context(|| format!("clearing {}", collection.display()))?;
    }
    let choice = args.robot.resolve(&args.view)?;
    let error = match &args.sim_camera_error {
        Some(text) => {
            if choice.is_real() {
                bail!("--sim-camera-error is for the simulator (--robot sim)");
            }
            let v: Vec<f64> = text
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| {
                    format!("--sim-camera-error {text:?}: expected DX,DY,DZ,DEG[,DFOV]")
                })?;
            let (&[dx, dy, dz, deg], dfov) = (&v[..4.min(v.len())], v.get(4).copied()) else {
                bail!("--sim-camera-error {text:?}: expected four or five numbers, DX,DY,DZ,DEG[,DFOV]");
            };
            if v.len() > 5 {
                bail!("--sim-camera-error {text:?}: expected four or five numbers, DX,DY,DZ,DEG[,DFOV]");
            }
            Some(([dx, dy, dz, deg], dfov.unwrap_or(0.0)))
        }
        None => None,
    };
    let mut true_pose = None;
    if choice.is_real() {
        adapter_cmd::record(
            &args.embodiment,
            &args.view,
            args.poses,
            args.seed,
            &collection,
            &choice,
            None,
            args.speed_scale,
        )?;
    } else {
        // The simulator's camera: where the file says, or displaced.
        let mut seen_by = e.clone();
        if let Some((error, dfov_deg)) = &error {
            let moved = displaced(&file_pose, error);
            true_pose = Some(moved);
            if let Some(c) = seen_by.cameras.iter_mut().find(|c| c.view == args.view) {
                c.camera.world_from_camera = moved;
                let fov_deg = camera.camera.horizontal_fov_rad().to_degrees() + dfov_deg;
                let fx = pa_core::PinholeCamera::focal_px_for_fov(
                    c.camera.width_px,
                    fov_deg.to_radians(),
                );
                c.camera.fx_px = fx;
                c.camera.fy_px = fx;
            }
        }
        let options = CollectOptions {
            samples: args.poses.max(2),
            seed: args.seed,
            view: args.view.clone(),
            ..Default::default()
        };
        pa_sim::collection::collect(
            &seen_by,
            &seen_by.ready_joints(),
            &options,
            &collection,
            &adapter_cmd::progress("posing"),
        )
        .with_context(|| format!("collecting into {}", collection.display()))?;
    }
    let source = args.keypoints.source()?;
    if choice.is_real() && source == KeypointSource::Markers {
        eprintln!("note: a real robot has no markers; give --keypoints FILE.onnx (a pose model) or a keypoint network's folder");
    }
    let detector = source.detector(&e)?;
    let poses = poses_of_collection(&e, &collection, detector.as_ref())?;
    let fit = fit_camera(&e, &args.view, &poses, args.refine_focal_length)?;
    // Written in the frame the file gives the camera in (its link's, or
    // the world's at the ready pose).
    let (eye, target, up) = eye_target_up(
        &(camera.mount_from_file_frame.inverse() * fit.mount_from_camera),
        1.0,
    );
    let look = (eye, target, up);
    let text = match pa_embodiment::shipped_source(&args.embodiment) {
        // A shipped robot's file is written beside its URDF, copied there.
        Some((toml_text, urdf_name, urdf_text)) => {
            let urdf = args.out.with_file_name(urdf_name);
            match std::fs::read_to_string(&urdf) {
                Ok(there) if there != urdf_text => bail!(
                    "{} is there already and is not {}'s URDF: write the embodiment file elsewhere (--out)",
                    urdf.display(),
                    args.embodiment
                ),
                Ok(_) => {}
                Err(_) => std::fs::write(&urdf, urdf_text)
                    .with_context(|| format!("writing {}", urdf.display()))?,
            }
            let from = args.out.with_file_name("embodiment.toml");
            pa_embodiment::text_with_camera(
                toml_text,
                &from,
                &args.view,
                look,
                fit.horizontal_fov_deg,
                &args.out,
            )?
        }
        None => pa_embodiment::with_camera(
            Path::new(&args.embodiment),
            &args.view,
            look,
            fit.horizontal_fov_deg,
            &args.out,
        )?,
    };
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    let moved_m = (fit.mount_from_camera.w_axis - file_pose.w_axis)
        .truncate()
        .length();
    let turned_deg = angle_deg(&fit.mount_from_camera, &file_pose);
    let truth = true_pose.map(|t| {
        let (moved, dfov_deg) = error.unwrap_or_default();
        let true_fov_deg = camera.camera.horizontal_fov_rad().to_degrees() + dfov_deg;
        json!({
            "sim_camera_error": moved.iter().chain([&dfov_deg]).collect::<Vec<_>>(),
            "position_error_m": (fit.mount_from_camera.w_axis - t.w_axis).truncate().length(),
            "angle_error_deg": angle_deg(&fit.mount_from_camera, &t),
            "horizontal_fov_error_deg": fit.horizontal_fov_deg.unwrap_or(camera.camera.horizontal_fov_rad().to_degrees()) - true_fov_deg,
        })
    });
    let report = json!({
        "embodiment": e.name,
        "view": args.view,
        "poses": poses.len(),
        "keypoints": format!("{source:?}"),
        "reprojection_rms_px": fit.rms_px,
        "reprojection_rms_px_before": fit.initial_rms_px,
        "per_pose_rms_px": fit.per_pose_rms_px,
        "detections_used": fit.detections_used,
        "detections_dropped": fit.detections_dropped,
        "camera_moved_m": moved_m,
        "camera_turned_deg": turned_deg,
        "eye_m": eye,
        "target_m": target,
        "up": up,
        "horizontal_fov_deg": fit.horizontal_fov_deg.unwrap_or(camera.camera.horizontal_fov_rad().to_degrees()),
        "focal_length_fitted": args.refine_focal_length,
        "simulated_truth": truth,
    });
    std::fs::create_dir_all(&folder)?;
    let report_path = folder.join("calibration.json");
    std::fs::write(&report_path, serde_json::to_string_pretty(&report)?)?;
    println!(
        "camera \"{}\": reprojection {:.2} px RMS (was {:.2} px with the file's camera) over {} detections in {} poses; \
         moved {:.1} mm, turned {:.2} degrees",
        args.view,
        fit.rms_px,
        fit.initial_rms_px,
        fit.detections_used,
        poses.len(),
        moved_m * 1000.0,
        turned_deg
    );
    println!(
        "written: {} (and {})",
        args.out.display(),
        report_path.display()
    );
    Ok(())
}
