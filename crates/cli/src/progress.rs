//! Progress that works anywhere: bars on a terminal; off one (a log file,
//! a CI job, `nohup`), lines on standard error as work finishes, as cargo
//! and Ray print them. indicatif draws nothing when standard error is not
//! a terminal, and drops what `println` gives it then.

use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How often a bar off a terminal is looked at for a line to print.
const LOOK_EVERY: Duration = Duration::from_millis(250);

/// Whether standard error is a terminal (bars are drawn there).
pub fn on_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// A bar with its lines off a terminal.
pub struct Progress {
    bar: ProgressBar,
    label: String,
    /// What the last line printed said (position, message).
    shown: Arc<Mutex<(u64, String)>>,
}

impl Progress {
    /// A bar of `len` items (0: set later) labelled `label`. On a terminal
    /// it is drawn; off one, a line `label: POS/LEN (MSG), T s` is printed
    /// when the position or message changed, at most once every
    /// `line_every`, and when it finishes. Nothing is printed for a bar
    /// that never moves.
    pub fn new(label: &str, len: u64, line_every: Duration) -> Self {
        // Drawn from the first change on, not before: a stage that does
        // nothing (an adapter already trained) shows nothing.
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template("{prefix:>12} [{bar:40}] {pos}/{len} {msg}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(label.to_string());
        let progress = Self {
            bar,
            label: label.to_string(),
            shown: Arc::new(Mutex::new((0, String::new()))),
        };
        if on_terminal() {
            progress.bar.set_draw_target(ProgressDrawTarget::stderr());
        } else {
            progress.print_lines(line_every);
        }
        progress
    }

    /// The bar, for code that takes one.
    pub fn bar(&self) -> &ProgressBar {
        &self.bar
    }

    /// One more item done; off a terminal, a line for it at once.
    pub fn inc(&self) {
        self.bar.inc(1);
        self.line_now();
    }

    /// Prints `line` above the bar on a terminal, or as a line of its own.
    pub fn say(&self, line: &str) {
        if on_terminal() {
            self.bar.println(line);
        } else {
            eprintln!("{line}");
        }
    }

    /// Finished: off a terminal the last line is printed before this
    /// returns, so a process that ends next does not lose it.
    pub fn finish(&self) {
        self.bar.finish();
        self.line_now();
    }

    fn line_now(&self) {
        if !on_terminal() {
            print_if_changed(&self.label, &self.bar, &self.shown);
        }
    }

    /// Watches the bar from a thread of its own until it finishes or is
    /// dropped.
    fn print_lines(&self, line_every: Duration) {
        let weak = self.bar.downgrade();
        let (label, shown) = (self.label.clone(), self.shown.clone());
        let spawned = std::thread::Builder::new()
            .name(format!("progress {label}"))
            .spawn(move || {
                let mut last_line: Option<Instant> = None;
                loop {
                    std::thread::sleep(LOOK_EVERY);
                    let Some(bar) = weak.upgrade() else { return };
                    let finished = bar.is_finished();
                    let due = last_line.is_none_or(|t| t.elapsed() >= line_every);
                    if (due || finished) && print_if_changed(&label, &bar, &shown) {
                        last_line = Some(Instant::now());
                    }
                    if finished {
                        return;
                    }
                }
            });
        if let Err(e) = spawned {
            eprintln!("note: no progress lines for {}: {e}", self.label);
        }
    }
}

/// A bar for code that takes an indicatif bar (the adapter cache, the
/// collector), as [`Progress::new`] makes it.
pub fn bar(label: &str, len: u64, line_every: Duration) -> ProgressBar {
    Progress::new(label, len, line_every).bar
}

/// Prints `bar`'s line when it changed since `shown`; whether it did.
fn print_if_changed(label: &str, bar: &ProgressBar, shown: &Mutex<(u64, String)>) -> bool {
    let now = (bar.position(), bar.message());
    let Ok(mut shown) = shown.lock() else {
        return false;
    };
    if *shown == now {
        return false;
    }
    eprintln!("{}", line(label, bar));
    *shown = now;
    true
}

/// "1 episode in 3.2 s (0.31 episodes/s)", "8 episodes" when none ran here.
pub fn episodes_in(count: usize, ran: Option<Duration>) -> String {
    let noun = if count == 1 { "episode" } else { "episodes" };
    match ran {
        Some(wall) if count > 0 => {
            let s = wall.as_secs_f64();
            format!(
                "{count} {noun} in {s:.1} s ({:.2} episodes/s)",
                count as f64 / s.max(1e-9)
            )
        }
        _ => format!("{count} {noun}"),
    }
}

/// What a line off a terminal says of `bar`.
fn line(label: &str, bar: &ProgressBar) -> String {
    let mut l = match bar.length() {
        Some(len) if len > 0 => format!("{label}: {}/{len}", bar.position()),
        _ => format!("{label}: {}", bar.position()),
    };
    let msg = bar.message();
    if !msg.is_empty() {
        l.push_str(&format!(" ({msg})"));
    }
    l.push_str(&format!(", {:.0} s", bar.elapsed().as_secs_f64()));
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_read_as_english() {
        assert_eq!(episodes_in(1, None), "1 episode");
        assert_eq!(episodes_in(8, None), "8 episodes");
        assert_eq!(
            episodes_in(2, Some(Duration::from_secs(4))),
            "2 episodes in 4.0 s (0.50 episodes/s)"
        );
        assert_eq!(episodes_in(0, Some(Duration::from_secs(4))), "0 episodes");
    }
}
