//! The page of one run, built from its run folder alone, so it can be
//! rebuilt for any run (a crashed one included: it shows what was recorded).

use std::fmt::Write;
use std::path::{Path, PathBuf};

use pa_core::Plan;
use pa_record::files::step;
use pa_record::{
    Ending, Keypoints, ModelCallLine, RecordError, RunConfig, RunFolder, RunSummary, StepFolder,
};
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
    let folder = RunFolder::open(dir).map_err(|e| match e {
        RecordError::NotARun(d) => ReportError::NotARun(d),
        other => ReportError::Record(other),
    })?;
    let config = folder.config();
    let summary = folder.summary();
    let calls = folder.model_calls();
    let steps = steps(&folder)?;
    let mut b = String::new();
    let instruction = config
        .map(|c| c.instruction.as_str())
        .or(summary.map(|s| s.instruction.as_str()))
        .unwrap_or("(unknown instruction)");
    let _ = write!(b, "<h1>{}</h1>", esc(instruction));
    outcome(&mut b, config, summary);
    if let Some(c) = config {
        configuration(&mut b, c);
    }
    plans(&mut b, &folder.plans()?);
    timeline_section(&mut b, &steps);
    b.push_str("<section data-section=\"steps\"><h2>Attempts and steps</h2>");
    if steps.is_empty() {
        b.push_str("<p class=\"muted\">No step was recorded.</p>");
    }
    for s in &steps {
        step_section(&mut b, &folder.step(&s.folder), s, skeleton, &calls)?;
    }
    b.push_str("</section>");
    calls_section(&mut b, &calls, "plans", "Planning calls");
    Ok(page(&format!("PhysicalAgent: {instruction}"), &b))
}

/// A step as the summary (or, for an unfinished run, the folders) has it.
struct Step {
    attempt: usize,
    subtask: String,
    verdict: String,
    reason: String,
    executed: bool,
    folder: String,
    wall_time_s: f64,
    started_s: f64,
    stages: Vec<(String, f64)>,
}

fn steps(folder: &RunFolder) -> Result<Vec<Step>, ReportError> {
    if let Some(summary) = folder.summary() {
        return Ok(summary
            .history
            .iter()
            .map(|h| Step {
                attempt: h.attempt,
                subtask: h.subtask.clone(),
                verdict: h.verdict.as_str().to_string(),
                reason: h.reason.clone(),
                executed: h.executed,
                folder: h.folder.clone(),
                wall_time_s: h.wall_time_s,
                started_s: h.started_s,
                stages: h.stage_times_s.clone(),
            })
            .collect());
    }
    // An unfinished run: whatever step folders exist.
    let mut found = Vec::new();
    for step in folder.step_folders() {
        let verdict = step.verdict()?;
        found.push(Step {
            attempt: step.attempt(),
            subtask: step.name(),
            verdict: verdict
                .as_ref()
                .map_or("unjudged", |v| v.kind.as_str())
                .to_string(),
            reason: verdict.map(|v| v.reason).unwrap_or_default(),
            executed: step.file(step::EXECUTED).exists(),
            folder: step.folder.clone(),
            wall_time_s: 0.0,
            started_s: 0.0,
            stages: Vec::new(),
        });
    }
    Ok(found)
}

fn outcome(b: &mut String, config: Option<&RunConfig>, summary: Option<&RunSummary>) {
    b.push_str("<section data-section=\"summary\"><h2>Outcome</h2>");
    match summary {
        Some(s) => {
            let badge = if s.ending == Ending::Cancelled {
                "<span class=\"badge cancelled\">stopped by the user</span>"
            } else if s.success {
                "<span class=\"badge success\">success</span>"
            } else {
                "<span class=\"badge failure\">failure</span>"
            };
            let ending = serde_json::to_value(s.ending)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default();
            let _ = write!(
                b,
                "<p>{badge} after {} attempt(s) and {} execution(s) in {:.1} s; the run ended with <b>{}</b>{}.</p>",
                s.attempts,
                s.executions,
                s.wall_time_s,
                esc(&ending.replace('_', " ")),
                if s.first_attempt_success {
                    " (first attempt)"
                } else {
                    ""
                }
            );
            if let Some(e) = &s.error {
                let _ = write!(b, "<pre>{}</pre>", esc(e));
            }
            if config.is_some_and(|c| c.robot == "simulated") {
                b.push_str("<p class=\"muted\">Success is the simulator's own check of the task, not the monitor's opinion.</p>");
            }
        }
        None => b.push_str("<p><span class=\"badge error\">unfinished</span> The run has no summary: it stopped before its end. What was recorded is shown below.</p>"),
    }
    b.push_str("</section>");
}

