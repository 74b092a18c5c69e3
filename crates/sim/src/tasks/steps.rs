//! The subtasks the oracle plans and the imagination model demonstrates: a
//! skill applied to a named object ("grasp the cube", "lift the tray with
//! both arms").

use pa_core::Subtask;
use serde::Serialize;

/// What a subtask does to its object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Skill {
    /// Close one gripper around the object.
    Grasp,
    /// Raise what one gripper holds.
    Lift,
    /// Push the object along the table into the target zone with one arm.
    PushToZone,
    /// Push a large object into the target zone with both arms side by side.
    PushBothToZone,
    /// Press an object too large for one gripper between both.
    GraspBoth,
    /// Raise what both grippers hold together.
    LiftBoth,
    /// The right gripper takes the object from the left, which lets go.
    HandOver,
    /// Rub the held object over the spilled liquid until it is gone.
    Wipe,
    /// Press two buttons at once, one with each closed gripper.
    PressBoth,
    /// Push the loose dirt along the table into the dustpan with the held brush.
    Sweep,
    /// Pull the held handle of a drawer, door or lid along its joint until open.
    Open,
    /// Lower the held object into the container and let go.
    PutIn,
    /// Draw the held object out of where it is and let go.
    TakeOut,
    /// Pull the held ends of the rope apart into their zones and let go.
    Straighten,
    /// Lay the held near corners of the tissue onto its far corners and let go.
    Fold,
}

impl Skill {
    /// Every skill.
    pub const ALL: [Skill; 15] = [
        Skill::Grasp,
        Skill::Lift,
        Skill::PushToZone,
        Skill::PushBothToZone,
        Skill::GraspBoth,
        Skill::LiftBoth,
        Skill::HandOver,
        Skill::Wipe,
        Skill::PressBoth,
        Skill::Sweep,
        Skill::Open,
        Skill::PutIn,
        Skill::TakeOut,
        Skill::Straighten,
        Skill::Fold,
    ];

    /// Whether the skill moves both arms.
    pub fn bimanual(self) -> bool {
        matches!(
            self,
            Skill::PushBothToZone
                | Skill::GraspBoth
                | Skill::LiftBoth
                | Skill::HandOver
                | Skill::PressBoth
                | Skill::Straighten
                | Skill::Fold
        )
    }
}

/// One subtask: a skill and the object it acts on (an object name of the
/// task's scene).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct Step {
    /// What is done.
    pub skill: Skill,
    /// To which object.
    pub object: &'static str,
}

impl Step {
    /// `skill` applied to `object`.
    pub const fn new(skill: Skill, object: &'static str) -> Self {
        Self { skill, object }
    }

    /// The subtask's name, as plans and prompts use it.
    pub fn name(self) -> String {
        let o = self.object;
        match self.skill {
            Skill::Grasp => format!("grasp the {o}"),
            Skill::Lift => format!("lift the {o}"),
            Skill::PushToZone => format!("push the {o} into the target zone"),
            Skill::PushBothToZone => format!("push the {o} into the target zone with both arms"),
            Skill::GraspBoth => format!("grasp the {o} with both grippers"),
            Skill::LiftBoth => format!("lift the {o} with both arms"),
            Skill::HandOver => format!("hand the {o} over to the right gripper"),
            Skill::Wipe => format!("wipe the liquid with the {o}"),
            Skill::PressBoth => format!("press the {o} together"),
            Skill::Sweep => format!("sweep the dirt into the dustpan with the {o}"),
            Skill::Open => format!("open the {o}"),
            Skill::PutIn => format!("put the held object in the {o}"),
            Skill::TakeOut => format!("take the {o} out"),
            Skill::Straighten => format!("straighten the {o}"),
            Skill::Fold => format!("fold the {o} in half"),
        }
    }

