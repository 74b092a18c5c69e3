//! The page of one run, built from its run folder alone, so it can be
//! rebuilt for any run (a crashed one included: it shows what was recorded).

use std::fmt::Write;
use std::path::{Path, PathBuf};

use pa_core::Trajectory;
use serde_json::Value;

use crate::html::{data_uri, esc, page};
use crate::svg::{durations_note, joint_plots, timeline, Bar, EXECUTED, REGRESSED};
use crate::ReportError;

/// Writes `report.html` into the run folder `dir` and returns its path. With
/// `skeleton`, a step that has a video and keypoints but no `overlay.mp4`
/// (an older run) gets one drawn first.
pub fn write_run_report(
    dir: &Path,
    skeleton: Option<&[(usize, usize)]>,
) -> Result<PathBuf, ReportError> {
    let html = run_page(dir, skeleton)?;
    let path = dir.join("report.html");
    std::fs::write(&path, html).map_err(|e| ReportError::io(&path, e))?;
    Ok(path)
}

/// The page's HTML.
pub fn run_page(dir: &Path, skeleton: Option<&[(usize, usize)]>) -> Result<String, ReportError> {
    if !dir.is_dir() {
        return Err(ReportError::NotARun(dir.to_path_buf()));
    }
    let config = read_json(&dir.join("config.json"));
    let summary = read_json(&dir.join("summary.json"));
    if config.is_none() && summary.is_none() {
        return Err(ReportError::NotARun(dir.to_path_buf()));
    }
    let config = config.unwrap_or(Value::Null);
    let calls = read_calls(&dir.join("model_calls.jsonl"));
    let steps = steps(dir, summary.as_ref());
    let mut b = String::new();
    let instruction = text(&config, "instruction")
        .or_else(|| summary.as_ref().and_then(|s| text(s, "instruction")))
        .unwrap_or("(unknown instruction)");
    let _ = write!(b, "<h1>{}</h1>", esc(instruction));
    outcome(&mut b, &config, summary.as_ref());
    configuration(&mut b, &config);
    plans(&mut b, dir);
    timeline_section(&mut b, &steps);
    b.push_str("<section data-section=\"steps\"><h2>Attempts and steps</h2>");
    if steps.is_empty() {
        b.push_str("<p class=\"muted\">No step was recorded.</p>");
    }
    for s in &steps {
        step_section(&mut b, dir, s, skeleton, &calls)?;
    }
    b.push_str("</section>");
    calls_section(&mut b, &calls, "plans", "Planning calls");
    Ok(page(&format!("PhysicalAgent: {instruction}"), &b))
}

/// A step as the summary (or, for an unfinished run, the folders) has it.
struct Step {
    attempt: u64,
    subtask: String,
    verdict: String,
    reason: String,
    executed: bool,
    folder: String,
    wall_time_s: f64,
    started_s: f64,
    stages: Vec<(String, f64)>,
}

fn steps(dir: &Path, summary: Option<&Value>) -> Vec<Step> {
    if let Some(history) = summary
        .and_then(|s| s.get("history"))
        .and_then(Value::as_array)
    {
        return history
            .iter()
            .map(|h| Step {
                attempt: h.get("attempt").and_then(Value::as_u64).unwrap_or(0),
                subtask: text(h, "subtask").unwrap_or("?").to_string(),
                verdict: text(h, "verdict").unwrap_or("?").to_string(),
                reason: text(h, "reason").unwrap_or("").to_string(),
                executed: h.get("executed").and_then(Value::as_bool).unwrap_or(false),
                folder: text(h, "folder").unwrap_or("").to_string(),
                wall_time_s: num(h, "wall_time_s"),
                started_s: num(h, "started_s"),
                stages: h
                    .get("stage_times_s")
                    .and_then(Value::as_array)
                    .map(|a| {
                        a.iter()
                            .filter_map(|p| {
                                Some((p.get(0)?.as_str()?.to_string(), p.get(1)?.as_f64()?))
                            })
                            .collect()
                    })
                    .unwrap_or_default(),
            })
            .collect();
    }
    // An unfinished run: whatever step folders exist.
    let mut found = Vec::new();
    for attempt in sorted_dirs(dir, "attempt_") {
        for step in sorted_dirs(&attempt, "step_") {
            let folder = step
                .strip_prefix(dir)
                .unwrap_or(&step)
                .to_string_lossy()
                .to_string();
            let verdict = read_json(&step.join("verdict.json"));
            found.push(Step {
                attempt: attempt
                    .file_name()
                    .and_then(|n| n.to_str()?.strip_prefix("attempt_")?.parse().ok())
                    .unwrap_or(0),
                subtask: step
                    .file_name()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_default(),
                verdict: verdict
                    .as_ref()
                    .and_then(|v| text(v, "kind"))
                    .unwrap_or("unjudged")
                    .to_string(),
                reason: verdict
                    .as_ref()
                    .and_then(|v| text(v, "reason"))
                    .unwrap_or("")
                    .to_string(),
                executed: step.join("executed.json").exists(),
                folder,
                wall_time_s: 0.0,
                started_s: 0.0,
                stages: Vec::new(),
            });
        }
    }
    found
}

