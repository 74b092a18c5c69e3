//! One run of a task, assembled from a plain description ([`Episode`]):
//! the reasoner and world model (the embedded world's stand-ins, or remote
//! models), the robot ([`RobotChoice`]: the simulated one, or a driver with
//! the simulated world as its twin), the adapter, the verifier, the loop's
//! settings and the run record with its report page. `run` and the
//! experiments both run episodes through [`run_episode`]; [`sweep`] runs an
//! experiment's grid (or one shard of it) in parallel, resumably.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod episode;
pub mod policy;
mod robot;
pub mod sweep;

pub use episode::{run_episode, Episode, EpisodeError};
pub use pa_eval::experiment::CriticChoice;

/// The score (0 to 1) a critic's candidate needs by default: the paper's
/// lab accepts a video at 80 of 100.
pub const DEFAULT_CRITIC_THRESHOLD: f64 = 0.8;
/// Rounds of new candidates after a critic refused them all, by default.
pub const DEFAULT_REGENERATION_ROUNDS: usize = 2;
pub use pa_record::Latency;
pub use robot::{loop_robot, RobotChoice};
