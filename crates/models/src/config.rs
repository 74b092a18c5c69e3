//! Which reasoner and world model a run uses, from a TOML file (`--config`)
//! and flags; API keys only from the environment.

use std::path::{Path, PathBuf};

use pa_core::{Cancel, Embodiment};
use serde::{Deserialize, Serialize};

use crate::cache::CallCache;
use crate::http::{is_local, Client, HttpSettings, Secret};
use crate::media::ImageFormat;
use crate::prompts::PromptTemplates;
use crate::reasoner::{
    describe_embodiment, AnthropicMessages, ChatApi, GeminiGenerateContent, OpenAiChat, VlmCritic,
    VlmReasoner, VlmSettings,
};
use crate::world_model::{
    ComfyUi, ComfyUiNodes, Fal, Luma, RemoteWorldModel, Replicate, Veo, VideoApi, VideoSettings,
};

/// Who plans, prompts and judges.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReasonerProvider {
    /// The simulator's ground-truth stand-in (no model, no key).
    #[default]
    Oracle,
    /// Any OpenAI-compatible chat-completions server.
    Openai,
    /// Gemini's native API.
    Gemini,
    /// Anthropic's messages API.
    Anthropic,
}

/// Who imagines the videos.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WorldModelProvider {
    /// The embedded world's imagination (no model, no key).
    #[default]
    Sim,
    /// Replicate predictions (Wan 2.2 by default).
    Replicate,
    /// fal's queue.
    Fal,
    /// Veo through the Gemini API.
    Veo,
    /// Luma Dream Machine.
    Luma,
    /// A local ComfyUI server.
    Comfyui,
}

macro_rules! word_enum {
    ($t:ty, $($v:ident = $w:literal),+) => {
        impl std::str::FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s.to_lowercase().as_str() {
                    $($w => Ok(Self::$v),)+
                    _ => Err(format!("unknown \"{s}\"; expected one of {}", [$($w),+].join(", "))),
                }
            }
        }
        impl $t {
            /// The word used in files and flags.
            pub fn as_str(self) -> &'static str {
                match self { $(Self::$v => $w,)+ }
            }
        }
    };
}
word_enum!(
    ReasonerProvider,
    Oracle = "oracle",
    Openai = "openai",
    Gemini = "gemini",
    Anthropic = "anthropic"
);
word_enum!(
    WorldModelProvider,
    Sim = "sim",
    Replicate = "replicate",
    Fal = "fal",
    Veo = "veo",
    Luma = "luma",
    Comfyui = "comfyui"
);

/// The `[reasoner]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReasonerConfig {
    /// Which API.
    pub provider: ReasonerProvider,
    /// Model name (each provider has a default).
    pub model: Option<String>,
    /// Base URL (each provider has a default).
    pub base_url: Option<String>,
    /// Environment variable holding the key, instead of the provider's usual one.
    pub api_key_env: Option<String>,
    /// How images are sent.
    pub image_format: ImageFormat,
    /// Folder whose template files replace the built-in prompts.
    pub prompts_dir: Option<PathBuf>,
    /// Ask OpenAI-compatible servers for a JSON object answer.
    pub json_mode: bool,
    /// Most tokens per answer.
    pub max_tokens: u32,
    /// The robot in words for the prompts (by default from the embodiment).
    pub embodiment_description: Option<String>,
    /// Most requests a minute to the provider, shared by every episode in
    /// flight in this process (none by default).
    pub requests_per_minute: Option<f64>,
}

impl Default for ReasonerConfig {
    fn default() -> Self {
        Self {
            provider: ReasonerProvider::Oracle,
            model: None,
            base_url: None,
            api_key_env: None,
            image_format: ImageFormat::Png,
            prompts_dir: None,
            json_mode: true,
            max_tokens: 1024,
            embodiment_description: None,
            requests_per_minute: None,
        }
    }
}

/// The `[world_model]` table.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldModelConfig {
    /// Which service.
    pub provider: WorldModelProvider,
    /// Model or app id (each provider has a default).
    pub model: Option<String>,
    /// Base URL (each provider has a default).
    pub base_url: Option<String>,
    /// Environment variable holding the key, instead of the provider's usual one.
    pub api_key_env: Option<String>,
    /// ComfyUI: the workflow file in API format.
    pub workflow: Option<PathBuf>,
    /// ComfyUI: where the inputs go.
    pub comfyui: ComfyUiNodes,
    /// What each generation asks for.
    pub video: VideoSettings,
    /// Most requests a minute to the service (submissions, polls and
    /// downloads alike), shared by every episode in flight in this process.
    pub requests_per_minute: Option<f64>,
}

