//! A camera as a robot's settings file names it (`[cameras.NAME]`): where
//! its frames come from, the embodiment view it stands for, and how fresh
//! and how steady its frames must be.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// One camera of the robot (`[cameras.NAME]` in its settings file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSettings {
    /// Where frames come from: `rtsp://…`, `http://…` (MJPEG),
    /// `/dev/videoN` (V4L2), `gst:PIPELINE`, `ros2:TOPIC`
    /// (`sensor_msgs/Image`; `CompressedImage` on a topic ending
    /// `/compressed`), or a PNG file or folder.
    pub source: String,
    /// The embodiment file's camera view this camera stands for.
    pub view: String,
    /// How long after a motion ends a frame must have been captured, for
    /// the arm to be still in it, seconds.
    #[serde(default = "default_settle")]
    pub settle_s: f64,
    /// Longest gap between frames before the camera is a fault, seconds.
    #[serde(default = "default_stall")]
    pub stall_timeout_s: f64,
    /// Longest wait for the first frame (a stream's negotiation), seconds.
    #[serde(default = "default_first_frame")]
    pub first_frame_timeout_s: f64,
    /// The DDS domain of a `ros2:` source, where it differs from the
    /// driver's (`ROS_DOMAIN_ID`, else 0, for drivers without one).
    #[serde(default)]
    pub domain_id: Option<u16>,
}

fn default_settle() -> f64 {
    0.1
}
fn default_stall() -> f64 {
    0.5
}
fn default_first_frame() -> f64 {
    10.0
}

impl CameraSettings {
    /// A camera at `source` standing for `view`, with the default timings.
    pub fn new(source: &str, view: &str) -> Self {
        Self {
            source: source.into(),
            view: view.into(),
            settle_s: default_settle(),
            stall_timeout_s: default_stall(),
            first_frame_timeout_s: default_first_frame(),
            domain_id: None,
        }
    }

    /// What is wrong with these settings, if anything.
    pub fn problem(&self) -> Option<String> {
        if let Err(why) = CameraSource::parse(&self.source) {
            return Some(why);
        }
        if !(self.settle_s.is_finite() && (0.0..=5.0).contains(&self.settle_s)) {
            return Some("settle_s must be from 0 to 5 s".into());
        }
        if !(self.stall_timeout_s.is_finite() && self.stall_timeout_s > 0.0) {
            return Some("stall_timeout_s must be above 0 s".into());
        }
        if !(self.first_frame_timeout_s.is_finite() && self.first_frame_timeout_s > 0.0) {
            return Some("first_frame_timeout_s must be above 0 s".into());
        }
        None
    }
}

/// Where a camera's frames come from.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraSource {
    /// A PNG file, or a folder of PNGs taken in name order (offline runs).
    Files(PathBuf),
    /// A USB/UVC camera through V4L2 (a RealSense's colour stream is one).
    V4l2(String),
    /// An RTSP stream.
    Rtsp(String),
    /// An HTTP MJPEG stream (`multipart/x-mixed-replace`).
    Mjpeg(String),
    /// A GStreamer pipeline producing video (decoded and converted here).
    Pipeline(String),
    /// A ROS 2 `sensor_msgs/Image` topic.
    Ros2Image(String),
    /// A ROS 2 `sensor_msgs/CompressedImage` topic (`image_transport`'s
    /// `<image>/compressed`).
    Ros2Compressed(String),
}

