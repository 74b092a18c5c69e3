//! A LeRobotDataset in its v3.0 layout, from run folders:
//!
//! ```text
//! meta/info.json                     features (dtype, shape, names), fps, counts, paths
//! meta/stats.json                    of every feature: min, max, mean, std, count
//!                                    and the quantiles q01, q10, q50, q90, q99
//!                                    (the camera's per channel, shaped [3, 1, 1])
//! meta/tasks.parquet                 task_index, and the task (the instruction)
//!                                    as the pandas index, as LeRobot writes it
//! meta/episodes/chunk-000/file-000.parquet   one row per episode: length, task,
//!                                    where its rows and its video are, the
//!                                    joints' stats (as in stats.json, less count)
//! data/chunk-000/file-000.parquet    one row per frame: observation.state (measured
//!                                    joints), action (commanded joints), timestamp,
//!                                    frame_index, episode_index, index, task_index
//! videos/observation.images.VIEW/chunk-000/file-NNN.mp4   the camera, an episode a file
//! ```
//!
//! An episode is one run: its executed steps in order, each sampled at the
//! dataset's rate over what the robot did (the measured joints, the joints
//! it was sent at the same instant, the frame its camera filmed then).

use std::path::{Path, PathBuf};

use pa_core::{Image, Trajectory, Video};
use pa_record::files::step;
use pa_record::RunFolder;
use serde_json::{json, Value};

use crate::parquet_table::{write_indexed_table, write_table, Column};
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
    let mut stats = ImageStats::default();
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
            state: numeric_stats(dimensions(&episode.states)),
            action: numeric_stats(dimensions(&episode.actions)),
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
    // As LeRobot writes it (a DataFrame indexed by the task) and reads it
    // (the index is the task).
    write_indexed_table(
        &out.join("meta/tasks.parquet"),
        &[
            ("task_index", Column::I64((0..tasks.len() as i64).collect())),
            ("task", Column::Text(tasks.clone())),
        ],
        "task",
    )?;
    write_json(&out.join("meta/stats.json"), &stats.json(&key, &table))?;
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

/// The quantiles LeRobot keeps of every feature (pi0.5 normalises by the
/// first and last), by the names it gives them.
const QUANTILES: [(&str, f64); 5] = [
    ("q01", 0.01),
    ("q10", 0.10),
    ("q50", 0.50),
    ("q90", 0.90),
    ("q99", 0.99),
];

/// Per dimension: min, max, mean, std and the [`QUANTILES`].
#[derive(Clone, Debug, Default)]
struct NumericStats {
    min: Vec<f64>,
    max: Vec<f64>,
    mean: Vec<f64>,
    std: Vec<f64>,
    /// Per quantile of [`QUANTILES`], per dimension.
    quantiles: Vec<Vec<f64>>,
    count: usize,
}

/// Each dimension of `rows` (a row a frame) as its column of values.
fn dimensions(rows: &[Vec<f32>]) -> Vec<Vec<f64>> {
    let n = rows.first().map_or(0, Vec::len);
    (0..n)
        .map(|d| {
            rows.iter()
                .map(|r| r.get(d).map_or(f64::NAN, |v| f64::from(*v)))
                .collect()
        })
        .collect()
}

/// The statistics of each dimension's values (`dims[d]`, a value a frame).
fn numeric_stats(dims: Vec<Vec<f64>>) -> NumericStats {
    let mut s = NumericStats {
        count: dims.first().map_or(0, Vec::len),
        quantiles: vec![Vec::new(); QUANTILES.len()],
        ..NumericStats::default()
    };
    for mut values in dims {
        let n = values.len().max(1) as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        values.sort_by(f64::total_cmp);
        s.min.push(values.first().copied().unwrap_or(0.0));
        s.max.push(values.last().copied().unwrap_or(0.0));
        s.mean.push(mean);
        s.std.push(var.sqrt());
        for (q, (_, at)) in s.quantiles.iter_mut().zip(QUANTILES) {
            q.push(quantile(values.len(), at, |k| values[k]));
        }
    }
    s
}

