//! Makes the adapter's raw trajectory executable: smoothed, grippers snapped
//! to open or closed, clamped to the joint limits, started from where the
//! robot is, and time-scaled so no joint exceeds its velocity or acceleration
//! limit (times a speed scale).

use pa_core::{Embodiment, JointLimits, Trajectory};

/// A gripper is commanded closed where the imagined opening falls below
/// this fraction of its widest: a gripper closed on an object stops at the
/// object's width, so "closed" does not mean near zero.
pub const GRIPPER_CLOSED_BELOW: f64 = 0.7;
/// A closed gripper is commanded open again only where the imagined opening
/// rises above this fraction of its widest: a gripper holding a wide object
/// (a 6 cm thermos in a 10 cm gripper) reads close to the closing threshold,
/// and the adapter's noise must not drop it.
pub const GRIPPER_OPEN_ABOVE: f64 = 0.85;
/// Consecutive waypoints past a threshold before the command changes.
pub const GRIPPER_DEBOUNCE_WAYPOINTS: usize = 3;
/// An open gripper whose imagined opening falls to the video's end by this
/// fraction of its widest (and ends under [`GRIPPER_OPEN_ABOVE`]) is
/// closing, though it has not reached [`GRIPPER_CLOSED_BELOW`] yet. (The
/// adapter reads a 3 cm closing of a UR3 gripper at 0.1 m/s, all a video
/// may show of it, as 1.2 to 1.8 cm; a gripper closed by mistake at the
/// end of a motion closes in the air.)
pub const GRIPPER_TREND_DROP: f64 = 0.1;
/// A rise smaller than this fraction of the widest opening between two
/// frames is noise, not the end of a fall.
pub const GRIPPER_TREND_NOISE: f64 = 0.01;

/// How the raw trajectory is conditioned.
#[derive(Clone, Debug, PartialEq)]
pub struct ConditioningSettings {
    /// Width of the centred moving average, in waypoints (1 = none).
    pub smoothing_window: usize,
    /// Fraction of the velocity and acceleration limits a trajectory may use.
    pub speed_scale: f64,
    /// Seconds of video over which the adapter's error on the first frame is
    /// corrected (0 = no correction). Every video starts from the current
    /// camera frame, where the true joints are measured, so that error is
    /// known; the correction fades out as the robot moves away.
    pub anchor_s: f64,
}

impl Default for ConditioningSettings {
    fn default() -> Self {
        Self {
            smoothing_window: 5,
            speed_scale: 1.0,
            anchor_s: 1.0,
        }
    }
}

/// What the conditioner needs to know about the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct JointModel {
    /// Limits per joint.
    pub limits: Vec<JointLimits>,
    /// Indices of gripper joints and their widest opening in metres; these are
    /// commands to open or close, not positions to track.
    pub grippers: Vec<(usize, f64)>,
}

impl JointModel {
    /// The joint model of an embodiment.
    pub fn of(e: &Embodiment) -> Self {
        Self {
            limits: e.joint_limits(),
            grippers: e
                .arms
                .iter()
                .enumerate()
                .map(|(a, arm)| (e.gripper_index(a), arm.gripper.max_opening_m))
                .collect(),
        }
    }

    pub(crate) fn is_gripper(&self, j: usize) -> bool {
        self.grippers.iter().any(|(g, _)| *g == j)
    }
}

/// Largest ratios of speed and acceleration to their limits over the
/// trajectory's tracked (non-gripper) joints, and where they occur.
pub fn limit_ratios(t: &Trajectory, model: &JointModel) -> (f64, f64) {
    let (mut v_max, mut a_max) = (0.0f64, 0.0f64);
    let n = t.times_s.len();
    for j in (0..t.joint_names.len()).filter(|j| !model.is_gripper(*j)) {
        let l = &model.limits[j];
        for k in 1..n {
            let dt = t.times_s[k] - t.times_s[k - 1];
            let v = (t.positions[k][j] - t.positions[k - 1][j]) / dt;
            v_max = v_max.max(v.abs() / l.velocity);
            if k + 1 < n {
                let dt2 = t.times_s[k + 1] - t.times_s[k];
                let v2 = (t.positions[k + 1][j] - t.positions[k][j]) / dt2;
                let a = 2.0 * (v2 - v) / (dt + dt2);
                a_max = a_max.max(a.abs() / l.acceleration);
            }
        }
    }
    (v_max, a_max)
}

