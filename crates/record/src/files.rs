//! What each file of a run folder holds, as types: the loop writes them
//! through [`crate::RunRecord`], the report and `report DIR` read them
//! through [`crate::RunFolder`]. A renamed field is then a compile error,
//! not a zero on the page.

use std::path::PathBuf;

use pa_core::{Trajectory, VerdictKind};
use serde::{Deserialize, Serialize};

/// The run folder's settings file.
pub const CONFIG_FILE: &str = "config.json";
/// The outcome, written when the run ends.
pub const SUMMARY_FILE: &str = "summary.json";
/// The latest plan.
pub const PLAN_FILE: &str = "plan.json";
/// Every plan made, numbered (`plans/plan_01.json`, ...).
pub const PLANS_DIR: &str = "plans";
/// One line per model call, with the folder of the step that made it.
pub const MODEL_CALLS_FILE: &str = "model_calls.jsonl";
/// One line per event of the run.
pub const JOURNAL_FILE: &str = "journal.jsonl";
/// The page built from the folder.
pub const REPORT_FILE: &str = "report.html";

/// Files of one step's folder (`attempt_NN/step_NN_name/`).
pub mod step {
    /// The monitor's verdict ([`pa_core::Verdict`]).
    pub const VERDICT: &str = "verdict.json";
    /// The trajectory read from the video and conditioned ([`crate::StepTrajectory`]).
    pub const TRAJECTORY: &str = "trajectory.json";
    /// The verifier's report ([`pa_core::VerificationReport`]).
    pub const VERIFIER: &str = "verifier.json";
    /// What the robot executed ([`pa_core::ExecutionReport`]), also for a
    /// motion a fault stopped.
    pub const EXECUTED: &str = "executed.json";
    /// Detected keypoints per frame, pixels ([`crate::Keypoints`]).
    pub const KEYPOINTS: &str = "keypoints.json";
    /// The candidates generated for the step, when more than one.
    pub const CANDIDATES: &str = "candidates.json";
    /// The video prompt, as text.
    pub const PROMPT: &str = "prompt.txt";
    /// The imagined video.
    pub const VIDEO: &str = "video.mp4";
    /// The video with the detected keypoints drawn on it.
    pub const OVERLAY: &str = "overlay.mp4";
    /// The camera frame before execution.
    pub const BEFORE: &str = "before.png";
    /// The camera frame after execution.
    pub const AFTER: &str = "after.png";
    /// What the robot's camera saw while executing (a full record of a
    /// robot that films, such as the simulated one).
    pub const EXECUTED_VIDEO: &str = "executed.mp4";
    /// The robot's own camera frames of the step, stamped
    /// ([`super::CameraShot`]s).
    pub const CAMERAS: &str = "cameras.json";

    /// The PNG of camera `camera`'s frame at `moment` (`before`, `after`).
    pub fn camera_frame(moment: &str, camera: &str) -> String {
        let name: String = camera
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        format!("{moment}_camera_{name}.png")
    }
}

/// One frame of a real robot's own camera as a step recorded it: when it
/// was captured against when it had to be, and the camera's latency and
/// rate. With a twin these are what the robot's camera saw beside the
/// twin's `before.png` and `after.png`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraShot {
    /// `before` or `after` the step's motion.
    pub moment: String,
    /// The camera's name in the robot's settings.
    pub camera: String,
    /// The embodiment view it stands for.
    pub view: String,
    /// Its PNG in the step folder.
    pub file: String,
    /// Capture time, ns since the Unix epoch.
    pub captured_ns: i64,
    /// Arrival time, ns since the Unix epoch.
    pub arrived_ns: i64,
    /// The time it had to be captured after (the motion's end plus the
    /// settle time), ns since the Unix epoch; `None` before any motion.
    pub fresh_after_ns: Option<i64>,
    /// Capture to arrival, seconds.
    pub latency_s: f64,
    /// The camera's frame rate, Hz, once known.
    pub rate_hz: Option<f64>,
}

/// Detected keypoints: per frame, per keypoint, a pixel position or none.
pub type Keypoints = Vec<Vec<Option<[f64; 2]>>>;

