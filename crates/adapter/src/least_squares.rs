//! Levenberg-Marquardt over a few parameters with a numeric Jacobian: what
//! the camera fit ([`crate::calibrate`]) and the joint refinement
//! ([`crate::refine`]) both minimise with. Written here rather than taken
//! from a crate: the solver crates on crates.io work on nalgebra types in a
//! tree built on glam, the problems are small (6-20 parameters), and their
//! parameters move on their own terms (a pose perturbed in its own frame,
//! joints clamped to their limits).

/// When a step counts as progress, and how the damping starts and moves.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// Outer iterations at most.
    pub iterations: usize,
    /// Damping at the start.
    pub lambda: f64,
    /// Smallest damping.
    pub lambda_floor: f64,
    /// Added to each diagonal term before damping (keeps it positive).
    pub diagonal_epsilon: f64,
    /// Damped steps tried per iteration before giving up.
    pub tries: usize,
    /// When an accepted step ends the search.
    pub stop: Stop,
}

/// What ends the search once a step was accepted.
#[derive(Clone, Copy, Debug)]
pub enum Stop {
    /// The step's largest component was below this.
    StepBelow(f64),
    /// The cost fell by less than this fraction.
    DecreaseBelow(f64),
}

/// The parameters near `start` whose `residuals` have the least sum of
/// squares. `moved(x, delta)` applies a step of `free` components;
/// `constrain` is applied to each candidate (not to the Jacobian's probes).
pub fn minimize<S: Clone>(
    start: S,
    free: usize,
    residuals: impl Fn(&S) -> Vec<f64>,
    moved: impl Fn(&S, &[f64]) -> S,
    constrain: impl Fn(&mut S),
    settings: &Settings,
) -> S {
    let cost = |x: &S| residuals(x).iter().map(|r| r * r).sum::<f64>();
    let mut x = start;
    let mut current = cost(&x);
    let mut lambda = settings.lambda;
    for _ in 0..settings.iterations {
        let r0 = residuals(&x);
        let n = r0.len();
        if n < free {
            break;
        }
        // Central differences, one column per parameter.
        let step = 1e-6;
        let columns: Vec<Vec<f64>> = (0..free)
            .map(|j| {
                let mut p = vec![0.0; free];
                p[j] = step;
                let plus = residuals(&moved(&x, &p));
                p[j] = -step;
                let minus = residuals(&moved(&x, &p));
                plus.iter()
                    .zip(&minus)
                    .map(|(a, b)| (a - b) / (2.0 * step))
                    .collect()
            })
            .collect();
        let mut jtj = vec![vec![0.0; free]; free];
        let mut jtr = vec![0.0; free];
        for a in 0..free {
            jtr[a] = columns[a].iter().zip(&r0).map(|(j, r)| j * r).sum();
            for b in a..free {
                let v: f64 = columns[a].iter().zip(&columns[b]).map(|(x, y)| x * y).sum();
                jtj[a][b] = v;
                jtj[b][a] = v;
            }
        }
        let mut improved = false;
        for _ in 0..settings.tries {
            let mut m = jtj.clone();
            for (a, row) in m.iter_mut().enumerate() {
                row[a] += lambda * (jtj[a][a] + settings.diagonal_epsilon);
            }
            let Some(delta) = solve(m, jtr.iter().map(|v| -v).collect()) else {
                lambda *= 10.0;
                continue;
            };
            let mut candidate = moved(&x, &delta);
            constrain(&mut candidate);
            let c = cost(&candidate);
            if c < current {
                improved = match settings.stop {
                    Stop::StepBelow(tiny) => {
                        delta.iter().map(|d| d.abs()).fold(0.0, f64::max) >= tiny
                    }
                    Stop::DecreaseBelow(fraction) => (current - c) > fraction * current.max(1e-12),
                };
                x = candidate;
                current = c;
                lambda = (lambda / 3.0).max(settings.lambda_floor);
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    x
}

/// Solves the square system `m x = b` by Gaussian elimination with partial
/// pivoting; `None` when it is singular.
pub fn solve(mut m: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[pivot][col].abs() < 1e-300 {
            return None;
        }
        m.swap(col, pivot);
        b.swap(col, pivot);
        let (pivot_row, pivot_b) = (m[col].clone(), b[col]);
        for row in col + 1..n {
            let f = m[row][col] / pivot_row[col];
            for (x, p) in m[row].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            b[row] -= f * pivot_b;
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| m[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / m[row][row];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normal_equations_are_solved() {
        let mut m = vec![vec![0.0; 6]; 6];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = if i == j {
                    4.0
                } else {
                    1.0 / (1.0 + i as f64 + j as f64)
                };
            }
        }
        let x = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0];
        let b: Vec<f64> = (0..6)
            .map(|i| (0..6).map(|j| m[i][j] * x[j]).sum())
            .collect();
        let got = solve(m, b).unwrap();
        for (g, w) in got.iter().zip(x) {
            assert!((g - w).abs() < 1e-12);
        }
        assert!(solve(vec![vec![0.0; 6]; 6], vec![1.0; 6]).is_none());
    }
}
