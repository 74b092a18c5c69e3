//! The task library: the benchmark's and the paper's tasks as data (names,
//! suite, goal), seeded initial scenes ([`scenes`]), the plan of subtasks
//! ([`steps`]) that fits the current scene, and success and
//! irrecoverable-failure checks on the simulator's state.
//!
//! Heights: the benchmark measures heights in its own world, whose table top
//! is near 0.75 m; here the table top is z = 0 and the arms are UR3s, which
//! reach about 0.5 m. Lifts are therefore measured as the clearance of the
//! object's lowest point above the table: 0.10 m for one gripper, 0.15 m for
//! two (the benchmark's ball must rise about 0.13 m, its plate 0.25 m).

pub mod furniture;
pub mod linked;
pub mod scenes;
pub mod steps;

use std::f64::consts::PI;

use serde::Serialize;

pub use scenes::{ball, cube, BALL_RADIUS_M, CUBE_HALF_M};
pub use steps::{Skill, Step};

use crate::scene::{Hold, SceneObject, SceneState};
use furniture::DRAWERS;
use linked::{ROPE_HEAD, ROPE_TAIL, TISSUE_FAR_LEFT, TISSUE_FAR_RIGHT, TISSUE_LEFT, TISSUE_RIGHT};

/// Minimum lift of the cube's lowest point above the table for "pick the cube", metres.
pub const CUBE_LIFT_M: f64 = 0.10;
/// Minimum lift of the ball's lowest point above the table for "lift the ball", metres.
pub const BALL_LIFT_M: f64 = 0.15;
/// Clearance under an object one gripper lifts, metres.
pub const SINGLE_LIFT_M: f64 = CUBE_LIFT_M;
/// Clearance under an object both grippers lift, metres.
pub const BOTH_LIFT_M: f64 = BALL_LIFT_M;
/// Fraction of the liquid's spots that must be wiped.
pub const WIPED_FRACTION: f64 = 0.9;
/// Clearance under a handed-over item (the benchmark's 0.8 m over its
/// 0.75 m table), metres.
pub const HANDOVER_LIFT_M: f64 = 0.05;

/// Which collection a task belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Suite {
    /// The 13 bimanual tasks of RLBench2 / PerAct2 (the paper's Experiment 1).
    Rlbench2,
    /// The 10 tasks of the paper's physical trials (Experiment 2).
    Physical,
}

impl Suite {
    /// Every suite.
    pub const ALL: [Suite; 2] = [Suite::Rlbench2, Suite::Physical];

    /// The name on the command line.
    pub fn id(self) -> &'static str {
        match self {
            Suite::Rlbench2 => "rlbench2",
            Suite::Physical => "physical",
        }
    }

    /// The suite's tasks that the embedded world has.
    pub fn tasks(self) -> Vec<Task> {
        Task::ALL
            .into_iter()
            .filter(|t| t.suite() == self)
            .collect()
    }

    /// The suite called `name`.
    pub fn find(name: &str) -> Option<Suite> {
        let n = name.trim().to_lowercase();
        Suite::ALL.into_iter().find(|s| s.id() == n)
    }
}

/// What must be opened before something is put in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Opening {
    /// Nothing (a glass is open at the top).
    Nothing,
    /// The container itself (a drawer is pulled out).
    Container,
    /// The named door or lid.
    Door(&'static str),
}

impl Opening {
    /// What is opened before something goes into `container`.
    pub fn opener(self, container: &'static str) -> Option<&'static str> {
        match self {
            Opening::Nothing => None,
            Opening::Container => Some(container),
            Opening::Door(d) => Some(d),
        }
    }
}

/// Most a folded corner may lie from the corner it is folded onto, metres.
pub const FOLD_TOLERANCE_M: f64 = 0.04;

/// What achieving a task means, in terms the plan, the checks and the
/// oracle share.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Goal {
    /// The object's centre rests inside the target zone.
    Push {
        /// The object pushed.
        object: &'static str,
        /// Whether both arms push it together.
        both: bool,
    },
    /// Each object is held by a gripper with its lowest point at least
    /// `lift_m` above the table (in this order).
    Pick {
        /// The objects, picked one after the other.
        objects: &'static [&'static str],
        /// Clearance required, metres.
        lift_m: f64,
    },
    /// Every target button was pressed in at the same instant.
    PressButtons,
    /// Every piece of dirt rests inside the dustpan (the zone), swept there
    /// with the held tool.
    Sweep {
        /// The object swept with.
        tool: &'static str,
        /// The pieces of dirt.
        dirt: &'static [&'static str],
    },
    /// At least `fraction` of the spilled liquid's spots are wiped with the
    /// held tool.
    Wipe {
        /// The object wiped with.
        tool: &'static str,
        /// Fraction of spots that must be wiped.
        fraction: f64,
    },
    /// The object, first picked by the left gripper, is held by the right
    /// gripper alone with its lowest point at least `lift_m` above the table.
    HandOver {
        /// The object handed over.
        object: &'static str,
        /// Clearance required, metres.
        lift_m: f64,
    },
    /// The object rests inside the container, let go (and, with
    /// `hands_free`, neither gripper holds anything).
    PutIn {
        /// The object put in.
        object: &'static str,
        /// The containers one of which the scene chooses (its `target`); the
        /// first when it chooses none.
        containers: &'static [&'static str],
        /// What is opened first.
        opening: Opening,
        /// Whether both grippers must be empty at the end.
        hands_free: bool,
    },
    /// The object's middle is out of the container, and both grippers are empty.
    TakeOut {
        /// The object taken out.
        object: &'static str,
        /// Where from.
        container: &'static str,
        /// The door opened first.
        door: &'static str,
    },
    /// The rope's head rests in the first zone and its tail in the second.
    Straighten {
        /// The end for the first zone.
        head: &'static str,
        /// The end for the second zone.
        tail: &'static str,
    },
    /// Each near corner lies within [`FOLD_TOLERANCE_M`] of its far corner,
    /// let go: the tissue is folded in half.
    Fold {
        /// (near corner, far corner) pairs; the near ones are held.
        corners: &'static [(&'static str, &'static str)],
    },
    /// The object is held between both grippers with its lowest point at
    /// least `lift_m` above the table, and the riders are still on it.
    LiftBoth {
        /// The object lifted.
        object: &'static str,
        /// Clearance required, metres.
        lift_m: f64,
        /// Objects resting on it that must come along.
        riders: &'static [&'static str],
    },
}

