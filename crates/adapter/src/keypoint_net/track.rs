//! Keeping a keypoint on the same part through a video. The two arms look
//! alike, so a heatmap can peak on the wrong one in a frame or two; a
//! keypoint does not cross the frame between two frames, so over a video
//! the peak chosen in each frame is the one on the path that best trades
//! heatmap probability against motion (a Viterbi pass over each frame's
//! strongest local maxima).

/// Local maxima considered per frame.
const CANDIDATES_PER_FRAME: usize = 3;

/// How far a keypoint plausibly moves between frames, cells: the standard
/// deviation of the Gaussian motion prior.
pub const MOTION_SIGMA_CELLS: f64 = 2.0;

/// The strongest local maxima of a `cells` x `cells` heatmap (row-major),
/// strongest first, as (cell, probability); never empty for a non-empty map.
pub fn peak_candidates(map: &[f32], cells: usize) -> Vec<(usize, f32)> {
    let at = |x: usize, y: usize| map[y * cells + x];
    let mut peaks: Vec<(usize, f32)> = (0..map.len())
        .filter(|&c| {
            let (x, y) = (c % cells, c / cells);
            let p = at(x, y);
            (y.saturating_sub(1)..(y + 2).min(cells))
                .all(|ny| (x.saturating_sub(1)..(x + 2).min(cells)).all(|nx| at(nx, ny) <= p))
        })
        .map(|c| (c, map[c]))
        .collect();
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1));
    peaks.truncate(CANDIDATES_PER_FRAME);
    peaks
}

/// For one keypoint over a video: per frame, the index of the chosen
/// candidate, or `None` where the frame has none (the keypoint is missing
/// there; the path picks up again after it, with the gap's motion allowed).
pub fn smoothest_path(candidates: &[Vec<(usize, f32)>], cells: usize) -> Vec<Option<usize>> {
    let distance2 = |a: usize, b: usize| {
        let (dx, dy) = (
            (a % cells) as f64 - (b % cells) as f64,
            (a / cells) as f64 - (b / cells) as f64,
        );
        dx * dx + dy * dy
    };
    let log_p = |p: f32| (p.max(1e-12) as f64).ln();
    // Per frame with candidates: the best score ending at each candidate and
    // the candidate of the previous such frame it came from.
    let mut scores: Vec<Vec<f64>> = Vec::with_capacity(candidates.len());
    let mut from: Vec<Vec<usize>> = Vec::with_capacity(candidates.len());
    // The last frame before this one that had candidates.
    let mut previous: Option<usize> = None;
    for (t, frame) in candidates.iter().enumerate() {
        let (mut here, mut back) = (Vec::new(), Vec::new());
        for &(cell, p) in frame {
            let (best, arg) = match previous {
                None => (0.0, 0),
                Some(pt) => {
                    let gap = (t - pt) as f64;
                    candidates[pt]
                        .iter()
                        .zip(&scores[pt])
                        .enumerate()
                        .map(|(i, (&(prev, _), &s))| {
                            let motion =
                                distance2(cell, prev) / (2.0 * MOTION_SIGMA_CELLS.powi(2) * gap);
                            (s - motion, i)
                        })
                        .max_by(|a, b| a.0.total_cmp(&b.0))
                        .unwrap_or((0.0, 0))
                }
            };
            here.push(best + log_p(p));
            back.push(arg);
        }
        if !frame.is_empty() {
            previous = Some(t);
        }
        scores.push(here);
        from.push(back);
    }
    // Back from the best end.
    let mut path = vec![None; candidates.len()];
    let mut t = candidates.len();
    let mut pick: Option<usize> = None;
    while t > 0 {
        t -= 1;
        if candidates[t].is_empty() {
            continue;
        }
        let i = match pick {
            Some(i) => i,
            None => scores[t]
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map_or(0, |(i, _)| i),
        };
        path[t] = Some(i);
        pick = Some(from[t][i]);
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map_with(cells: usize, peaks: &[(usize, usize, f32)]) -> Vec<f32> {
        let mut map = vec![0.001; cells * cells];
        for &(x, y, p) in peaks {
            map[y * cells + x] = p;
        }
        map
    }

    #[test]
    fn candidates_are_local_maxima_strongest_first() {
        let map = map_with(8, &[(1, 1, 0.2), (6, 6, 0.5), (2, 1, 0.1), (4, 0, 0.3)]);
        let c = peak_candidates(&map, 8);
        assert_eq!(c.iter().map(|p| p.0).collect::<Vec<_>>(), [54, 4, 9]);
    }

    #[test]
    fn a_stronger_peak_across_the_frame_for_one_frame_is_not_followed() {
        let cells = 24;
        // The keypoint walks right along row 5; in frame 2 the other arm's
        // look-alike at column 20 is stronger than it.
        let maps = [
            map_with(cells, &[(3, 5, 0.6), (20, 5, 0.2)]),
            map_with(cells, &[(4, 5, 0.6), (20, 5, 0.2)]),
            map_with(cells, &[(5, 5, 0.3), (20, 5, 0.6)]),
            map_with(cells, &[(6, 5, 0.6), (20, 5, 0.2)]),
        ];
        let candidates: Vec<_> = maps.iter().map(|m| peak_candidates(m, cells)).collect();
        let chosen: Vec<usize> = smoothest_path(&candidates, cells)
            .iter()
            .zip(&candidates)
            .map(|(i, c)| c[i.unwrap()].0 % cells)
            .collect();
        assert_eq!(chosen, [3, 4, 5, 6]);
        // Alone, that frame's strongest peak is the look-alike.
        let alone = smoothest_path(&candidates[2..3], cells);
        assert_eq!(candidates[2][alone[0].unwrap()].0 % cells, 20);
    }

    #[test]
    fn frames_where_the_keypoint_is_missing_are_skipped() {
        let cells = 16;
        let candidates = vec![
            peak_candidates(&map_with(cells, &[(2, 2, 0.9)]), cells),
            Vec::new(),
            peak_candidates(&map_with(cells, &[(3, 2, 0.4), (14, 2, 0.5)]), cells),
        ];
        let path = smoothest_path(&candidates, cells);
        assert_eq!(path[1], None);
        assert_eq!(candidates[2][path[2].unwrap()].0, 2 * cells + 3);
    }
}
