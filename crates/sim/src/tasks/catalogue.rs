//! The tasks as data: their names, suite, instruction, what success means,
//! what varies, and the goal the checks use; finding a task by any of its
//! names.

use serde::Serialize;

use super::planning::content_words;
use super::*;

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
        match self {
            Task::PushBox => TaskInfo {
                id: "coordinated_push_box",
                aliases: &["bimanual_push_box", "push_box"][..],
                short: "box",
                suite: Suite::Rlbench2,
                instruction: "push the box to the target",
                success_condition: "the box's centre rests inside the green target zone",
                variations: "box position; zone distance",
                goal: Goal::Push {
                object: "box",
                both: true,
            },
            },
            Task::LiftBall => TaskInfo {
                id: "coordinated_lift_ball",
                aliases: &["bimanual_lift_ball", "lift_ball"][..],
                short: "ball",
                suite: Suite::Rlbench2,
                instruction: "lift the ball",
                success_condition: "the ball (wider than a gripper opens) is held by both grippers with its lowest point at least 0.15 m above the table",
                variations: "ball position",
                goal: Goal::LiftBoth {
                object: "ball",
                lift_m: BALL_LIFT_M,
                riders: &[],
            },
            },
            Task::DualPushButtons => TaskInfo {
                id: "dual_push_buttons",
                aliases: &["bimanual_dual_push_buttons"][..],
                short: "buttons",
                suite: Suite::Rlbench2,
                instruction: "push the two target buttons at the same time",
                success_condition: "both target buttons are pressed in (past 0.001 m of travel) at the same instant",
                variations: "button positions; which two are targets; colours (3 of 18)",
                goal: Goal::PressButtons,
            },
            Task::PickPlate => TaskInfo {
                id: "bimanual_pick_plate",
                aliases: &["pick_plate"][..],
                short: "plate",
                suite: Suite::Rlbench2,
                instruction: "pick up the plate",
                success_condition: "the plate is held by both grippers with its lowest point at least 0.15 m above the table",
                variations: "plate position",
                goal: Goal::LiftBoth {
                object: "plate",
                lift_m: BOTH_LIFT_M,
                riders: &[],
            },
            },
            Task::PutItemInDrawer => TaskInfo {
                id: "coordinated_put_item_in_drawer",
                aliases: &["bimanual_put_item_in_drawer", "put_item_in_drawer"][..],
                short: "drawer",
                suite: Suite::Rlbench2,
                instruction: "put the item in the drawer",
                success_condition: "the item rests inside the chosen drawer (bottom, middle or top), let go",
                variations: "which drawer (3); chest and item positions",
                goal: Goal::PutIn {
                object: "item",
                containers: &DRAWERS,
                opening: Opening::Container,
                hands_free: false,
            },
            },
            Task::PutBottleInFridge => TaskInfo {
                id: "coordinated_put_bottle_in_fridge",
                aliases: &["bimanual_put_bottle_in_fridge", "put_bottle_in_fridge"][..],
                short: "fridge",
                suite: Suite::Rlbench2,
                instruction: "put the bottle in the fridge",
                success_condition: "the bottle is inside the fridge (a chest fridge, opened by its lid) and neither gripper holds anything",
                variations: "fridge side and position; bottle position",
                goal: Goal::PutIn {
                object: "bottle",
                containers: &["fridge"],
                opening: Opening::Door("fridge lid"),
                hands_free: true,
            },
            },
            Task::StraightenRope => TaskInfo {
                id: "bimanual_straighten_rope",
                aliases: &["straighten_rope"][..],
                short: "rope",
                suite: Suite::Rlbench2,
                instruction: "straighten the rope",
                success_condition: "the rope's head (green) rests in the green zone and its tail (blue) in the blue zone",
                variations: "the rope's bend and position",
                goal: Goal::Straighten {
                head: ROPE_HEAD,
                tail: ROPE_TAIL,
            },
            },
            Task::TakeTrayOutOfOven => TaskInfo {
                id: "coordinated_take_tray_out_of_oven",
                aliases: &["bimanual_take_tray_out_of_oven", "take_tray_out_of_oven"][..],
                short: "oven",
                suite: Suite::Rlbench2,
                instruction: "take the tray out of the oven",
                success_condition: "the tray's middle is out of the oven's cavity and both grippers are empty",
                variations: "oven position",
                goal: Goal::TakeOut {
                object: "oven tray",
                container: "oven",
                door: "oven door",
            },
            },
            Task::FoldTissue => TaskInfo {
                id: "fold_tissue",
                aliases: &[][..],
                short: "tissue",
                suite: Suite::Physical,
                instruction: "fold the tissue",
                success_condition: "each near corner of the tissue lies within 0.04 m of its far corner, let go (folded in half)",
                variations: "tissue position",
                goal: Goal::Fold {
                corners: TISSUE_CORNERS,
            },
            },
            Task::PutPencilInGlass => TaskInfo {
                id: "put_pencil_in_glass",
                aliases: &[][..],
                short: "pencil",
                suite: Suite::Physical,
                instruction: "put the pencil in the glass",
                success_condition: "the pencil stands inside the glass, let go",
                variations: "pencil and glass positions and sides",
                goal: Goal::PutIn {
                object: "pencil",
                containers: &["glass"],
                opening: Opening::Nothing,
                hands_free: false,
            },
            },
            Task::LiftTray => TaskInfo {
                id: "coordinated_lift_tray",
                aliases: &["bimanual_lift_tray", "lift_tray"][..],
                short: "tray",
                suite: Suite::Rlbench2,
                instruction: "lift the tray",
                success_condition: "both grippers hold the tray, and the tray and the item on it are at least 0.15 m above the table",
                variations: "tray position; item colour",
                goal: Goal::LiftBoth {
                object: "tray",
                lift_m: BOTH_LIFT_M,
                riders: &["item"],
            },
            },
            Task::HandoverItem => TaskInfo {
                id: "handover_item",
                aliases: &["bimanual_handover_item"][..],
                short: "handover",
                suite: Suite::Rlbench2,
                instruction: "hand over the item",
                success_condition: "the item is held by the right gripper, not by the left, with its lowest point at least 0.05 m above the table",
                variations: "item position; item colour (5)",
                goal: Goal::HandOver {
                object: "item",
                lift_m: HANDOVER_LIFT_M,
            },
            },
            Task::HandoverItemEasy => TaskInfo {
                id: "handover_item_easy",
                aliases: &["bimanual_handover_item_easy"][..],
                short: "handover easy",
                suite: Suite::Rlbench2,
                instruction: "hand over the blue item",
                success_condition: "as the handover: the item is held by the right gripper alone, at least 0.05 m up",
                variations: "item position",
                goal: Goal::HandOver {
                object: "item",
                lift_m: HANDOVER_LIFT_M,
            },
            },
            Task::PickLaptop => TaskInfo {
                id: "bimanual_pick_laptop",
                aliases: &["pick_laptop"][..],
                short: "laptop",
                suite: Suite::Rlbench2,
                instruction: "pick up the laptop",
                success_condition: "the closed laptop is held by both grippers and its lid, on its hinge, is at least 0.15 m above the table",
                variations: "laptop position and yaw",
                goal: Goal::LiftBoth {
                object: "laptop",
                lift_m: BOTH_LIFT_M,
                riders: &["lid"],
            },
            },
            Task::SweepToDustpan => TaskInfo {
                id: "bimanual_sweep_to_dustpan",
                aliases: &["sweep_to_dustpan"][..],
                short: "dust",
                suite: Suite::Rlbench2,
                instruction: "sweep the dirt to the dustpan",
                success_condition: "all 5 pieces of dirt rest inside the dustpan (the marked area)",
                variations: "dirt positions; brush side; dustpan distance",
                goal: Goal::Sweep {
                tool: "brush",
                dirt: DIRT,
            },
            },
            Task::WipeLiquid => TaskInfo {
                id: "wipe_liquid",
                aliases: &[][..],
                short: "wipe",
                suite: Suite::Physical,
                instruction: "wipe the liquid",
                success_condition: "at least 90% of the spilled liquid's spots have been wiped with the sponge",
                variations: "sponge position and side; spill position and shape",
                goal: Goal::Wipe {
                tool: "sponge",
                fraction: WIPED_FRACTION,
            },
            },
            Task::PickBall => TaskInfo {
                id: "pick_ball",
                aliases: &[][..],
                short: "pick ball",
                suite: Suite::Physical,
                instruction: "pick the ball",
                success_condition: "the small ball is held by a gripper with its lowest point at least 0.10 m above the table",
                variations: "ball position and side",
                goal: Goal::Pick {
                objects: &["ball"],
                lift_m: SINGLE_LIFT_M,
            },
            },
            Task::LiftBakingTray => TaskInfo {
                id: "lift_baking_tray",
                aliases: &[][..],
                short: "baking tray",
                suite: Suite::Physical,
                instruction: "lift the baking tray",
                success_condition: "the baking tray is held by both grippers with its lowest point at least 0.15 m above the table",
                variations: "tray position and yaw",
                goal: Goal::LiftBoth {
                object: "baking tray",
                lift_m: BOTH_LIFT_M,
                riders: &[],
            },
            },
            Task::PickThermos => TaskInfo {
                id: "pick_thermos",
                aliases: &[][..],
                short: "thermos",
                suite: Suite::Physical,
                instruction: "pick the thermos",
                success_condition: "the thermos is held by a gripper with its lowest point at least 0.10 m above the table",
                variations: "thermos position and side",
                goal: Goal::Pick {
                objects: &["thermos"],
                lift_m: SINGLE_LIFT_M,
            },
            },
            Task::PickTwoBalls => TaskInfo {
                id: "pick_two_balls",
                aliases: &[][..],
                short: "two balls",
                suite: Suite::Physical,
                instruction: "pick the two balls",
                success_condition: "each small ball is held by its own gripper with its lowest point at least 0.10 m above the table",
                variations: "ball positions",
                goal: Goal::Pick {
                objects: TWO_BALLS,
                lift_m: SINGLE_LIFT_M,
            },
            },
            Task::PickToy => TaskInfo {
                id: "pick_toy",
                aliases: &[][..],
                short: "toy",
                suite: Suite::Physical,
                instruction: "pick the toy",
                success_condition: "the toy is held by a gripper with its lowest point at least 0.10 m above the table",
                variations: "toy position, side, yaw and colour",
                goal: Goal::Pick {
                objects: &["toy"],
                lift_m: SINGLE_LIFT_M,
            },
            },
            Task::PushCube => TaskInfo {
                id: "push_cube",
                aliases: &[][..],
                short: "push cube",
                suite: Suite::Physical,
                instruction: "push the cube",
                success_condition: "the cube's centre rests inside the green target zone",
                variations: "cube position, side and yaw",
                goal: Goal::Push {
                object: "cube",
                both: false,
            },
            },
            Task::PickCube => TaskInfo {
                id: "pick_cube",
                aliases: &[][..],
                short: "pick cube",
                suite: Suite::Physical,
                instruction: "pick the cube",
                success_condition: "the cube is held by a gripper with its lowest point at least 0.10 m above the table",
                variations: "cube position, side and yaw",
                goal: Goal::Pick {
                objects: &["cube"],
                lift_m: CUBE_LIFT_M,
            },
            },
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

    /// The object the task is mainly about (the first of [`Task::objects`]).
    pub fn object_name(self) -> &'static str {
        self.objects()[0]
    }
}