/// The tasks of the embedded world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// RLBench2 "box": push the large box into the target zone with both arms.
    PushBox,
    /// RLBench2 "ball": lift the large ball with both arms.
    LiftBall,
    /// RLBench2 "buttons": press the two target buttons (of three, in
    /// colours drawn from 18) at the same time.
    DualPushButtons,
    /// RLBench2 "plate": lift the plate with both arms.
    PickPlate,
    /// RLBench2 "drawer": open the chosen drawer (of three) and put the item in it.
    PutItemInDrawer,
    /// RLBench2 "fridge": open the fridge and put the bottle in it.
    PutBottleInFridge,
    /// RLBench2 "rope": pull the rope's ends into their two zones.
    StraightenRope,
    /// RLBench2 "oven": open the oven door and take the tray out.
    TakeTrayOutOfOven,
    /// Physical: fold the tissue in half.
    FoldTissue,
    /// Physical: put the pencil in the glass.
    PutPencilInGlass,
    /// RLBench2 "tray": lift the tray with the item on it with both arms.
    LiftTray,
    /// RLBench2 "laptop": lift the closed laptop (its lid on a hinge) with
    /// both arms.
    PickLaptop,
    /// RLBench2 "dust": sweep the five pieces of dirt into the dustpan.
    SweepToDustpan,
    /// RLBench2 "handover": pass the item (one of five colours) from the
    /// left gripper to the right.
    HandoverItem,
    /// RLBench2 "handover easy": as the handover, one item always the same.
    HandoverItemEasy,
    /// Physical: wipe the spilled liquid with the sponge.
    WipeLiquid,
    /// Physical: pick the small ball with one gripper.
    PickBall,
    /// Physical: lift the baking tray with both arms.
    LiftBakingTray,
    /// Physical: pick the thermos up by its top.
    PickThermos,
    /// Physical: pick both small balls, one per gripper.
    PickTwoBalls,
    /// Physical: pick the toy.
    PickToy,
    /// Physical: push the cube into the marked target zone.
    PushCube,
    /// Physical: pick the cube up and hold it at least 0.10 m above the table.
    PickCube,
}

/// A task's names and meaning, for listings.
#[derive(Clone, Debug, Serialize)]
pub struct TaskInfo {
    /// Identifier in records (the benchmark's name for RLBench2 tasks).
    pub id: &'static str,
    /// Other names accepted on the command line (the benchmark's other
    /// spelling, the paper's column head, older ids).
    pub aliases: &'static [&'static str],
    /// The paper's short name.
    pub short: &'static str,
    /// Which suite.
    pub suite: Suite,
    /// The instruction given to the robot.
    pub instruction: &'static str,
    /// What success means.
    pub success_condition: &'static str,
    /// What is randomised per seed.
    pub variations: &'static str,
    /// The goal the checks use.
    pub goal: Goal,
}

const TWO_BALLS: &[&str] = &["left ball", "right ball"];
const TISSUE_CORNERS: &[(&str, &str)] = &[
    (TISSUE_LEFT, TISSUE_FAR_LEFT),
    (TISSUE_RIGHT, TISSUE_FAR_RIGHT),
];
/// What subtasks on the whole rope call it.
pub const ROPE: &str = "rope";
/// What subtasks on the whole tissue call it.
pub const TISSUE: &str = "tissue";

/// The five pieces of dirt of the dustpan task.
pub const DIRT: &[&str] = &["dirt 1", "dirt 2", "dirt 3", "dirt 4", "dirt 5"];

/// What subtasks on a scene's target buttons call them.
pub const TARGET_BUTTONS: &str = "target buttons";

impl Task {
    /// Every task, the benchmark's first, each suite in the paper's order.
    pub const ALL: [Task; 23] = [
        Task::PushBox,
        Task::LiftBall,
        Task::DualPushButtons,
        Task::PickPlate,
        Task::PutItemInDrawer,
        Task::PutBottleInFridge,
        Task::HandoverItem,
        Task::PickLaptop,
        Task::StraightenRope,
        Task::SweepToDustpan,
        Task::LiftTray,
        Task::HandoverItemEasy,
        Task::TakeTrayOutOfOven,
        Task::FoldTissue,
        Task::WipeLiquid,
        Task::PickBall,
        Task::LiftBakingTray,
        Task::PickThermos,
        Task::PutPencilInGlass,
        Task::PickTwoBalls,
        Task::PickToy,
        Task::PushCube,
        Task::PickCube,
    ];

