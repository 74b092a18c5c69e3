//! A LeRobotDataset in its v3.0 layout, from run folders:
//!
//! ```text
//! meta/info.json                     features (dtype, shape, names), fps, counts, paths
//! meta/stats.json                    min, max, mean, std and count of every feature
//! meta/tasks.parquet                 task_index, task (the instruction)
//! meta/episodes/chunk-000/file-000.parquet   one row per episode: length, task,
//!                                    where its rows and its video are, its stats
//! data/chunk-000/file-000.parquet    one row per frame: observation.state (measured
//!                                    joints), action (commanded joints), timestamp,
//!                                    frame_index, episode_index, index, task_index
//! videos/observation.images.VIEW/chunk-000/file-NNN.mp4   the camera, an episode a file
//! ```
//!
//! An episode is one run: its executed steps in order, each sampled at the
//! dataset's rate over what the robot did (the measured joints, the joints
//! it was sent at the same instant, the frame its camera filmed then).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use pa_core::{Image, Trajectory, Video};
use pa_record::files::step;
use pa_record::RunFolder;
use serde_json::{json, Value};

use crate::parquet_table::{write_table, Column};
use crate::DatasetError;

/// The layout version written.
pub const CODEBASE_VERSION: &str = "v3.0";
/// Episodes per chunk folder.
pub const CHUNKS_SIZE: usize = 1000;

/// What to export.
#[derive(Clone, Debug, Default)]
pub struct ExportSettings {
    /// Frames per second of the dataset (at most the filmed rate; by default
    /// the filmed rate).
    pub fps: Option<f64>,
    /// Only runs whose task succeeded.
    pub successful_only: bool,
}

/// What was exported, and what was left out and why.
#[derive(Clone, Debug, Default)]
pub struct ExportSummary {
    /// Episodes written.
    pub episodes: usize,
    /// Frames written, over all episodes.
    pub frames: usize,
    /// The dataset's rate.
    pub fps: f64,
    /// Runs left out, with the reason.
    pub skipped: Vec<(PathBuf, String)>,
}

/// One episode's frames, sampled.
struct Episode {
    task: String,
    states: Vec<Vec<f32>>,
    actions: Vec<Vec<f32>>,
    frames: Vec<Image>,
}

/// What every episode of one dataset shares.
#[derive(Clone, Debug, PartialEq)]
struct Shape {
    robot: String,
    joints: Vec<String>,
    view: String,
    size_px: (u32, u32),
}

