//! The paper's three prompts (task decomposition, constraint-aware video
//! prompt, monitoring), plus the system message, the corrective re-ask and
//! the video critic's,
//! kept as Markdown files a user can read and override. `{{name}}` marks a
//! value filled in at run time.

use std::path::Path;

/// One template: its file name, the text, and the placeholders it may use.
#[derive(Clone, Debug, PartialEq)]
pub struct Template {
    /// File name, e.g. "decompose.md".
    pub file: &'static str,
    /// The text.
    pub text: String,
    /// Placeholders this template may use.
    pub allowed: &'static [&'static str],
}

impl Template {
    /// The text with each `{{key}}` replaced by its value.
    pub fn render(&self, values: &[(&str, &str)]) -> String {
        let mut out = self.text.clone();
        for (k, v) in values {
            out = out.replace(&format!("{{{{{k}}}}}"), v);
        }
        out
    }
}

/// All templates a VLM reasoner uses.
#[derive(Clone, Debug, PartialEq)]
pub struct PromptTemplates {
    /// The system message.
    pub system: Template,
    /// Instruction + scene image -> ordered subtasks.
    pub decompose: Template,
    /// Subtask + current image -> prompt for the world model.
    pub video_prompt: Template,
    /// Before and after images -> continue / retry / replan / abort.
    pub monitor: Template,
    /// Asks again after an unusable answer, quoting the error.
    pub reask: Template,
    /// The before frame and K candidate videos -> a score and reason each.
    pub critic: Template,
}

const SUBTASK_KEYS: &[&str] = &[
    "embodiment",
    "instruction",
    "plan",
    "subtask",
    "subtask_description",
    "feedback",
];

impl Default for PromptTemplates {
    fn default() -> Self {
        let t = |file, text: &str, allowed| Template {
            file,
            text: text.to_string(),
            allowed,
        };
        Self {
            system: t("system.md", include_str!("../prompts/system.md"), &[]),
            decompose: t(
                "decompose.md",
                include_str!("../prompts/decompose.md"),
                &["embodiment", "instruction"],
            ),
            video_prompt: t(
                "video_prompt.md",
                include_str!("../prompts/video_prompt.md"),
                SUBTASK_KEYS,
            ),
            monitor: t(
                "monitor.md",
                include_str!("../prompts/monitor.md"),
                SUBTASK_KEYS,
            ),
            reask: t(
                "reask.md",
                include_str!("../prompts/reask.md"),
                &["error", "shape"],
            ),
            critic: t(
                "critic.md",
                include_str!("../prompts/critic.md"),
                &[
                    "embodiment",
                    "instruction",
                    "plan",
                    "subtask",
                    "subtask_description",
                    "prompt",
                    "count",
                ],
            ),
        }
    }
}

impl PromptTemplates {
    /// The built-in templates, each replaced by `dir/<file>` where that
    /// file exists. A placeholder the template cannot use is an error that
    /// names the file.
    pub fn load(dir: Option<&Path>) -> Result<Self, String> {
        let mut all = Self::default();
        let Some(dir) = dir else { return Ok(all) };
        if !dir.is_dir() {
            return Err(format!("prompt folder {} does not exist", dir.display()));
        }
        for t in all.each_mut() {
            let path = dir.join(t.file);
            if path.exists() {
                t.text = std::fs::read_to_string(&path)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                check_placeholders(t).map_err(|e| format!("{}: {e}", path.display()))?;
            }
        }
        Ok(all)
    }

    /// Writes the built-in templates into `dir`, to start editing from.
    pub fn write_defaults(dir: &Path) -> std::io::Result<Vec<std::path::PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let mut all = Self::default();
        all.each_mut()
            .into_iter()
            .map(|t| {
                let p = dir.join(t.file);
                std::fs::write(&p, &t.text)?;
                Ok(p)
            })
            .collect()
    }

    /// Every template, in the order a run uses them (`prompts` lists
    /// these, `prompts --out` writes these).
    pub fn each(&self) -> [&Template; 6] {
        [
            &self.system,
            &self.decompose,
            &self.video_prompt,
            &self.monitor,
            &self.reask,
            &self.critic,
        ]
    }

    fn each_mut(&mut self) -> [&mut Template; 6] {
        [
            &mut self.system,
            &mut self.decompose,
            &mut self.video_prompt,
            &mut self.monitor,
            &mut self.reask,
            &mut self.critic,
        ]
    }
}

fn check_placeholders(t: &Template) -> Result<(), String> {
    let mut rest = t.text.as_str();
    while let Some(start) = rest.find("{{") {
        let after = &rest[start + 2..];
        let Some(end) = after.find("}}") else {
            return Err("a \"{{\" is never closed".into());
        };
        let key = after[..end].trim();
        if !t.allowed.contains(&key) {
            return Err(format!(
                "unknown placeholder {{{{{key}}}}}; this template can use {}",
                if t.allowed.is_empty() {
                    "none".to_string()
                } else {
                    t.allowed
                        .iter()
                        .map(|k| format!("{{{{{k}}}}}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            ));
        }
        rest = &after[end + 2..];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_templates_use_only_their_placeholders() {
        let mut all = PromptTemplates::default();
        for t in all.each_mut() {
            check_placeholders(t).unwrap();
        }
        let text = all.decompose.render(&[
            ("instruction", "pick the cube"),
            ("embodiment", "a UR3 pair"),
        ]);
        assert!(text.contains("\"pick the cube\"") && !text.contains("{{"));
    }

    #[test]
    fn a_user_folder_overrides_files_and_bad_placeholders_are_named() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("monitor.md"), "Judge {{subtask}} now").unwrap();
        let t = PromptTemplates::load(Some(dir.path())).unwrap();
        assert_eq!(t.monitor.text, "Judge {{subtask}} now");
        assert_eq!(t.decompose, PromptTemplates::default().decompose);
        std::fs::write(dir.path().join("decompose.md"), "Do {{task}}").unwrap();
        let e = PromptTemplates::load(Some(dir.path())).unwrap_err();
        assert!(e.contains("decompose.md") && e.contains("{{task}}"), "{e}");
        assert!(PromptTemplates::load(Some(&dir.path().join("nope"))).is_err());
        let written = PromptTemplates::write_defaults(&dir.path().join("d")).unwrap();
        assert_eq!(written.len(), 6);
        assert!(written.iter().any(|p| p.ends_with("critic.md")));
    }
}