fn configuration(b: &mut String, c: &RunConfig) {
    b.push_str(
        "<section data-section=\"configuration\"><h2>Configuration</h2><table class=\"kv\">",
    );
    let rows: [(&str, String); 12] = [
        ("task", c.task.clone()),
        ("seed", c.seed.to_string()),
        ("embodiment", c.embodiment.clone()),
        ("view", c.view.clone()),
        ("reasoner", c.reasoner.clone()),
        ("world model", c.world_model.clone()),
        ("robot", c.robot.clone()),
        ("noise", c.noise.to_string()),
        ("max attempts", c.max_attempts.to_string()),
        ("speed scale", c.speed_scale.to_string()),
        ("adapter", c.adapter.display().to_string()),
        ("record", c.record.to_string()),
    ];
    for (key, shown) in rows {
        if !shown.is_empty() {
            let _ = write!(b, "<tr><td>{}</td><td>{}</td></tr>", esc(key), esc(&shown));
        }
    }
    b.push_str("</table>");
    if c.record == pa_record::RecordDetail::Minimal {
        b.push_str("<p class=\"muted\">Recorded with <code>--record minimal</code>: the imagined videos and their overlays were not kept; frames, keypoints, trajectories and verdicts were.</p>");
    }
    b.push_str("</section>");
}

