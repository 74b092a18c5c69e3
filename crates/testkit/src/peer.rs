//! A test peer in another process, driven by lines: it prints one line
//! when ready and answers each control line on its standard input with
//! `ok LINE` (the camera servers and stand-ins are written so).

use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::Duration;

/// How long a peer may take to print its ready line (a Python peer
/// importing GStreamer or Cyclone DDS on a loaded machine).
const READY_TIMEOUT: Duration = Duration::from_secs(60);
/// How long a peer may take to acknowledge a control line.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(10);

/// A peer process that prints one line when ready and answers each
/// control line on its standard input with `ok LINE`; killed when dropped.
/// Every wait on it ends by a deadline, so a peer that hangs fails the
/// test instead of stalling it.
pub struct LinePeer {
    child: std::process::Child,
    lines: Receiver<String>,
    /// The line it printed when ready.
    pub ready: String,
}

impl LinePeer {
    /// Starts `command` and waits for its first line.
    pub fn start(mut command: std::process::Command) -> Self {
        use std::io::BufRead;
        use std::process::Stdio;
        let what = format!("{command:?}");
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("the peer starts");
        let out = std::io::BufReader::new(child.stdout.take().unwrap());
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in out.lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut peer = Self {
            child,
            lines,
            ready: String::new(),
        };
        peer.ready = peer.next_line(READY_TIMEOUT, &format!("{what} to be ready"));
        peer
    }

    /// Sends `line` and waits for its acknowledgement.
    pub fn send(&mut self, line: &str) {
        use std::io::Write;
        let stdin = self.child.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
        let ack = format!("ok {line}");
        while self.next_line(ANSWER_TIMEOUT, &format!("the peer to acknowledge {line}")) != ack {}
    }

    /// The peer's next line, trimmed; panics once `timeout` has passed or
    /// the peer has ended, saying what was awaited.
    fn next_line(&self, timeout: Duration, awaited: &str) -> String {
        match self.lines.recv_timeout(timeout) {
            Ok(line) => line.trim().to_string(),
            Err(RecvTimeoutError::Timeout) => panic!("waited {timeout:?} for {awaited}"),
            Err(RecvTimeoutError::Disconnected) => {
                panic!("the peer ended while waiting for {awaited}")
            }
        }
    }
}

impl Drop for LinePeer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