/// Every run folder under `inputs` (a run folder itself, or an experiment
/// or runs folder holding them), in path order.
pub fn run_folders(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, DatasetError> {
    fn walk(dir: &Path, found: &mut Vec<PathBuf>) -> Result<(), DatasetError> {
        if dir.join("config.json").is_file() && dir.join("summary.json").is_file() {
            found.push(dir.to_path_buf());
            return Ok(());
        }
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| DatasetError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        entries.sort();
        for e in entries {
            walk(&e, found)?;
        }
        Ok(())
    }
    let mut found = Vec::new();
    for input in inputs {
        if !input.is_dir() {
            return Err(DatasetError::Refused(format!(
                "{} is not a folder (give run or experiment folders)",
                input.display()
            )));
        }
        walk(input, &mut found)?;
    }
    Ok(found)
}

/// Writes the runs under `inputs` into the new dataset folder `out`.
pub fn export(
    inputs: &[PathBuf],
    out: &Path,
    settings: &ExportSettings,
) -> Result<ExportSummary, DatasetError> {
    if out.join("meta").exists() {
        return Err(DatasetError::Refused(format!(
            "{} already holds a dataset: export into a new folder",
            out.display()
        )));
    }
    let runs = run_folders(inputs)?;
    if runs.is_empty() {
        return Err(DatasetError::Refused(
            "no run folders found in what was given".into(),
        ));
    }
    let mut summary = ExportSummary::default();
    let mut shape: Option<Shape> = None;
    let mut fps: Option<f64> = settings.fps;
    if let Some(f) = fps {
        if !(f > 0.0 && f.is_finite()) {
            return Err(DatasetError::Refused(format!(
                "--fps must be a positive number, got {f}"
            )));
        }
    }
    let mut table = Table::default();
    let mut tasks: Vec<String> = Vec::new();
    let mut episodes_meta = EpisodesMeta::default();
    let mut stats = Stats::default();
    for dir in &runs {
        let mut episode = match read_episode(dir, settings, &mut fps, &mut shape) {
            Ok(Some(e)) => e,
            Ok(None) => continue,
            Err(Skip(why)) => {
                summary.skipped.push((dir.clone(), why));
                continue;
            }
        };
        let (Some(fps), Some(shape)) = (fps, shape.as_ref()) else {
            return Err(DatasetError::Internal(
                "an episode without a rate or shape".into(),
            ));
        };
        let index = summary.episodes;
        let task_index = match tasks.iter().position(|t| *t == episode.task) {
            Some(i) => i,
            None => {
                tasks.push(episode.task.clone());
                tasks.len() - 1
            }
        };
        let key = video_key(&shape.view);
        let video_path = out.join(video_file(&key, index));
        if let Some(dir) = video_path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| DatasetError::io(dir, e))?;
        }
        let length = episode.states.len();
        stats.add(&episode);
        pa_video::write_mp4(
            &Video {
                frames: std::mem::take(&mut episode.frames),
                fps,
            },
            &video_path,
        )
        .map_err(|e| DatasetError::Video {
            path: video_path.clone(),
            message: e.to_string(),
        })?;
        let from_index = table.rows();
        table.push(&episode, index, task_index, fps);
        episodes_meta.push(EpisodeRow {
            index,
            task: episode.task.clone(),
            length,
            from_index,
            to_index: table.rows(),
            duration_s: length as f64 / fps,
            state: numeric_stats(&episode.states),
            action: numeric_stats(&episode.actions),
        });
        summary.episodes += 1;
        summary.frames += length;
    }
    let (Some(fps), Some(shape)) = (fps, shape) else {
        let reasons: Vec<String> = summary
            .skipped
            .iter()
            .take(3)
            .map(|(d, why)| format!("{}: {why}", d.display()))
            .collect();
        return Err(DatasetError::Refused(format!(
            "none of the {} runs could be exported ({})",
            runs.len(),
            if reasons.is_empty() {
                "none is left after --successful-only".to_string()
            } else {
                reasons.join("; ")
            }
        )));
    };
    summary.fps = fps;
    let key = video_key(&shape.view);
    for chunk in 0..summary.episodes.div_ceil(CHUNKS_SIZE) {
        table.write(out, chunk)?;
    }
    episodes_meta.write(out, &key)?;
    write_table(
        &out.join("meta/tasks.parquet"),
        &[
            ("task_index", Column::I64((0..tasks.len() as i64).collect())),
            ("task", Column::Text(tasks.clone())),
        ],
    )?;
    write_json(
        &out.join("meta/stats.json"),
        &stats.json(&key, &table, summary.frames),
    )?;
    write_json(
        &out.join("meta/info.json"),
        &info(&shape, &key, fps, &summary, tasks.len()),
    )?;
    Ok(summary)
}

/// Why a run is left out.
struct Skip(String);

impl From<pa_record::RecordError> for Skip {
    fn from(e: pa_record::RecordError) -> Self {
        Skip(e.to_string())
    }
}

/// One run as an episode: `None` when `--successful-only` leaves it out.
fn read_episode(
    dir: &Path,
    settings: &ExportSettings,
    fps: &mut Option<f64>,
    shape: &mut Option<Shape>,
) -> Result<Option<Episode>, Skip> {
    let run = RunFolder::open(dir)?;
    let (Some(config), Some(summary)) = (run.config(), run.summary()) else {
        return Err(Skip("the run did not finish (no summary)".into()));
    };
    if settings.successful_only && !summary.success {
        return Ok(None);
    }
    let mut episode = Episode {
        task: config.instruction.clone(),
        states: Vec::new(),
        actions: Vec::new(),
        frames: Vec::new(),
    };
    let mut size_px = None;
    for h in summary.history.iter().filter(|h| h.executed) {
        let step = run.step(&h.folder);
        let executed = step
            .executed()?
            .ok_or_else(|| Skip(format!("{}: no {}", h.folder, step::EXECUTED)))?
            .executed;
        let commanded = step
            .trajectory()?
            .ok_or_else(|| Skip(format!("{}: no {}", h.folder, step::TRAJECTORY)))?
            .conditioned;
        let film_path = step.file(step::EXECUTED_VIDEO);
        if !film_path.exists() {
            return Err(Skip(format!(
                "{}: no {} (the camera during execution is kept by a full record of the simulated robot: run with --record full)",
                h.folder,
                step::EXECUTED_VIDEO
            )));
        }
        let film = pa_video::read_mp4(&film_path)
            .map_err(|e| Skip(format!("{}: {e}", film_path.display())))?;
        let rate = *fps.get_or_insert(film.fps);
        if rate > film.fps + 1e-9 {
            return Err(Skip(format!(
                "filmed at {} fps, fewer than the {rate} asked for",
                film.fps
            )));
        }
        let first = film
            .frames
            .first()
            .ok_or_else(|| Skip(format!("{}: the video has no frames", film_path.display())))?;
        size_px = Some((first.width, first.height));
        sample_step(&mut episode, &executed, &commanded, &film, rate);
    }
    if episode.states.is_empty() {
        return Err(Skip("nothing was executed".into()));
    }
    let this = Shape {
        robot: config.embodiment.clone(),
        joints: config.joints.clone(),
        view: config.view.clone(),
        size_px: size_px.unwrap_or((0, 0)),
    };
    match shape {
        Some(s) if *s != this => Err(Skip(format!(
            "another robot, view or camera size ({} from {}, {}x{}) than the dataset's first run ({} from {}, {}x{})",
            this.robot, this.view, this.size_px.0, this.size_px.1, s.robot, s.view, s.size_px.0, s.size_px.1
        ))),
        Some(_) => Ok(Some(episode)),
        None => {
            *shape = Some(this);
            Ok(Some(episode))
        }
    }
}

