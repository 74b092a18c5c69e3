//! The index page of an evaluation folder: its report (tables), its plots,
//! and every episode with a link to its run page.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use pa_eval::experiment::{EpisodeResult, Outcome};

use crate::html::{data_uri, esc, page};
use crate::run_page::write_run_report;
use crate::ReportError;

/// Gives the skeleton edges of an embodiment by name, for overlays.
pub type SkeletonOf<'a> = &'a dyn Fn(&str) -> Option<Vec<(usize, usize)>>;

/// Whether the index page builds the run pages that are missing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunPages {
    /// Each episode's missing page is built first (from what its folder
    /// kept), and linked.
    BuildMissing,
    /// Pages already built are linked, other runs link to their folder:
    /// an experiment recorded minimally builds none until asked.
    LinkExisting,
}

/// Writes `index.html` into the evaluation folder `dir` (one that holds
/// `results.json`), with each episode's run page as `pages` says.
pub fn write_eval_report(
    dir: &Path,
    skeleton_of: SkeletonOf,
    pages: RunPages,
) -> Result<PathBuf, ReportError> {
    let results_path = dir.join("results.json");
    let text = std::fs::read_to_string(&results_path)
        .map_err(|_| ReportError::NotAnEvaluation(dir.to_path_buf()))?;
    let results: Vec<EpisodeResult> =
        serde_json::from_str(&text).map_err(|e| ReportError::Broken {
            path: results_path.clone(),
            message: e.to_string(),
        })?;
    let mut b = String::new();
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| dir.display().to_string());
    let _ = write!(b, "<h1>Evaluation: {}</h1>", esc(&name));
    let errors = results.iter().filter(|r| r.errored()).count();
    let successes = results.iter().filter(|r| r.success && !r.errored()).count();
    let _ = write!(
        b,
        "<section data-section=\"summary\"><p>{} episodes: {successes} successes, {} failures, {errors} ended in an error.</p></section>",
        results.len(),
        results.len() - successes - errors
    );
    if let Ok(md) = std::fs::read_to_string(dir.join("report.md")) {
        let mut options = pulldown_cmark::Options::empty();
        options.insert(pulldown_cmark::Options::ENABLE_TABLES);
        let mut html = String::new();
        pulldown_cmark::html::push_html(&mut html, pulldown_cmark::Parser::new_ext(&md, options));
        let _ = write!(b, "<section data-section=\"report\">{html}</section>");
    }
    let mut plots: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "png"))
                .collect()
        })
        .unwrap_or_default();
    plots.sort();
    if !plots.is_empty() {
        b.push_str("<section data-section=\"plots\"><h2>Plots</h2><div class=\"row\">");
        for p in plots {
            if let Ok(bytes) = std::fs::read(&p) {
                let file = p
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .to_string();
                let _ = write!(
                    b,
                    "<figure><img style=\"max-width:560px\" alt=\"{0}\" src=\"{1}\"><figcaption>{0}</figcaption></figure>",
                    esc(&file),
                    data_uri("image/png", &bytes)
                );
            }
        }
        b.push_str("</div></section>");
    }
    b.push_str("<section data-section=\"episodes\"><h2>Episodes</h2><table><tr><th>method</th><th>task</th><th>embodiment</th><th>view</th><th>seed</th><th>outcome</th><th>attempts</th><th>executions</th><th>wall time</th><th>run</th></tr>");
    for r in &results {
        let link = match locate(dir, &r.run_dir) {
            Some(run) => {
                if !run.join("report.html").exists() && pages == RunPages::BuildMissing {
                    let edges = skeleton_of(&r.embodiment);
                    write_run_report(&run, edges.as_deref())?;
                }
                if run.join("report.html").exists() {
                    let rel = relative(dir, &run.join("report.html"));
                    format!("<a href=\"{}\">report</a>", esc(&rel))
                } else {
                    format!(
                        "<a href=\"{}\" title=\"physical-agent report {} builds its page\">folder</a>",
                        esc(&relative(dir, &run)),
                        esc(&run.display().to_string())
                    )
                }
            }
            _ => "<span class=\"muted\">missing</span>".to_string(),
        };
        let (badge, said, why) = match r.outcome() {
            Outcome::Success => ("success", "yes".to_string(), String::new()),
            Outcome::Failure => ("failure", "no".to_string(), String::new()),
            Outcome::Error { kind, message } => ("error", format!("error ({kind})"), message),
        };
        let _ = write!(
            b,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td><span class=\"badge {}\" title=\"{}\">{}</span></td><td>{}</td><td>{}</td><td>{:.1} s</td><td>{link}</td></tr>",
            esc(&r.method),
            esc(&r.task),
            esc(&r.embodiment),
            esc(&r.view),
            r.seed,
            badge,
            esc(&why),
            esc(&said),
            r.attempts,
            r.executions,
            r.wall_time_s,
        );
    }
    b.push_str("</table></section>");
    let path = dir.join("index.html");
    std::fs::write(
        &path,
        page(&format!("PhysicalAgent evaluation: {name}"), &b),
    )
    .map_err(|e| ReportError::io(&path, e))?;
    Ok(path)
}

/// The run folder as recorded (relative to where the evaluation ran, or
/// absolute), or inside the evaluation folder if it was moved with it.
fn locate(eval_dir: &Path, run_dir: &Path) -> Option<PathBuf> {
    if run_dir.join("summary.json").exists() {
        return Some(run_dir.to_path_buf());
    }
    // A relative path recorded from another working directory: find the
    // part from "runs/" on inside the evaluation folder.
    let parts: Vec<_> = run_dir.components().collect();
    let from = parts.iter().position(|c| c.as_os_str() == "runs")?;
    let candidate: PathBuf = eval_dir.join(parts[from..].iter().collect::<PathBuf>());
    candidate.join("summary.json").exists().then_some(candidate)
}

/// `target` relative to `base`, with `/` separators.
fn relative(base: &Path, target: &Path) -> String {
    let base = base.canonicalize().unwrap_or_else(|_| base.to_path_buf());
    let target = target
        .canonicalize()
        .unwrap_or_else(|_| target.to_path_buf());
    let b: Vec<_> = base.components().collect();
    let t: Vec<_> = target.components().collect();
    let common = b.iter().zip(&t).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = vec!["..".into(); b.len() - common];
    parts.extend(
        t[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().to_string()),
    );
    parts.join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_links_walk_up_and_down() {
        assert_eq!(
            relative(Path::new("/a/b"), Path::new("/a/b/runs/x/report.html")),
            "runs/x/report.html"
        );
        assert_eq!(
            relative(Path::new("/a/b"), Path::new("/a/c/r.html")),
            "../c/r.html"
        );
    }
}
