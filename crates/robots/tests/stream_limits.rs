//! A property of what every driver streams: for thousands of random
//! trajectories, time-scaled as the loop scales them until the drivers'
//! own check accepts them, every sample at each driver's control period
//! (UR 8 ms, the G1's 20 ms, a ros2_control controller's 10 ms) keeps
//! within the position, velocity and acceleration limits times the speed
//! scale. Velocities and accelerations are finite differences of the
//! samples themselves, from rest and back to rest, computed here.

use pa_core::{JointLimits, Trajectory};
use pa_robots::safety::refusal;
use pa_robots::stream::plan;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const PERIODS_S: [(&str, f64); 3] = [("UR", 0.008), ("ROS 2", 0.01), ("G1", 0.02)];

/// A video's worth of waypoints (16 fps) wandering from `start`, smoothed by
/// a moving average as the loop smooths them, and slowed uniformly until
/// the drivers' check of its points accepts it.
fn random_trajectory(rng: &mut ChaCha8Rng, limits: &[JointLimits], scale: f64) -> Trajectory {
    let n: usize = rng.random_range(3..60);
    let joints = limits.len();
    let start: Vec<f64> = limits
        .iter()
        .map(|l| rng.random_range(l.lower * 0.5..l.upper * 0.5))
        .collect();
    let mut raw = vec![start.clone()];
    for _ in 1..n {
        let prev = raw.last().unwrap().clone();
        let step = rng.random_range(0.0..0.2);
        raw.push(
            prev.iter()
                .zip(limits)
                .map(|(q, l)| (q + rng.random_range(-step..=step)).clamp(l.lower, l.upper))
                .collect(),
        );
    }
    let smooth: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let (lo, hi) = (k.saturating_sub(2), (k + 3).min(n));
            (0..joints)
                .map(|j| raw[lo..hi].iter().map(|r| r[j]).sum::<f64>() / (hi - lo) as f64)
                .collect()
        })
        .collect();
    let mut positions = vec![start.clone()];
    positions.extend(smooth);
    let mut dt = 1.0 / 16.0;
    loop {
        let t = Trajectory {
            joint_names: (0..joints).map(|j| format!("j{j}")).collect(),
            times_s: (0..positions.len()).map(|k| k as f64 * dt).collect(),
            positions: positions.clone(),
        };
        if refusal(&t, limits, scale, &start).is_none() {
            return t;
        }
        dt *= 1.1;
    }
}

#[test]
fn every_streamed_sample_keeps_within_the_scaled_limits() {
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let (mut checked, mut refused, mut slowed) = (0, 0, 0);
    let mut factors = Vec::new();
    for case in 0..2000 {
        let joints = rng.random_range(1..8);
        let limits: Vec<JointLimits> = (0..joints)
            .map(|_| JointLimits {
                lower: -rng.random_range(1.0..3.2),
                upper: rng.random_range(1.0..3.2),
                velocity: rng.random_range(0.5..3.2),
                acceleration: rng.random_range(1.0..10.0),
            })
            .collect();
        let scale = [0.1, 0.25, 0.5, 1.0][case % 4];
        let t = random_trajectory(&mut rng, &limits, scale);
        let cols: Vec<usize> = (0..joints).collect();
        for (driver, period) in PERIODS_S {
            let s = match plan(&t, &cols, &limits, scale, period) {
                Ok(s) => s,
                Err(_) => {
                    refused += 1;
                    continue;
                }
            };
            slowed += (s.slowed_by > 1.0) as usize;
            factors.push(s.slowed_by);
            let q = &s.samples;
            let v = |k: usize, j: usize| -> f64 {
                if k == 0 || k >= q.len() {
                    0.0
                } else {
                    (q[k][j] - q[k - 1][j]) / period
                }
            };
            for (j, l) in limits.iter().enumerate() {
                for k in 0..=q.len() {
                    if k < q.len() {
                        assert!(
                            q[k][j] >= l.lower && q[k][j] <= l.upper,
                            "{driver} case {case}: position {} outside [{}, {}]",
                            q[k][j],
                            l.lower,
                            l.upper
                        );
                    }
                    let vel = v(k, j);
                    let acc = (v(k + 1, j) - vel) / period;
                    assert!(
                        vel.abs() <= l.velocity * scale * (1.0 + 1e-9),
                        "{driver} case {case}: velocity {vel} above {}",
                        l.velocity * scale
                    );
                    assert!(
                        acc.abs() <= l.acceleration * scale * (1.0 + 1e-9),
                        "{driver} case {case}: acceleration {acc} above {}",
                        l.acceleration * scale
                    );
                }
            }
            // The stream ends where the trajectory ends.
            let end = t.positions.last().unwrap();
            for (a, b) in q.last().unwrap().iter().zip(end) {
                assert!((a - b).abs() < 1e-9);
            }
            checked += 1;
        }
    }
    factors.sort_by(f64::total_cmp);
    eprintln!(
        "{checked} streams checked, {slowed} slowed to fit (median {:.2}x, 95th percentile {:.2}x, most {:.2}x), {refused} refused",
        factors[factors.len() / 2],
        factors[factors.len() * 95 / 100],
        factors.last().unwrap()
    );
    // The property is not bought by refusing: almost every trajectory the
    // drivers' point check accepts is streamed.
    assert!(
        refused * 100 <= checked,
        "{refused} refused of {}",
        checked + refused
    );
}
