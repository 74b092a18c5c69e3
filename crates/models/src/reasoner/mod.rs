//! VLM reasoners: the paper's three uses of a vision-language model (task
//! decomposition, constraint-aware video prompts, monitoring) over any chat
//! API, with a corrective re-ask when an answer cannot be used.

mod anthropic;
mod critic;
mod gemini;
mod openai;

pub use anthropic::AnthropicMessages;
pub use critic::{key_frame_grid, VlmCritic};
pub use gemini::GeminiGenerateContent;
pub use openai::OpenAiChat;

use std::time::Instant;

use pa_core::{
    Embodiment, Error, ModelCall, Observation, Plan, Reasoner, Result, Subtask, Verdict,
};
use serde_json::Value;

use crate::answer;
use crate::cache::{digest, CallCache};
use crate::http::{Call, Client};
use crate::media::{summarise_request, EncodedImage, ImageFormat};
use crate::prompts::PromptTemplates;

/// Who speaks a turn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The robot's side: prompts and images.
    User,
    /// The model's earlier answer (kept for the re-ask).
    Assistant,
}

/// A piece of a turn.
#[derive(Clone, Debug)]
pub enum Part {
    /// Text.
    Text(String),
    /// An encoded image.
    Image(EncodedImage),
}

/// One message of a conversation.
#[derive(Clone, Debug)]
pub struct Turn {
    /// Who speaks.
    pub role: Role,
    /// Text and images in order.
    pub parts: Vec<Part>,
}

/// A chat API's wire format: how a conversation becomes a request, and
/// where the answer's text is in the reply.
pub trait ChatApi: Send {
    /// Provider name for records and errors.
    fn provider(&self) -> &'static str;
    /// Model name.
    fn model(&self) -> &str;
    /// The request for `turns` after the system message `system`.
    fn request(&self, system: &str, turns: &[Turn]) -> Call;
    /// The answer's text, or why there is none (refusal, safety block).
    fn answer_text(&self, reply: &Value) -> std::result::Result<String, String>;
}

/// Settings of a VLM reasoner beyond its API.
#[derive(Clone, Debug)]
pub struct VlmSettings {
    /// The prompts.
    pub templates: PromptTemplates,
    /// How images are encoded.
    pub image_format: ImageFormat,
    /// The robot in words, for the prompts.
    pub embodiment: String,
    /// The answer cache.
    pub cache: CallCache,
}

/// A reasoner backed by a vision-language model.
pub struct VlmReasoner {
    api: Box<dyn ChatApi>,
    client: Client,
    settings: VlmSettings,
    plan: Option<Plan>,
    calls: Vec<ModelCall>,
    /// Why earlier attempts were refused, per subtask name.
    feedback: Vec<(String, String)>,
}

const PLAN_SHAPE: &str = r#"{"subtasks": [{"name": "...", "description": "..."}]}"#;
const PROMPT_SHAPE: &str = r#"{"prompt": "..."}"#;
const VERDICT_SHAPE: &str =
    r#"{"verdict": "continue" | "retry" | "replan" | "abort", "reason": "..."}"#;

impl VlmReasoner {
    /// A reasoner speaking `api` through `client`.
    pub fn new(api: Box<dyn ChatApi>, client: Client, settings: VlmSettings) -> Self {
        Self {
            api,
            client,
            settings,
            plan: None,
            calls: Vec::new(),
            feedback: Vec::new(),
        }
    }

    fn image(&self, o: &Observation) -> Result<Part> {
        EncodedImage::encode(&o.image, self.settings.image_format)
            .map(Part::Image)
            .map_err(Error::Reasoner)
    }

    /// Asks, reads the answer with `parse`, and on an unusable answer asks
    /// once more quoting what was wrong.
    fn ask<T>(
        &mut self,
        purpose: &str,
        parts: Vec<Part>,
        shape: &str,
        parse: &dyn Fn(&str) -> std::result::Result<T, String>,
    ) -> Result<T> {
        let mut turns = vec![Turn {
            role: Role::User,
            parts,
        }];
        let first = self.complete(purpose, &turns)?;
        let error = match parse(&first) {
            Ok(v) => return Ok(v),
            Err(e) => e,
        };
        tracing::warn!(
            "{} answered the {purpose} request unusably ({error}); asking again",
            self.api.provider()
        );
        turns.push(Turn {
            role: Role::Assistant,
            parts: vec![Part::Text(first)],
        });
        turns.push(Turn {
            role: Role::User,
            parts: vec![Part::Text(
                self.settings
                    .templates
                    .reask
                    .render(&[("error", &error), ("shape", shape)]),
            )],
        });
        let second = self.complete(&format!("{purpose} (re-ask)"), &turns)?;
        parse(&second).map_err(|e| {
            Error::Reasoner(format!(
                "{} {}: unusable answer to the {purpose} request, also after a corrective re-ask: {e}; the answer was: {}",
                self.api.provider(),
                self.api.model(),
                crate::http::excerpt(&second)
            ))
        })
    }