/// The `[cache]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CacheConfig {
    /// Reuse answers to identical requests.
    pub enabled: bool,
    /// Where answers are kept (the command line's default: `DATA/model-cache`).
    pub dir: Option<PathBuf>,
}

impl Default for CacheConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dir: None,
        }
    }
}

/// Everything about the models of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelsConfig {
    /// The reasoner.
    pub reasoner: ReasonerConfig,
    /// The world model.
    pub world_model: WorldModelConfig,
    /// Timeouts and retries.
    pub http: HttpSettings,
    /// The answer cache.
    pub cache: CacheConfig,
}

/// Refuses a rate that is not a positive number of requests a minute.
fn check_rate(rate: Option<f64>, refusal: &'static str) -> Result<(), ConfigError> {
    match rate {
        Some(r) if !(r > 0.0 && r.is_finite()) => Err(ConfigError::Invalid(refusal)),
        _ => Ok(()),
    }
}

/// A provider's defaults.
struct Defaults {
    base_url: &'static str,
    model: &'static str,
    key_env: Option<&'static str>,
    /// Header name and the prefix before the key.
    auth: (&'static str, &'static str),
}

fn reasoner_defaults(p: ReasonerProvider) -> Option<Defaults> {
    Some(match p {
        ReasonerProvider::Oracle => return None,
        ReasonerProvider::Openai => Defaults {
            base_url: "https://api.openai.com/v1",
            model: "gpt-4o",
            key_env: Some("OPENAI_API_KEY"),
            auth: ("Authorization", "Bearer "),
        },
        ReasonerProvider::Gemini => Defaults {
            base_url: "https://generativelanguage.googleapis.com",
            model: "gemini-2.5-flash",
            key_env: Some("GEMINI_API_KEY"),
            auth: ("x-goog-api-key", ""),
        },
        ReasonerProvider::Anthropic => Defaults {
            base_url: "https://api.anthropic.com",
            model: "claude-sonnet-4-5",
            key_env: Some("ANTHROPIC_API_KEY"),
            auth: ("x-api-key", ""),
        },
    })
}

fn world_model_defaults(p: WorldModelProvider) -> Option<Defaults> {
    Some(match p {
        WorldModelProvider::Sim => return None,
        WorldModelProvider::Replicate => Defaults {
            base_url: "https://api.replicate.com",
            model: "wan-video/wan-2.2-i2v-fast",
            key_env: Some("REPLICATE_API_TOKEN"),
            auth: ("Authorization", "Bearer "),
        },
        WorldModelProvider::Fal => Defaults {
            base_url: "https://queue.fal.run",
            model: "fal-ai/wan/v2.2-a14b/image-to-video",
            key_env: Some("FAL_KEY"),
            auth: ("Authorization", "Key "),
        },
        WorldModelProvider::Veo => Defaults {
            base_url: "https://generativelanguage.googleapis.com",
            model: "veo-3.0-fast-generate-001",
            key_env: Some("GEMINI_API_KEY"),
            auth: ("x-goog-api-key", ""),
        },
        WorldModelProvider::Luma => Defaults {
            base_url: "https://api.lumalabs.ai",
            model: "ray-2",
            key_env: Some("LUMA_API_KEY"),
            auth: ("Authorization", "Bearer "),
        },
        WorldModelProvider::Comfyui => Defaults {
            base_url: "http://127.0.0.1:8188",
            model: "workflow",
            key_env: None,
            auth: ("Authorization", "Bearer "),
        },
    })
}

/// Reads environment variables; tests pass their own.
pub type Env<'a> = &'a dyn Fn(&str) -> Option<String>;

/// Why a models config cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A file (the config, a workflow) could not be read or parsed.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What was wrong, with the field where the parser names one.
        message: String,
    },
    /// A remote service's key is not in the environment.
    #[error("the {what} at {base_url} needs an API key: set {var} in the environment{hint}")]
    MissingKey {
        /// The stage and provider.
        what: String,
        /// The service.
        base_url: String,
        /// The variable to set.
        var: String,
        /// How to name another variable, where that applies.
        hint: &'static str,
    },
    /// A prompt template folder that cannot be used.
    #[error("{0}")]
    Prompts(String),
    /// A setting out of its range.
    #[error("{0}")]
    Invalid(&'static str),
}

