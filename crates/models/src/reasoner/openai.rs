//! OpenAI-compatible chat completions: OpenAI, vLLM, Ollama, llama.cpp's
//! server, OpenRouter, Gemini's compatible endpoint.

use serde_json::{json, Value};

use super::{join_url, ChatApi, Part, Role, Turn};
use crate::http::Call;

/// `POST {base}/chat/completions`, where `base` ends in its API version
/// (`https://api.openai.com/v1`, `http://localhost:11434/v1`); a base with
/// no path gets `/v1`.
pub struct OpenAiChat {
    /// Base URL.
    pub base_url: String,
    /// Model name.
    pub model: String,
    /// Ask for `response_format: json_object` (some local servers lack it).
    pub json_mode: bool,
    /// Most tokens in an answer.
    pub max_tokens: u32,
}

impl OpenAiChat {
    /// The completions endpoint.
    pub fn endpoint(&self) -> String {
        let base = self.base_url.trim_end_matches('/');
        let has_path = base
            .split_once("://")
            .map(|(_, rest)| rest.contains('/'))
            .unwrap_or(false);
        if has_path {
            join_url(base, "chat/completions")
        } else {
            join_url(base, "v1/chat/completions")
        }
    }
}

impl ChatApi for OpenAiChat {
    fn provider(&self) -> &'static str {
        "openai"
    }

    fn model(&self) -> &str {
        &self.model
    }

    fn request(&self, system: &str, turns: &[Turn]) -> Call {
        let mut messages = vec![json!({"role": "system", "content": system})];
        for t in turns {
            messages.push(match t.role {
                Role::User => json!({
                    "role": "user",
                    "content": t.parts.iter().map(|p| match p {
                        Part::Text(s) => json!({"type": "text", "text": s}),
                        Part::Image(img) => json!({
                            "type": "image_url",
                            "image_url": {"url": img.data_uri()},
                        }),
                    }).collect::<Vec<_>>(),
                }),
                Role::Assistant => json!({"role": "assistant", "content": text_of(&t.parts)}),
            });
        }
        let mut body = json!({
            "model": self.model,
            "messages": messages,
            "temperature": 0,
            "max_tokens": self.max_tokens,
        });
        if self.json_mode {
            body["response_format"] = json!({"type": "json_object"});
        }
        Call::post_json(self.endpoint(), body)
    }

    fn answer_text(&self, reply: &Value) -> Result<String, String> {
        let message = reply
            .pointer("/choices/0/message")
            .ok_or("the reply has no choices[0].message")?;
        if let Some(refusal) = message.get("refusal").and_then(Value::as_str) {
            return Err(format!("the model refused: {refusal}"));
        }
        match message.get("content") {
            Some(Value::String(s)) => Ok(s.clone()),
            Some(Value::Array(parts)) => Ok(parts
                .iter()
                .filter_map(|p| p.get("text").and_then(Value::as_str))
                .collect::<Vec<_>>()
                .join("")),
            _ => Err(format!(
                "the reply has no text (finish_reason {})",
                reply
                    .pointer("/choices/0/finish_reason")
                    .unwrap_or(&Value::Null)
            )),
        }
    }
}

pub(super) fn text_of(parts: &[Part]) -> String {
    parts
        .iter()
        .filter_map(|p| match p {
            Part::Text(s) => Some(s.as_str()),
            Part::Image(_) => None,
        })
        .collect::<Vec<_>>()
        .join("\n")
}
