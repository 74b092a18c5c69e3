//! What the driver reads: `/joint_states` (drained, by the robot's joint
//! names, judged fresh by arrival).

use std::time::{Duration, Instant};

use super::Ros2Robot;
use crate::dds::{arrival_ns, now_ns, seconds_between};
use crate::RobotError;

impl Ros2Robot {
    /// Takes every joint state that arrived: each one's arrival time (ns
    /// since the Unix epoch) and the joint vector after it.
    pub(super) fn drain_joint_states(&mut self) -> Result<Vec<(i64, Vec<f64>)>, RobotError> {
        let Some(link) = &self.link else {
            return Ok(Vec::new());
        };
        let names = self.embodiment.joint_names();
        let mut got = Vec::new();
        loop {
            match link.joint_states.take() {
                Ok(Some((m, info))) => {
                    for (k, name) in names.iter().enumerate() {
                        let ros = self.settings.ros_name(name);
                        if let Some(i) = m.name.iter().position(|n| n == ros) {
                            if let Some(q) = m.position.get(i).filter(|q| q.is_finite()) {
                                self.joints[k] = *q;
                                self.reported[k] = true;
                            }
                        }
                    }
                    let at = arrival_ns(&info);
                    self.last_state_ns = Some(self.last_state_ns.map_or(at, |t| t.max(at)));
                    // The robot's clock against this machine's (less the
                    // state's transport), where the state is stamped.
                    let stamp = m.header.stamp.as_ns();
                    if stamp != 0 {
                        self.clock_offset_ns = Some(stamp - at);
                    }
                    got.push((at, self.joints.clone()));
                }
                Ok(None) => break,
                Err(e) => {
                    return Err(RobotError::Protocol(format!(
                        "{}: {e:?}",
                        self.settings.joint_states_topic
                    )))
                }
            }
        }
        Ok(got)
    }

    /// Seconds since the newest joint state arrived.
    pub(super) fn state_age_s(&self) -> f64 {
        self.last_state_ns
            .map_or(f64::INFINITY, |t| seconds_between(t, now_ns()).max(0.0))
    }

    /// The joint vector from a state no older than the timeout, waiting up
    /// to `wait_s` for one and for every driven joint to be reported (a
    /// robot may publish its joints in several messages).
    pub(super) fn fresh_joints(&mut self, wait_s: f64) -> Result<Vec<f64>, RobotError> {
        if self.link.is_none() {
            return Ok(self.joints.clone());
        }
        let start = Instant::now();
        loop {
            self.drain_joint_states()?;
            let fresh = self.state_age_s() <= self.settings.timeout_s;
            if fresh && self.check_reported().is_ok() {
                break;
            }
            if start.elapsed().as_secs_f64() > wait_s {
                if fresh {
                    break;
                }
                return Err(RobotError::Stalled(format!(
                    "no message on {} for {wait_s} s",
                    self.settings.joint_states_topic
                )));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        self.check_reported()?;
        Ok(self.joints.clone())
    }

    /// Every driven joint must have appeared in the joint state.
    pub(super) fn check_reported(&self) -> Result<(), RobotError> {
        let names = self.embodiment.joint_names();
        for &k in self.columns.iter().flatten() {
            if !self.reported[k] {
                let ros = self.settings.ros_name(&names[k]);
                return Err(RobotError::Config(format!(
                    "{} does not report \"{ros}\" (the embodiment's {}); name it in ros_names",
                    self.settings.joint_states_topic, names[k]
                )));
            }
        }
        Ok(())
    }
}
