//! Live cameras against software this project did not write: a ROS 2
//! camera driver's raw and compressed topics on Eclipse Cyclone DDS
//! (`tests/peers/camera_cyclonedds.py`, written from the message
//! definitions, on the vendor's own Python binding) and, with the
//! `gstreamer` feature, GStreamer's own RTSP server and an HTTP MJPEG
//! server fed by GStreamer's encoder (`tests/peers/gst_camera_server.py`).
//! Each frame stamped, taken only when captured after the motion's end, and
//! a stream that stops or pauses a fault with the camera named.
//!
//! The peers skip where their Python packages are missing, unless
//! `PHYSICAL_AGENT_REQUIRE_CYCLONEDDS` (with OpenCV) or
//! `PHYSICAL_AGENT_REQUIRE_GSTREAMER` is set (CI sets them).

use crate::common;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use pa_robots::camera::{CameraSettings, Cameras};
use pa_robots::dds::DdsNetwork;
use pa_testkit::peer::LinePeer;

fn peers_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/peers")
}

fn now_ns() -> i64 {
    pa_robots::dds::now_ns()
}

/// A ROS 2 camera driver on Cyclone DDS publishing `/cam/image_raw` and
/// `/cam/image_raw/compressed`, with `args`.
fn ros2_camera(domain: u16, args: &[&str]) -> Option<LinePeer> {
    if !pa_testkit::python::python_can_import(
        "cyclonedds.domain, cv2",
        "PHYSICAL_AGENT_REQUIRE_CYCLONEDDS",
        "pip install cyclonedds opencv-python-headless",
    ) {
        return None;
    }
    let mut c = Command::new("python3");
    c.arg(peers_dir().join("camera_cyclonedds.py"))
        .arg(domain.to_string())
        .arg("/cam/image_raw")
        .args(args)
        .env("CYCLONEDDS_URI", common::CYCLONE_ON_LOOPBACK);
    let peer = LinePeer::start(c);
    assert_eq!(peer.ready, "ready");
    Some(peer)
}

fn camera(source: &str, view: &str) -> CameraSettings {
    CameraSettings {
        stall_timeout_s: 0.3,
        ..CameraSettings::new(source, view)
    }
}

/// Left half red, right half blue, as the peer draws it.
fn assert_red_then_blue(image: &pa_core::Image, tolerance: i32) {
    let px = |x: u32, y: u32| {
        let i = ((y * image.width + x) * 3) as usize;
        [image.rgb[i], image.rgb[i + 1], image.rgb[i + 2]]
    };
    let near = |got: [u8; 3], want: [i32; 3]| {
        got.iter()
            .zip(want)
            .all(|(g, w)| (*g as i32 - w).abs() <= tolerance)
    };
    let (w, h) = (image.width, image.height);
    assert!(
        near(px(w / 4, h / 2), [255, 0, 0]),
        "{:?}",
        px(w / 4, h / 2)
    );
    assert!(
        near(px(3 * w / 4, h / 2), [0, 0, 255]),
        "{:?}",
        px(3 * w / 4, h / 2)
    );
}

