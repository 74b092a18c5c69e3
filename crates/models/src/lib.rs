//! Foundation models over their real APIs.
//!
//! Reasoners ([`reasoner`]) send the paper's three prompts (task
//! decomposition, constraint-aware video prompt, monitoring) to a VLM and
//! read its JSON answers defensively ([`answer`]); world models
//! ([`world_model`]) send the current frame and prompt to an image-to-video
//! service and decode the MP4 it returns. All calls share one HTTP layer
//! ([`http`]: timeouts, retries, cancellation, secrets kept out of errors)
//! and an on-disk answer cache ([`cache`]). [`config`] reads the choice of
//! models from a TOML file and the environment.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod answer;
pub mod cache;
pub mod config;
pub mod http;
pub mod media;
pub mod prompts;
pub mod rate_limit;
pub mod reasoner;
pub mod world_model;

pub use cache::CallCache;
pub use config::{ModelsConfig, ReasonerProvider, WorldModelProvider};
pub use http::{HttpSettings, ModelError, Secret};
pub use prompts::PromptTemplates;
pub use reasoner::{VlmCritic, VlmReasoner};
pub use world_model::RemoteWorldModel;

/// The current time as RFC 3339 UTC with microseconds.
pub(crate) fn now_utc() -> String {
    chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Micros, true)
}
