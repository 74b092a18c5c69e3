//! A test peer in another process, driven by lines: it prints one line
//! when ready and answers each control line on its standard input with
//! `ok LINE` (the camera servers and stand-ins are written so).

/// A peer process that prints one line when ready and answers each
/// control line on its standard input with `ok LINE`; killed when dropped.
pub struct LinePeer {
    child: std::process::Child,
    out: std::io::BufReader<std::process::ChildStdout>,
    /// The line it printed when ready.
    pub ready: String,
}

impl LinePeer {
    /// Starts `command` and waits for its first line.
    pub fn start(mut command: std::process::Command) -> Self {
        use std::io::BufRead;
        use std::process::Stdio;
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("the peer starts");
        let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
        let mut ready = String::new();
        out.read_line(&mut ready).unwrap();
        assert!(!ready.is_empty(), "the peer ended before it was ready");
        Self {
            child,
            out,
            ready: ready.trim().to_string(),
        }
    }

    /// Sends `line` and waits for its acknowledgement.
    pub fn send(&mut self, line: &str) {
        use std::io::{BufRead, Write};
        let stdin = self.child.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
        let mut got = String::new();
        while got.trim() != format!("ok {line}") {
            got.clear();
            assert!(
                self.out.read_line(&mut got).unwrap() > 0,
                "the peer ended before acknowledging {line}"
            );
        }
    }
}

impl Drop for LinePeer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
