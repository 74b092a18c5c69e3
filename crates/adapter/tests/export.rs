//! A collection exported as an Ultralytics YOLO-Pose dataset passes a check
//! of the format: label lines, normalisation, kpt_shape and flip_idx.

use std::path::Path;

use indicatif::ProgressBar;
use pa_adapter::evaluate::read_keypoints_csv;
use pa_adapter::export::export_ultralytics;
use pa_adapter::CollectOptions;
use pa_sim::collection::collect;

/// The numbers of one label line, checked against the format.
fn check_line(line: &str, k: usize) -> Vec<f64> {
    let fields: Vec<f64> = line.split(' ').map(|f| f.parse().unwrap()).collect();
    assert_eq!(
        fields.len(),
        5 + 3 * k,
        "class, box, then x y v per keypoint"
    );
    assert_eq!(fields[0], 0.0, "one class, the robot");
    let (cx, cy, w, h) = (fields[1], fields[2], fields[3], fields[4]);
    for v in [cx, cy, w, h] {
        assert!((0.0..=1.0).contains(&v), "{line}");
    }
    assert!(w > 0.0 && h > 0.0);
    for i in 0..k {
        let (x, y, v) = (fields[5 + 3 * i], fields[6 + 3 * i], fields[7 + 3 * i]);
        assert!([0.0, 1.0, 2.0].contains(&v), "visibility {v}");
        if v == 0.0 {
            assert_eq!((x, y), (0.0, 0.0), "an unlabelled keypoint has no position");
        } else {
            // Labelled keypoints lie in the image and in the box.
            assert!((0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y));
            assert!((x - cx).abs() <= w / 2.0 + 1e-6 && (y - cy).abs() <= h / 2.0 + 1e-6);
        }
    }
    fields
}

/// A simulator collection from the ready pose.
fn collect_from_ready(e: &pa_core::Embodiment, options: &CollectOptions, data: &Path) {
    collect(e, &e.ready_joints(), options, data, &ProgressBar::hidden()).unwrap();
}

fn yaml_list(yaml: &str, key: &str) -> Vec<usize> {
    let line = yaml.lines().find(|l| l.starts_with(key)).unwrap();
    let inner = line.split('[').nth(1).unwrap().trim_end_matches(']');
    inner
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect()
}

fn files(dir: &Path, ext: &str) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .filter(|f| f.as_ref().unwrap().path().extension().unwrap() == ext)
        .count()
}

#[test]
fn an_exported_collection_is_a_valid_ultralytics_pose_dataset() {
    let e = pa_sim::ur3::embodiment();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("collection");
    let options = CollectOptions {
        samples: 30,
        seed: 4,
        ..Default::default()
    };
    collect_from_ready(&e, &options, &data);
    let out = dir.path().join("yolo");
    let summary = export_ultralytics(&e, &data, &out).unwrap();
    assert_eq!(summary.train_images + summary.val_images, 30);

    let k = e.keypoints.len();
    let mut labelled = 0;
    let mut hidden = 0;
    for (split, dest, count) in [
        ("train", "train", summary.train_images),
        ("test", "val", summary.val_images),
    ] {
        assert_eq!(files(&out.join("images").join(dest), "png"), count);
        assert_eq!(files(&out.join("labels").join(dest), "txt"), count);
        let truth = read_keypoints_csv(&data.join(format!("{split}_keypoints.csv")), k).unwrap();
        for (i, row) in truth.iter().enumerate() {
            let stem = format!("{split}_{i:05}");
            let text =
                std::fs::read_to_string(out.join("labels").join(dest).join(format!("{stem}.txt")))
                    .unwrap();
            let (w, h) =
                image::image_dimensions(out.join("images").join(dest).join(format!("{stem}.png")))
                    .unwrap();
            for line in text.lines() {
                let f = check_line(line, k);
                labelled += 1;
                // The positions are the projected keypoints, normalised.
                for (j, (p, in_image)) in row.iter().enumerate() {
                    let v = f[7 + 3 * j];
                    assert_eq!(v > 0.0, *in_image);
                    hidden += (v == 1.0) as usize;
                    if *in_image {
                        assert!((f[5 + 3 * j] * w as f64 - p[0]).abs() < 1e-3);
                        assert!((f[6 + 3 * j] * h as f64 - p[1]).abs() < 1e-3);
                    }
                }
            }
        }
    }
    assert_eq!(labelled + summary.background_images, 30);
    assert!(labelled > 20, "most frames show the robot");
    // Objects hide markers in some collected frames: those keypoints are
    // labelled as occluded, not dropped.
    assert!(hidden > 0, "no occluded keypoint in 30 frames");

    let yaml = std::fs::read_to_string(&summary.data_yaml).unwrap();
    assert!(yaml.contains(&format!(
        "path: {}",
        std::path::absolute(&out).unwrap().display()
    )));
    assert!(yaml.contains("train: images/train") && yaml.contains("val: images/val"));
    assert_eq!(yaml_list(&yaml, "kpt_shape"), [k, 3]);
    let flip = yaml_list(&yaml, "flip_idx");
    assert_eq!(flip.len(), k);
    for (i, &j) in flip.iter().enumerate() {
        assert_eq!(flip[j], i, "flipping twice is the identity");
        let (a, b) = (&e.keypoints[i].name, &e.keypoints[j].name);
        assert_eq!(
            a.replace("left", "right"),
            b.replace("left", "right"),
            "{a} <-> {b}"
        );
        assert_ne!(
            a, b,
            "every UR3 keypoint has a mirror image on the other arm"
        );
    }
    assert!(yaml.contains("0: robot"));
    assert!(
        summary.train_command.contains("epochs=150")
            && summary.train_command.contains("imgsz=1280")
    );
    assert!(summary
        .train_command
        .contains(&summary.data_yaml.display().to_string()));
}

