//! Loading errors name the file, the field and what was expected.

use std::path::Path;

const URDF: &str = r#"<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/><link name="upper"/><link name="tip"/><link name="finger"/>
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
  <joint name="slide" type="prismatic">
    <parent link="tip"/><child link="finger"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.1"/>
  </joint>
</robot>
"#;

const GOOD: &str = r#"
name = "two-link"
urdf = "robot.urdf"
skeleton = [["a", "b"]]

[[arms]]
name = "only"
base_link = "base"
tip_link = "tip"
ready_rad = [0.0, 0.5]
collection_half_range_rad = [0.5, 0.5]
acceleration_rad_s2 = 5.0
[arms.gripper]
joint = "only_gripper"
max_opening_m = 0.08
finger_length_m = 0.08
tcp_offset_m = 0.06
finger_thickness_m = 0.01
finger_width_m = 0.02
speed_m_per_s = 0.2

[[keypoints]]
name = "a"
link = "upper"
[[keypoints]]
name = "b"
fingertip = "only"

[[cameras]]
view = "third-person"
width_px = 64
height_px = 48
horizontal_fov_deg = 60
eye_m = [1.0, 0.0, 0.5]
target_m = [0.0, 0.0, 0.2]
"#;

/// Loads `toml` beside the test URDF; the error message, or "ok".
fn load(toml: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("robot.urdf"), URDF).unwrap();
    let file = dir.path().join("robot.toml");
    std::fs::write(&file, toml).unwrap();
    match pa_embodiment::load(&file) {
        Ok(_) => "ok".into(),
        Err(e) => e
            .to_string()
            .replace(&dir.path().display().to_string(), "DIR"),
    }
}

#[test]
fn a_good_file_loads_through_find_by_path() {
    assert_eq!(load(GOOD), "ok");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("robot.urdf"), URDF).unwrap();
    std::fs::write(dir.path().join("robot.toml"), GOOD).unwrap();
    let e = pa_embodiment::find(dir.path().join("robot.toml").to_str().unwrap()).unwrap();
    assert_eq!(e.name, "two-link");
    assert_eq!(e.joint_names(), ["j1", "j2", "only_gripper"]);
    // Limits come from the URDF, the acceleration from the file.
    let l = e.joint_limits();
    assert_eq!(
        (l[1].lower, l[1].upper, l[1].velocity, l[1].acceleration),
        (-2.0, 2.0, 2.0, 5.0)
    );
    assert_eq!(e.feature_count(), 2 * 2 + 1);
}

#[test]
fn a_wrong_count_names_the_field_and_the_joints() {
    let msg = load(&GOOD.replace("ready_rad = [0.0, 0.5]", "ready_rad = [0.0]"));
    assert_eq!(
        msg,
        "DIR/robot.toml: arms[0].ready_rad: expected 2 values, one per joint from \"base\" to \"tip\" (j1, j2), found 1"
    );
}

#[test]
fn each_mistake_gets_its_own_message() {
    let cases = [
        (
            GOOD.replace("urdf = \"robot.urdf\"\n", ""),
            "urdf: missing: write urdf = \"robot.urdf\"",
        ),
        (
            GOOD.replace(
                "acceleration_rad_s2 = 5.0",
                "acceleration_rad_s2 = 5.0\naccel = 1",
            ),
            "unknown field `accel`",
        ),
        (
            GOOD.replace("urdf = \"robot.urdf\"", "urdf = \"missing.urdf\""),
            "DIR/robot.toml: urdf: cannot read DIR/missing.urdf: No such file",
        ),
        (
            GOOD.replace("link = \"upper\"", "link = \"elbow\""),
            "keypoints[0].link: \"elbow\" is not a frame of an arm chain",
        ),
        (
            GOOD.replace("tip_link = \"tip\"", "tip_link = \"finger\""),
            "arms[0].tip_link: joint \"slide\" between \"base\" and \"finger\" is Prismatic",
        ),
        (
            GOOD.replace("tip_link = \"tip\"", "tip_link = \"hand\""),
            "the URDF has no link \"hand\" (links: base, finger, tip, upper)",
        ),
        (
            GOOD.replace("ready_rad = [0.0, 0.5]", "ready_rad = [0.0, 2.5]"),
            "arms[0].ready_rad: j2 = 2.5 lies outside its limits [-2, 2]",
        ),
        (
            GOOD.replace("[[\"a\", \"b\"]]", "[[\"a\", \"c\"]]"),
            "skeleton[0]: no keypoint named \"c\"",
        ),
        (
            GOOD.replace("fingertip = \"only\"", "fingertip = \"left\""),
            "keypoints[1].fingertip: no arm named \"left\"",
        ),
        (
            GOOD.replace("max_opening_m = 0.08", "max_opening_m = 0.0"),
            "arms[0].gripper.max_opening_m: must be above 0",
        ),
        (
            GOOD.replace("fingertip = \"only\"", "fingertip = \"only\"\nfinger = 3"),
            "keypoints[1].finger: a parallel gripper has fingers 1 and 2, not 3",
        ),
    ];
    for (toml, expected) in cases {
        let msg = load(&toml);
        assert!(msg.contains(expected), "expected {expected:?} in {msg:?}");
        assert!(msg.starts_with("DIR/"), "the file is named: {msg}");
    }
}

#[test]
fn a_broken_urdf_is_reported_against_the_urdf() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("robot.urdf"), "<robot name=\"x\"><link").unwrap();
    let file = dir.path().join("robot.toml");
    std::fs::write(&file, GOOD).unwrap();
    let msg = pa_embodiment::load(&file).unwrap_err().to_string();
    assert!(
        msg.starts_with(&dir.path().join("robot.urdf").display().to_string())
            && msg.contains("is the file complete?"),
        "{msg}"
    );
}

#[test]
fn unknown_names_list_the_shipped_ones() {
    let msg = pa_embodiment::find("ur5").unwrap_err().to_string();
    assert!(msg.contains("ur3-bimanual, g1, gr1"), "{msg}");
    // A path that is not there says so, once, rather than "unknown embodiment".
    let msg = pa_embodiment::find(Path::new("nope.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert_eq!(
        msg,
        "nope.toml: cannot read it: No such file or directory (os error 2)"
    );
}

#[test]
fn limits_the_urdf_lacks_come_from_the_file() {
    // A vendor's continuous joint with no <limit> at all.
    let urdf = URDF.replace(
        r#"<joint name="j1" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>"#,
        r#"<joint name="j1" type="continuous">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>"#,
    );
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("robot.urdf"), urdf).unwrap();
    let file = dir.path().join("robot.toml");
    std::fs::write(&file, GOOD).unwrap();
    let err = pa_embodiment::load(&file).unwrap_err().to_string();
    assert!(
        err.contains("robot.toml: arms[0].limits.j1")
            && err.contains("velocity 0 rad/s")
            && err.contains("[arms.limits.j1] velocity_rad_s = 3.0"),
        "{err}"
    );
    // The file supplies the velocity; a continuous joint turns a full turn either way.
    std::fs::write(
        &file,
        GOOD.replace(
            "acceleration_rad_s2 = 5.0\n",
            "acceleration_rad_s2 = 5.0\n[arms.limits.j1]\nvelocity_rad_s = 1.5\n",
        ),
    )
    .unwrap();
    let e = pa_embodiment::load(&file).unwrap();
    let l = e.joint_limits()[0];
    assert_eq!(
        (l.lower, l.upper, l.velocity),
        (-std::f64::consts::TAU, std::f64::consts::TAU, 1.5)
    );
}