    /// What the subtask must achieve.
    pub fn description(self) -> String {
        let o = self.object;
        match self.skill {
            Skill::Grasp => format!(
                "bring the open gripper above the {o}, lower it around the {o} and close the fingers on it"
            ),
            Skill::Lift => format!("raise the gripper holding the {o} well clear of the table"),
            Skill::PushToZone => format!(
                "move the closed gripper behind the {o} and push it along the table until it rests inside the green zone"
            ),
            Skill::PushBothToZone => format!(
                "close both grippers, place them side by side behind the {o} and push it together along the table until it rests inside the green zone"
            ),
            Skill::GraspBoth => format!(
                "close both grippers, place them on opposite sides of the {o} and press it between them"
            ),
            Skill::LiftBoth => {
                format!("raise both grippers together, keeping the {o} pressed between them")
            }
            Skill::HandOver => format!(
                "bring the {o} held by the left gripper to the middle, close the right gripper on it, then open the left gripper and move it away"
            ),
            Skill::Wipe => format!(
                "press the held {o} flat on the table and rub it back and forth over the spilled liquid until none is left"
            ),
            Skill::PressBoth => format!(
                "close both grippers, bring each above one of the {o} and press both down at the same time, then raise them"
            ),
            Skill::Sweep => format!(
                "lower the held {o} behind the dirt until it touches the table and drag it across the table so the dirt slides into the dustpan"
            ),
            Skill::Open => format!(
                "pull the handle of the {o} held by the gripper along the way it moves until the {o} is open, then let go and move the gripper away"
            ),
            Skill::PutIn => format!(
                "carry the held object above the {o}, lower it inside the {o} and open the gripper, then raise the gripper"
            ),
            Skill::TakeOut => format!(
                "draw the held {o} straight out toward the robot until it is clear, set it down and open the gripper"
            ),
            Skill::Straighten => format!(
                "pull the two held ends of the {o} apart, each into its own zone, until the {o} lies straight, set them down and open both grippers"
            ),
            Skill::Fold => format!(
                "lift the two held near corners of the {o}, carry them over and lay them on its far corners, then open both grippers"
            ),
        }
    }

    /// The subtask as the core vocabulary carries it.
    pub fn subtask(self) -> Subtask {
        Subtask {
            name: self.name(),
            description: self.description(),
        }
    }

    /// The step among `steps` that a free-text subtask most likely means,
    /// from its verb and object: "Grip the red block" is the cube's grasp.
    /// An exact name wins; otherwise the skill's verbs and the object's
    /// words must both appear. Reaching for an object counts as grasping it.
    pub fn interpret(text: &str, steps: &[Step]) -> Option<Step> {
        let t = text.trim().to_lowercase();
        if let Some(s) = steps.iter().find(|s| s.name() == t) {
            return Some(*s);
        }
        let words: Vec<&str> = t
            .split(|c: char| !c.is_alphanumeric())
            .filter(|w| !w.is_empty())
            .collect();
        let any = |list: &[&str]| words.iter().any(|w| list.contains(w));
        let both = any(&["both", "two", "bimanual", "together", "arms", "hands"]);
        let push = any(&["push", "pushes", "slide", "slides", "shove", "nudge"]);
        let lift = any(&["lift", "lifts", "raise", "raises", "elevate"]);
        let hand = any(&["hand", "hands", "handover", "pass", "passes", "transfer"]);
        let button = any(&["button", "buttons"]);
        let sweep = any(&["sweep", "sweeps", "brush", "broom", "dustpan"]);
        let press = any(&["press", "presses", "hit", "tap", "depress"]);
        let wipe = any(&[
            "wipe", "wipes", "rub", "rubs", "clean", "cleans", "mop", "scrub",
        ]);
        let open = any(&["open", "opens", "pull", "pulls", "swing", "swings"]);
        let put = any(&[
            "put", "puts", "place", "places", "insert", "inserts", "drop", "drops", "stow", "into",
        ]);
        let take_out = any(&["out", "remove", "removes", "extract"]);
        let straighten = any(&["straighten", "straightens", "stretch", "taut", "straight"]);
        let fold = any(&["fold", "folds", "folding"]);
        let grasp = any(&[
            "grasp",
            "grasps",
            "grip",
            "grips",
            "grab",
            "grabs",
            "close",
            "closes",
            "squeeze",
            "squeezes",
            "hold",
            "holds",
            "pick",
            "picks",
            "reach",
            "reaches",
            "approach",
            "approaches",
            "take",
            "takes",
        ]);
        let skill_matches = |s: Skill| match s {
            Skill::HandOver => hand,
            Skill::PushToZone | Skill::PushBothToZone => push && !hand && !button,
            Skill::PressBoth => button && (press || push),
            Skill::Lift | Skill::LiftBoth => lift && !push && !hand,
            Skill::Grasp | Skill::GraspBoth => {
                grasp && !lift && !push && !hand && !wipe && !fold && !straighten && !take_out
            }
            Skill::Wipe => wipe,
            Skill::Sweep => sweep && !grasp_only(&words),
            Skill::Open => open && !put && !take_out && !fold,
            Skill::PutIn => put && !take_out && !grasp_only(&words),
            Skill::TakeOut => take_out && !put,
            Skill::Straighten => straighten,
            Skill::Fold => fold,
        };
        let candidates: Vec<Step> = steps
            .iter()
            .copied()
            .filter(|s| skill_matches(s.skill) && object_mentioned(s.object, &words))
            .collect();
        // Where a one-arm and a two-arm step both fit, the words decide.
        candidates
            .iter()
            .find(|s| s.skill.bimanual() == both)
            .or_else(|| candidates.first())
            .copied()
    }
}

