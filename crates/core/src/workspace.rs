//! The static scene a verifier checks motions against: the table and the
//! box the tool centre points must stay in.

use serde::{Deserialize, Serialize};

/// The static scene and the box the tool centre points must stay in, in
/// world coordinates (metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    /// Height of the table top.
    pub table_top_z_m: f64,
    /// The table's extent along x.
    pub table_x_m: (f64, f64),
    /// The table's extent along y.
    pub table_y_m: (f64, f64),
    /// How deep a capsule may press into the table before it counts as a
    /// collision (fingertips touch the table when they grasp low objects).
    pub table_tolerance_m: f64,
    /// Lowest corner of the box the tool centre points must stay in.
    pub bounds_min_m: [f64; 3],
    /// Highest corner of that box.
    pub bounds_max_m: [f64; 3],
}