fn outcome(b: &mut String, config: &Value, summary: Option<&Value>) {
    b.push_str("<section data-section=\"summary\"><h2>Outcome</h2>");
    match summary {
        Some(s) => {
            let success = s.get("success").and_then(Value::as_bool).unwrap_or(false);
            let ending = text(s, "ending").unwrap_or("?");
            let badge = if ending == "cancelled" {
                "<span class=\"badge cancelled\">stopped by the user</span>".to_string()
            } else if success {
                "<span class=\"badge success\">success</span>".to_string()
            } else {
                "<span class=\"badge failure\">failure</span>".to_string()
            };
            let _ = write!(
                b,
                "<p>{badge} after {} attempt(s) and {} execution(s) in {:.1} s; the run ended with <b>{}</b>{}.</p>",
                s.get("attempts").and_then(Value::as_u64).unwrap_or(0),
                s.get("executions").and_then(Value::as_u64).unwrap_or(0),
                num(s, "wall_time_s"),
                esc(&ending.replace('_', " ")),
                if s.get("first_attempt_success").and_then(Value::as_bool) == Some(true) {
                    " (first attempt)"
                } else {
                    ""
                }
            );
            if let Some(e) = text(s, "error") {
                let _ = write!(b, "<pre>{}</pre>", esc(e));
            }
            if config.get("robot").and_then(Value::as_str) == Some("simulated") {
                b.push_str("<p class=\"muted\">Success is the simulator's own check of the task, not the monitor's opinion.</p>");
            }
        }
        None => b.push_str("<p><span class=\"badge error\">unfinished</span> The run has no summary: it stopped before its end. What was recorded is shown below.</p>"),
    }
    b.push_str("</section>");
}

fn configuration(b: &mut String, config: &Value) {
    b.push_str(
        "<section data-section=\"configuration\"><h2>Configuration</h2><table class=\"kv\">",
    );
    for key in [
        "task",
        "seed",
        "embodiment",
        "view",
        "reasoner",
        "world_model",
        "robot",
        "noise",
        "max_attempts",
        "speed_scale",
        "adapter",
    ] {
        if let Some(v) = config.get(key).filter(|v| !v.is_null()) {
            let shown = v
                .as_str()
                .map(str::to_string)
                .unwrap_or_else(|| v.to_string());
            let _ = write!(
                b,
                "<tr><td>{}</td><td>{}</td></tr>",
                esc(&key.replace('_', " ")),
                esc(&shown)
            );
        }
    }
    b.push_str("</table></section>");
}

fn plans(b: &mut String, dir: &Path) {
    b.push_str("<section data-section=\"plan\"><h2>Plan</h2>");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("plans"))
        .map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    if files.is_empty() {
        if dir.join("plan.json").exists() {
            files.push(dir.join("plan.json"));
        } else {
            b.push_str("<p class=\"muted\">No plan was made.</p>");
        }
    }
    for (k, f) in files.iter().enumerate() {
        let Some(plan) = read_json(f) else { continue };
        if files.len() > 1 {
            let _ = write!(
                b,
                "<h3>Plan {}{}</h3>",
                k + 1,
                if k > 0 { " (after a replan)" } else { "" }
            );
        }
        b.push_str("<ol>");
        for s in plan
            .get("subtasks")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let _ = write!(
                b,
                "<li><b>{}</b>: {}</li>",
                esc(text(s, "name").unwrap_or("?")),
                esc(text(s, "description").unwrap_or(""))
            );
        }
        b.push_str("</ol>");
    }
    b.push_str("</section>");
}

