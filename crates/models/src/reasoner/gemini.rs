//! Gemini's native `generateContent`.

use serde_json::{json, Value};

use super::{join_url, ChatApi, Part, Role, Turn};
use crate::http::Call;

/// `POST {base}/v1beta/models/{model}:generateContent`.
pub struct GeminiGenerateContent {
    /// Base URL, e.g. `https://generativelanguage.googleapis.com`.
    pub base_url: String,
    /// Model name, e.g. `gemini-2.5-flash`.
    pub model: String,
    /// Most tokens in an answer.
    pub max_tokens: u32,
}

impl ChatApi for GeminiGenerateContent {
    fn provider(&self) -> &'static str {
        "gemini"
    }

    fn model(&self) -> &str {
        &self.model
    }

    fn request(&self, system: &str, turns: &[Turn]) -> Call {
        let contents: Vec<Value> = turns
            .iter()
            .map(|t| {
                json!({
                    "role": if t.role == Role::User { "user" } else { "model" },
                    "parts": t.parts.iter().map(|p| match p {
                        Part::Text(s) => json!({"text": s}),
                        Part::Image(img) => json!({
                            "inline_data": {"mime_type": img.mime, "data": img.base64()},
                        }),
                    }).collect::<Vec<_>>(),
                })
            })
            .collect();
        let body = json!({
            "systemInstruction": {"parts": [{"text": system}]},
            "contents": contents,
            "generationConfig": {
                "temperature": 0,
                "maxOutputTokens": self.max_tokens,
                "responseMimeType": "application/json",
            },
        });
        let url = join_url(
            &self.base_url,
            &format!("v1beta/models/{}:generateContent", self.model),
        );
        Call::post_json(url, body)
    }

    fn answer_text(&self, reply: &Value) -> Result<String, String> {
        let Some(candidate) = reply.pointer("/candidates/0") else {
            let block = reply
                .pointer("/promptFeedback/blockReason")
                .and_then(Value::as_str)
                .unwrap_or("no candidates");
            return Err(format!("the request was blocked: {block}"));
        };
        let text: String = candidate
            .pointer("/content/parts")
            .and_then(Value::as_array)
            .map(|parts| {
                parts
                    .iter()
                    .filter(|p| p.get("thought").and_then(Value::as_bool) != Some(true))
                    .filter_map(|p| p.get("text").and_then(Value::as_str))
                    .collect()
            })
            .unwrap_or_default();
        if text.is_empty() {
            return Err(format!(
                "the answer has no text (finishReason {})",
                candidate.get("finishReason").unwrap_or(&Value::Null)
            ));
        }
        Ok(text)
    }
}
