//! A world model made as slow as a real API, for measuring what waiting
//! costs: every call takes at least `latency_s` longer, and a batch of
//! concurrent calls takes it once, as parallel requests to a service do.

use pa_core::{Cancel, ModelCall, Result, Video, VideoRequest, WorldModel};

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

impl WorldModel for WithLatency {
    fn name(&self) -> String {
        format!("{} (+{} s latency)", self.inner.name(), self.latency_s)
    }

    fn generate(&mut self, request: &VideoRequest) -> Result<Video> {
        let started = std::time::Instant::now();
        let video = self.inner.generate(request);
        self.cancel
            .sleep(self.latency_s - started.elapsed().as_secs_f64());
        video
    }

    fn generate_batch(&mut self, requests: &[VideoRequest]) -> Vec<Result<Video>> {
        let started = std::time::Instant::now();
        let videos = self.inner.generate_batch(requests);
        self.cancel
            .sleep(self.latency_s - started.elapsed().as_secs_f64());
        videos
    }

    fn drain_calls(&mut self) -> Vec<ModelCall> {
        self.inner.drain_calls()
    }
}
