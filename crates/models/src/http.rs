//! HTTP for model APIs: timeouts, bounded retries with backoff and jitter,
//! `Retry-After`, cancellation, and errors that name the provider and never
//! a secret.

use std::time::{Duration, Instant};

use pa_core::Cancel;
use serde::{Deserialize, Serialize};

/// An API key or token. Never printed, serialised or logged.
#[derive(Clone)]
pub struct Secret(String);

impl Secret {
    /// Wraps a key read from the environment.
    pub fn new(value: impl Into<String>) -> Self {
        Self(value.into())
    }

    /// The key itself, for a request header.
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(***)")
    }
}

/// Timeouts and retry policy of every call.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HttpSettings {
    /// Whole-request timeout, seconds (connect, send, wait, read).
    pub request_timeout_s: f64,
    /// Retries after the first try, on connection errors, 408, 429 and 5xx.
    pub max_retries: u32,
    /// First backoff, seconds; doubled per retry, with jitter.
    pub backoff_initial_s: f64,
    /// Longest backoff, seconds.
    pub backoff_max_s: f64,
    /// Longest wait a `Retry-After` header may ask for, seconds.
    pub retry_after_max_s: f64,
}

impl Default for HttpSettings {
    fn default() -> Self {
        Self {
            request_timeout_s: 120.0,
            max_retries: 4,
            backoff_initial_s: 1.0,
            backoff_max_s: 30.0,
            retry_after_max_s: 120.0,
        }
    }
}

/// A call that failed for good.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{provider}: {}{message}", status.map(|s| format!("HTTP {s}: ")).unwrap_or_default())]
pub struct ModelError {
    /// Which provider.
    pub provider: String,
    /// The HTTP status, when an answer came.
    pub status: Option<u16>,
    /// What went wrong: the service's own message where it gave one.
    pub message: String,
}

impl ModelError {
    /// An error of `provider` without an HTTP status.
    pub fn new(provider: &str, message: impl Into<String>) -> Self {
        Self {
            provider: provider.to_string(),
            status: None,
            message: message.into(),
        }
    }
}

/// A request body.
#[derive(Clone, Debug)]
pub enum Body {
    /// No body.
    Empty,
    /// A JSON document.
    Json(serde_json::Value),
    /// Raw bytes of a content type (multipart uploads).
    Bytes {
        /// The `Content-Type` header.
        content_type: String,
        /// The bytes.
        data: Vec<u8>,
    },
}

/// One request to send.
#[derive(Clone, Debug)]
pub struct Call {
    /// "GET", "POST", "PUT" or "DELETE".
    pub method: &'static str,
    /// Absolute URL.
    pub url: String,
    /// Headers besides authentication.
    pub headers: Vec<(String, String)>,
    /// The body.
    pub body: Body,
}

impl Call {
    /// A GET of `url`.
    pub fn get(url: impl Into<String>) -> Self {
        Self::new("GET", url, Body::Empty)
    }

    /// A POST of JSON to `url`.
    pub fn post_json(url: impl Into<String>, body: serde_json::Value) -> Self {
        Self::new("POST", url, Body::Json(body))
    }

    /// A request of any method.
    pub fn new(method: &'static str, url: impl Into<String>, body: Body) -> Self {
        Self {
            method,
            url: url.into(),
            headers: Vec::new(),
            body,
        }
    }

    /// The same request with one more header.
    pub fn header(mut self, name: &str, value: &str) -> Self {
        self.headers.push((name.to_string(), value.to_string()));
        self
    }
}

/// A successful (2xx) answer.
#[derive(Clone, Debug)]
pub struct Answer {
    /// Status code.
    pub status: u16,
    /// Body bytes.
    pub body: Vec<u8>,
}

/// An HTTP client for one provider. Authentication headers are sent only to
/// the provider's own origin (scheme, host and port of its base URL), so a
/// download link elsewhere never sees the key.
pub struct Client {
    agent: ureq::Agent,
    provider: String,
    origin: String,
    auth: Vec<(String, Secret)>,
    settings: HttpSettings,
    cancel: Cancel,
    rate_limit: Option<std::sync::Arc<crate::rate_limit::RateLimit>>,
}