    /// The task's names and meaning.
    pub fn info(self) -> TaskInfo {
        let (id, aliases, short, suite, instruction, success_condition, variations, goal) =
            match self {
                Task::PushBox => (
                    "coordinated_push_box",
                    &["bimanual_push_box", "push_box"][..],
                    "box",
                    Suite::Rlbench2,
                    "push the box to the target",
                    "the box's centre rests inside the green target zone",
                    "box position; zone distance",
                    Goal::Push {
                        object: "box",
                        both: true,
                    },
                ),
                Task::LiftBall => (
                    "coordinated_lift_ball",
                    &["bimanual_lift_ball", "lift_ball"][..],
                    "ball",
                    Suite::Rlbench2,
                    "lift the ball",
                    "the ball (wider than a gripper opens) is held by both grippers with its lowest point at least 0.15 m above the table",
                    "ball position",
                    Goal::LiftBoth {
                        object: "ball",
                        lift_m: BALL_LIFT_M,
                        riders: &[],
                    },
                ),
                Task::DualPushButtons => (
                    "dual_push_buttons",
                    &["bimanual_dual_push_buttons"][..],
                    "buttons",
                    Suite::Rlbench2,
                    "push the two target buttons at the same time",
                    "both target buttons are pressed in (past 0.001 m of travel) at the same instant",
                    "button positions; which two are targets; colours (3 of 18)",
                    Goal::PressButtons,
                ),
                Task::PickPlate => (
                    "bimanual_pick_plate",
                    &["pick_plate"][..],
                    "plate",
                    Suite::Rlbench2,
                    "pick up the plate",
                    "the plate is held by both grippers with its lowest point at least 0.15 m above the table",
                    "plate position",
                    Goal::LiftBoth {
                        object: "plate",
                        lift_m: BOTH_LIFT_M,
                        riders: &[],
                    },
                ),
                Task::PutItemInDrawer => (
                    "coordinated_put_item_in_drawer",
                    &["bimanual_put_item_in_drawer", "put_item_in_drawer"][..],
                    "drawer",
                    Suite::Rlbench2,
                    "put the item in the drawer",
                    "the item rests inside the chosen drawer (bottom, middle or top), let go",
                    "which drawer (3); chest and item positions",
                    Goal::PutIn {
                        object: "item",
                        containers: &DRAWERS,
                        opening: Opening::Container,
                        hands_free: false,
                    },
                ),
                Task::PutBottleInFridge => (
                    "coordinated_put_bottle_in_fridge",
                    &["bimanual_put_bottle_in_fridge", "put_bottle_in_fridge"][..],
                    "fridge",
                    Suite::Rlbench2,
                    "put the bottle in the fridge",
                    "the bottle is inside the fridge (a chest fridge, opened by its lid) and neither gripper holds anything",
                    "fridge side and position; bottle position",
                    Goal::PutIn {
                        object: "bottle",
                        containers: &["fridge"],
                        opening: Opening::Door("fridge lid"),
                        hands_free: true,
                    },
                ),
                Task::StraightenRope => (
                    "bimanual_straighten_rope",
                    &["straighten_rope"][..],
                    "rope",
                    Suite::Rlbench2,
                    "straighten the rope",
                    "the rope's head (green) rests in the green zone and its tail (blue) in the blue zone",
                    "the rope's bend and position",
                    Goal::Straighten {
                        head: ROPE_HEAD,
                        tail: ROPE_TAIL,
                    },
                ),
                Task::TakeTrayOutOfOven => (
                    "coordinated_take_tray_out_of_oven",
                    &["bimanual_take_tray_out_of_oven", "take_tray_out_of_oven"][..],
                    "oven",
                    Suite::Rlbench2,
                    "take the tray out of the oven",
                    "the tray's middle is out of the oven's cavity and both grippers are empty",
                    "oven position",
                    Goal::TakeOut {
                        object: "oven tray",
                        container: "oven",
                        door: "oven door",
                    },
                ),
                Task::FoldTissue => (
                    "fold_tissue",
                    &[][..],
                    "tissue",
                    Suite::Physical,
                    "fold the tissue",
                    "each near corner of the tissue lies within 0.04 m of its far corner, let go (folded in half)",
                    "tissue position",
                    Goal::Fold {
                        corners: TISSUE_CORNERS,
                    },
                ),
                Task::PutPencilInGlass => (
                    "put_pencil_in_glass",
                    &[][..],
                    "pencil",
                    Suite::Physical,
                    "put the pencil in the glass",
                    "the pencil stands inside the glass, let go",
                    "pencil and glass positions and sides",
                    Goal::PutIn {
                        object: "pencil",
                        containers: &["glass"],
                        opening: Opening::Nothing,
                        hands_free: false,
                    },
                ),
                Task::LiftTray => (
                    "coordinated_lift_tray",
                    &["bimanual_lift_tray", "lift_tray"][..],
                    "tray",
                    Suite::Rlbench2,
                    "lift the tray",
                    "both grippers hold the tray, and the tray and the item on it are at least 0.15 m above the table",
                    "tray position; item colour",
                    Goal::LiftBoth {
                        object: "tray",
                        lift_m: BOTH_LIFT_M,
                        riders: &["item"],
                    },
                ),
                Task::HandoverItem => (
                    "handover_item",
                    &["bimanual_handover_item"][..],
                    "handover",
                    Suite::Rlbench2,
                    "hand over the item",
                    "the item is held by the right gripper, not by the left, with its lowest point at least 0.05 m above the table",
                    "item position; item colour (5)",
                    Goal::HandOver {
                        object: "item",
                        lift_m: HANDOVER_LIFT_M,
                    },
                ),
                Task::HandoverItemEasy => (
                    "handover_item_easy",
                    &["bimanual_handover_item_easy"][..],
                    "handover easy",
                    Suite::Rlbench2,
                    "hand over the blue item",
                    "as the handover: the item is held by the right gripper alone, at least 0.05 m up",
                    "item position",
                    Goal::HandOver {
                        object: "item",
                        lift_m: HANDOVER_LIFT_M,
                    },
                ),
                Task::PickLaptop => (
                    "bimanual_pick_laptop",
                    &["pick_laptop"][..],
                    "laptop",
                    Suite::Rlbench2,
                    "pick up the laptop",
                    "the closed laptop is held by both grippers and its lid, on its hinge, is at least 0.15 m above the table",
                    "laptop position and yaw",
                    Goal::LiftBoth {
                        object: "laptop",
                        lift_m: BOTH_LIFT_M,
                        riders: &["lid"],
                    },
                ),
                Task::SweepToDustpan => (
                    "bimanual_sweep_to_dustpan",
                    &["sweep_to_dustpan"][..],
                    "dust",
                    Suite::Rlbench2,
                    "sweep the dirt to the dustpan",
                    "all 5 pieces of dirt rest inside the dustpan (the marked area)",
                    "dirt positions; brush side; dustpan distance",
                    Goal::Sweep {
                        tool: "brush",
                        dirt: DIRT,
                    },
                ),
                Task::WipeLiquid => (
                    "wipe_liquid",
                    &[][..],
                    "wipe",
                    Suite::Physical,
                    "wipe the liquid",
                    "at least 90% of the spilled liquid's spots have been wiped with the sponge",
                    "sponge position and side; spill position and shape",
                    Goal::Wipe {
                        tool: "sponge",
                        fraction: WIPED_FRACTION,
                    },
                ),
                Task::PickBall => (
                    "pick_ball",
                    &[][..],
                    "pick ball",
                    Suite::Physical,
                    "pick the ball",
                    "the small ball is held by a gripper with its lowest point at least 0.10 m above the table",
                    "ball position and side",
                    Goal::Pick {
                        objects: &["ball"],
                        lift_m: SINGLE_LIFT_M,
                    },
                ),
                Task::LiftBakingTray => (
                    "lift_baking_tray",
                    &[][..],
                    "baking tray",
                    Suite::Physical,
                    "lift the baking tray",
                    "the baking tray is held by both grippers with its lowest point at least 0.15 m above the table",
                    "tray position and yaw",
                    Goal::LiftBoth {
                        object: "baking tray",
                        lift_m: BOTH_LIFT_M,
                        riders: &[],
                    },
                ),
                Task::PickThermos => (
                    "pick_thermos",
                    &[][..],
                    "thermos",
                    Suite::Physical,
                    "pick the thermos",
                    "the thermos is held by a gripper with its lowest point at least 0.10 m above the table",
                    "thermos position and side",
                    Goal::Pick {
                        objects: &["thermos"],
                        lift_m: SINGLE_LIFT_M,
                    },
                ),
                Task::PickTwoBalls => (
                    "pick_two_balls",
                    &[][..],
                    "two balls",
                    Suite::Physical,
                    "pick the two balls",
                    "each small ball is held by its own gripper with its lowest point at least 0.10 m above the table",
                    "ball positions",
                    Goal::Pick {
                        objects: TWO_BALLS,
                        lift_m: SINGLE_LIFT_M,
                    },
                ),
                Task::PickToy => (
                    "pick_toy",
                    &[][..],
                    "toy",
                    Suite::Physical,
                    "pick the toy",
                    "the toy is held by a gripper with its lowest point at least 0.10 m above the table",
                    "toy position, side, yaw and colour",
                    Goal::Pick {
                        objects: &["toy"],
                        lift_m: SINGLE_LIFT_M,
                    },
                ),
                Task::PushCube => (
                    "push_cube",
                    &[][..],
                    "push cube",
                    Suite::Physical,
                    "push the cube",
                    "the cube's centre rests inside the green target zone",
                    "cube position, side and yaw",
                    Goal::Push {
                        object: "cube",
                        both: false,
                    },
                ),
                Task::PickCube => (
                    "pick_cube",
                    &[][..],
                    "pick cube",
                    Suite::Physical,
                    "pick the cube",
                    "the cube is held by a gripper with its lowest point at least 0.10 m above the table",
                    "cube position, side and yaw",
                    Goal::Pick {
                        objects: &["cube"],
                        lift_m: CUBE_LIFT_M,
                    },
                ),
            };
        TaskInfo {
            id,
            aliases,
            short,
            suite,
            instruction,
            success_condition,
            variations,
            goal,
        }
    }