/// Injected waits, for measuring wall time as a real setup would see it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// Seconds each video generation (or concurrent batch) takes at least.
    pub world_model_s: f64,
    /// Seconds each reasoner call takes at least.
    pub reasoner_s: f64,
    /// Whether executions take their trajectory's duration in wall time.
    pub real_time: bool,
}

/// How much of a run its folder keeps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordDetail {
    /// Everything: the imagined videos, their keypoint overlays, every
    /// candidate's video, and the report page.
    #[default]
    Full,
    /// What the results and a later report need, without the videos (whose
    /// encoding costs as much as imagining them in the embedded world): the
    /// plan, prompts, keypoints, trajectories, verdicts, frames and
    /// journal. `physical-agent report DIR` builds the page when wanted.
    Minimal,
}

impl std::str::FromStr for RecordDetail {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(Self::Full),
            "minimal" => Ok(Self::Minimal),
            other => Err(format!(
                "\"{other}\" is not a record detail: full or minimal"
            )),
        }
    }
}

impl std::fmt::Display for RecordDetail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Full => "full",
            Self::Minimal => "minimal",
        })
    }
}

/// What `config.json` holds: everything that chose how the run went.
/// Fields added later have defaults, so older folders still load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// Version of the folder's layout ([`crate::FORMAT_VERSION`]); folders
    /// written before it was recorded read as 1.
    #[serde(default = "first_format")]
    pub format_version: u32,
    /// Task identifier.
    pub task: String,
    /// The instruction as given to the reasoner.
    pub instruction: String,
    /// How the user named the task.
    #[serde(default)]
    pub requested: String,
    /// Seed of the scene and of the imagined videos.
    pub seed: u64,
    /// Imperfection of the embedded world model's videos.
    #[serde(default)]
    pub noise: f64,
    /// Most attempts.
    pub max_attempts: usize,
    /// Fraction of the speed and acceleration limits used.
    pub speed_scale: f64,
    /// Embodiment name.
    pub embodiment: String,
    /// Its joints, in trajectory order.
    #[serde(default)]
    pub joints: Vec<String>,
    /// Camera view.
    pub view: String,
    /// The camera, as the embodiment describes it.
    #[serde(default)]
    pub camera: serde_json::Value,
    /// The reasoner's name.
    pub reasoner: String,
    /// The world model's name.
    pub world_model: String,
    /// The model settings (providers, endpoints; never keys).
    #[serde(default)]
    pub models: serde_json::Value,
    /// Candidate videos per step.
    #[serde(default = "one")]
    pub candidates: usize,
    /// How candidates were ranked.
    #[serde(default)]
    pub candidate_judge: String,
    /// Whether the next step's videos were generated ahead.
    #[serde(default)]
    pub generate_ahead: bool,
    /// Injected waits.
    #[serde(default)]
    pub latency: Latency,
    /// The robot's name ("simulated", or a driver and its address).
    pub robot: String,
    /// The adapter model's file.
    #[serde(default)]
    pub adapter: PathBuf,
    /// The keypoint detector's description.
    #[serde(default)]
    pub keypoint_detector: String,
    /// How much the folder keeps (older folders kept everything).
    #[serde(default)]
    pub record: RecordDetail,
}

fn first_format() -> u32 {
    1
}

fn one() -> usize {
    1
}

/// What `trajectory.json` holds: the trajectory regressed from the video,
/// the one conditioned for the robot, and what conditioning did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepTrajectory {
    /// As the adapter read it from the video.
    pub regressed: Trajectory,
    /// Smoothed, clamped and time-scaled: what was verified and sent.
    pub conditioned: Trajectory,
    /// What conditioning changed, one line each.
    #[serde(default)]
    pub conditioning: Vec<String>,
}

/// One line of `model_calls.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCallLine {
    /// The step folder that made the call (`plans` for planning).
    pub folder: String,
    /// The call.
    pub call: pa_core::ModelCall,
}

