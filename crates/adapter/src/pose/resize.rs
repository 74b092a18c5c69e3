//! OpenCV's bilinear resize (`cv2.resize(..., interpolation=INTER_LINEAR)`)
//! of 8-bit RGB frames, to the bit, because Ultralytics' letterbox calls it:
//! a pose model sees what its predictor would feed it, whatever the camera's
//! size. No crate reproduces OpenCV's fixed-point arithmetic (the image
//! crate's filters are antialiased, and shift keypoints by pixels when a
//! large frame is scaled down), hence this file.
//!
//! What OpenCV does, and so what this does: source positions
//! `(d + 0.5) * scale - 0.5` in single precision; horizontal weights clamped
//! at the borders, vertical ones not (rows outside are the edge row);
//! weights in 11-bit fixed point, rounded half to even; the vertical pass
//! rounded as its vector code does (inputs shifted right by 4, products'
//! high halves, `+ 2 >> 2`); and an exact halving of both sides averaged
//! over 2 x 2 pixels (OpenCV's switch to its area filter).

use pa_core::Image;

/// Fixed-point weights: 1.0 is this.
const WEIGHT_ONE: f32 = 2048.0;

/// One output position's two source indices and weights.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Tap {
    from: [usize; 2],
    weight: [i32; 2],
}

/// The taps of an axis from `source` to `target` samples; `clamp_weights`
/// as OpenCV does horizontally (a position outside takes the edge sample
/// whole), not vertically (both rows are clamped, the weights are not).
fn taps(source: usize, target: usize, clamp_weights: bool) -> Vec<Tap> {
    let inverse_scale = target as f64 / source as f64;
    let scale = 1.0 / inverse_scale;
    let last = source as i64 - 1;
    (0..target)
        .map(|d| {
            let position = ((d as f64 + 0.5) * scale - 0.5) as f32;
            let mut index = position.floor() as i64;
            let mut fraction = position - index as f32;
            if clamp_weights {
                if index < 0 {
                    (index, fraction) = (0, 0.0);
                }
                if index >= last {
                    (index, fraction) = (last, 0.0);
                }
            }
            let clamp = |i: i64| i.clamp(0, last) as usize;
            Tap {
                from: [clamp(index), clamp(index + 1)],
                weight: [
                    ((1.0 - fraction) * WEIGHT_ONE).round_ties_even() as i32,
                    (fraction * WEIGHT_ONE).round_ties_even() as i32,
                ],
            }
        })
        .collect()
}

/// `frame` resized to `width` x `height` pixels as OpenCV's INTER_LINEAR
/// does it. A frame of that size already comes back as it is.
pub fn resize_linear(frame: &Image, width: u32, height: u32) -> Image {
    let (sw, sh) = (frame.width as usize, frame.height as usize);
    let (w, h) = (width as usize, height as usize);
    if (sw, sh) == (w, h) || sw == 0 || sh == 0 || w == 0 || h == 0 {
        return Image {
            width,
            height,
            rgb: if (sw, sh) == (w, h) {
                frame.rgb.clone()
            } else {
                vec![0; w * h * 3]
            },
        };
    }
    if sw == 2 * w && sh == 2 * h {
        return halve(frame, w, h);
    }
    let across = taps(sw, w, true);
    let down = taps(sh, h, false);
    // Each source row resized horizontally, in weight units.
    let rows: Vec<Vec<i32>> = (0..sh)
        .map(|y| {
            let src = &frame.rgb[y * sw * 3..(y + 1) * sw * 3];
            let mut row = Vec::with_capacity(w * 3);
            for t in &across {
                for c in 0..3 {
                    row.push(
                        src[t.from[0] * 3 + c] as i32 * t.weight[0]
                            + src[t.from[1] * 3 + c] as i32 * t.weight[1],
                    );
                }
            }
            row
        })
        .collect();
    let mut rgb = Vec::with_capacity(w * h * 3);
    for t in &down {
        let (upper, lower) = (&rows[t.from[0]], &rows[t.from[1]]);
        for (a, b) in upper.iter().zip(lower) {
            rgb.push(blend_rows(*a, *b, t.weight));
        }
    }
    Image { width, height, rgb }
}

/// OpenCV's vertical pass for 8-bit output, as its vector code rounds.
fn blend_rows(upper: i32, lower: i32, weight: [i32; 2]) -> u8 {
    let high_half = |v: i32, w: i32| ((v >> 4).clamp(i16::MIN as i32, i16::MAX as i32) * w) >> 16;
    ((high_half(upper, weight[0]) + high_half(lower, weight[1]) + 2) >> 2).clamp(0, 255) as u8
}

/// Both sides halved exactly: the mean of each 2 x 2 block, rounded.
fn halve(frame: &Image, w: usize, h: usize) -> Image {
    let sw = frame.width as usize;
    let at = |x: usize, y: usize, c: usize| frame.rgb[(y * sw + x) * 3 + c] as u32;
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let sum = at(2 * x, 2 * y, c)
                    + at(2 * x + 1, 2 * y, c)
                    + at(2 * x, 2 * y + 1, c)
                    + at(2 * x + 1, 2 * y + 1, c);
                rgb.push(((sum + 2) >> 2) as u8);
            }
        }
    }
    Image {
        width: w as u32,
        height: h as u32,
        rgb,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(width: u32, height: u32, f: impl Fn(u32, u32, usize) -> u8) -> Image {
        let mut rgb = Vec::new();
        for y in 0..height {
            for x in 0..width {
                for c in 0..3 {
                    rgb.push(f(x, y, c));
                }
            }
        }
        Image { width, height, rgb }
    }

    #[test]
    fn a_uniform_frame_stays_uniform_at_any_size() {
        let grey = frame(37, 23, |_, _, c| [10, 128, 255][c]);
        for (w, h) in [(384, 216), (11, 7), (74, 46), (36, 23)] {
            let out = resize_linear(&grey, w, h);
            assert_eq!((out.width, out.height), (w, h));
            assert!(out.rgb.chunks(3).all(|p| p == [10, 128, 255]), "{w} x {h}");
        }
    }

    #[test]
    fn halving_averages_blocks_and_the_same_size_is_a_copy() {
        let f = frame(4, 2, |x, _, _| (x * 50) as u8);
        assert_eq!(resize_linear(&f, 2, 1).rgb, vec![25, 25, 25, 125, 125, 125]);
        assert_eq!(resize_linear(&f, 4, 2), f);
    }

    #[test]
    fn weights_are_those_of_opencv() {
        // 384 -> 640: the first output sits before the first source pixel
        // (horizontally the edge pixel whole), the second 0.4 past it.
        let t = taps(384, 640, true);
        assert_eq!(
            t[0],
            Tap {
                from: [0, 1],
                weight: [2048, 0]
            }
        );
        assert_eq!(
            t[1],
            Tap {
                from: [0, 1],
                weight: [1229, 819]
            }
        );
        assert_eq!(
            t[639],
            Tap {
                from: [383, 383],
                weight: [2048, 0]
            }
        );
        // Vertically the weights stay, both rows are the edge row.
        let t = taps(384, 640, false);
        assert_eq!(
            t[0],
            Tap {
                from: [0, 0],
                weight: [410, 1638]
            }
        );
    }
}
