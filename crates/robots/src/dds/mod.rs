//! The DDS participant both DDS drivers (ROS 2, the G1's SDK topics) join:
//! a domain, and optionally the one network interface to use (a robot's
//! own network, or 127.0.0.1 in tests).

mod loopback;

use std::net::IpAddr;

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder, RTPSEntity, Topic};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::{de::DeserializeOwned, Serialize};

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

/// Subscriptions are best effort, newest sample only: they match reliable
/// and best-effort publishers alike (camera drivers and the G1 publish best
/// effort), and a driver only ever wants the latest state.
pub const SENSOR_QOS: QosProfile = QosProfile::subscription_default();

/// How long a driver waits after its last command of a stop before it
/// may be dropped: DDS sends from its own thread, and a participant dropped
/// at once (the process ending) can lose what was just written.
pub const LINGER_S: f64 = 0.2;

/// A ROS 2 node on a domain: what both DDS drivers talk through (the G1's
/// SDK topics are ROS-style names, `rt/` and `..::msg::dds_::Name_`).
pub struct DdsNode {
    /// The node.
    pub node: Node,
    context: Context,
    _loopback: Option<loopback::LoopbackAnnouncer>,
}

impl DdsNetwork {
    /// Whether the loopback interface is among those used.
    fn uses_loopback(&self) -> bool {
        self.interface.is_none_or(|ip| ip.is_loopback())
    }

    /// Joins the domain as a node called `name`; where the loopback
    /// interface is used, announced there by multicast too
    /// ([`loopback`]), so peers on this machine find it at once.
    pub fn node(&self, name: &str) -> Result<DdsNode, RobotError> {
        let announcer = if self.uses_loopback() {
            loopback::LoopbackAnnouncer::start(self.domain_id)
        } else {
            None
        };
        let participant = self.participant()?;
        if let Some(a) = &announcer {
            let mut prefix = [0u8; 12];
            prefix.copy_from_slice(participant.guid().prefix.as_ref());
            a.announce(prefix);
        }
        let context = Context::from_domain_participant(participant)
            .map_err(|e| RobotError::Connection(format!("DDS domain {}: {e:?}", self.domain_id)))?;
        let node = context
            .new_node(
                NodeName::new("/", name).map_err(|e| RobotError::Config(format!("{e:?}")))?,
                NodeOptions::new(),
            )
            .map_err(|e| RobotError::Connection(format!("DDS node {name}: {e:?}")))?;
        Ok(DdsNode {
            node,
            context,
            _loopback: announcer,
        })
    }
}

impl DdsNode {
    /// Topic `name` (a ROS name such as `/joint_states`) of type `package/ty`.
    fn topic(&mut self, name: &str, package: &str, ty: &str) -> Result<Topic, RobotError> {
        let ros_name = ros_name(name, "topic")?;
        self.node
            .create_topic(
                &ros_name,
                MessageTypeName::new(package, ty),
                &QosProfile::publisher_default(),
            )
            .map_err(|e| RobotError::Connection(format!("topic {name}: {e:?}")))
    }

    /// A reliable publisher on topic `name` of type `package/ty`.
    pub fn publisher<M: Serialize>(
        &mut self,
        name: &str,
        package: &str,
        ty: &str,
    ) -> Result<Publisher<M>, RobotError> {
        let t = self.topic(name, package, ty)?;
        self.node
            .create_publisher(&t, None)
            .map_err(|e| RobotError::Connection(format!("{name}: {e:?}")))
    }

    /// A best-effort, newest-only subscription ([`SENSOR_QOS`]).
    pub fn subscription<M: DeserializeOwned + 'static>(
        &mut self,
        name: &str,
        package: &str,
        ty: &str,
    ) -> Result<Subscription<M>, RobotError> {
        let t = self.topic(name, package, ty)?;
        self.node
            .create_subscription(&t, Some(SENSOR_QOS))
            .map_err(|e| RobotError::Connection(format!("{name}: {e:?}")))
    }

    /// Waits until something subscribes to `topic`, up to `wait_s`; the
    /// error says what to check (`hint`).
    pub fn wait_for_reader(&self, topic: &str, wait_s: f64, hint: &str) -> Result<(), RobotError> {
        let dds = format!("rt/{}", topic.trim_start_matches('/'));
        if self.wait_for_dds_reader(&dds, wait_s) {
            return Ok(());
        }
        Err(RobotError::Connection(format!(
            "nothing subscribes to {topic} after {wait_s} s: {hint}"
        )))
    }

    /// Waits until a reader of DDS topic `dds_topic` (such as a service's
    /// `rq/...Request`) is discovered, up to `wait_s`; whether one was.
    pub fn wait_for_dds_reader(&self, dds_topic: &str, wait_s: f64) -> bool {
        let participant = self.context.domain_participant();
        wait_until(wait_s, || {
            participant
                .discovered_readers()
                .iter()
                .any(|r| r.subscription_topic_data.topic_name() == dds_topic)
        })
    }

    /// Waits until a writer of DDS topic `dds_topic` (such as a service's
    /// `rr/...Reply`) is discovered, up to `wait_s`; whether one was.
    pub fn wait_for_dds_writer(&self, dds_topic: &str, wait_s: f64) -> bool {
        let participant = self.context.domain_participant();
        wait_until(wait_s, || {
            participant
                .discovered_writers()
                .iter()
                .any(|w| w.publication_topic_data.topic_name == dds_topic)
        })
    }
}

/// Polls `found` every 10 ms for up to `wait_s`; whether it held.
fn wait_until(wait_s: f64, found: impl Fn() -> bool) -> bool {
    let deadline = Instant::now() + Duration::from_secs_f64(wait_s);
    while !found() {
        if Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    true
}

/// A ROS name such as `/joint_states` or `/arm/follow_joint_trajectory`,
/// split into namespace and base; the error calls it a `what`.
pub fn ros_name(name: &str, what: &str) -> Result<Name, RobotError> {
    let (namespace, base) = match name.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((ns, base)) => (ns, base),
        None => ("/", name),
    };
    Name::new(namespace, base).map_err(|e| RobotError::Config(format!("{what} \"{name}\": {e:?}")))
}

impl Default for DdsNetwork {
    fn default() -> Self {
        Self::domain(0)
    }
}

/// The system clock now, nanoseconds since the Unix epoch (the clock DDS
/// stamps arrivals with).
pub fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

/// When a sample arrived in this process (not when it was taken from the
/// reader), nanoseconds since the Unix epoch; now if DDS did not say.
pub fn arrival_ns(info: &ros2_client::MessageInfo) -> i64 {
    info.received_timestamp()
        .map_or_else(now_ns, |t| t.to_nanos())
}

/// Seconds from `from_ns` to `to_ns`.
pub fn seconds_between(from_ns: i64, to_ns: i64) -> f64 {
    (to_ns - from_ns) as f64 * 1e-9
}
