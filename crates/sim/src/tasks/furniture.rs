//! Furniture and containers of the tasks that open something or put
//! something in: a chest of three drawers, a chest fridge with a lid, an
//! oven with a door and a tray, and a glass. Each is fixed (or, the glass,
//! dynamic) bodies made of walls, with its moving parts on real joints and
//! their handles as the parts' graspable shapes.
//!
//! Everything is opened and reached from above, as the arms work: the
//! drawers' handles are short upright posts, the fridge opens at the top
//! (a chest fridge, where the benchmark's opens at the front), and the
//! oven's tray has a post that stands in front of its cavity, behind the
//! door.

use glam::{DQuat, DVec2, DVec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::scene::{Interior, JointKind, ObjectJoint, Part, SceneObject, Shape};

/// The drawers of the chest, bottom first, as instructions name them.
pub const DRAWERS: [&str; 3] = ["bottom drawer", "middle drawer", "top drawer"];
/// Height of each drawer's slot in the chest, metres.
const SLOT_PITCH_M: f64 = 0.06;
/// Thickness of furniture walls, metres.
const WALL_M: f64 = 0.01;
/// How far a drawer pulls out, metres.
pub const DRAWER_TRAVEL_M: f64 = 0.11;
/// Viscous friction of drawers, lids and doors (they stay where let go).
const JOINT_FRICTION: f64 = 2.0;

/// Half sizes of the handles, metres: bars along the front, thin along x
/// (the way the part opens) so fingers close on them across the bar, and
/// long along y so a gripper a few centimetres off along the bar still
/// takes it. With the furniture at the table's sides, the fingers then close
/// across the line of sight of the camera facing the robot, where their
/// opening shows.
const POST_HALF_M: [f64; 3] = [0.006, 0.03, 0.012];

fn part(half_m: [f64; 3], offset_m: DVec3) -> Part {
    Part {
        shape: Shape::Cuboid {
            half_extents_m: half_m,
        },
        offset_m,
        rotation: DQuat::IDENTITY,
    }
}

/// A box of walls of thickness `wall_m` around the inner box `inner_half_m`
/// centred at `centre_m`, leaving open the faces named in `open` ("-x",
/// "+x", "-y", "+y", "-z", "+z"); each wall is a slab of the outer box.
fn walls(centre_m: DVec3, inner_half_m: DVec3, wall_m: f64, open: &[&str]) -> Vec<Part> {
    let closed = |face: &str| if open.contains(&face) { 0.0 } else { wall_m };
    let lo = centre_m - inner_half_m - DVec3::new(closed("-x"), closed("-y"), closed("-z"));
    let hi = centre_m + inner_half_m + DVec3::new(closed("+x"), closed("+y"), closed("+z"));
    let slab = |axis: usize, at_lo: bool| {
        let (mut a, mut b) = (lo, hi);
        if at_lo {
            b[axis] = lo[axis] + wall_m;
        } else {
            a[axis] = hi[axis] - wall_m;
        }
        let half = (b - a) / 2.0;
        part([half.x, half.y, half.z], (a + b) / 2.0)
    };
    [
        ("-x", 0, true),
        ("+x", 0, false),
        ("-y", 1, true),
        ("+y", 1, false),
        ("-z", 2, true),
        ("+z", 2, false),
    ]
    .into_iter()
    .filter(|(name, _, _)| !open.contains(name))
    .map(|(_, axis, at_lo)| slab(axis, at_lo))
    .collect()
}

/// Fixed furniture from walls given in world coordinates.
fn furniture(name: &str, parts: Vec<Part>, color: [u8; 3]) -> SceneObject {
    // The first wall is the body's own shape; the rest are its parts,
    // placed relative to it.
    let first = parts[0];
    let rest = parts[1..]
        .iter()
        .map(|p| Part {
            offset_m: p.offset_m - first.offset_m,
            ..*p
        })
        .collect();
    SceneObject {
        name: name.into(),
        shape: first.shape,
        position_m: first.offset_m,
        rotation: DQuat::IDENTITY,
        mass_kg: 5.0,
        friction: 0.6,
        color,
        joint: None,
        parts: rest,
        fixed: true,
        interior: None,
        soft: false,
    }
}

/// A jointed part whose graspable shape is a handle post at `handle_m`
/// (world) and whose other parts are given in world coordinates.
fn handled(
    name: &str,
    handle_m: DVec3,
    world_parts: Vec<Part>,
    mass_kg: f64,
    color: [u8; 3],
) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape: Shape::Cuboid {
            half_extents_m: POST_HALF_M,
        },
        position_m: handle_m,
        rotation: DQuat::IDENTITY,
        mass_kg,
        friction: 0.7,
        color,
        joint: None,
        parts: world_parts
            .into_iter()
            .map(|p| Part {
                offset_m: p.offset_m - handle_m,
                ..p
            })
            .collect(),
        fixed: false,
        interior: None,
        // Fingers on a handle pass through it rather than push: a rigid
        // finger resting on a jointed part drives it along its free axis.
        soft: true,
    }
}

