//! Image-to-video world models over their real APIs. Each backend starts a
//! generation from the current frame and the prompt and waits for it
//! (polling, with cancellation and a deadline); the MP4 is then downloaded,
//! decoded in Rust and resized to the camera's frame size, keeping its fps.

mod comfyui;
mod fal;
mod luma;
mod replicate;
mod veo;

pub use comfyui::{ComfyUi, ComfyUiNodes};
pub use fal::Fal;
pub use luma::Luma;
pub use replicate::Replicate;
pub use veo::Veo;

use std::time::{Duration, Instant};

use pa_core::{Error, ModelCall, Result, Video, VideoRequest, WorldModel};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::cache::{digest, CallCache};
use crate::http::{Call, Client, ModelError};
use crate::media::{decode_data_uri, resize_video, summarise_request, EncodedImage, ImageFormat};

/// What is asked of every generation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VideoSettings {
    /// Frames to generate (Wan 2.2: 81).
    pub num_frames: u32,
    /// Frames per second of the generated video (Wan 2.2: 16).
    pub fps: u32,
    /// Resolution name the service understands, e.g. "480p".
    pub resolution: String,
    /// A fixed seed for every generation; by default each request's own.
    pub seed: Option<u64>,
    /// Seconds between status polls.
    pub poll_interval_s: f64,
    /// Longest a generation may take before it is cancelled, seconds.
    pub generation_timeout_s: f64,
    /// Further model inputs sent as they are (e.g. `go_fast`, `sample_shift`).
    pub extra_input: serde_json::Map<String, Value>,
}

impl Default for VideoSettings {
    fn default() -> Self {
        Self {
            num_frames: 81,
            fps: 16,
            resolution: "480p".to_string(),
            seed: None,
            poll_interval_s: 2.0,
            generation_timeout_s: 600.0,
            extra_input: serde_json::Map::new(),
        }
    }
}

/// Where a finished video is.
#[derive(Clone, Debug)]
pub enum VideoSource {
    /// A URL to download (or a `data:` URI).
    Url(String),
    /// A request that returns the file (ComfyUI's `/view`).
    Call(Call),
}

/// A finished generation: where the video is, and what to record.
pub struct Generated {
    /// The video.
    pub source: VideoSource,
    /// The request body that started it (images are summarised later).
    pub request: Value,
    /// The service's final answer.
    pub answer: Value,
}

/// One generation in progress, as a backend sees it.
pub struct Job<'a> {
    /// The provider's client.
    pub client: &'a Client,
    /// The generation settings.
    pub settings: &'a VideoSettings,
    /// The prompt.
    pub prompt: &'a str,
    /// The first frame, encoded.
    pub image: &'a EncodedImage,
    /// The seed to send.
    pub seed: u64,
    deadline: Instant,
}

impl Job<'_> {
    /// Waits one poll interval. When the run is stopped or the deadline
    /// passes, `cancel_remote` is called (best effort) and an error returned.
    pub fn pause(&self, cancel_remote: impl FnOnce()) -> std::result::Result<(), ModelError> {
        let cancel = self.client.cancel_flag();
        let wait = self.settings.poll_interval_s.min(
            self.deadline
                .saturating_duration_since(Instant::now())
                .as_secs_f64(),
        );
        let cancelled = cancel.sleep(wait);
        if cancelled {
            cancel_remote();
            return Err(self.client.error("generation cancelled"));
        }
        if Instant::now() >= self.deadline {
            cancel_remote();
            return Err(self.client.error(format!(
                "generation timed out after {} s and was cancelled",
                self.settings.generation_timeout_s
            )));
        }
        Ok(())
    }
}

/// An image-to-video service's protocol.
pub trait VideoApi: Send + Sync {
    /// Provider name.
    fn provider(&self) -> &'static str;
    /// Model id.
    fn model(&self) -> String;
    /// Starts the generation and waits for it to finish.
    fn generate(&self, job: &Job) -> std::result::Result<Generated, ModelError>;
}

/// A world model backed by an image-to-video service.
pub struct RemoteWorldModel {
    api: Box<dyn VideoApi>,
    client: Client,
    settings: VideoSettings,
    cache: CallCache,
    calls: Vec<ModelCall>,
}

impl RemoteWorldModel {
    /// A world model speaking `api` through `client`.
    pub fn new(
        api: Box<dyn VideoApi>,
        client: Client,
        settings: VideoSettings,
        cache: CallCache,
    ) -> Self {
        Self {
            api,
            client,
            settings,
            cache,
            calls: Vec::new(),
        }
    }

    fn fetch(&self, source: &VideoSource) -> std::result::Result<Vec<u8>, ModelError> {
        match source {
            VideoSource::Url(url) => match decode_data_uri(url) {
                Some(bytes) => Ok(bytes),
                None => Ok(self.client.send(&Call::get(url.clone()))?.body),
            },
            VideoSource::Call(call) => Ok(self.client.send(call)?.body),
        }
    }

    fn generate_bytes(
        &self,
        job: &Job,
    ) -> std::result::Result<(Vec<u8>, Value, Value), ModelError> {
        let generated = self.api.generate(job)?;
        let bytes = self.fetch(&generated.source)?;
        let source = match &generated.source {
            VideoSource::Url(u) if u.starts_with("data:") => "data URI".to_string(),
            VideoSource::Url(u) => self.client.redact(u),
            VideoSource::Call(c) => self.client.redact(&c.url),
        };
        let mut answer = generated.answer;
        if let Value::Object(map) = &mut answer {
            map.insert("video_source".into(), Value::String(source));
        }
        Ok((bytes, summarise_request(&generated.request), answer))
    }
}

impl WorldModel for RemoteWorldModel {
    fn name(&self) -> String {
        format!("{}:{}", self.api.provider(), self.api.model())
    }

