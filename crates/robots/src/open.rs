//! Opening a driver from its address (`ros2`, `ur-rtde://HOST[,HOST...]`,
//! `g1-dds`), its settings file, a camera source and whether it is a dry
//! run: the one place that knows every driver, so the command line does
//! not. A new driver adds its address and its arm of the `match` here.

use std::collections::BTreeMap;
use std::path::PathBuf;

use pa_core::{Cancel, Embodiment, Robot};

use crate::camera::{self, CameraSettings, Cameras};
use crate::dds::DdsNetwork;
use crate::g1::{G1Robot, G1Settings};
use crate::ros2::{Ros2Robot, Ros2Settings};
use crate::ur::{UrConnection, UrRobot, UrSettings};
use crate::RobotError;

/// Where a real robot is.
#[derive(Clone, Debug, PartialEq)]
pub enum DriverAddress {
    /// A robot under ros2_control (topics and domain in the settings file).
    Ros2,
    /// UR controllers, one per arm, at these hosts.
    UrRtde(Vec<String>),
    /// A Unitree G1 over its SDK topics.
    G1Dds,
}

/// The addresses, as a user writes them.
pub const ADDRESSES: &str = "ros2, ur-rtde://HOST[,HOST...] or g1-dds";

impl DriverAddress {
    /// Reads an address; `None` for one that names no driver.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "ros2" => Some(Self::Ros2),
            "g1-dds" => Some(Self::G1Dds),
            _ => s
                .strip_prefix("ur-rtde://")
                .filter(|hosts| !hosts.is_empty())
                .map(|hosts| {
                    Self::UrRtde(hosts.split(',').map(|h| h.trim().to_string()).collect())
                }),
        }
    }

    /// What the driver talks to, for messages.
    pub fn describe(&self) -> String {
        match self {
            Self::Ros2 => "ROS 2".into(),
            Self::UrRtde(h) => format!("UR RTDE at {}", h.join(", ")),
            Self::G1Dds => "G1 arm SDK".into(),
        }
    }
}

/// A driver to open: its address and what it is opened with.
#[derive(Clone, Debug, PartialEq)]
pub struct DriverRequest {
    /// Where the robot is.
    pub address: DriverAddress,
    /// The driver's settings file (ROS 2 topics and joints, UR grippers and
    /// tolerances, G1 gains).
    pub settings: Option<PathBuf>,
    /// A PNG file or folder of PNGs for the camera frames, in place of
    /// the cameras the settings name.
    pub camera: Option<PathBuf>,
    /// Check and log every trajectory, never connect or send.
    pub dry_run: bool,
    /// The embodiment's camera view the loop sees through: the camera
    /// standing for it gives the observation's image.
    pub view: String,
}

const NEEDS_CAMERA: &str = "--camera PATH is needed: the robot's settings name no camera ([cameras.NAME] with its source and view)";

impl DriverRequest {
    fn ros2_settings(&self, e: &Embodiment) -> Result<Ros2Settings, RobotError> {
        match &self.settings {
            Some(p) => Ros2Settings::load(p, e),
            None => Ok(Ros2Settings::for_embodiment(e)),
        }
    }

    fn ur_settings(&self, e: &Embodiment) -> Result<UrSettings, RobotError> {
        match &self.settings {
            Some(p) => UrSettings::load(p, e),
            None => Ok(UrSettings::default()),
        }
    }

    fn g1_settings(&self) -> Result<G1Settings, RobotError> {
        match &self.settings {
            Some(p) => G1Settings::load(p),
            None => Ok(G1Settings::default()),
        }
    }

    /// The cameras the settings name (the ROS 2 driver's `image_topic`
    /// among them, standing for the run's view), and the network their
    /// `ros2:` sources join.
    fn named_cameras(
        &self,
        e: &Embodiment,
    ) -> Result<(BTreeMap<String, CameraSettings>, DdsNetwork), RobotError> {
        Ok(match &self.address {
            DriverAddress::Ros2 => {
                let s = self.ros2_settings(e)?;
                (s.camera_settings(&self.view), s.network)
            }
            DriverAddress::UrRtde(_) => (self.ur_settings(e)?.cameras, DdsNetwork::default()),
            DriverAddress::G1Dds => {
                let s = self.g1_settings()?;
                (s.cameras, s.network)
            }
        })
    }

    /// The driver's cameras: `--camera PATH` in place of any the settings
    /// name, else those.
    fn cameras(&self, e: &Embodiment) -> Result<Cameras, RobotError> {
        if let Some(p) = &self.camera {
            return Cameras::files(p, &self.view);
        }
        let (named, network) = self.named_cameras(e)?;
        if named.is_empty() {
            return Err(RobotError::Config(NEEDS_CAMERA.into()));
        }
        Cameras::open(&named, Some(&self.view), &network)
    }

