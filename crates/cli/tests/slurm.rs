//! The guide's Slurm recipe (`docs/experiments-and-clusters.md`, "Slurm"),
//! run as written on a one-node Slurm cluster (Debian's slurm-wlm, started
//! by `.ci/slurm-up`): its job script and its two submission commands are
//! read out of the guide, with `/shared` moved to a temporary folder and
//! the experiment made small; the merge job's results are the unsharded
//! run's.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::{ok, results};

/// The fenced `bash` blocks of the guide's Slurm section, in order.
fn recipe() -> Vec<String> {
    let guide =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/experiments-and-clusters.md");
    let text = std::fs::read_to_string(guide).unwrap();
    let section = &text[text
        .find("### Slurm")
        .expect("the guide has a Slurm section")..];
    let section = &section[..section[4..].find("\n### ").map_or(section.len(), |i| i + 4)];
    section
        .split("```bash\n")
        .skip(1)
        .map(|b| b[..b.find("```").unwrap()].to_string())
        .collect()
}

/// Whether a Slurm cluster answers here; required where CI started one.
fn slurm_is_up() -> bool {
    let up = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("idle"));
    if !up {
        assert!(
            std::env::var_os("PHYSICAL_AGENT_REQUIRE_SLURM").is_none(),
            "a Slurm cluster is required here (PHYSICAL_AGENT_REQUIRE_SLURM is set)"
        );
        eprintln!(
            "skipped: no Slurm cluster answers (Debian's slurm-wlm; `.ci/slurm-up DIR` starts one)"
        );
    }
    up
}

#[test]
fn the_guides_slurm_recipe_runs_every_shard_and_merges_them_into_the_unsharded_results() {
    if !slurm_is_up() {
        return;
    }
    let blocks = recipe();
    let [script, submit] = &blocks[..] else {
        panic!("expected the job script and the submission: {blocks:?}")
    };
    let dir = tempfile::tempdir().unwrap();
    let shared = dir.path().join("shared");
    std::fs::create_dir_all(shared.join("bin")).unwrap();
    std::os::unix::fs::symlink(
        env!("CARGO_BIN_EXE_physical-agent"),
        shared.join("bin/physical-agent"),
    )
    .unwrap();
    let small =
        "--tasks push_cube,pick_cube --methods single,iterative --episodes 2 --adapter-samples 400";
    let shared_path = shared.display().to_string();
    let concurrency = "--concurrency ${SLURM_CPUS_PER_TASK:-1}";
    assert!(script.contains(concurrency), "{script}");
    let script = script
        .replace("/shared", &shared_path)
        .replace(concurrency, &format!("{concurrency} {small}"));
    std::fs::write(dir.path().join("exp1.sbatch"), script).unwrap();

    // The unsharded run, which also trains the adapter the shards share.
    let whole = dir.path().join("whole");
    ok(&Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["eval", "exp1"])
        .args(small.split(' '))
        .arg("--data")
        .arg(shared.join("data"))
        .arg("--out")
        .arg(&whole)
        .output()
        .unwrap());

    let submitted = ok(&Command::new("bash")
        .args([
            "-euc",
            &format!(
                "{}\necho \"array $jid\"",
                submit.replace("/shared", &shared_path)
            ),
        ])
        .current_dir(dir.path())
        .output()
        .unwrap());
    let array = submitted
        .lines()
        .find_map(|l| l.strip_prefix("array "))
        .unwrap()
        .to_string();
    // Both jobs end (the merge one after every shard).
    let deadline = Instant::now() + Duration::from_secs(600);
    let pending = || {
        let out = Command::new("squeue")
            .args(["-h", "-o", "%i %T"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    };
    while !pending().is_empty() {
        assert!(Instant::now() < deadline, "still queued: {}", pending());
        std::thread::sleep(Duration::from_millis(500));
    }
    let logs: String = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "out"))
        .map(|p| format!("{}:\n{}", p.display(), std::fs::read_to_string(&p).unwrap()))
        .collect();
    let merged = shared.join("exp1/all");
    assert!(
        merged.join("results.json").is_file(),
        "array {array}: no merged results\n{logs}"
    );
    for i in 0..8 {
        assert!(
            shared.join(format!("exp1/shard-{i}")).is_dir(),
            "shard {i} missing\n{logs}"
        );
    }
    assert_eq!(results(&merged), results(&whole), "{logs}");
    assert!(merged.join("report.md").is_file());
}
