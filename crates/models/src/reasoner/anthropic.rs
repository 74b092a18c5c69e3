//! Anthropic's messages API.

use serde_json::{json, Value};

use super::{join_url, ChatApi, Part, Role, Turn};
use crate::http::Call;

/// The API version header value this client speaks.
pub const ANTHROPIC_VERSION: &str = "2023-06-01";

/// `POST {base}/v1/messages`.
pub struct AnthropicMessages {
    /// Base URL, e.g. `https://api.anthropic.com`.
    pub base_url: String,
    /// Model name.
    pub model: String,
    /// Most tokens in an answer.
    pub max_tokens: u32,
}

impl ChatApi for AnthropicMessages {
    fn provider(&self) -> &'static str {
        "anthropic"
    }

    fn model(&self) -> &str {
        &self.model
    }

    fn request(&self, system: &str, turns: &[Turn]) -> Call {
        let messages: Vec<Value> = turns
            .iter()
            .map(|t| match t.role {
                Role::User => json!({
                    "role": "user",
                    "content": t.parts.iter().map(|p| match p {
                        Part::Text(s) => json!({"type": "text", "text": s}),
                        Part::Image(img) => json!({
                            "type": "image",
                            "source": {"type": "base64", "media_type": img.mime, "data": img.base64()},
                        }),
                    }).collect::<Vec<_>>(),
                }),
                Role::Assistant => json!({
                    "role": "assistant",
                    "content": super::openai::text_of(&t.parts),
                }),
            })
            .collect();
        let body = json!({
            "model": self.model,
            "max_tokens": self.max_tokens,
            "temperature": 0,
            "system": system,
            "messages": messages,
        });
        Call::post_json(join_url(&self.base_url, "v1/messages"), body)
            .header("anthropic-version", ANTHROPIC_VERSION)
    }

    fn answer_text(&self, reply: &Value) -> Result<String, String> {
        let text: String = reply
            .get("content")
            .and_then(Value::as_array)
            .map(|blocks| {
                blocks
                    .iter()
                    .filter(|b| b.get("type").and_then(Value::as_str) == Some("text"))
                    .filter_map(|b| b.get("text").and_then(Value::as_str))
                    .collect()
            })
            .unwrap_or_default();
        if text.is_empty() {
            return Err(format!(
                "the answer has no text (stop_reason {})",
                reply.get("stop_reason").unwrap_or(&Value::Null)
            ));
        }
        Ok(text)
    }
}
