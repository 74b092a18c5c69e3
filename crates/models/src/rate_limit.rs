//! Requests per minute to one provider, shared by every client of it in
//! this process: an experiment with many episodes in flight keeps to the
//! provider's limit as a whole, not per episode. Requests are spaced evenly
//! (no bursts), and a `Retry-After` one request got holds back all of them.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

/// The shared limit of one origin.
#[derive(Debug)]
pub struct RateLimit {
    state: Mutex<State>,
}

#[derive(Debug)]
struct State {
    /// When the next request may go.
    next: Instant,
    /// Time between requests (the tightest any client asked for).
    spacing: Duration,
}

/// Every origin's limit, made when a client first asks for one.
static LIMITS: OnceLock<Mutex<HashMap<String, Arc<RateLimit>>>> = OnceLock::new();

/// Poisoning only means another thread panicked while holding the lock;
/// the times inside are still whole.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The limit of `origin` (scheme, host and port), at most `per_minute`
/// requests a minute; a stricter rate asked for later tightens it for all.
pub fn shared(origin: &str, per_minute: f64) -> Arc<RateLimit> {
    let spacing = Duration::from_secs_f64(60.0 / per_minute.max(1e-6));
    let mut limits = lock(LIMITS.get_or_init(Default::default));
    let limit = limits
        .entry(origin.to_string())
        .or_insert_with(|| {
            Arc::new(RateLimit {
                state: Mutex::new(State {
                    next: Instant::now(),
                    spacing,
                }),
            })
        })
        .clone();
    let mut state = lock(&limit.state);
    state.spacing = state.spacing.max(spacing);
    drop(state);
    limit
}

impl RateLimit {
    /// Takes the next free slot and returns how long to wait for it.
    pub fn reserve(&self) -> Duration {
        let mut state = lock(&self.state);
        let now = Instant::now();
        let slot = state.next.max(now);
        state.next = slot + state.spacing;
        slot - now
    }

    /// Holds every request back until `wait` from now (what a 429 asked).
    pub fn hold_off(&self, wait: Duration) {
        let mut state = lock(&self.state);
        state.next = state.next.max(Instant::now() + wait);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_spaced_across_clients_and_the_strictest_rate_wins() {
        let a = shared("http://rate-test-a:1", 600.0);
        let b = shared("http://rate-test-a:1", 60.0);
        assert!(Arc::ptr_eq(&a, &b));
        let first = a.reserve();
        let second = b.reserve();
        assert!(first < Duration::from_millis(50));
        // One a second now, for both.
        assert!(second >= Duration::from_millis(900), "{second:?}");
        let other = shared("http://rate-test-b:1", 60.0);
        assert!(other.reserve() < Duration::from_millis(50));
    }

    #[test]
    fn a_hold_off_delays_everyone() {
        let a = shared("http://rate-test-c:1", 6000.0);
        a.hold_off(Duration::from_secs(2));
        assert!(a.reserve() >= Duration::from_millis(1900));
    }
}
