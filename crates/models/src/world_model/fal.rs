//! fal's queue API.

use serde_json::{json, Value};

use super::{join_url, text_at, wan_inputs, Generated, Job, VideoApi, VideoSource};
use crate::http::{Body, Call, ModelError};

/// `POST {base}/{app}`, then `status_url` until `COMPLETED`, then
/// `response_url` for `{"video":{"url"}}`.
pub struct Fal {
    /// Base URL, `https://queue.fal.run`.
    pub base_url: String,
    /// App id, e.g. `fal-ai/wan/v2.2-a14b/image-to-video`.
    pub app: String,
}

impl VideoApi for Fal {
    fn provider(&self) -> &'static str {
        "fal"
    }

    fn model(&self) -> String {
        self.app.clone()
    }

    fn generate(&self, job: &Job) -> Result<Generated, ModelError> {
        let c = job.client;
        let body = Value::Object(wan_inputs(job, "image_url"));
        let queued = c.send_json(&Call::post_json(
            join_url(&self.base_url, &self.app),
            body.clone(),
        ))?;
        let id = text_at(c, &queued, "/request_id")?.to_string();
        let base = join_url(&self.base_url, &format!("{}/requests/{id}", self.app));
        let url = |key: &str, fallback: &str| {
            queued
                .get(key)
                .and_then(Value::as_str)
                .map(str::to_string)
                .unwrap_or_else(|| format!("{base}{fallback}"))
        };
        let (status_url, response_url, cancel_url) = (
            url("status_url", "/status"),
            url("response_url", ""),
            url("cancel_url", "/cancel"),
        );
        loop {
            let status = c.send_json(&Call::get(status_url.clone()))?;
            match status.get("status").and_then(Value::as_str).unwrap_or("") {
                "COMPLETED" => {
                    if let Some(e) = status.get("error").filter(|e| !e.is_null()) {
                        return Err(c.error(format!("request {id} failed: {e}")));
                    }
                    break;
                }
                "IN_QUEUE" | "IN_PROGRESS" => {}
                other => {
                    return Err(c.error(format!("request {id} has unknown status \"{other}\"")))
                }
            }
            job.pause(|| {
                c.send_once(&Call::new("PUT", cancel_url.clone(), Body::Empty));
            })?;
        }
        let result = c.send_json(&Call::get(response_url))?;
        let video = text_at(c, &result, "/video/url")?.to_string();
        Ok(Generated {
            source: VideoSource::Url(video),
            request: body,
            answer: json!({"request_id": id, "seed": result.get("seed")}),
        })
    }
}
