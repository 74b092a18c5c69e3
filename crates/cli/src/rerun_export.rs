//! `--rerun FILE.rrd`: the run folder as a Rerun recording (camera frames
//! before and after each step, the imagined video frame by frame with the
//! detected keypoints and skeleton, joint positions over time, verdicts as
//! text). Built only with `--features rerun`; open with `rerun FILE.rrd`.

use std::path::Path;

use anyhow::{Context, Result};
use pa_core::{Embodiment, Trajectory};
use serde_json::Value;

/// Writes the recording of the run folder `run` to `out`.
pub fn write(run: &Path, e: &Embodiment, out: &Path) -> Result<()> {
    let rec = rerun::RecordingStreamBuilder::new("physical-agent")
        .save(out)
        .with_context(|| format!("creating {}", out.display()))?;
    let summary: Value = read_json(&run.join("summary.json")).unwrap_or(Value::Null);
    let edges: Vec<(usize, usize)> = e.skeleton.iter().map(|s| (s.from, s.to)).collect();
    let history = summary
        .get("history")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    for step in &history {
        let folder = run.join(step["folder"].as_str().unwrap_or(""));
        let start_s = step["started_s"].as_f64().unwrap_or(0.0);
        rec.set_duration_secs("run_time", start_s);
        for (file, entity) in [("before.png", "camera/before")] {
            if let Some(image) = png(&folder.join(file)) {
                rec.log(entity, &image)?;
            }
        }
        if let Ok(prompt) = std::fs::read_to_string(folder.join("prompt.txt")) {
            rec.log("reasoner/prompt", &rerun::TextLog::new(prompt))?;
        }
        // The imagined video on its own timeline, with the keypoints read from it.
        let keypoints: Vec<Vec<Option<[f64; 2]>>> = read_json(&folder.join("keypoints.json"))
            .and_then(|v| serde_json::from_value(v).ok())
            .unwrap_or_default();
        if let Ok(video) = pa_video::read_mp4(&folder.join("video.mp4")) {
            for (k, frame) in video.frames.iter().enumerate() {
                rec.set_duration_secs("run_time", start_s + k as f64 / video.fps);
                rec.log(
                    "imagined/frame",
                    &rerun::Image::from_rgb24(frame.rgb.clone(), [frame.width, frame.height]),
                )?;
                if let Some(points) = keypoints.get(k) {
                    let present: Vec<(f32, f32)> = points
                        .iter()
                        .flatten()
                        .map(|p| (p[0] as f32, p[1] as f32))
                        .collect();
                    rec.log(
                        "imagined/frame/keypoints",
                        &rerun::Points2D::new(present).with_radii([3.0]),
                    )?;
                    let strips: Vec<Vec<(f32, f32)>> = edges
                        .iter()
                        .filter_map(|&(a, b)| {
                            let (p, q) = (points.get(a)?.as_ref()?, points.get(b)?.as_ref()?);
                            Some(vec![(p[0] as f32, p[1] as f32), (q[0] as f32, q[1] as f32)])
                        })
                        .collect();
                    rec.log("imagined/frame/skeleton", &rerun::LineStrips2D::new(strips))?;
                }
            }
        }
        // Executed joints over time, each a scalar series.
        let executed: Option<Trajectory> = read_json(&folder.join("executed.json"))
            .and_then(|v| v.get("executed").cloned())
            .and_then(|v| serde_json::from_value(v).ok());
        let exec_start = start_s
            + step["stage_times_s"]
                .as_array()
                .map(|stages| {
                    stages
                        .iter()
                        .take_while(|s| s[0].as_str() != Some("execute"))
                        .filter_map(|s| s[1].as_f64())
                        .sum::<f64>()
                })
                .unwrap_or(0.0);
        if let Some(t) = executed {
            for (time, q) in t.times_s.iter().zip(&t.positions) {
                rec.set_duration_secs("run_time", exec_start + time);
                for (name, v) in t.joint_names.iter().zip(q) {
                    rec.log(format!("joints/{name}"), &rerun::Scalars::single(*v))?;
                }
            }
        }
        let end_s = start_s + step["wall_time_s"].as_f64().unwrap_or(0.0);
        rec.set_duration_secs("run_time", end_s);
        if let Some(image) = png(&folder.join("after.png")) {
            rec.log("camera/after", &image)?;
        }
        rec.log(
            "reasoner/verdicts",
            &rerun::TextLog::new(format!(
                "attempt {}, {}: {} ({})",
                step["attempt"],
                step["subtask"].as_str().unwrap_or("?"),
                step["verdict"].as_str().unwrap_or("?"),
                step["reason"].as_str().unwrap_or("")
            )),
        )?;
    }
    rec.flush_blocking()?;
    Ok(())
}

fn png(path: &Path) -> Option<rerun::Image> {
    let img = image::open(path).ok()?.to_rgb8();
    let (w, h) = img.dimensions();
    Some(rerun::Image::from_rgb24(img.into_raw(), [w, h]))
}

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}