/// A joint to the fixed object with index `parent` (at `parent_m`), about
/// or along `axis` through `anchor_m` (world), for a child at `child_m`.
fn joint_to(
    parent: usize,
    parent_m: DVec3,
    child_m: DVec3,
    anchor_m: DVec3,
    kind: JointKind,
    axis: DVec3,
    limits: [f64; 2],
) -> ObjectJoint {
    ObjectJoint {
        parent,
        kind,
        anchor_in_parent_m: anchor_m - parent_m,
        anchor_in_self_m: anchor_m - child_m,
        axis,
        limits,
        friction: JOINT_FRICTION,
    }
}

/// A chest of three drawers with its front at `front_x_m`, centred across at
/// `y_m`; the drawers open toward the robot. Returns the chest and the
/// drawers (bottom first); the chest must be object `index`.
pub fn chest_of_drawers(index: usize, front_x_m: f64, y_m: f64) -> Vec<SceneObject> {
    let depth = 0.16;
    let half_width = 0.13;
    let height = WALL_M + 3.0 * SLOT_PITCH_M;
    let origin = DVec3::new(front_x_m, y_m, 0.0);
    let inner = DVec3::new(depth / 2.0 - WALL_M / 2.0, half_width - WALL_M, 0.0);
    let mut parts = walls(
        origin + DVec3::new(depth / 2.0 - WALL_M / 2.0, 0.0, height / 2.0),
        DVec3::new(inner.x - WALL_M / 2.0, inner.y, height / 2.0 - WALL_M),
        WALL_M,
        &["-x"],
    );
    // The bottom wall first: it is the chest's own shape.
    parts.rotate_right(2);
    for k in 1..3 {
        parts.push(part(
            [inner.x, inner.y, WALL_M / 2.0],
            origin + DVec3::new(inner.x, 0.0, k as f64 * SLOT_PITCH_M + WALL_M / 2.0),
        ));
    }
    let chest = furniture("chest", parts, [226, 222, 210]);
    let chest_m = chest.position_m;
    let mut objects = vec![chest];
    for (k, name) in DRAWERS.iter().enumerate() {
        let lo = WALL_M + k as f64 * SLOT_PITCH_M + 0.002;
        let hi = (k + 1) as f64 * SLOT_PITCH_M - 0.002;
        let box_half = DVec3::new(0.07, 0.115, (hi - lo) / 2.0);
        let box_centre = DVec3::new(front_x_m + box_half.x, y_m, (lo + hi) / 2.0);
        // Posts side by side so a gripper coming down to one clears the others.
        let handle_y = y_m + (k as f64 - 1.0) * 0.08;
        // Standing off the front, room for a finger behind the bar.
        let handle = DVec3::new(front_x_m - 0.025, handle_y, box_centre.z);
        let inner_half = box_half - DVec3::new(0.006, 0.006, 0.003);
        let drawer_parts = walls(box_centre + DVec3::Z * 0.003, inner_half, 0.006, &["+z"]);
        let mut drawer = handled(name, handle, drawer_parts, 0.3, [196, 204, 214]);
        let inner_centre = box_centre + DVec3::Z * 0.003 - handle;
        let front_inner_x = inner_centre.x - inner_half.x;
        drawer.interior = Some(Interior {
            centre_m: inner_centre,
            half_extents_m: inner_half,
            drop_at_m: DVec3::new(
                front_inner_x + 0.035,
                inner_centre.y,
                inner_centre.z - inner_half.z + 0.012,
            ),
        });
        drawer.joint = Some(joint_to(
            index,
            chest_m,
            handle,
            handle,
            JointKind::Prismatic,
            DVec3::NEG_X,
            [0.0, DRAWER_TRAVEL_M],
        ));
        objects.push(drawer);
    }
    objects
}

