//! The whole loop in the simulated world with real model protocols: an
//! OpenAI-compatible reasoner and a Replicate world model serving real
//! H.264 MP4s, both local servers started here.

use crate::common;

use std::path::Path;
use std::process::Command;

use std::sync::{Arc, Mutex};

use common::{chat, imagined_mp4, replicate_serving};
use pa_testkit::{FakeServer, Reply};
use serde_json::{json, Value};

const OPENAI_KEY: &str = "sk-loop-test-8f2b9c1d";
const REPLICATE_KEY: &str = "r8_loop_test_77aa11";

#[test]
fn the_loop_runs_to_the_end_with_an_openai_reasoner_and_a_replicate_world_model() {
    let dir = tempfile::tempdir().unwrap();
    let (video, names) = imagined_mp4(dir.path());
    let plan = json!({"subtasks": names.iter().map(|n| json!({"name": n, "description": format!("{n}, carefully")})).collect::<Vec<_>>()});
    let judged = Arc::new(Mutex::new(0usize));
    let j2 = judged.clone();
    let vlm = FakeServer::start(move |r, _| {
        assert_eq!(r.path, "/v1/chat/completions");
        assert_eq!(
            r.header("authorization"),
            Some(format!("Bearer {OPENAI_KEY}").as_str())
        );
        let body = r.json().to_string();
        if body.contains("Before:") {
            let mut n = j2.lock().unwrap();
            *n += 1;
            // The first judgement is prose: the loop must re-ask, not fail.
            if *n == 1 {
                chat("It looks like it worked.")
            } else {
                chat(r#"{"verdict": "continue", "reason": "the step is done"}"#)
            }
        } else if body.contains("image-to-video") {
            chat(r#"{"prompt": "Static camera. The right arm moves its gripper to the red cube."}"#)
        } else {
            chat(&format!("```json\n{plan}\n```"))
        }
    });
    let replicate = replicate_serving(video, REPLICATE_KEY);

    let config = dir.path().join("models.toml");
    std::fs::write(
        &config,
        format!(
            "[reasoner]\nprovider = \"openai\"\nmodel = \"gpt-4o\"\nbase_url = \"{}/v1\"\napi_key_env = \"TEST_OPENAI_KEY\"\n\n[world_model]\nprovider = \"replicate\"\nbase_url = \"{}\"\napi_key_env = \"TEST_REPLICATE_KEY\"\n[world_model.video]\npoll_interval_s = 0.05\n",
            vlm.url(),
            replicate.url()
        ),
    )
    .unwrap();
    let runs = dir.path().join("runs");
    let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args([
            "run",
            "--task",
            "pick the cube",
            "--seed",
            "1",
            "--max-attempts",
            "3",
        ])
        .args(["--adapter-samples", "800", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(&runs)
        .arg("--config")
        .arg(&config)
        .env("TEST_OPENAI_KEY", OPENAI_KEY)
        .env("TEST_REPLICATE_KEY", REPLICATE_KEY)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    let folder = Path::new(stdout.lines().last().unwrap().trim()).to_path_buf();

    let read = |f: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(folder.join(f)).unwrap()).unwrap()
    };
    let summary = read("summary.json");
    assert_eq!(summary["ending"], "plan_completed", "{summary}");
    let history = summary["history"].as_array().unwrap();
    assert_eq!(history.len(), names.len());
    assert!(history
        .iter()
        .all(|s| s["executed"] == true && s["verdict"] == "continue"));
    let config = read("config.json");
    assert_eq!(config["reasoner"], "openai:gpt-4o");
    assert_eq!(
        config["world_model"],
        "replicate:wan-video/wan-2.2-i2v-fast"
    );

    // Every model call is in the record, in order, with its latency.
    let calls: Vec<Value> = std::fs::read_to_string(folder.join("model_calls.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let purposes: Vec<&str> = calls
        .iter()
        .map(|c| c["call"]["purpose"].as_str().unwrap())
        .collect();
    let mut expected = vec!["plan"];
    for k in 0..names.len() {
        expected.extend(["video_prompt", "generate", "judge"]);
        if k == 0 {
            expected.push("judge (re-ask)");
        }
    }
    assert_eq!(purposes, expected);
    assert!(calls
        .iter()
        .all(|c| c["call"]["latency_s"].as_f64().unwrap() >= 0.0));
    let generate = calls
        .iter()
        .find(|c| c["call"]["purpose"] == "generate")
        .unwrap();
    assert_eq!(generate["call"]["answer"]["status"], "succeeded");
    assert!(generate["call"]["answer"]["frames"].as_u64().unwrap() > 10);
    for step in history {
        let f = folder.join(step["folder"].as_str().unwrap());
        for file in [
            "before.png",
            "prompt.txt",
            "video.mp4",
            "trajectory.json",
            "after.png",
            "verdict.json",
        ] {
            assert!(f.join(file).exists(), "{file} missing in {f:?}");
        }
    }
    let prompt = std::fs::read_to_string(
        folder
            .join(history[0]["folder"].as_str().unwrap())
            .join("prompt.txt"),
    )
    .unwrap();
    assert!(prompt.contains("red cube"));

    // No key anywhere in the run folder or the output.
    for entry in walk(&folder) {
        let bytes = std::fs::read(&entry).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            !text.contains(OPENAI_KEY) && !text.contains(REPLICATE_KEY),
            "a key leaked into {entry:?}"
        );
    }
    assert!(!stderr.contains(OPENAI_KEY) && !stdout.contains(REPLICATE_KEY));
}

#[test]
fn a_missing_key_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args([
            "run",
            "--task",
            "pick the cube",
            "--reasoner",
            "anthropic",
            "--data",
        ])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(dir.path().join("runs"))
        .env_remove("ANTHROPIC_API_KEY")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("ANTHROPIC_API_KEY"), "{stderr}");
    assert!(
        !dir.path().join("data").exists(),
        "work started before the key check"
    );
    assert!(!dir.path().join("runs").exists());
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_vlm_plans_and_judges_against_the_simulated_world() {
    let dir = tempfile::tempdir().unwrap();
    let vlm = FakeServer::start(|r, _| {
        let body = r.json().to_string();
        if body.contains("Before:") {
            chat(r#"{"verdict": "continue", "reason": "looks done"}"#)
        } else if body.contains("image-to-video") {
            chat(r#"{"prompt": "The right gripper grips the red block."}"#)
        } else {
            chat(
                r#"{"subtasks": [{"name": "Grip the red block", "description": "close the right gripper on it"}, {"name": "Raise the block", "description": "lift it 15 cm"}]}"#,
            )
        }
    });
    let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args([
            "run",
            "--task",
            "pick the cube",
            "--seed",
            "3",
            "--max-attempts",
            "2",
            "--noise",
            "0",
        ])
        .args([
            "--reasoner",
            "openai",
            "--reasoner-model",
            "qwen2.5-vl",
            "--reasoner-base-url",
        ])
        .arg(format!("{}/v1", vlm.url()))
        .args(["--adapter-samples", "800", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(dir.path().join("runs"))
        .env_remove("OPENAI_API_KEY")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let folder = Path::new(stdout.lines().last().unwrap().trim()).to_path_buf();
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["ending"], "plan_completed", "{summary}");
    let history = summary["history"].as_array().unwrap();
    assert_eq!(history[0]["subtask"], "Grip the red block");
    // The simulated world model understood the VLM's own words.
    assert!(history.iter().all(|s| s["executed"] == true), "{summary}");
    assert!(summary["success"].is_boolean());
    // A local server needs no key, and none was sent.
    assert!(vlm
        .requests()
        .iter()
        .all(|r| r.header("authorization").is_none()));
}

#[test]
fn an_experiment_with_a_hosted_world_model_keeps_to_its_rate_across_episodes_in_flight() {
    let dir = tempfile::tempdir().unwrap();
    let (video, _) = imagined_mp4(dir.path());
    let arrivals = Arc::new(Mutex::new(Vec::new()));
    let seen = arrivals.clone();
    let base = Arc::new(Mutex::new(String::new()));
    let b2 = base.clone();
    let replicate = FakeServer::start(move |r, i| {
        seen.lock().unwrap().push(std::time::Instant::now());
        let url = b2.lock().unwrap().clone();
        match (r.method.as_str(), r.route()) {
            ("POST", p) if p.ends_with("/predictions") => Reply::json(
                201,
                json!({"id": format!("p{i}"), "status": "starting", "urls": {"get": format!("{url}/v1/predictions/p{i}")}}),
            ),
            ("GET", p) if p.starts_with("/v1/predictions/") => Reply::json(
                200,
                json!({"id": p.rsplit('/').next(), "status": "succeeded", "output": format!("{url}/files/video.mp4")}),
            ),
            ("GET", "/files/video.mp4") => Reply::bytes(200, "video/mp4", video.clone()),
            _ => Reply::json(404, json!({"detail": "Not found."})),
        }
    });
    *base.lock().unwrap() = replicate.url();
    let config = dir.path().join("models.toml");
    // 600 requests a minute: one every 0.1 s for all episodes together.
    std::fs::write(
        &config,
        format!(
            "[world_model]\nprovider = \"replicate\"\nbase_url = \"{}\"\napi_key_env = \"TEST_REPLICATE_KEY\"\nrequests_per_minute = 600\n[world_model.video]\npoll_interval_s = 0.05\n",
            replicate.url()
        ),
    )
    .unwrap();
    let eval_dir = dir.path().join("exp");
    let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args([
            "eval",
            "exp1",
            "--tasks",
            "pick_cube",
            "--methods",
            "single",
        ])
        .args(["--episodes", "4", "--concurrency", "4"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(&eval_dir)
        .arg("--config")
        .arg(&config)
        .env("TEST_REPLICATE_KEY", REPLICATE_KEY)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let results: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(eval_dir.join("results.json")).unwrap())
            .unwrap();
    assert_eq!(results.len(), 4);
    for r in &results {
        let config: Value = serde_json::from_str(
            &std::fs::read_to_string(Path::new(r["run_dir"].as_str().unwrap()).join("config.json"))
                .unwrap(),
        )
        .unwrap();
        assert_eq!(
            config["world_model"],
            "replicate:wan-video/wan-2.2-i2v-fast"
        );
    }
    let t = arrivals.lock().unwrap().clone();
    // Each episode submits, polls and downloads at least once.
    assert!(t.len() >= 12, "{} requests", t.len());
    for pair in t.windows(2) {
        let gap = pair[1] - pair[0];
        assert!(
            gap >= std::time::Duration::from_millis(80),
            "requests {gap:?} apart"
        );
    }
    // Episodes with another world model are other episodes: a folder run
    // with the stand-ins is not resumed with this one.
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(eval_dir.join("shard.json")).unwrap())
            .unwrap();
    assert!(manifest["config"]["settings"]["models"]
        .as_str()
        .unwrap()
        .contains("replicate"));
}