    /// Identifier on the command line and in records.
    pub fn id(self) -> &'static str {
        self.info().id
    }

    /// The instruction given to the robot.
    pub fn instruction(self) -> &'static str {
        self.info().instruction
    }

    /// What success means, for listings.
    pub fn success_condition(self) -> &'static str {
        self.info().success_condition
    }

    /// Which suite the task belongs to.
    pub fn suite(self) -> Suite {
        self.info().suite
    }

    /// What achieving the task means.
    pub fn goal(self) -> Goal {
        self.info().goal
    }

    /// Finds a task from free text: its id, another of its names, its
    /// instruction, or an instruction with the same action and object words
    /// ("Pick up the cube", "pick-cube", "grab the thermos").
    pub fn find(text: &str) -> Option<Task> {
        let t = text.trim().to_lowercase();
        let named = |x: &str| x == t || x.replace('_', " ") == t.replace(['_', '-'], " ");
        if let Some(task) = Task::ALL.into_iter().find(|task| {
            let i = task.info();
            named(i.id)
                || named(i.short)
                || named(i.instruction)
                || i.aliases.iter().any(|a| named(a))
        }) {
            return Some(task);
        }
        let words = content_words(&t);
        // The task whose instruction's words all appear, the most specific first.
        Task::ALL
            .into_iter()
            .filter_map(|task| {
                let needed = content_words(task.instruction());
                needed
                    .iter()
                    .all(|w| words.contains(w))
                    .then_some((task, needed.len()))
            })
            .max_by_key(|(_, n)| *n)
            .map(|(task, _)| task)
    }

    /// The objects the task is about: the ones whose loss ends it.
    pub fn objects(self) -> Vec<&'static str> {
        match self.goal() {
            Goal::PressButtons => vec![],
            Goal::Sweep { tool, dirt } => {
                std::iter::once(tool).chain(dirt.iter().copied()).collect()
            }
            Goal::Push { object, .. } => vec![object],
            Goal::Pick { objects, .. } => objects.to_vec(),
            Goal::HandOver { object, .. } => vec![object],
            Goal::Wipe { tool, .. } => vec![tool],
            Goal::LiftBoth { object, riders, .. } => std::iter::once(object)
                .chain(riders.iter().copied())
                .collect(),
            Goal::PutIn {
                object,
                containers,
                opening,
                ..
            } => std::iter::once(object)
                .chain(containers.iter().copied())
                .chain(match opening {
                    Opening::Door(d) => Some(d),
                    _ => None,
                })
                .collect(),
            Goal::TakeOut {
                object,
                container,
                door,
            } => vec![object, door, container],
            Goal::Straighten { head, tail } => vec![head, tail],
            Goal::Fold { corners } => corners.iter().flat_map(|(n, f)| [*n, *f]).collect(),
        }
    }

    /// The instruction for `scene`: the task's, naming what the scene's
    /// variation chose ("put the item in the top drawer", "push the two
    /// target buttons, the red and blue ones, at the same time").
    pub fn instruction_in(self, scene: &SceneState) -> String {
        match (self.goal(), &scene.target) {
            (Goal::PutIn { object, .. }, Some(target)) => {
                format!("put the {object} in the {target}")
            }
            (Goal::PressButtons, _) if scene.buttons.iter().any(|b| b.target) => {
                let colours: Vec<&str> = scene
                    .buttons
                    .iter()
                    .filter(|b| b.target)
                    .map(|b| b.colour_name.as_str())
                    .collect();
                format!(
                    "push the two target buttons, the {} ones, at the same time",
                    colours.join(" and ")
                )
            }
            _ => self.instruction().to_string(),
        }
    }

    /// The object the task is mainly about (the first of [`Task::objects`]).
    pub fn object_name(self) -> &'static str {
        self.objects()[0]
    }

    /// Every step the task's plans can contain.
    pub fn steps(self) -> Vec<Step> {
        match self.goal() {
            Goal::PressButtons => vec![Step::new(Skill::PressBoth, TARGET_BUTTONS)],
            Goal::Sweep { tool, .. } => {
                vec![Step::new(Skill::Grasp, tool), Step::new(Skill::Sweep, tool)]
            }
            Goal::Push { object, both } => vec![Step::new(
                if both {
                    Skill::PushBothToZone
                } else {
                    Skill::PushToZone
                },
                object,
            )],
            Goal::Pick { objects, .. } => objects
                .iter()
                .flat_map(|o| [Step::new(Skill::Grasp, o), Step::new(Skill::Lift, o)])
                .collect(),
            Goal::HandOver { object, .. } => vec![
                Step::new(Skill::Grasp, object),
                Step::new(Skill::HandOver, object),
            ],
            Goal::Wipe { tool, .. } => {
                vec![Step::new(Skill::Grasp, tool), Step::new(Skill::Wipe, tool)]
            }
            Goal::LiftBoth { object, .. } => vec![
                Step::new(Skill::GraspBoth, object),
                Step::new(Skill::LiftBoth, object),
            ],
            Goal::PutIn {
                object,
                containers,
                opening,
                ..
            } => {
                let mut openers: Vec<&'static str> = containers
                    .iter()
                    .filter_map(|c| opening.opener(c))
                    .collect();
                openers.dedup();
                openers
                    .into_iter()
                    .flat_map(|o| [Step::new(Skill::Grasp, o), Step::new(Skill::Open, o)])
                    .chain([Step::new(Skill::Grasp, object)])
                    .chain(containers.iter().map(|c| Step::new(Skill::PutIn, c)))
                    .collect()
            }
            Goal::TakeOut { object, door, .. } => vec![
                Step::new(Skill::Grasp, door),
                Step::new(Skill::Open, door),
                Step::new(Skill::Grasp, object),
                Step::new(Skill::TakeOut, object),
            ],
            Goal::Straighten { head, tail } => vec![
                Step::new(Skill::Grasp, head),
                Step::new(Skill::Grasp, tail),
                Step::new(Skill::Straighten, ROPE),
            ],
            Goal::Fold { corners } => corners
                .iter()
                .map(|(near, _)| Step::new(Skill::Grasp, near))
                .chain([Step::new(Skill::Fold, TISSUE)])
                .collect(),
        }
    }

    /// The container the scene's variation chose for a task that puts
    /// something in one.
    pub fn container(self, scene: &SceneState) -> Option<&'static str> {
        match self.goal() {
            Goal::PutIn { containers, .. } => containers
                .iter()
                .copied()
                .find(|c| scene.target.as_deref() == Some(*c))
                .or(containers.first().copied()),
            Goal::TakeOut { container, .. } => Some(container),
            _ => None,
        }
    }

    /// Whether the task is achieved in `scene`.
    pub fn success(self, scene: &SceneState) -> bool {
        match self.goal() {
            Goal::PressButtons => scene.targets_pressed_together,
            Goal::Sweep { dirt, .. } => dirt.iter().all(|d| in_zone(scene, d)),
            Goal::Push { object, .. } => in_zone(scene, object),
            Goal::Pick { objects, lift_m } => objects
                .iter()
                .all(|o| scene.arms_holding(o) >= 1 && clearance_m(scene, o) >= lift_m),
            Goal::HandOver { object, lift_m } => {
                held_by_right_alone(scene, object) && clearance_m(scene, object) >= lift_m
            }
            Goal::Wipe { fraction, .. } => wiped_fraction(scene) >= fraction,
            Goal::LiftBoth {
                object,
                lift_m,
                riders,
            } => {
                held_by_both(scene, object)
                    && clearance_m(scene, object) >= lift_m
                    && riders
                        .iter()
                        .all(|r| clearance_m(scene, r) >= lift_m && rides_on(scene, r, object))
            }
            Goal::PutIn {
                object, hands_free, ..
            } => {
                let container = self.container(scene).unwrap_or_default();
                put_in(scene, object, container)
                    && scene.arms_holding(object) == 0
                    && (!hands_free || scene.holds.is_empty())
            }
            Goal::TakeOut {
                object, container, ..
            } => {
                scene.object(object).is_some()
                    && !put_in(scene, object, container)
                    && scene.holds.is_empty()
            }
            Goal::Straighten { head, tail } => {
                in_zone(scene, head) && in_zone_of(scene, tail, scene.second_zone)
            }
            Goal::Fold { corners } => corners.iter().all(|(near, far)| {
                scene.arms_holding(near) == 0
                    && distance_xy_m(scene, near, far).is_some_and(|d| d <= FOLD_TOLERANCE_M)
            }),
        }
    }

    /// A reason the task can no longer be done, if there is one: an object
    /// it needs left the table or fell to the floor, or what should ride on
    /// the lifted object fell off it.
    pub fn irrecoverable(self, scene: &SceneState) -> Option<String> {
        if let Goal::LiftBoth { object, riders, .. } = self.goal() {
            if let Some(r) = riders.iter().find(|r| !rides_on(scene, r, object)) {
                return Some(format!("the {r} fell off the {object}"));
            }
        }
        if let Goal::PutIn {
            object, containers, ..
        } = self.goal()
        {
            // Something meant to stand (a glass, a pencil) lies on its side.
            let toppled = |name: &str| {
                scene.object(name).is_some_and(|o| {
                    matches!(o.shape, crate::scene::Shape::Cylinder { .. })
                        && !o.fixed
                        && (o.rotation * glam::DVec3::Z).z < 0.5
                })
            };
            let container = self.container(scene).unwrap_or_default();
            if let Some(c) = containers.iter().find(|c| toppled(c)) {
                return Some(format!("the {c} fell over"));
            }
            // Lying down, it fits only a container wider than it is long.
            let too_long = match (scene.object(object), scene.object(container)) {
                (Some(o), Some(c)) => c.interior.is_some_and(|i| {
                    2.0 * o.shape.resting_half_height_m()
                        > 2.0 * i.half_extents_m.x.max(i.half_extents_m.y)
                }),
                _ => false,
            };
            if too_long
                && toppled(object)
                && scene.arms_holding(object) == 0
                && !put_in(scene, object, container)
            {
                return Some(format!("the {object} fell over on the table"));
            }
        }
        self.objects().into_iter().find_map(|name| {
            let o = scene.object(name)?;
            (o.position_m.z < -0.05 || !SceneState::over_table(o.position_m)).then(|| {
                format!(
                    "the {} fell off the table (at {:.2}, {:.2}, {:.2} m)",
                    o.name, o.position_m.x, o.position_m.y, o.position_m.z
                )
            })
        })
    }

    /// The subtasks still to do from `scene`, in order.
    pub fn plan(self, scene: &SceneState) -> Vec<Step> {
        match self.goal() {
            Goal::PressButtons => self.steps(),
            Goal::Sweep { tool, .. } if scene.arms_holding(tool) >= 1 => {
                vec![Step::new(Skill::Sweep, tool)]
            }
            Goal::Sweep { .. } => self.steps(),
            Goal::Push { .. } => self.steps(),
            Goal::Pick { objects, lift_m } => objects
                .iter()
                .flat_map(|o| {
                    let held = scene.arms_holding(o) >= 1;
                    let lifted = held && clearance_m(scene, o) >= lift_m;
                    let mut steps = Vec::new();
                    if !held {
                        steps.push(Step::new(Skill::Grasp, o));
                    }
                    if !lifted {
                        steps.push(Step::new(Skill::Lift, o));
                    }
                    steps
                })
                .collect(),
            Goal::HandOver { object, .. } if scene.arms_holding(object) >= 1 => {
                vec![Step::new(Skill::HandOver, object)]
            }
            Goal::HandOver { .. } => self.steps(),
            Goal::Wipe { tool, .. } if scene.arms_holding(tool) >= 1 => {
                vec![Step::new(Skill::Wipe, tool)]
            }
            Goal::Wipe { .. } => self.steps(),
            Goal::LiftBoth { object, .. } if held_by_both(scene, object) => {
                vec![Step::new(Skill::LiftBoth, object)]
            }
            Goal::LiftBoth { .. } => self.steps(),
            Goal::PutIn {
                object, opening, ..
            } => {
                let container = self.container(scene).unwrap_or_default();
                let inside = put_in(scene, object, container);
                let opener = opening.opener(container);
                let mut steps = Vec::new();
                if let Some(o) = opener.filter(|o| !inside && !scene.is_open(o)) {
                    if scene.arms_holding(o) == 0 {
                        steps.push(Step::new(Skill::Grasp, o));
                    }
                    steps.push(Step::new(Skill::Open, o));
                }
                if !inside && scene.arms_holding(object) == 0 {
                    steps.push(Step::new(Skill::Grasp, object));
                }
                steps.push(Step::new(Skill::PutIn, container));
                steps
            }
            Goal::TakeOut {
                object,
                container,
                door,
            } => {
                let mut steps = Vec::new();
                if put_in(scene, object, container) && scene.arms_holding(object) == 0 {
                    if !scene.is_open(door) {
                        if scene.arms_holding(door) == 0 {
                            steps.push(Step::new(Skill::Grasp, door));
                        }
                        steps.push(Step::new(Skill::Open, door));
                    }
                    steps.push(Step::new(Skill::Grasp, object));
                }
                steps.push(Step::new(Skill::TakeOut, object));
                steps
            }
            Goal::Straighten { head, tail } => [head, tail]
                .into_iter()
                .filter(|end| scene.arms_holding(end) == 0)
                .map(|end| Step::new(Skill::Grasp, end))
                .chain([Step::new(Skill::Straighten, ROPE)])
                .collect(),
            Goal::Fold { corners } => corners
                .iter()
                .filter(|(near, _)| scene.arms_holding(near) == 0)
                .map(|(near, _)| Step::new(Skill::Grasp, near))
                .chain([Step::new(Skill::Fold, TISSUE)])
                .collect(),
        }
    }

    /// Whether `step` has achieved what it should in `scene`.
    pub fn step_done(self, step: Step, scene: &SceneState) -> bool {
        let o = step.object;
        match step.skill {
            Skill::Grasp => scene.arms_holding(o) >= 1,
            Skill::GraspBoth => held_by_both(scene, o),
            Skill::Lift => scene.arms_holding(o) >= 1 && clearance_m(scene, o) >= self.lift_m(),
            Skill::Open => scene.is_open(o),
            Skill::LiftBoth
            | Skill::PushToZone
            | Skill::PushBothToZone
            | Skill::Wipe
            | Skill::Sweep
            | Skill::PressBoth
            | Skill::PutIn
            | Skill::TakeOut
            | Skill::Straighten
            | Skill::Fold => self.success(scene),
            Skill::HandOver => {
                held_by_right_alone(scene, o) && clearance_m(scene, o) >= self.lift_m()
            }
        }
    }

    /// The clearance the task's lifts need, metres (0 for pushes and wipes).
    pub fn lift_m(self) -> f64 {
        match self.goal() {
            Goal::Push { .. }
            | Goal::Wipe { .. }
            | Goal::PressButtons
            | Goal::Sweep { .. }
            | Goal::PutIn { .. }
            | Goal::TakeOut { .. }
            | Goal::Straighten { .. }
            | Goal::Fold { .. } => 0.0,
            Goal::Pick { lift_m, .. }
            | Goal::HandOver { lift_m, .. }
            | Goal::LiftBoth { lift_m, .. } => lift_m,
        }
    }
}