/// The `q` quantile of `n` sorted values (`value(k)` the k-th smallest),
/// interpolated between neighbours as numpy's `quantile` does by default.
fn quantile(n: usize, q: f64, value: impl Fn(usize) -> f64) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let at = q * (n - 1) as f64;
    let (lo, hi) = (value(at.floor() as usize), value(at.ceil() as usize));
    (lo + at.fract() * (hi - lo)).clamp(lo, hi)
}

impl NumericStats {
    /// Each per-dimension statistic, by LeRobot's name for it.
    fn named(&self) -> Vec<(&'static str, &[f64])> {
        let mut named = vec![
            ("min", self.min.as_slice()),
            ("max", &self.max),
            ("mean", &self.mean),
            ("std", &self.std),
        ];
        named.extend(
            QUANTILES
                .iter()
                .map(|(n, _)| *n)
                .zip(self.quantiles.iter().map(Vec::as_slice)),
        );
        named
    }

    /// As stats.json holds it: each statistic a list (through `shape`), the
    /// count a list of one.
    fn json(&self, shape: impl Fn(&[f64]) -> Value) -> Value {
        let mut m: serde_json::Map<String, Value> = self
            .named()
            .into_iter()
            .map(|(name, values)| (name.to_string(), shape(values)))
            .collect();
        m.insert("count".into(), json!([self.count]));
        Value::Object(m)
    }
}

/// Whole-dataset image statistics, built as episodes are read (the other
/// features' come from the frame table at the end): per colour channel,
/// how many pixels have each value, over every frame.
struct ImageStats {
    counts: [[u64; 256]; 3],
    frames: usize,
}

impl Default for ImageStats {
    fn default() -> Self {
        Self {
            counts: [[0; 256]; 3],
            frames: 0,
        }
    }
}

impl ImageStats {
    fn add(&mut self, e: &Episode) {
        for f in &e.frames {
            for p in f.rgb.chunks_exact(3) {
                for (counts, v) in self.counts.iter_mut().zip(p) {
                    counts[*v as usize] += 1;
                }
            }
        }
        self.frames += e.frames.len();
    }

    /// Per channel, in 0..1, as LeRobot has them (from every pixel here,
    /// where LeRobot samples frames).
    fn stats(&self) -> NumericStats {
        let mut s = NumericStats {
            count: self.frames,
            quantiles: vec![Vec::new(); QUANTILES.len()],
            ..NumericStats::default()
        };
        let value = |v: usize| v as f64 / 255.0;
        for counts in &self.counts {
            let n: u64 = counts.iter().sum();
            let total = n.max(1) as f64;
            let mean = counts
                .iter()
                .enumerate()
                .map(|(v, c)| value(v) * *c as f64)
                .sum::<f64>()
                / total;
            let var = counts
                .iter()
                .enumerate()
                .map(|(v, c)| (value(v) - mean).powi(2) * *c as f64)
                .sum::<f64>()
                / total;
            // The k-th smallest pixel value.
            let sorted = |k: usize| {
                let mut below = 0u64;
                for (v, c) in counts.iter().enumerate() {
                    below += c;
                    if below > k as u64 {
                        return value(v);
                    }
                }
                1.0
            };
            let present = |v: &usize| counts[*v] > 0;
            s.min.push((0..256).find(present).map_or(0.0, value));
            s.max.push((0..256).rev().find(present).map_or(0.0, value));
            s.mean.push(mean);
            s.std.push(var.sqrt());
            for (q, (_, at)) in s.quantiles.iter_mut().zip(QUANTILES) {
                q.push(quantile(n as usize, at, sorted));
            }
        }
        s
    }

