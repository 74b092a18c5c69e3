//! The sender thread: one `LowCmd_` every period, the states it reads with
//! their arrival, and the stop path when the state goes stale.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::Instant;

use ros2_client::{Publisher, Subscription};

use super::command::*;
use super::pace;
use super::state::LowState;

use crate::dds::{arrival_ns, now_ns, seconds_between, DdsNode};

/// One period's command: the arm SDK targets (vendor order) and the weight.
pub(super) type Command = ([f64; ARM_SDK_JOINTS], f64);

/// What the sender thread and the driver share: the commands to publish
/// (queued ones one per period, then the last one again while its weight
/// is above zero) and the states it read (valid CRC), with their arrival.
pub(super) struct Shared {
    pub(super) queue: VecDeque<Command>,
    pub(super) last: Command,
    pub(super) mode_machine: u8,
    gains: Gains,
    pub(super) quit: bool,
    /// Why the sender took the stop path or could not publish; sticks
    /// until the driver reads it.
    pub(super) fault: Option<String>,
    /// Valid states read since the driver last took them: arrival (ns since
    /// the Unix epoch), mode_machine, arm SDK joints (vendor order).
    pub(super) states: Vec<(i64, u8, [f64; ARM_SDK_JOINTS])>,
    /// Arrival of the newest valid state.
    pub(super) newest_state_ns: Option<i64>,
    pub(super) crc_rejects: usize,
}

impl Shared {
    /// Nothing queued, `last` repeated while its weight is above zero.
    pub(super) fn new(last: Command, gains: Gains) -> Self {
        Self {
            queue: VecDeque::new(),
            last,
            mode_machine: 0,
            gains,
            quit: false,
            fault: None,
            states: Vec::new(),
            newest_state_ns: None,
            crc_rejects: 0,
        }
    }
}

/// Locks the shared state; a panic elsewhere never takes the stop path
/// down with it (the data is plain values, valid at every point).
pub(super) fn lock(shared: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    shared.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The DDS side: the SDK's topics are ROS-style names (`rt/` prefix, type
/// `unitree_hg::msg::dds_::LowCmd_`), so a ROS 2 node carries them.
pub(super) struct Link {
    pub(super) node: DdsNode,
    pub(super) shared: Arc<Mutex<Shared>>,
    pub(super) sender: Option<JoinHandle<()>>,
}

/// Every period: takes the states that arrived (dropping those whose CRC is
/// wrong), and, while the arms are taken over, checks that the newest is no
/// older than `timeout_s`, else ramps the weight down over `ramp_s` from
/// where it is and records the fault; then publishes the next command.
/// Ends when told to quit with the arms released.
pub(super) fn sender(
    commands: Publisher<LowCmdWire>,
    states: Subscription<LowState>,
    shared: Arc<Mutex<Shared>>,
    check_crc: bool,
    timeout_s: f64,
    ramp_s: f64,
) {
    let start = Instant::now();
    for k in 0.. {
        pace(start, k);
        let mut taken = Vec::new();
        let mut rejected = 0;
        while let Ok(Some((st, info))) = states.take() {
            if check_crc && st.crc != st.checksum() {
                rejected += 1;
                continue;
            }
            let q: [f64; ARM_SDK_JOINTS] =
                std::array::from_fn(|slot| st.motor(FIRST_ARM_SDK_JOINT + slot).q as f64);
            taken.push((arrival_ns(&info), st.mode_machine, q));
        }
        let mut o = lock(&shared);
        o.crc_rejects += rejected;
        if let Some(newest) = taken.iter().map(|t| t.0).max() {
            o.newest_state_ns = Some(o.newest_state_ns.map_or(newest, |n| n.max(newest)));
        }
        o.states.extend(taken);
        let holding = o.last.1 > 0.0 || o.queue.front().is_some_and(|c| c.1 > 0.0);
        let age_s = o
            .newest_state_ns
            .map_or(f64::INFINITY, |t| seconds_between(t, now_ns()));
        if holding && age_s > timeout_s && o.fault.is_none() {
            let crc = if o.crc_rejects > 0 {
                format!(", {} states dropped for a wrong CRC", o.crc_rejects)
            } else {
                String::new()
            };
            o.fault = Some(format!(
                "no valid message on rt/lowstate for {age_s:.2} s{crc}; the arms were handed back"
            ));
            o.queue.clear();
            let (hold, from) = o.last;
            let ramp: Vec<Command> = weight_ramp(from, 0.0, ramp_s * from)
                .into_iter()
                .map(|w| (hold, w))
                .collect();
            o.queue.extend(ramp);
        }
        if let Some(next) = o.queue.pop_front() {
            o.last = next;
        } else if o.last.1 <= 0.0 {
            if o.quit {
                return;
            }
            continue;
        }
        let cmd = arm_sdk_command(&o.last.0, o.last.1, o.gains, o.mode_machine);
        if let Err(e) = commands.publish(LowCmdWire::from(&cmd)) {
            o.fault.get_or_insert(format!("rt/arm_sdk: {e:?}"));
        }
    }
}