/// Largest body read into memory (a long video is well below this).
const MAX_BODY_BYTES: u64 = 512 * 1024 * 1024;

impl Client {
    /// A client of `provider` at `base_url`. `auth` are header names with
    /// their secret values, e.g. `("Authorization", "Bearer KEY")`.
    pub fn new(
        provider: &str,
        base_url: &str,
        auth: Vec<(String, Secret)>,
        settings: HttpSettings,
        cancel: Cancel,
    ) -> Self {
        let agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs_f64(
                settings.request_timeout_s.max(0.001),
            )))
            .user_agent(concat!("physical-agent/", env!("CARGO_PKG_VERSION")))
            .build()
            .into();
        Self {
            agent,
            provider: provider.to_string(),
            origin: origin(base_url),
            auth,
            settings,
            cancel,
            rate_limit: None,
        }
    }

    /// The same client keeping to at most `per_minute` requests a minute to
    /// its provider, a limit shared with every other client of the same
    /// origin in this process (`None`: no limit).
    pub fn with_rate_limit(mut self, per_minute: Option<f64>) -> Self {
        self.rate_limit = per_minute.map(|r| crate::rate_limit::shared(&self.origin, r));
        self
    }

    /// The provider's name.
    pub fn provider(&self) -> &str {
        &self.provider
    }

    /// The stop flag this client honours.
    pub fn cancel_flag(&self) -> &Cancel {
        &self.cancel
    }

    /// An error of this provider.
    pub fn error(&self, message: impl Into<String>) -> ModelError {
        ModelError::new(&self.provider, self.redact(&message.into()))
    }

    /// Replaces every secret in `text` with `[redacted]`.
    pub fn redact(&self, text: &str) -> String {
        let mut out = text.to_string();
        for (_, secret) in &self.auth {
            for part in secret.expose().split_whitespace() {
                if part.len() >= 6 {
                    out = out.replace(part, "[redacted]");
                }
            }
        }
        out
    }

    /// Sends `call`, retrying transient failures, and returns a 2xx answer.
    pub fn send(&self, call: &Call) -> Result<Answer, ModelError> {
        let mut tries = 0;
        loop {
            if self.cancel.is_cancelled() {
                return Err(self.error("cancelled"));
            }
            if let Some(limit) = &self.rate_limit {
                let wait = limit.reserve();
                if !wait.is_zero() {
                    tracing::debug!(
                        "{}: {:.2} s to keep to the rate limit",
                        self.provider,
                        wait.as_secs_f64()
                    );
                    if self.cancel.sleep(wait.as_secs_f64()) {
                        return Err(self.error("cancelled"));
                    }
                }
            }
            let (error, wait) = match self.once(call) {
                Ok(Outcome::Done(answer)) => return Ok(answer),
                Ok(Outcome::Failed(error)) => return Err(error),
                Ok(Outcome::Transient(error, retry_after)) => (error, retry_after),
                Err(error) => (error, None),
            };
            if tries >= self.settings.max_retries {
                let mut error = error;
                if tries > 0 {
                    error.message = format!("{} (after {} tries)", error.message, tries + 1);
                }
                return Err(error);
            }
            let backoff = self.backoff(tries);
            let wait = wait.map(|w| w.min(self.settings.retry_after_max_s));
            if let (Some(limit), Some(asked)) = (&self.rate_limit, wait) {
                // The provider asked every request to wait, not only this one.
                limit.hold_off(Duration::from_secs_f64(asked));
            }
            let wait = wait.unwrap_or(backoff);
            tracing::warn!(
                "{}: {}; retrying in {wait:.1} s",
                self.provider,
                error.message
            );
            if self.cancel.sleep(wait) {
                return Err(self.error("cancelled"));
            }
            tries += 1;
        }
    }

    /// Sends `call` once, even when the run is stopping: for the requests
    /// that cancel remote work. Failures are only logged.
    pub fn send_once(&self, call: &Call) {
        match self.once(call) {
            Ok(Outcome::Done(_)) => {}
            Ok(Outcome::Failed(e) | Outcome::Transient(e, _)) | Err(e) => {
                tracing::warn!(
                    "{}: {} {} failed: {e}",
                    self.provider,
                    call.method,
                    strip_query(&call.url)
                )
            }
        }
    }

    /// Sends `call` and parses the answer as JSON.
    pub fn send_json(&self, call: &Call) -> Result<serde_json::Value, ModelError> {
        let answer = self.send(call)?;
        serde_json::from_slice(&answer.body).map_err(|e| {
            self.error(format!(
                "the answer is not JSON ({e}): {}",
                excerpt(&String::from_utf8_lossy(&answer.body))
            ))
        })
    }

    fn backoff(&self, tries: u32) -> f64 {
        let full = (self.settings.backoff_initial_s * 2f64.powi(tries as i32))
            .min(self.settings.backoff_max_s);
        full * (0.5 + 0.5 * rand::random::<f64>())
    }

    fn once(&self, call: &Call) -> Result<Outcome, ModelError> {
        let mut builder = ureq::http::Request::builder()
            .method(call.method)
            .uri(&call.url);
        for (k, v) in &call.headers {
            builder = builder.header(k, v);
        }
        if origin(&call.url) == self.origin {
            for (k, secret) in &self.auth {
                builder = builder.header(k, secret.expose());
            }
        }
        let (content_type, bytes) = match &call.body {
            Body::Empty => (None, Vec::new()),
            Body::Json(v) => (
                Some("application/json".to_string()),
                serde_json::to_vec(v).map_err(|e| self.error(e.to_string()))?,
            ),
            Body::Bytes { content_type, data } => (Some(content_type.clone()), data.clone()),
        };
        if let Some(ct) = content_type {
            builder = builder.header("Content-Type", ct);
        }
        let request = builder
            .body(bytes)
            .map_err(|e| self.error(format!("bad request for {}: {e}", call.url)))?;
        let transport =
            |e: ureq::Error| self.error(format!("{} {}: {e}", call.method, strip_query(&call.url)));
        let started = Instant::now();
        let mut response = self.agent.run(request).map_err(transport)?;
        let status = response.status().as_u16();
        let retry_after = response
            .headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .and_then(parse_retry_after);
        let body = response
            .body_mut()
            .with_config()
            .limit(MAX_BODY_BYTES)
            .read_to_vec()
            .map_err(transport)?;
        tracing::debug!(
            "{} {} {} -> {status} ({} bytes, {:.2} s)",
            self.provider,
            call.method,
            strip_query(&call.url),
            body.len(),
            started.elapsed().as_secs_f64()
        );
        if (200..300).contains(&status) {
            return Ok(Outcome::Done(Answer { status, body }));
        }
        let error = ModelError {
            provider: self.provider.clone(),
            status: Some(status),
            message: self.redact(&error_message(&body)),
        };
        if status == 408 || status == 429 || status >= 500 {
            Ok(Outcome::Transient(error, retry_after))
        } else {
            Ok(Outcome::Failed(error))
        }
    }
}

