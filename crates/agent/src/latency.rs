//! Stages made as slow as the real ones, for measuring what waiting costs: a
//! world model or a reasoner that takes a real API's time per call, and a
//! robot that moves in real time. A batch of concurrent video calls takes
//! the latency once, as parallel requests to a service do.

use pa_core::{
    Cancel, ExecutionReport, ModelCall, Observation, Plan, Reasoner, Result, Robot, Subtask,
    Trajectory, Verdict, Video, VideoJob, VideoRequest, WorldModel,
};

/// Wraps a world model and adds a fixed latency per call (per batch).
pub struct WithLatency {
    inner: Box<dyn WorldModel>,
    latency_s: f64,
    cancel: Cancel,
}

impl WithLatency {
    /// `inner`, `latency_s` seconds slower per call; the wait ends early
    /// when `cancel` is set.
    pub fn new(inner: Box<dyn WorldModel>, latency_s: f64, cancel: Cancel) -> Self {
        Self {
            inner,
            latency_s,
            cancel,
        }
    }
}

/// Runs `f` and then waits until at least `latency_s` has passed since the
/// start (less if `cancel` is set).
fn at_least<T>(latency_s: f64, cancel: &Cancel, f: impl FnOnce() -> T) -> T {
    let started = std::time::Instant::now();
    let value = f();
    cancel.sleep(latency_s - started.elapsed().as_secs_f64());
    value
}

impl WorldModel for WithLatency {
    fn name(&self) -> String {
        format!("{} (+{} s latency)", self.inner.name(), self.latency_s)
    }

    fn generate(&mut self, request: &VideoRequest) -> Result<Video> {
        at_least(self.latency_s, &self.cancel, || {
            self.inner.generate(request)
        })
    }

    fn generate_batch(&mut self, requests: &[VideoRequest]) -> Vec<Result<Video>> {
        at_least(self.latency_s, &self.cancel, || {
            self.inner.generate_batch(requests)
        })
    }

    fn prepare(&mut self) -> VideoJob<'_> {
        let (latency_s, cancel) = (self.latency_s, self.cancel.clone());
        let job = self.inner.prepare();
        Box::new(move |requests| at_least(latency_s, &cancel, || job(requests)))
    }

    fn drain_calls(&mut self) -> Vec<ModelCall> {
        self.inner.drain_calls()
    }
}

/// Wraps a reasoner and makes every call take at least `latency_s`.
pub struct ReasonerWithLatency {
    inner: Box<dyn Reasoner>,
    latency_s: f64,
    cancel: Cancel,
}

impl ReasonerWithLatency {
    /// `inner`, each call at least `latency_s` seconds long; the wait ends
    /// early when `cancel` is set.
    pub fn new(inner: Box<dyn Reasoner>, latency_s: f64, cancel: Cancel) -> Self {
        Self {
            inner,
            latency_s,
            cancel,
        }
    }
}

impl Reasoner for ReasonerWithLatency {
    fn name(&self) -> String {
        format!("{} (+{} s latency)", self.inner.name(), self.latency_s)
    }

    fn plan(&mut self, instruction: &str, now: &Observation) -> Result<Plan> {
        at_least(self.latency_s, &self.cancel, || {
            self.inner.plan(instruction, now)
        })
    }

    fn video_prompt(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        now: &Observation,
    ) -> Result<String> {
        at_least(self.latency_s, &self.cancel, || {
            self.inner.video_prompt(instruction, subtask, now)
        })
    }

    fn judge(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        before: &Observation,
        after: &Observation,
    ) -> Result<Verdict> {
        at_least(self.latency_s, &self.cancel, || {
            self.inner.judge(instruction, subtask, before, after)
        })
    }

    fn drain_calls(&mut self) -> Vec<ModelCall> {
        self.inner.drain_calls()
    }

    fn feedback(&mut self, subtask: &Subtask, text: &str) {
        self.inner.feedback(subtask, text);
    }
}

/// Wraps a robot that runs faster than real time (a simulator) so that an
/// execution takes as long as its trajectory would on hardware.
pub struct RealTime {
    inner: Box<dyn Robot>,
    cancel: Cancel,
}

impl RealTime {
    /// `inner`, each execution lasting at least its trajectory's duration.
    pub fn new(inner: Box<dyn Robot>, cancel: Cancel) -> Self {
        Self { inner, cancel }
    }
}

impl Robot for RealTime {
    fn name(&self) -> String {
        format!("{} (real time)", self.inner.name())
    }

    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names()
    }

    fn observe(&mut self) -> Result<Observation> {
        self.inner.observe()
    }

    fn execute(&mut self, trajectory: &Trajectory) -> Result<ExecutionReport> {
        at_least(trajectory.duration_s(), &self.cancel, || {
            self.inner.execute(trajectory)
        })
    }

    fn take_execution_video(&mut self) -> Option<pa_core::Video> {
        self.inner.take_execution_video()
    }
}