/// Whether the words ask only to take hold of something ("grab the brush").
fn grasp_only(words: &[&str]) -> bool {
    let grasp = ["grasp", "grip", "grab", "pick", "take", "hold", "reach"];
    words.iter().any(|w| grasp.contains(w))
        && !words
            .iter()
            .any(|w| ["sweep", "sweeps", "dustpan", "dirt"].contains(w))
}

/// Whether `words` name `object` (by its last word or a synonym of it).
fn object_mentioned(object: &str, words: &[&str]) -> bool {
    let head = object.rsplit(' ').next().unwrap_or(object);
    let synonyms: &[&str] = match head {
        "cube" => &["cube", "block", "box"],
        "ball" => &["ball", "sphere", "balls"],
        "box" => &["box", "crate", "carton"],
        "plate" => &["plate", "dish", "disc"],
        "tray" => &["tray", "sheet"],
        "thermos" => &["thermos", "flask", "bottle"],
        "toy" => &["toy", "figure"],
        "item" => &["item", "object", "block", "cube"],
        "sponge" => &["sponge", "cloth", "rag", "liquid", "spill"],
        "buttons" => &["button", "buttons"],
        "brush" => &["brush", "broom", "dirt", "dustpan"],
        "laptop" => &["laptop", "computer", "notebook"],
        "drawer" => &["drawer", "drawers"],
        "lid" => &["lid", "fridge", "door", "cover"],
        "door" => &["door", "oven"],
        "fridge" => &["fridge", "refrigerator", "freezer"],
        "bottle" => &["bottle", "flask"],
        "glass" => &["glass", "cup", "tumbler"],
        "pencil" => &["pencil", "pen", "marker", "crayon"],
        "rope" => &["rope", "cable", "cord", "string"],
        "tissue" => &["tissue", "napkin", "paper", "cloth"],
        "corner" => &["corner", "corners", "edge"],
        "head" => &["head", "green"],
        "tail" => &["tail", "blue"],
        other => return words.contains(&other),
    };
    let qualifier_ok = match object.split_once(' ') {
        // "left ball", "top drawer": the side or the level must be named too.
        Some((q, _)) if ["left", "right", "top", "middle", "bottom", "far"].contains(&q) => {
            words.contains(&q)
        }
        _ => true,
    };
    qualifier_ok && words.iter().any(|w| synonyms.contains(w))
}