/// A chest fridge (a box that opens at the top) with its front at
/// `front_x_m`, and its lid, hinged along the back edge; the fridge must be
/// object `index`.
pub fn chest_fridge(index: usize, front_x_m: f64, y_m: f64) -> Vec<SceneObject> {
    let depth = 0.12;
    let half_width = 0.10;
    let height = 0.10;
    let origin = DVec3::new(front_x_m, y_m, 0.0);
    let inner = DVec3::new(
        depth / 2.0 - WALL_M,
        half_width - WALL_M,
        height / 2.0 - WALL_M / 2.0,
    );
    let centre = origin + DVec3::new(depth / 2.0, 0.0, height / 2.0 + WALL_M / 2.0);
    let mut parts = walls(centre, inner, WALL_M, &["+z"]);
    parts.rotate_right(1);
    let mut fridge = furniture("fridge", parts, [236, 238, 242]);
    let top = centre.z + inner.z;
    fridge.interior = Some(Interior {
        centre_m: centre - fridge.position_m,
        half_extents_m: inner,
        drop_at_m: DVec3::new(
            centre.x - fridge.position_m.x,
            0.0,
            centre.z - inner.z + 0.015 - fridge.position_m.z,
        ),
    });
    let lid_half = [depth / 2.0, half_width, 0.006];
    let lid_centre = DVec3::new(front_x_m + depth / 2.0, y_m, top + lid_half[2]);
    let handle = DVec3::new(
        front_x_m + 0.012,
        y_m,
        lid_centre.z + lid_half[2] + POST_HALF_M[2],
    );
    let mut lid = handled(
        "fridge lid",
        handle,
        vec![part(lid_half, lid_centre)],
        0.25,
        [120, 170, 210],
    );
    let hinge = DVec3::new(front_x_m + depth, y_m, lid_centre.z - lid_half[2]);
    lid.joint = Some(joint_to(
        index,
        fridge.position_m,
        handle,
        hinge,
        JointKind::Revolute,
        DVec3::Y,
        [0.0, 1.9],
    ));
    vec![fridge, lid]
}

