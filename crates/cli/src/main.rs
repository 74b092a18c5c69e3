//! `physical-agent`: run the Perceive -> Plan -> Reason -> Act loop, collect
//! and train the adapter, list tasks.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod adapter_cmd;
mod calibrate_cmd;
#[cfg(test)]
mod commands_doc;
mod confirm;
mod embodiment_cmd;
mod eval_cmd;
mod export_cmd;
mod keypoints_args;
mod models_args;
mod progress;
mod ray_cmd;
mod registry;
#[cfg(feature = "rerun")]
mod rerun_export;
mod robot_args;
mod run_cmd;
mod tasks_cmd;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// PhysicalAgent: a robot does a text instruction by imagining it as a video,
/// reading joint commands from the video, executing and checking the result.
#[derive(Parser)]
#[command(name = "physical-agent", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs a task in the embedded simulated world and writes a run folder.
    Run(Box<run_cmd::RunArgs>),
    /// Collects data for, and trains, the embodiment adapter.
    #[command(subcommand)]
    Adapter(AdapterCommand),
    /// Lists the known tasks (`--json`), or renders their scenes (`--render DIR`).
    Tasks(tasks_cmd::TasksArgs),
    /// Rebuilds `report.html` of a run folder, or `index.html` of an
    /// evaluation folder (with the run pages it links to).
    Report {
        /// A run folder or an evaluation folder.
        dir: PathBuf,
    },
    /// Shows the built-in VLM prompt templates, or writes them to a folder to
    /// edit and pass back with `run --prompts DIR`.
    Prompts {
        /// Folder to write the template files into.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The paper's experiments and statistics.
    #[command(subcommand)]
    Eval(Box<eval_cmd::EvalCommand>),
    /// Runs as datasets for other tools (LeRobot).
    #[command(subcommand)]
    Export(export_cmd::ExportCommand),
    /// Fits a camera's pose to the keypoints the robot shows at random
    /// poses, and writes the embodiment file with it.
    Calibrate(Box<calibrate_cmd::CalibrateArgs>),
    /// Robots as files: `inspect` checks and shows one before any data is
    /// collected.
    #[command(subcommand)]
    Embodiment(embodiment_cmd::EmbodimentCommand),
}

