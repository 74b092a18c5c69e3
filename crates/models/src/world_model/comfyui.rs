//! A local ComfyUI server running the user's image-to-video workflow.

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use super::{join_url, text_at, Generated, Job, VideoApi, VideoSource};
use crate::http::{Body, Call, ModelError};

/// Which workflow nodes receive the prompt, the first frame and the seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ComfyUiNodes {
    /// Id of the node whose input takes the prompt text.
    pub prompt_node: String,
    /// That input's name.
    pub prompt_input: String,
    /// Id of the image-loading node.
    pub image_node: String,
    /// That input's name.
    pub image_input: String,
    /// Id of the sampler node whose seed is set, if any.
    pub seed_node: Option<String>,
    /// That input's name.
    pub seed_input: String,
}

impl Default for ComfyUiNodes {
    fn default() -> Self {
        Self {
            prompt_node: String::new(),
            prompt_input: "text".into(),
            image_node: String::new(),
            image_input: "image".into(),
            seed_node: None,
            seed_input: "seed".into(),
        }
    }
}

/// Uploads the frame (`POST /upload/image`), queues the workflow
/// (`POST /prompt`), polls `GET /history/{id}` and fetches the MP4 with
/// `GET /view`. Frame count and rate are whatever the workflow sets.
pub struct ComfyUi {
    /// Base URL, `http://127.0.0.1:8188`.
    pub base_url: String,
    /// The workflow in ComfyUI's API format (node id -> node).
    pub workflow: Value,
    /// Where the inputs go.
    pub nodes: ComfyUiNodes,
    /// Identifies this client to the server.
    pub client_id: String,
}

impl ComfyUi {
    /// Checks that the named nodes exist, so a wrong id fails before any
    /// work starts.
    pub fn check(&self) -> Result<(), String> {
        let ids = || {
            self.workflow
                .as_object()
                .map(|m| m.keys().cloned().collect::<Vec<_>>().join(", "))
                .unwrap_or_default()
        };
        if !self.workflow.is_object() {
            return Err(
                "the workflow is not a JSON object of nodes (export it with \"Save (API Format)\")"
                    .into(),
            );
        }
        let nodes = [
            Some(&self.nodes.prompt_node),
            Some(&self.nodes.image_node),
            self.nodes.seed_node.as_ref(),
        ];
        for id in nodes.into_iter().flatten() {
            if self
                .workflow
                .get(id)
                .and_then(|n| n.get("inputs"))
                .is_none()
            {
                return Err(format!(
                    "the workflow has no node \"{id}\" with inputs; its nodes are {}",
                    ids()
                ));
            }
        }
        Ok(())
    }
}

