//! Veo through the Gemini API's long-running operations.

use serde_json::{json, Value};

use super::{join_url, text_at, Generated, Job, VideoApi, VideoSource};
use crate::http::{Body, Call, ModelError};

/// `POST {base}/v1beta/models/{model}:predictLongRunning`, then the
/// operation until `done`.
pub struct Veo {
    /// Base URL, `https://generativelanguage.googleapis.com`.
    pub base_url: String,
    /// Model, e.g. `veo-3.0-fast-generate-001`.
    pub model: String,
}

impl VideoApi for Veo {
    fn provider(&self) -> &'static str {
        "veo"
    }

    fn model(&self) -> String {
        self.model.clone()
    }

    fn generate(&self, job: &Job) -> Result<Generated, ModelError> {
        let c = job.client;
        // Veo fixes length and frame rate itself; only the user's extra
        // parameters (aspectRatio, durationSeconds, ...) are passed on.
        let body = json!({
            "instances": [{
                "prompt": job.prompt,
                "image": {"bytesBase64Encoded": job.image.base64(), "mimeType": job.image.mime},
            }],
            "parameters": Value::Object(job.settings.extra_input.clone()),
        });
        let url = join_url(
            &self.base_url,
            &format!("v1beta/models/{}:predictLongRunning", self.model),
        );
        let mut operation = c.send_json(&Call::post_json(url, body.clone()))?;
        let name = text_at(c, &operation, "/name")?.to_string();
        let op_url = join_url(&self.base_url, &format!("v1beta/{name}"));
        while operation.get("done").and_then(Value::as_bool) != Some(true) {
            job.pause(|| {
                c.send_once(&Call::new("POST", format!("{op_url}:cancel"), Body::Empty));
            })?;
            operation = c.send_json(&Call::get(op_url.clone()))?;
        }
        if let Some(e) = operation.get("error") {
            let message = e
                .get("message")
                .and_then(Value::as_str)
                .unwrap_or("no message");
            return Err(c.error(format!("operation {name} failed: {message}")));
        }
        let uri = text_at(
            c,
            &operation,
            "/response/generateVideoResponse/generatedSamples/0/video/uri",
        )?
        .to_string();
        Ok(Generated {
            source: VideoSource::Url(uri),
            request: body,
            answer: json!({"operation": name}),
        })
    }
}