#[derive(Subcommand)]
enum AdapterCommand {
    /// Records random configurations with frames, joints and projected keypoints.
    Collect {
        /// The robot to collect for and the camera view.
        #[command(flatten)]
        scene: registry::EmbodimentArgs,
        /// Number of samples.
        #[arg(long, default_value_t = 10_000)]
        samples: usize,
        /// Seed of the random configurations.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Do not save the frames as PNG (only the CSV files).
        #[arg(long)]
        no_frames: bool,
        /// Draw the robot without its keypoint markers, for a learned
        /// detector (`adapter train-detector`); the CSV features are then
        /// the projected keypoints in view.
        #[arg(long)]
        no_markers: bool,
        /// Record on this robot instead of the simulator (see `run --robot`).
        #[command(flatten)]
        robot: robot_args::RobotArgs,
        /// On a robot: the poses to visit, a JSON array of joint vectors
        /// (random ones, `--samples` of them, when absent).
        #[arg(long, value_name = "FILE.json")]
        poses: Option<PathBuf>,
        /// On a robot: fraction of the speed and acceleration limits of the
        /// moves between poses (0.25 unless given).
        #[arg(long)]
        speed_scale: Option<f64>,
    },
    /// Trains the adapter on a collection and writes the model and metrics.json.
    Train {
        /// Folder written by `adapter collect` (or recorded on a robot).
        #[arg(long, alias = "data", value_name = "DIR")]
        collection: PathBuf,
        /// Model file to write; metrics.json goes beside it.
        #[arg(long)]
        out: PathBuf,
        /// Most histogram bins per feature (2 to 255).
        #[arg(long, default_value_t = 255, value_parser = clap::value_parser!(u16).range(2..=255))]
        max_bins: u16,
        /// Where the features come from: `markers`, the collection's own
        /// (found by colour, or projected when drawn without markers), or
        /// what a pose model (`FILE.onnx`) or keypoint network (`DIR`)
        /// finds in its frames.
        #[command(flatten)]
        keypoints: keypoints_args::KeypointArgs,
    },
    /// Trains a keypoint network on a collection's frames (best made with
    /// `--no-markers`) and writes it to a folder, with its held-out error.
    TrainDetector {
        /// Folder written by `adapter collect` (with its frames).
        #[arg(long, alias = "data", value_name = "DIR")]
        collection: PathBuf,
        /// Folder to write keypoint_net.json and keypoint_net.safetensors to.
        #[arg(long)]
        out: PathBuf,
        /// Passes over the training frames.
        #[arg(long, default_value_t = 8)]
        epochs: usize,
        /// Most training frames used.
        #[arg(long, default_value_t = 4000)]
        frames: usize,
        /// Side of the network's square input, pixels (a multiple of 8).
        #[arg(long, default_value_t = 96)]
        input_px: usize,
        /// Seed of the initial weights and the batch order.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Scores the detector and the model on a collection's test split and
    /// writes eval.json and overlay.mp4 (detected vs projected keypoints).
    Eval {
        /// Folder written by `adapter collect` (with its frames).
        #[arg(long, alias = "data", value_name = "DIR")]
        collection: PathBuf,
        /// The trained model.
        #[arg(long)]
        model: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Test frames shown in the overlay video.
        #[arg(long, default_value_t = 64)]
        frames: usize,
        /// The detector to score: `markers`, a pose model (`FILE.onnx`) or
        /// a keypoint network (`DIR`).
        #[command(flatten)]
        keypoints: keypoints_args::KeypointArgs,
    },
    /// Writes a collection as a pose-model training set (images, one label
    /// file per image, data.yaml) and prints the training command.
    Export {
        /// Dataset format.
        #[arg(long, value_enum, default_value = "ultralytics")]
        format: adapter_cmd::ExportFormat,
        /// Folder written by `adapter collect` (with its frames).
        #[arg(long, alias = "data", value_name = "DIR")]
        collection: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

fn report(dir: &std::path::Path) -> anyhow::Result<()> {
    let path = if dir.join("results.json").exists() {
        pa_report::write_eval_report(dir, &registry::skeleton, pa_report::RunPages::BuildMissing)?
    } else {
        let folder = pa_record::RunFolder::open(dir)?;
        let edges = folder
            .config()
            .and_then(|c| registry::skeleton(&c.embodiment));
        pa_report::write_run_report(dir, edges.as_deref())?
    };
    println!("{}", path.display());
    Ok(())
}

fn prompts(out: Option<&std::path::Path>) -> anyhow::Result<()> {
    match out {
        Some(dir) => {
            for path in pa_models::PromptTemplates::write_defaults(dir)? {
                println!("{}", path.display());
            }
        }
        None => {
            let t = pa_models::PromptTemplates::default();
            for t in t.each() {
                println!("==> {} <==\n{}", t.file, t.text);
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A single run reports each verdict as it comes; experiments run many
    // episodes at once and show a progress bar instead.
    // DDS discovery warns for every peer it cannot reach yet (hundreds of
    // lines while a Cyclone DDS peer announces itself): errors only.
    let default_filter = match cli.command {
        Command::Run(_) => "warn,pa_agent=info,pa_robots=info,rustdds=error,ros2_client=error",
        _ => "warn,rustdds=error,ros2_client=error",
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("PHYSICAL_AGENT_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_filter)),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let result = match cli.command {
        Command::Run(args) => run_cmd::run(*args),
        Command::Eval(command) => eval_cmd::run(*command),
        Command::Export(command) => export_cmd::run(command),
        Command::Embodiment(command) => embodiment_cmd::run(command),
        Command::Calibrate(args) => calibrate_cmd::run(*args),
        Command::Tasks(args) => tasks_cmd::run(args),
        Command::Prompts { out } => prompts(out.as_deref()),
        Command::Report { dir } => report(&dir),
        Command::Adapter(AdapterCommand::Collect {
            scene: registry::EmbodimentArgs { embodiment, view },
            samples,
            seed,
            out,
            no_frames,
            no_markers,
            robot,
            poses,
            speed_scale,
        }) => match robot.resolve(&view) {
            Ok(choice) if choice.is_real() => adapter_cmd::record(
                &embodiment,
                &view,
                samples,
                seed,
                &out,
                &choice,
                poses.as_deref(),
                speed_scale,
            ),
            Ok(_) if poses.is_some() || speed_scale.is_some() => Err(anyhow::anyhow!(
                "--poses and --speed-scale are for recording on a robot (--robot)"
            )),
            Ok(_) => adapter_cmd::collect(
                &embodiment,
                &view,
                samples,
                seed,
                &out,
                !no_frames,
                !no_markers,
            ),
            Err(err) => Err(err),
        },
        Command::Adapter(AdapterCommand::Train {
            collection,
            out,
            max_bins,
            keypoints,
        }) => keypoints
            .source()
            .and_then(|source| adapter_cmd::train(&collection, &out, max_bins as usize, &source)),
        Command::Adapter(AdapterCommand::TrainDetector {
            collection,
            out,
            epochs,
            frames,
            input_px,
            seed,
        }) => {
            #[cfg(feature = "learned-detector")]
            let trained = adapter_cmd::train_detector(
                &collection,
                &out,
                &pa_adapter::keypoint_net::KeypointNetTraining {
                    epochs,
                    max_train_frames: frames,
                    input_px,
                    seed,
                    ..Default::default()
                },
            );
            #[cfg(not(feature = "learned-detector"))]
            let trained = {
                let _ = (collection, out, epochs, frames, input_px, seed);
                Err(anyhow::anyhow!(pa_adapter::source::NEEDS_KEYPOINT_NET))
            };
            trained
        }
        Command::Adapter(AdapterCommand::Eval {
            collection,
            model,
            out,
            frames,
            keypoints,
        }) => keypoints
            .source()
            .and_then(|source| adapter_cmd::eval(&collection, &model, &out, frames, &source)),
        Command::Adapter(AdapterCommand::Export {
            format,
            collection,
            out,
        }) => adapter_cmd::export(format, &collection, &out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
