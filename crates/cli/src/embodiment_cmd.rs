//! `physical-agent embodiment inspect`: what an embodiment file makes of a
//! robot, before any data is collected: its chains and limits, the ready
//! pose and where the tool points there (with a warning when it can grasp
//! neither from above nor from the side), which keypoints each camera sees,
//! the feature count; with `--out`, a picture per view with every keypoint
//! numbered and `inspect.json`. `--ready-from` solves a ready pose by
//! inverse kinematics and prints it to paste into the file.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use glam::DVec3;
use pa_core::Embodiment;
use pa_sim::render::{render, RenderOptions};
use serde_json::json;

use crate::registry;

/// What `embodiment` does.
#[derive(Subcommand)]
pub enum EmbodimentCommand {
    /// Checks and shows an embodiment: chains, limits, ready pose, tool
    /// axes, keypoints per view, features.
    Inspect(InspectArgs),
}

/// `embodiment inspect`'s arguments.
#[derive(Args)]
pub struct InspectArgs {
    /// A shipped embodiment (ur3-bimanual, g1, gr1) or an embodiment file.
    embodiment: String,
    /// Writes `VIEW.png` per camera (markers drawn, each keypoint numbered)
    /// and `inspect.json` here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Tool positions at the ready pose, one `X,Y,Z` (metres, world) per
    /// arm separated by `;`: solves a ready pose with the tool pointing down
    /// there and prints the `ready_rad` lines to paste.
    #[arg(long, value_name = "X,Y,Z[;X,Y,Z]")]
    ready_from: Option<String>,
}

/// How an arm's tool can grasp at the ready pose.
fn grasp(axis: DVec3) -> &'static str {
    if axis.z < -0.8 {
        "from above"
    } else if axis.z.abs() < 0.35 {
        "from the side"
    } else {
        "neither from above nor from the side"
    }
}

/// Runs `embodiment ...`.
pub fn run(command: EmbodimentCommand) -> Result<()> {
    match command {
        EmbodimentCommand::Inspect(args) => inspect(&args),
    }
}