fn timeline_section(b: &mut String, steps: &[Step]) {
    b.push_str("<section data-section=\"timeline\"><h2>Timeline</h2>");
    if steps.iter().all(|s| s.wall_time_s == 0.0) {
        b.push_str("<p class=\"muted\">No step durations were recorded.</p></section>");
        return;
    }
    let mut step_in_attempt = 0;
    let mut last_attempt = 0;
    let bars: Vec<Bar> = steps
        .iter()
        .map(|s| {
            step_in_attempt = if s.attempt == last_attempt {
                step_in_attempt + 1
            } else {
                1
            };
            last_attempt = s.attempt;
            let mut stages = s.stages.clone();
            if stages.is_empty() {
                stages.push(("step".into(), s.wall_time_s));
            }
            Bar {
                label: format!("{}.{}", s.attempt, step_in_attempt),
                start_s: s.started_s,
                stages,
                duration_s: s.wall_time_s,
                verdict: s.verdict.clone(),
            }
        })
        .collect();
    let _ = write!(
        b,
        "<p class=\"muted\">One bar per step (attempt.step), coloured by its verdict; the segments are its stages (hover for their names and durations).</p><div class=\"timeline\">{}</div>",
        timeline(&bars)
    );
    let mut totals: Vec<(String, f64)> = Vec::new();
    for s in steps {
        for (name, d) in &s.stages {
            match totals.iter_mut().find(|(n, _)| n == name) {
                Some(t) => t.1 += d,
                None => totals.push((name.clone(), *d)),
            }
        }
    }
    if !totals.is_empty() {
        b.push_str("<table><tr><th>stage</th><th>total time</th></tr>");
        for (name, d) in totals {
            let _ = write!(b, "<tr><td>{}</td><td>{d:.2} s</td></tr>", esc(&name));
        }
        b.push_str("</table>");
    }
    b.push_str("</section>");
}

fn step_section(
    b: &mut String,
    dir: &Path,
    s: &Step,
    skeleton: Option<&[(usize, usize)]>,
    calls: &[Value],
) -> Result<(), ReportError> {
    let f = dir.join(&s.folder);
    let _ = write!(
        b,
        "<div class=\"step\" data-section=\"step\" id=\"{}\"><h3>Attempt {}: {} <span class=\"badge {}\">{}</span></h3><p>{}</p>",
        esc(&s.folder.replace('/', "-")),
        s.attempt,
        esc(&s.subtask),
        esc(&s.verdict),
        esc(&s.verdict),
        esc(&s.reason)
    );
    if !s.executed {
        b.push_str("<p class=\"muted\">The robot did not move in this step.</p>");
    }
    if let Ok(prompt) = std::fs::read_to_string(f.join("prompt.txt")) {
        let _ = write!(
            b,
            "<div data-section=\"prompt\"><b>Video prompt</b><pre>{}</pre></div>",
            esc(&prompt)
        );
    }
    let video = f.join("video.mp4");
    let overlay = f.join("overlay.mp4");
    if video.exists() && !overlay.exists() {
        if let Some(edges) = skeleton {
            draw_overlay(&f, edges)?;
        }
    }
    b.push_str("<div class=\"row\">");
    for (file, caption, section) in [
        (&video, "The imagined video", "video"),
        (
            &overlay,
            "The keypoints the adapter detected in it",
            "overlay",
        ),
    ] {
        if let Ok(bytes) = std::fs::read(file) {
            let _ = write!(
                b,
                "<figure data-section=\"{section}\"><video controls muted loop playsinline preload=\"auto\" src=\"{}\"></video><figcaption>{caption}</figcaption></figure>",
                data_uri("video/mp4", &bytes)
            );
        }
    }
    for (file, caption) in [("before.png", "Before"), ("after.png", "After")] {
        if let Ok(bytes) = std::fs::read(f.join(file)) {
            let _ = write!(
                b,
                "<figure data-section=\"images\"><img class=\"frame\" alt=\"{caption}\" src=\"{}\"><figcaption>{caption}</figcaption></figure>",
                data_uri("image/png", &bytes)
            );
        }
    }
    b.push_str("</div>");
    if let Some(t) = read_json(&f.join("trajectory.json")) {
        let regressed: Option<Trajectory> = t
            .get("regressed")
            .and_then(|v| serde_json::from_value(v.clone()).ok());
        let executed: Option<Trajectory> = read_json(&f.join("executed.json"))
            .and_then(|e| e.get("executed").cloned())
            .and_then(|v| serde_json::from_value(v).ok());
        if let Some(regressed) = regressed {
            let _ = write!(
                b,
                "<div data-section=\"joints\"><b>Joints</b> <span class=\"muted\">(<span style=\"color:{REGRESSED}\">dashed: regressed from the video</span>, <span style=\"color:{EXECUTED}\">solid: executed</span>, each from its start to its end: {}; radians, gripper openings in metres)</span><div class=\"plots\">{}</div></div>",
                durations_note(&regressed, executed.as_ref()),
                joint_plots(&regressed, executed.as_ref()).join("")
            );
        }
        let notes: Vec<&str> = t
            .get("conditioning")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        if !notes.is_empty() {
            let _ = write!(b, "<b>Conditioning</b><ul>{}</ul>", list(&notes));
        }
    }
    if let Some(v) = read_json(&f.join("verifier.json")) {
        let accepted = v.get("accepted").and_then(Value::as_bool).unwrap_or(false);
        let findings: Vec<&str> = v
            .get("findings")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        let _ = write!(
            b,
            "<div data-section=\"verifier\"><b>Verifier</b>: {}{}</div>",
            if accepted {
                "accepted"
            } else {
                "<b>refused</b>"
            },
            if findings.is_empty() {
                " (no findings)".to_string()
            } else {
                format!("<ul>{}</ul>", list(&findings))
            }
        );
    }
    if let Some(e) = read_json(&f.join("executed.json")) {
        let events: Vec<&str> = e
            .get("events")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        if let Some(fault) = e.get("fault").filter(|f| !f.is_null()) {
            let text = serde_json::from_value::<pa_core::ExecutionFault>(fault.clone())
                .map_or_else(|_| fault.to_string(), |f| f.to_string());
            let _ = write!(
                b,
                "<div data-section=\"fault\"><b>Execution stopped</b>: {} <span class=\"muted\">(the joints above are what ran before it)</span></div>",
                esc(&text)
            );
        }
        if !events.is_empty() {
            let _ = write!(b, "<b>Execution events</b><ul>{}</ul>", list(&events));
        }
    }
    let _ = write!(
        b,
        "<div data-section=\"verdict\"><b>Verdict</b>: <span class=\"badge {}\">{}</span> {}</div>",
        esc(&s.verdict),
        esc(&s.verdict),
        esc(&s.reason)
    );
    calls_section(b, calls, &s.folder, "Model calls");
    b.push_str("</div>");
    Ok(())
}