#[test]
fn exporting_needs_the_frames() {
    let e = pa_sim::ur3::embodiment();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("collection");
    let options = CollectOptions {
        samples: 4,
        save_frames: false,
        ..Default::default()
    };
    collect_from_ready(&e, &options, &data);
    let err = export_ultralytics(&e, &data, &dir.path().join("yolo")).unwrap_err();
    assert!(err.to_string().contains("collect with frames"), "{err}");
}

/// The visibility of every keypoint in an exported label file, per image stem.
fn label_visibility(labels: &Path, k: usize) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(labels)
        .unwrap()
        .map(|f| f.unwrap().path())
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            let v = match text.lines().next() {
                Some(line) => (0..k)
                    .map(|i| check_line(line, k)[7 + 3 * i] as u8)
                    .collect(),
                None => vec![0; k],
            };
            (p.file_stem().unwrap().to_string_lossy().into_owned(), v)
        })
        .collect();
    out.sort();
    out
}

#[test]
fn visibility_says_what_the_frame_shows_with_or_without_markers() {
    let e = pa_sim::ur3::embodiment();
    let k = e.keypoints.len();
    let dir = tempfile::tempdir().unwrap();
    let mut exported = Vec::new();
    for markers in [true, false] {
        let data = dir.path().join(format!("collection-{markers}"));
        let options = CollectOptions {
            samples: 40,
            seed: 11,
            markers,
            ..Default::default()
        };
        collect_from_ready(&e, &options, &data);
        let out = dir.path().join(format!("yolo-{markers}"));
        export_ultralytics(&e, &data, &out).unwrap();
        let labels = label_visibility(&out.join("labels/train"), k);
        if markers {
            // The marker detector, run on the frames themselves, finds
            // exactly the keypoints labelled seen (2), and none labelled
            // hidden (1), whatever their parents in the skeleton are.
            let detector = pa_adapter::collect::marker_detector(&e);
            let (mut seen, mut hidden) = (0, 0);
            for (stem, v) in &labels {
                let frame = image::open(out.join("images/train").join(format!("{stem}.png")))
                    .unwrap()
                    .to_rgb8();
                let frame = pa_core::Image {
                    width: frame.width(),
                    height: frame.height(),
                    rgb: frame.into_raw(),
                };
                let found = pa_adapter::KeypointDetector::detect(&detector, &frame).unwrap();
                for (j, level) in v.iter().enumerate() {
                    match level {
                        2 => assert!(found[j].is_some(), "{stem} keypoint {j} labelled seen"),
                        1 => assert!(found[j].is_none(), "{stem} keypoint {j} labelled hidden"),
                        _ => {}
                    }
                    seen += (*level == 2) as usize;
                    hidden += (*level == 1) as usize;
                }
            }
            assert!(seen > 100 && hidden > 0, "{seen} seen, {hidden} hidden");
        }
        exported.push(labels);
    }
    // Drawn without markers, the same configurations get the same labels.
    assert_eq!(exported[0], exported[1]);
}
