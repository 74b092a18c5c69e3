//! Reading a run folder back through its types. A file that is missing
//! reads as `None` (a run a crash ended has only some of them); a file that
//! is there but does not parse is an error naming it.

use std::path::{Path, PathBuf};

use pa_core::{ExecutionReport, Plan, Verdict, VerificationReport};
use serde::de::DeserializeOwned;

use crate::files::{self, step, Keypoints, ModelCallLine, RunConfig, RunSummary, StepTrajectory};
use crate::{RecordError, FORMAT_VERSION};

/// A run folder opened for reading.
#[derive(Clone, Debug)]
pub struct RunFolder {
    dir: PathBuf,
    config: Option<RunConfig>,
    summary: Option<RunSummary>,
}

/// One step's folder inside a run folder.
#[derive(Clone, Debug)]
pub struct StepFolder {
    /// Its path relative to the run folder (`attempt_01/step_01_grasp`).
    pub folder: String,
    dir: PathBuf,
}

/// Reads `path` as `T`: `None` when it does not exist.
fn read<T: DeserializeOwned>(path: &Path) -> Result<Option<T>, RecordError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(RecordError::Broken {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
        }
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| RecordError::Broken {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

impl RunFolder {
    /// Opens `dir`: it must hold `config.json` or `summary.json`, each
    /// readable, in a format this build knows.
    pub fn open(dir: &Path) -> Result<Self, RecordError> {
        if !dir.is_dir() {
            return Err(RecordError::NotARun(dir.to_path_buf()));
        }
        let config_path = dir.join(files::CONFIG_FILE);
        // The version is checked before the fields, so a newer layout is
        // reported as newer rather than as broken.
        if let Some(raw) = read::<serde_json::Value>(&config_path)? {
            let found = raw
                .get("format_version")
                .and_then(serde_json::Value::as_u64)
                .unwrap_or(1);
            if found > u64::from(FORMAT_VERSION) {
                return Err(RecordError::TooNew {
                    path: config_path,
                    found: found.min(u64::from(u32::MAX)) as u32,
                });
            }
        }
        let config: Option<RunConfig> = read(&config_path)?;
        let summary: Option<RunSummary> = read(&dir.join(files::SUMMARY_FILE))?;
        if config.is_none() && summary.is_none() {
            return Err(RecordError::NotARun(dir.to_path_buf()));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            config,
            summary,
        })
    }

    /// The folder's path.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Its settings (absent only in a folder a crash cut very short).
    pub fn config(&self) -> Option<&RunConfig> {
        self.config.as_ref()
    }

    /// Its outcome (absent while a run is going, or after a crash).
    pub fn summary(&self) -> Option<&RunSummary> {
        self.summary.as_ref()
    }

    /// Every plan made, in order (`plans/`, or the one `plan.json` of an
    /// older folder).
    pub fn plans(&self) -> Result<Vec<Plan>, RecordError> {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(self.dir.join(files::PLANS_DIR))
            .map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        paths.sort();
        if paths.is_empty() {
            paths.push(self.dir.join(files::PLAN_FILE));
        }
        let mut plans = Vec::new();
        for p in paths {
            plans.extend(read(&p)?);
        }
        Ok(plans)
    }

    /// The model calls, in the order they were made. A line a crash cut
    /// short is skipped.
    pub fn model_calls(&self) -> Vec<ModelCallLine> {
        std::fs::read_to_string(self.dir.join(files::MODEL_CALLS_FILE))
            .map(|t| {
                t.lines()
                    .filter_map(|l| serde_json::from_str(l).ok())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The folder of a step named in the summary.
    pub fn step(&self, folder: &str) -> StepFolder {
        StepFolder {
            folder: folder.to_string(),
            dir: self.dir.join(folder),
        }
    }

    /// Every step folder on disk, in order (for a run with no summary).
    pub fn step_folders(&self) -> Vec<StepFolder> {
        let mut found = Vec::new();
        for attempt in sorted_dirs(&self.dir, "attempt_") {
            for step in sorted_dirs(&attempt, "step_") {
                let folder = step
                    .strip_prefix(&self.dir)
                    .unwrap_or(&step)
                    .to_string_lossy()
                    .to_string();
                found.push(StepFolder { folder, dir: step });
            }
        }
        found
    }
}

impl StepFolder {
    /// The step folder's path.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The attempt number in its path (`attempt_03/...` is 3).
    pub fn attempt(&self) -> usize {
        self.folder
            .split('/')
            .next()
            .and_then(|a| a.strip_prefix("attempt_")?.parse().ok())
            .unwrap_or(0)
    }

    /// The step folder's own name (`step_01_grasp`).
    pub fn name(&self) -> String {
        self.dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default()
    }

    /// The monitor's verdict.
    pub fn verdict(&self) -> Result<Option<Verdict>, RecordError> {
        read(&self.dir.join(step::VERDICT))
    }

    /// The trajectories read from the video.
    pub fn trajectory(&self) -> Result<Option<StepTrajectory>, RecordError> {
        read(&self.dir.join(step::TRAJECTORY))
    }

    /// The verifier's report.
    pub fn verifier(&self) -> Result<Option<VerificationReport>, RecordError> {
        read(&self.dir.join(step::VERIFIER))
    }

    /// What was executed.
    pub fn executed(&self) -> Result<Option<ExecutionReport>, RecordError> {
        read(&self.dir.join(step::EXECUTED))
    }

    /// The keypoints detected in the video.
    pub fn keypoints(&self) -> Result<Option<Keypoints>, RecordError> {
        read(&self.dir.join(step::KEYPOINTS))
    }

    /// The robot's own camera frames' stamps (none for the simulator).
    pub fn cameras(&self) -> Result<Vec<crate::files::CameraShot>, RecordError> {
        Ok(read(&self.dir.join(step::CAMERAS))?.unwrap_or_default())
    }

    /// The video prompt.
    pub fn prompt(&self) -> Option<String> {
        std::fs::read_to_string(self.dir.join(step::PROMPT)).ok()
    }

    /// The path of one of the step's files (`files::step::VIDEO`, ...).
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

fn sorted_dirs(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_dir()
                        && p.file_name()
                            .is_some_and(|n| n.to_string_lossy().starts_with(prefix))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ending, RecordDetail, RunRecord};

    fn config() -> RunConfig {
        serde_json::from_value(serde_json::json!({
            "task": "pick_cube", "instruction": "pick the cube", "seed": 3,
            "max_attempts": 2, "speed_scale": 1.0, "embodiment": "ur3-bimanual",
            "view": "third-person", "reasoner": "oracle", "world_model": "imagination",
            "robot": "simulated"
        }))
        .unwrap()
    }

    #[test]
    fn a_folder_reads_back_what_was_written_with_its_version() {
        let root = tempfile::tempdir().unwrap();
        let r = RunRecord::create(root.path(), "pick").unwrap();
        r.write_config(&config()).unwrap();
        let summary = RunSummary {
            task: "pick_cube".into(),
            instruction: "pick the cube".into(),
            embodiment: "ur3-bimanual".into(),
            seed: 3,
            success: true,
            attempts: 1,
            first_attempt_success: true,
            executions: 1,
            ending: Ending::PlanCompleted,
            error: None,
            error_stage: None,
            robot_failure: None,
            history: Vec::new(),
            wall_time_s: 1.5,
            ahead_dropped: 0,
            videos_generated: 1,
        };
        r.write_summary(&summary).unwrap();
        let f = RunFolder::open(r.dir()).unwrap();
        assert_eq!(f.config().unwrap().format_version, FORMAT_VERSION);
        assert_eq!(f.config().unwrap().seed, 3);
        assert_eq!(f.summary(), Some(&summary));
        assert!(f.plans().unwrap().is_empty());
    }

    #[test]
    fn runs_started_at_once_each_get_a_folder_of_their_own() {
        // 32 runs of one task in the same second: check-then-create gave
        // two of them one folder, with both journals in it.
        let root = tempfile::tempdir().unwrap();
        let start = std::sync::Barrier::new(32);
        let dirs: Vec<std::path::PathBuf> = std::thread::scope(|s| {
            let runs: Vec<_> = (0..32u64)
                .map(|seed| {
                    let (root, start) = (root.path(), &start);
                    s.spawn(move || {
                        start.wait();
                        let mut r = RunRecord::create(root, "pick the cube").unwrap();
                        let mut c = config();
                        c.seed = seed;
                        r.write_config(&c).unwrap();
                        r.event("run_started", serde_json::json!({"seed": seed}))
                            .unwrap();
                        r.dir().to_path_buf()
                    })
                })
                .collect();
            runs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let distinct: std::collections::BTreeSet<_> = dirs.iter().collect();
        assert_eq!(distinct.len(), 32);
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 32);
        for (seed, dir) in dirs.iter().enumerate() {
            let f = RunFolder::open(dir).unwrap();
            assert_eq!(f.config().unwrap().seed, seed as u64, "{}", dir.display());
            let journal = std::fs::read_to_string(dir.join(files::JOURNAL_FILE)).unwrap();
            assert_eq!(journal.lines().count(), 1, "{}", dir.display());
        }
    }

    #[test]
    fn a_minimal_record_keeps_no_videos_and_says_so() {
        let root = tempfile::tempdir().unwrap();
        let r = RunRecord::create(root.path(), "pick")
            .unwrap()
            .with_detail(RecordDetail::Minimal);
        assert!(!r.keeps_videos());
        r.write_config(&config()).unwrap();
        let frame = pa_core::Image::filled(8, 8, [0, 0, 0]);
        let video = pa_core::Video {
            frames: vec![frame.clone(), frame],
            fps: 8.0,
        };
        r.write_video("step_01/video.mp4", &video).unwrap();
        r.write_keypoints("step_01", &vec![vec![Some([1.0, 2.0])]; 2])
            .unwrap();
        assert!(!r.dir().join("step_01/video.mp4").exists());
        assert!(r.dir().join("step_01/keypoints.json").exists());
        let f = RunFolder::open(r.dir()).unwrap();
        assert_eq!(f.config().unwrap().record, RecordDetail::Minimal);
        // A folder written before the field existed kept everything.
        assert_eq!(config().record, RecordDetail::Full);
    }

    #[test]
    fn an_older_folder_loads_and_a_newer_or_broken_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        // Written before the format version and the later fields existed.
        let mut old = serde_json::to_value(config()).unwrap();
        for k in [
            "format_version",
            "candidates",
            "latency",
            "joints",
            "models",
        ] {
            old.as_object_mut().unwrap().remove(k);
        }
        std::fs::write(dir.path().join("config.json"), old.to_string()).unwrap();
        let f = RunFolder::open(dir.path()).unwrap();
        assert_eq!(f.config().unwrap().format_version, 1);
        assert_eq!(f.config().unwrap().candidates, 1);

        old["format_version"] = (FORMAT_VERSION + 1).into();
        std::fs::write(dir.path().join("config.json"), old.to_string()).unwrap();
        let err = RunFolder::open(dir.path()).unwrap_err().to_string();
        assert!(
            err.contains("format version") && err.contains("update"),
            "{err}"
        );

        std::fs::write(dir.path().join("config.json"), "{\"task\": 3").unwrap();
        let err = RunFolder::open(dir.path()).unwrap_err().to_string();
        assert!(err.contains("config.json"), "{err}");

        let empty = tempfile::tempdir().unwrap();
        assert!(matches!(
            RunFolder::open(empty.path()),
            Err(RecordError::NotARun(_))
        ));
    }
}