/// An oven on a plinth with its front at `front_x_m`, its door (hinged
/// along the bottom, falling open toward the robot) and the tray inside;
/// the oven must be object `index`.
pub fn oven(index: usize, front_x_m: f64, y_m: f64) -> Vec<SceneObject> {
    let depth = 0.18;
    let half_width = 0.13;
    let plinth = 0.04;
    let height = 0.15;
    let origin = DVec3::new(front_x_m, y_m, 0.0);
    let inner = DVec3::new(
        depth / 2.0 - WALL_M / 2.0,
        half_width - WALL_M,
        height / 2.0,
    );
    let centre = origin + DVec3::new(depth / 2.0 - WALL_M / 2.0, 0.0, plinth + WALL_M + inner.z);
    let mut parts = walls(centre, inner, WALL_M, &["-x"]);
    parts.rotate_right(2);
    // The plinth under the floor, reaching forward under the door's hinge.
    let plinth_front = front_x_m - 0.062;
    let plinth_half = [
        (front_x_m + depth - plinth_front) / 2.0,
        half_width,
        plinth / 2.0,
    ];
    parts.insert(
        1,
        part(
            plinth_half,
            DVec3::new(plinth_front + plinth_half[0], y_m, plinth / 2.0),
        ),
    );
    let mut oven = furniture("oven", parts, [70, 72, 78]);
    oven.interior = Some(Interior {
        centre_m: centre - oven.position_m,
        half_extents_m: inner,
        drop_at_m: centre - oven.position_m,
    });
    // The door: hinged at the plinth's top, 5 cm in front of the cavity,
    // so the tray's post fits between; its post stands on its top edge.
    let door_x = front_x_m - 0.05;
    let door_half = [0.006, half_width, (height + WALL_M) / 2.0];
    let door_centre = DVec3::new(door_x - door_half[0], y_m, plinth + door_half[2]);
    // The door's post on the left, the tray's on the right: one arm opens,
    // the other takes the tray.
    let handle = DVec3::new(
        door_centre.x,
        y_m + 0.07,
        door_centre.z + door_half[2] + POST_HALF_M[2],
    );
    let mut door = handled(
        "oven door",
        handle,
        vec![part(door_half, door_centre)],
        0.3,
        [90, 92, 100],
    );
    let hinge = DVec3::new(door_x - 2.0 * door_half[0], y_m, plinth);
    door.joint = Some(joint_to(
        index,
        oven.position_m,
        handle,
        hinge,
        JointKind::Revolute,
        DVec3::NEG_Y,
        [0.0, std::f64::consts::FRAC_PI_2],
    ));
    // The tray on the cavity's floor, its post just in front of the opening,
    // wide along x so fingers closing across y stay clear of the oven.
    let floor = plinth + WALL_M;
    let plate_half = [0.05, 0.09, 0.005];
    let post_half = [0.012, 0.03, 0.015];
    let post = DVec3::new(
        front_x_m - 0.012,
        y_m - 0.05,
        floor + 2.0 * plate_half[2] + post_half[2],
    );
    let plate = DVec3::new(
        post.x + post_half[0] + plate_half[0] - 0.005,
        y_m,
        floor + plate_half[2],
    );
    let mut tray = handled(
        "oven tray",
        post,
        vec![part(plate_half, plate)],
        0.2,
        [176, 180, 186],
    );
    tray.shape = Shape::Cuboid {
        half_extents_m: post_half,
    };
    vec![oven, door, tray]
}

/// A glass (a cup of 12 wall segments on a base) standing at `at`.
pub fn glass(at: DVec2) -> SceneObject {
    let radius = 0.04;
    let wall = 0.004;
    let half_height = 0.05;
    let base = Shape::Cylinder {
        radius_m: radius,
        half_height_m: 0.003,
    };
    let segments = 12;
    let chord = 2.0 * radius * (std::f64::consts::PI / segments as f64).tan();
    let parts = (0..segments)
        .map(|k| {
            let a = k as f64 / segments as f64 * std::f64::consts::TAU;
            Part {
                shape: Shape::Cuboid {
                    half_extents_m: [wall / 2.0, chord / 2.0 + 0.001, half_height],
                },
                offset_m: DVec3::new(
                    (radius - wall / 2.0) * a.cos(),
                    (radius - wall / 2.0) * a.sin(),
                    half_height - 0.003,
                ),
                rotation: DQuat::from_rotation_z(a),
            }
        })
        .collect();
    let inner = radius - wall;
    SceneObject {
        name: "glass".into(),
        shape: base,
        position_m: at.extend(0.003),
        rotation: DQuat::IDENTITY,
        mass_kg: 0.25,
        friction: 0.8,
        color: [190, 215, 225],
        joint: None,
        parts,
        fixed: false,
        interior: Some(Interior {
            centre_m: DVec3::new(0.0, 0.0, half_height),
            half_extents_m: DVec3::new(inner, inner, half_height - 0.003),
            drop_at_m: DVec3::new(0.0, 0.0, 0.03),
        }),
        soft: false,
    }
}

/// Turns furniture built facing -x (its opening toward the robot) by
/// `yaw_rad` about the vertical through the origin and moves it by
/// `to_m`: joints, parts and interiors are in the bodies' frames and come
/// along. Furniture stands at the table's sides facing the middle, so the
/// camera across the table sees the work in front of it.
pub fn place(objects: &mut [SceneObject], yaw_rad: f64, to_m: DVec2) {
    let turn = DQuat::from_rotation_z(yaw_rad);
    for o in objects {
        o.position_m = turn * o.position_m + to_m.extend(0.0);
        o.rotation = turn * o.rotation;
    }
}

/// Which drawer a seed's variation chooses.
pub fn chosen_drawer(rng: &mut ChaCha8Rng) -> &'static str {
    DRAWERS[rng.random_range(0..DRAWERS.len())]
}
