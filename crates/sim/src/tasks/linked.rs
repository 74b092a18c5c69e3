//! Objects made of linked bodies: a rope (a chain of short links on ball
//! joints between two weighted ends) and a tissue (a grid of thin squares,
//! each on ball joints to its neighbours, which the fingers pinch rather
//! than push).

use glam::{DQuat, DVec2, DVec3};

use crate::scene::{BallLink, SceneObject, Shape, TargetZone};

/// The rope's end the left gripper takes, and the one the right takes.
pub const ROPE_HEAD: &str = "rope head";
/// The rope's other end.
pub const ROPE_TAIL: &str = "rope tail";
/// Links between the rope's ends.
const ROPE_LINKS: usize = 10;
/// Half length of a rope link, metres.
const LINK_HALF_M: f64 = 0.0125;
/// Half thickness of a rope link, metres.
const LINK_THICK_HALF_M: f64 = 0.008;
/// Half size of the rope's weighted end blocks, metres.
const END_HALF_M: f64 = 0.015;
/// Distance between the rope's end centres when it lies straight, metres.
pub const ROPE_SPAN_M: f64 = 2.0 * (END_HALF_M + ROPE_LINKS as f64 * LINK_HALF_M);

/// How far apart a straightened rope's ends lie, as a fraction of its full
/// span: pulled fully taut, the links' joints stretch and spring back.
pub const ROPE_PULLED_FRACTION: f64 = 0.88;

/// The tissue's near corner on the robot's left (+y), which the left gripper takes.
pub const TISSUE_LEFT: &str = "left tissue corner";
/// The tissue's near corner on the robot's right.
pub const TISSUE_RIGHT: &str = "right tissue corner";
/// The far corner the left near corner is folded onto.
pub const TISSUE_FAR_LEFT: &str = "far left tissue corner";
/// The far corner the right near corner is folded onto.
pub const TISSUE_FAR_RIGHT: &str = "far right tissue corner";
/// Squares along each side of the tissue.
const TISSUE_CELLS: usize = 5;
/// Half size of one square of the tissue, metres.
const TISSUE_HALF_M: f64 = 0.015;
/// Half thickness of the tissue, metres.
const TISSUE_THICK_HALF_M: f64 = 0.0015;
/// Distance between the centres of neighbouring squares, metres.
const TISSUE_PITCH_M: f64 = 0.032;

fn body(name: &str, half_m: [f64; 3], at_m: DVec3, yaw_rad: f64, mass_kg: f64) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape: Shape::Cuboid {
            half_extents_m: half_m,
        },
        position_m: at_m,
        rotation: DQuat::from_rotation_z(yaw_rad),
        mass_kg,
        friction: 0.8,
        color: [214, 196, 150],
        joint: None,
        parts: Vec::new(),
        fixed: false,
        interior: None,
        soft: false,
    }
}

