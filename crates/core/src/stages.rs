//! The five stage traits of the loop and the data they exchange.
//!
//! The agent is given trait objects, so each stage can be swapped: an oracle or
//! a real VLM as [`Reasoner`], a simulator or a video API as [`WorldModel`], a
//! simulated or a physical [`Robot`].

use serde::{Deserialize, Serialize};

use crate::{ExecutionFault, Image, JointState, Plan, Result, Subtask, Trajectory, Verdict, Video};

/// What the robot perceives at one instant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The camera frame.
    pub image: Image,
    /// The measured joint positions.
    pub joints: JointState,
    /// What the robot's own cameras saw, stamped; empty for the simulated
    /// world. With a twin, `image` is the twin's and these are the real ones.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cameras: Vec<CameraFrame>,
}

/// One frame of a robot's camera, with when it was captured and how fresh
/// it had to be: what Perceive and Monitor were shown on a real robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    /// The camera's name in the robot's settings.
    pub camera: String,
    /// The embodiment's camera view it stands for.
    pub view: String,
    /// The frame.
    pub image: Image,
    /// Capture time, ns since the Unix epoch on this machine's clock.
    pub captured_ns: i64,
    /// When this machine received it, ns since the Unix epoch.
    pub arrived_ns: i64,
    /// The time the frame had to be captured after (the last motion's end
    /// plus the camera's settle time), ns since the Unix epoch; `None`
    /// before any motion.
    pub fresh_after_ns: Option<i64>,
    /// The camera's frame rate over its last frames, Hz, once known.
    pub rate_hz: Option<f64>,
}

impl CameraFrame {
    /// Seconds from capture to arrival.
    pub fn latency_s(&self) -> f64 {
        (self.arrived_ns - self.captured_ns) as f64 * 1e-9
    }
}

/// Plans, writes video prompts and judges outcomes: a vision-language model or
/// a stand-in for one.
pub trait Reasoner: Send {
    /// A short name for records, e.g. "oracle" or "gpt-4o".
    fn name(&self) -> String;
    /// Splits `instruction` into ordered subtasks, given the current scene.
    fn plan(&mut self, instruction: &str, now: &Observation) -> Result<Plan>;
    /// Writes the prompt for the world model to imagine `subtask` from `now`.
    fn video_prompt(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        now: &Observation,
    ) -> Result<String>;
    /// Compares the scene before and after executing `subtask`.
    fn judge(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        before: &Observation,
        after: &Observation,
    ) -> Result<Verdict>;
    /// The model calls made since the last drain, for the run record.
    fn drain_calls(&mut self) -> Vec<ModelCall> {
        Vec::new()
    }
    /// Hears why the last attempt at `subtask` was refused before it ran
    /// (the verifier's findings), to write a better prompt next time.
    fn feedback(&mut self, subtask: &Subtask, text: &str) {
        let _ = (subtask, text);
    }
}

/// What the world model is asked to imagine.
#[derive(Clone, Debug, PartialEq)]
pub struct VideoRequest {
    /// The text prompt.
    pub prompt: String,
    /// The subtask the prompt was written for.
    pub subtask: Subtask,
    /// The frame the video must start from.
    pub first_frame: Image,
    /// Seed of the generation, so candidates differ and runs repeat.
    pub seed: u64,
    /// Set when the video is generated ahead: `first_frame` is then a
    /// prediction of the scene after this trajectory has run from the
    /// present state. A video service only sees the frame; a simulated
    /// world model can play the trajectory to predict the scene itself.
    pub after: Option<Trajectory>,
}

/// A job that [`WorldModel::prepare`] returned: it generates the requests it
/// is given, from the present as it was when the job was prepared.
pub type VideoJob<'a> = Box<dyn FnOnce(Vec<VideoRequest>) -> Vec<Result<Video>> + Send + 'a>;