enum Outcome {
    Done(Answer),
    Failed(ModelError),
    Transient(ModelError, Option<f64>),
}

/// Seconds to wait from a `Retry-After` value: a number of seconds or an
/// HTTP date.
pub fn parse_retry_after(value: &str) -> Option<f64> {
    let value = value.trim();
    if let Ok(s) = value.parse::<f64>() {
        return (s.is_finite() && s >= 0.0).then_some(s);
    }
    let when = chrono::DateTime::parse_from_rfc2822(value).ok()?;
    let wait = (when.with_timezone(&chrono::Utc) - chrono::Utc::now()).num_milliseconds();
    Some((wait.max(0) as f64) / 1000.0)
}

/// The service's own message from an error body: the usual JSON shapes
/// (`error.message`, `error`, `detail`, `message`, `title`), else the text.
pub fn error_message(body: &[u8]) -> String {
    let text = String::from_utf8_lossy(body);
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(body) else {
        return if text.trim().is_empty() {
            "empty body".to_string()
        } else {
            excerpt(&text)
        };
    };
    let pick = |v: &serde_json::Value| -> Option<String> {
        match v {
            serde_json::Value::String(s) => Some(s.clone()),
            serde_json::Value::Object(_) => v
                .get("message")
                .and_then(|m| m.as_str())
                .map(str::to_string),
            serde_json::Value::Array(items) => items.first().and_then(|i| {
                i.get("msg")
                    .or_else(|| i.get("message"))
                    .and_then(|m| m.as_str())
                    .map(str::to_string)
            }),
            _ => None,
        }
    };
    for key in ["error", "detail", "message", "title"] {
        if let Some(m) = v.get(key).and_then(pick) {
            return excerpt(&m);
        }
    }
    excerpt(&text)
}

