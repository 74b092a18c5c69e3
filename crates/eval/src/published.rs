//! The paper's published results, as data (from
//! `../shared/reference/tasks-rlbench2.md`): Tables I, II and III.

/// Column heads of Tables I and II: the 13 RLBench2 bimanual tasks.
pub const RLBENCH2_TASKS: [&str; 13] = [
    "box",
    "ball",
    "buttons",
    "plate",
    "drawer",
    "fridge",
    "handover",
    "laptop",
    "rope",
    "dust",
    "tray",
    "handover easy",
    "oven",
];

/// Table I: success rate (percent) per task and method. The first four rows
/// are the PerAct2 paper's baselines; the last is PhysicalAgent on the UR3.
pub const TABLE_I: [(&str, [f64; 13]); 5] = [
    (
        "ACT",
        [0., 36., 4., 0., 13., 0., 0., 0., 16., 0., 6., 0., 2.],
    ),
    (
        "RVT-LF",
        [52., 17., 39., 3., 10., 0., 0., 3., 3., 0., 6., 0., 3.],
    ),
    (
        "PerAct-LF",
        [57., 40., 10., 2., 27., 0., 0., 11., 21., 28., 14., 9., 8.],
    ),
    (
        "PerAct2",
        [6., 50., 47., 4., 10., 3., 11., 12., 24., 0., 1., 41., 9.],
    ),
    (
        "PhysicalAgent",
        [
            42., 55., 73., 12., 24., 31., 40., 6., 37., 10., 6., 62., 43.,
        ],
    ),
];

/// Table II: PhysicalAgent's success rate (percent) per task and platform.
pub const TABLE_II: [(&str, [f64; 13]); 3] = [
    (
        "bimanual UR3",
        [
            42., 55., 73., 12., 24., 31., 40., 6., 37., 10., 6., 62., 43.,
        ],
    ),
    (
        "Unitree G1",
        [
            51., 57., 83., 20., 42., 51., 46., 18., 45., 31., 18., 65., 62.,
        ],
    ),
    (
        "GR1 (simulated)",
        [
            37., 22., 67., 14., 20., 31., 27., 13., 31., 14., 6., 62., 47.,
        ],
    ),
];

/// Table III tasks, the 10 physical trials.
pub const PHYSICAL_TASKS: [&str; 10] = [
    "fold the tissue",
    "wipe the liquid",
    "pick the ball",
    "lift the baking tray",
    "pick the thermos",
    "put a pencil in a glass",
    "pick two balls",
    "pick the toy",
    "push the cube",
    "pick the cube",
];

/// Table III: the attempt that succeeded per task (`None`: failed within the
/// 10 attempts), per platform.
pub const TABLE_III: [(&str, [Option<u32>; 10]); 2] = [
    (
        "bimanual UR3",
        [
            None,
            Some(3),
            Some(4),
            Some(1),
            Some(3),
            Some(2),
            Some(3),
            None,
            Some(1),
            Some(1),
        ],
    ),
    (
        "Unitree G1",
        [
            None,
            Some(4),
            Some(5),
            Some(3),
            Some(2),
            Some(3),
            Some(3),
            None,
            Some(1),
            Some(1),
        ],
    ),
];

/// The attempt budget of the physical trials.
pub const MAX_ATTEMPTS: u32 = 10;
