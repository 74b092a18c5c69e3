//! The keypoint detector for the simulator: finds each joint marker by its
//! colour, from pixels alone, and reports a marker it cannot see as missing.

use pa_core::Image;

/// The marker colour of keypoint `k` of `count`, as the simulator draws
/// them: evenly spaced hues at full saturation and value, so every marker
/// has one channel at 255 and one at 0, which no shaded surface of the
/// scene reaches.
pub fn marker_color(k: usize, count: usize) -> [u8; 3] {
    let h = k as f64 / count as f64 * 6.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    let (r, g, b) = match h as usize {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

/// A keypoint per marker colour: the centroid of matching pixels, in pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerDetector {
    /// Marker colour of each keypoint, in keypoint order.
    pub colors: Vec<[u8; 3]>,
    /// Largest per-channel difference that still matches a colour.
    pub tolerance: u8,
    /// Fewest matching pixels for a keypoint to count as seen.
    pub min_pixels: u32,
}

/// Per keypoint: `[x, y]` in pixels, or `None` when not seen.
pub type Keypoints = Vec<Option<[f64; 2]>>;

/// Finds a robot's keypoints in a frame: the simulator's marker detector, or
/// a learned pose model ([`crate::pose`]).
pub trait KeypointDetector: Send + Sync {
    /// Per keypoint, in the embodiment's order, its pixel position or `None`.
    fn detect(&self, image: &Image) -> pa_core::Result<Keypoints>;
    /// Keypoints of every frame of a video, in order. A detector that can
    /// use a frame's neighbours (to keep a keypoint on the same arm)
    /// overrides it; by default each frame is on its own.
    fn detect_video(&self, frames: &[Image]) -> pa_core::Result<Vec<Keypoints>> {
        frames.iter().map(|f| self.detect(f)).collect()
    }
    /// What it is, for records.
    fn describe(&self) -> String;
    /// What it is as it runs on frames of `frame_px` (width, height), for
    /// messages about what it found there: by default [`describe`]; a pose
    /// model names its file and the input size such frames are run at
    /// (`pose model best.onnx at 640x384 px`).
    ///
    /// [`describe`]: KeypointDetector::describe
    fn describe_at(&self, frame_px: [u32; 2]) -> String {
        let _ = frame_px;
        self.describe()
    }
}

impl KeypointDetector for MarkerDetector {
    fn detect(&self, image: &Image) -> pa_core::Result<Keypoints> {
        Ok(MarkerDetector::detect(self, image))
    }

    fn describe(&self) -> String {
        format!("marker colours ({} keypoints)", self.colors.len())
    }
}

/// Fewest pixels of a marker for its keypoint to count as seen, by the
/// detector and by a collection's visibility labels.
pub const MARKER_MIN_PIXELS: u32 = 4;

impl MarkerDetector {
    /// A detector for markers of `colors`.
    pub fn new(colors: Vec<[u8; 3]>) -> Self {
        Self {
            colors,
            tolerance: 40,
            min_pixels: MARKER_MIN_PIXELS,
        }
    }

    /// Finds every marker in `image`.
    pub fn detect(&self, image: &Image) -> Keypoints {
        let n = self.colors.len();
        let mut sums = vec![(0.0f64, 0.0f64, 0u32); n];
        let tol = self.tolerance as i16;
        let w = image.width as usize;
        for (p, px) in image.rgb.chunks_exact(3).enumerate() {
            // Markers are fully saturated: one channel high, one low.
            let (hi, lo) = (px[0].max(px[1]).max(px[2]), px[0].min(px[1]).min(px[2]));
            if hi < 255 - self.tolerance || lo > self.tolerance {
                continue;
            }
            let found = self
                .colors
                .iter()
                .position(|c| (0..3).all(|k| (px[k] as i16 - c[k] as i16).abs() <= tol));
            if let Some(k) = found {
                let s = &mut sums[k];
                s.0 += (p % w) as f64 + 0.5;
                s.1 += (p / w) as f64 + 0.5;
                s.2 += 1;
            }
        }
        sums.into_iter()
            .map(|(x, y, c)| (c >= self.min_pixels).then(|| [x / c as f64, y / c as f64]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_centroids_and_reports_missing() {
        let mut img = Image::filled(32, 32, [40, 40, 40]);
        for y in 10..14 {
            for x in 4..8 {
                img.put_pixel(x, y, [255, 0, 0]);
            }
        }
        // Too few pixels of the second colour: missing.
        img.put_pixel(20, 20, [0, 255, 0]);
        let d = MarkerDetector::new(vec![[255, 0, 0], [0, 255, 0], [0, 0, 255]]);
        let k = d.detect(&img);
        assert_eq!(k[0], Some([6.0, 12.0]));
        assert_eq!(k[1], None);
        assert_eq!(k[2], None);
    }
}