/// A rope lying in a bow: the tail's end centred near `centre_m`, curving
/// through `turn_rad` in total (the sign bows it toward +x or -x).
/// Returns its bodies (tail first, head last) and the ball joints between them.
pub fn rope(centre_m: DVec2, turn_rad: f64) -> (Vec<SceneObject>, Vec<BallLink>) {
    let halves: Vec<f64> = std::iter::once(END_HALF_M)
        .chain(std::iter::repeat_n(LINK_HALF_M, ROPE_LINKS))
        .chain(std::iter::once(END_HALF_M))
        .collect();
    let step = turn_rad / (halves.len() - 1) as f64;
    // Walk from the tail toward +y, turning a little at every joint.
    let mut heading = std::f64::consts::FRAC_PI_2 - turn_rad / 2.0;
    let mut at = DVec2::ZERO;
    let mut centres = Vec::new();
    let mut headings = Vec::new();
    for (k, half) in halves.iter().enumerate() {
        if k > 0 {
            heading += step;
        }
        let dir = DVec2::from_angle(heading);
        at += dir * *half;
        centres.push(at);
        headings.push(heading);
        at += dir * *half;
    }
    let mid = (centres[0] + centres[centres.len() - 1]) / 2.0;
    let last = halves.len() - 1;
    let objects: Vec<SceneObject> = halves
        .iter()
        .enumerate()
        .map(|(k, half)| {
            let (name, thick, color, mass) = match k {
                0 => (ROPE_TAIL.to_string(), END_HALF_M, [70, 100, 190], 0.03),
                k if k == last => (ROPE_HEAD.to_string(), END_HALF_M, [70, 160, 90], 0.03),
                k => (
                    format!("rope {k}"),
                    LINK_THICK_HALF_M,
                    [214, 196, 150],
                    0.01,
                ),
            };
            let c = centres[k] - mid + centre_m;
            let mut o = body(
                &name,
                [*half, thick, thick],
                c.extend(thick),
                headings[k],
                mass,
            );
            o.color = color;
            o.friction = 0.2;
            o
        })
        .collect();
    // Joints at the links' ends, at the thin links' height.
    let links = (1..objects.len())
        .map(|k| {
            let a = &objects[k - 1];
            let end = a.position_m.truncate() + DVec2::from_angle(headings[k - 1]) * halves[k - 1];
            BallLink::at(&objects, k - 1, k, end.extend(LINK_THICK_HALF_M))
        })
        .collect();
    (objects, links)
}

/// The rope's two target zones, either side of the middle at `x_m`: the
/// head's (on the left) and the tail's.
pub fn rope_zones(x_m: f64) -> (TargetZone, TargetZone) {
    let zone = |y: f64| TargetZone {
        centre_m: DVec2::new(x_m, y),
        half_extents_m: DVec2::new(0.04, 0.04),
    };
    let y = ROPE_PULLED_FRACTION * ROPE_SPAN_M / 2.0;
    (zone(y), zone(-y))
}

/// A tissue lying flat, centred at `centre_m`: its squares (the four corners
/// named) and the ball joints at the middle of each shared edge.
pub fn tissue(centre_m: DVec2) -> (Vec<SceneObject>, Vec<BallLink>) {
    let n = TISSUE_CELLS;
    let offset = (n as f64 - 1.0) / 2.0;
    let index = |row: usize, col: usize| row * n + col;
    let mut objects = Vec::new();
    for row in 0..n {
        for col in 0..n {
            // Row 0 is nearest the robot; column 0 on its right (-y).
            let name = match (row, col) {
                (0, 0) => TISSUE_RIGHT.to_string(),
                (0, c) if c == n - 1 => TISSUE_LEFT.to_string(),
                (r, 0) if r == n - 1 => TISSUE_FAR_RIGHT.to_string(),
                (r, c) if r == n - 1 && c == n - 1 => TISSUE_FAR_LEFT.to_string(),
                (r, c) => format!("tissue {}", index(r, c)),
            };
            let at =
                centre_m + DVec2::new(row as f64 - offset, col as f64 - offset) * TISSUE_PITCH_M;
            let mut o = body(
                &name,
                [TISSUE_HALF_M, TISSUE_HALF_M, TISSUE_THICK_HALF_M],
                at.extend(TISSUE_THICK_HALF_M),
                0.0,
                0.002,
            );
            o.color = [238, 238, 232];
            o.soft = true;
            o.friction = 1.0;
            objects.push(o);
        }
    }
    let mut links = Vec::new();
    for row in 0..n {
        for col in 0..n {
            let here = index(row, col);
            let p = objects[here].position_m;
            if row + 1 < n {
                let there = index(row + 1, col);
                let mid = (p + objects[there].position_m) / 2.0;
                links.push(BallLink::at(&objects, here, there, mid));
            }
            if col + 1 < n {
                let there = index(row, col + 1);
                let mid = (p + objects[there].position_m) / 2.0;
                links.push(BallLink::at(&objects, here, there, mid));
            }
        }
    }
    (objects, links)
}
