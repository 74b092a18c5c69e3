//! Writing the run folder as the run goes, so a crash loses nothing already
//! done. `journal.jsonl` gets one line per event; every other file is
//! written through its type (see [`crate::files`]).

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use pa_core::{ExecutionReport, Image, Plan, Verdict, VerificationReport, Video};
use serde::Serialize;

use crate::files::{
    self, step, Keypoints, ModelCallLine, RecordDetail, RunConfig, RunSummary, StepTrajectory,
};
use crate::{RecordError, FORMAT_VERSION};

/// An open run folder.
pub struct RunRecord {
    dir: PathBuf,
    journal: File,
    started: std::time::Instant,
    detail: RecordDetail,
}

/// A name safe for a folder: lowercase letters, digits and underscores.
pub fn slug(text: &str) -> String {
    let s: String = text
        .to_lowercase()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    s.split('_')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("_")
}

impl RunRecord {
    /// Creates `root/<UTC timestamp>-<name>/`, or the same with `-2`,
    /// `-3` ... when that is taken. Each name is created or refused in one
    /// step (`create_dir`), so runs started at once in one process or many
    /// never share a folder, and none adopts a folder another run made.
    pub fn create(root: &Path, name: &str) -> Result<Self, RecordError> {
        let stamp = chrono::Utc::now().format("%Y%m%dT%H%M%SZ");
        let base = format!("{stamp}-{}", slug(name));
        fs::create_dir_all(root)?;
        let mut k = 1;
        let dir = loop {
            let dir = match k {
                1 => root.join(&base),
                _ => root.join(format!("{base}-{k}")),
            };
            match fs::create_dir(&dir) {
                Ok(()) => break dir,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => k += 1,
                Err(e) => return Err(e.into()),
            }
        };
        let journal = OpenOptions::new()
            .create_new(true)
            .append(true)
            .open(dir.join(files::JOURNAL_FILE))?;
        Ok(Self {
            dir,
            journal,
            started: std::time::Instant::now(),
            detail: RecordDetail::Full,
        })
    }

    /// The same record keeping `detail` (everything by default).
    pub fn with_detail(mut self, detail: RecordDetail) -> Self {
        self.detail = detail;
        self
    }