    /// One model call, through the cache, logged.
    fn complete(&mut self, purpose: &str, turns: &[Turn]) -> Result<String> {
        let system = self.settings.templates.system.text.clone();
        let call = self.api.request(&system, turns);
        let body = match &call.body {
            crate::http::Body::Json(v) => v.clone(),
            _ => Value::Null,
        };
        let body_bytes = serde_json::to_vec(&body).unwrap_or_default();
        let key = digest(&[
            self.api.provider().as_bytes(),
            call.url.as_bytes(),
            &body_bytes,
        ]);
        let started = Instant::now();
        let started_utc = crate::now_utc();
        let cached = self
            .settings
            .cache
            .get(&key, "txt")
            .and_then(|b| String::from_utf8(b).ok());
        let was_cached = cached.is_some();
        let result = match cached {
            Some(text) => Ok(text),
            None => self.client.send_json(&call).and_then(|reply| {
                self.api
                    .answer_text(&reply)
                    .map_err(|e| self.client.error(e))
            }),
        };
        if let (Ok(text), false) = (&result, was_cached) {
            self.settings.cache.put(&key, "txt", text.as_bytes());
        }
        self.calls.push(ModelCall {
            provider: self.api.provider().to_string(),
            model: self.api.model().to_string(),
            started_utc,
            purpose: purpose.to_string(),
            request: serde_json::json!({
                "method": call.method,
                "url": self.client.redact(&call.url),
                "body": summarise_request(&body),
            }),
            answer: result
                .as_ref()
                .map(|t| Value::String(t.clone()))
                .unwrap_or(Value::Null),
            latency_s: started.elapsed().as_secs_f64(),
            cached: was_cached,
            error: result.as_ref().err().map(|e| e.to_string()),
        });
        result.map_err(|e| Error::Reasoner(e.to_string()))
    }

    fn plan_text(&self) -> String {
        match &self.plan {
            Some(p) => p
                .subtasks
                .iter()
                .enumerate()
                .map(|(i, s)| format!("{}. {}", i + 1, s.name))
                .collect::<Vec<_>>()
                .join("; "),
            None => "(none)".to_string(),
        }
    }
}

impl Reasoner for VlmReasoner {
    fn name(&self) -> String {
        format!("{}:{}", self.api.provider(), self.api.model())
    }

    fn plan(&mut self, instruction: &str, now: &Observation) -> Result<Plan> {
        let text = self.settings.templates.decompose.render(&[
            ("instruction", instruction),
            ("embodiment", &self.settings.embodiment),
        ]);
        let parts = vec![self.image(now)?, Part::Text(text)];
        let subtasks = self.ask("plan", parts, PLAN_SHAPE, &answer::parse_plan)?;
        let plan = Plan {
            instruction: instruction.to_string(),
            subtasks,
        };
        self.plan = Some(plan.clone());
        Ok(plan)
    }

    fn video_prompt(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        now: &Observation,
    ) -> Result<String> {
        let plan = self.plan_text();
        let feedback = self
            .feedback
            .iter()
            .filter(|(name, _)| *name == subtask.name)
            .map(|(_, text)| text.as_str())
            .collect::<Vec<_>>();
        let feedback = if feedback.is_empty() {
            "none".to_string()
        } else {
            feedback.join(" ")
        };
        let text = self.settings.templates.video_prompt.render(&[
            ("instruction", instruction),
            ("embodiment", &self.settings.embodiment),
            ("plan", &plan),
            ("subtask", &subtask.name),
            ("subtask_description", &subtask.description),
            ("feedback", &feedback),
        ]);
        let parts = vec![self.image(now)?, Part::Text(text)];
        self.ask(
            "video_prompt",
            parts,
            PROMPT_SHAPE,
            &answer::parse_video_prompt,
        )
    }

    fn judge(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        before: &Observation,
        after: &Observation,
    ) -> Result<Verdict> {
        let plan = self.plan_text();
        let text = self.settings.templates.monitor.render(&[
            ("instruction", instruction),
            ("embodiment", &self.settings.embodiment),
            ("plan", &plan),
            ("subtask", &subtask.name),
            ("subtask_description", &subtask.description),
            ("feedback", ""),
        ]);
        let parts = vec![
            Part::Text("Before:".into()),
            self.image(before)?,
            Part::Text("After:".into()),
            self.image(after)?,
            Part::Text(text),
        ];
        self.ask("judge", parts, VERDICT_SHAPE, &answer::parse_verdict)
    }

    fn drain_calls(&mut self) -> Vec<ModelCall> {
        std::mem::take(&mut self.calls)
    }

    fn feedback(&mut self, subtask: &Subtask, text: &str) {
        // The latest three per subtask are enough to steer the next prompt.
        self.feedback.push((subtask.name.clone(), text.to_string()));
        let mine = self
            .feedback
            .iter()
            .filter(|(n, _)| *n == subtask.name)
            .count();
        if mine > 3 {
            let first = self.feedback.iter().position(|(n, _)| *n == subtask.name);
            if let Some(i) = first {
                self.feedback.remove(i);
            }
        }
    }
}

/// The robot in words for the prompts, from its description, with its name
/// (as the user knows it).
pub fn describe_embodiment(e: &Embodiment) -> String {
    if e.description.is_empty() {
        e.describe()
    } else {
        format!("\"{}\": {}", e.name, e.description)
    }
}

/// `base` with `path` appended, without doubling the slash.
pub(crate) fn join_url(base: &str, path: &str) -> String {
    format!(
        "{}/{}",
        base.trim_end_matches('/'),
        path.trim_start_matches('/')
    )
}