/// Every step that can act on an object of `scene`: what a world model
/// that only sees the scene (not the task) can be asked to show.
pub fn scene_steps(scene: &SceneState) -> Vec<Step> {
    let mut names: Vec<&'static str> = Task::ALL.iter().flat_map(|t| t.objects()).collect();
    names.sort_unstable();
    names.dedup();
    // Only what the object can undergo: a container is put in, a jointed
    // part opened, what lies inside something taken out.
    let containers: Vec<&str> = scene
        .objects
        .iter()
        .filter(|o| o.interior.is_some())
        .map(|o| o.name.as_str())
        .collect();
    let fits = |skill: Skill, o: &SceneObject| match skill {
        Skill::PutIn => o.interior.is_some(),
        Skill::Open => o.joint.is_some(),
        Skill::TakeOut => containers
            .iter()
            .any(|c| *c != o.name && put_in(scene, &o.name, c)),
        _ => true,
    };
    let mut steps: Vec<Step> = names
        .into_iter()
        .filter_map(|n| scene.object(n).map(|o| (n, o)))
        .flat_map(|(n, o)| {
            Skill::ALL
                .into_iter()
                .filter(move |s| fits(*s, o))
                .map(move |s| Step::new(s, n))
        })
        .collect();
    if scene.buttons.iter().any(|b| b.target) {
        steps.push(Step::new(Skill::PressBoth, TARGET_BUTTONS));
    }
    if scene.object(ROPE_HEAD).is_some() {
        steps.push(Step::new(Skill::Straighten, ROPE));
    }
    if scene.object(TISSUE_LEFT).is_some() {
        steps.push(Step::new(Skill::Fold, TISSUE));
    }
    steps
}

