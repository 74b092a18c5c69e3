//! The oracle reasoner: an offline stand-in for a vision-language model,
//! usable only in simulation. It decomposes the known tasks, writes the
//! constraint-aware prompt for each subtask, and judges attempts from the
//! simulator's state instead of from the images.

use pa_core::{Error, Observation, Plan, Reasoner, Result, Subtask, Verdict, VerdictKind};

use crate::demo::arm_for;
use crate::ik::{solve_with_restarts, tcp_pointing_down, IK_RESTARTS};
use crate::robot::{lock, SharedWorld};
use crate::scene::SceneState;
use crate::tasks::{
    clearance_m, distance_xy_m, held_by_both, in_zone, put_in, wiped_fraction, Goal, Skill, Step,
    Task, DIRT,
};
use crate::world::{SimWorld, MIN_PAD_OVERLAP_M, PALM_DEPTH_M};
use pa_core::kinematics::origin;

/// The oracle over a shared simulator.
pub struct OracleReasoner {
    world: SharedWorld,
}

impl OracleReasoner {
    /// An oracle that reads `world`.
    pub fn new(world: SharedWorld) -> Self {
        Self { world }
    }

    fn task_for(instruction: &str) -> Result<Task> {
        Task::find(instruction).ok_or_else(|| {
            Error::Reasoner(format!(
                "the oracle knows no task for \"{instruction}\"; it knows: {}",
                Task::ALL.map(|t| t.instruction()).join(", ")
            ))
        })
    }

    fn step_for(task: Task, subtask: &Subtask) -> Result<Step> {
        let name = subtask.name.trim().to_lowercase();
        task.steps()
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| {
                Error::Reasoner(format!("the oracle knows no subtask \"{}\"", subtask.name))
            })
    }
}

/// Why the task cannot be finished because an object it needs (and no
/// gripper holds) lies where no arm can reach down to it, if one does.
fn out_of_reach(e: &pa_core::Embodiment, scene: &SceneState, task: Task) -> Option<String> {
    let ready = e.ready_joints();
    task.objects().into_iter().find_map(|name| {
        let o = scene.object(name)?;
        // Furniture is not reached for; a container is reached over.
        if scene.arms_holding(name) > 0 || o.fixed {
            return None;
        }
        let above = o.position_m + glam::DVec3::Z * 0.06;
        let reachable = (0..e.arms.len()).any(|arm| {
            [0.0, std::f64::consts::FRAC_PI_2].iter().any(|yaw| {
                let target = tcp_pointing_down(above, *yaw);
                solve_with_restarts(e, arm, &target, &ready, IK_RESTARTS).is_some()
            })
        });
        (!reachable).then(|| {
            format!(
                "the {name} lies out of the arms' reach (at {:.2}, {:.2} m)",
                o.position_m.x, o.position_m.y
            )
        })
    })
}

