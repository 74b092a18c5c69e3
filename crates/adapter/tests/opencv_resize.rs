//! The letterbox's resize against OpenCV's own (`cv2.resize`, INTER_LINEAR,
//! which Ultralytics' letterbox calls): frames scaled down and up by the
//! factors cameras and pose models meet, compared to the bit by
//! `tests/peers/opencv_resize.py` (PyPI `opencv-python-headless`; CI
//! installs it and sets PHYSICAL_AGENT_REQUIRE_OPENCV).

use std::path::Path;
use std::process::Command;

use pa_adapter::pose::resize::resize_linear;
use pa_core::Image;

/// A frame with edges, gradients and noise, the same on every run.
fn frame(width: u32, height: u32, seed: u64) -> Image {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut rgb = Vec::with_capacity((width * height * 3) as usize);
    for y in 0..height {
        for x in 0..width {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = (state >> 56) as u32;
            let edge = if (x / 17 + y / 13) % 2 == 0 { 200 } else { 30 };
            rgb.push(((x * 255 / width.max(1)) as u8).wrapping_add((noise % 7) as u8));
            rgb.push(edge as u8);
            rgb.push(noise as u8);
        }
    }
    Image { width, height, rgb }
}

fn save(image: &Image, path: &Path) {
    image::save_buffer(
        path,
        &image.rgb,
        image.width,
        image.height,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
}

#[test]
fn the_resize_is_opencv_s_to_the_bit() {
    if !pa_testkit::python::python_can_import(
        "cv2, numpy",
        "PHYSICAL_AGENT_REQUIRE_OPENCV",
        "pip install opencv-python-headless",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ((1152, 1152), (384, 384)),
        ((1280, 720), (384, 216)),
        ((1280, 720), (640, 360)),
        ((1024, 768), (384, 288)),
        ((1920, 1080), (640, 360)),
        ((640, 480), (384, 288)),
        ((384, 384), (640, 640)),
        ((300, 200), (640, 427)),
        ((101, 53), (37, 19)),
        ((768, 768), (384, 384)),
    ];
    let mut listed = Vec::new();
    for (i, (from, to)) in cases.iter().enumerate() {
        let src = frame(from.0, from.1, i as u64);
        let out = resize_linear(&src, to.0, to.1);
        assert_eq!((out.width, out.height), *to);
        let (s, r) = (format!("source{i}.png"), format!("resized{i}.png"));
        save(&src, &dir.path().join(&s));
        save(&out, &dir.path().join(&r));
        listed.push(serde_json::json!({"source": s, "resized": r, "width": to.0, "height": to.1}));
    }
    std::fs::write(
        dir.path().join("cases.json"),
        serde_json::to_string(&listed).unwrap(),
    )
    .unwrap();
    let peer = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/opencv_resize.py");
    let out = Command::new("python3")
        .arg(peer)
        .arg(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    eprintln!("{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "OpenCV resizes differently:\n{text}");
    assert_eq!(
        text.lines()
            .filter(|l| l.contains("0 values differ"))
            .count(),
        cases.len()
    );
}
