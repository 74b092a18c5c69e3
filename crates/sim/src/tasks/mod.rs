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

pub mod catalogue;
pub mod checks;
pub mod furniture;
pub mod goals;
pub mod linked;
pub mod planning;
pub mod scenes;
pub mod steps;

pub use catalogue::{Suite, Task, TaskInfo};
pub use checks::*;
pub use goals::*;
pub use planning::{scene_steps, step_for};
pub use scenes::{ball, cube, BALL_RADIUS_M, CUBE_HALF_M};
pub use steps::{Skill, Step};

// Shared by the modules above.
use crate::scene::{Hold, SceneObject, SceneState};
use furniture::DRAWERS;
use linked::{ROPE_HEAD, ROPE_TAIL, TISSUE_FAR_LEFT, TISSUE_FAR_RIGHT, TISSUE_LEFT, TISSUE_RIGHT};