/// What became of a grasp that holds nothing, from the world as it is now:
/// each gripper's command and opening, where its fingers are against the
/// object and whether they touch it. "The left gripper never closed", "...
/// was still closing", "... closed above the cube", "... closed beside the
/// drawer's handle, 0.021 m from it", "... closed on nothing".
fn missed_grasp(w: &SimWorld, scene: &SceneState, step: Step) -> String {
    let e = w.embodiment();
    let Some(i) = scene.object_index(step.object) else {
        return format!("there is no {} to grasp", step.object);
    };
    let obj = &scene.objects[i];
    let noun = if obj.joint.is_some() {
        format!("{}'s handle", obj.name)
    } else {
        obj.name.clone()
    };
    let free: Vec<usize> = (0..e.arms.len())
        .filter(|a| !scene.holds.iter().any(|h| h.involves(*a)))
        .collect();
    if step.skill == Skill::GraspBoth && e.arms.len() == 2 {
        let body_inv = obj.pose().inverse();
        let parts: Vec<String> = (0..2)
            .map(|a| {
                let name = &e.arms[a].name;
                let tcp = e.tcp(a, &scene.joints);
                let d = obj
                    .shape
                    .signed_distance_m(body_inv.transform_point3(origin(&tcp)));
                if !scene.gripper_closed[a] {
                    format!("the {name} gripper never closed")
                } else if d > 0.03 && !w.gripper_touches(a, i) {
                    format!("the {name} gripper closed {d:.3} m from the {noun}")
                } else if d < -0.02 {
                    format!("the {name} gripper pressed {:.3} m into the {noun}", -d)
                } else {
                    format!("the {name} gripper touches the {noun}")
                }
            })
            .collect();
        let touching = parts
            .iter()
            .all(|p| p.ends_with(&format!("touches the {noun}")));
        return if touching {
            format!("both grippers touch the {noun} but do not press it from opposite sides")
        } else {
            format!(
                "the {noun} is not pressed between both grippers: {}",
                parts.join("; ")
            )
        };
    }
    // The gripper nearest the object among those holding nothing.
    let nearest = free.iter().copied().min_by(|a, b| {
        let d = |k: usize| (origin(&e.tcp(k, &scene.joints)) - obj.position_m).length();
        d(*a).total_cmp(&d(*b))
    });
    let Some(a) = nearest else {
        return format!("no free gripper was left to grasp the {noun}");
    };
    let arm = &e.arms[a];
    let g = &arm.gripper;
    let opening = e.gripper_opening(a, &scene.joints);
    let width = obj.shape.grasp_width_m();
    let name = &arm.name;
    if !scene.gripper_closed[a] {
        return format!(
            "the {name} gripper never closed (it is open, {opening:.3} m): the {noun} was not caught"
        );
    }
    if opening > width + 0.006 {
        return format!(
            "the {name} gripper was still closing when the motion ended ({opening:.3} m open, the {noun} is {width:.3} m wide): the {noun} was not caught"
        );
    }
    // The object in the tool frame: x across the fingers' width, y along
    // their closing, z along them toward the tips.
    let tcp = e.tcp(a, &scene.joints);
    let pose = obj.pose();
    let p = tcp.inverse().transform_point3(obj.position_m);
    let across = obj.shape.half_extent_along(pose, tcp.x_axis.truncate());
    let along = obj.shape.half_extent_along(pose, tcp.z_axis.truncate());
    let pad_top = g.tcp_offset_m - PALM_DEPTH_M;
    let pad_tip = g.finger_length_m - g.tcp_offset_m;
    let within = p.x.abs() <= g.finger_width_m / 2.0 + across && p.y.abs() <= g.max_opening_m / 2.0;
    let overlap = pad_tip.min(p.z + along) - (-pad_top).max(p.z - along);
    // Over (or under) it, near enough that the fingers nearly reached it.
    if within && overlap < MIN_PAD_OVERLAP_M.min(along) && overlap > -0.03 {
        let side = if p.z > 0.0 { "above" } else { "below" };
        return if overlap <= 0.0 {
            format!(
                "the {name} gripper closed {side} the {noun}: its fingers end {:.3} m from it",
                -overlap
            )
        } else {
            format!(
                "the {name} gripper closed {side} the {noun}: its fingers overlap it by {overlap:.3} m, at least {:.3} m needed",
                MIN_PAD_OVERLAP_M.min(along)
            )
        };
    }
    // How far the fingers (the tool axis along the pads) are from the surface.
    let body_inv = pose.inverse();
    let gap = (0..=8)
        .map(|k| {
            let z = -pad_top + (pad_top + pad_tip) * k as f64 / 8.0;
            let at = tcp.transform_point3(glam::DVec3::new(0.0, 0.0, z));
            obj.shape.signed_distance_m(body_inv.transform_point3(at))
        })
        .fold(f64::INFINITY, f64::min);
    // The fingers' span: the closed fingers stand the finger's thickness
    // either side of the axis.
    let gap = (gap - g.finger_thickness_m).max(0.0);
    let off_centre = p.truncate().length();
    if w.gripper_touches(a, i) || gap < 0.005 {
        format!(
            "the {name} gripper closed beside the {noun}, touching it but not around it ({off_centre:.3} m off its centre)"
        )
    } else if gap < 0.04 {
        format!("the {name} gripper closed beside the {noun}, {gap:.3} m from it")
    } else {
        format!("the {name} gripper closed on nothing: the {noun} is {gap:.3} m from its fingers")
    }
}

