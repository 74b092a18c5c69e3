//! Replicate predictions, the paper's route to Wan 2.2.

use serde_json::{json, Value};

use super::{join_url, text_at, wan_inputs, Generated, Job, VideoApi, VideoSource};
use crate::http::{Call, ModelError};

/// `POST {base}/v1/models/{owner}/{name}/predictions` with `Prefer: wait`,
/// then polling `urls.get`; `owner/name:version` uses `/v1/predictions`.
pub struct Replicate {
    /// Base URL, `https://api.replicate.com`.
    pub base_url: String,
    /// Model, e.g. `wan-video/wan-2.2-i2v-fast`.
    pub model: String,
}

impl VideoApi for Replicate {
    fn provider(&self) -> &'static str {
        "replicate"
    }

    fn model(&self) -> String {
        self.model.clone()
    }

    fn generate(&self, job: &Job) -> Result<Generated, ModelError> {
        let c = job.client;
        let input = Value::Object(wan_inputs(job, "image"));
        let (url, body) = match self.model.split_once(':') {
            Some((_, version)) => (
                join_url(&self.base_url, "v1/predictions"),
                json!({"version": version, "input": input}),
            ),
            None => (
                join_url(
                    &self.base_url,
                    &format!("v1/models/{}/predictions", self.model),
                ),
                json!({"input": input}),
            ),
        };
        let mut prediction =
            c.send_json(&Call::post_json(url, body.clone()).header("Prefer", "wait"))?;
        let id = text_at(c, &prediction, "/id")?.to_string();
        let get_url = prediction
            .pointer("/urls/get")
            .and_then(Value::as_str)
            .map(str::to_string)
            .unwrap_or_else(|| join_url(&self.base_url, &format!("v1/predictions/{id}")));
        let cancel_url = prediction
            .pointer("/urls/cancel")
            .and_then(Value::as_str)
            .map(str::to_string)
            .unwrap_or_else(|| join_url(&self.base_url, &format!("v1/predictions/{id}/cancel")));
        loop {
            let status = prediction
                .get("status")
                .and_then(Value::as_str)
                .unwrap_or("");
            match status {
                "succeeded" => break,
                "failed" | "canceled" => {
                    let why = prediction
                        .get("error")
                        .map(|e| match e {
                            Value::String(s) => s.clone(),
                            other => other.to_string(),
                        })
                        .unwrap_or_else(|| "no error given".into());
                    return Err(c.error(format!("prediction {id} {status}: {why}")));
                }
                "starting" | "processing" | "" => {}
                other => {
                    return Err(c.error(format!("prediction {id} has unknown status \"{other}\"")))
                }
            }
            job.pause(|| {
                c.send_once(&Call::new(
                    "POST",
                    cancel_url.clone(),
                    crate::http::Body::Empty,
                ));
            })?;
            prediction = c.send_json(&Call::get(get_url.clone()))?;
        }
        let output = match prediction.get("output") {
            Some(Value::String(s)) => s.clone(),
            Some(Value::Array(items)) => items
                .iter()
                .find_map(Value::as_str)
                .ok_or_else(|| c.error("the prediction's output list holds no URL"))?
                .to_string(),
            Some(Value::Object(o)) => o
                .get("video")
                .and_then(Value::as_str)
                .ok_or_else(|| c.error("the prediction's output has no video URL"))?
                .to_string(),
            _ => return Err(c.error(format!("prediction {id} succeeded without an output"))),
        };
        Ok(Generated {
            source: VideoSource::Url(output),
            request: body,
            answer: json!({"id": id, "status": "succeeded", "metrics": prediction.get("metrics")}),
        })
    }
}
