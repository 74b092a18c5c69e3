//! The flags that choose the reasoner and the world model, over a TOML
//! config file: flags win, keys come from the environment only.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use pa_models::{ModelsConfig, ReasonerProvider, WorldModelProvider};

/// Model choice flags shared by the commands that run the loop.
#[derive(Args, Clone, Debug, Default)]
pub struct ModelArgs {
    /// TOML file choosing the models (see the README's "Using real models").
    #[arg(long)]
    config: Option<PathBuf>,
    /// Who plans, prompts and judges: oracle, openai, gemini or anthropic.
    #[arg(long)]
    reasoner: Option<ReasonerProvider>,
    /// Who imagines the videos: sim, replicate, fal, veo, luma or comfyui.
    #[arg(long)]
    world_model: Option<WorldModelProvider>,
    /// The reasoner's model name, e.g. gpt-4o or gemini-2.5-flash.
    #[arg(long)]
    reasoner_model: Option<String>,
    /// The world model's id, e.g. wan-video/wan-2.2-i2v-fast.
    #[arg(long)]
    world_model_id: Option<String>,
    /// The reasoner's base URL (OpenAI-compatible servers: up to /v1).
    #[arg(long)]
    reasoner_base_url: Option<String>,
    /// The world model's base URL.
    #[arg(long)]
    world_model_base_url: Option<String>,
    /// Folder of prompt templates replacing the built-in ones.
    #[arg(long)]
    prompts: Option<PathBuf>,
    /// Send every model call to the service instead of reusing cached answers.
    #[arg(long)]
    no_model_cache: bool,
}

impl ModelArgs {
    /// The config file (if any) with the flags applied; the cache defaults
    /// to `data/model-cache`.
    pub fn resolve(&self, data: &Path) -> Result<ModelsConfig> {
        let mut c = match &self.config {
            Some(path) => ModelsConfig::load(path)?,
            None => ModelsConfig::default(),
        };
        let r = &mut c.reasoner;
        if let Some(p) = self.reasoner {
            r.provider = p;
        }
        set(&mut r.model, &self.reasoner_model);
        set(&mut r.base_url, &self.reasoner_base_url);
        set(&mut r.prompts_dir, &self.prompts);
        let w = &mut c.world_model;
        if let Some(p) = self.world_model {
            w.provider = p;
        }
        set(&mut w.model, &self.world_model_id);
        set(&mut w.base_url, &self.world_model_base_url);
        if self.no_model_cache {
            c.cache.enabled = false;
        }
        c.cache.dir.get_or_insert_with(|| data.join("model-cache"));
        Ok(c)
    }
}

fn set<T: Clone>(field: &mut Option<T>, flag: &Option<T>) {
    if flag.is_some() {
        field.clone_from(flag);
    }
}
