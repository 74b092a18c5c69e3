//! The DDS participant both DDS drivers (ROS 2, the G1's SDK topics) join:
//! a domain, and optionally the one network interface to use (a robot's
//! own network, or 127.0.0.1 in tests).

use std::net::IpAddr;

use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder};

use crate::RobotError;

/// Where the driver's DDS traffic goes.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct DdsNetwork {
    /// The DDS domain (`ROS_DOMAIN_ID` for ROS 2; 0 on the G1).
    #[serde(default)]
    pub domain_id: u16,
    /// The address of the interface to use for discovery and multicast;
    /// every interface when absent.
    #[serde(default)]
    pub interface: Option<IpAddr>,
}

impl DdsNetwork {
    /// Domain `domain_id` on every interface.
    pub fn domain(domain_id: u16) -> Self {
        Self {
            domain_id,
            interface: None,
        }
    }

    /// Domain `domain_id` on the loopback interface only (tests, and a
    /// robot simulated on this machine).
    pub fn loopback(domain_id: u16) -> Self {
        Self {
            domain_id,
            interface: Some(IpAddr::from([127, 0, 0, 1])),
        }
    }

    /// Joins the domain.
    pub fn participant(&self) -> Result<DomainParticipant, RobotError> {
        let mut builder = DomainParticipantBuilder::new(self.domain_id);
        if let Some(ip) = self.interface {
            builder = builder.with_only_networks([ip]);
        }
        builder
            .build()
            .map_err(|e| RobotError::Connection(format!("DDS domain {}: {e}", self.domain_id)))
    }
}

impl Default for DdsNetwork {
    fn default() -> Self {
        Self::domain(0)
    }
}
