//! A camera on a ROS 2 topic: `sensor_msgs/Image` (raw) or
//! `sensor_msgs/CompressedImage` (JPEG or PNG), read on a thread of its own
//! with its own DDS node. A frame's capture time is its `header.stamp`
//! where the camera machine's clock agrees with this one's (as ROS 2
//! systems keep them, by NTP or PTP); otherwise its arrival.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use super::feed::Feed;
use super::Capture;
use crate::dds::{arrival_ns, DdsNetwork};
use crate::ros2::msgs;
use crate::RobotError;

/// A stamp further than this from a frame's arrival is taken to be on
/// another clock, nanoseconds.
const CLOCKS_AGREE_NS: i64 = 1_000_000_000;

/// Starts reading `topic` (compressed or raw) into `feed`, on `network`;
/// the node is `node_name`.
pub fn start(
    node_name: &str,
    topic: &str,
    compressed: bool,
    network: DdsNetwork,
    feed: Arc<Feed>,
) -> Result<Capture, RobotError> {
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let (topic, node_name, stop2) = (topic.to_string(), node_name.to_string(), stop.clone());
    let thread = std::thread::Builder::new()
        .name(format!("camera {topic}"))
        .spawn(move || {
            let mut node = match network.node(&node_name) {
                Ok(n) => n,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            let ready = |r: Result<(), RobotError>| {
                let _ = ready_tx.send(r);
            };
            if compressed {
                serve::<msgs::CompressedImage>(
                    &mut node,
                    &topic,
                    "CompressedImage",
                    ready,
                    &feed,
                    &stop2,
                    |m| (m.to_frame(), m.header.stamp.as_ns()),
                );
            } else {
                serve::<msgs::Image>(&mut node, &topic, "Image", ready, &feed, &stop2, |m| {
                    (m.to_frame(), m.header.stamp.as_ns())
                });
            }
        })?;
    ready_rx
        .recv()
        .map_err(|_| RobotError::Camera("the camera's reading thread ended".into()))??;
    Ok(Capture::new(move || {
        stop.store(true, Ordering::Relaxed);
        let _ = thread.join();
    }))
}

/// Subscribes to `topic` of type `sensor_msgs/{ty}`, says whether that
/// worked through `ready`, then reads it into `feed` until `stop`.
fn serve<M: serde::de::DeserializeOwned + 'static>(
    node: &mut crate::dds::DdsNode,
    topic: &str,
    ty: &str,
    ready: impl FnOnce(Result<(), RobotError>),
    feed: &Feed,
    stop: &AtomicBool,
    decode: impl Fn(&M) -> (Result<pa_core::Image, String>, i64),
) {
    match node.subscription::<M>(topic, "sensor_msgs", ty) {
        Ok(sub) => {
            ready(Ok(()));
            read(feed, stop, || sub.take(), decode);
        }
        Err(e) => ready(Err(e)),
    }
}

/// Takes every message until `stop`: each decoded frame into `feed` with
/// its capture time; an undecodable one ends the stream.
fn read<M, E: std::fmt::Debug>(
    feed: &Feed,
    stop: &AtomicBool,
    take: impl Fn() -> Result<Option<(M, ros2_client::MessageInfo)>, E>,
    decode: impl Fn(&M) -> (Result<pa_core::Image, String>, i64),
) {
    let mut warned = false;
    while !stop.load(Ordering::Relaxed) {
        loop {
            match take() {
                Ok(Some((m, info))) => {
                    let arrived = arrival_ns(&info);
                    let (frame, stamp_ns) = decode(&m);
                    match frame {
                        Ok(image) => {
                            let captured = capture_time(stamp_ns, arrived);
                            if captured.is_none() && stamp_ns != 0 && !warned {
                                warned = true;
                                tracing::warn!(
                                    "the camera's stamps are {:.3} s from this machine's clock: frames are timed by their arrival (synchronise the clocks)",
                                    (arrived - stamp_ns) as f64 * 1e-9
                                );
                            }
                            feed.push(image, captured);
                        }
                        Err(why) => {
                            feed.end(why);
                            return;
                        }
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    feed.end(format!("{e:?}"));
                    return;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A stamp as a capture time on this machine's clock: `None` for an
/// unstamped frame or one whose clock does not agree with this machine's.
fn capture_time(stamp_ns: i64, arrived_ns: i64) -> Option<i64> {
    (stamp_ns != 0 && (arrived_ns - stamp_ns).abs() <= CLOCKS_AGREE_NS).then_some(stamp_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_on_another_clock_fall_back_to_arrival() {
        let now = 1_700_000_000_000_000_000;
        assert_eq!(capture_time(now - 30_000_000, now), Some(now - 30_000_000));
        assert_eq!(capture_time(0, now), None);
        assert_eq!(capture_time(now - 5_000_000_000, now), None);
        assert_eq!(capture_time(now + 3_000_000_000, now), None);
    }
}
