//! The crate's integration tests, one binary: each file beside this
//! one is a module (one link on CI instead of one per file).

mod calibrate;
mod cli;
mod common;
mod learned_detector;
mod lerobot_export;
mod live_camera;
mod own_robot;
mod policy_eval;
mod pose_model;
mod ray_cluster;
mod real_models;
mod real_robot;
mod report_browser;
mod same_seeds;
mod shards;
mod slurm;
