//! `physical-agent tasks`: the task library as a listing, as JSON, or as a
//! gallery of each task's initial scene.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use pa_sim::render::{render, RenderOptions};
use pa_sim::{Suite, Task};

use crate::registry;

/// What `tasks` shows.
#[derive(Args)]
pub struct TasksArgs {
    /// Print the list as JSON.
    #[arg(long)]
    json: bool,
    /// Write a PNG of each task's initial scene (and an index.html) to DIR.
    #[arg(long, value_name = "DIR")]
    render: Option<PathBuf>,
    /// Seed of the scenes rendered.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The robot whose scenes are rendered and the camera view.
    #[command(flatten)]
    scene: registry::EmbodimentArgs,
}

/// Lists, prints as JSON, or renders the tasks.
pub fn run(args: TasksArgs) -> Result<()> {
    if args.json {
        let infos: Vec<_> = Task::ALL.iter().map(|t| t.info()).collect();
        println!("{}", serde_json::to_string_pretty(&infos)?);
    } else {
        print!("{}", registry::task_listing());
    }
    if let Some(dir) = &args.render {
        let written = render_gallery(dir, &args.scene.embodiment, &args.scene.view, args.seed)?;
        eprintln!("{written} scenes in {}", dir.join("index.html").display());
    }
    Ok(())
}

/// Writes `DIR/<id>.png` for every task and an index page; returns how many.
fn render_gallery(dir: &Path, embodiment: &str, view: &str, seed: u64) -> Result<usize> {
    let e = registry::embodiment(embodiment)?;
    let camera = e.camera_for(view).map_err(anyhow::Error::msg)?.clone();
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut page = String::from(
        "<!doctype html><meta charset=utf-8><title>PhysicalAgent tasks</title>\
         <style>body{font-family:sans-serif;margin:2em}figure{display:inline-block;margin:0 1em 1em 0;width:340px;vertical-align:top}img{width:100%}figcaption{font-size:90%}</style>\
         <h1>Tasks of the embedded world</h1>",
    );
    for suite in Suite::ALL {
        let _ = write!(page, "<h2>{}</h2>", suite.id());
        for task in suite.tasks() {
            let mut world = pa_sim::SimWorld::new(e.clone(), task.initial_scene(&e, seed));
            world.settle(30);
            let scene = world.snapshot();
            let placed = e.place_camera(&camera, &scene.joints);
            let image = render(&e, &scene, &placed, RenderOptions::default());
            let file = format!("{}.png", task.id());
            save_png(&dir.join(&file), &image)?;
            let info = task.info();
            let _ = write!(
                page,
                "<figure><img src=\"{file}\" alt=\"{id}\"><figcaption><b>{short}</b> ({id}): \"{instruction}\". {success}.</figcaption></figure>",
                id = info.id,
                short = info.short,
                instruction = info.instruction,
                success = info.success_condition,
            );
        }
    }
    std::fs::write(dir.join("index.html"), page)?;
    Ok(Task::ALL.len())
}

/// Writes `image` as a PNG file at `path`.
pub(crate) fn save_png(path: &Path, image: &pa_core::Image) -> Result<()> {
    image::save_buffer(
        path,
        &image.rgb,
        image.width,
        image.height,
        image::ExtendedColorType::Rgb8,
    )
    .with_context(|| format!("writing {}", path.display()))
}