impl VideoApi for ComfyUi {
    fn provider(&self) -> &'static str {
        "comfyui"
    }

    fn model(&self) -> String {
        "workflow".into()
    }

    fn generate(&self, job: &Job) -> Result<Generated, ModelError> {
        let c = job.client;
        self.check().map_err(|e| c.error(e))?;
        let file = format!(
            "physical-agent-{}.png",
            &crate::cache::digest(&[&job.image.bytes])[..16]
        );
        let (content_type, data) = multipart(&[
            Field::File {
                name: "image",
                file: &file,
                mime: job.image.mime,
                bytes: &job.image.bytes,
            },
            Field::Text {
                name: "overwrite",
                value: "true",
            },
        ]);
        let uploaded = c.send_json(&Call::new(
            "POST",
            join_url(&self.base_url, "upload/image"),
            Body::Bytes { content_type, data },
        ))?;
        let name = text_at(c, &uploaded, "/name")?;
        let image = match uploaded.get("subfolder").and_then(Value::as_str) {
            Some(sub) if !sub.is_empty() => format!("{sub}/{name}"),
            _ => name.to_string(),
        };
        let mut workflow = self.workflow.clone();
        let n = &self.nodes;
        workflow[&n.prompt_node]["inputs"][&n.prompt_input] = job.prompt.into();
        workflow[&n.image_node]["inputs"][&n.image_input] = image.into();
        if let Some(seed_node) = &n.seed_node {
            workflow[seed_node]["inputs"][&n.seed_input] = job.seed.into();
        }
        let body = json!({"prompt": workflow, "client_id": self.client_id});
        let queued = c.send_json(&Call::post_json(
            join_url(&self.base_url, "prompt"),
            body.clone(),
        ))?;
        let id = text_at(c, &queued, "/prompt_id")?.to_string();
        let history_url = join_url(&self.base_url, &format!("history/{id}"));
        let entry = loop {
            let history = c.send_json(&Call::get(history_url.clone()))?;
            if let Some(entry) = history.get(&id) {
                if entry.pointer("/status/status_str").and_then(Value::as_str) == Some("error") {
                    let messages = entry
                        .pointer("/status/messages")
                        .cloned()
                        .unwrap_or(Value::Null);
                    return Err(c.error(format!(
                        "workflow {id} failed: {}",
                        crate::http::excerpt(&messages.to_string())
                    )));
                }
                if entry.pointer("/status/completed").and_then(Value::as_bool) != Some(false)
                    && entry
                        .get("outputs")
                        .is_some_and(|o| o.as_object().is_some_and(|m| !m.is_empty()))
                {
                    break entry.clone();
                }
            }
            job.pause(|| {
                c.send_once(&Call::new(
                    "POST",
                    join_url(&self.base_url, "interrupt"),
                    Body::Empty,
                ));
                c.send_once(&Call::post_json(
                    join_url(&self.base_url, "queue"),
                    json!({"delete": [id]}),
                ));
            })?;
        };
        let video = find_video(&entry["outputs"]).ok_or_else(|| {
            c.error(format!(
                "workflow {id} finished without an MP4 among its outputs"
            ))
        })?;
        let query = format!(
            "view?filename={}&subfolder={}&type={}",
            encode(text_at(c, &video, "/filename")?),
            encode(video.get("subfolder").and_then(Value::as_str).unwrap_or("")),
            encode(
                video
                    .get("type")
                    .and_then(Value::as_str)
                    .unwrap_or("output")
            ),
        );
        Ok(Generated {
            source: VideoSource::Call(Call::get(join_url(&self.base_url, &query))),
            request: body,
            answer: json!({"prompt_id": id, "output": video}),
        })
    }
}

/// The first output file that is an MP4, from any node and any list
/// (`gifs` for VideoHelperSuite, `videos`, `images`).
fn find_video(outputs: &Value) -> Option<Value> {
    outputs.as_object()?.values().find_map(|node| {
        node.as_object()?.values().find_map(|list| {
            list.as_array()?
                .iter()
                .find(|f| {
                    f.get("filename")
                        .and_then(Value::as_str)
                        .is_some_and(|n| n.to_lowercase().ends_with(".mp4"))
                })
                .cloned()
        })
    })
}

enum Field<'a> {
    Text {
        name: &'a str,
        value: &'a str,
    },
    File {
        name: &'a str,
        file: &'a str,
        mime: &'a str,
        bytes: &'a [u8],
    },
}

/// A `multipart/form-data` body and its content type.
fn multipart(fields: &[Field]) -> (String, Vec<u8>) {
    let boundary = format!("----physical-agent-{:016x}", rand::random::<u64>());
    let mut out = Vec::new();
    for f in fields {
        out.extend_from_slice(format!("--{boundary}\r\n").as_bytes());
        match f {
            Field::Text { name, value } => {
                out.extend_from_slice(
                    format!("Content-Disposition: form-data; name=\"{name}\"\r\n\r\n{value}\r\n")
                        .as_bytes(),
                );
            }
            Field::File {
                name,
                file,
                mime,
                bytes,
            } => {
                out.extend_from_slice(
                    format!(
                        "Content-Disposition: form-data; name=\"{name}\"; filename=\"{file}\"\r\nContent-Type: {mime}\r\n\r\n"
                    )
                    .as_bytes(),
                );
                out.extend_from_slice(bytes);
                out.extend_from_slice(b"\r\n");
            }
        }
    }
    out.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={boundary}"), out)
}

/// Percent-encoding of a query value.
fn encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_mp4_among_outputs_and_encodes_queries() {
        let outputs = json!({
            "9": {"images": [{"filename": "frame.png", "subfolder": "", "type": "output"}]},
            "12": {"gifs": [{"filename": "wan 00001.mp4", "subfolder": "v", "type": "output"}]},
        });
        assert_eq!(find_video(&outputs).unwrap()["filename"], "wan 00001.mp4");
        assert_eq!(encode("wan 00001.mp4"), "wan%2000001.mp4");
        assert!(find_video(&json!({})).is_none());
    }
}