/// The step among `steps` that `subtask` means: by its name, else by what
/// its name or description says.
pub fn step_for(subtask: &pa_core::Subtask, steps: &[Step]) -> Option<Step> {
    Step::interpret(&subtask.name, steps).or_else(|| Step::interpret(&subtask.description, steps))
}

/// Words of an instruction that name its action and object, with common
/// synonyms folded ("grab" is "pick", "raise" is "lift", "block" is "cube").
fn content_words(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .filter(|w| {
            ![
                "the", "a", "an", "up", "to", "into", "please", "with", "of", "and", "target",
                "zone", "goal",
            ]
            .contains(w)
        })
        .map(|w| match w {
            "grab" | "grasp" | "take" => "pick",
            "raise" | "elevate" => "lift",
            "block" => "cube",
            "shove" | "slide" => "push",
            other => other,
        })
        .map(String::from)
        .collect()
}

/// How far the lowest point of the object called `name` is above the table, metres.
pub fn clearance_m(scene: &SceneState, name: &str) -> f64 {
    scene
        .object(name)
        .map_or(0.0, |o| o.position_m.z - o.half_height_m())
}

/// Whether the object called `name` rests inside the target zone.
pub fn in_zone(scene: &SceneState, name: &str) -> bool {
    in_zone_of(scene, name, scene.zone)
}

