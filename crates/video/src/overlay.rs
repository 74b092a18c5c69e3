//! Keypoints and skeletons drawn over frames (anti-aliased, with tiny-skia),
//! so a person sees what the adapter read from a video, or how detected
//! keypoints compare with the projected ground truth.

use pa_core::{Image, Video};
use tiny_skia::{LineCap, Paint, PathBuilder, Pixmap, Stroke, Transform};

/// One set of keypoints to draw on every frame, in one colour.
#[derive(Clone, Debug)]
pub struct Layer<'a> {
    /// Per frame, per keypoint: pixel position, or `None` where missing.
    pub keypoints_px: &'a [Vec<Option<[f64; 2]>>],
    /// Keypoint index pairs joined by lines.
    pub edges: &'a [(usize, usize)],
    /// RGB colour.
    pub colour: [u8; 3],
    /// How each keypoint is marked.
    pub mark: Mark,
}

/// How a keypoint is marked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// A ring around it (detected keypoints).
    Ring,
    /// A cross on it (ground truth), so both show where they coincide.
    Cross,
}

/// Colour of detected keypoints in overlays.
pub const DETECTED: [u8; 3] = [255, 255, 255];
/// Colour of projected ground-truth keypoints in overlays.
pub const GROUND_TRUTH: [u8; 3] = [255, 40, 40];

/// Draws `layers` on a copy of every frame of `video`; a layer with fewer
/// frames than the video draws nothing on the rest.
pub fn overlay_video(video: &Video, layers: &[Layer]) -> Video {
    let frames = video
        .frames
        .iter()
        .enumerate()
        .map(|(k, frame)| {
            let mut out = frame.clone();
            for layer in layers {
                if let Some(points) = layer.keypoints_px.get(k) {
                    draw_keypoints(&mut out, points, layer.edges, layer.colour, layer.mark);
                }
            }
            out
        })
        .collect();
    Video {
        frames,
        fps: video.fps,
    }
}

/// Draws the skeleton edges (where both ends are present) and a mark at
/// every present keypoint onto `image`, each outlined in black so it shows
/// on any background.
pub fn draw_keypoints(
    image: &mut Image,
    points: &[Option<[f64; 2]>],
    edges: &[(usize, usize)],
    colour: [u8; 3],
    mark: Mark,
) {
    let Some(mut pixmap) = Pixmap::new(image.width, image.height) else {
        return;
    };
    for (dst, src) in pixmap
        .data_mut()
        .chunks_exact_mut(4)
        .zip(image.rgb.chunks_exact(3))
    {
        dst.copy_from_slice(&[src[0], src[1], src[2], 255]);
    }
    let mut paint = Paint::default();
    paint.set_color_rgba8(colour[0], colour[1], colour[2], 255);
    paint.anti_alias = true;
    let mut outline = paint.clone();
    outline.set_color_rgba8(0, 0, 0, 200);
    let scale = (image.width.max(image.height) as f32 / 384.0).max(1.0);
    let stroke = |width: f32| Stroke {
        width: width * scale,
        line_cap: LineCap::Round,
        ..Default::default()
    };
    let mut path = PathBuilder::new();
    for &(a, b) in edges {
        if let (Some(Some(p)), Some(Some(q))) = (points.get(a), points.get(b)) {
            path.move_to(p[0] as f32, p[1] as f32);
            path.line_to(q[0] as f32, q[1] as f32);
        }
    }
    let r = 4.0 * scale;
    for p in points.iter().flatten() {
        let (x, y) = (p[0] as f32, p[1] as f32);
        match mark {
            Mark::Ring => path.push_circle(x, y, r),
            Mark::Cross => {
                path.move_to(x - r, y - r);
                path.line_to(x + r, y + r);
                path.move_to(x - r, y + r);
                path.line_to(x + r, y - r);
            }
        }
    }
    if let Some(p) = path.finish() {
        pixmap.stroke_path(&p, &outline, &stroke(3.0), Transform::identity(), None);
        pixmap.stroke_path(&p, &paint, &stroke(1.4), Transform::identity(), None);
    }
    for (dst, src) in image
        .rgb
        .chunks_exact_mut(3)
        .zip(pixmap.data().chunks_exact(4))
    {
        dst.copy_from_slice(&src[..3]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_present_keypoints_and_edges_only() {
        let video = Video {
            frames: vec![Image::filled(64, 64, [0, 0, 0]); 2],
            fps: 16.0,
        };
        let kps = vec![
            vec![Some([10.0, 10.0]), Some([50.0, 10.0]), None],
            vec![None, None, Some([30.0, 40.0])],
        ];
        let edges = [(0, 1), (1, 2)];
        let out = overlay_video(
            &video,
            &[Layer {
                keypoints_px: &kps,
                edges: &edges,
                colour: [255, 0, 0],
                mark: Mark::Ring,
            }],
        );
        assert_eq!(out.frames.len(), 2);
        let red = |img: &Image, x, y| img.pixel(x, y)[0] > 100;
        // Frame 0: both ends of edge 0 and the line between them.
        assert!(red(&out.frames[0], 30, 10));
        assert!(!red(&out.frames[0], 30, 40));
        // Frame 1: only the lone keypoint's ring, no edge.
        assert!(!red(&out.frames[1], 30, 10));
        let ring: usize = (26..35)
            .flat_map(|x| (36..45).map(move |y| (x, y)))
            .filter(|&(x, y)| red(&out.frames[1], x, y))
            .count();
        assert!(ring > 5, "{ring}");
        // The input is untouched.
        assert_eq!(video.frames[0].pixel(30, 10), [0, 0, 0]);
    }
}
