//! A robot's cameras, as its settings file names them (`[cameras.NAME]`):
//! each with its source and the embodiment view it stands for. Live
//! cameras (V4L2, RTSP, HTTP MJPEG, a GStreamer pipeline, a ROS 2 image
//! topic raw or compressed) are read on threads of their own, every frame
//! stamped with its capture time; an observation takes from each camera a
//! frame captured after the last motion ended plus its settle time, and a
//! camera that stops delivering is a fault with the camera named.

pub mod feed;
mod files;
#[cfg(feature = "gstreamer")]
mod gst;
mod ros2;
pub mod settings;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use pa_core::{CameraFrame, Embodiment, Image};

use crate::dds::{now_ns, DdsNetwork};
use crate::RobotError;
use feed::Feed;
pub use files::ImageSource;
pub use settings::{CameraSettings, CameraSource};

/// A running capture; dropping it stops it (and joins its thread).
pub struct Capture(Option<Box<dyn FnOnce() + Send>>);

impl Capture {
    fn new(stop: impl FnOnce() + Send + 'static) -> Self {
        Self(Some(Box::new(stop)))
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        if let Some(stop) = self.0.take() {
            stop();
        }
    }
}

enum Input {
    Files(ImageSource),
    Live { feed: Arc<Feed>, _capture: Capture },
}

/// One camera of the robot.
pub struct Camera {
    name: String,
    settings: CameraSettings,
    source: CameraSource,
    input: Input,
}

impl Camera {
    /// Opens camera `name`; a `ros2:` source joins `network` (its domain
    /// replaced by the camera's own where it names one).
    pub fn open(
        name: &str,
        settings: &CameraSettings,
        network: &DdsNetwork,
    ) -> Result<Self, RobotError> {
        let named =
            |why: String| RobotError::Camera(format!("camera {name} ({}): {why}", settings.source));
        if let Some(why) = settings.problem() {
            return Err(named(why));
        }
        let source = CameraSource::parse(&settings.source).map_err(named)?;
        let input = match &source {
            CameraSource::Files(p) => Input::Files(ImageSource::open(p)?),
            CameraSource::Ros2Image(topic) | CameraSource::Ros2Compressed(topic) => {
                let mut network = network.clone();
                if let Some(d) = settings.domain_id {
                    network.domain_id = d;
                }
                let feed = Arc::new(Feed::default());
                let node: String = format!("physical_agent_camera_{name}")
                    .chars()
                    .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                    .collect();
                let compressed = matches!(source, CameraSource::Ros2Compressed(_));
                let capture = ros2::start(&node, topic, compressed, network, feed.clone())
                    .map_err(|e| named(e.to_string()))?;
                Input::Live {
                    feed,
                    _capture: capture,
                }
            }
            _ => Self::open_gstreamer(&source).map_err(|e| named(e.to_string()))?,
        };
        Ok(Self {
            name: name.into(),
            settings: settings.clone(),
            source,
            input,
        })
    }

    #[cfg(feature = "gstreamer")]
    fn open_gstreamer(source: &CameraSource) -> Result<Input, RobotError> {
        let pipeline = source
            .pipeline()
            .ok_or_else(|| RobotError::Camera("not a GStreamer source".into()))?;
        let feed = Arc::new(Feed::default());
        let capture = gst::start(&pipeline, feed.clone())?;
        Ok(Input::Live {
            feed,
            _capture: capture,
        })
    }

    #[cfg(not(feature = "gstreamer"))]
    fn open_gstreamer(_: &CameraSource) -> Result<Input, RobotError> {
        Err(RobotError::Camera(NO_GSTREAMER.into()))
    }

    /// A frame captured at or after `after_ns`, stamped.
    fn frame_after(&mut self, after_ns: Option<i64>) -> Result<CameraFrame, RobotError> {
        let named = self.label();
        let (image, captured_ns, arrived_ns, rate_hz) = match &mut self.input {
            Input::Files(files) => {
                let image = files.frame()?;
                let now = now_ns();
                (image, now, now, None)
            }
            Input::Live { feed, .. } => {
                let f = feed
                    .wait_after(
                        after_ns.unwrap_or(i64::MIN),
                        self.settings.first_frame_timeout_s,
                        self.settings.stall_timeout_s,
                    )
                    .map_err(|why| RobotError::Camera(format!("{named}: {why}")))?;
                (f.image, f.captured_ns, f.arrived_ns, feed.rate_hz())
            }
        };
        Ok(CameraFrame {
            camera: self.name.clone(),
            view: self.settings.view.clone(),
            image,
            captured_ns,
            arrived_ns,
            fresh_after_ns: after_ns,
            rate_hz,
        })
    }

    /// The camera and its source, as faults name it.
    fn label(&self) -> String {
        format!("camera {} ({})", self.name, self.source.describe())
    }

    /// Why this camera no longer delivers, if it does not.
    fn fault(&self) -> Option<String> {
        match &self.input {
            Input::Files(_) => None,
            Input::Live { feed, .. } => feed
                .fault(self.settings.stall_timeout_s)
                .map(|why| format!("{}: {why}", self.label())),
        }
    }
}