/// Whether the object called `name` rests inside `zone`.
pub fn in_zone_of(scene: &SceneState, name: &str, zone: Option<crate::scene::TargetZone>) -> bool {
    match (scene.object(name), zone) {
        (Some(o), Some(z)) => {
            z.contains(o.position_m) && o.position_m.z < 2.0 * o.shape.resting_half_height_m()
        }
        _ => false,
    }
}

/// The middle of an object's body, its shape and parts weighted by volume,
/// metres (a tray's plate, not the post it is held by).
pub fn body_centre_m(o: &SceneObject) -> glam::DVec3 {
    let pose = o.pose();
    let (sum, volume) = o.parts.iter().fold(
        (o.position_m * o.shape.volume_m3(), o.shape.volume_m3()),
        |(sum, volume), p| {
            let v = p.shape.volume_m3();
            (sum + pose.transform_point3(p.offset_m) * v, volume + v)
        },
    );
    sum / volume.max(1e-12)
}

/// Whether the middle of the object called `name` lies inside `container`.
pub fn put_in(scene: &SceneState, name: &str, container: &str) -> bool {
    scene
        .object(name)
        .is_some_and(|o| scene.inside(container, body_centre_m(o)))
}

/// How far apart the objects called `a` and `b` are across the table, metres.
pub fn distance_xy_m(scene: &SceneState, a: &str, b: &str) -> Option<f64> {
    let (a, b) = (scene.object(a)?, scene.object(b)?);
    Some((a.position_m.truncate() - b.position_m.truncate()).length())
}

