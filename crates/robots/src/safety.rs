//! Limits every driver enforces before anything moves: positions, speeds and
//! accelerations within a fraction of the robot's limits, and a start at
//! the robot's present position.

use pa_core::{JointLimits, Trajectory};

/// Speed scale for first use on a real robot: a quarter of the limits.
pub const FIRST_USE_SPEED_SCALE: f64 = 0.25;

/// Largest distance of a trajectory's first point from the measured joints, radians.
pub const START_TOLERANCE_RAD: f64 = 0.05;

/// Why `t` may not be sent: the first violation found, or `None`.
/// `limits` and `measured` are per column of `t`; speed and acceleration
/// limits are scaled by `speed_scale`.
pub fn refusal(
    t: &Trajectory,
    limits: &[JointLimits],
    speed_scale: f64,
    measured: &[f64],
) -> Option<String> {
    if let Err(e) = t.validate() {
        return Some(format!("malformed trajectory: {e}"));
    }
    if t.joint_names.len() != limits.len() || measured.len() != limits.len() {
        return Some(format!(
            "the trajectory has {} joints, the robot {}",
            t.joint_names.len(),
            limits.len()
        ));
    }
    if !(speed_scale > 0.0 && speed_scale <= 1.0) {
        return Some(format!("speed scale {speed_scale} is not in (0, 1]"));
    }
    let first = t.positions.first()?;
    for (j, name) in t.joint_names.iter().enumerate() {
        if (first[j] - measured[j]).abs() > START_TOLERANCE_RAD {
            return Some(format!(
                "{name} starts at {:.3}, the robot is at {:.3} (more than {START_TOLERANCE_RAD} rad away)",
                first[j], measured[j]
            ));
        }
    }
    for (i, row) in t.positions.iter().enumerate() {
        for (j, (q, l)) in row.iter().zip(limits).enumerate() {
            if !q.is_finite() || *q < l.lower || *q > l.upper {
                return Some(format!(
                    "{} = {q:.3} at t = {:.2} s is outside [{:.3}, {:.3}]",
                    t.joint_names[j], t.times_s[i], l.lower, l.upper
                ));
            }
        }
    }
    let speed = |i: usize, j: usize| {
        (t.positions[i + 1][j] - t.positions[i][j]) / (t.times_s[i + 1] - t.times_s[i])
    };
    for i in 0..t.positions.len().saturating_sub(1) {
        for (j, l) in limits.iter().enumerate() {
            let v = speed(i, j);
            if v.abs() > l.velocity * speed_scale + 1e-9 {
                return Some(format!(
                    "{} moves at {:.3} at t = {:.2} s, above {:.3} ({:.0}% of its limit)",
                    t.joint_names[j],
                    v.abs(),
                    t.times_s[i],
                    l.velocity * speed_scale,
                    speed_scale * 100.0
                ));
            }
            if i + 2 < t.positions.len() {
                let dt = (t.times_s[i + 2] - t.times_s[i]) / 2.0;
                let a = (speed(i + 1, j) - v) / dt;
                if a.abs() > l.acceleration * speed_scale + 1e-9 {
                    return Some(format!(
                        "{} accelerates at {:.3} at t = {:.2} s, above {:.3} ({:.0}% of its limit)",
                        t.joint_names[j],
                        a.abs(),
                        t.times_s[i + 1],
                        l.acceleration * speed_scale,
                        speed_scale * 100.0
                    ));
                }
            }
        }
    }
    None
}

/// [`refusal`] for the columns `cols` of `t` (the joints a driver sends),
/// with `limits` and `measured` given for every column of `t`.
pub fn refusal_of_columns(
    t: &Trajectory,
    cols: &[usize],
    limits: &[JointLimits],
    speed_scale: f64,
    measured: &[f64],
) -> Option<String> {
    if t.joint_names.len() != limits.len() || measured.len() != limits.len() {
        return Some(format!(
            "the trajectory has {} joints, the robot {}",
            t.joint_names.len(),
            limits.len()
        ));
    }
    if let Some(bad) = t.positions.iter().find(|r| r.len() != limits.len()) {
        return Some(format!(
            "malformed trajectory: a row of {} values for {} joints",
            bad.len(),
            limits.len()
        ));
    }
    let pick = |row: &[f64]| -> Vec<f64> { cols.iter().map(|&k| row[k]).collect() };
    let sub = Trajectory {
        joint_names: cols.iter().map(|&k| t.joint_names[k].clone()).collect(),
        times_s: t.times_s.clone(),
        positions: t.positions.iter().map(|r| pick(r)).collect(),
    };
    let lim: Vec<JointLimits> = cols.iter().map(|&k| limits[k]).collect();
    refusal(&sub, &lim, speed_scale, &pick(measured))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Vec<JointLimits> {
        vec![
            JointLimits {
                lower: -1.0,
                upper: 1.0,
                velocity: 1.0,
                acceleration: 4.0,
            };
            2
        ]
    }

    fn line(to: f64, duration_s: f64) -> Trajectory {
        let n = 51;
        Trajectory {
            joint_names: vec!["a".into(), "b".into()],
            times_s: (0..n)
                .map(|i| duration_s * i as f64 / (n - 1) as f64)
                .collect(),
            positions: (0..n)
                .map(|i| {
                    // Smooth start and stop: s(u) = 3u^2 - 2u^3.
                    let u = i as f64 / (n - 1) as f64;
                    vec![to * (3.0 * u * u - 2.0 * u * u * u), 0.0]
                })
                .collect(),
        }
    }

    #[test]
    fn a_slow_motion_passes_and_each_limit_refuses_with_its_reason() {
        let l = limits();
        // 0.5 rad in 4 s peaks at 0.19 rad/s and 0.19 rad/s^2: within a quarter.
        assert_eq!(refusal(&line(0.5, 4.0), &l, 0.25, &[0.0, 0.0]), None);
        let fast = refusal(&line(0.5, 1.0), &l, 0.25, &[0.0, 0.0]).unwrap();
        assert!(fast.contains("25% of its limit"), "{fast}");
        // Fast but gently accelerated: refused for its speed.
        let mut easy = l.clone();
        easy[0].acceleration = 1e3;
        let quick = refusal(&line(0.5, 1.0), &easy, 0.25, &[0.0, 0.0]).unwrap();
        assert!(
            quick.contains("moves at") && quick.contains("above 0.250"),
            "{quick}"
        );
        let far = refusal(&line(1.5, 30.0), &l, 1.0, &[0.0, 0.0]).unwrap();
        assert!(far.contains("outside [-1.000, 1.000]"), "{far}");
        let away = refusal(&line(0.5, 4.0), &l, 0.25, &[0.2, 0.0]).unwrap();
        assert!(away.contains("the robot is at 0.200"), "{away}");
        let mut jerky = line(0.5, 4.0);
        jerky.positions[25][0] += 0.03;
        let jerk = refusal(&jerky, &l, 1.0, &[0.0, 0.0]).unwrap();
        assert!(jerk.contains("accelerates"), "{jerk}");
        let mut nan = line(0.5, 4.0);
        nan.positions[3][1] = f64::NAN;
        assert!(refusal(&nan, &l, 1.0, &[0.0, 0.0])
            .unwrap()
            .contains("outside"));
    }
}