const NO_GSTREAMER: &str = "this source is read through GStreamer: build with `--features gstreamer` (Debian: libgstreamer1.0-dev, libgstreamer-plugins-base1.0-dev, gstreamer1.0-plugins-good)";

/// Checks cameras' settings against `e` before anything is opened: each
/// source readable by this build, each view one of the embodiment's.
pub fn check(cameras: &BTreeMap<String, CameraSettings>, e: &Embodiment) -> Result<(), RobotError> {
    let views = e.views();
    for (name, c) in cameras {
        let named = |why: String| RobotError::Config(format!("cameras.{name}: {why}"));
        if let Some(why) = c.problem() {
            return Err(named(why));
        }
        if !views.contains(&c.view.as_str()) {
            return Err(named(format!(
                "view \"{}\" is not one of {}'s cameras ({})",
                c.view,
                e.name,
                views.join(", ")
            )));
        }
        let source = CameraSource::parse(&c.source).map_err(named)?;
        if source.needs_gstreamer() && !cfg!(feature = "gstreamer") {
            return Err(named(NO_GSTREAMER.into()));
        }
        if let CameraSource::Files(p) = &source {
            ImageSource::open(p)?;
        }
    }
    Ok(())
}

/// Which of `cameras` the loop sees through: the one standing for `view`
/// (the only one, where `view` is `None` and there is one).
pub fn primary(
    cameras: &BTreeMap<String, CameraSettings>,
    view: Option<&str>,
) -> Result<usize, RobotError> {
    let primary = match view {
        Some(v) => cameras.values().position(|c| c.view == v),
        None => (cameras.len() == 1).then_some(0),
    };
    let Some(primary) = primary else {
        let have: Vec<String> = cameras
            .iter()
            .map(|(n, c)| format!("{n} stands for {}", c.view))
            .collect();
        return Err(RobotError::Config(match view {
            Some(v) if cameras.is_empty() => {
                format!("no camera: name one for view \"{v}\" ([cameras.NAME] source, view) or give --camera PATH")
            }
            Some(v) => format!("no camera stands for view \"{v}\" ({})", have.join("; ")),
            None => format!(
                "{} cameras and no view to choose the loop's by ({})",
                cameras.len(),
                have.join("; ")
            ),
        }));
    };
    Ok(primary)
}

/// Every camera of a robot, and which of them the loop sees through.
pub struct Cameras {
    cameras: Vec<Camera>,
    /// The camera whose frame is the observation's image.
    primary: usize,
    /// When the last motion ended, ns since the Unix epoch.
    motion_ended_ns: Option<i64>,
}

impl Cameras {
    /// Opens `cameras`; the observation's image is the one standing for
    /// `view` (the only one, where `view` is `None` and there is one).
    /// `ros2:` sources join `network`.
    pub fn open(
        cameras: &BTreeMap<String, CameraSettings>,
        view: Option<&str>,
        network: &DdsNetwork,
    ) -> Result<Self, RobotError> {
        let primary = primary(cameras, view)?;
        let cameras = cameras
            .iter()
            .map(|(name, c)| Camera::open(name, c, network))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            cameras,
            primary,
            motion_ended_ns: None,
        })
    }

    /// One camera reading PNGs from `path` (a file, or a folder taken in
    /// name order), standing for `view`.
    pub fn files(path: &Path, view: &str) -> Result<Self, RobotError> {
        let mut map = BTreeMap::new();
        map.insert(
            "files".to_string(),
            CameraSettings::new(&path.to_string_lossy(), view),
        );
        Self::open(&map, Some(view), &DdsNetwork::default())
    }

    /// The last motion ended now: frames must be captured after it (plus
    /// each camera's settle time).
    pub fn motion_ended(&mut self) {
        self.motion_ended_ns = Some(now_ns());
    }

    /// From each camera a frame captured after the last motion ended plus
    /// its settle time; the loop's image is the primary camera's.
    pub fn observe(&mut self) -> Result<(Image, Vec<CameraFrame>), RobotError> {
        let ended = self.motion_ended_ns;
        let frames = self
            .cameras
            .iter_mut()
            .map(|c| {
                let after = ended.map(|t| t + (c.settings.settle_s * 1e9) as i64);
                c.frame_after(after)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok((frames[self.primary].image.clone(), frames))
    }

    /// Why a camera no longer delivers, naming it, if one does not: checked
    /// through every motion, like the joint state.
    pub fn fault(&self) -> Option<String> {
        self.cameras.iter().find_map(Camera::fault)
    }

    /// The cameras and their sources, for messages.
    pub fn describe(&self) -> String {
        self.cameras
            .iter()
            .map(|c| format!("{} ({}, {})", c.name, c.settings.view, c.source.describe()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A camera fault as a motion's fault at `t_s` (for the drivers' cycles):
/// the arms take their stop path, the camera named.
pub fn watch(cameras: &Cameras, t_s: f64) -> Result<(), pa_core::ExecutionFault> {
    match cameras.fault() {
        Some(why) => {
            Err(pa_core::ExecutionFault::new(pa_core::FaultKind::CameraStalled, why).at(t_s))
        }
        None => Ok(()),
    }
}
