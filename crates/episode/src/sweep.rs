//! Running an experiment's episodes (a grid, or one shard of it) in the
//! embedded world: in parallel, each result written whole as it finishes,
//! so that a stopped run, run again, only runs what is missing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use pa_adapter::source::KeypointSource;
use pa_adapter::AdapterModel;
use pa_core::{Embodiment, VerdictKind};
use pa_eval::experiment::{parse_method, policy_address, EpisodeResult, ExperimentError, Outcome};
use pa_eval::sweep::{episode_path, finished, EpisodeKey, SweepConfig, EPISODES_DIR};
use pa_models::ModelsConfig;
use pa_record::{Ending, Latency, RecordDetail, RunSummary};
use rayon::prelude::*;

use crate::policy::{run_policy_episode, PolicyEpisode};
use crate::{
    run_episode, Episode, EpisodeError, DEFAULT_CRITIC_THRESHOLD, DEFAULT_REGENERATION_ROUNDS,
};

/// What the episodes of one (embodiment, view) cell share.
pub struct Cell {
    /// The embodiment.
    pub embodiment: Embodiment,
    /// The trained adapter.
    pub model: Arc<AdapterModel>,
    /// Where it was read from, for the record.
    pub adapter_path: PathBuf,
    /// Where its keypoints come from.
    pub keypoints: KeypointSource,
}

/// How an experiment's episodes run, beside what they are.
#[derive(Clone, Debug, Default)]
pub struct SweepOptions {
    /// Episodes in flight at once (`None`: one per CPU thread). Episodes
    /// that mostly wait (on hosted models, or a robot in real time) want
    /// more than there are cores.
    pub in_flight: Option<usize>,
    /// How much each run folder keeps.
    pub record: RecordDetail,
    /// The reasoner and world model (the embedded stand-ins by default).
    pub models: ModelsConfig,
}

/// Why an experiment's episodes could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepRunError {
    /// An episode could not run.
    #[error("episode {id}: {source}")]
    Episode {
        /// The episode.
        id: String,
        /// Why.
        source: EpisodeError,
    },
    /// A method name that does not parse.
    #[error(transparent)]
    Method(#[from] ExperimentError),
    /// A task id the simulator does not know.
    #[error("unknown task {0}")]
    UnknownTask(String),
    /// No adapter was prepared for a cell of the grid.
    #[error("no adapter for {0} from the {1} view")]
    NoCell(String, String),
    /// The threads for the episodes in flight could not be started.
    #[error("starting the episodes' threads: {0}")]
    Pool(String),
    /// A result could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What happened.
        source: std::io::Error,
    },
}

/// Runs `keys` of `config` into `out` (run folders under `out/runs/`, one
/// result per episode under `out/episodes/`) as `options` say, calling
/// `progress` as each finishes; episodes already finished there are read,
/// not run. Results in the order of `keys`.
pub fn run_sweep(
    config: &SweepConfig,
    keys: &[EpisodeKey],
    cells: &BTreeMap<(String, String), Cell>,
    out: &Path,
    options: &SweepOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>, SweepRunError> {
    let run = || run_all(config, keys, cells, out, options, progress);
    match options.in_flight {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| SweepRunError::Pool(e.to_string()))?
            .install(run),
        None => run(),
    }
}