/// What a task puts in a container ("the item").
fn carried(task: Task) -> &'static str {
    match task.goal() {
        Goal::PutIn { object, .. } => object,
        _ => task.object_name(),
    }
}

/// The target buttons' colours, "red and blue".
fn target_names(scene: &SceneState) -> String {
    scene
        .buttons
        .iter()
        .filter(|b| b.target)
        .map(|b| b.colour_name.as_str())
        .collect::<Vec<_>>()
        .join(" and ")
}

fn describe_scene(scene: &SceneState) -> String {
    let mut parts: Vec<String> = scene
        .objects
        .iter()
        .enumerate()
        // The numbered links of a rope or a tissue go without saying.
        .filter(|(_, o)| !o.name.ends_with(|c: char| c.is_ascii_digit()))
        .map(|(i, o)| {
            let state = match o.joint {
                Some(j) if j.is_open(scene.joint_coordinate(i)) => ", open",
                Some(_) => ", closed",
                None => "",
            };
            format!(
                "the {} is at x {:.2} m, y {:.2} m, {:.2} m above the table{state}",
                o.name, o.position_m.x, o.position_m.y, o.position_m.z
            )
        })
        .collect();
    if let Some(z) = scene.second_zone {
        parts.push(format!(
            "a blue target zone is marked at x {:.2} m, y {:.2} m",
            z.centre_m.x, z.centre_m.y
        ));
    }
    if let Some(t) = &scene.target {
        parts.push(format!("the {t} is the one asked for"));
    }
    if let Some(z) = scene.zone {
        parts.push(format!(
            "a green target zone is marked at x {:.2} m, y {:.2} m",
            z.centre_m.x, z.centre_m.y
        ));
    }
    for b in &scene.buttons {
        parts.push(format!(
            "a {} button{} is at x {:.2} m, y {:.2} m",
            b.colour_name,
            if b.target { " (a target)" } else { "" },
            b.centre_m.x,
            b.centre_m.y
        ));
    }
    if !scene.stain.is_empty() {
        parts.push(format!(
            "spilled liquid covers {} spots of 2 cm on the table",
            scene.stain.iter().filter(|c| !c.wiped).count()
        ));
    }
    parts.join("; ")
}

impl Reasoner for OracleReasoner {
    fn name(&self) -> String {
        "oracle (simulator state, no VLM)".into()
    }

    fn plan(&mut self, instruction: &str, _now: &Observation) -> Result<Plan> {
        let task = Self::task_for(instruction)?;
        let scene = lock(&self.world)?.snapshot();
        Ok(Plan {
            instruction: instruction.to_string(),
            subtasks: task.plan(&scene).into_iter().map(Step::subtask).collect(),
        })
    }

    fn video_prompt(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        _now: &Observation,
    ) -> Result<String> {
        let task = Self::task_for(instruction)?;
        let step = Self::step_for(task, subtask)?;
        let w = lock(&self.world)?;
        let scene = w.snapshot();
        let e = w.embodiment();
        let (actor, still) = if e.arms.len() < 2 {
            ("The arm moves".to_string(), None)
        } else if step.skill.bimanual() {
            ("Both arms move together".to_string(), None)
        } else {
            // The arm already holding what the step moves, else the one on
            // the object's side.
            let holding = scene.holds.iter().find_map(|h| match h {
                crate::scene::Hold::Single { arm, .. }
                    if matches!(step.skill, Skill::Open | Skill::PutIn | Skill::TakeOut) =>
                {
                    Some(*arm)
                }
                _ => None,
            });
            let y = scene.object(step.object).map_or(0.0, |o| o.position_m.y);
            let a = holding.unwrap_or_else(|| arm_for(e, y));
            (
                format!("The robot's {} arm moves", e.arms[a].name),
                Some(e.arms[1 - a].name.clone()),
            )
        };
        let mut prompt = format!(
            "A video of {} at a wooden table. {actor}: {}. Scene: {}. ",
            e.describe(),
            step.description(),
            describe_scene(&scene)
        );
        if let Some(arm) = still {
            prompt.push_str(&format!("The {arm} arm stays still at its ready pose. "));
        }
        prompt.push_str(
            "Objects obey gravity and rest on the table unless grasped; nothing passes through the \
             table; the camera, lighting and background do not change; the robot's links keep their \
             lengths and its joints bend only about their axes.",
        );
        Ok(prompt)
    }