fn plans(b: &mut String, plans: &[Plan]) {
    b.push_str("<section data-section=\"plan\"><h2>Plan</h2>");
    if plans.is_empty() {
        b.push_str("<p class=\"muted\">No plan was made.</p>");
    }
    for (k, plan) in plans.iter().enumerate() {
        if plans.len() > 1 {
            let _ = write!(
                b,
                "<h3>Plan {}{}</h3>",
                k + 1,
                if k > 0 { " (after a replan)" } else { "" }
            );
        }
        b.push_str("<ol>");
        for s in &plan.subtasks {
            let _ = write!(
                b,
                "<li><b>{}</b>: {}</li>",
                esc(&s.name),
                esc(&s.description)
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
    f: &StepFolder,
    s: &Step,
    skeleton: Option<&[(usize, usize)]>,
    calls: &[ModelCallLine],
) -> Result<(), ReportError> {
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
    if let Some(prompt) = f.prompt() {
        let _ = write!(
            b,
            "<div data-section=\"prompt\"><b>Video prompt</b><pre>{}</pre></div>",
            esc(&prompt)
        );
    }
    let video = f.file(step::VIDEO);
    let overlay = f.file(step::OVERLAY);
    if video.exists() && !overlay.exists() {
        if let (Some(edges), Some(kps)) = (skeleton, f.keypoints()?) {
            draw_overlay(f, &kps, edges)?;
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
    for (file, caption) in [(step::BEFORE, "Before"), (step::AFTER, "After")] {
        if let Ok(bytes) = std::fs::read(f.file(file)) {
            let _ = write!(
                b,
                "<figure data-section=\"images\"><img class=\"frame\" alt=\"{caption}\" src=\"{}\"><figcaption>{caption}</figcaption></figure>",
                data_uri("image/png", &bytes)
            );
        }
    }
    // What the real robot's cameras saw, with when each frame was taken.
    for shot in f.cameras()? {
        if let Ok(bytes) = std::fs::read(f.file(&shot.file)) {
            let fresh = match shot.fresh_after_ns {
                Some(t) => format!(
                    ", {:.3} s after the motion's end and settle time",
                    (shot.captured_ns - t) as f64 * 1e-9
                ),
                None => String::new(),
            };
            let rate = shot
                .rate_hz
                .map(|r| format!(", {r:.1} Hz"))
                .unwrap_or_default();
            let _ = write!(
                b,
                "<figure data-section=\"cameras\"><img class=\"frame\" alt=\"{moment} {camera}\" src=\"{}\"><figcaption>{moment}: the robot's camera {camera} ({view}){fresh}; latency {:.3} s{rate}</figcaption></figure>",
                data_uri("image/png", &bytes),
                shot.latency_s,
                moment = esc(&shot.moment),
                camera = esc(&shot.camera),
                view = esc(&shot.view),
            );
        }
    }
    b.push_str("</div>");
    let executed = f.executed()?;
    if let Some(t) = f.trajectory()? {
        let _ = write!(
            b,
            "<div data-section=\"joints\"><b>Joints</b> <span class=\"muted\">(<span style=\"color:{REGRESSED}\">dashed: regressed from the video</span>, <span style=\"color:{EXECUTED}\">solid: executed</span>, each from its start to its end: {}; radians, gripper openings in metres)</span><div class=\"plots\">{}</div></div>",
            durations_note(&t.regressed, executed.as_ref().map(|e| &e.executed)),
            joint_plots(&t.regressed, executed.as_ref().map(|e| &e.executed)).join("")
        );
        if !t.conditioning.is_empty() {
            let _ = write!(b, "<b>Conditioning</b><ul>{}</ul>", list(&t.conditioning));
        }
    }
    if let Some(v) = f.verifier()? {
        let _ = write!(
            b,
            "<div data-section=\"verifier\"><b>Verifier</b>: {}{}</div>",
            if v.accepted {
                "accepted"
            } else {
                "<b>refused</b>"
            },
            if v.findings.is_empty() {
                " (no findings)".to_string()
            } else {
                format!("<ul>{}</ul>", list(&v.findings))
            }
        );
    }
    if let Some(e) = &executed {
        if let Some(fault) = &e.fault {
            let _ = write!(
                b,
                "<div data-section=\"fault\"><b>Execution stopped</b>: {} <span class=\"muted\">(the joints above are what ran before it)</span></div>",
                esc(&fault.to_string())
            );
        }
        if !e.events.is_empty() {
            let _ = write!(b, "<b>Execution events</b><ul>{}</ul>", list(&e.events));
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

fn calls_section(b: &mut String, calls: &[ModelCallLine], folder: &str, title: &str) {
    let mine: Vec<&pa_core::ModelCall> = calls
        .iter()
        .filter(|c| c.folder == folder)
        .map(|c| &c.call)
        .collect();
    if mine.is_empty() {
        return;
    }
    let _ = write!(
        b,
        "<div data-section=\"model-calls\"><b>{title}</b><table><tr><th>purpose</th><th>model</th><th>latency</th><th>cached</th><th>answer or error</th></tr>"
    );
    for c in mine {
        let answer = match (&c.error, &c.answer) {
            (Some(e), _) => format!("error: {e}"),
            (None, Value::String(s)) => s.clone(),
            (None, Value::Null) => String::new(),
            (None, v) => v.to_string(),
        };
        let short: String = answer.chars().take(400).collect();
        let _ = write!(
            b,
            "<tr><td>{}</td><td>{}:{}</td><td>{:.2} s</td><td>{}</td><td><code>{}</code></td></tr>",
            esc(&c.purpose),
            esc(&c.provider),
            esc(&c.model),
            c.latency_s,
            if c.cached { "yes" } else { "no" },
            esc(&short)
        );
    }
    b.push_str("</table></div>");
}

/// Draws the step's keypoints over its video into `overlay.mp4`.
fn draw_overlay(
    step: &StepFolder,
    kps: &Keypoints,
    edges: &[(usize, usize)],
) -> Result<(), ReportError> {
    let video = pa_video::read_mp4(&step.file(step::VIDEO))
        .map_err(|e| ReportError::Media(e.to_string()))?;
    let overlay = pa_video::overlay::overlay_video(
        &video,
        &[pa_video::overlay::Layer {
            keypoints_px: kps,
            edges,
            colour: pa_video::overlay::DETECTED,
            mark: pa_video::overlay::Mark::Ring,
        }],
    );
    pa_video::write_mp4(&overlay, &step.file(step::OVERLAY))
        .map_err(|e| ReportError::Media(e.to_string()))
}

fn list(items: &[String]) -> String {
    items
        .iter()
        .map(|i| format!("<li>{}</li>", esc(i)))
        .collect()
}
