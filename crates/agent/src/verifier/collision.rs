//! Collision rules from the embodiment's own geometry: each link is a
//! capsule between consecutive kinematic frames, each gripper a capsule from
//! the flange to its fingertips. Checked at every trajectory sample against
//! the table top, each other (the two arms; links of one arm three or more
//! apart) and the workspace bounds. Closest points between segments are a
//! few lines of vector algebra, written here rather than bringing a
//! geometry crate's pose types into the loop.

use glam::DVec3;
use pa_core::kinematics::origin;
pub use pa_core::Workspace;
use pa_core::{Embodiment, Trajectory};

/// A capsule: a segment and a radius, with a name for findings.
#[derive(Clone, Debug)]
struct Capsule {
    arm: usize,
    index: usize,
    name: String,
    a: DVec3,
    b: DVec3,
    radius_m: f64,
    /// The radius that counts against the table: none for a gripper, whose
    /// fingers end at their tips.
    table_radius_m: f64,
}

fn capsules(e: &Embodiment, q: &[f64]) -> Vec<Capsule> {
    let mut out = Vec::new();
    for (arm_index, arm) in e.arms.iter().enumerate() {
        let frames = e.arm_frames(arm_index, q);
        for (k, w) in frames.windows(2).enumerate() {
            // Named by the description's link it starts from, where known.
            let name = match arm.link_names.get(k) {
                Some(link) => format!("{} arm's {link}", arm.name),
                None => format!("{} link {}", arm.name, k + 1),
            };
            out.push(Capsule {
                arm: arm_index,
                index: k,
                name,
                a: origin(&w[0]),
                b: origin(&w[1]),
                radius_m: arm.link_radius_m,
                table_radius_m: arm.link_radius_m,
            });
        }
        // `frames` ends with the tip frame (it is never empty).
        let flange = frames.last().copied().unwrap_or_default();
        let tip = flange.transform_point3(DVec3::new(0.0, 0.0, arm.gripper.finger_length_m));
        out.push(Capsule {
            arm: arm_index,
            index: frames.len() - 1,
            name: format!("{} gripper", arm.name),
            a: origin(&flange),
            b: tip,
            radius_m: arm.gripper.finger_thickness_m,
            table_radius_m: 0.0,
        });
    }
    out
}

/// Collisions and workspace violations along `t`, one line per kind and
/// pair, at the first sample where each happens.
pub fn findings(e: &Embodiment, t: &Trajectory, w: &Workspace) -> Vec<String> {
    let mut found: Vec<(String, String)> = Vec::new();
    let mut note = |key: String, text: String| {
        if !found.iter().any(|(k, _)| *k == key) {
            found.push((key, text));
        }
    };
    // Arms hung from one link (a humanoid's torso) meet where they start:
    // their first links are joined, not colliding. Which arms share a base
    // is structure, the same at every sample.
    let bases: Vec<DVec3> = t.positions.first().map_or_else(Vec::new, |q| {
        (0..e.arms.len())
            .map(|a| origin(&e.arm_base(a, q)))
            .collect()
    });
    let shared_base = |a: usize, b: usize| (bases[a] - bases[b]).length() < 1e-3;
    for (time, q) in t.times_s.iter().zip(&t.positions) {
        let caps = capsules(e, q);
        for c in &caps {
            // An arm's first link is fixed where it is mounted (unless a
            // torso carries it): on the table it touches the table always.
            if c.index == 0 && e.torso.is_none() {
                continue;
            }
            let (p, depth) = lowest_point(c, w.table_top_z_m);
            let over_table = (w.table_x_m.0..=w.table_x_m.1).contains(&p.x)
                && (w.table_y_m.0..=w.table_y_m.1).contains(&p.y);
            if over_table && depth > w.table_tolerance_m {
                note(
                    format!("table {}", c.name),
                    format!(
                        "{} goes {:.3} m into the table at t = {time:.2} s",
                        c.name, depth
                    ),
                );
            }
        }
        for (i, a) in caps.iter().enumerate() {
            for (j, b) in caps.iter().enumerate().skip(i + 1) {
                // Links of one arm close along the chain touch by construction
                // (a compact wrist has joints a few centimetres apart).
                let along_chain_m =
                    || -> f64 { caps[i + 1..j].iter().map(|c| (c.b - c.a).length()).sum() };
                let near = a.arm == b.arm
                    && (b.index < a.index + 3 || along_chain_m() < a.radius_m + b.radius_m + 0.005);
                let joined =
                    a.arm != b.arm && a.index == 0 && b.index == 0 && shared_base(a.arm, b.arm);
                if near || joined {
                    continue;
                }
                let gap = segment_distance(a.a, a.b, b.a, b.b) - a.radius_m - b.radius_m;
                if gap < 0.0 {
                    note(
                        format!("self {} {}", a.name, b.name),
                        format!(
                            "{} and {} collide ({:.3} m overlap) at t = {time:.2} s",
                            a.name, b.name, -gap
                        ),
                    );
                }
            }
        }
        for (arm_index, arm) in e.arms.iter().enumerate() {
            let p = origin(&e.tcp(arm_index, q));
            let inside = (0..3).all(|k| {
                (w.bounds_min_m[k] - 1e-9..=w.bounds_max_m[k] + 1e-9).contains(&p.to_array()[k])
            });
            if !inside {
                note(
                    format!("bounds {}", arm.name),
                    format!(
                        "the {} tool centre leaves the workspace at t = {time:.2} s ({:.2}, {:.2}, {:.2}) m",
                        arm.name, p.x, p.y, p.z
                    ),
                );
            }
        }
    }
    found.into_iter().map(|(_, text)| text).collect()
}

/// The capsule's lowest point on its segment, and how far its surface goes
/// below `z`.
fn lowest_point(c: &Capsule, z: f64) -> (DVec3, f64) {
    let p = if c.a.z <= c.b.z { c.a } else { c.b };
    (p, z - (p.z - c.table_radius_m))
}

/// Shortest distance between segments `p0-p1` and `q0-q1`.
pub fn segment_distance(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> f64 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let eps = 1e-12;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p0 + d1 * s) - (q0 + d2 * t)).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distances_match_hand_computed_cases() {
        let v = DVec3::new;
        // Parallel, one unit apart.
        let d = segment_distance(v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.), v(1., 1., 0.));
        assert!((d - 1.0).abs() < 1e-12);
        // Crossing skew lines, 0.5 apart in z.
        let d = segment_distance(
            v(-1., 0., 0.),
            v(1., 0., 0.),
            v(0., -1., 0.5),
            v(0., 1., 0.5),
        );
        assert!((d - 0.5).abs() < 1e-12);
        // End to end, beyond both ends.
        let d = segment_distance(v(0., 0., 0.), v(1., 0., 0.), v(3., 0., 0.), v(4., 0., 0.));
        assert!((d - 2.0).abs() < 1e-12);
        // A point and a segment.
        let d = segment_distance(v(0.5, 2., 0.), v(0.5, 2., 0.), v(0., 0., 0.), v(1., 0., 0.));
        assert!((d - 2.0).abs() < 1e-12);
    }
}