impl CameraSource {
    /// Reads a source as a settings file writes it.
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        if s.is_empty() {
            return Err("source is empty".into());
        }
        let url_ok = |u: &str| {
            if u.contains('"') || u.chars().any(char::is_whitespace) {
                Err(format!("{u}: a URL holds no spaces or quotes"))
            } else {
                Ok(u.to_string())
            }
        };
        Ok(if s.starts_with("rtsp://") || s.starts_with("rtsps://") {
            Self::Rtsp(url_ok(s)?)
        } else if s.starts_with("http://") || s.starts_with("https://") {
            Self::Mjpeg(url_ok(s)?)
        } else if let Some(p) = s.strip_prefix("gst:") {
            if p.trim().is_empty() {
                return Err("gst: needs a pipeline".into());
            }
            Self::Pipeline(p.trim().to_string())
        } else if let Some(topic) = s.strip_prefix("ros2:") {
            let topic = topic.trim();
            if !topic.starts_with('/') {
                return Err(format!("ros2:{topic}: a topic starts with /"));
            }
            if topic.ends_with("/compressed") {
                Self::Ros2Compressed(topic.into())
            } else {
                Self::Ros2Image(topic.into())
            }
        } else if let Some(dev) = s.strip_prefix("v4l2:") {
            Self::V4l2(url_ok(dev)?)
        } else if s.starts_with("/dev/video") {
            Self::V4l2(url_ok(s)?)
        } else if s.contains("://") {
            return Err(format!(
                "{s}: not a camera source (rtsp://, http://, /dev/videoN, gst:, ros2: or a PNG file or folder)"
            ));
        } else {
            Self::Files(PathBuf::from(s))
        })
    }

    /// Whether frames come live, each stamped when captured (not read off
    /// a file on demand).
    pub fn is_live(&self) -> bool {
        !matches!(self, Self::Files(_))
    }

    /// Whether GStreamer captures and decodes it.
    pub fn needs_gstreamer(&self) -> bool {
        matches!(
            self,
            Self::V4l2(_) | Self::Rtsp(_) | Self::Mjpeg(_) | Self::Pipeline(_)
        )
    }

    /// The GStreamer pipeline that captures it, ending in an `appsink`
    /// named `pa_sink` that hands over RGB frames; `None` for a source
    /// GStreamer does not read.
    pub fn pipeline(&self) -> Option<String> {
        let head = match self {
            Self::V4l2(dev) => format!("v4l2src device=\"{dev}\" ! decodebin"),
            Self::Rtsp(url) => format!("rtspsrc location=\"{url}\" latency=0 ! decodebin"),
            Self::Mjpeg(url) => format!(
                "souphttpsrc location=\"{url}\" is-live=true do-timestamp=true ! multipartdemux ! jpegdec"
            ),
            Self::Pipeline(p) => p.clone(),
            Self::Files(_) | Self::Ros2Image(_) | Self::Ros2Compressed(_) => return None,
        };
        Some(format!(
            "{head} ! videoconvert ! video/x-raw,format=RGB ! appsink name=pa_sink sync=false max-buffers=1 drop=true"
        ))
    }

    /// The source, for messages.
    pub fn describe(&self) -> String {
        match self {
            Self::Files(p) => p.display().to_string(),
            Self::V4l2(d) => format!("V4L2 {d}"),
            Self::Rtsp(u) | Self::Mjpeg(u) => u.clone(),
            Self::Pipeline(p) => format!("gst:{p}"),
            Self::Ros2Image(t) => format!("ROS 2 {t}"),
            Self::Ros2Compressed(t) => format!("ROS 2 {t} (compressed)"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_are_read_by_their_scheme() {
        use CameraSource as S;
        assert_eq!(
            S::parse("rtsp://10.0.0.5:8554/cam"),
            Ok(S::Rtsp("rtsp://10.0.0.5:8554/cam".into()))
        );
        assert_eq!(
            S::parse("http://cam.local/mjpg"),
            Ok(S::Mjpeg("http://cam.local/mjpg".into()))
        );
        assert_eq!(S::parse("/dev/video4"), Ok(S::V4l2("/dev/video4".into())));
        assert_eq!(
            S::parse("ros2:/camera/color/image_raw"),
            Ok(S::Ros2Image("/camera/color/image_raw".into()))
        );
        assert_eq!(
            S::parse("ros2: /camera/color/image_raw/compressed"),
            Ok(S::Ros2Compressed(
                "/camera/color/image_raw/compressed".into()
            ))
        );
        assert_eq!(
            S::parse("gst: videotestsrc is-live=true"),
            Ok(S::Pipeline("videotestsrc is-live=true".into()))
        );
        assert_eq!(S::parse("frames/"), Ok(S::Files("frames/".into())));
        assert!(S::parse("ftp://x")
            .unwrap_err()
            .contains("not a camera source"));
        assert!(S::parse("ros2:camera")
            .unwrap_err()
            .contains("starts with /"));
        assert!(S::parse("rtsp://a b").unwrap_err().contains("no spaces"));
        assert!(S::parse("").is_err());
    }

    #[test]
    fn every_gstreamer_source_ends_in_the_rgb_sink() {
        for s in [
            "rtsp://h/c",
            "http://h/c",
            "/dev/video0",
            "gst:videotestsrc",
        ] {
            let p = CameraSource::parse(s).unwrap().pipeline().unwrap();
            assert!(p.ends_with("appsink name=pa_sink sync=false max-buffers=1 drop=true"));
            assert!(p.contains("video/x-raw,format=RGB"));
        }
        assert_eq!(CameraSource::parse("ros2:/i").unwrap().pipeline(), None);
    }

    #[test]
    fn bad_timings_are_named() {
        let mut c = CameraSettings::new("rtsp://h/c", "front");
        assert_eq!(c.problem(), None);
        c.stall_timeout_s = 0.0;
        assert!(c.problem().unwrap().contains("stall_timeout_s"));
        c.stall_timeout_s = 0.5;
        c.settle_s = f64::NAN;
        assert!(c.problem().unwrap().contains("settle_s"));
    }
}