/// Imagines a video of the robot doing a subtask: an image-to-video model or
/// its simulated stand-in. It hands over pixels only.
pub trait WorldModel: Send {
    /// A short name for records.
    fn name(&self) -> String;
    /// Generates the video.
    fn generate(&mut self, request: &VideoRequest) -> Result<Video>;
    /// Generates several videos, concurrently where the model can (a
    /// service takes parallel requests); one result per request, in order.
    fn generate_batch(&mut self, requests: &[VideoRequest]) -> Vec<Result<Video>> {
        requests.iter().map(|r| self.generate(r)).collect()
    }
    /// Takes what the model needs of the present now and returns a job that
    /// generates requests later, on another thread while the robot moves:
    /// how the loop generates ahead (the requests are written in that thread
    /// too). The default job calls [`WorldModel::generate_batch`]; a model
    /// that reads the world's state (not just the frame) must read it here.
    fn prepare(&mut self) -> VideoJob<'_> {
        Box::new(move |requests| self.generate_batch(&requests))
    }
    /// The model calls made since the last drain, for the run record.
    fn drain_calls(&mut self) -> Vec<ModelCall> {
        Vec::new()
    }
}

/// `f` applied to every item, each in its own thread (for world models that
/// generate several videos at once); `None` where a thread panicked.
pub fn in_parallel<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<Option<R>> {
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = items.iter().map(|x| scope.spawn(move || f(x))).collect();
        handles.into_iter().map(|h| h.join().ok()).collect()
    })
}

/// One call to a foundation model, as the run record keeps it: what was asked
/// (images summarised, never a secret), what came back, and how long it took.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCall {
    /// Provider, e.g. "openai" or "replicate".
    pub provider: String,
    /// Model name or id.
    pub model: String,
    /// Which use: "plan", "video_prompt", "judge" or "generate".
    pub purpose: String,
    /// When the call started, RFC 3339 UTC with microseconds (sorts in time order).
    pub started_utc: String,
    /// The request body, with images replaced by their size and digest.
    pub request: serde_json::Value,
    /// The answer (text, or the video's source and size).
    pub answer: serde_json::Value,
    /// Wall time of the call, seconds.
    pub latency_s: f64,
    /// Whether the answer came from the on-disk cache.
    pub cached: bool,
    /// Why the call failed, when it did.
    pub error: Option<String>,
}

/// The adapter's reading of a video.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdapterOutput {
    /// Per frame, per keypoint: pixel position, or `None` where it was not seen.
    pub keypoints_px: Vec<Vec<Option<[f64; 2]>>>,
    /// The regressed joint positions per frame, timed by the video's frame rate.
    pub trajectory: Trajectory,
}

/// Turns a video of the robot into joint commands: the only embodiment-specific
/// stage.
pub trait Adapter: Send {
    /// Detects keypoints in every frame and regresses joint positions.
    fn video_to_trajectory(&self, video: &Video) -> Result<AdapterOutput>;
    /// What finds the keypoints in frames of `frame_px` (width, height),
    /// for messages about what it found, such as `pose model best.onnx at
    /// 640x384 px`; `None` (the default) when the adapter does not say.
    fn keypoint_source(&self, frame_px: [u32; 2]) -> Option<String> {
        let _ = frame_px;
        None
    }
}

/// The verifier's findings on a trajectory, before anything moves.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VerificationReport {
    /// Whether the trajectory may be executed.
    pub accepted: bool,
    /// What was found, one line each (violations, or notes on corrections made).
    pub findings: Vec<String>,
}

/// What the verifier may look at besides the trajectory: the video it was
/// read from, as the adapter saw it.
#[derive(Clone, Copy, Debug)]
pub struct Evidence<'a> {
    /// Per frame, per keypoint: pixel position, or `None` where not seen.
    pub keypoints_px: &'a [Vec<Option<[f64; 2]>>],
    /// Width and height of the video's frames, pixels.
    pub frame_size_px: [u32; 2],
    /// Frames per second of the video.
    pub fps: f64,
}