fn calls_section(b: &mut String, calls: &[Value], folder: &str, title: &str) {
    let mine: Vec<&Value> = calls
        .iter()
        .filter(|c| c.get("folder").and_then(Value::as_str) == Some(folder))
        .filter_map(|c| c.get("call"))
        .collect();
    if mine.is_empty() {
        return;
    }
    let _ = write!(
        b,
        "<div data-section=\"model-calls\"><b>{title}</b><table><tr><th>purpose</th><th>model</th><th>latency</th><th>cached</th><th>answer or error</th></tr>"
    );
    for c in mine {
        let answer = match (c.get("error").and_then(Value::as_str), c.get("answer")) {
            (Some(e), _) => format!("error: {e}"),
            (None, Some(Value::String(s))) => s.clone(),
            (None, Some(v)) => v.to_string(),
            (None, None) => String::new(),
        };
        let short: String = answer.chars().take(400).collect();
        let _ =
            write!(
            b,
            "<tr><td>{}</td><td>{}:{}</td><td>{:.2} s</td><td>{}</td><td><code>{}</code></td></tr>",
            esc(text(c, "purpose").unwrap_or("")),
            esc(text(c, "provider").unwrap_or("")),
            esc(text(c, "model").unwrap_or("")),
            num(c, "latency_s"),
            if c.get("cached").and_then(Value::as_bool) == Some(true) { "yes" } else { "no" },
            esc(&short)
        );
    }
    b.push_str("</table></div>");
}

/// Draws `keypoints.json` over `video.mp4` into `overlay.mp4`.
fn draw_overlay(step: &Path, edges: &[(usize, usize)]) -> Result<(), ReportError> {
    let video = pa_video::read_mp4(&step.join("video.mp4"))
        .map_err(|e| ReportError::Media(e.to_string()))?;
    let Some(kps) = read_json(&step.join("keypoints.json"))
        .and_then(|v| serde_json::from_value::<Vec<Vec<Option<[f64; 2]>>>>(v).ok())
    else {
        return Ok(());
    };
    let overlay = pa_video::overlay::overlay_video(
        &video,
        &[pa_video::overlay::Layer {
            keypoints_px: &kps,
            edges,
            colour: pa_video::overlay::DETECTED,
            mark: pa_video::overlay::Mark::Ring,
        }],
    );
    pa_video::write_mp4(&overlay, &step.join("overlay.mp4"))
        .map_err(|e| ReportError::Media(e.to_string()))
}

fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|i| format!("<li>{}</li>", esc(i)))
        .collect()
}

fn sorted_dirs(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_dir()
                        && p.file_name()
                            .is_some_and(|n| n.to_string_lossy().starts_with(prefix))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

pub(crate) fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

fn read_calls(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .map(|t| {
            t.lines()
                .filter_map(|l| serde_json::from_str(l).ok())
                .collect()
        })
        .unwrap_or_default()
}

pub(crate) fn text<'a>(v: &'a Value, key: &str) -> Option<&'a str> {
    v.get(key).and_then(Value::as_str)
}

pub(crate) fn num(v: &Value, key: &str) -> f64 {
    v.get(key).and_then(Value::as_f64).unwrap_or(0.0)
}