/// The process environment.
pub fn process_env(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.trim().is_empty())
}

/// The authentication headers for a provider at `base_url`. A remote
/// service without its key is an error naming the variable to set; a local
/// server (localhost) gets a key only when `api_key_env` names one.
fn auth(
    what: &str,
    d: &Defaults,
    base_url: &str,
    api_key_env: Option<&str>,
    env: Env,
) -> Result<Vec<(String, Secret)>, ConfigError> {
    let var = api_key_env.or(d.key_env);
    let value = match var {
        Some(var) if api_key_env.is_some() || !is_local(base_url) => env(var),
        _ => None,
    };
    match (value, var) {
        (Some(key), _) => Ok(vec![(
            d.auth.0.to_string(),
            Secret::new(format!("{}{}", d.auth.1, key.trim())),
        )]),
        (None, Some(var)) if !is_local(base_url) => Err(ConfigError::MissingKey {
            what: what.to_string(),
            base_url: base_url.to_string(),
            var: var.to_string(),
            hint: if api_key_env.is_none() {
                " (or name another variable with api_key_env)"
            } else {
                ""
            },
        }),
        (None, _) => Ok(Vec::new()),
    }
}

impl ModelsConfig {
    /// Reads a config file; errors name the file, the field and what was expected.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file = |message: String| ConfigError::File {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file(e.to_string()))?;
        toml::from_str(&text).map_err(|e| file(e.to_string()))
    }

    /// The answer cache this config asks for.
    pub fn call_cache(&self) -> CallCache {
        if self.cache.enabled {
            CallCache::at(
                self.cache
                    .dir
                    .clone()
                    .unwrap_or_else(|| PathBuf::from("data/model-cache")),
            )
        } else {
            CallCache::off()
        }
    }

    /// Checks keys, prompt files and workflows before any work starts.
    pub fn check(&self, env: Env) -> Result<(), ConfigError> {
        self.reasoner_parts(env)?;
        self.world_model_parts(env)?;
        Ok(())
    }

    #[allow(clippy::type_complexity)]
    fn reasoner_parts(
        &self,
        env: Env,
    ) -> Result<
        Option<(
            Box<dyn ChatApi>,
            String,
            Vec<(String, Secret)>,
            PromptTemplates,
        )>,
        ConfigError,
    > {
        let r = &self.reasoner;
        let Some(d) = reasoner_defaults(r.provider) else {
            return Ok(None);
        };
        let base = r.base_url.clone().unwrap_or_else(|| d.base_url.to_string());
        let model = r.model.clone().unwrap_or_else(|| d.model.to_string());
        let auth = auth(
            &format!("{} reasoner", r.provider.as_str()),
            &d,
            &base,
            r.api_key_env.as_deref(),
            env,
        )?;
        check_rate(
            r.requests_per_minute,
            "reasoner.requests_per_minute must be a positive number of requests a minute",
        )?;
        let templates =
            PromptTemplates::load(r.prompts_dir.as_deref()).map_err(ConfigError::Prompts)?;
        let api: Box<dyn ChatApi> = match r.provider {
            ReasonerProvider::Openai => Box::new(OpenAiChat {
                base_url: base.clone(),
                model,
                json_mode: r.json_mode,
                max_tokens: r.max_tokens,
            }),
            ReasonerProvider::Gemini => Box::new(GeminiGenerateContent {
                base_url: base.clone(),
                model,
                max_tokens: r.max_tokens,
            }),
            ReasonerProvider::Anthropic => Box::new(AnthropicMessages {
                base_url: base.clone(),
                model,
                max_tokens: r.max_tokens,
            }),
            ReasonerProvider::Oracle => unreachable!("no defaults for the oracle"),
        };
        Ok(Some((api, base, auth, templates)))
    }

    #[allow(clippy::type_complexity)]
    fn world_model_parts(
        &self,
        env: Env,
    ) -> Result<Option<(Box<dyn VideoApi>, String, Vec<(String, Secret)>)>, ConfigError> {
        let w = &self.world_model;
        let Some(d) = world_model_defaults(w.provider) else {
            return Ok(None);
        };
        let base = w.base_url.clone().unwrap_or_else(|| d.base_url.to_string());
        let model = w.model.clone().unwrap_or_else(|| d.model.to_string());
        let auth = auth(
            &format!("{} world model", w.provider.as_str()),
            &d,
            &base,
            w.api_key_env.as_deref(),
            env,
        )?;
        check_rate(
            w.requests_per_minute,
            "world_model.requests_per_minute must be a positive number of requests a minute",
        )?;
        let v = &w.video;
        if v.num_frames == 0 || v.fps == 0 {
            return Err(ConfigError::Invalid(
                "world_model.video: num_frames and fps must be at least 1",
            ));
        }
        if !(v.poll_interval_s >= 0.0 && v.generation_timeout_s > 0.0) {
            return Err(ConfigError::Invalid(
                "world_model.video: poll_interval_s must be >= 0 and generation_timeout_s > 0",
            ));
        }
        let api: Box<dyn VideoApi> = match w.provider {
            WorldModelProvider::Replicate => Box::new(Replicate {
                base_url: base.clone(),
                model,
            }),
            WorldModelProvider::Fal => Box::new(Fal {
                base_url: base.clone(),
                app: model,
            }),
            WorldModelProvider::Veo => Box::new(Veo {
                base_url: base.clone(),
                model,
            }),
            WorldModelProvider::Luma => Box::new(Luma {
                base_url: base.clone(),
                model,
            }),
            WorldModelProvider::Comfyui => {
                let path = w.workflow.as_ref().ok_or(ConfigError::Invalid(
                    "the comfyui world model needs world_model.workflow: a workflow file in API format",
                ))?;
                let file = |message: String| ConfigError::File {
                    path: path.clone(),
                    message,
                };
                let text = std::fs::read_to_string(path).map_err(|e| file(e.to_string()))?;
                let workflow =
                    serde_json::from_str(&text).map_err(|e| file(format!("not JSON: {e}")))?;
                let comfy = ComfyUi {
                    base_url: base.clone(),
                    workflow,
                    nodes: w.comfyui.clone(),
                    client_id: format!("physical-agent-{}", std::process::id()),
                };
                comfy
                    .check()
                    .map_err(|e| file(format!("(world_model.comfyui) {e}")))?;
                Box::new(comfy)
            }
            WorldModelProvider::Sim => unreachable!("no defaults for the simulated world model"),
        };
        Ok(Some((api, base, auth)))
    }

    /// The VLM reasoner, or `None` for the oracle.
    pub fn build_reasoner(
        &self,
        embodiment: &Embodiment,
        cancel: &Cancel,
        env: Env,
    ) -> Result<Option<VlmReasoner>, ConfigError> {
        let Some((api, base, auth, templates)) = self.reasoner_parts(env)? else {
            return Ok(None);
        };
        let client = Client::new(
            api.provider(),
            &base,
            auth,
            self.http.clone(),
            cancel.clone(),
        )
        .with_rate_limit(self.reasoner.requests_per_minute);
        let settings = VlmSettings {
            templates,
            image_format: self.reasoner.image_format,
            embodiment: self
                .reasoner
                .embodiment_description
                .clone()
                .unwrap_or_else(|| describe_embodiment(embodiment)),
            cache: self.call_cache(),
        };
        Ok(Some(VlmReasoner::new(api, client, settings)))
    }

    /// A VLM critic over the reasoner's API (a client of its own, sharing
    /// the provider's rate limit), accepting scores of `threshold` (0 to 1)
    /// and more, or `None` for the oracle, which has no eyes to judge a video.
    pub fn build_critic(
        &self,
        embodiment: &Embodiment,
        cancel: &Cancel,
        env: Env,
        threshold: f64,
    ) -> Result<Option<VlmCritic>, ConfigError> {
        Ok(self
            .build_reasoner(embodiment, cancel, env)?
            .map(|r| VlmCritic::new(r, threshold)))
    }

    /// The remote world model, or `None` for the simulated one.
    pub fn build_world_model(
        &self,
        cancel: &Cancel,
        env: Env,
    ) -> Result<Option<RemoteWorldModel>, ConfigError> {
        let Some((api, base, auth)) = self.world_model_parts(env)? else {
            return Ok(None);
        };
        let client = Client::new(
            api.provider(),
            &base,
            auth,
            self.http.clone(),
            cancel.clone(),
        )
        .with_rate_limit(self.world_model.requests_per_minute);
        Ok(Some(RemoteWorldModel::new(
            api,
            client,
            self.world_model.video.clone(),
            self.call_cache(),
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_with(pairs: &'static [(&'static str, &'static str)]) -> impl Fn(&str) -> Option<String> {
        move |k| {
            pairs
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn the_default_is_the_embedded_world_and_needs_nothing() {
        let c = ModelsConfig::default();
        c.check(&env_with(&[])).unwrap();
        assert!(c
            .build_world_model(&Cancel::new(), &env_with(&[]))
            .unwrap()
            .is_none());
    }

    #[test]
    fn a_missing_key_is_named_before_any_work_and_local_servers_need_none() {
        let mut c = ModelsConfig::default();
        c.reasoner.provider = ReasonerProvider::Openai;
        let e = c.check(&env_with(&[])).unwrap_err().to_string();
        assert!(e.contains("OPENAI_API_KEY"), "{e}");
        c.check(&env_with(&[("OPENAI_API_KEY", "sk-x")])).unwrap();
        c.reasoner.base_url = Some("http://localhost:11434/v1".into());
        c.check(&env_with(&[])).unwrap();
        c.world_model.provider = WorldModelProvider::Fal;
        let e = c.check(&env_with(&[])).unwrap_err().to_string();
        assert!(e.contains("FAL_KEY"), "{e}");
        c.world_model.api_key_env = Some("MY_FAL".into());
        let e = c.check(&env_with(&[])).unwrap_err().to_string();
        assert!(e.contains("MY_FAL") && !e.contains("api_key_env"), "{e}");
    }

    #[test]
    fn config_files_are_read_and_their_errors_name_file_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("models.toml");
        std::fs::write(
            &path,
            "[reasoner]\nprovider = \"gemini\"\nmodel = \"gemini-2.5-pro\"\n\n[world_model]\nprovider = \"replicate\"\n[world_model.video]\nnum_frames = 49\nextra_input = { go_fast = true }\n\n[cache]\nenabled = false\n",
        )
        .unwrap();
        let c = ModelsConfig::load(&path).unwrap();
        assert_eq!(c.reasoner.provider, ReasonerProvider::Gemini);
        assert_eq!(c.world_model.video.num_frames, 49);
        assert_eq!(c.world_model.video.fps, 16);
        assert_eq!(c.world_model.video.extra_input["go_fast"], true);
        assert!(c.call_cache().dir().is_none());
        std::fs::write(&path, "[reasoner]\nprovider = \"gpt5\"\n").unwrap();
        let e = ModelsConfig::load(&path).unwrap_err().to_string();
        assert!(e.contains("models.toml") && e.contains("provider"), "{e}");
        std::fs::write(&path, "[world_model]\nmodle = \"x\"\n").unwrap();
        let e = ModelsConfig::load(&path).unwrap_err().to_string();
        assert!(e.contains("modle"), "{e}");
    }

    #[test]
    fn comfyui_needs_a_workflow_with_the_named_nodes() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = ModelsConfig::default();
        c.world_model.provider = WorldModelProvider::Comfyui;
        assert!(c
            .check(&env_with(&[]))
            .unwrap_err()
            .to_string()
            .contains("workflow"));
        let wf = dir.path().join("wf.json");
        std::fs::write(
            &wf,
            r#"{"6": {"inputs": {"text": ""}}, "52": {"inputs": {"image": ""}}}"#,
        )
        .unwrap();
        c.world_model.workflow = Some(wf);
        c.world_model.comfyui.prompt_node = "6".into();
        c.world_model.comfyui.image_node = "9".into();
        let e = c.check(&env_with(&[])).unwrap_err().to_string();
        assert!(e.contains("\"9\"") && e.contains("52"), "{e}");
        c.world_model.comfyui.image_node = "52".into();
        c.check(&env_with(&[])).unwrap();
    }

    #[test]
    fn provider_words_parse() {
        assert_eq!(
            "OpenAI".parse::<ReasonerProvider>().unwrap(),
            ReasonerProvider::Openai
        );
        assert!("gpt"
            .parse::<ReasonerProvider>()
            .unwrap_err()
            .contains("anthropic"));
        assert_eq!(
            "comfyui".parse::<WorldModelProvider>().unwrap().as_str(),
            "comfyui"
        );
    }
}