/// One subtask tried within an attempt.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Attempt number, from 1.
    pub attempt: usize,
    /// Subtask name.
    pub subtask: String,
    /// The monitor's verdict (or the loop's, when a stage failed).
    pub verdict: VerdictKind,
    /// Why.
    pub reason: String,
    /// Whether the robot moved.
    pub executed: bool,
    /// Folder of this step inside the run folder.
    pub folder: String,
    /// Wall time of the step, seconds.
    pub wall_time_s: f64,
    /// When the step started, seconds after the run started.
    #[serde(default)]
    pub started_s: f64,
    /// Wall time of each stage of the step, seconds, in the order they ran
    /// (prompt, generate, adapter, verify, execute, judge).
    #[serde(default)]
    pub stage_times_s: Vec<(String, f64)>,
    /// Whether the step's candidates were generated ahead, during the
    /// previous step.
    #[serde(default)]
    pub from_ahead: bool,
}

/// Where a run that ended in an error broke.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorStage {
    /// The reasoner (a VLM or its stand-in).
    Reasoner,
    /// The world model.
    WorldModel,
    /// The adapter (video to joints).
    Adapter,
    /// The robot refused, stalled or could not be reached.
    Robot,
    /// The robot did not follow what it was sent.
    Execution,
    /// Input of the wrong shape (sizes, names, ranges).
    Input,
    /// File or stream I/O.
    Io,
    /// Another policy (its server or its answers).
    Policy,
}

impl ErrorStage {
    /// The stage of a stage error.
    pub fn of(e: &pa_core::Error) -> Self {
        match e {
            pa_core::Error::Reasoner(_) => Self::Reasoner,
            pa_core::Error::WorldModel(_) => Self::WorldModel,
            pa_core::Error::Adapter(_) => Self::Adapter,
            pa_core::Error::Robot { .. } => Self::Robot,
            pa_core::Error::Execution(_) => Self::Execution,
            pa_core::Error::Invalid(_) => Self::Input,
            pa_core::Error::Io(_) => Self::Io,
        }
    }

    /// Its name as `summary.json` writes it (`world_model`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Reasoner => "reasoner",
            Self::WorldModel => "world_model",
            Self::Adapter => "adapter",
            Self::Robot => "robot",
            Self::Execution => "execution",
            Self::Input => "input",
            Self::Io => "io",
            Self::Policy => "policy",
        }
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// Every subtask of the plan was judged done.
    PlanCompleted,
    /// The monitor said the task cannot be done.
    Aborted,
    /// The attempt budget ran out.
    OutOfAttempts,
    /// A stage failed in a way the loop cannot recover from.
    Error,
    /// The user stopped the run.
    Cancelled,
}

/// What `summary.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Task identifier.
    pub task: String,
    /// The instruction given.
    pub instruction: String,
    /// Embodiment name.
    pub embodiment: String,
    /// Run seed.
    pub seed: u64,
    /// Whether the task was achieved (the simulator's success check where
    /// there is one, else the monitor's judgement).
    pub success: bool,
    /// Attempts used (the attempt in which the run ended).
    pub attempts: usize,
    /// Whether the task succeeded in its first attempt.
    pub first_attempt_success: bool,
    /// Trajectories executed on the robot.
    pub executions: usize,
    /// How the run ended.
    pub ending: Ending,
    /// Error message when `ending` is `error`.
    pub error: Option<String>,
    /// Where it broke, when `ending` is `error` (absent in older folders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_stage: Option<ErrorStage>,
    /// Which way the robot failed, when a robot error ended the run (a
    /// stall, a lost connection, a robot not at its ready pose).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_failure: Option<pa_core::RobotFailure>,
    /// Every subtask tried, in order.
    pub history: Vec<StepRecord>,
    /// Wall time of the run, seconds.
    pub wall_time_s: f64,
    /// Batches of videos generated ahead and then not used (the step was
    /// not judged done, or the robot was not where it was predicted).
    #[serde(default)]
    pub ahead_dropped: usize,
    /// Videos generated in all (every candidate, regeneration and video made
    /// ahead); 0 in folders from before it was recorded.
    #[serde(default)]
    pub videos_generated: usize,
}