/// Where a closing that the video ends in began, if it ends in one: the
/// last `streak` readings (of an open gripper's smoothed openings, widest
/// `max`) are past the closing threshold, or the readings fall (none more
/// than [`GRIPPER_TREND_NOISE`] of the widest opening above an earlier one)
/// over at least two frames to the end by [`GRIPPER_TREND_DROP`] of it, the
/// last under [`GRIPPER_OPEN_ABOVE`]. The closing began where the fall,
/// from its highest reading, had gone a quarter of its way (where the
/// readings leave the noise of an open gripper behind).
fn closing_at_end(readings: &[f64], max: f64, streak: usize) -> Option<usize> {
    let n = readings.len();
    let last = *readings.last()?;
    // The fall that ends the video, back to where it began: no reading in
    // it more than the noise above one before it (so slow rises do not add
    // up to a fall).
    let mut from = n - 1;
    let mut highest_after = readings[from];
    while from > 0 && readings[from - 1] >= highest_after - GRIPPER_TREND_NOISE * max {
        from -= 1;
        highest_after = highest_after.max(readings[from]);
    }
    // Its highest reading (the last of equals).
    let peak = (from..n)
        .max_by(|a, b| readings[*a].total_cmp(&readings[*b]))
        .unwrap_or(n - 1);
    let drop = readings[peak] - last;
    let falling =
        n - 1 - peak >= 2 && drop >= GRIPPER_TREND_DROP * max && last < GRIPPER_OPEN_ABOVE * max;
    let began = (peak + 1..n)
        .find(|k| readings[peak] - readings[*k] >= drop / 4.0)
        .unwrap_or(n - 1);
    match (falling, streak > 0) {
        (true, true) => Some(began.min(n - streak)),
        (true, false) => Some(began),
        (false, true) => Some(n - streak),
        (false, false) => None,
    }
}

