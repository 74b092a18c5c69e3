//! Seeded initial scenes of every task: the robot at its ready pose and the
//! task's objects placed at random within ranges the arms reach.

use glam::{DQuat, DVec2, DVec3};
use pa_core::Embodiment;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{furniture, linked, Task};
use crate::scene::{
    Button, JointKind, ObjectJoint, SceneObject, SceneState, Shape, StainCell, TargetZone,
    STAIN_CELL_M,
};

/// Half size of the cube, metres.
pub const CUBE_HALF_M: f64 = 0.02;
/// Radius of the large ball: wider than a gripper opens, so it needs both
/// arms, metres.
pub const BALL_RADIUS_M: f64 = 0.07;
/// Radius of the small balls one gripper picks, metres.
pub const SMALL_BALL_RADIUS_M: f64 = 0.025;

/// Colours an item can have (the benchmark varies them).
const ITEM_COLOURS: [[u8; 3]; 5] = [
    [60, 90, 200],
    [60, 160, 70],
    [210, 180, 40],
    [150, 70, 170],
    [230, 120, 40],
];

/// The benchmark's button colours (18 of them), by name.
pub const BUTTON_COLOURS: [(&str, [u8; 3]); 18] = [
    ("red", [220, 40, 40]),
    ("maroon", [120, 20, 30]),
    ("lime", [140, 230, 60]),
    ("green", [40, 150, 60]),
    ("blue", [40, 70, 220]),
    ("navy", [20, 30, 110]),
    ("yellow", [240, 220, 40]),
    ("cyan", [40, 220, 230]),
    ("magenta", [220, 40, 200]),
    ("silver", [190, 190, 200]),
    ("gray", [110, 110, 115]),
    ("orange", [245, 140, 30]),
    ("olive", [120, 120, 30]),
    ("purple", [120, 40, 150]),
    ("teal", [30, 120, 120]),
    ("azure", [60, 150, 240]),
    ("violet", [170, 110, 230]),
    ("rose", [240, 120, 160]),
];

/// A dynamic object with the usual damping-free defaults.
fn object(name: &str, shape: Shape, position_m: DVec3, yaw_rad: f64, mass_kg: f64) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape,
        position_m,
        rotation: DQuat::from_rotation_z(yaw_rad),
        mass_kg,
        friction: 0.7,
        color: [172, 52, 48],
        joint: None,
        parts: Vec::new(),
        fixed: false,
        interior: None,
        soft: false,
    }
}

fn coloured(mut o: SceneObject, color: [u8; 3]) -> SceneObject {
    o.color = color;
    o
}

/// The tasks' cube (4 cm, red), centred at `position_m`.
pub fn cube(position_m: DVec3, rotation: DQuat) -> SceneObject {
    SceneObject {
        rotation,
        ..object(
            "cube",
            Shape::Cuboid {
                half_extents_m: [CUBE_HALF_M; 3],
            },
            position_m,
            0.0,
            0.08,
        )
    }
}

/// The large ball (14 cm across, orange), centred at `position_m`.
pub fn ball(position_m: DVec3) -> SceneObject {
    SceneObject {
        friction: 0.8,
        ..coloured(
            object(
                "ball",
                Shape::Ball {
                    radius_m: BALL_RADIUS_M,
                },
                position_m,
                0.0,
                0.15,
            ),
            [206, 150, 72],
        )
    }
}

fn small_ball(name: &str, at: DVec2, color: [u8; 3]) -> SceneObject {
    SceneObject {
        friction: 0.9,
        ..coloured(
            object(
                name,
                Shape::Ball {
                    radius_m: SMALL_BALL_RADIUS_M,
                },
                at.extend(SMALL_BALL_RADIUS_M),
                0.0,
                0.05,
            ),
            color,
        )
    }
}

/// A flat box resting on the table (trays, plates as boxes).
fn slab(name: &str, half_m: [f64; 3], at: DVec2, yaw_rad: f64, mass_kg: f64) -> SceneObject {
    object(
        name,
        Shape::Cuboid {
            half_extents_m: half_m,
        },
        at.extend(half_m[2]),
        yaw_rad,
        mass_kg,
    )
}

/// A point on the table: x in `x_m`, y in `y_m` on the side `side` (+1
/// left, -1 right) of the robot's middle.
fn placed(
    rng: &mut ChaCha8Rng,
    x_m: std::ops::Range<f64>,
    side: f64,
    y_m: std::ops::Range<f64>,
) -> DVec2 {
    DVec2::new(rng.random_range(x_m), side * rng.random_range(y_m))
}

