//! A video critic over the configured reasoner's API: one request shows
//! the scene before the step and every candidate video as a grid of key
//! frames, with the subtask and the prompt's constraints (`critic.md`); the
//! answer is a score from 0 to 100 and a reason per candidate, read as
//! defensively as the reasoner's other answers, with one re-ask.

use pa_core::{
    CandidateJudge, CandidateScore, CandidateView, Error, Image, JudgeContext, ModelCall, Reasoner,
    Result, Video,
};

use super::{Part, VlmReasoner};
use crate::answer;
use crate::media::EncodedImage;

/// Key frames per candidate in its grid (2 x 2).
const KEY_FRAMES: usize = 4;

const CRITIQUE_SHAPE: &str =
    r#"{"candidates": [{"candidate": 1, "score": 0 to 100, "reason": "..."}]}"#;

/// A VLM that scores candidate videos; those under its threshold are refused.
pub struct VlmCritic {
    reasoner: VlmReasoner,
    /// The score (0 to 1) a candidate needs.
    threshold: f64,
}

impl VlmCritic {
    /// A critic speaking through `reasoner`'s API, accepting scores of
    /// `threshold` (0 to 1; the paper's lab accepts at 80 of 100) and more.
    pub fn new(reasoner: VlmReasoner, threshold: f64) -> Self {
        Self {
            reasoner,
            threshold,
        }
    }
}

impl CandidateJudge for VlmCritic {
    fn name(&self) -> String {
        format!("VLM critic {}", self.reasoner.name())
    }

    fn judge(
        &mut self,
        at: &JudgeContext<'_>,
        candidates: &[CandidateView<'_>],
    ) -> Result<Vec<CandidateScore>> {
        let r = &mut self.reasoner;
        let format = r.settings.image_format;
        let encode = |image: &Image| {
            EncodedImage::encode(image, format)
                .map(Part::Image)
                .map_err(Error::Reasoner)
        };
        let mut parts = vec![
            Part::Text("The scene now, before the robot moves:".into()),
            encode(&at.before.image)?,
        ];
        for (i, c) in candidates.iter().enumerate() {
            let grid = key_frame_grid(c.video).ok_or_else(|| {
                Error::Reasoner(format!("candidate {} has no frames to show", i + 1))
            })?;
            parts.push(Part::Text(format!("Candidate {}:", i + 1)));
            parts.push(encode(&grid)?);
        }
        let plan = r.plan_text();
        let count = candidates.len().to_string();
        let text = r.settings.templates.critic.render(&[
            ("instruction", at.instruction),
            ("embodiment", &r.settings.embodiment),
            ("plan", &plan),
            ("subtask", &at.subtask.name),
            ("subtask_description", &at.subtask.description),
            ("prompt", at.prompt),
            ("count", &count),
        ]);
        parts.push(Part::Text(text));
        let n = candidates.len();
        let scored = r.ask("critic", parts, CRITIQUE_SHAPE, &|answer: &str| {
            answer::parse_critique(answer, n)
        })?;
        Ok(scored
            .into_iter()
            .map(|(score, reason)| CandidateScore {
                score: score / 100.0,
                reason,
            })
            .collect())
    }

    fn threshold(&self) -> Option<f64> {
        Some(self.threshold)
    }

    fn drain_calls(&mut self) -> Vec<ModelCall> {
        self.reasoner.drain_calls()
    }
}

/// `KEY_FRAMES` frames of `video`, evenly spread from the first to the
/// last, tiled 2 x 2 at half size (one frame's size in all), or `None` for
/// a video without frames.
pub fn key_frame_grid(video: &Video) -> Option<Image> {
    let first = video.frames.first()?;
    let (w, h) = (first.width / 2, first.height / 2);
    let last = video.frames.len() - 1;
    let mut grid = Image::filled(w * 2, h * 2, [0, 0, 0]);
    for k in 0..KEY_FRAMES {
        let frame = &video.frames[k * last / (KEY_FRAMES - 1)];
        let (ox, oy) = ((k as u32 % 2) * w, (k as u32 / 2) * h);
        for y in 0..h {
            for x in 0..w {
                // The mean of each 2 x 2 block.
                let mut sum = [0u32; 3];
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (sx, sy) = (2 * x + dx, 2 * y + dy);
                    if sx < frame.width && sy < frame.height {
                        let p = frame.pixel(sx, sy);
                        for c in 0..3 {
                            sum[c] += p[c] as u32;
                        }
                    }
                }
                grid.put_pixel((ox + x) as i64, (oy + y) as i64, sum.map(|s| (s / 4) as u8));
            }
        }
    }
    Some(grid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_shows_the_first_and_last_frames_at_half_size() {
        let frames: Vec<Image> = (0..10u8)
            .map(|k| Image::filled(8, 6, [k * 20, 0, 0]))
            .collect();
        let grid = key_frame_grid(&Video { frames, fps: 8.0 }).unwrap();
        assert_eq!((grid.width, grid.height), (8, 6));
        assert_eq!(grid.pixel(0, 0), [0, 0, 0], "the first frame, top left");
        assert_eq!(
            grid.pixel(7, 5),
            [180, 0, 0],
            "the last frame, bottom right"
        );
        assert_eq!(grid.pixel(4, 0), [60, 0, 0], "frame 3 of 10, top right");
        assert!(key_frame_grid(&Video {
            frames: vec![],
            fps: 8.0
        })
        .is_none());
    }
}
