//! `--rerun FILE.rrd`: the run folder as a Rerun recording (camera frames
//! before and after each step, the imagined video frame by frame with the
//! detected keypoints and skeleton, joint positions over time, verdicts as
//! text). Built only with `--features rerun`; open with `rerun FILE.rrd`.
//!
//! One timeline, `playback_s`, lays the steps end to end: each step shows
//! its before frame, then the imagined video at its own frame rate, then the
//! executed joints at the robot's own time, then the after frame and the
//! verdict. (Wall-clock time would overlap them: the simulator executes
//! faster than real time.) The `step` timeline numbers the steps.

use std::path::Path;

use anyhow::{Context, Result};
use pa_core::{Embodiment, Trajectory};

/// Writes the recording of the run folder `run` to `out`.
pub fn write(run: &Path, e: &Embodiment, out: &Path) -> Result<()> {
    let rec = rerun::RecordingStreamBuilder::new("physical-agent")
        .save(out)
        .with_context(|| format!("creating {}", out.display()))?;
    let record = pa_record::RunFolder::open(run)?;
    let edges = e.skeleton_edges();
    let history = record
        .summary()
        .map(|s| s.history.clone())
        .unwrap_or_default();
    let mut cursor_s = 0.0;
    for (index, step) in history.iter().enumerate() {
        let files = record.step(&step.folder);
        let folder = files.dir().to_path_buf();
        rec.set_time_sequence("step", index as i64);
        rec.set_duration_secs("playback_s", cursor_s);
        if let Some(image) = png(&folder.join("before.png")) {
            rec.log("camera/before", &image)?;
        }
        if let Ok(prompt) = std::fs::read_to_string(folder.join("prompt.txt")) {
            rec.log("reasoner/prompt", &rerun::TextLog::new(prompt))?;
        }
        // The imagined video, with the keypoints read from it.
        let keypoints = files.keypoints()?.unwrap_or_default();
        if let Ok(video) = pa_video::read_mp4(&folder.join("video.mp4")) {
            for (k, frame) in video.frames.iter().enumerate() {
                rec.set_duration_secs("playback_s", cursor_s + k as f64 / video.fps);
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
            cursor_s += video.duration_s();
        }
        // The executed joints, each a scalar series, after the video.
        let executed: Option<Trajectory> = files.executed()?.map(|e| e.executed);
        if let Some(t) = executed {
            for (time, q) in t.times_s.iter().zip(&t.positions) {
                rec.set_duration_secs("playback_s", cursor_s + time);
                for (name, v) in t.joint_names.iter().zip(q) {
                    rec.log(format!("joints/{name}"), &rerun::Scalars::single(*v))?;
                }
            }
            cursor_s += t.duration_s();
        }
        rec.set_duration_secs("playback_s", cursor_s);
        if let Some(image) = png(&folder.join("after.png")) {
            rec.log("camera/after", &image)?;
        }
        rec.log(
            "reasoner/verdicts",
            &rerun::TextLog::new(format!(
                "attempt {}, {}: {} ({})",
                step.attempt,
                step.subtask,
                step.verdict.as_str(),
                step.reason
            )),
        )?;
        cursor_s += 0.5;
    }
    rec.flush_blocking()?;
    Ok(())
}

fn png(path: &Path) -> Option<rerun::Image> {
    let img = image::open(path).ok()?.to_rgb8();
    let (w, h) = img.dimensions();
    Some(rerun::Image::from_rgb24(img.into_raw(), [w, h]))
}
