//! What a driver sends between a trajectory's points: a cubic spline through
//! them (position, velocity and acceleration continuous, at rest at both
//! ends) instead of straight lines, whose velocity steps at every point. The
//! samples a driver streams at its control period are checked one by one
//! against the limits times the speed scale; where they exceed them the
//! motion is slowed (the spline's shape kept, its time stretched) rather
//! than sent.
//!
//! Written here rather than taken from a crate: the spline crates on
//! crates.io offer Catmull-Rom and Hermite keys (velocity-continuous only)
//! or need the derivatives given; a clamped natural spline is a tridiagonal
//! solve of a few lines.

use pa_core::{JointLimits, Trajectory};

/// A clamped cubic spline per column through a trajectory's points, time
/// from its first point.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothPath {
    /// Knot times, seconds from the start.
    times_s: Vec<f64>,
    /// Per column, the positions at the knots.
    positions: Vec<Vec<f64>>,
    /// Per column, the second derivatives at the knots.
    curvature: Vec<Vec<f64>>,
}

/// One instant of a path: positions, velocities, accelerations per column.
#[derive(Clone, Debug, PartialEq)]
pub struct PathPoint {
    /// Radians (or metres).
    pub position: Vec<f64>,
    /// Per second.
    pub velocity: Vec<f64>,
    /// Per second squared.
    pub acceleration: Vec<f64>,
}

impl SmoothPath {
    /// The spline through columns `cols` of `t` (already validated), at
    /// rest at its first and last points.
    pub fn through(t: &Trajectory, cols: &[usize]) -> Self {
        let t0 = t.times_s.first().copied().unwrap_or(0.0);
        let times_s: Vec<f64> = t.times_s.iter().map(|x| x - t0).collect();
        let positions: Vec<Vec<f64>> = cols
            .iter()
            .map(|&c| t.positions.iter().map(|row| row[c]).collect())
            .collect();
        let curvature = positions.iter().map(|y| clamped(&times_s, y)).collect();
        Self {
            times_s,
            positions,
            curvature,
        }
    }

    /// The same path taken `factor` times slower.
    pub fn stretched(&self, factor: f64) -> Self {
        let times_s: Vec<f64> = self.times_s.iter().map(|t| t * factor).collect();
        let curvature = self
            .positions
            .iter()
            .map(|y| clamped(&times_s, y))
            .collect();
        Self {
            times_s,
            positions: self.positions.clone(),
            curvature,
        }
    }

    /// Its length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.times_s.last().copied().unwrap_or(0.0)
    }

    /// Knot times, seconds from the start.
    pub fn knot_times_s(&self) -> &[f64] {
        &self.times_s
    }

    /// Positions, velocities and accelerations at `t_s` (held at the ends).
    pub fn at(&self, t_s: f64) -> PathPoint {
        let n = self.times_s.len();
        let mut p = PathPoint {
            position: Vec::with_capacity(self.positions.len()),
            velocity: Vec::with_capacity(self.positions.len()),
            acceleration: Vec::with_capacity(self.positions.len()),
        };
        for (y, m) in self.positions.iter().zip(&self.curvature) {
            if n < 2 || t_s <= 0.0 || t_s >= self.duration_s() {
                let end = if n < 2 || t_s <= 0.0 { y[0] } else { y[n - 1] };
                p.position.push(end);
                p.velocity.push(0.0);
                p.acceleration.push(0.0);
                continue;
            }
            let i = self.times_s.partition_point(|&x| x <= t_s).clamp(1, n - 1) - 1;
            let h = self.times_s[i + 1] - self.times_s[i];
            let a = (self.times_s[i + 1] - t_s) / h;
            let b = 1.0 - a;
            p.position.push(
                a * y[i]
                    + b * y[i + 1]
                    + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * h * h / 6.0,
            );
            p.velocity.push(
                (y[i + 1] - y[i]) / h - (3.0 * a * a - 1.0) / 6.0 * h * m[i]
                    + (3.0 * b * b - 1.0) / 6.0 * h * m[i + 1],
            );
            p.acceleration.push(a * m[i] + b * m[i + 1]);
        }
        p
    }

    /// The positions every `period_s` from the start to the end (the last
    /// sample at the end itself), each clamped into `limits`.
    pub fn samples(&self, period_s: f64, limits: &[JointLimits]) -> Vec<Vec<f64>> {
        let n = (self.duration_s() / period_s - 1e-9).ceil().max(0.0) as usize;
        (0..=n)
            .map(|k| {
                let q = self
                    .at((k as f64 * period_s).min(self.duration_s()))
                    .position;
                q.iter()
                    .zip(limits)
                    .map(|(v, l)| v.clamp(l.lower, l.upper))
                    .collect()
            })
            .collect()
    }
}

