//! `physical-agent export lerobot`: run and experiment folders as a
//! LeRobotDataset (behind the `lerobot` feature).

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;

/// The export formats.
#[derive(Subcommand)]
pub enum ExportCommand {
    /// Writes the executed steps of runs as a LeRobotDataset (v3.0): the
    /// camera while the robot moved, the measured joints as
    /// `observation.state`, the commanded ones as `action`, the instruction
    /// as the task. Runs need the camera during execution, which a full
    /// record of the simulated robot keeps (`run`'s default; experiments
    /// with `--record full`).
    Lerobot {
        /// Run folders, or experiment folders holding them.
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// The dataset's folder (new).
        #[arg(long)]
        out: PathBuf,
        /// Only runs whose task succeeded.
        #[arg(long)]
        successful_only: bool,
        /// Frames per second (by default the rate the camera filmed at).
        #[arg(long, value_name = "N")]
        fps: Option<f64>,
    },
}

/// Runs the export subcommand.
pub fn run(command: ExportCommand) -> Result<()> {
    match command {
        ExportCommand::Lerobot {
            dirs,
            out,
            successful_only,
            fps,
        } => lerobot(&dirs, &out, successful_only, fps),
    }
}

#[cfg(feature = "lerobot")]
fn lerobot(
    dirs: &[PathBuf],
    out: &std::path::Path,
    successful_only: bool,
    fps: Option<f64>,
) -> Result<()> {
    let settings = pa_dataset::lerobot::ExportSettings {
        fps,
        successful_only,
    };
    let summary = pa_dataset::lerobot::export(dirs, out, &settings)?;
    for (dir, why) in &summary.skipped {
        eprintln!("left out {}: {why}", dir.display());
    }
    println!(
        "{} episodes, {} frames at {} fps: {}",
        summary.episodes,
        summary.frames,
        summary.fps,
        out.display()
    );
    Ok(())
}

#[cfg(not(feature = "lerobot"))]
fn lerobot(_: &[PathBuf], _: &std::path::Path, _: bool, _: Option<f64>) -> Result<()> {
    anyhow::bail!(
        "this build cannot write LeRobot datasets: build with the lerobot feature (cargo run --release --features lerobot -- export lerobot ...)"
    )
}