/// Fraction of the spilled liquid's spots wiped (1 when there is none).
pub fn wiped_fraction(scene: &SceneState) -> f64 {
    if scene.stain.is_empty() {
        return 1.0;
    }
    scene.stain.iter().filter(|c| c.wiped).count() as f64 / scene.stain.len() as f64
}

/// Whether the object called `name` is pressed between both grippers.
pub fn held_by_both(scene: &SceneState, name: &str) -> bool {
    scene.object_index(name).is_some_and(|i| {
        scene
            .holds
            .iter()
            .any(|h| matches!(h, Hold::Both { object, .. } if *object == i))
    })
}

/// Whether the object called `name` is held by the right gripper (the
/// second arm) and by nothing else.
pub fn held_by_right_alone(scene: &SceneState, name: &str) -> bool {
    scene.object_index(name).is_some_and(|i| {
        let holds: Vec<&Hold> = scene.holds.iter().filter(|h| h.object() == i).collect();
        matches!(holds[..], [Hold::Single { arm: 1, .. }])
    })
}

/// Whether `rider` lies above `base`'s footprint (it is still on it).
fn rides_on(scene: &SceneState, rider: &str, base: &str) -> bool {
    match (scene.object(rider), scene.object(base)) {
        (Some(r), Some(b)) => {
            let local = b.pose().inverse().transform_point3(r.position_m);
            let h = b.shape.half_width_y_m().max(0.05);
            local.z > 0.0 && local.x.abs() < h && local.y.abs() < h
        }
        _ => false,
    }
}

/// The yaw among `yaw + k * pi/2` closest to `reference`, radians.
pub fn nearest_quarter_turn(yaw: f64, reference: f64) -> f64 {
    nearest_turn(yaw, reference, PI / 2.0)
}

/// The yaw among `yaw + k * pi` closest to `reference` (a parallel gripper
/// is the same turned half a turn), radians.
pub fn nearest_half_turn(yaw: f64, reference: f64) -> f64 {
    nearest_turn(yaw, reference, PI)
}

fn nearest_turn(yaw: f64, reference: f64, turn: f64) -> f64 {
    yaw + ((reference - yaw) / turn).round() * turn
}