fn inspect(args: &InspectArgs) -> Result<()> {
    let e = registry::embodiment(&args.embodiment)?;
    let q = e.ready_joints();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{}: {} joints, {} arm(s), {} keypoints, {} features",
        e.name,
        q.len(),
        e.arms.len(),
        e.keypoints.len(),
        e.feature_count()
    );
    let limits = e.joint_limits();
    let mut arms_json = Vec::new();
    let mut warnings = Vec::new();
    for (a, arm) in e.arms.iter().enumerate() {
        let _ = writeln!(text, "\narm {a} \"{}\":", arm.name);
        let offset = e.arm_offset(a);
        for (j, name) in arm.joint_names.iter().enumerate() {
            let l = &limits[offset + j];
            let _ = writeln!(
                text,
                "  {name:<24} ready {:>7.3} rad  [{:>7.3}, {:>7.3}] rad  {:.2} rad/s  {:.2} rad/s^2",
                q[offset + j],
                l.lower,
                l.upper,
                l.velocity,
                l.acceleration
            );
        }
        let tcp = e.tcp(a, &q);
        let position = tcp.w_axis.truncate();
        let axis = tcp.z_axis.truncate();
        let how = grasp(axis);
        let _ = writeln!(
            text,
            "  tool at ({:.3}, {:.3}, {:.3}) m, pointing ({:.2}, {:.2}, {:.2}): grasps {how}",
            position.x, position.y, position.z, axis.x, axis.y, axis.z
        );
        // A tool continues its last link: the tool frame's z axis runs
        // along the arm's last stretch (from the last frame set apart from
        // the tool's). A vendor flange oriented otherwise shows here.
        let frames = e.arm_frames(a, &q);
        let tool_origin = frames.last().map_or(position, |f| f.w_axis.truncate());
        let along = frames
            .iter()
            .rev()
            .map(|f| tool_origin - f.w_axis.truncate())
            .find(|d| d.length() > 0.01)
            .map(|d| d.normalize());
        let across_deg = along.map(|d| d.dot(axis).clamp(-1.0, 1.0).acos().to_degrees());
        if let Some(angle) = across_deg.filter(|a| *a > 45.0) {
            warnings.push(format!(
                "arm \"{}\": the tool's z axis ({:.2}, {:.2}, {:.2}) lies {angle:.0} degrees off the arm's last link; \
                 a gripper points along z. If the tip link's z axis is not the tool's (a vendor tool0 often has x \
                 along the tool), set `tool = {{ rpy_rad = [0.0, 1.5708, 0.0] }}` (or what turns z onto the tool) under its [[arms]]",
                arm.name, axis.x, axis.y, axis.z
            ));
        } else if how.starts_with("neither") {
            warnings.push(format!(
                "arm \"{}\": at the ready pose the tool points ({:.2}, {:.2}, {:.2}); grasps need it down or level: \
                 change `ready_rad` (--ready-from X,Y,Z solves one)",
                arm.name, axis.x, axis.y, axis.z
            ));
        }
        arms_json.push(json!({
            "name": arm.name,
            "joints": arm.joint_names,
            "ready_rad": &q[offset..offset + arm.joint_names.len()],
            "tool_position_m": position.to_array(),
            "tool_axis": axis.to_array(),
            "grasps": how,
            "tool_axis_off_last_link_deg": across_deg,
        }));
    }
    let points = e.keypoints_world(&q);
    let mut views_json = Vec::new();
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    for camera in &e.cameras {
        let placed = e.place_camera(camera, &q);
        let projected = pa_adapter::collect::project_keypoints(&e, &placed, &q);
        let seen: Vec<&str> = e
            .keypoints
            .iter()
            .zip(&projected)
            .filter(|(_, (_, v))| *v)
            .map(|(k, _)| k.name.as_str())
            .collect();
        let missed: Vec<&str> = e
            .keypoints
            .iter()
            .zip(&projected)
            .filter(|(_, (_, v))| !*v)
            .map(|(k, _)| k.name.as_str())
            .collect();
        // Where the camera is in the world at the ready pose, whatever frame
        // the file gives it in.
        let thousandths = |v: glam::DVec3| v.to_array().map(|x| (x * 1e3).round() / 1e3);
        let eye_world_m = thousandths(placed.world_from_camera.w_axis.truncate());
        let forward_world = thousandths(placed.world_from_camera.z_axis.truncate().normalize());
        let _ = writeln!(
            text,
            "\nview \"{}\" ({} x {} px): {} of {} keypoints in view{}\n  in the world at the ready pose: eye {:?} m, looking along {:?}",
            camera.view,
            placed.width_px,
            placed.height_px,
            seen.len(),
            e.keypoints.len(),
            if missed.is_empty() {
                String::new()
            } else {
                format!("; out of view: {}", missed.join(", "))
            },
            eye_world_m,
            forward_world,
        );
        if missed.len() * 2 > e.keypoints.len() {
            warnings.push(format!(
                "view \"{}\" misses {} of {} keypoints at the ready pose: move its eye_m/target_m \
                 (in the frame of its link, when it has one; `frame = \"world\"` gives them in the world)",
                camera.view,
                missed.len(),
                e.keypoints.len()
            ));
        }
        let mut image = None;
        if let Some(out) = &args.out {
            let scene = pa_sim::scene::SceneState {
                joints: q.clone(),
                gripper_closed: vec![false; e.arms.len()],
                ..Default::default()
            };
            let mut frame = render(&e, &scene, &placed, RenderOptions { markers: true });
            for (k, (p, in_view)) in projected.iter().enumerate() {
                if *in_view {
                    label(&mut frame, p[0], p[1], k);
                }
            }
            let file = format!("{}.png", camera.view);
            crate::tasks_cmd::save_png(&out.join(&file), &frame)?;
            image = Some(file);
        }
        views_json.push(json!({
            "view": camera.view,
            "size_px": [placed.width_px, placed.height_px],
            "eye_world_m": eye_world_m,
            "forward_world": forward_world,
            "in_view": seen,
            "out_of_view": missed,
            "keypoints_px": projected.iter().map(|(p, v)| v.then_some(*p)).collect::<Vec<_>>(),
            "image": image,
        }));
    }
    let _ = writeln!(
        text,
        "\nkeypoints (number in the pictures: name, world position at the ready pose):"
    );
    for (k, (kp, p)) in e.keypoints.iter().zip(&points).enumerate() {
        let _ = writeln!(
            text,
            "  {k:>2} {:<24} ({:.3}, {:.3}, {:.3}) m",
            kp.name, p.x, p.y, p.z
        );
    }
    print!("{text}");
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if let Some(spec) = &args.ready_from {
        print!("{}", ready_from(&e, spec)?);
    }
    if let Some(out) = &args.out {
        let report = json!({
            "embodiment": e.name,
            "joints": e.joint_names(),
            "feature_count": e.feature_count(),
            "arms": arms_json,
            "views": views_json,
            "keypoints": e.keypoints.iter().map(|k| &k.name).collect::<Vec<_>>(),
            "warnings": warnings,
        });
        std::fs::write(
            out.join("inspect.json"),
            serde_json::to_string_pretty(&report)?,
        )?;
        eprintln!("pictures and inspect.json in {}", out.display());
    }
    Ok(())
}