    /// Whether videos are kept: a caller that makes one only to record it
    /// (an overlay) asks first.
    pub fn keeps_videos(&self) -> bool {
        self.detail == RecordDetail::Full
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Appends one event to the journal and flushes it.
    pub fn event(&mut self, kind: &str, data: serde_json::Value) -> Result<(), RecordError> {
        let line = serde_json::json!({
            "t_s": (self.started.elapsed().as_secs_f64() * 1000.0).round() / 1000.0,
            "utc": chrono::Utc::now().to_rfc3339(),
            "event": kind,
            "data": data,
        });
        writeln!(self.journal, "{}", serde_json::to_string(&line)?)?;
        self.journal.flush()?;
        Ok(())
    }

    fn path(&self, rel: &str) -> Result<PathBuf, RecordError> {
        let p = self.dir.join(rel);
        if let Some(parent) = p.parent() {
            fs::create_dir_all(parent)?;
        }
        Ok(p)
    }

    /// Writes `config.json`, stamped with this build's format version and
    /// the record's detail.
    pub fn write_config(&self, config: &RunConfig) -> Result<(), RecordError> {
        let config = RunConfig {
            format_version: FORMAT_VERSION,
            record: self.detail,
            ..config.clone()
        };
        self.write_json(files::CONFIG_FILE, &config)
    }

    /// Writes the `number`th plan (from 1) as the latest plan and into `plans/`.
    pub fn write_plan(&self, number: usize, plan: &Plan) -> Result<(), RecordError> {
        self.write_json(files::PLAN_FILE, plan)?;
        self.write_json(&format!("{}/plan_{number:02}.json", files::PLANS_DIR), plan)
    }

    /// Writes `summary.json`.
    pub fn write_summary(&self, summary: &RunSummary) -> Result<(), RecordError> {
        self.write_json(files::SUMMARY_FILE, summary)
    }

    /// Appends one model call to `model_calls.jsonl`.
    pub fn append_model_call(&self, line: &ModelCallLine) -> Result<(), RecordError> {
        self.append_jsonl(files::MODEL_CALLS_FILE, &serde_json::to_value(line)?)
    }

    /// Writes a step's verdict.
    pub fn write_verdict(&self, folder: &str, verdict: &Verdict) -> Result<(), RecordError> {
        self.write_json(&format!("{folder}/{}", step::VERDICT), verdict)
    }

    /// Writes a step's trajectories.
    pub fn write_trajectory(&self, folder: &str, t: &StepTrajectory) -> Result<(), RecordError> {
        self.write_json(&format!("{folder}/{}", step::TRAJECTORY), t)
    }

    /// Writes a step's verifier report.
    pub fn write_verifier(
        &self,
        folder: &str,
        report: &VerificationReport,
    ) -> Result<(), RecordError> {
        self.write_json(&format!("{folder}/{}", step::VERIFIER), report)
    }

    /// Writes what a step executed (complete, or up to a fault).
    pub fn write_executed(
        &self,
        folder: &str,
        execution: &ExecutionReport,
    ) -> Result<(), RecordError> {
        self.write_json(&format!("{folder}/{}", step::EXECUTED), execution)
    }

    /// Writes the keypoints detected in a step's video.
    pub fn write_keypoints(&self, folder: &str, keypoints: &Keypoints) -> Result<(), RecordError> {
        self.write_json(&format!("{folder}/{}", step::KEYPOINTS), keypoints)
    }

    /// A step's camera frames' stamps (`cameras.json`).
    pub fn write_cameras(
        &self,
        folder: &str,
        shots: &[crate::files::CameraShot],
    ) -> Result<(), RecordError> {
        self.write_json(&format!("{folder}/{}", files::step::CAMERAS), &shots)
    }

    /// Writes pretty JSON to `rel` inside the run folder (files without a
    /// method of their own, such as `candidates.json`).
    pub fn write_json<T: Serialize>(&self, rel: &str, value: &T) -> Result<(), RecordError> {
        fs::write(self.path(rel)?, serde_json::to_string_pretty(value)?)?;
        Ok(())
    }

    /// Appends one JSON line to `rel` and flushes it.
    fn append_jsonl(&self, rel: &str, value: &serde_json::Value) -> Result<(), RecordError> {
        let mut f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.path(rel)?)?;
        writeln!(f, "{}", serde_json::to_string(value)?)?;
        f.flush()?;
        Ok(())
    }

    /// Writes text to `rel`.
    pub fn write_text(&self, rel: &str, text: &str) -> Result<(), RecordError> {
        fs::write(self.path(rel)?, text)?;
        Ok(())
    }

    /// Writes an image as PNG to `rel`.
    pub fn write_png(&self, rel: &str, image: &Image) -> Result<(), RecordError> {
        image::save_buffer(
            self.path(rel)?,
            &image.rgb,
            image.width,
            image.height,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| RecordError::Media(e.to_string()))
    }

    /// Writes a video as H.264 MP4 to `rel`; nothing when the record keeps
    /// no videos.
    pub fn write_video(&self, rel: &str, video: &Video) -> Result<(), RecordError> {
        if !self.keeps_videos() {
            return Ok(());
        }
        pa_video::write_mp4(video, &self.path(rel)?).map_err(|e| RecordError::Media(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_folder_safe() {
        assert_eq!(slug("Pick the cube!"), "pick_the_cube");
        assert_eq!(slug("  grasp / lift  "), "grasp_lift");
    }

    #[test]
    fn journal_lines_are_appended_as_json() {
        let root = tempfile::tempdir().unwrap();
        let mut r = RunRecord::create(root.path(), "a task").unwrap();
        r.event("one", serde_json::json!({"k": 1})).unwrap();
        r.event("two", serde_json::json!(null)).unwrap();
        let text = fs::read_to_string(r.dir().join("journal.jsonl")).unwrap();
        let lines: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0]["event"], "one");
        assert_eq!(lines[0]["data"]["k"], 1);
        // A second record with the same name gets its own folder.
        let r2 = RunRecord::create(root.path(), "a task").unwrap();
        assert_ne!(r.dir(), r2.dir());
    }
}
