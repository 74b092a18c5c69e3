//! The same seeds make the same run: what `summary.json` says about each
//! attempt (subtasks, verdicts, what moved, the outcome), timings and
//! reasons aside, is pinned for a few tasks. The pinned lines were written
//! by the build before the command line became a thin layer over the
//! libraries (issue 19); a change to them is a change of behaviour.

use std::process::Command;

/// The fields of `summary.json` a refactor must not change.
fn decisions(summary: &serde_json::Value) -> serde_json::Value {
    let mut kept = serde_json::Map::new();
    for k in [
        "task",
        "seed",
        "success",
        "attempts",
        "first_attempt_success",
        "executions",
        "ending",
    ] {
        kept.insert(k.into(), summary[k].clone());
    }
    let history: Vec<serde_json::Value> = summary["history"]
        .as_array()
        .expect("a history")
        .iter()
        .map(|h| {
            serde_json::json!({
                "attempt": h["attempt"], "subtask": h["subtask"],
                "verdict": h["verdict"], "executed": h["executed"],
            })
        })
        .collect();
    kept.insert("history".into(), history.into());
    kept.into()
}

#[test]
fn the_same_seeds_make_the_same_decisions_as_before() {
    let data = tempfile::tempdir().unwrap();
    let runs = tempfile::tempdir().unwrap();
    let pinned = include_str!("data/same_seeds.jsonl");
    for line in pinned.lines() {
        let expected: serde_json::Value = serde_json::from_str(line).unwrap();
        let task = expected["task"].as_str().unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
            .args(["run", "--task", task, "--seed", "1", "--max-attempts", "3"])
            .args(["--adapter-samples", "400", "--data"])
            .arg(data.path())
            .arg("--out")
            .arg(runs.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8(out.stdout).unwrap();
        let dir = stdout.lines().last().unwrap();
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(format!("{dir}/summary.json")).unwrap())
                .unwrap();
        assert_eq!(decisions(&summary), expected, "{task}");
    }
}
