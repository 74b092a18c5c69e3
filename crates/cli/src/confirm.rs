//! `run --confirm`: the person in the loop at the terminal. Before each
//! execution a one-screen summary goes to standard error and the answer is
//! read from standard input.

use std::io::{BufRead, Write};

use pa_agent::{Decision, Operator, PendingExecution};

/// Asks on `output`, reads the answer from `input`.
pub struct TerminalOperator<R, W> {
    input: R,
    output: W,
}

impl<R: BufRead + Send, W: Write + Send> TerminalOperator<R, W> {
    /// An operator answering on `input`, shown `output`.
    pub fn new(input: R, output: W) -> Self {
        Self { input, output }
    }
}

/// The summary shown before an execution.
pub fn summary(p: &PendingExecution) -> String {
    let f = p.folder.display();
    let fastest = p.fastest().map_or_else(String::new, |(name, x)| {
        format!(
            "; fastest joint {name} at {:.0}% of its speed limit",
            x * 100.0
        )
    });
    let findings = if p.findings.is_empty() {
        "accepted, no findings".to_string()
    } else {
        format!("accepted: {}", p.findings.join("; "))
    };
    format!(
        "\n--- about to execute: attempt {}, {} ---\n\
         prompt:      {}\n\
         motion:      {:.1} s{fastest}\n\
         verifier:    {findings}\n\
         video:       {f}/video.mp4\n\
         keypoints:   {f}/overlay.mp4\n\
         trajectory:  {f}/trajectory.json\n\
         [e]xecute, [r]eject REASON, [p]rompt NEW PROMPT (imagined again), [a]bort > ",
        p.attempt, p.subtask, p.prompt, p.duration_s
    )
}

/// Reads one answer; `None` for one that is not understood.
pub fn parse(line: &str) -> Option<Decision> {
    let line = line.trim();
    let (word, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
    let rest = rest.trim();
    match word.to_ascii_lowercase().as_str() {
        "e" | "execute" if rest.is_empty() => Some(Decision::Execute),
        "r" | "reject" => Some(Decision::Reject(if rest.is_empty() {
            "no reason given".into()
        } else {
            rest.into()
        })),
        "p" | "prompt" if !rest.is_empty() => Some(Decision::EditPrompt(rest.into())),
        "a" | "abort" if rest.is_empty() => Some(Decision::Abort),
        _ => None,
    }
}

impl<R: BufRead + Send, W: Write + Send> Operator for TerminalOperator<R, W> {
    /// Asks until it gets an answer; the end of input aborts (nobody is
    /// there to confirm), never executes.
    fn decide(&mut self, pending: &PendingExecution) -> std::io::Result<Decision> {
        write!(self.output, "{}", summary(pending))?;
        loop {
            self.output.flush()?;
            let mut line = String::new();
            if self.input.read_line(&mut line)? == 0 {
                writeln!(self.output, "\nno answer (end of input): aborting")?;
                return Ok(Decision::Abort);
            }
            match parse(&line) {
                Some(d) => return Ok(d),
                None => write!(
                    self.output,
                    "not understood: {:?}; answer e, r REASON, p NEW PROMPT or a > ",
                    line.trim()
                )?,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_read_and_nothing_executes_without_a_clear_yes() {
        assert_eq!(parse("e\n"), Some(Decision::Execute));
        assert_eq!(parse("  execute "), Some(Decision::Execute));
        assert_eq!(
            parse("r the gripper is too low"),
            Some(Decision::Reject("the gripper is too low".into()))
        );
        assert_eq!(
            parse("p reach from above, slowly"),
            Some(Decision::EditPrompt("reach from above, slowly".into()))
        );
        assert_eq!(parse("A"), Some(Decision::Abort));
        for unclear in ["", "y", "e now", "p", "yes please"] {
            assert_eq!(parse(unclear), None, "{unclear:?}");
        }
        let pending = PendingExecution {
            attempt: 1,
            subtask: "reach".into(),
            prompt: "a robot reaches".into(),
            folder: "/runs/x/attempt_01/step_1_reach".into(),
            duration_s: 2.5,
            peak_speed_fraction: vec![("left_elbow".into(), 0.24)],
            findings: vec![],
        };
        let mut out = Vec::new();
        let d = TerminalOperator::new(&b"maybe\n\n"[..], &mut out)
            .decide(&pending)
            .unwrap();
        assert_eq!(d, Decision::Abort, "the end of input aborts");
        let shown = String::from_utf8(out).unwrap();
        assert!(shown.contains("left_elbow at 24%") && shown.contains("step_1_reach/video.mp4"));
        assert!(shown.contains("not understood"));
    }
}
