//! Where the command line finds embodiments and tasks by name.

use anyhow::{anyhow, Result};
use pa_core::Embodiment;
use pa_sim::Task;

/// The embodiment called `name`: a shipped one (`ur3-bimanual`, `g1`,
/// `gr1`) or the path of an embodiment file.
pub fn embodiment(name: &str) -> Result<Embodiment> {
    Ok(pa_embodiment::find(name)?)
}

/// The robot and the camera view a command works with, shared by `run`,
/// `adapter collect` and `tasks --render`.
#[derive(clap::Args, Clone, Debug)]
pub struct EmbodimentArgs {
    /// Embodiment: a shipped one (ur3-bimanual, g1, gr1) or the path of an
    /// embodiment file.
    #[arg(long, default_value = pa_sim::ur3::NAME)]
    pub embodiment: String,
    /// Camera view: third-person or egocentric (or a view of your own file).
    #[arg(long, default_value = "third-person")]
    pub view: String,
}

/// The skeleton edges of a known embodiment, for keypoint overlays.
pub fn skeleton(name: &str) -> Option<Vec<(usize, usize)>> {
    embodiment(name).ok().map(|e| e.skeleton_edges())
}

/// The task named by `text`, or an error listing the known ones.
pub fn task(text: &str) -> Result<Task> {
    Task::find(text)
        .ok_or_else(|| anyhow!("unknown task \"{text}\"; known tasks:\n{}", task_listing()))
}

/// The tasks `text` names: one task, or every task of a suite
/// (`rlbench2`, `physical`).
pub fn tasks(text: &str) -> Result<Vec<Task>> {
    match pa_sim::Suite::find(text) {
        Some(suite) => Ok(suite.tasks()),
        None => task(text).map(|t| vec![t]),
    }
}

/// One line per task: short name, suite, id, instruction, what varies and
/// what success means.
pub fn task_listing() -> String {
    // Columns as wide as their longest entry.
    let infos: Vec<_> = Task::ALL.iter().map(|t| t.info()).collect();
    let quoted: Vec<String> = infos
        .iter()
        .map(|i| format!("\"{}\"", i.instruction))
        .collect();
    let id_w = infos.iter().map(|i| i.id.len()).max().unwrap_or(2);
    let short_w = infos.iter().map(|i| i.short.len()).max().unwrap_or(5);
    let instruction_w = quoted.iter().map(String::len).max().unwrap_or(11);
    let mut s = format!(
        "  {:<short_w$} {:<9} {:<id_w$} {:<instruction_w$} {}\n",
        "short", "suite", "id", "instruction", "success (varies: ...)"
    );
    for (i, instruction) in infos.iter().zip(&quoted) {
        s.push_str(&format!(
            "  {:<short_w$} {:<9} {:<id_w$} {:<instruction_w$} {} (varies: {})\n",
            i.short,
            i.suite.id(),
            i.id,
            instruction,
            i.success_condition,
            i.variations
        ));
    }
    s.push_str(&format!(
        "  suites: {} (run --task SUITE runs each of its tasks once)\n",
        pa_sim::Suite::ALL.map(|s| s.id()).join(", ")
    ));
    s
}