/// Appends one executed step at `fps`: the measured and the commanded
/// joints at each instant, and the frame filmed then.
fn sample_step(
    e: &mut Episode,
    executed: &Trajectory,
    commanded: &Trajectory,
    film: &Video,
    fps: f64,
) {
    let t0_commanded = commanded.times_s.first().copied().unwrap_or(0.0);
    let t0_executed = executed.times_s.first().copied().unwrap_or(0.0);
    let count = (executed.duration_s() * fps + 1e-9).floor() as usize + 1;
    let last_frame = film.frames.len() - 1;
    for i in 0..count {
        let t = i as f64 / fps;
        let f32s = |v: Vec<f64>| v.into_iter().map(|x| x as f32).collect::<Vec<f32>>();
        e.states.push(f32s(executed.sample(t0_executed + t)));
        e.actions.push(f32s(commanded.sample(t0_commanded + t)));
        let frame = ((t * film.fps).round() as usize).min(last_frame);
        e.frames.push(film.frames[frame].clone());
    }
}

/// `observation.images.<view>`, the view's name in LeRobot's style.
fn video_key(view: &str) -> String {
    format!("observation.images.{}", view.replace(['-', ' '], "_"))
}

fn chunk_of(episode: usize) -> (usize, usize) {
    (episode / CHUNKS_SIZE, episode % CHUNKS_SIZE)
}

fn video_file(key: &str, episode: usize) -> String {
    let (chunk, file) = chunk_of(episode);
    format!("videos/{key}/chunk-{chunk:03}/file-{file:03}.mp4")
}

fn write_json(path: &Path, value: &Value) -> Result<(), DatasetError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| DatasetError::io(dir, e))?;
    }
    let text =
        serde_json::to_string_pretty(value).map_err(|e| DatasetError::Internal(e.to_string()))?;
    std::fs::write(path, text).map_err(|e| DatasetError::io(path, e))
}

/// The frame rows of every episode, by chunk.
#[derive(Default)]
struct Table {
    state: Vec<Vec<f32>>,
    action: Vec<Vec<f32>>,
    timestamp: Vec<f32>,
    frame_index: Vec<i64>,
    episode_index: Vec<i64>,
    task_index: Vec<i64>,
}

impl Table {
    fn rows(&self) -> usize {
        self.timestamp.len()
    }

    fn push(&mut self, e: &Episode, episode: usize, task: usize, fps: f64) {
        for (k, (s, a)) in e.states.iter().zip(&e.actions).enumerate() {
            self.state.push(s.clone());
            self.action.push(a.clone());
            self.timestamp.push((k as f64 / fps) as f32);
            self.frame_index.push(k as i64);
            self.episode_index.push(episode as i64);
            self.task_index.push(task as i64);
        }
    }

    /// Writes the rows of chunk `chunk`'s episodes.
    fn write(&self, out: &Path, chunk: usize) -> Result<(), DatasetError> {
        let rows: Vec<usize> = (0..self.rows())
            .filter(|r| self.episode_index[*r] as usize / CHUNKS_SIZE == chunk)
            .collect();
        let pick = |v: &Vec<Vec<f32>>| rows.iter().map(|r| v[*r].clone()).collect();
        let ints = |v: &Vec<i64>| rows.iter().map(|r| v[*r]).collect();
        write_table(
            &out.join(format!("data/chunk-{chunk:03}/file-000.parquet")),
            &[
                ("observation.state", Column::F32List(pick(&self.state))),
                ("action", Column::F32List(pick(&self.action))),
                (
                    "timestamp",
                    Column::F32(rows.iter().map(|r| self.timestamp[*r]).collect()),
                ),
                ("frame_index", Column::I64(ints(&self.frame_index))),
                ("episode_index", Column::I64(ints(&self.episode_index))),
                (
                    "index",
                    Column::I64(rows.iter().map(|r| *r as i64).collect()),
                ),
                ("task_index", Column::I64(ints(&self.task_index))),
            ],
        )
    }
}