fn run_all(
    config: &SweepConfig,
    keys: &[EpisodeKey],
    cells: &BTreeMap<(String, String), Cell>,
    out: &Path,
    options: &SweepOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>, SweepRunError> {
    let done_dir = out.join(EPISODES_DIR);
    std::fs::create_dir_all(&done_dir).map_err(|source| SweepRunError::Io {
        path: done_dir.clone(),
        source,
    })?;
    let latency = Latency {
        world_model_s: config.latency.world_model_s,
        reasoner_s: config.latency.reasoner_s,
        real_time: config.latency.real_time,
    };
    keys.par_iter()
        .map(|key| {
            if let Some(r) = finished(out, key) {
                progress();
                return Ok(r);
            }
            let r = run_one(config, key, cells, out, latency, options)?;
            // Written last and whole: a stopped run resumes from here.
            let done = episode_path(out, key);
            let tmp = done.with_extension("partial");
            let io = |source| SweepRunError::Io {
                path: done.clone(),
                source,
            };
            let json = serde_json::to_string_pretty(&r).map_err(|e| io(e.into()))?;
            std::fs::write(&tmp, json).map_err(io)?;
            std::fs::rename(&tmp, &done).map_err(io)?;
            progress();
            Ok(r)
        })
        .collect()
}

fn run_one(
    config: &SweepConfig,
    key: &EpisodeKey,
    cells: &BTreeMap<(String, String), Cell>,
    out: &Path,
    latency: Latency,
    options: &SweepOptions,
) -> Result<EpisodeResult, SweepRunError> {
    let task = pa_sim::Task::find(&key.task)
        .ok_or_else(|| SweepRunError::UnknownTask(key.task.clone()))?;
    let cell = cells
        .get(&(key.embodiment.clone(), key.view.clone()))
        .ok_or_else(|| SweepRunError::NoCell(key.embodiment.clone(), key.view.clone()))?;
    let m = parse_method(&key.method)?;
    let failed = |source| SweepRunError::Episode {
        id: key.id(),
        source,
    };
    // A policy's address is no folder name; the agent's methods keep theirs.
    let method_folder = if m.policy {
        pa_record::slug(&key.method)
    } else {
        key.method.clone()
    };
    let runs = out
        .join("runs")
        .join(method_folder)
        .join(&key.embodiment)
        .join(&key.view);
    if let Some(address) = policy_address(&key.method).filter(|_| m.policy) {
        let episode = PolicyEpisode::new(task, key.seed, &key.view, address, options.record)
            .map_err(failed)?;
        let (summary, dir) =
            run_policy_episode(&episode, &cell.embodiment, &runs).map_err(failed)?;
        return Ok(result_of(key, summary, dir));
    }
    let episode = Episode {
        task,
        requested: task.id().into(),
        seed: key.seed,
        noise: m.noise.unwrap_or(config.noise),
        max_attempts: m.max_attempts,
        speed_scale: 1.0,
        view: key.view.clone(),
        adapter_path: cell.adapter_path.clone(),
        models: options.models.clone(),
        cancel: Default::default(),
        candidates: m.candidates,
        rehearse: m.rehearse,
        critic: m.critic,
        critic_threshold: DEFAULT_CRITIC_THRESHOLD,
        regeneration_rounds: DEFAULT_REGENERATION_ROUNDS,
        generate_ahead: m.ahead,
        latency,
        robot: Default::default(),
        keypoints: cell.keypoints.clone(),
        record: options.record,
        refine_joints: false,
    };
    let (summary, dir) = run_episode(
        &episode,
        &cell.embodiment,
        (*cell.model).clone(),
        &runs,
        None,
    )
    .map_err(failed)?;
    Ok(result_of(key, summary, dir))
}

/// The experiment's line for an episode's run.
fn result_of(key: &EpisodeKey, s: RunSummary, run_dir: PathBuf) -> EpisodeResult {
    let outcome = match (&s.ending, &s.error) {
        (Ending::Error, error) => Outcome::Error {
            kind: match (s.error_stage, s.robot_failure) {
                (_, Some(robot)) => format!("robot ({})", robot_failure_name(robot)),
                (Some(stage), None) => stage.as_str().to_string(),
                (None, None) => "unknown".into(),
            },
            message: error.clone().unwrap_or_default(),
        },
        _ if s.success => Outcome::Success,
        _ => Outcome::Failure,
    };
    EpisodeResult {
        outcome: Some(outcome),
        method: key.method.clone(),
        task: s.task,
        embodiment: s.embodiment,
        view: key.view.clone(),
        seed: key.seed,
        success: s.success,
        attempts: s.attempts,
        first_attempt_success: s.first_attempt_success,
        executions: s.executions,
        wasted_executions: s
            .history
            .iter()
            .filter(|h| h.executed && h.verdict != VerdictKind::Continue)
            .count(),
        ahead_dropped: s.ahead_dropped,
        videos_generated: s.videos_generated,
        wall_time_s: s.wall_time_s,
        run_dir,
    }
}

/// A robot failure's name as `summary.json` writes it (`stalled`).
fn robot_failure_name(kind: pa_core::RobotFailure) -> String {
    serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_else(|| format!("{kind:?}"))
}