/// Second derivatives of the cubic spline through `(x, y)` with zero slope
/// at both ends (a tridiagonal system, solved by elimination).
fn clamped(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    let slope: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    // Row i: sub[i] m[i-1] + diag[i] m[i] + sup[i] m[i+1] = rhs[i].
    let mut sub = vec![0.0; n];
    let mut diag = vec![0.0; n];
    let mut sup = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    diag[0] = 2.0 * h[0];
    sup[0] = h[0];
    rhs[0] = 6.0 * slope[0];
    for i in 1..n - 1 {
        sub[i] = h[i - 1];
        diag[i] = 2.0 * (h[i - 1] + h[i]);
        sup[i] = h[i];
        rhs[i] = 6.0 * (slope[i] - slope[i - 1]);
    }
    sub[n - 1] = h[n - 2];
    diag[n - 1] = 2.0 * h[n - 2];
    rhs[n - 1] = -6.0 * slope[n - 2];
    for i in 1..n {
        let w = sub[i] / diag[i - 1];
        diag[i] -= w * sup[i - 1];
        rhs[i] -= w * rhs[i - 1];
    }
    let mut m = vec![0.0; n];
    m[n - 1] = rhs[n - 1] / diag[n - 1];
    for i in (0..n - 1).rev() {
        m[i] = (rhs[i] - sup[i] * m[i + 1]) / diag[i];
    }
    m
}

/// A motion ready to stream: the path, its samples at the control period,
/// and how much it was slowed to keep every sample within the limits.
#[derive(Clone, Debug)]
pub struct Stream {
    /// The (possibly stretched) path.
    pub path: SmoothPath,
    /// Positions at every control period, from the start to the end.
    pub samples: Vec<Vec<f64>>,
    /// The period, seconds.
    pub period_s: f64,
    /// How many times longer than planned the motion takes (1 when it fit).
    pub slowed_by: f64,
}

impl Stream {
    /// The samples as a trajectory with `names`, for the execution monitor.
    pub fn as_trajectory(&self, names: Vec<String>) -> Trajectory {
        Trajectory {
            joint_names: names,
            times_s: (0..self.samples.len())
                .map(|k| (k as f64 * self.period_s).min(self.path.duration_s()))
                .collect(),
            positions: self.samples.clone(),
        }
    }
}

/// How far a streamed sample exceeds the limits: the largest ratio of a
/// velocity to its scaled limit and the square root of an acceleration's
/// (the factor by which time must stretch), with the first joint and
/// instant at fault. Velocities and accelerations are finite differences at
/// `period_s`, at rest before the first sample and after the last.
pub fn excess(
    samples: &[Vec<f64>],
    limits: &[JointLimits],
    speed_scale: f64,
    period_s: f64,
) -> (f64, Option<(usize, usize, String)>) {
    let mut worst = (1.0, None);
    let velocity = |k: isize, j: usize| -> f64 {
        if k < 0 || k as usize + 1 >= samples.len() {
            0.0
        } else {
            (samples[k as usize + 1][j] - samples[k as usize][j]) / period_s
        }
    };
    for k in 0..samples.len() as isize {
        for (j, l) in limits.iter().enumerate() {
            let v = velocity(k, j);
            let a = (v - velocity(k - 1, j)) / period_s;
            let rv = v.abs() / (l.velocity * speed_scale);
            let ra = (a.abs() / (l.acceleration * speed_scale)).sqrt();
            for (r, what) in [(rv, "velocity"), (ra, "acceleration")] {
                // A NaN (a non-finite sample) counts as the worst.
                if r.is_nan() || r > worst.0 {
                    let value = if what == "velocity" { v } else { a };
                    worst = (
                        if r.is_finite() { r } else { f64::INFINITY },
                        Some((k as usize, j, format!("{what} {value:.3}"))),
                    );
                }
            }
        }
    }
    worst
}