/// Checks a trajectory before execution.
pub trait Verifier: Send {
    /// Inspects `trajectory` (and the video it came from); a rejected one
    /// must not be executed.
    fn check(&self, trajectory: &Trajectory, evidence: &Evidence) -> VerificationReport;
}

/// What a candidate judge knows of the step its candidates are for.
#[derive(Clone, Copy, Debug)]
pub struct JudgeContext<'a> {
    /// The overall instruction.
    pub instruction: &'a str,
    /// The subtask.
    pub subtask: &'a Subtask,
    /// The video prompt the candidates were made from (its constraints).
    pub prompt: &'a str,
    /// What the robot saw before the step.
    pub before: &'a Observation,
}

/// One candidate as a judge sees it: the imagined video and the trajectory
/// the adapter read from it.
#[derive(Clone, Copy, Debug)]
pub struct CandidateView<'a> {
    /// The imagined video.
    pub video: &'a Video,
    /// The trajectory read from it, conditioned for the robot.
    pub trajectory: &'a Trajectory,
}

/// A judge's opinion of one candidate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CandidateScore {
    /// From 0 (will fail) to 1 (will achieve its subtask).
    pub score: f64,
    /// Why, in a sentence (what a critic saw; it steers a regeneration).
    pub reason: String,
}

/// Scores candidates (their videos and the trajectories read from them) for
/// how likely each is to achieve its subtask, to pick the best of several
/// and, for a judge with a threshold, to refuse them all: a VLM critic
/// watching the videos, or a rehearsal in a simulator where there is one.
pub trait CandidateJudge: Send {
    /// A short name for records.
    fn name(&self) -> String;
    /// One score per candidate, in order (a VLM critic sees them all in one
    /// request).
    fn judge(
        &mut self,
        at: &JudgeContext<'_>,
        candidates: &[CandidateView<'_>],
    ) -> Result<Vec<CandidateScore>>;
    /// The score a candidate needs to be executed; `None` for a judge that
    /// only ranks (the best is executed whatever its score).
    fn threshold(&self) -> Option<f64> {
        None
    }
    /// The model calls made since the last time this was asked, for the record.
    fn drain_calls(&mut self) -> Vec<ModelCall> {
        Vec::new()
    }
}

/// What happened when the robot ran a trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExecutionReport {
    /// The measured joint positions over time.
    pub executed: Trajectory,
    /// Notes from the robot (grasps made and lost, contacts), one line each.
    pub events: Vec<String>,
    /// Why the execution stopped before its end; `executed` is then the
    /// part that ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<ExecutionFault>,
}

impl ExecutionReport {
    /// A complete execution: what was measured and the robot's notes.
    pub fn completed(executed: Trajectory, events: Vec<String>) -> Self {
        Self {
            executed,
            events,
            fault: None,
        }
    }

    /// An execution `fault` ended, after `executed` had run: the error a
    /// robot returns, carrying what was measured up to the fault.
    pub fn failed(
        executed: Trajectory,
        events: Vec<String>,
        fault: ExecutionFault,
    ) -> crate::Error {
        crate::Error::Execution(Box::new(Self {
            executed,
            events,
            fault: Some(fault),
        }))
    }
}

/// A robot that can be observed and commanded with joint trajectories.
pub trait Robot: Send {
    /// A short name for records.
    fn name(&self) -> String;
    /// Joint names in the order trajectories use.
    fn joint_names(&self) -> Vec<String>;
    /// The current camera frame and joint state.
    fn observe(&mut self) -> Result<Observation>;
    /// Runs `trajectory` (already checked) to its end.
    fn execute(&mut self, trajectory: &Trajectory) -> Result<ExecutionReport>;
    /// What the robot's own camera saw during its last execution, for a
    /// robot that films its executions (the simulated one can); taken, so
    /// a second call gives `None`.
    fn take_execution_video(&mut self) -> Option<Video> {
        None
    }
}