    /// What can be checked before any work starts (training an adapter
    /// takes minutes): the cameras (their settings, or the PNGs of
    /// `--camera`), and the settings file.
    pub fn preflight(&self, e: &Embodiment) -> Result<(), RobotError> {
        let (named, _) = self.named_cameras(e)?;
        match &self.camera {
            Some(p) => {
                camera::ImageSource::open(p)?;
            }
            None if named.is_empty() => return Err(RobotError::Config(NEEDS_CAMERA.into())),
            None => {
                camera::check(&named, e)?;
                camera::primary(&named, Some(&self.view))?;
            }
        }
        if let DriverAddress::UrRtde(hosts) = &self.address {
            let settings = self.ur_settings(e)?;
            if !self.dry_run {
                for (host, port) in hosts.iter().zip(settings.rtde_ports(e)) {
                    answers(host, port)?;
                }
                for (host, port) in settings.gripper_addresses(e, hosts) {
                    answers(&host, port)?;
                }
            }
        }
        Ok(())
    }

    /// Connects the driver (or sets up its dry run) for embodiment `e`.
    pub fn open(
        &self,
        e: &Embodiment,
        speed_scale: f64,
        cancel: &Cancel,
    ) -> Result<Box<dyn Robot>, RobotError> {
        let cameras = self.cameras(e)?;
        let cancel = cancel.clone();
        Ok(match &self.address {
            DriverAddress::Ros2 => {
                let settings = self.ros2_settings(e)?;
                if self.dry_run {
                    Box::new(Ros2Robot::dry_run(e, settings, cameras, speed_scale)?)
                } else {
                    Box::new(Ros2Robot::connect(
                        e,
                        settings,
                        cameras,
                        speed_scale,
                        cancel,
                    )?)
                }
            }
            DriverAddress::UrRtde(hosts) => {
                let mut connections: Vec<UrConnection> =
                    hosts.iter().map(|h| UrConnection::new(h)).collect();
                if connections.len() == e.arms.len() {
                    self.ur_settings(e)?.apply(e, &mut connections);
                }
                if self.dry_run {
                    Box::new(UrRobot::dry_run(e, connections, cameras, speed_scale)?)
                } else {
                    Box::new(UrRobot::connect(
                        e,
                        connections,
                        cameras,
                        speed_scale,
                        cancel,
                    )?)
                }
            }
            DriverAddress::G1Dds => {
                let settings = self.g1_settings()?;
                if self.dry_run {
                    Box::new(G1Robot::dry_run(e, settings, cameras, speed_scale)?)
                } else {
                    Box::new(G1Robot::connect(e, settings, cameras, speed_scale, cancel)?)
                }
            }
        })
    }
}

/// How long a controller has to accept a connection in the preflight.
const PREFLIGHT_CONNECT: std::time::Duration = std::time::Duration::from_secs(2);

/// Whether `host:port` accepts a TCP connection within [`PREFLIGHT_CONNECT`]
/// (closed again at once): a wrong address is found before any adapter is
/// trained, not after.
fn answers(host: &str, port: u16) -> Result<(), RobotError> {
    use std::net::ToSocketAddrs;
    let refused = |why: String| {
        RobotError::Connection(format!(
            "{host}:{port} ({why}): is the controller on, and this machine on its network?"
        ))
    };
    let addresses: Vec<_> = (host, port)
        .to_socket_addrs()
        .map_err(|e| refused(format!("not an address: {e}")))?
        .collect();
    let mut last = String::from("no address");
    for a in addresses {
        match std::net::TcpStream::connect_timeout(&a, PREFLIGHT_CONNECT) {
            Ok(_) => return Ok(()),
            Err(e) => last = e.to_string(),
        }
    }
    Err(refused(format!(
        "no connection within {} s: {last}",
        PREFLIGHT_CONNECT.as_secs()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_are_read_and_a_wrong_one_is_none() {
        assert_eq!(DriverAddress::parse("ros2"), Some(DriverAddress::Ros2));
        assert_eq!(DriverAddress::parse("g1-dds"), Some(DriverAddress::G1Dds));
        assert_eq!(
            DriverAddress::parse("ur-rtde://10.0.0.2,10.0.0.3"),
            Some(DriverAddress::UrRtde(vec![
                "10.0.0.2".into(),
                "10.0.0.3".into()
            ]))
        );
        assert_eq!(DriverAddress::parse("ur-rtde://"), None);
        assert_eq!(DriverAddress::parse("kuka"), None);
    }

    #[test]
    fn a_controller_that_does_not_answer_is_found_before_anything_starts() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        assert!(answers("127.0.0.1", port).is_ok());
        drop(listener);
        let e = answers("127.0.0.1", port).unwrap_err().to_string();
        assert!(e.contains(&format!("127.0.0.1:{port}")), "{e}");
        let e = answers("no such host.invalid", port)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not an address"), "{e}");
    }
}
