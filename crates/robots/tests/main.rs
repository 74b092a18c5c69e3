//! The crate's integration tests, one binary: each file beside this
//! one is a module (one link on CI instead of one per file).

mod cameras;
mod common;
mod g1_dds;
mod g1_unitree_sdk;
mod ros2;
mod ros2_action;
mod stream_limits;
mod ur_rtde;