/// The stream of columns `cols` of `t` at `period_s`, slowed until every
/// sample keeps within `limits` (per column of `cols`) times `speed_scale`;
/// why it cannot be, if it cannot.
pub fn plan(
    t: &Trajectory,
    cols: &[usize],
    limits: &[JointLimits],
    speed_scale: f64,
    period_s: f64,
) -> Result<Stream, String> {
    let mut path = SmoothPath::through(t, cols);
    let mut slowed_by = 1.0;
    for _ in 0..12 {
        let samples = path.samples(period_s, limits);
        let (ratio, at) = excess(&samples, limits, speed_scale, period_s);
        match at {
            None => {
                return Ok(Stream {
                    path,
                    samples,
                    period_s,
                    slowed_by,
                })
            }
            Some(_) if ratio.is_finite() && slowed_by * ratio < 4.0 => {
                slowed_by *= ratio * 1.02;
                path = SmoothPath::through(t, cols).stretched(slowed_by);
            }
            Some((k, j, what)) => {
                return Err(format!(
                    "{} would reach {what} at t = {:.3} s, beyond {:.0}% of its limits even {slowed_by:.2} times slower",
                    t.joint_names[cols[j]],
                    k as f64 * period_s,
                    speed_scale * 100.0
                ))
            }
        }
    }
    Err(format!(
        "no smooth stream within {:.0}% of the limits was found",
        speed_scale * 100.0
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(n: usize) -> Vec<JointLimits> {
        vec![
            JointLimits {
                lower: -3.0,
                upper: 3.0,
                velocity: 1.0,
                acceleration: 2.0,
            };
            n
        ]
    }

    fn coarse() -> Trajectory {
        Trajectory {
            joint_names: vec!["a".into()],
            times_s: vec![0.0, 0.5, 1.4, 2.0, 2.9],
            positions: vec![vec![0.0], vec![0.1], vec![0.5], vec![0.6], vec![0.6]],
        }
    }

    #[test]
    fn the_spline_passes_through_the_points_at_rest_at_both_ends() {
        let t = coarse();
        let p = SmoothPath::through(&t, &[0]);
        for (time, row) in t.times_s.iter().zip(&t.positions) {
            assert!((p.at(*time).position[0] - row[0]).abs() < 1e-12);
        }
        assert_eq!(p.at(0.0).velocity[0], 0.0);
        assert!(p.at(1e-6).velocity[0].abs() < 1e-4);
        assert!(p.at(2.9 - 1e-6).velocity[0].abs() < 1e-4);
        // Velocity and acceleration continuous across a knot.
        let (l, r) = (p.at(1.4 - 1e-7), p.at(1.4 + 1e-7));
        assert!((l.velocity[0] - r.velocity[0]).abs() < 1e-5);
        assert!((l.acceleration[0] - r.acceleration[0]).abs() < 1e-4);
    }

    #[test]
    fn a_linear_stream_would_break_the_acceleration_limit_the_spline_does_not() {
        let t = coarse();
        let l = limits(1);
        // Linear interpolation at 125 Hz: a velocity step at each point.
        let linear: Vec<Vec<f64>> = (0..=363).map(|k| t.sample(k as f64 * 0.008)).collect();
        let (ratio, _) = excess(&linear, &l, 1.0, 0.008);
        assert!(ratio > 3.0, "{ratio}");
        let s = plan(&t, &[0], &l, 1.0, 0.008).unwrap();
        assert_eq!(excess(&s.samples, &l, 1.0, 0.008).1, None);
        assert!(s.slowed_by >= 1.0);
        // At a quarter of the limits it is slowed to fit.
        let q = plan(&t, &[0], &l, 0.25, 0.008).unwrap();
        assert!(q.slowed_by > 1.0 && q.path.duration_s() > 2.9);
        assert_eq!(excess(&q.samples, &l, 0.25, 0.008).1, None);
        assert!((q.samples.last().unwrap()[0] - 0.6).abs() < 1e-12);
    }

    #[test]
    fn an_impossible_motion_is_refused_with_the_joint_named() {
        let t = Trajectory {
            joint_names: vec!["a".into()],
            times_s: vec![0.0, 0.05],
            positions: vec![vec![0.0], vec![2.0]],
        };
        let why = plan(&t, &[0], &limits(1), 0.25, 0.008).unwrap_err();
        assert!(why.starts_with("a would reach"), "{why}");
    }
}