/// The ready pose with each arm's tool pointing down at the positions of
/// `spec` (`X,Y,Z` per arm, `;` between arms), as lines to paste.
fn ready_from(e: &Embodiment, spec: &str) -> Result<String> {
    let targets: Vec<DVec3> = spec
        .split(';')
        .map(|p| {
            let v: Vec<f64> = p
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("--ready-from {p:?}: expected X,Y,Z in metres"))?;
            match v[..] {
                [x, y, z] => Ok(DVec3::new(x, y, z)),
                _ => bail!("--ready-from {p:?}: expected three numbers, X,Y,Z in metres"),
            }
        })
        .collect::<Result<_>>()?;
    if targets.len() != e.arms.len() {
        bail!(
            "--ready-from: {} position(s) for {} arm(s); give one X,Y,Z per arm, separated by ';'",
            targets.len(),
            e.arms.len()
        );
    }
    let q = e.ready_joints();
    let mut out = String::from(
        "\nready poses with the tool pointing down there (paste into each [[arms]]):\n",
    );
    for (a, target) in targets.iter().enumerate() {
        // Keep the fingers' travel as the current ready pose has it.
        let y = e.tcp(a, &q).y_axis;
        let pose = pa_core::ik::tcp_pointing_down(*target, y.y.atan2(y.x));
        let Some(solved) = pa_core::ik::solve_tcp(e, a, &pose, &q) else {
            bail!(
                "arm \"{}\": no inverse kinematics solution with the tool pointing down at ({:.3}, {:.3}, {:.3}) m; \
                 try a point nearer its base",
                e.arms[a].name,
                target.x,
                target.y,
                target.z
            );
        };
        let values: Vec<String> = solved.iter().map(|v| format!("{v:.4}")).collect();
        let _ = writeln!(
            out,
            "  # arm \"{}\"\n  ready_rad = [{}]",
            e.arms[a].name,
            values.join(", ")
        );
    }
    Ok(out)
}

/// Digits 0-9, 3 x 5 pixels, rows top down, bit 2 the left column.
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

/// Writes keypoint number `k` beside (`x`, `y`) in white on black, twice
/// the font's size.
fn label(frame: &mut pa_core::Image, x: f64, y: f64, k: usize) {
    let digits: Vec<usize> = k.to_string().bytes().map(|b| (b - b'0') as usize).collect();
    let (w, h) = (frame.width as i64, frame.height as i64);
    let (x0, y0) = (x.round() as i64 + 6, y.round() as i64 - 5);
    let mut set = |px: i64, py: i64, v: u8| {
        if (0..w).contains(&px) && (0..h).contains(&py) {
            let at = ((py * w + px) * 3) as usize;
            frame.rgb[at..at + 3].copy_from_slice(&[v, v, v]);
        }
    };
    let width = digits.len() as i64 * 8;
    for py in -1..11 {
        for px in -1..width {
            set(x0 + px, y0 + py, 0);
        }
    }
    for (i, d) in digits.iter().enumerate() {
        for (row, bits) in DIGITS[*d].iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        set(
                            x0 + i as i64 * 8 + col * 2 + dx,
                            y0 + row as i64 * 2 + dy,
                            255,
                        );
                    }
                }
            }
        }
    }
}
