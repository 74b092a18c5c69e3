//! The adapter end to end on small data: markers found where the camera model
//! projects the keypoints, the collection's files, training, the saved model.

use indicatif::ProgressBar;
use pa_adapter::collect::{project_keypoints, random_configuration, read_csv};
use pa_adapter::features::feature_names;
use pa_adapter::regressor::GbmParams;
use pa_adapter::*;
use pa_core::Adapter;
use pa_sim::collection::collect;
use pa_sim::render::{render, RenderOptions};
use pa_sim::scene::SceneState;
use rand::SeedableRng;

#[test]
fn detected_markers_sit_where_the_camera_model_projects_the_keypoints() {
    let e = pa_sim::ur3::embodiment();
    let camera = &e.named_camera("third-person").unwrap().camera;
    let ready = e.ready_joints();
    let detector = marker_detector(&e);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut errors = Vec::new();
    for _ in 0..20 {
        let q = random_configuration(&e, &ready, &mut rng);
        let scene = SceneState {
            joints: q.clone(),
            gripper_closed: vec![false; 2],
            ..Default::default()
        };
        let frame = render(&e, &scene, camera, RenderOptions { markers: true });
        let projected = project_keypoints(&e, camera, &q);
        for (d, (p, inside)) in detector.detect(&frame).iter().zip(&projected) {
            if let (Some(d), true) = (d, inside) {
                errors.push((d[0] - p[0]).hypot(d[1] - p[1]));
            }
        }
    }
    // Most markers are visible; a visible marker's centroid is where the
    // camera model projects the keypoint, unless something in front of it
    // hides part of it.
    let seen = errors.len();
    assert!(seen > 20 * 14 * 3 / 4, "only {seen} markers seen");
    errors.sort_by(f64::total_cmp);
    let median = errors[seen / 2];
    assert!(median < 0.75, "median error {median:.2} px");
    let close = errors.iter().filter(|e| **e < 3.0).count();
    assert!(
        close as f64 > 0.8 * seen as f64,
        "{close} of {seen} within 3 px"
    );
}

#[test]
fn markers_are_not_found_in_a_frame_rendered_without_them() {
    let e = pa_sim::ur3::embodiment();
    let camera = &e.named_camera("third-person").unwrap().camera;
    let scene = pa_sim::Task::PickCube.initial_scene(&e, 1);
    let frame = render(&e, &scene, camera, RenderOptions { markers: false });
    assert!(marker_detector(&e)
        .detect(&frame)
        .iter()
        .all(Option::is_none));
}

#[test]
fn collection_writes_the_csv_layout_and_training_learns_from_it() {
    let e = pa_sim::ur3::embodiment();
    let ready = e.ready_joints();
    let dir = tempfile::tempdir().unwrap();
    let options = CollectOptions {
        samples: 600,
        seed: 3,
        ..Default::default()
    };
    collect(&e, &ready, &options, dir.path(), &ProgressBar::hidden()).unwrap();
    let header = std::fs::read_to_string(dir.path().join("train.csv")).unwrap();
    let header: Vec<&str> = header.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 40 + 14);
    assert_eq!(
        header[..40],
        feature_names(&e)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>()[..]
    );
    assert_eq!(header[40], "left_shoulder_pan");
    assert_eq!(header[53], "right_gripper");
    let (x, y) = read_csv(&dir.path().join("train.csv"), &e.joint_names()).unwrap();
    let (xt, _) = read_csv(&dir.path().join("test.csv"), &e.joint_names()).unwrap();
    assert_eq!(x.len() + xt.len(), 600);
    assert_eq!(xt.len(), 120);
    assert!(y.iter().all(|r| r.len() == 14));
    // Frames and projected keypoints line up with the rows.
    assert!(dir.path().join("frames/train_00000.png").exists());
    assert!(dir
        .path()
        .join(format!("frames/test_{:05}.png", xt.len() - 1))
        .exists());
    let kp = std::fs::read_to_string(dir.path().join("test_keypoints.csv")).unwrap();
    assert_eq!(kp.lines().count(), xt.len() + 1);

    let params = GbmParams {
        max_iter: 60,
        ..Default::default()
    };
    let (model, metrics) = train(&e, "third-person", dir.path(), params).unwrap();
    assert_eq!(metrics.joints.len(), 14);
    assert!(metrics.fit_time_s > 0.0);
    // Even on 480 rows the shoulder pan is read far better than its spread.
    let pan = &metrics.joints[0];
    assert_eq!(pan.unit, "rad");
    assert!(pan.mae < 0.25, "shoulder pan MAE {}", pan.mae);
    assert_eq!(metrics.joints[6].unit, "m");

    // Saved and loaded, the model predicts the same.
    let path = dir.path().join("model.json");
    model.save(&path).unwrap();
    let back = AdapterModel::load(&path).unwrap();
    assert_eq!(back.predict(&xt[0]), model.predict(&xt[0]));

    // Applied to a video, it gives one waypoint per frame, timed by the fps.
    let adapter = KeypointAdapter::new(&e, marker_detector(&e), back).unwrap();
    let camera = &e.named_camera("third-person").unwrap().camera;
    let scene = pa_sim::Task::PickCube.initial_scene(&e, 2);
    let frame = render(&e, &scene, camera, RenderOptions::default());
    let video = pa_core::Video {
        frames: vec![frame.clone(), frame],
        fps: 16.0,
    };
    let out = adapter.video_to_trajectory(&video).unwrap();
    assert_eq!(out.trajectory.times_s, vec![0.0, 1.0 / 16.0]);
    assert_eq!(out.keypoints_px.len(), 2);
    assert_eq!(out.trajectory.joint_names, e.joint_names());
}

#[test]
fn broken_files_give_clear_errors() {
    let e = pa_sim::ur3::embodiment();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("train.csv");
    std::fs::write(&p, "a,b\n1,2\n").unwrap();
    let err = read_csv(&p, &e.joint_names()).unwrap_err().to_string();
    assert!(err.contains("last 14 columns"), "{err}");
    let mut header: Vec<String> = feature_names(&e);
    header.extend(e.joint_names());
    let mut row = vec!["1".to_string(); 54];
    row[3] = "oops".into();
    std::fs::write(&p, format!("{}\n{}\n", header.join(","), row.join(","))).unwrap();
    let err = read_csv(&p, &e.joint_names()).unwrap_err().to_string();
    assert!(
        err.contains("not a number") && err.contains("row 2"),
        "{err}"
    );
    let m = dir.path().join("model.json");
    std::fs::write(&m, "{not json").unwrap();
    assert!(AdapterModel::load(&m).is_err());
    assert!(AdapterModel::load(&dir.path().join("missing.json")).is_err());
}

#[test]
fn a_model_file_with_a_bad_tree_is_refused() {
    let e = pa_sim::ur3::embodiment();
    let ready = e.ready_joints();
    let dir = tempfile::tempdir().unwrap();
    let options = CollectOptions {
        samples: 200,
        save_frames: false,
        ..Default::default()
    };
    collect(&e, &ready, &options, dir.path(), &ProgressBar::hidden()).unwrap();
    let params = GbmParams {
        max_iter: 3,
        ..Default::default()
    };
    let (mut model, _) = train(&e, "third-person", dir.path(), params).unwrap();
    let node = model.regressor.outputs[0].trees[0]
        .nodes
        .iter_mut()
        .find(|n| n.left != 0)
        .unwrap();
    node.feature = 999;
    let path = dir.path().join("model.json");
    model.save(&path).unwrap();
    let err = AdapterModel::load(&path).unwrap_err().to_string();
    assert!(err.contains("does not exist"), "{err}");
}