    fn judge(
        &mut self,
        instruction: &str,
        subtask: &Subtask,
        _before: &Observation,
        _after: &Observation,
    ) -> Result<Verdict> {
        let task = Self::task_for(instruction)?;
        let step = Self::step_for(task, subtask)?;
        let (scene, out_of_reach) = {
            let w = lock(&self.world)?;
            let scene = w.snapshot();
            // Reach matters only while something is left to do.
            let out = if task.success(&scene) {
                None
            } else {
                out_of_reach(w.embodiment(), &scene, task)
            };
            (scene, out)
        };
        if let Some(reason) = task.irrecoverable(&scene).or(out_of_reach) {
            return Ok(Verdict::new(VerdictKind::Abort, reason));
        }
        let o = step.object;
        let held = scene.arms_holding(o);
        let height = clearance_m(&scene, o);
        // Something done earlier with another object came undone (a ball
        // dropped while the other was picked): the plan must start again.
        let steps = task.steps();
        let order = |s: &Step| steps.iter().position(|x| x == s);
        if let Some(undone) = task
            .plan(&scene)
            .into_iter()
            .find(|s| s.object != step.object && order(s) < order(&step))
        {
            return Ok(Verdict::new(
                VerdictKind::Replan,
                format!(
                    "\"{}\" has to be done again: the scene no longer shows it done",
                    undone.name()
                ),
            ));
        }
        if task.step_done(step, &scene) {
            let reason = match step.skill {
                Skill::Grasp => format!("the {o} is between the closed fingers"),
                Skill::GraspBoth => format!("the {o} is pressed between both grippers"),
                Skill::PushToZone | Skill::PushBothToZone => {
                    format!("the {o} rests inside the target zone")
                }
                Skill::Lift | Skill::LiftBoth => {
                    format!("the {o} is held {height:.2} m above the table")
                }
                Skill::HandOver => format!("the right gripper alone holds the {o}"),
                Skill::Wipe => format!(
                    "the liquid is wiped up ({:.0}% of it)",
                    100.0 * wiped_fraction(&scene)
                ),
                Skill::PressBoth => {
                    format!("the {} buttons were pressed together", target_names(&scene))
                }
                Skill::Sweep => "all the dirt is in the dustpan".to_string(),
                Skill::Open => format!("the {o} is open"),
                Skill::PutIn => format!("the {} is in the {o}", carried(task)),
                Skill::TakeOut => format!("the {o} is out and both grippers are empty"),
                Skill::Straighten => "both ends of the rope lie in their zones".to_string(),
                Skill::Fold => "the tissue is folded in half".to_string(),
            };
            return Ok(Verdict::new(VerdictKind::Continue, reason));
        }
        let verdict = match step.skill {
            Skill::Grasp | Skill::GraspBoth => {
                let w = lock(&self.world)?;
                Verdict::new(VerdictKind::Retry, missed_grasp(&w, &scene, step))
            }
            Skill::Lift if held == 0 => Verdict::new(
                VerdictKind::Replan,
                format!("the {o} is no longer in the gripper; it must be grasped again"),
            ),
            Skill::LiftBoth if !held_by_both(&scene, o) => Verdict::new(
                VerdictKind::Replan,
                format!("the {o} slipped from the grippers; it must be grasped again"),
            ),
            Skill::Lift | Skill::LiftBoth => Verdict::new(
                VerdictKind::Retry,
                format!(
                    "the {o} is held but only {height:.2} m above the table, below {:.2} m",
                    task.lift_m()
                ),
            ),
            Skill::PushToZone | Skill::PushBothToZone => {
                let gap = match (scene.object(o), scene.zone) {
                    (Some(obj), Some(z)) => (obj.position_m.truncate() - z.centre_m).length(),
                    _ => f64::NAN,
                };
                Verdict::new(
                    VerdictKind::Retry,
                    format!("the {o} is {gap:.2} m from the zone's centre, not inside it"),
                )
            }
            Skill::HandOver if held == 0 => Verdict::new(
                VerdictKind::Replan,
                format!("the {o} was dropped; it must be picked up again"),
            ),
            Skill::HandOver => Verdict::new(
                VerdictKind::Retry,
                format!("the {o} has not passed to the right gripper"),
            ),
            Skill::Sweep if held == 0 => Verdict::new(
                VerdictKind::Replan,
                format!("the {o} is no longer held; it must be grasped again"),
            ),
            Skill::Sweep => {
                let outside = DIRT.iter().filter(|d| !in_zone(&scene, d)).count();
                Verdict::new(
                    VerdictKind::Retry,
                    format!("{outside} pieces of dirt are still outside the dustpan"),
                )
            }
            Skill::Wipe if held == 0 => Verdict::new(
                VerdictKind::Replan,
                format!("the {o} is no longer held; it must be grasped again"),
            ),
            Skill::PressBoth => {
                let pressed: Vec<&str> = scene
                    .buttons
                    .iter()
                    .filter(|b| b.target && b.travel_m > 0.0)
                    .map(|b| b.colour_name.as_str())
                    .collect();
                Verdict::new(
                    VerdictKind::Retry,
                    format!(
                        "the {} buttons were not pressed in together{}",
                        target_names(&scene),
                        if pressed.is_empty() {
                            String::new()
                        } else {
                            format!(" ({} is still pressed)", pressed.join(" and "))
                        }
                    ),
                )
            }
            Skill::Wipe => Verdict::new(
                VerdictKind::Retry,
                format!(
                    "{:.0}% of the liquid is still on the table",
                    100.0 * (1.0 - wiped_fraction(&scene))
                ),
            ),
            Skill::Open => {
                let amount = scene
                    .object_index(o)
                    .map_or(0.0, |i| scene.joint_coordinate(i));
                Verdict::new(
                    VerdictKind::Replan,
                    format!(
                        "the {o} is not open (at {amount:.2} of its travel); its handle must be grasped again"
                    ),
                )
            }
            Skill::PutIn => {
                let object = carried(task);
                if scene.arms_holding(object) == 0 && !put_in(&scene, object, o) {
                    Verdict::new(
                        VerdictKind::Replan,
                        format!("the {object} is not in the {o}; it must be picked up again"),
                    )
                } else {
                    Verdict::new(
                        VerdictKind::Retry,
                        format!("the {object} is not yet let go inside the {o}"),
                    )
                }
            }
            Skill::TakeOut if held == 0 => Verdict::new(
                VerdictKind::Replan,
                format!("the {o} was let go before it was out; it must be grasped again"),
            ),
            Skill::TakeOut => Verdict::new(
                VerdictKind::Retry,
                format!("the {o} is still held or not yet out"),
            ),
            Skill::Straighten | Skill::Fold => {
                let ends: Vec<&str> = task
                    .steps()
                    .iter()
                    .filter(|s| s.skill == Skill::Grasp)
                    .map(|s| s.object)
                    .collect();
                let dropped = ends.iter().any(|end| scene.arms_holding(end) == 0);
                let how = match task.goal() {
                    Goal::Fold { corners } => corners
                        .iter()
                        .map(|(near, far)| {
                            format!(
                                "the {near} is {:.2} m from the {far}",
                                distance_xy_m(&scene, near, far).unwrap_or(f64::NAN)
                            )
                        })
                        .collect::<Vec<_>>()
                        .join(", "),
                    _ => "the rope's ends are not both in their zones".to_string(),
                };
                Verdict::new(
                    if dropped {
                        VerdictKind::Replan
                    } else {
                        VerdictKind::Retry
                    },
                    how,
                )
            }
        };
        Ok(verdict)
    }
}
