//! The plan of subtasks that fits the current scene, whether a step is
//! done, and matching a reasoner's subtask to a step by its words.

use super::*;

impl Task {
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
pub(crate) fn content_words(text: &str) -> Vec<String> {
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
