//! The embedded simulated world of PhysicalAgent.
//!
//! A table scene with rapier3d physics and two UR3 arms ([`world`]), a
//! software renderer ([`render`]), the tasks with their success checks
//! ([`tasks`]), and the two offline stand-ins for the remote models: the
//! [`oracle`] reasoner and the [`imagination`] world model, which plays
//! scripted [`demo`]nstrations. [`robot`] wraps the world as a
//! [`pa_core::Robot`]; [`collection`] samples adapter training data.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod collection;
pub mod critic;
pub mod demo;
pub mod ik;
pub mod imagination;
pub mod oracle;
pub mod rehearsal;
pub mod render;
pub mod robot;
pub mod scene;
pub mod tasks;
pub mod ur3;
pub mod world;

pub use critic::StandInCritic;
pub use demo::DemoNoise;
pub use imagination::ImaginationWorldModel;
pub use oracle::OracleReasoner;
pub use rehearsal::Rehearsal;
pub use robot::{SharedWorld, SimRobot};
pub use tasks::{Skill, Step, Suite, Task};
pub use world::SimWorld;

/// A fresh shared simulator of embodiment `e` for `task` with seed `seed`.
pub fn shared_world(e: pa_core::Embodiment, task: Task, seed: u64) -> SharedWorld {
    let scene = task.initial_scene(&e, seed);
    std::sync::Arc::new(std::sync::Mutex::new(SimWorld::new(e, scene)))
}
