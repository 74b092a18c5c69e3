//! Experiments past one machine. [`ray`] speaks Ray's Job Submission API;
//! [`shard_jobs`] runs an experiment's shards (`--shard I/N`) as its jobs,
//! finds them again when the same experiment is run again, and counts the
//! episodes they finished on the storage every node shares. Merging the
//! shards is `pa_eval::sweep::merge`, as for shards run any other way.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod ray;
pub mod shard_jobs;

pub use ray::{JobStatus, RayError, RayJobs};
pub use shard_jobs::{shard_dir, Placement, ShardJob, ShardJobs};