    fn generate(&mut self, request: &VideoRequest) -> Result<Video> {
        let (video, call) = self.generate_one(request);
        self.calls.extend(call);
        video
    }

    /// Sends the requests at once, one thread each, as a service takes
    /// parallel requests.
    fn generate_batch(&mut self, requests: &[VideoRequest]) -> Vec<Result<Video>> {
        let results: Vec<(Result<Video>, Option<ModelCall>)> =
            pa_core::in_parallel(requests, |r| self.generate_one(r))
                .into_iter()
                .map(|r| {
                    r.unwrap_or_else(|| {
                        (
                            Err(Error::WorldModel("a generation thread panicked".into())),
                            None,
                        )
                    })
                })
                .collect();
        results
            .into_iter()
            .map(|(video, call)| {
                self.calls.extend(call);
                video
            })
            .collect()
    }

    fn drain_calls(&mut self) -> Vec<ModelCall> {
        std::mem::take(&mut self.calls)
    }
}

impl RemoteWorldModel {
    /// One generation and its record.
    fn generate_one(&self, request: &VideoRequest) -> (Result<Video>, Option<ModelCall>) {
        let started = Instant::now();
        let started_utc = crate::now_utc();
        let frame = &request.first_frame;
        let image = match EncodedImage::encode(frame, ImageFormat::Png) {
            Ok(image) => image,
            Err(e) => return (Err(Error::WorldModel(e)), None),
        };
        // Services take 32-bit seeds.
        let seed = self.settings.seed.unwrap_or(request.seed) % (1 << 31);
        let settings_json = serde_json::to_vec(&self.settings).unwrap_or_default();
        let key = digest(&[
            self.api.provider().as_bytes(),
            self.api.model().as_bytes(),
            request.prompt.as_bytes(),
            &image.bytes,
            &settings_json,
            &seed.to_le_bytes(),
        ]);
        let job = Job {
            client: &self.client,
            settings: &self.settings,
            prompt: &request.prompt,
            image: &image,
            seed,
            deadline: Instant::now() + Duration::from_secs_f64(self.settings.generation_timeout_s),
        };
        let cached = self.cache.get(&key, "mp4");
        let was_cached = cached.is_some();
        let outcome = match cached {
            Some(bytes) => Ok((bytes, Value::Null, serde_json::json!({"cache": key}))),
            None => self.generate_bytes(&job),
        };
        let decoded = outcome.and_then(|(bytes, req, answer)| {
            let video = pa_video::decode_mp4(&bytes).map_err(|e| {
                self.client
                    .error(format!("the returned video cannot be decoded: {e}"))
            })?;
            if video.frames.is_empty() {
                return Err(self.client.error("the returned video has no frames"));
            }
            if !was_cached {
                self.cache.put(&key, "mp4", &bytes);
            }
            Ok((video, req, answer, bytes.len()))
        });
        let (result, request_json, answer) = match decoded {
            Ok((video, req, mut answer, size)) => {
                let (w, h) = (video.frames[0].width, video.frames[0].height);
                let aspect = |a: u32, b: u32| a as f64 / b.max(1) as f64;
                if (aspect(w, h) / aspect(frame.width, frame.height) - 1.0).abs() > 0.02 {
                    tracing::warn!(
                        "{}: the video is {w}x{h} but the camera frame is {}x{}; it is stretched back, so keypoints are only right if the model stretched the first frame too",
                        self.api.provider(),
                        frame.width,
                        frame.height
                    );
                }
                if let Value::Object(map) = &mut answer {
                    map.insert("frames".into(), video.frames.len().into());
                    map.insert("fps".into(), video.fps.into());
                    map.insert("size_px".into(), serde_json::json!([w, h]));
                    map.insert("mp4_bytes".into(), size.into());
                }
                (
                    Ok(resize_video(video, frame.width, frame.height)),
                    req,
                    answer,
                )
            }
            Err(e) => (Err(e), Value::Null, Value::Null),
        };
        let call = ModelCall {
            provider: self.api.provider().to_string(),
            model: self.api.model(),
            started_utc,
            purpose: "generate".to_string(),
            request: serde_json::json!({
                "prompt": request.prompt,
                "seed": seed,
                "settings": self.settings,
                "body": request_json,
            }),
            answer,
            latency_s: started.elapsed().as_secs_f64(),
            cached: was_cached,
            error: result.as_ref().err().map(|e| e.to_string()),
        };
        (
            result.map_err(|e| Error::WorldModel(e.to_string())),
            Some(call),
        )
    }
}

/// The common inputs of Wan-style models plus the user's extra inputs.
pub(crate) fn wan_inputs(job: &Job, image_key: &str) -> serde_json::Map<String, Value> {
    let mut input = serde_json::Map::new();
    input.insert(image_key.into(), job.image.data_uri().into());
    input.insert("prompt".into(), job.prompt.into());
    input.insert("num_frames".into(), job.settings.num_frames.into());
    input.insert("frames_per_second".into(), job.settings.fps.into());
    input.insert("resolution".into(), job.settings.resolution.clone().into());
    input.insert("seed".into(), job.seed.into());
    for (k, v) in &job.settings.extra_input {
        input.insert(k.clone(), v.clone());
    }
    input
}

/// A string field at `pointer`, or an error naming it.
pub(crate) fn text_at<'a>(
    client: &Client,
    v: &'a Value,
    pointer: &str,
) -> std::result::Result<&'a str, ModelError> {
    v.pointer(pointer).and_then(Value::as_str).ok_or_else(|| {
        client.error(format!(
            "the answer has no {pointer}: {}",
            crate::http::excerpt(&v.to_string())
        ))
    })
}

pub(crate) use crate::reasoner::join_url;
