//! The newest frame of a live camera, handed from its capture thread to the
//! driver: each frame stamped with its capture and arrival times, the
//! camera's rate, and why the stream ended if it did.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use pa_core::Image;

use crate::dds::now_ns;

/// How many arrivals the rate is measured over.
const RATE_WINDOW: usize = 30;

/// A frame as captured.
#[derive(Clone, Debug)]
pub struct Stamped {
    /// The frame.
    pub image: Image,
    /// Capture time, ns since the Unix epoch on this machine's clock.
    pub captured_ns: i64,
    /// Arrival time, ns since the Unix epoch.
    pub arrived_ns: i64,
}

#[derive(Default)]
struct FeedState {
    newest: Option<Stamped>,
    arrivals: VecDeque<i64>,
    ended: Option<String>,
}

/// Shared between a capture thread (which pushes) and the driver (which
/// waits for frames and checks the stream is alive).
#[derive(Default)]
pub struct Feed {
    state: Mutex<FeedState>,
    changed: Condvar,
}

impl Feed {
    fn lock(&self) -> MutexGuard<'_, FeedState> {
        // A capture thread that panicked leaves consistent data behind.
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// A new frame, arrived now, captured at `captured_ns` where the source
    /// knows (never after its arrival).
    pub fn push(&self, image: Image, captured_ns: Option<i64>) {
        let arrived_ns = now_ns();
        let captured_ns = captured_ns.map_or(arrived_ns, |c| c.min(arrived_ns));
        let mut s = self.lock();
        s.arrivals.push_back(arrived_ns);
        if s.arrivals.len() > RATE_WINDOW {
            s.arrivals.pop_front();
        }
        s.newest = Some(Stamped {
            image,
            captured_ns,
            arrived_ns,
        });
        self.changed.notify_all();
    }

    /// The stream ended (the first reason is kept).
    pub fn end(&self, why: String) {
        let mut s = self.lock();
        s.ended.get_or_insert(why);
        self.changed.notify_all();
    }

    /// Frames per second over the last arrivals, once two have come.
    pub fn rate_hz(&self) -> Option<f64> {
        let s = self.lock();
        let (first, last) = (s.arrivals.front()?, s.arrivals.back()?);
        (s.arrivals.len() > 1 && last > first)
            .then(|| (s.arrivals.len() - 1) as f64 / ((last - first) as f64 * 1e-9))
    }

    /// Why the stream is no longer usable: it ended, or no frame arrived
    /// for longer than `stall_timeout_s` (only once one has arrived: the
    /// first frame has its own timeout).
    pub fn fault(&self, stall_timeout_s: f64) -> Option<String> {
        let s = self.lock();
        if let Some(why) = &s.ended {
            return Some(why.clone());
        }
        stalled(s.newest.as_ref()?, stall_timeout_s)
    }

    /// The newest frame once one captured at or after `after_ns` arrives;
    /// an error as soon as the stream ends, stalls (`stall_timeout_s`
    /// without a frame), or no first frame came within `first_timeout_s`.
    pub fn wait_after(
        &self,
        after_ns: i64,
        first_timeout_s: f64,
        stall_timeout_s: f64,
    ) -> Result<Stamped, String> {
        let start = Instant::now();
        let mut s = self.lock();
        loop {
            if let Some(why) = &s.ended {
                return Err(why.clone());
            }
            match &s.newest {
                Some(f) if f.captured_ns >= after_ns => return Ok(f.clone()),
                Some(f) => {
                    if let Some(why) = stalled(f, stall_timeout_s) {
                        return Err(why);
                    }
                }
                None if start.elapsed().as_secs_f64() > first_timeout_s => {
                    return Err(format!("no frame within {first_timeout_s} s"));
                }
                None => {}
            }
            s = self
                .changed
                .wait_timeout(s, Duration::from_millis(5))
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .0;
        }
    }
}

/// Why the stream counts as stalled, when the newest frame `f` arrived
/// more than `stall_timeout_s` ago.
fn stalled(f: &Stamped, stall_timeout_s: f64) -> Option<String> {
    let silent_s = (now_ns() - f.arrived_ns) as f64 * 1e-9;
    (silent_s > stall_timeout_s).then(|| {
        format!(
            "no frame for {silent_s:.2} s (more than {stall_timeout_s} s: has the stream stopped?)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Image {
        Image::filled(2, 2, [1, 2, 3])
    }

    #[test]
    fn a_frame_captured_before_the_deadline_is_not_taken() {
        let feed = std::sync::Arc::new(Feed::default());
        feed.push(frame(), Some(now_ns() - 1_000_000_000));
        let after = now_ns();
        let f2 = feed.clone();
        let pusher = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(30));
            f2.push(frame(), None);
        });
        let got = feed.wait_after(after, 1.0, 1.0).unwrap();
        assert!(got.captured_ns >= after);
        assert!(got.arrived_ns >= got.captured_ns);
        pusher.join().unwrap();
    }

    #[test]
    fn a_stream_that_stops_is_a_fault_after_its_timeout() {
        let feed = Feed::default();
        assert_eq!(feed.fault(0.05), None, "no frame yet: not stalled");
        feed.push(frame(), None);
        assert_eq!(feed.fault(0.05), None);
        std::thread::sleep(Duration::from_millis(80));
        assert!(feed.fault(0.05).unwrap().contains("no frame for"));
        let waited = Instant::now();
        let err = feed.wait_after(now_ns(), 5.0, 0.05).unwrap_err();
        assert!(err.contains("has the stream stopped"), "{err}");
        assert!(waited.elapsed() < Duration::from_millis(50));
    }

    #[test]
    fn an_ended_stream_says_why_and_no_first_frame_times_out() {
        let feed = Feed::default();
        let err = feed.wait_after(0, 0.03, 1.0).unwrap_err();
        assert!(err.contains("no frame within 0.03 s"), "{err}");
        feed.end("connection refused".into());
        feed.end("later".into());
        assert_eq!(feed.fault(1.0).as_deref(), Some("connection refused"));
        assert_eq!(
            feed.wait_after(0, 1.0, 1.0).unwrap_err(),
            "connection refused"
        );
    }

    #[test]
    fn the_rate_is_measured_over_arrivals() {
        let feed = Feed::default();
        assert_eq!(feed.rate_hz(), None);
        for _ in 0..5 {
            feed.push(frame(), None);
            std::thread::sleep(Duration::from_millis(20));
        }
        let hz = feed.rate_hz().unwrap();
        assert!((20.0..=55.0).contains(&hz), "{hz}");
        // A capture stamp is never after the arrival.
        feed.push(frame(), Some(i64::MAX));
        let f = feed.wait_after(0, 1.0, 1.0).unwrap();
        assert_eq!(f.captured_ns, f.arrived_ns);
    }
}
