//! A stop request shared between the user (Ctrl-C), the loop and the stages.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Set once when the run must stop; every clone sees it. Stages that wait
/// (polling a remote model, a robot motion) check it and stop early.
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A flag that is not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks everything holding a clone to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked for.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// Sleeps up to `seconds`, waking early when cancelled. Returns whether it
    /// was cancelled.
    pub fn sleep(&self, seconds: f64) -> bool {
        let end = std::time::Instant::now() + std::time::Duration::from_secs_f64(seconds.max(0.0));
        loop {
            if self.is_cancelled() {
                return true;
            }
            let now = std::time::Instant::now();
            if now >= end {
                return false;
            }
            std::thread::sleep((end - now).min(std::time::Duration::from_millis(20)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clones_share_the_flag_and_sleep_wakes_early() {
        let a = Cancel::new();
        let b = a.clone();
        assert!(!b.is_cancelled());
        assert!(!a.sleep(0.0));
        let t = std::thread::spawn(move || b.sleep(30.0));
        a.cancel();
        assert!(t.join().unwrap());
        assert!(a.is_cancelled());
    }
}
