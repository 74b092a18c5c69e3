//! The keypoint network learns where things are from frames and labels
//! alone, says what is out of view, and comes back from its files the same.
#![cfg(feature = "keypoint-net")]

use std::path::Path;

use indicatif::ProgressBar;
use pa_adapter::keypoint_net::{
    train_keypoint_net, KeypointNetDetector, KeypointNetTraining, DESCRIPTION_FILE, WEIGHTS_FILE,
};
use pa_adapter::KeypointDetector;
use pa_core::Image;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIDE_PX: u32 = 32;

/// A collection of `count` frames per split: keypoint "a" a white square
/// anywhere, "b" a grey one, in view three times in four. Returns the
/// held-out frames with their truth.
fn synthetic_collection(dir: &Path, count: usize) -> Vec<(Image, [Option<[f64; 2]>; 2])> {
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut held_out = Vec::new();
    for split in ["train", "test"] {
        let mut csv = String::from("a_u,a_v,a_visible,b_u,b_v,b_visible\n");
        for k in 0..count {
            let mut img = Image::filled(SIDE_PX, SIDE_PX, [38, 42, 50]);
            let mut truth = [None, None];
            for (j, colour) in [[250u8, 250, 250], [150, 150, 150]].iter().enumerate() {
                if j == 1 && rng.random_bool(0.25) {
                    csv.push_str(",,,0");
                    continue;
                }
                let (x0, y0) = (
                    rng.random_range(4..SIDE_PX - 9),
                    rng.random_range(4..SIDE_PX - 9),
                );
                for y in y0..y0 + 4 {
                    for x in x0..x0 + 4 {
                        img.put_pixel(x as i64, y as i64, *colour);
                    }
                }
                // The square's middle, with pixel centres at +0.5.
                let p = [x0 as f64 + 2.0, y0 as f64 + 2.0];
                truth[j] = Some(p);
                csv.push_str(&format!(
                    "{}{},{},1",
                    if j == 0 { "" } else { "," },
                    p[0],
                    p[1]
                ));
            }
            csv.push('\n');
            image::save_buffer(
                dir.join("frames").join(format!("{split}_{k:05}.png")),
                &img.rgb,
                SIDE_PX,
                SIDE_PX,
                image::ExtendedColorType::Rgb8,
            )
            .unwrap();
            if split == "test" {
                held_out.push((img, truth));
            }
        }
        std::fs::write(dir.join(format!("{split}_keypoints.csv")), csv).unwrap();
    }
    held_out
}

fn two_keypoint_embodiment() -> pa_core::Embodiment {
    let mut e = pa_sim::ur3::embodiment();
    e.keypoints.truncate(2);
    e.keypoints[0].name = "a".into();
    e.keypoints[1].name = "b".into();
    e
}

fn settings() -> KeypointNetTraining {
    KeypointNetTraining {
        max_train_frames: 400,
        max_test_frames: 100,
        epochs: 10,
        batch: 8,
        learning_rate: 3e-3,
        input_px: 32,
        widths: [8, 16, 16],
        seed: 3,
    }
}

#[test]
fn the_network_learns_positions_and_presence_and_reloads_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("collection");
    let held_out = synthetic_collection(&data, 400);
    let e = two_keypoint_embodiment();
    let out = dir.path().join("net");
    let d = train_keypoint_net(
        &e,
        "third-person",
        &data,
        &settings(),
        &out,
        &ProgressBar::hidden(),
    )
    .unwrap();
    assert!(out.join(DESCRIPTION_FILE).exists() && out.join(WEIGHTS_FILE).exists());
    let losses = &d.training.epoch_losses;
    assert!(
        losses.last().unwrap() < &(0.7 * losses[0]),
        "the loss falls: {losses:?}"
    );
    // An untrained network would be off by about a third of the frame.
    assert!(
        d.training.test_mean_px < 1.0,
        "held-out error {:.2} px",
        d.training.test_mean_px
    );
    assert!(d.training.test_detected_fraction > 0.95);

    let net = KeypointNetDetector::load(&out).unwrap();
    assert_eq!(net.description(), &d);
    let (mut wrong_presence, mut error_px, mut found) = (0, 0.0, 0);
    for (frame, truth) in &held_out[..100] {
        let k = net.detect(frame).unwrap();
        for j in 0..2 {
            match (k[j], truth[j]) {
                (Some(p), Some(t)) => {
                    error_px += ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2)).sqrt();
                    found += 1;
                }
                (None, None) => {}
                _ => wrong_presence += 1,
            }
        }
    }
    assert!(
        wrong_presence <= 5,
        "{wrong_presence} of 200 wrongly present or missing"
    );
    // The reloaded network finds what the trained one did.
    let mean = error_px / found as f64;
    assert!(
        (mean - d.training.test_mean_px).abs() < 1e-3,
        "{mean} against {}",
        d.training.test_mean_px
    );
    // The same seed trains the same network.
    let again = dir.path().join("again");
    let d2 = train_keypoint_net(
        &e,
        "third-person",
        &data,
        &settings(),
        &again,
        &ProgressBar::hidden(),
    )
    .unwrap();
    assert_eq!(d2.training.epoch_losses, d.training.epoch_losses);
}

#[test]
fn broken_files_and_settings_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let e = two_keypoint_embodiment();
    let missing = KeypointNetDetector::load(dir.path())
        .err()
        .unwrap()
        .to_string();
    assert!(
        missing.contains(DESCRIPTION_FILE) && missing.contains("train-detector"),
        "{missing}"
    );

    let data = dir.path().join("collection");
    synthetic_collection(&data, 8);
    let bad = KeypointNetTraining {
        input_px: 60,
        ..settings()
    };
    let err = train_keypoint_net(
        &e,
        "third-person",
        &data,
        &bad,
        dir.path(),
        &ProgressBar::hidden(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("multiple of 8"), "{err}");

    // A frame the labels promise but the folder lacks.
    std::fs::remove_file(data.join("frames/train_00003.png")).unwrap();
    let err = train_keypoint_net(
        &e,
        "third-person",
        &data,
        &settings(),
        dir.path(),
        &ProgressBar::hidden(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("train_00003.png"), "{err}");

    // Weights that are not a network's.
    let out = dir.path().join("net");
    synthetic_collection(&data, 8);
    train_keypoint_net(
        &e,
        "third-person",
        &data,
        &KeypointNetTraining {
            epochs: 1,
            ..settings()
        },
        &out,
        &ProgressBar::hidden(),
    )
    .unwrap();
    std::fs::write(out.join(WEIGHTS_FILE), b"not safetensors").unwrap();
    let err = KeypointNetDetector::load(&out).err().unwrap().to_string();
    assert!(err.contains(WEIGHTS_FILE), "{err}");
}
