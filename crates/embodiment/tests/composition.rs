//! Vendor descriptions as they are: several URDFs composed under prefixes,
//! a tool frame per arm, keypoints anywhere in a link's frame.

const ARM: &str = r#"<?xml version="1.0"?>
<robot name="arm">
  <link name="world"/><link name="base"/><link name="upper"/><link name="tip"/>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="base"/></joint>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="upper"/><child link="tip"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/>
  </joint>
</robot>
"#;

fn arm(prefix: &str, tool: &str) -> String {
    format!(
        r#"
[[arms]]
name = "{prefix}"
base_link = "{prefix}_base"
tip_link = "{prefix}_tip"
{tool}
ready_rad = [0.0, 0.5]
collection_half_range_rad = [0.5, 0.5]
acceleration_rad_s2 = 5.0
[arms.gripper]
joint = "{prefix}_gripper"
max_opening_m = 0.08
finger_length_m = 0.08
tcp_offset_m = 0.06
finger_thickness_m = 0.01
finger_width_m = 0.02
speed_m_per_s = 0.2
"#
    )
}

/// The one camera every test robot has.
const CAMERA: &str = r#"
[[cameras]]
view = "third-person"
width_px = 64
height_px = 48
horizontal_fov_deg = 60
eye_m = [1.0, 0.0, 0.5]
target_m = [0.0, 0.0, 0.2]
"#;

fn pair(second_prefix: &str, keypoints: &str) -> String {
    format!(
        r#"
name = "pair"
skeleton = [["a", "b"]]
[[urdfs]]
file = "arm.urdf"
prefix = "l_"
mount = {{ xyz_m = [0.0, 0.25, 0.0] }}
[[urdfs]]
file = "arm.urdf"
prefix = "{second_prefix}"
mount = {{ xyz_m = [0.0, -0.25, 0.0], rpy_rad = [0.0, 0.0, 0.5] }}
{}{}
{keypoints}
{CAMERA}"#,
        arm("l", ""),
        arm(
            "r",
            "tool = { xyz_m = [0.0, 0.0, 0.02], rpy_rad = [0.0, 1.5707963267948966, 0.0] }"
        )
    )
}

const KEYPOINTS: &str = r#"
[[keypoints]]
name = "a"
link = "l_upper"
[[keypoints]]
name = "b"
link = "l_upper"
offset_m = [0.0, 0.0, 0.05]
"#;

fn load(toml: &str) -> Result<pa_core::Embodiment, String> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("arm.urdf"), ARM).unwrap();
    let file = dir.path().join("pair.toml");
    std::fs::write(&file, toml).unwrap();
    pa_embodiment::load(&file).map_err(|e| {
        e.to_string()
            .replace(&dir.path().display().to_string(), "DIR")
    })
}

#[test]
fn two_copies_of_one_urdf_make_a_pair_at_their_mounts() {
    let e = load(&pair("r_", KEYPOINTS)).unwrap();
    assert_eq!(
        e.joint_names(),
        ["l_j1", "l_j2", "l_gripper", "r_j1", "r_j2", "r_gripper"]
    );
    let q = vec![0.0; 6];
    let base = |arm| e.arm_frames(arm, &q)[0];
    assert!((base(0).w_axis.truncate() - glam::DVec3::new(0.0, 0.25, 0.0)).length() < 1e-12);
    assert!((base(1).w_axis.truncate() - glam::DVec3::new(0.0, -0.25, 0.0)).length() < 1e-12);
    // The second mount turns its arm 0.5 rad about z.
    let x = base(1).x_axis.truncate();
    assert!(
        (x - glam::DVec3::new(0.5f64.cos(), 0.5f64.sin(), 0.0)).length() < 1e-9,
        "{x:?}"
    );
}

#[test]
fn a_tool_frame_turns_and_moves_the_arm_s_last_frame() {
    let e = load(&pair("r_", KEYPOINTS)).unwrap();
    let q = vec![0.0; 6];
    let (left, right) = (e.arm_frames(0, &q), e.arm_frames(1, &q));
    let (lt, rt) = (left.last().unwrap(), right.last().unwrap());
    // Without a tool the tip link's frame: z up the arm.
    assert!((lt.z_axis.truncate() - glam::DVec3::Z).length() < 1e-9);
    // With one: z along the tip's x, 2 cm further along the tip's z.
    let tip_x = right[right.len() - 2].x_axis.truncate();
    assert!((tip_x - glam::DVec3::new(0.5f64.cos(), 0.5f64.sin(), 0.0)).length() < 1e-9);
    assert!(
        (rt.z_axis.truncate() - tip_x).length() < 1e-9,
        "{:?}",
        rt.z_axis
    );
    assert!((rt.w_axis.z - (0.4 + 0.02)).abs() < 1e-9, "{:?}", rt.w_axis);
}

#[test]
fn keypoints_sit_anywhere_in_a_link_s_frame() {
    let e = load(&pair("r_", KEYPOINTS)).unwrap();
    let k = e.keypoints_world(&[0.0; 6]);
    // Both on l_upper: one at its origin, one 5 cm along its z.
    assert!(
        (k[1] - k[0] - glam::DVec3::new(0.0, 0.0, 0.05)).length() < 1e-12,
        "{k:?}"
    );
    let err = load(&pair(
        "r_",
        &KEYPOINTS.replace(
            "link = \"l_upper\"\noffset_m",
            "fingertip = \"l\"\noffset_m",
        ),
    ))
    .unwrap_err();
    assert!(err.contains("keypoints[1].offset_m"), "{err}");
}

#[test]
fn colliding_names_and_two_ways_of_naming_the_urdf_are_refused() {
    let err = load(&pair("l_", KEYPOINTS)).unwrap_err();
    assert!(
        err.contains("DIR/pair.toml: urdfs:") && err.contains("different `prefix`es"),
        "{err}"
    );
    let err = load(
        &pair("r_", KEYPOINTS).replace("name = \"pair\"", "name = \"pair\"\nurdf = \"arm.urdf\""),
    )
    .unwrap_err();
    assert!(err.contains("not both"), "{err}");
}

/// One `[[urdfs]]` table without a prefix is still placed at its mount
/// (it was taken as `urdf = ...`, and the mount silently dropped).
#[test]
fn one_urdf_without_a_prefix_is_placed_at_its_mount() {
    let one = |mount: &str| {
        let arm = arm("l", "")
            .replace("\"l_base\"", "\"base\"")
            .replace("\"l_tip\"", "\"tip\"");
        format!(
            r#"
name = "one"
skeleton = [["a", "b"]]
[[urdfs]]
file = "arm.urdf"
{mount}
{arm}
[[keypoints]]
name = "a"
link = "upper"
[[keypoints]]
name = "b"
link = "upper"
offset_m = [0.0, 0.0, 0.05]
{CAMERA}"#
        )
    };
    let base_z = |toml: String| {
        let e = load(&toml).unwrap();
        let q = vec![0.0; e.joint_names().len()];
        e.arm_frames(0, &q)[0].w_axis.z
    };
    assert!(base_z(one("")).abs() < 1e-12);
    let raised = base_z(one("mount = { xyz_m = [0.0, 0.0, 0.5] }"));
    assert!((raised - 0.5).abs() < 1e-12, "{raised}");
}