    /// stats.json: every feature's statistics, the camera's per channel
    /// shaped [3, 1, 1] as LeRobot keeps them, the scalars' as lists of one.
    fn json(&self, key: &str, table: &Table) -> Value {
        let plain = |v: &[f64]| json!(v);
        let ints = |v: &[i64]| numeric_stats(vec![v.iter().map(|x| *x as f64).collect()]);
        let index: Vec<i64> = (0..table.rows() as i64).collect();
        let mut stats = serde_json::Map::new();
        stats.insert(
            "observation.state".into(),
            numeric_stats(dimensions(&table.state)).json(plain),
        );
        stats.insert(
            "action".into(),
            numeric_stats(dimensions(&table.action)).json(plain),
        );
        stats.insert(
            key.into(),
            self.stats()
                .json(|v| json!(v.iter().map(|x| json!([[x]])).collect::<Vec<_>>())),
        );
        let timestamps = vec![table.timestamp.iter().map(|t| f64::from(*t)).collect()];
        stats.insert("timestamp".into(), numeric_stats(timestamps).json(plain));
        for (name, values) in [
            ("frame_index", &table.frame_index),
            ("episode_index", &table.episode_index),
            ("index", &index),
            ("task_index", &table.task_index),
        ] {
            stats.insert(name.into(), ints(values).json(plain));
        }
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
        // The joints' statistics, a column each, as LeRobot flattens them.
        let stat_columns: Vec<(String, bool, &str)> =
            [("observation.state", true), ("action", false)]
                .into_iter()
                .flat_map(|(feature, state)| {
                    ["min", "max", "mean", "std"]
                        .into_iter()
                        .chain(QUANTILES.iter().map(|(q, _)| *q))
                        .map(move |stat| (format!("stats/{feature}/{stat}"), state, stat))
                })
                .collect();
        for (name, state, stat) in &stat_columns {
            let pick = |r: &EpisodeRow| {
                let s = if *state { &r.state } else { &r.action };
                s.named()
                    .into_iter()
                    .find(|(n, _)| n == stat)
                    .map_or_else(Vec::new, |(_, v)| v.iter().map(|x| *x as f32).collect())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_sorted_values_as_numpy_does() {
        let s = numeric_stats(vec![vec![4.0, 1.0, 3.0, 2.0, 5.0]]);
        assert_eq!((s.min[0], s.max[0], s.mean[0]), (1.0, 5.0, 3.0));
        // numpy.quantile([1, 2, 3, 4, 5], [.01, .1, .5, .9, .99])
        let q: Vec<f64> = s.quantiles.iter().map(|q| q[0]).collect();
        for (got, want) in q.iter().zip([1.04, 1.4, 3.0, 4.6, 4.96]) {
            assert!((got - want).abs() < 1e-12, "{q:?}");
        }
        assert_eq!(s.count, 5);
    }

    #[test]
    fn image_stats_are_per_channel_in_0_to_1_with_the_quantiles() {
        let mut stats = ImageStats::default();
        let frame = Image {
            width: 2,
            height: 1,
            rgb: vec![0, 255, 51, 255, 255, 51],
        };
        stats.add(&Episode {
            task: "t".into(),
            states: vec![],
            actions: vec![],
            frames: vec![frame],
        });
        let s = stats.stats();
        assert_eq!(s.count, 1);
        assert_eq!((s.min[0], s.max[0], s.mean[0]), (0.0, 1.0, 0.5));
        assert_eq!((s.min[1], s.std[1]), (1.0, 0.0));
        assert!(s.quantiles.iter().all(|q| (q[2] - 0.2).abs() < 1e-12));
        assert!((s.quantiles[2][0] - 0.5).abs() < 1e-12);
        let v = s.json(|v| json!(v.iter().map(|x| json!([[x]])).collect::<Vec<_>>()));
        assert_eq!(v["q99"].as_array().map(Vec::len), Some(3));
        assert_eq!(v["q01"][0], json!([[0.01]]));
        assert_eq!(v["count"], json!([1]));
    }
}