/// Per dimension: min, max, mean, std.
#[derive(Clone, Debug, Default)]
struct NumericStats {
    min: Vec<f32>,
    max: Vec<f32>,
    mean: Vec<f32>,
    std: Vec<f32>,
    count: usize,
}

fn numeric_stats(rows: &[Vec<f32>]) -> NumericStats {
    let n = rows.first().map_or(0, Vec::len);
    let count = rows.len();
    let mut s = NumericStats {
        min: vec![f32::INFINITY; n],
        max: vec![f32::NEG_INFINITY; n],
        mean: vec![0.0; n],
        std: vec![0.0; n],
        count,
    };
    for d in 0..n {
        let values = rows.iter().map(|r| r[d] as f64);
        let mean = values.clone().sum::<f64>() / count.max(1) as f64;
        let var = values.clone().map(|v| (v - mean).powi(2)).sum::<f64>() / count.max(1) as f64;
        s.mean[d] = mean as f32;
        s.std[d] = var.sqrt() as f32;
        for v in values {
            s.min[d] = s.min[d].min(v as f32);
            s.max[d] = s.max[d].max(v as f32);
        }
    }
    s
}

impl NumericStats {
    fn json(&self) -> Value {
        json!({"min": self.min, "max": self.max, "mean": self.mean, "std": self.std, "count": [self.count]})
    }
}

/// Whole-dataset image statistics, built as episodes are read (the joints'
/// come from the frame table at the end).
#[derive(Default)]
struct Stats {
    /// Per channel, over every pixel, in 0..1.
    pixels: [ChannelStats; 3],
    pixel_count: f64,
}

/// One colour channel's running sums.
#[derive(Clone, Copy, Debug)]
struct ChannelStats {
    sum: f64,
    sum_of_squares: f64,
    min: f64,
    max: f64,
}