impl Task {
    /// A seeded initial scene: the robot at its ready pose, objects placed at
    /// random within the task's ranges.
    pub fn initial_scene(self, e: &Embodiment, seed: u64) -> SceneState {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x005e_ed0f_7a5c);
        let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let mut zone = None;
        let mut second_zone = None;
        let mut target = None;
        let mut links = Vec::new();
        let mut stain = Vec::new();
        let mut buttons = Vec::new();
        let objects = match self {
            Task::PushCube => {
                let p = DVec3::new(
                    rng.random_range(0.27..0.33),
                    side * rng.random_range(0.10..0.18),
                    CUBE_HALF_M,
                );
                zone = Some(TargetZone {
                    centre_m: DVec2::new(p.x + rng.random_range(0.12..0.15), p.y),
                    half_extents_m: DVec2::new(0.05, 0.05),
                });
                vec![cube(p, DQuat::from_rotation_z(rng.random_range(-0.3..0.3)))]
            }
            Task::PickCube => {
                let p = DVec3::new(
                    rng.random_range(0.28..0.38),
                    side * rng.random_range(0.06..0.18),
                    CUBE_HALF_M,
                );
                vec![cube(p, DQuat::from_rotation_z(rng.random_range(-0.6..0.6)))]
            }
            Task::LiftBall => {
                let p = DVec3::new(
                    rng.random_range(0.30..0.36),
                    rng.random_range(-0.03..0.03),
                    BALL_RADIUS_M,
                );
                vec![ball(p)]
            }
            Task::DualPushButtons => {
                let mut names: Vec<usize> = (0..BUTTON_COLOURS.len()).collect();
                let mut chosen = Vec::new();
                for _ in 0..3 {
                    chosen.push(names.remove(rng.random_range(0..names.len())));
                }
                let skip = rng.random_range(0..3);
                for (k, colour) in chosen.into_iter().enumerate() {
                    let (name, rgb) = BUTTON_COLOURS[colour];
                    buttons.push(Button {
                        colour_name: name.into(),
                        colour: rgb,
                        centre_m: DVec2::new(
                            rng.random_range(0.28..0.34),
                            (1.0 - k as f64) * 0.16 + rng.random_range(-0.02..0.02),
                        ),
                        target: k != skip,
                        travel_m: 0.0,
                    });
                }
                Vec::new()
            }
            Task::PushBox => {
                let at = DVec2::new(rng.random_range(0.25..0.29), rng.random_range(-0.02..0.02));
                zone = Some(TargetZone {
                    centre_m: DVec2::new(at.x + rng.random_range(0.11..0.14), at.y),
                    half_extents_m: DVec2::new(0.06, 0.10),
                });
                vec![coloured(
                    slab("box", [0.045, 0.09, 0.04], at, 0.0, 0.3),
                    [150, 110, 70],
                )]
            }
            Task::PickLaptop => {
                // A closed laptop: a base and a lid on a hinge along its far
                // edge, which gravity keeps shut against the hinge's limit.
                let at = placed(&mut rng, 0.31..0.34, 1.0, -0.02..0.02);
                let yaw = rng.random_range(-0.15..0.15);
                let base_half = [0.08, 0.11, 0.008];
                let lid_half = [0.08, 0.11, 0.005];
                let base = coloured(slab("laptop", base_half, at, yaw, 0.4), [60, 62, 70]);
                let mut lid = coloured(slab("lid", lid_half, at, yaw, 0.15), [150, 155, 165]);
                lid.position_m.z += 2.0 * base_half[2];
                lid.joint = Some(ObjectJoint {
                    parent: 0,
                    kind: JointKind::Revolute,
                    anchor_in_parent_m: DVec3::new(base_half[0], 0.0, base_half[2]),
                    anchor_in_self_m: DVec3::new(lid_half[0], 0.0, -lid_half[2]),
                    axis: DVec3::Y,
                    limits: [0.0, 1.9],
                    friction: 0.0,
                });
                vec![base, lid]
            }
            Task::PickPlate => {
                let at = DVec2::new(rng.random_range(0.30..0.35), rng.random_range(-0.02..0.02));
                vec![SceneObject {
                    friction: 0.8,
                    ..coloured(
                        object(
                            "plate",
                            Shape::Cylinder {
                                radius_m: 0.085,
                                half_height_m: 0.015,
                            },
                            at.extend(0.015),
                            0.0,
                            0.2,
                        ),
                        [235, 235, 225],
                    )
                }]
            }
            Task::LiftTray => {
                let at = DVec2::new(rng.random_range(0.30..0.34), rng.random_range(-0.02..0.02));
                let half = [0.06, 0.12, 0.012];
                let tray = coloured(slab("tray", half, at, 0.0, 0.25), [120, 120, 130]);
                let colour = ITEM_COLOURS[rng.random_range(0..ITEM_COLOURS.len())];
                let item_at = at + DVec2::new(0.0, rng.random_range(-0.04..0.04));
                let mut item =
                    coloured(slab("item", [0.02, 0.02, 0.02], item_at, 0.0, 0.05), colour);
                item.position_m.z += 2.0 * half[2];
                vec![tray, item]
            }
            Task::HandoverItem | Task::HandoverItemEasy => {
                // On the left arm's side, which picks it first.
                let easy = self == Task::HandoverItemEasy;
                let at = if easy {
                    placed(&mut rng, 0.30..0.33, 1.0, 0.08..0.10)
                } else {
                    placed(&mut rng, 0.28..0.36, 1.0, 0.06..0.14)
                };
                let colour = if easy {
                    ITEM_COLOURS[0]
                } else {
                    ITEM_COLOURS[rng.random_range(0..ITEM_COLOURS.len())]
                };
                // A bar across the robot, so each gripper can hold one end.
                let yaw = if easy {
                    0.0
                } else {
                    rng.random_range(-0.25..0.25)
                };
                vec![coloured(
                    slab("item", [0.02, 0.10, 0.02], at, yaw, 0.1),
                    colour,
                )]
            }
            Task::LiftBakingTray => {
                let at = DVec2::new(rng.random_range(0.30..0.34), rng.random_range(-0.02..0.02));
                vec![SceneObject {
                    friction: 0.8,
                    ..coloured(
                        slab(
                            "baking tray",
                            [0.07, 0.13, 0.012],
                            at,
                            rng.random_range(-0.08..0.08),
                            0.3,
                        ),
                        [70, 70, 75],
                    )
                }]
            }
            Task::SweepToDustpan => {
                // Dirt in a loose patch, the dustpan beyond it, the brush
                // beside the arm that sweeps.
                let patch = placed(&mut rng, 0.27..0.30, side, 0.05..0.09);
                zone = Some(TargetZone {
                    centre_m: patch + DVec2::new(rng.random_range(0.13..0.15), 0.0),
                    half_extents_m: DVec2::new(0.045, 0.07),
                });
                let mut objects: Vec<SceneObject> = super::DIRT
                    .iter()
                    .map(|name| {
                        let at = patch
                            + DVec2::new(
                                rng.random_range(-0.02..0.02),
                                rng.random_range(-0.035..0.035),
                            );
                        coloured(
                            slab(name, [0.006; 3], at, rng.random_range(-0.8..0.8), 0.005),
                            [90, 70, 50],
                        )
                    })
                    .collect();
                // Lengthwise beside the patch, on the outer side.
                let brush_at = placed(&mut rng, 0.30..0.33, side, 0.19..0.21);
                objects.push(coloured(
                    slab(
                        "brush",
                        [0.015, 0.06, 0.035],
                        brush_at,
                        std::f64::consts::FRAC_PI_2,
                        0.05,
                    ),
                    [200, 60, 60],
                ));
                objects
            }
            Task::WipeLiquid => {
                // The sponge beside the arm that wipes, the spill in front of it.
                let at = placed(&mut rng, 0.26..0.30, side, 0.16..0.20);
                let spill = placed(&mut rng, 0.32..0.36, side, 0.05..0.10);
                let (nx, ny) = (rng.random_range(3..=4), rng.random_range(2..=3));
                for i in 0..nx {
                    for j in 0..ny {
                        stain.push(StainCell {
                            centre_m: spill + DVec2::new(i as f64, j as f64 * side) * STAIN_CELL_M,
                            wiped: false,
                        });
                    }
                }
                vec![coloured(
                    slab(
                        "sponge",
                        [0.035, 0.025, 0.03],
                        at,
                        rng.random_range(-0.3..0.3),
                        0.03,
                    ),
                    [200, 210, 60],
                )]
            }
            Task::PickBall => {
                let at = placed(&mut rng, 0.28..0.36, side, 0.06..0.16);
                vec![small_ball("ball", at, [60, 90, 200])]
            }
            Task::PickTwoBalls => {
                let left = placed(&mut rng, 0.28..0.36, 1.0, 0.10..0.17);
                let right = placed(&mut rng, 0.28..0.36, -1.0, 0.10..0.17);
                vec![
                    small_ball("left ball", left, [60, 90, 200]),
                    small_ball("right ball", right, [60, 160, 70]),
                ]
            }
            Task::PickThermos => {
                let at = placed(&mut rng, 0.28..0.35, side, 0.08..0.16);
                vec![coloured(
                    object(
                        "thermos",
                        Shape::Cylinder {
                            radius_m: 0.03,
                            half_height_m: 0.07,
                        },
                        at.extend(0.07),
                        0.0,
                        0.25,
                    ),
                    [40, 110, 120],
                )]
            }
            Task::PutItemInDrawer => {
                // The chest at one side, its drawers opening toward the middle.
                let chosen = furniture::chosen_drawer(&mut rng);
                target = Some(chosen.to_string());
                let mut objects = furniture::chest_of_drawers(0, 0.0, 0.0);
                let at = DVec2::new(
                    rng.random_range(0.36..0.38),
                    side * rng.random_range(0.13..0.15),
                );
                furniture::place(&mut objects, side * std::f64::consts::FRAC_PI_2, at);
                // In front of the chest, on its side: the arm that opens the
                // drawer puts the item in, without reaching across the other.
                let item_at = placed(&mut rng, 0.19..0.21, side, 0.06..0.10);
                let colour = ITEM_COLOURS[rng.random_range(0..ITEM_COLOURS.len())];
                objects.push(coloured(
                    slab(
                        "item",
                        [0.02; 3],
                        item_at,
                        rng.random_range(-0.4..0.4),
                        0.05,
                    ),
                    colour,
                ));
                objects
            }
            Task::PutBottleInFridge => {
                let mut objects = furniture::chest_fridge(0, 0.0, 0.0);
                let at = DVec2::new(
                    rng.random_range(0.30..0.34),
                    side * rng.random_range(0.06..0.09),
                );
                furniture::place(&mut objects, side * std::f64::consts::FRAC_PI_2, at);
                // In front of the middle, nearer the fridge's arm.
                let bottle_at = placed(&mut rng, 0.26..0.31, side, 0.0..0.02);
                objects.push(coloured(
                    object(
                        "bottle",
                        Shape::Cylinder {
                            radius_m: 0.025,
                            half_height_m: 0.05,
                        },
                        bottle_at.extend(0.05),
                        0.0,
                        0.2,
                    ),
                    [60, 140, 90],
                ));
                objects
            }
            Task::TakeTrayOutOfOven => {
                let mut objects = furniture::oven(0, 0.0, 0.0);
                let at = DVec2::new(
                    rng.random_range(0.31..0.34),
                    side * rng.random_range(0.19..0.21),
                );
                furniture::place(&mut objects, side * std::f64::consts::FRAC_PI_2, at);
                objects
            }
            Task::StraightenRope => {
                let x = rng.random_range(0.30..0.34);
                let (head_zone, tail_zone) = linked::rope_zones(x);
                zone = Some(head_zone);
                second_zone = Some(tail_zone);
                let centre = DVec2::new(
                    x + rng.random_range(-0.02..0.02),
                    rng.random_range(-0.02..0.02),
                );
                let (rope, rope_links) = linked::rope(centre, side * rng.random_range(3.5..4.0));
                links = rope_links;
                rope
            }
            Task::FoldTissue => {
                let centre =
                    DVec2::new(rng.random_range(0.29..0.32), rng.random_range(-0.02..0.02));
                let (tissue, tissue_links) = linked::tissue(centre);
                links = tissue_links;
                tissue
            }
            Task::PutPencilInGlass => {
                let pencil_at = placed(&mut rng, 0.26..0.30, side, 0.10..0.16);
                let glass_at = placed(&mut rng, 0.32..0.36, -side, 0.0..0.06);
                vec![
                    coloured(
                        object(
                            "pencil",
                            Shape::Cylinder {
                                radius_m: 0.007,
                                half_height_m: 0.07,
                            },
                            pencil_at.extend(0.07),
                            0.0,
                            0.012,
                        ),
                        [232, 190, 40],
                    ),
                    furniture::glass(glass_at),
                ]
            }
            Task::PickToy => {
                let at = placed(&mut rng, 0.28..0.37, side, 0.06..0.17);
                let colour = ITEM_COLOURS[rng.random_range(0..ITEM_COLOURS.len())];
                vec![coloured(
                    slab(
                        "toy",
                        [0.03, 0.018, 0.025],
                        at,
                        rng.random_range(-0.6..0.6),
                        0.06,
                    ),
                    colour,
                )]
            }
        };
        SceneState {
            objects,
            zone,
            second_zone,
            target,
            links,
            stain,
            buttons,
            joints: e.ready_joints(),
            gripper_closed: vec![false; e.arms.len()],
            ..Default::default()
        }
    }
}