/// At most 300 characters of `text`, on one line.
pub fn excerpt(text: &str) -> String {
    let one_line: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if one_line.chars().count() > 300 {
        format!("{}...", one_line.chars().take(300).collect::<String>())
    } else {
        one_line
    }
}

/// Scheme, host and port of `url`, e.g. "https://api.replicate.com:443".
pub fn origin(url: &str) -> String {
    let (scheme, rest) = url.split_once("://").unwrap_or(("", url));
    let authority = rest.split(['/', '?', '#']).next().unwrap_or("");
    let authority = authority.rsplit('@').next().unwrap_or("").to_lowercase();
    let scheme = scheme.to_lowercase();
    if authority.contains(':') && !authority.ends_with(']') {
        format!("{scheme}://{authority}")
    } else {
        let port = if scheme == "https" { 443 } else { 80 };
        format!("{scheme}://{authority}:{port}")
    }
}

/// Whether `url` points at this machine (a local server needs no key).
pub fn is_local(url: &str) -> bool {
    let o = origin(url);
    let host = o
        .split_once("://")
        .map(|(_, h)| h)
        .unwrap_or(&o)
        .rsplit_once(':')
        .map(|(h, _)| h)
        .unwrap_or("");
    matches!(host, "localhost" | "127.0.0.1" | "[::1]" | "0.0.0.0")
}

fn strip_query(url: &str) -> &str {
    url.split('?').next().unwrap_or(url)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origins_compare_scheme_host_and_port() {
        assert_eq!(
            origin("https://api.replicate.com/v1/x"),
            "https://api.replicate.com:443"
        );
        assert_eq!(
            origin("http://127.0.0.1:8188/view?x=1"),
            "http://127.0.0.1:8188"
        );
        assert_ne!(
            origin("https://api.replicate.com/v1"),
            origin("https://replicate.delivery/x.mp4")
        );
        assert!(is_local("http://localhost:11434/v1"));
        assert!(!is_local("https://api.openai.com/v1"));
    }

    #[test]
    fn retry_after_takes_seconds_and_dates() {
        assert_eq!(parse_retry_after("3"), Some(3.0));
        assert_eq!(parse_retry_after("-1"), None);
        assert_eq!(
            parse_retry_after("Wed, 21 Oct 2015 07:28:00 GMT"),
            Some(0.0)
        );
        assert_eq!(parse_retry_after("soon"), None);
    }

    #[test]
    fn error_messages_come_from_the_usual_shapes() {
        assert_eq!(
            error_message(br#"{"error":{"message":"bad key","type":"auth"}}"#),
            "bad key"
        );
        assert_eq!(
            error_message(br#"{"detail":"Invalid version"}"#),
            "Invalid version"
        );
        assert_eq!(
            error_message(br#"{"detail":[{"msg":"field required"}]}"#),
            "field required"
        );
        assert_eq!(error_message(b"<html>502</html>"), "<html>502</html>");
        assert_eq!(error_message(b""), "empty body");
    }

    #[test]
    fn secrets_are_redacted_and_never_debug_printed() {
        let c = Client::new(
            "x",
            "https://h",
            vec![("Authorization".into(), Secret::new("Bearer sk-abcdef123"))],
            HttpSettings::default(),
            Cancel::new(),
        );
        assert_eq!(c.redact("key sk-abcdef123 used"), "key [redacted] used");
        assert_eq!(format!("{:?}", Secret::new("sk-abcdef123")), "Secret(***)");
    }
}
