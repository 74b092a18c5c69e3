//! The command line as a user meets it.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
}

/// Fails the test, showing the command's standard error, unless it succeeded.
fn assert_succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn tasks_are_listed_as_text_and_json_and_drawn_as_a_gallery() {
    let out = bin().arg("tasks").output().unwrap();
    assert_succeeded(&out);
    let text = String::from_utf8(out.stdout).unwrap();
    for t in [
        "push_cube",
        "pick_cube",
        "coordinated_lift_ball",
        "\"pick the cube\"",
        "rlbench2",
        "physical",
    ] {
        assert!(text.contains(t), "{t} missing from:\n{text}");
    }
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["tasks", "--json", "--render"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_succeeded(&out);
    let tasks: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let tasks = tasks.as_array().unwrap();
    assert_eq!(tasks.len(), pa_sim::Task::ALL.len());
    assert_eq!(tasks.len(), 23);
    let buttons = tasks
        .iter()
        .find(|t| t["short"] == "buttons")
        .expect("the buttons task is listed");
    assert_eq!(buttons["suite"], "rlbench2");
    assert_eq!(buttons["aliases"][0], "bimanual_dual_push_buttons");
    // One PNG per task, each a real image of the scene, and a page showing them.
    let page = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    for t in tasks {
        let id = t["id"].as_str().unwrap();
        let png = std::fs::read(dir.path().join(format!("{id}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{id}");
        assert!(png.len() > 5_000, "{id}: {} bytes", png.len());
        assert!(page.contains(&format!("src=\"{id}.png\"")), "{id}");
    }
}

#[test]
fn a_suite_runs_each_of_its_tasks_once() {
    let data = tempfile::tempdir().unwrap();
    let runs = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["run", "--task", "rlbench2", "--max-attempts", "1"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(data.path())
        .arg("--out")
        .arg(runs.path())
        .output()
        .unwrap();
    assert_succeeded(&out);
    let text = String::from_utf8(out.stdout).unwrap();
    let suite = pa_sim::Suite::Rlbench2.tasks();
    assert!(
        text.contains(&format!("of {} tasks succeeded", suite.len())),
        "{text}"
    );
    assert_eq!(walk_count(runs.path()), suite.len());
    for task in suite {
        assert!(text.contains(task.id()), "{} missing:\n{text}", task.id());
    }
}

#[test]
fn an_unknown_task_is_refused_with_the_known_ones() {
    let out = bin()
        .args(["run", "--task", "juggle three eggs"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("unknown task \"juggle three eggs\""), "{err}");
    assert!(err.contains("lift the ball"), "{err}");
}

#[test]
fn bad_flags_are_refused() {
    let out = bin()
        .args(["run", "--task", "pick the cube", "--noise", "-1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    // The experiments check it as `run` does, before any episode runs.
    let out = bin()
        .args(["eval", "exp1", "--out", "unused", "--noise=-1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("--noise must be a non-negative number"));
    let out = bin()
        .args(["eval", "exp1", "--out", "unused", "--concurrency", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("--concurrency must be at least 1"));
    let out = bin()
        .args(["eval", "exp1", "--out", "unused", "--shard", "2/2"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr).unwrap().contains("I/N"));
    let out = bin()
        .args(["eval", "exp1", "--out", "unused", "--record", "some"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("full or minimal"));
    // A VLM critic needs a VLM; refused before any adapter is trained.
    for args in [
        &["run", "--task", "pick_cube", "--critic", "vlm"][..],
        &[
            "eval",
            "first-attempt",
            "--out",
            "unused",
            "--methods",
            "iterative+k4+critic",
        ][..],
    ] {
        let out = bin().args(args).output().unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8(out.stderr)
            .unwrap()
            .contains("the oracle has no eyes"));
    }
    let out = bin()
        .args(["run", "--task", "pick_cube", "--critic", "standin@2"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("from 0 to 1"));
    // --shards belongs to --ray, and --ray to --shards.
    for flags in [&["--shards", "2"][..], &["--ray", "http://127.0.0.1:1"][..]] {
        let out = bin()
            .args(["eval", "exp1", "--out", "unused"])
            .args(flags)
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8(out.stderr).unwrap().contains("required"));
    }
    let out = bin()
        .args(["run", "--task", "pick the cube", "--seed", "many"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("invalid value"));
    let out = bin()
        .args([
            "adapter",
            "collect",
            "--embodiment",
            "hal9000",
            "--out",
            "x",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("unknown embodiment"));
    let out = bin()
        .args([
            "run",
            "--task",
            "pick the cube",
            "--pose-model",
            "missing.onnx",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    if cfg!(feature = "onnx") {
        assert!(err.contains("missing.onnx"), "{err}");
    } else {
        assert!(err.contains("--features onnx"), "{err}");
    }
}

#[test]
fn run_trains_the_adapter_once_and_leaves_a_complete_run_folder() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let runs = dir.path().join("runs");
    let run = |seed: &str| {
        let out = bin()
            .args([
                "run",
                "--task",
                "pick the cube",
                "--seed",
                seed,
                "--max-attempts",
                "3",
            ])
            .args(["--adapter-samples", "800", "--data"])
            .arg(&data)
            .arg("--out")
            .arg(&runs)
            .output()
            .unwrap();
        assert_succeeded(&out);
        (
            String::from_utf8(out.stdout).unwrap(),
            String::from_utf8(out.stderr).unwrap(),
        )
    };
    let (stdout, stderr) = run("2");
    assert!(stderr.contains("collecting 800 samples"), "{stderr}");
    let model = data.join("adapters/ur3-bimanual/third-person");
    assert!(model.join("model.json").exists());
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("metrics.json")).unwrap())
            .unwrap();
    assert_eq!(metrics["joints"].as_array().unwrap().len(), 14);
    assert!(metrics["fit_time_s"].as_f64().unwrap() > 0.0);
    assert!(model.join("collection/train.csv").exists());

    // The last line of standard output is the run folder.
    let folder = Path::new(stdout.lines().last().unwrap().trim()).to_path_buf();
    assert!(folder.starts_with(&runs), "{folder:?}");
    for f in ["config.json", "plan.json", "journal.jsonl", "summary.json"] {
        assert!(folder.join(f).exists(), "{f} missing");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["task"], "pick_cube");
    assert_eq!(summary["embodiment"], "ur3-bimanual");
    assert_eq!(summary["seed"], 2);
    assert!(summary["success"].is_boolean());
    let attempts = summary["attempts"].as_u64().unwrap();
    assert!((1..=3).contains(&attempts));
    let first = &summary["history"][0];
    assert_eq!(first["subtask"], "grasp the cube");
    let step = folder.join(first["folder"].as_str().unwrap());
    for f in [
        "prompt.txt",
        "video.mp4",
        "keypoints.json",
        "trajectory.json",
        "before.png",
        "after.png",
        "verdict.json",
    ] {
        assert!(step.join(f).exists(), "{f} missing in {step:?}");
    }
    let video = pa_video::read_mp4(&step.join("video.mp4")).unwrap();
    assert!(video.frames.len() > 20);
    assert_eq!(video.frames[0].width, 384);

    // The second run reuses the cached adapter.
    let (_, stderr) = run("3");
    assert!(!stderr.contains("collecting"), "{stderr}");

    // Two candidates judged by the stand-in critic, recorded as such.
    let out = bin()
        .args(["run", "--task", "push the cube", "--seed", "1"])
        .args([
            "--max-attempts",
            "3",
            "--candidates",
            "2",
            "--critic",
            "standin@1.0",
        ])
        .args(["--record", "minimal", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&runs)
        .output()
        .unwrap();
    assert_succeeded(&out);
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("physical-agent report"), "{stdout}");
    let judged: Vec<serde_json::Value> = walk_files(&runs)
        .into_iter()
        .filter(|f| f.ends_with("candidates.json"))
        .map(|f| serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap())
        .collect();
    assert!(!judged.is_empty(), "no step with candidates");
    for c in &judged {
        assert!(
            c["judge"]
                .as_str()
                .unwrap()
                .contains("stand-in critic of accuracy 1"),
            "{c}"
        );
        assert_eq!(c["threshold"], 0.8);
    }
    // Candidates the verifier accepted carry the critic's reason.
    let reasons: Vec<&str> = judged
        .iter()
        .flat_map(|c| c["rounds"].as_array().unwrap())
        .flat_map(|r| r["candidates"].as_array().unwrap())
        .filter(|k| k["accepted"] == true)
        .map(|k| k["reason"].as_str().unwrap())
        .collect();
    assert!(
        !reasons.is_empty() && reasons.iter().all(|r| r.contains("rehearsal")),
        "{judged:?}"
    );

    // Experiment 2 on one task, twice: the same results (timings aside), and
    // the second time every episode is taken from what the first left.
    let eval_dir = dir.path().join("exp2");
    let exp2 = || {
        let out = bin()
            .args([
                "eval",
                "exp2",
                "--tasks",
                "push_cube,pick_cube",
                "--episodes",
                "2",
                "--data",
            ])
            .arg(&data)
            .arg("--out")
            .arg(&eval_dir)
            .output()
            .unwrap();
        assert_succeeded(&out);
        let results: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(eval_dir.join("results.json")).unwrap())
                .unwrap();
        (String::from_utf8(out.stdout).unwrap(), results)
    };
    let (report, first) = exp2();
    assert!(report.contains("# Experiment 2"), "{report}");
    assert!(report.contains("Final success"), "{report}");
    assert!(
        report.contains("mean attempts over successes 2.25"),
        "{report}"
    );
    let episodes = first.as_array().unwrap();
    assert_eq!(episodes.len(), 4);
    assert!(eval_dir.join("results.csv").exists() && eval_dir.join("report.md").exists());
    let strip = |v: &serde_json::Value| {
        let mut v = v.clone();
        for e in v.as_array_mut().unwrap() {
            e.as_object_mut().unwrap().remove("wall_time_s");
        }
        v
    };
    let run_dirs = || walk_count(&eval_dir.join("runs"));
    let before = run_dirs();
    let (_, second) = exp2();
    assert_eq!(strip(&first), strip(&second));
    assert_eq!(run_dirs(), before, "the second run re-ran episodes");
    // Experiments record minimally: no videos, no run pages; the index
    // links each run's folder until `report` builds the pages.
    let index = std::fs::read_to_string(eval_dir.join("index.html")).unwrap();
    assert_eq!(index.matches("\">folder</a>").count(), 4, "{index}");
    let files = walk_files(&eval_dir.join("runs"));
    assert!(files.iter().any(|f| f.ends_with("keypoints.json")));
    assert!(
        !files
            .iter()
            .any(|f| f.ends_with(".mp4") || f.ends_with("report.html")),
        "{files:?}"
    );
    let rebuilt = bin().arg("report").arg(&eval_dir).output().unwrap();
    assert_succeeded(&rebuilt);
    let index = std::fs::read_to_string(eval_dir.join("index.html")).unwrap();
    assert_eq!(index.matches("report.html\">report</a>").count(), 4);
    let page = std::fs::read_to_string(
        walk_files(&eval_dir.join("runs"))
            .into_iter()
            .find(|f| f.ends_with("report.html"))
            .unwrap(),
    )
    .unwrap();
    assert!(page.contains("--record minimal"));

    // K = 1 against K = 4 candidates on the same seeds.
    let fa_dir = dir.path().join("first-attempt");
    let out = bin()
        .args([
            "eval",
            "first-attempt",
            "--tasks",
            "pick_cube",
            "--episodes",
            "2",
        ])
        .args(["--world-model-latency", "0.2", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&fa_dir)
        .output()
        .unwrap();
    assert_succeeded(&out);
    let comparison: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fa_dir.join("comparison.json")).unwrap())
            .unwrap();
    let rows = comparison.as_array().unwrap();
    let ks: Vec<u64> = rows
        .iter()
        .map(|r| r["candidates"].as_u64().unwrap())
        .collect();
    assert_eq!(ks, [1, 4, 4, 1, 4]);
    assert_eq!(rows[2]["method"], "iterative+k4+rehearsal");
    let ahead: Vec<bool> = rows
        .iter()
        .map(|r| r["generate_ahead"].as_bool().unwrap())
        .collect();
    assert_eq!(ahead, [false, false, false, true, true]);
    assert!(rows
        .iter()
        .all(|r| r["episodes"] == 2 && r["mean_wall_time_s"].as_f64().unwrap() >= 0.2));
    let report = std::fs::read_to_string(fa_dir.join("report.md")).unwrap();
    assert!(
        report.contains("| iterative+k4 | 4 | off | 2 |"),
        "{report}"
    );
    assert!(
        report.contains("| iterative+ahead | 1 | on | 2 |"),
        "{report}"
    );
    // Generating ahead makes the same decisions on the same seeds.
    let attempts = |i: usize| rows[i]["mean_attempts"].as_f64().unwrap();
    assert_eq!(attempts(0), attempts(3));
}

#[test]
fn eval_paper_recomputes_the_published_statistics() {
    let out = bin().args(["eval", "paper"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("F(4, 60) = 5.04, p = 0.0014"), "{text}");
    assert!(text.contains("F(2, 36) = 2.01, p = 0.1485"), "{text}");
    assert!(text.contains("mean attempts over successes 2.25"), "{text}");
    assert!(text.contains("mean attempts over successes 2.75"), "{text}");
}

/// Number of summary.json files below `dir`.
fn walk_count(dir: &Path) -> usize {
    let mut n = 0;
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = entry.path();
        if p.is_dir() {
            n += walk_count(&p);
        } else if p.file_name().is_some_and(|f| f == "summary.json") {
            n += 1;
        }
    }
    n
}

/// Every file under `dir`.
fn walk_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = entry.path();
        if p.is_dir() {
            files.extend(walk_files(&p));
        } else {
            files.push(p);
        }
    }
    files
}

#[test]
fn adapter_eval_scores_the_detector_and_writes_a_two_colour_overlay() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("collection");
    let model = dir.path().join("model.json");
    let out = dir.path().join("eval");
    assert_succeeded(
        &bin()
            .args(["adapter", "collect", "--samples", "300", "--out"])
            .arg(&data)
            .output()
            .unwrap(),
    );
    assert_succeeded(
        &bin()
            .args(["adapter", "train", "--data"])
            .arg(&data)
            .arg("--out")
            .arg(&model)
            .output()
            .unwrap(),
    );
    let run = bin()
        .args(["adapter", "eval", "--frames", "5", "--data"])
        .arg(&data)
        .arg("--model")
        .arg(&model)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_succeeded(&run);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    let keypoints = report["keypoints"].as_array().unwrap();
    assert_eq!(keypoints.len(), 14);
    // The marker detector finds visible keypoints within a few pixels.
    for k in keypoints {
        assert!(k["detected_fraction"].as_f64().unwrap() > 0.8, "{k}");
        assert!(k["median_px"].as_f64().unwrap() < 2.0, "{k}");
    }
    assert_eq!(report["joint_mae"].as_array().unwrap().len(), 14);
    let overlay = pa_video::read_mp4(&out.join("overlay.mp4")).unwrap();
    assert_eq!(overlay.frames.len(), 5);
    // A model that is not there is named.
    let wrong = bin()
        .args(["adapter", "eval", "--data"])
        .arg(&data)
        .arg("--model")
        .arg(dir.path().join("missing.json"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!wrong.status.success());
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("missing.json"));
}

#[cfg(not(feature = "rerun"))]
#[test]
fn rerun_without_the_feature_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["run", "--task", "pick the cube", "--rerun"])
        .arg(dir.path().join("r.rrd"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--features rerun"));
}

#[test]
fn export_without_the_feature_says_how_to_get_it() {
    if cfg!(feature = "lerobot") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["export", "lerobot"])
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("d"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--features lerobot"));
}

#[test]
fn confirm_asks_before_each_execution_on_standard_input() {
    // Reject the first video, write a new prompt for the second, execute
    // the third, then abort at the next step.
    let dir = tempfile::tempdir().unwrap();
    let mut child = bin()
        .args(["run", "--task", "pick the cube", "--confirm"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(dir.path().join("runs"))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"r the gripper would hit the table\np the right arm reaches the cube from above, slowly\ne\na\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert_eq!(err.matches("--- about to execute").count(), 4, "{err}");
    let run = std::fs::read_dir(dir.path().join("runs"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let h = summary["history"].as_array().unwrap();
    assert!(h[0]["reason"]
        .as_str()
        .unwrap()
        .contains("the gripper would hit the table"));
    assert_eq!(h[0]["executed"], false);
    assert_eq!(h[1]["executed"], false);
    let prompt = std::fs::read_to_string(
        run.join(h[2]["folder"].as_str().unwrap())
            .join("prompt.txt"),
    )
    .unwrap();
    assert_eq!(prompt, "the right arm reaches the cube from above, slowly");
    assert_eq!(h[2]["executed"], true);
    assert_eq!(summary["executions"], 1);
    assert_eq!(summary["ending"], "aborted");
    let journal = std::fs::read_to_string(run.join("journal.jsonl")).unwrap();
    assert!(
        journal.contains("\"decision\":\"reject\"")
            && journal.contains("\"decision\":\"edit_prompt\"")
    );
}

/// `prompts` shows every template a run uses, the same ones `prompts
/// --out` writes to start editing from.
#[test]
fn prompts_lists_every_template_it_writes() {
    let out = bin().arg("prompts").output().unwrap();
    assert_succeeded(&out);
    let listed = String::from_utf8(out.stdout).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .arg("prompts")
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert_succeeded(&out);
    let written = String::from_utf8(out.stdout).unwrap();
    assert_eq!(written.lines().count(), 6, "{written}");
    for path in written.lines() {
        let file = Path::new(path).file_name().unwrap().to_str().unwrap();
        let text = std::fs::read_to_string(path).unwrap();
        assert!(
            listed.contains(&format!("==> {file} <==\n{text}")),
            "{file} is written but not listed"
        );
    }
    assert!(listed.contains("==> critic.md <=="));
}
