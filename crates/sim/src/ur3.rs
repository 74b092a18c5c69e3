//! The default embodiment of the embedded world: two UR3 arms on the table,
//! loaded from the shipped description file (`pa-embodiment`).

use pa_core::embodiment::NamedCamera;
use pa_core::Embodiment;

/// Name of this embodiment on the command line and in records.
pub const NAME: &str = "ur3-bimanual";

/// Width and height of the camera frames, pixels. Markers a few pixels
/// across limit how well the wrist angles can be read: at 256 px the wrist
/// joints' test error was 0.11-0.12 rad, at 384 px it is lower.
pub const FRAME_SIZE_PX: u32 = 384;

/// The bimanual UR3 embodiment: 14 joints (6 + gripper per arm), 14 keypoints
/// (6 joints + gripper per arm) and 12 skeleton edges, so 40 adapter features.
#[allow(
    clippy::expect_used,
    reason = "the file is compiled in, and the embodiment tests load it"
)]
pub fn embodiment() -> Embodiment {
    pa_embodiment::shipped(NAME).expect("the shipped ur3-bimanual file loads (tested)")
}

/// The third-person camera: across the table from the robots, looking down at
/// the workspace.
#[allow(
    clippy::expect_used,
    reason = "the file is compiled in, and the embodiment tests load it"
)]
pub fn third_person_camera() -> NamedCamera {
    embodiment()
        .named_camera("third-person")
        .cloned()
        .expect("the shipped ur3-bimanual file has a third-person camera")
}