#[test]
fn a_ros2_camera_s_compressed_and_raw_topics_give_stamped_frames_captured_after_the_motion() {
    let domain = 90;
    let Some(mut peer) = ros2_camera(domain, &["--fps", "20"]) else {
        return;
    };
    let mut named = BTreeMap::new();
    named.insert(
        "front".to_string(),
        camera("ros2:/cam/image_raw/compressed", "third-person"),
    );
    named.insert(
        "overhead".to_string(),
        camera("ros2:/cam/image_raw", "egocentric"),
    );
    let network = DdsNetwork::loopback(domain);
    let mut cameras = Cameras::open(&named, Some("third-person"), &network).unwrap();
    let (image, frames) = cameras.observe().unwrap();
    assert_eq!((image.width, image.height), (320, 240));
    // JPEG is lossy; the raw topic is exact.
    assert_red_then_blue(&image, 40);
    let raw = frames.iter().find(|f| f.camera == "overhead").unwrap();
    assert_red_then_blue(&raw.image, 0);
    assert_eq!(frames[0].view, "third-person");
    for f in &frames {
        assert!(f.captured_ns <= f.arrived_ns, "{f:?}");
        assert!(f.latency_s() < 0.5, "{}", f.latency_s());
        assert_eq!(f.fresh_after_ns, None);
    }

    // After a motion, only frames captured after its end plus the settle
    // time are taken.
    std::thread::sleep(Duration::from_millis(300));
    cameras.motion_ended();
    let ended = now_ns();
    let (_, frames) = cameras.observe().unwrap();
    for f in &frames {
        let after = f.fresh_after_ns.unwrap();
        assert!(after >= ended - 5_000_000 + 100_000_000, "settle time kept");
        assert!(f.captured_ns >= after, "{} < {after}", f.captured_ns);
        let hz = f.rate_hz.unwrap();
        assert!((5.0..=40.0).contains(&hz), "{} Hz", hz);
    }
    assert_eq!(cameras.fault(), None);

    // A camera that stops publishing is a fault naming it, within its
    // stall timeout.
    peer.send("pause");
    let paused = Instant::now();
    let fault = loop {
        if let Some(f) = cameras.fault() {
            break f;
        }
        assert!(paused.elapsed() < Duration::from_secs(2), "no fault");
        std::thread::sleep(Duration::from_millis(5));
    };
    let after_s = paused.elapsed().as_secs_f64();
    assert!(
        fault.contains("camera front") || fault.contains("camera overhead"),
        "{fault}"
    );
    assert!(fault.contains("has the stream stopped"), "{fault}");
    // Its stall timeout after the last frame (which came up to a frame
    // before the pause was acknowledged), on a loaded machine too.
    assert!((0.1..0.8).contains(&after_s), "found after {after_s} s");
    cameras.motion_ended();
    let err = cameras.observe().unwrap_err().to_string();
    assert!(
        err.contains("camera front (ROS 2 /cam/image_raw/compressed (compressed))"),
        "{err}"
    );
    peer.send("resume");
}

#[test]
fn png_frames_and_a_camera_whose_clock_disagrees_are_timed_by_arrival() {
    let domain = 91;
    let Some(_peer) = ros2_camera(
        domain,
        &[
            "--format",
            "png",
            "--compressed-only",
            "--stamp-offset-s",
            "5",
        ],
    ) else {
        return;
    };
    let mut named = BTreeMap::new();
    named.insert(
        "front".to_string(),
        camera("ros2:/cam/image_raw/compressed", "third-person"),
    );
    let mut cameras =
        Cameras::open(&named, Some("third-person"), &DdsNetwork::loopback(domain)).unwrap();
    let (image, frames) = cameras.observe().unwrap();
    assert_red_then_blue(&image, 0);
    // Stamped 5 s ahead of this machine: the stamp is not believed.
    assert_eq!(frames[0].captured_ns, frames[0].arrived_ns);
}

#[test]
fn a_camera_that_never_sends_is_named_after_its_first_frame_timeout() {
    let mut named = BTreeMap::new();
    named.insert(
        "wrist".to_string(),
        CameraSettings {
            first_frame_timeout_s: 0.3,
            ..camera("ros2:/nobody/image_raw", "third-person")
        },
    );
    let mut cameras =
        Cameras::open(&named, Some("third-person"), &DdsNetwork::loopback(92)).unwrap();
    let started = Instant::now();
    let err = cameras.observe().unwrap_err().to_string();
    assert!(err.contains("camera wrist"), "{err}");
    assert!(err.contains("no frame within 0.3 s"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(1));
    // No view of the run's: refused before anything opens.
    let err = Cameras::open(&named, Some("egocentric"), &DdsNetwork::loopback(92))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("no camera stands for view \"egocentric\""),
        "{err}"
    );
}

#[cfg(feature = "gstreamer")]
mod gstreamer {
    use super::*;
    use pa_testkit::python::GST_RTSP_SERVER;

    /// GStreamer's RTSP server (or the MJPEG server), with `args`.
    fn server(args: &[&str]) -> Option<(LinePeer, String)> {
        if !pa_testkit::python::python_at_runs(
            "/usr/bin/python3",
            GST_RTSP_SERVER,
            "PHYSICAL_AGENT_REQUIRE_GSTREAMER",
            "apt install gir1.2-gst-rtsp-server-1.0 python3-gi",
        ) {
            return None;
        }
        let mut c = Command::new("/usr/bin/python3");
        c.arg(peers_dir().join("gst_camera_server.py")).args(args);
        let peer = LinePeer::start(c);
        let url = peer.ready.strip_prefix("url ").unwrap().to_string();
        Some((peer, url))
    }

