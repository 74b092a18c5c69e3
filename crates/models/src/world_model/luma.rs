//! Luma Dream Machine generations.

use serde_json::{json, Value};

use super::{join_url, text_at, Generated, Job, VideoApi, VideoSource};
use crate::http::{Body, Call, ModelError};

/// `POST {base}/dream-machine/v1/generations`, then the generation until
/// `completed`.
pub struct Luma {
    /// Base URL, `https://api.lumalabs.ai`.
    pub base_url: String,
    /// Model, e.g. `ray-2`.
    pub model: String,
}

impl VideoApi for Luma {
    fn provider(&self) -> &'static str {
        "luma"
    }

    fn model(&self) -> String {
        self.model.clone()
    }

    fn generate(&self, job: &Job) -> Result<Generated, ModelError> {
        let c = job.client;
        let mut body = json!({
            "model": self.model,
            "prompt": job.prompt,
            "keyframes": {"frame0": {"type": "image", "url": job.image.data_uri()}},
        });
        for (k, v) in &job.settings.extra_input {
            body[k] = v.clone();
        }
        let url = join_url(&self.base_url, "dream-machine/v1/generations");
        let mut generation = c.send_json(&Call::post_json(url.clone(), body.clone()))?;
        let id = text_at(c, &generation, "/id")?.to_string();
        let get_url = format!("{url}/{id}");
        loop {
            match generation
                .get("state")
                .and_then(Value::as_str)
                .unwrap_or("")
            {
                "completed" => break,
                "failed" => {
                    let why = generation
                        .get("failure_reason")
                        .and_then(Value::as_str)
                        .unwrap_or("no reason given");
                    return Err(c.error(format!("generation {id} failed: {why}")));
                }
                "queued" | "dreaming" | "" => {}
                other => {
                    return Err(c.error(format!("generation {id} has unknown state \"{other}\"")))
                }
            }
            job.pause(|| {
                c.send_once(&Call::new("DELETE", get_url.clone(), Body::Empty));
            })?;
            generation = c.send_json(&Call::get(get_url.clone()))?;
        }
        let video = text_at(c, &generation, "/assets/video")?.to_string();
        Ok(Generated {
            source: VideoSource::Url(video),
            request: body,
            answer: json!({"id": id, "state": "completed"}),
        })
    }
}