impl Default for ChannelStats {
    fn default() -> Self {
        Self {
            sum: 0.0,
            sum_of_squares: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Stats {
    fn add(&mut self, e: &Episode) {
        for f in &e.frames {
            for p in f.rgb.chunks_exact(3) {
                for (c, v) in p.iter().enumerate() {
                    let x = *v as f64 / 255.0;
                    let s = &mut self.pixels[c];
                    s.sum += x;
                    s.sum_of_squares += x * x;
                    s.min = s.min.min(x);
                    s.max = s.max.max(x);
                }
            }
            self.pixel_count += (f.rgb.len() / 3) as f64;
        }
    }

    fn json(&self, key: &str, table: &Table, frames: usize) -> Value {
        let n = self.pixel_count.max(1.0);
        // LeRobot keeps image statistics per channel, shaped [3, 1, 1].
        let channel = |f: &dyn Fn(&ChannelStats) -> f64| -> Value {
            json!(self
                .pixels
                .iter()
                .map(|s| json!([[f(s)]]))
                .collect::<Vec<_>>())
        };
        let index_stats = |max: f64| json!({"min": [0], "max": [max], "mean": [max / 2.0], "std": [0.0], "count": [frames]});
        let mut stats = serde_json::Map::new();
        stats.insert(
            "observation.state".into(),
            numeric_stats(&table.state).json(),
        );
        stats.insert("action".into(), numeric_stats(&table.action).json());
        stats.insert(
            key.into(),
            json!({
                "min": channel(&|s| s.min),
                "max": channel(&|s| s.max),
                "mean": channel(&|s| s.sum / n),
                "std": channel(&|s| (s.sum_of_squares / n - (s.sum / n).powi(2)).max(0.0).sqrt()),
                "count": [frames],
            }),
        );
        stats.insert("index".into(), index_stats(frames.saturating_sub(1) as f64));
        Value::Object(stats)
    }
}

/// One row of the episodes table.
struct EpisodeRow {
    index: usize,
    task: String,
    length: usize,
    from_index: usize,
    to_index: usize,
    duration_s: f64,
    state: NumericStats,
    action: NumericStats,
}

#[derive(Default)]
struct EpisodesMeta {
    rows: Vec<EpisodeRow>,
}

impl EpisodesMeta {
    fn push(&mut self, row: EpisodeRow) {
        self.rows.push(row);
    }

    fn write(&self, out: &Path, key: &str) -> Result<(), DatasetError> {
        let rows = &self.rows;
        let ints = |f: &dyn Fn(&EpisodeRow) -> usize| {
            Column::I64(rows.iter().map(|r| f(r) as i64).collect())
        };
        let floats = |f: &dyn Fn(&EpisodeRow) -> f64| Column::F64(rows.iter().map(f).collect());
        let lists =
            |f: &dyn Fn(&EpisodeRow) -> Vec<f32>| Column::F32List(rows.iter().map(f).collect());
        let names: Vec<String> = [
            "chunk_index",
            "file_index",
            "from_timestamp",
            "to_timestamp",
        ]
        .iter()
        .map(|n| format!("videos/{key}/{n}"))
        .collect();
        let mut columns: Vec<(&str, Column)> = vec![
            ("episode_index", ints(&|r| r.index)),
            (
                "tasks",
                Column::TextList(rows.iter().map(|r| vec![r.task.clone()]).collect()),
            ),
            ("length", ints(&|r| r.length)),
            ("data/chunk_index", ints(&|r| chunk_of(r.index).0)),
            ("data/file_index", ints(&|_| 0)),
            ("dataset_from_index", ints(&|r| r.from_index)),
            ("dataset_to_index", ints(&|r| r.to_index)),
            (&names[0], ints(&|r| chunk_of(r.index).0)),
            (&names[1], ints(&|r| chunk_of(r.index).1)),
            // Each episode has a video file of its own, so it starts at 0.
            (&names[2], floats(&|_| 0.0)),
            (&names[3], floats(&|r| r.duration_s)),
            ("meta/episodes/chunk_index", ints(&|_| 0)),
            ("meta/episodes/file_index", ints(&|_| 0)),
        ];
        let stat_names: BTreeMap<&str, (&str, &str)> = BTreeMap::from([
            ("stats/observation.state/min", ("state", "min")),
            ("stats/observation.state/max", ("state", "max")),
            ("stats/observation.state/mean", ("state", "mean")),
            ("stats/observation.state/std", ("state", "std")),
            ("stats/action/min", ("action", "min")),
            ("stats/action/max", ("action", "max")),
            ("stats/action/mean", ("action", "mean")),
            ("stats/action/std", ("action", "std")),
        ]);
        for (name, (which, stat)) in &stat_names {
            let pick = |r: &EpisodeRow| {
                let s = if *which == "state" {
                    &r.state
                } else {
                    &r.action
                };
                match *stat {
                    "min" => s.min.clone(),
                    "max" => s.max.clone(),
                    "mean" => s.mean.clone(),
                    _ => s.std.clone(),
                }
            };
            columns.push((name, lists(&pick)));
        }
        write_table(
            &out.join("meta/episodes/chunk-000/file-000.parquet"),
            &columns,
        )
    }
}

/// A rate as LeRobot writes it: a whole number where it is one.
fn rate(fps: f64) -> Value {
    if fps.fract() == 0.0 && fps < u32::MAX as f64 {
        json!(fps as u64)
    } else {
        json!(fps)
    }
}

fn info(shape: &Shape, key: &str, fps: f64, summary: &ExportSummary, tasks: usize) -> Value {
    let (w, h) = shape.size_px;
    let scalar = |dtype: &str| json!({"dtype": dtype, "shape": [1], "names": null});
    let mut features = serde_json::Map::new();
    features.insert(
        "observation.state".into(),
        json!({"dtype": "float32", "shape": [shape.joints.len()], "names": shape.joints}),
    );
    features.insert(
        "action".into(),
        json!({"dtype": "float32", "shape": [shape.joints.len()], "names": shape.joints}),
    );
    features.insert(
        key.into(),
        json!({
            "dtype": "video",
            "shape": [h, w, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": h,
                "video.width": w,
                "video.codec": "h264",
                "video.pix_fmt": "yuv420p",
                "video.is_depth_map": false,
                "video.fps": rate(fps),
                "video.channels": 3,
                "has_audio": false,
            },
        }),
    );
    features.insert("timestamp".into(), scalar("float32"));
    for name in ["frame_index", "episode_index", "index", "task_index"] {
        features.insert(name.into(), scalar("int64"));
    }
    json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": shape.robot,
        "total_episodes": summary.episodes,
        "total_frames": summary.frames,
        "total_tasks": tasks,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500,
        "fps": rate(fps),
        "splits": {"train": format!("0:{}", summary.episodes)},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
        "features": features,
    })
}