/// Conditions `raw` for execution from the measured joints `start`.
/// Returns the trajectory and a note per correction made.
pub fn condition(
    raw: &Trajectory,
    start: &[f64],
    model: &JointModel,
    settings: &ConditioningSettings,
) -> (Trajectory, Vec<String>) {
    let mut notes = Vec::new();
    let n = raw.positions.len();
    let joints = raw.joint_names.len();
    let half = settings.smoothing_window / 2;
    // Centred moving average.
    let mut positions: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let (lo, hi) = (k.saturating_sub(half), (k + half + 1).min(n));
            (0..joints)
                .map(|j| raw.positions[lo..hi].iter().map(|r| r[j]).sum::<f64>() / (hi - lo) as f64)
                .collect()
        })
        .collect();
    if half > 0 {
        notes.push(format!(
            "smoothed with a {}-waypoint moving average",
            2 * half + 1
        ));
    }
    if settings.anchor_s > 0.0 && n > 0 && start.len() == joints {
        let offset: Vec<f64> = (0..joints)
            .map(|j| {
                if model.is_gripper(j) {
                    0.0
                } else {
                    start[j] - positions[0][j]
                }
            })
            .collect();
        for (row, t) in positions.iter_mut().zip(&raw.times_s) {
            let weight = (1.0 - (t - raw.times_s[0]) / settings.anchor_s).max(0.0);
            for (v, d) in row.iter_mut().zip(&offset) {
                *v += weight * d;
            }
        }
        let largest = offset.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        notes.push(format!(
            "anchored the first frame to the measured joints (largest correction {largest:.3} rad, fading over {} s)",
            settings.anchor_s
        ));
    }
    for &(g, max) in &model.grippers {
        let readings: Vec<f64> = positions.iter().map(|r| r[g]).collect();
        // From the measured state, with hysteresis and a short debounce.
        let mut closed = start
            .get(g)
            .is_some_and(|s| *s < GRIPPER_CLOSED_BELOW * max);
        let mut streak = 0;
        for row in &mut positions {
            let crossing = if closed {
                row[g] > GRIPPER_OPEN_ABOVE * max
            } else {
                row[g] < GRIPPER_CLOSED_BELOW * max
            };
            streak = if crossing { streak + 1 } else { 0 };
            if streak >= GRIPPER_DEBOUNCE_WAYPOINTS {
                closed = !closed;
                streak = 0;
            }
            row[g] = if closed { 0.0 } else { max };
        }
        // A closing the video ends in is a closing, however few frames
        // follow it: a slow gripper passes the threshold late (or not at
        // all before the video ends), and the frames the debounce would
        // wait for are not there. It closes from where the closing began.
        // (An opening is still debounced: a noisy last frame must not drop
        // what the gripper holds.)
        if !closed {
            if let Some(from) = closing_at_end(&readings, max, streak) {
                for row in &mut positions[from..] {
                    row[g] = 0.0;
                }
                notes.push(format!(
                    "closed the gripper (column {g}) from {} frame{} before the video's end: its closing runs to the end",
                    n - from,
                    if n - from == 1 { "" } else { "s" }
                ));
            }
        }
    }
    let mut clamped = 0;
    for row in &mut positions {
        for (j, v) in row.iter_mut().enumerate() {
            let l = &model.limits[j];
            let c = v.clamp(l.lower, l.upper);
            if c != *v {
                clamped += 1;
                *v = c;
            }
        }
    }
    if clamped > 0 {
        notes.push(format!("clamped {clamped} values to the joint limits"));
    }
    // Approach from the measured state to the first waypoint.
    let mut lead_s: f64 = 0.3;
    if let Some(first) = positions.first() {
        for j in (0..joints).filter(|j| !model.is_gripper(*j)) {
            let l = &model.limits[j];
            let d = (first[j] - start[j]).abs();
            // A rest-to-rest move needs d / v and 2 sqrt(d / a) at least.
            let need = (1.5 * d / (l.velocity * settings.speed_scale))
                .max(2.0 * (d / (l.acceleration * settings.speed_scale)).sqrt());
            lead_s = lead_s.max(need);
        }
    }
    let mut approach = start.to_vec();
    for &(g, _) in &model.grippers {
        approach[g] = positions.first().map_or(start[g], |r| r[g]);
    }
    let mut out = Trajectory {
        joint_names: raw.joint_names.clone(),
        times_s: std::iter::once(0.0)
            .chain(raw.times_s.iter().map(|t| t - raw.times_s[0] + lead_s))
            .collect(),
        positions: std::iter::once(approach).chain(positions).collect(),
    };
    // Uniform time scaling: speed falls as 1/s, acceleration as 1/s^2.
    let limited = JointModel {
        limits: model
            .limits
            .iter()
            .map(|l| JointLimits {
                velocity: l.velocity * settings.speed_scale,
                acceleration: l.acceleration * settings.speed_scale,
                ..*l
            })
            .collect(),
        grippers: model.grippers.clone(),
    };
    let (v, a) = limit_ratios(&out, &limited);
    let s = v.max(a.sqrt()).max(1.0) * 1.0001;
    if s > 1.0001 {
        out.times_s.iter_mut().for_each(|t| *t *= s);
        notes.push(format!(
            "slowed down {s:.2}x to respect velocity and acceleration limits"
        ));
    }
    (out, notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> JointModel {
        JointModel {
            limits: vec![
                JointLimits {
                    lower: -1.0,
                    upper: 1.0,
                    velocity: 1.0,
                    acceleration: 4.0,
                },
                JointLimits {
                    lower: 0.0,
                    upper: 0.1,
                    velocity: 0.2,
                    acceleration: 2.0,
                },
            ],
            grippers: vec![(1, 0.1)],
        }
    }

    #[test]
    fn conditioned_trajectories_respect_every_limit() {
        // A jerky trajectory that overshoots the position limit and moves too fast.
        let raw = Trajectory {
            joint_names: vec!["j".into(), "g".into()],
            times_s: (0..20).map(|k| k as f64 * 0.05).collect(),
            positions: (0..20)
                .map(|k| {
                    vec![
                        if k % 2 == 0 { 1.5 } else { -0.5 } * (k as f64 / 10.0),
                        if k < 10 { 0.08 } else { 0.01 },
                    ]
                })
                .collect(),
        };
        let (t, notes) = condition(
            &raw,
            &[0.0, 0.1],
            &model(),
            &ConditioningSettings::default(),
        );
        t.validate().unwrap();
        assert!(t.positions.iter().all(|r| (-1.0..=1.0).contains(&r[0])));
        let (v, a) = limit_ratios(&t, &model());
        assert!(v <= 1.0 && a <= 1.0, "v {v} a {a}");
        assert!(notes.iter().any(|n| n.contains("slowed")));
        // The gripper is snapped to open or closed.
        assert!(t.positions.iter().all(|r| r[1] == 0.0 || r[1] == 0.1));
        assert_eq!(t.positions.last().unwrap()[1], 0.0);
        // It starts where the robot is.
        assert_eq!(t.positions[0][0], 0.0);
    }

    #[test]
    fn the_first_frames_error_is_corrected_and_fades_out() {
        // The adapter reads the whole video 0.2 rad too high.
        let raw = Trajectory {
            joint_names: vec!["j".into(), "g".into()],
            times_s: (0..30).map(|k| k as f64 * 0.1).collect(),
            positions: (0..30).map(|k| vec![0.2 + k as f64 * 0.01, 0.1]).collect(),
        };
        let settings = ConditioningSettings {
            smoothing_window: 1,
            ..Default::default()
        };
        let (t, notes) = condition(&raw, &[0.0, 0.1], &model(), &settings);
        // After the approach point, the first waypoint is the measured start.
        assert!((t.positions[1][0] - 0.0).abs() < 1e-12);
        // Half-way through the fade, half the correction.
        assert!((t.positions[6][0] - (0.2 + 0.05 - 0.1)).abs() < 1e-9);
        // After the fade, the adapter's reading is kept.
        assert!((t.positions[20][0] - (0.2 + 0.19)).abs() < 1e-9);
        assert!(notes.iter().any(|n| n.contains("anchored")));
        // Switched off, the reading is kept from the start.
        let off = ConditioningSettings {
            anchor_s: 0.0,
            ..settings
        };
        let (t, _) = condition(&raw, &[0.0, 0.1], &model(), &off);
        assert!((t.positions[1][0] - 0.2).abs() < 1e-12);
    }

    /// A joint at rest and a gripper read at 10 frames a second, conditioned
    /// without smoothing.
    fn gripper_readings(readings: &[f64]) -> (Trajectory, ConditioningSettings) {
        let raw = Trajectory {
            joint_names: vec!["j".into(), "g".into()],
            times_s: (0..readings.len()).map(|k| k as f64 * 0.1).collect(),
            positions: readings.iter().map(|g| vec![0.0, *g]).collect(),
        };
        let settings = ConditioningSettings {
            smoothing_window: 1,
            ..Default::default()
        };
        (raw, settings)
    }

    #[test]
    fn a_gripper_holding_something_wide_is_not_dropped_by_noise() {
        // Holding a 6 cm object in a 10 cm gripper: readings around 0.06 with
        // single spikes past the closing threshold, then a real opening.
        let readings = [
            0.06, 0.075, 0.06, 0.09, 0.062, 0.078, 0.061, 0.06, 0.095, 0.097, 0.099, 0.1,
        ];
        let (raw, settings) = gripper_readings(&readings);
        let (t, _) = condition(&raw, &[0.0, 0.06], &model(), &settings);
        let commands: Vec<f64> = t.positions.iter().map(|r| r[1]).collect();
        // Closed (0) through the noise, open (0.1) after three readings past 0.085.
        assert_eq!(
            commands,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.1]
        );
        // An open gripper closes on the third reading in a row below 0.07.
        let closing = Trajectory {
            positions: [0.1, 0.06, 0.1, 0.06, 0.06, 0.06, 0.06]
                .iter()
                .map(|g| vec![0.0, *g])
                .collect(),
            times_s: (0..7).map(|k| k as f64 * 0.1).collect(),
            ..raw
        };
        let (t, _) = condition(&closing, &[0.0, 0.1], &model(), &settings);
        let commands: Vec<f64> = t.positions.iter().map(|r| r[1]).collect();
        assert_eq!(commands, [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0]);
    }

    #[test]
    fn a_slow_closing_that_the_video_ends_in_closes_the_gripper() {
        // A gripper closing at 0.1 m/s, filmed at 10 frames a second: the
        // video ends two frames after the reading passes 0.07.
        let readings = [0.1, 0.1, 0.1, 0.09, 0.08, 0.07, 0.06, 0.05];
        let (raw, settings) = gripper_readings(&readings);
        let (t, notes) = condition(&raw, &[0.0, 0.1], &model(), &settings);
        let commands: Vec<f64> = t.positions.iter().map(|r| r[1]).collect();
        // Closed from where the fall had gone a quarter of its way, 0.08
        // (the approach point first).
        assert_eq!(commands, [0.1, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0]);
        assert!(
            notes.iter().any(|n| n.contains("runs to the end")),
            "{notes:?}"
        );
        // A slower one, smoothed, that the video ends before it passes 0.07.
        let slower = Trajectory {
            positions: [
                0.1, 0.1, 0.1, 0.1, 0.099, 0.097, 0.093, 0.088, 0.082, 0.079, 0.076,
            ]
            .iter()
            .map(|g| vec![0.0, *g])
            .collect(),
            times_s: (0..11).map(|k| k as f64 * 0.1).collect(),
            ..raw.clone()
        };
        let (t, _) = condition(&slower, &[0.0, 0.1], &model(), &settings);
        let commands: Vec<f64> = t.positions.iter().map(|r| r[1]).collect();
        assert_eq!(
            commands,
            [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]
        );
        // A dip long before the end, the readings creeping back up after it,
        // is not where the closing at the end began.
        let creeping = Trajectory {
            positions: [
                0.09, 0.09, 0.08, 0.0845, 0.085, 0.0853, 0.0858, 0.0865, 0.087, 0.087, 0.087, 0.08,
                0.072, 0.065,
            ]
            .iter()
            .map(|g| vec![0.0, *g])
            .collect(),
            times_s: (0..14).map(|k| k as f64 * 0.1).collect(),
            ..raw.clone()
        };
        let (t, _) = condition(&creeping, &[0.0, 0.1], &model(), &settings);
        let commands: Vec<f64> = t.positions.iter().map(|r| r[1]).collect();
        assert_eq!(commands[..12], [0.1; 12]);
        assert_eq!(commands[12..], [0.0; 3]);
        // As the adapter read a 0.1 m/s closing the video ends in (1.8 cm
        // of the 3 cm it showed), smoothed as usual.
        let read = Trajectory {
            positions: [
                0.094, 0.094, 0.094, 0.094, 0.094, 0.094, 0.093, 0.089, 0.089, 0.089, 0.08, 0.076,
            ]
            .iter()
            .map(|g| vec![0.0, *g])
            .collect(),
            times_s: (0..12).map(|k| k as f64 * 0.1).collect(),
            ..raw.clone()
        };
        let (t, _) = condition(&read, &[0.0, 0.1], &model(), &Default::default());
        assert_eq!(t.positions.last().unwrap()[1], 0.0);
        assert_eq!(t.positions[6][1], 0.1);
        // An open gripper's noise is no fall.
        let noisy = Trajectory {
            positions: [0.09, 0.095, 0.088, 0.093, 0.09, 0.094, 0.089, 0.092, 0.087]
                .iter()
                .map(|g| vec![0.0, *g])
                .collect(),
            times_s: (0..9).map(|k| k as f64 * 0.1).collect(),
            ..raw.clone()
        };
        let (t, _) = condition(&noisy, &[0.0, 0.1], &model(), &settings);
        assert!(t.positions.iter().all(|r| r[1] == 0.1));
        // One frame past the threshold is enough at the end of a video...
        let last = Trajectory {
            positions: [0.1, 0.1, 0.09, 0.08, 0.065]
                .iter()
                .map(|g| vec![0.0, *g])
                .collect(),
            times_s: (0..5).map(|k| k as f64 * 0.1).collect(),
            ..raw.clone()
        };
        let (t, _) = condition(&last, &[0.0, 0.1], &model(), &settings);
        assert_eq!(t.positions.last().unwrap()[1], 0.0);
        // ... but a dip in the middle is still noise.
        let dip = Trajectory {
            positions: [0.1, 0.06, 0.06, 0.1, 0.1, 0.1]
                .iter()
                .map(|g| vec![0.0, *g])
                .collect(),
            times_s: (0..6).map(|k| k as f64 * 0.1).collect(),
            ..raw.clone()
        };
        let (t, _) = condition(&dip, &[0.0, 0.1], &model(), &settings);
        assert!(t.positions.iter().all(|r| r[1] == 0.1));
        // And a held object is not dropped by a last frame past the opening
        // threshold.
        let held = Trajectory {
            positions: [0.06, 0.06, 0.06, 0.09]
                .iter()
                .map(|g| vec![0.0, *g])
                .collect(),
            times_s: (0..4).map(|k| k as f64 * 0.1).collect(),
            ..raw
        };
        let (t, _) = condition(&held, &[0.0, 0.06], &model(), &settings);
        assert!(t.positions.iter().all(|r| r[1] == 0.0));
    }

    #[test]
    fn speed_scale_slows_the_same_motion() {
        let raw = Trajectory {
            joint_names: vec!["j".into(), "g".into()],
            times_s: (0..10).map(|k| k as f64 * 0.1).collect(),
            positions: (0..10).map(|k| vec![k as f64 * 0.09, 0.1]).collect(),
        };
        let full = condition(
            &raw,
            &[0.0, 0.1],
            &model(),
            &ConditioningSettings::default(),
        )
        .0;
        let quarter = condition(
            &raw,
            &[0.0, 0.1],
            &model(),
            &ConditioningSettings {
                speed_scale: 0.25,
                ..Default::default()
            },
        )
        .0;
        assert!(quarter.duration_s() > 2.0 * full.duration_s());
    }
}