    /// videotestsrc's SMPTE bars: the first white (or 75% white) and the
    /// last of the seven blue, in the upper part of the frame (levels vary
    /// with the encoder's colour range, so only the hues are checked).
    fn assert_smpte(image: &pa_core::Image) {
        let px = |x: u32, y: u32| {
            let i = ((y * image.width + x) * 3) as usize;
            [image.rgb[i], image.rgb[i + 1], image.rgb[i + 2]].map(i32::from)
        };
        let (w, h) = (image.width, image.height);
        let [r, g, b] = px(w / 14, h / 4);
        assert!(
            r > 150 && (r - g).abs() < 25 && (r - b).abs() < 25,
            "{:?}",
            [r, g, b]
        );
        let [r, g, b] = px(13 * w / 14, h / 4);
        assert!(b > 150 && r < 70 && g < 70, "{:?}", [r, g, b]);
    }

    fn wait_for_fault(cameras: &Cameras) -> (String, f64) {
        let since = Instant::now();
        loop {
            if let Some(f) = cameras.fault() {
                return (f, since.elapsed().as_secs_f64());
            }
            assert!(since.elapsed() < Duration::from_secs(3), "no fault");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn one(source: &str) -> BTreeMap<String, CameraSettings> {
        let mut named = BTreeMap::new();
        named.insert("front".to_string(), camera(source, "third-person"));
        named
    }

    #[test]
    fn an_rtsp_stream_from_gstreamer_s_server_is_stamped_fresh_and_a_pause_is_a_fault() {
        let Some((mut peer, url)) = server(&["--rtsp", "--fps", "20"]) else {
            return;
        };
        let mut cameras =
            Cameras::open(&one(&url), Some("third-person"), &DdsNetwork::default()).unwrap();
        let (image, frames) = cameras.observe().unwrap();
        assert_eq!((image.width, image.height), (320, 240));
        assert_smpte(&image);
        cameras.motion_ended();
        let ended = now_ns();
        let (_, frames2) = cameras.observe().unwrap();
        assert!(frames2[0].captured_ns >= ended + 90_000_000);
        assert!(frames2[0].captured_ns <= frames2[0].arrived_ns);
        assert!(frames2[0].captured_ns > frames[0].captured_ns);
        let hz = frames2[0].rate_hz.unwrap();
        assert!((5.0..=40.0).contains(&hz), "{hz} Hz");
        // The stream pauses with its session up: a fault within the stall
        // timeout, naming the camera and its URL.
        peer.send("pause");
        let (fault, after_s) = wait_for_fault(&cameras);
        assert!(fault.contains(&format!("camera front ({url})")), "{fault}");
        assert!(after_s < 0.8, "{after_s} s");
        // The server goes: still a fault, and an observation says so at once.
        peer.send("stop");
        cameras.motion_ended();
        let started = Instant::now();
        assert!(cameras
            .observe()
            .unwrap_err()
            .to_string()
            .contains("camera front"));
        assert!(started.elapsed() < Duration::from_millis(500));
    }

    #[test]
    fn an_http_mjpeg_stream_that_ends_is_a_fault_naming_the_camera() {
        let Some((mut peer, url)) = server(&["--mjpeg", "--fps", "20"]) else {
            return;
        };
        let mut cameras =
            Cameras::open(&one(&url), Some("third-person"), &DdsNetwork::default()).unwrap();
        let (image, frames) = cameras.observe().unwrap();
        assert_eq!((image.width, image.height), (320, 240));
        assert_smpte(&image);
        assert!(frames[0].latency_s() < 0.5);
        peer.send("stop");
        let (fault, after_s) = wait_for_fault(&cameras);
        assert!(fault.contains(&format!("camera front ({url})")), "{fault}");
        assert!(after_s < 0.8, "{after_s} s");
    }

    #[test]
    fn a_pipeline_of_the_user_s_runs_and_a_missing_v4l2_device_is_named() {
        let mut cameras = Cameras::open(
            &one("gst:videotestsrc is-live=true pattern=smpte ! video/x-raw,width=160,height=120,framerate=30/1"),
            Some("third-person"),
            &DdsNetwork::default(),
        )
        .unwrap();
        let (image, _) = cameras.observe().unwrap();
        assert_eq!((image.width, image.height), (160, 120));
        assert_smpte(&image);
        // No virtual V4L2 device can be made here (no kernel module): the
        // V4L2 pipeline is built and started, and its error names the
        // device.
        let err = Cameras::open(
            &one("/dev/video97"),
            Some("third-person"),
            &DdsNetwork::default(),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains("camera front (/dev/video97)"), "{err}");
        assert!(err.contains("/dev/video97"), "{err}");
    }
}
