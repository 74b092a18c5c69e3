//! The participant's announcement (SPDP) repeated by multicast on the
//! loopback interface, which RustDDS does not send there.
//!
//! Why: Linux's loopback interface has no multicast flag, so RustDDS sends no
//! multicast on it and announces itself on 127.0.0.1 only to the well-known
//! unicast discovery ports. A Cyclone DDS peer bound to 127.0.0.1 (as a robot
//! simulated on the same machine often is) still uses multicast there and
//! listens for announcements on an ephemeral port, so it heard the driver
//! only after answering its own periodic announcement: 7-8 s with Cyclone's
//! defaults. RustDDS sends its announcement to those unicast ports too, so one
//! of them is taken here and what arrives from this participant is sent on to
//! the SPDP multicast group through the loopback interface: peers hear the
//! driver within its first announcement, 0.1 s after it starts, and answer at
//! once. Nothing is changed in the datagrams; only this participant's own are
//! passed on.

use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// The SPDP multicast group of the RTPS specification (9.6.1.4.1).
const SPDP_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 0, 1);

/// The participant slots RustDDS announces to on 127.0.0.1 run from 0 to
/// 11; the relay takes the highest free one of these (a host rarely runs
/// that many participants of one domain).
const SLOTS: std::ops::RangeInclusive<u16> = 6..=11;

/// The well-known ports of the RTPS specification (9.6.1.1): SPDP multicast.
fn spdp_multicast_port(domain_id: u16) -> u16 {
    7400 + 250 * domain_id
}

/// ... and SPDP unicast for participant `slot`.
fn spdp_unicast_port(domain_id: u16, slot: u16) -> u16 {
    7400 + 250 * domain_id + 10 + 2 * slot
}

/// Passes this participant's announcements on to the multicast group over
/// loopback while it lives.
pub struct LoopbackAnnouncer {
    participant: Arc<Mutex<Option<[u8; 12]>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl LoopbackAnnouncer {
    /// Takes a free slot's port on 127.0.0.1 for domain `domain_id`; `None`
    /// (discovery then works as before, only slower) if none is free.
    /// Start it before the participant, whose first announcement follows
    /// 0.1 s after it is built.
    pub fn start(domain_id: u16) -> Option<Self> {
        let inbox = SLOTS.rev().find_map(|slot| {
            UdpSocket::bind(SocketAddrV4::new(
                Ipv4Addr::LOCALHOST,
                spdp_unicast_port(domain_id, slot),
            ))
            .ok()
        })?;
        inbox
            .set_read_timeout(Some(Duration::from_millis(100)))
            .ok()?;
        let outbox = multicast_sender().ok()?;
        let group = SocketAddrV4::new(SPDP_GROUP, spdp_multicast_port(domain_id));
        let participant = Arc::new(Mutex::new(None::<[u8; 12]>));
        let stop = Arc::new(AtomicBool::new(false));
        let (ours, stopped) = (participant.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("spdp-loopback".into())
            .spawn(move || {
                let mut datagram = [0u8; 65536];
                while !stopped.load(Ordering::Relaxed) {
                    let Ok(n) = inbox.recv(&mut datagram) else {
                        continue;
                    };
                    let prefix = *ours.lock().unwrap_or_else(PoisonError::into_inner);
                    if prefix.is_some_and(|p| sent_by(&datagram[..n], &p)) {
                        if let Err(e) = outbox.send_to(&datagram[..n], group) {
                            tracing::debug!("SPDP on loopback: {e}");
                        }
                    }
                }
            })
            .ok()?;
        Some(Self {
            participant,
            stop,
            thread: Some(thread),
        })
    }

    /// Whose announcements to pass on: the participant's GUID prefix.
    pub fn announce(&self, guid_prefix: [u8; 12]) {
        *self
            .participant
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = Some(guid_prefix);
    }
}

impl Drop for LoopbackAnnouncer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A socket that sends multicast out of the loopback interface.
fn multicast_sender() -> std::io::Result<UdpSocket> {
    let socket = socket2::Socket::new(
        socket2::Domain::IPV4,
        socket2::Type::DGRAM,
        Some(socket2::Protocol::UDP),
    )?;
    socket.set_multicast_if_v4(&Ipv4Addr::LOCALHOST)?;
    socket.set_multicast_loop_v4(true)?;
    socket.bind(&SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0).into())?;
    Ok(socket.into())
}

/// Whether `datagram` is an RTPS message from the participant of GUID
/// prefix `prefix` (its header: "RTPS", version, vendor, prefix).
fn sent_by(datagram: &[u8], prefix: &[u8; 12]) -> bool {
    datagram.len() > 20 && &datagram[..4] == b"RTPS" && &datagram[8..20] == prefix
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_this_participants_rtps_messages_are_passed_on() {
        let prefix = [7u8; 12];
        let mut message = b"RTPS\x02\x03\x01\x0f".to_vec();
        message.extend_from_slice(&prefix);
        message.extend_from_slice(&[0x15, 0x05, 0, 0]);
        assert!(sent_by(&message, &prefix));
        assert!(!sent_by(&message, &[8u8; 12]));
        let mut other = message.clone();
        other[..4].copy_from_slice(b"RTPX");
        assert!(!sent_by(&other, &prefix));
        assert!(!sent_by(&message[..20], &prefix));
    }

    #[test]
    fn the_ports_are_the_specifications() {
        assert_eq!(spdp_multicast_port(0), 7400);
        assert_eq!(spdp_unicast_port(0, 0), 7410);
        assert_eq!(spdp_unicast_port(71, 11), 25182);
    }
}
