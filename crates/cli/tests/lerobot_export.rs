//! `export lerobot` on an experiment's runs, read back by pyarrow and
//! pandas (and PyAV for the videos), which share no code with the writer:
//! columns, shapes, frame counts, fps and the episode index agree, every
//! frame's task is its instruction as LeRobot looks it up, and the
//! statistics have LeRobot's names, shapes and quantiles.
//!
//! Needs the `lerobot` feature, and `python3` with `pyarrow`, `pandas`
//! (and `av`); without them the test says so and passes, unless
//! `PHYSICAL_AGENT_REQUIRE_PYARROW` is set (CI sets it once the install
//! worked). Where LeRobot itself can be imported (by `python3`, or the
//! Python `PHYSICAL_AGENT_LEROBOT_PYTHON` names), its `LeRobotDataset`
//! loads the export too; `PHYSICAL_AGENT_REQUIRE_LEROBOT` makes that
//! required.
#![cfg(feature = "lerobot")]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::common;
use common::ok;

fn reader_available() -> bool {
    pa_testkit::python::python_can_import(
        "pyarrow.parquet, pandas, av",
        "PHYSICAL_AGENT_REQUIRE_PYARROW",
        "pip install pyarrow pandas av",
    )
}

fn peer(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/peers")
        .join(name)
}

/// The Python that can import LeRobot (`PHYSICAL_AGENT_LEROBOT_PYTHON`, or
/// `python3`), if there is one here.
fn lerobot_python() -> Option<String> {
    let python =
        std::env::var("PHYSICAL_AGENT_LEROBOT_PYTHON").unwrap_or_else(|_| "python3".into());
    let loads = Command::new(&python)
        .arg(peer("load_lerobot.py"))
        .arg("--check")
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !loads {
        assert!(
            std::env::var_os("PHYSICAL_AGENT_REQUIRE_LEROBOT").is_none(),
            "{python} cannot import lerobot, which is required here (PHYSICAL_AGENT_REQUIRE_LEROBOT is set)"
        );
        eprintln!(
            "skipped LeRobot's own loader: {python} cannot import lerobot \
             (pip install \"lerobot[dataset]\" into a Python 3.12+, named by PHYSICAL_AGENT_LEROBOT_PYTHON)"
        );
    }
    loads.then_some(python)
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
}

fn read(dataset: &Path) -> serde_json::Value {
    let out = Command::new("python3")
        .arg(peer("read_lerobot.py"))
        .arg(dataset)
        .output()
        .unwrap();
    serde_json::from_str(&ok(&out)).unwrap()
}

#[test]
fn an_experiments_runs_export_as_a_dataset_that_pyarrow_and_pyav_read_back() {
    if !reader_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    ok(&bin()
        .args(["eval", "exp1", "--tasks", "push_cube,pick_cube"])
        .args([
            "--methods",
            "iterative",
            "--episodes",
            "4",
            "--record",
            "full",
        ])
        .args(["--adapter-samples", "400", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(&exp)
        .output()
        .unwrap());
    let results: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(exp.join("results.json")).unwrap()).unwrap();
    let executed = results
        .iter()
        .filter(|r| r["executions"].as_u64().unwrap() > 0)
        .count();
    let successes = results.iter().filter(|r| r["success"] == true).count();

    let dataset = dir.path().join("dataset");
    let said = ok(&bin()
        .args(["export", "lerobot"])
        .arg(&exp)
        .arg("--out")
        .arg(&dataset)
        .output()
        .unwrap());
    assert!(said.contains(&format!("{executed} episodes")), "{said}");
    let d = read(&dataset);
    assert_eq!(d["codebase_version"], "v3.0");
    assert_eq!(d["fps"], 16);
    let episodes = d["total_episodes"].as_u64().unwrap() as usize;
    assert_eq!(episodes, executed);
    // Seeds 1-4 of both tasks: runs with several executions (pick_cube's
    // 10 attempts), runs with one, and runs that never executed.
    assert!(episodes >= 4, "{episodes} episodes");
    assert_eq!(
        d["data_columns"],
        serde_json::json!([
            "observation.state",
            "action",
            "timestamp",
            "frame_index",
            "episode_index",
            "index",
            "task_index"
        ])
    );
    assert_eq!(d["data_types"]["observation.state"], "list<element: float>");
    assert_eq!(d["data_types"]["index"], "int64");
    // The UR3 pair: 14 joints (6 and a gripper per arm), named.
    assert_eq!(d["state_lengths"], serde_json::json!([14]));
    assert_eq!(d["action_lengths"], serde_json::json!([14]));
    assert_eq!(d["state_names"].as_array().unwrap().len(), 14);
    assert_eq!(d["rows"], d["total_frames"]);
    assert_eq!(d["frames_per_episode"], d["episode_lengths"]);
    assert_eq!(d["timestamps_ok"], true);
    assert_eq!(d["index_ok"], true);
    // Each episode's rows are where the episode table says.
    let mut from = 0;
    for k in 0..episodes {
        let range = &d["episode_ranges"][k.to_string()];
        let length = d["episode_lengths"][k.to_string()].as_u64().unwrap();
        assert_eq!(range[0], from);
        assert_eq!(range[1].as_u64().unwrap(), from + length);
        from += length;
    }
    let tasks = d["tasks"]["task"].as_array().unwrap();
    assert_eq!(tasks.len(), 2);
    assert!(tasks.contains(&serde_json::json!("push the cube")));
    // Every episode's video has as many frames as its rows, at the rate.
    let key = d["video_keys"][0].as_str().unwrap();
    assert_eq!(key, "observation.images.third_person");
    // The UR3 pair's third-person camera: 384 x 384 pixels.
    assert_eq!(d["video_shapes"][0], serde_json::json!([384, 384, 3]));
    for k in 0..episodes {
        let v = &d["videos"][k.to_string()];
        assert_eq!(
            v["frames"],
            d["episode_lengths"][k.to_string()],
            "episode {k}"
        );
        assert_eq!(
            (v["width"].as_u64(), v["height"].as_u64()),
            (Some(384), Some(384))
        );
        assert_eq!(v["fps"], 16.0);
    }
    // The tasks table as LeRobot reads it: pandas gives the instructions as
    // the index, a row per task_index in order, and every frame's
    // task_index names its episode's instruction.
    assert_eq!(d["task_table_columns"], serde_json::json!(["task_index"]));
    assert_eq!(d["tasks_in_order"], true);
    let texts = d["task_table_index"].as_array().unwrap();
    assert_eq!(texts, tasks);
    assert_eq!(d["frames_whose_task_is_the_episodes"], d["total_frames"]);
    for k in 0..episodes {
        let task = &d["episode_tasks"][k];
        assert_eq!(d["frame_tasks"][k.to_string()], *task, "episode {k}");
        assert!(texts.contains(&task[0]), "episode {k}: {task}");
    }
    // Statistics of every feature, as LeRobot's compute_stats writes them:
    // the quantiles in order within min and max, and (but for the
    // camera's) what numpy finds in the data.
    assert_eq!(d["stats_keys"], d["feature_keys"]);
    let names = serde_json::json!([
        "count", "max", "mean", "min", "q01", "q10", "q50", "q90", "q99", "std"
    ]);
    for (feature, s) in d["stats"].as_object().unwrap() {
        assert_eq!(s["keys"], names, "{feature}");
        assert_eq!(s["ordered"], true, "{feature}: {s}");
        let shape = match feature.as_str() {
            "observation.state" | "action" => serde_json::json!([14]),
            f if f == key => serde_json::json!([3, 1, 1]),
            _ => serde_json::json!([1]),
        };
        for (stat, got) in s["shapes"].as_object().unwrap() {
            let want = if stat == "count" {
                serde_json::json!([1])
            } else {
                shape.clone()
            };
            assert_eq!(*got, want, "{feature} {stat}");
        }
        if feature != key {
            assert_eq!(s["match_data"], true, "{feature}");
        }
    }

    // LeRobot's own loader, where it is installed, gives each frame the
    // instruction as its task.
    if let Some(python) = lerobot_python() {
        let out = Command::new(&python)
            .arg(peer("load_lerobot.py"))
            .arg(&dataset)
            .output()
            .unwrap();
        let l: serde_json::Value = serde_json::from_str(&ok(&out)).unwrap();
        assert_eq!(l["num_episodes"], d["total_episodes"]);
        assert_eq!(l["num_frames"], d["total_frames"]);
        assert_eq!(l["fps"], 16);
        assert_eq!(l["image_shapes"], serde_json::json!([[3, 384, 384]]));
        let frames = l["frames"].as_array().unwrap();
        assert_eq!(frames.len() as u64, d["total_frames"].as_u64().unwrap());
        for f in frames {
            let episode = f[1].as_u64().unwrap() as usize;
            assert_eq!(f[0], d["episode_tasks"][episode][0], "{f}");
        }
        for q in ["q01", "q99"] {
            assert!(l["stats_keys"]["action"]
                .as_array()
                .unwrap()
                .contains(&serde_json::json!(q)));
        }
    }

    // Only the successful runs, and at another rate.
    let only = dir.path().join("successful");
    let said = ok(&bin()
        .args(["export", "lerobot"])
        .arg(&exp)
        .args(["--successful-only", "--fps", "8", "--out"])
        .arg(&only)
        .output()
        .unwrap());
    assert!(said.contains(&format!("{successes} episodes")), "{said}");
    let s = read(&only);
    assert_eq!(s["fps"], 8);
    assert_eq!(s["total_episodes"].as_u64().unwrap() as usize, successes);

    // A dataset folder is never written over; runs without the camera
    // during execution (a minimal record) are named, not exported.
    let again = bin()
        .args(["export", "lerobot"])
        .arg(&exp)
        .arg("--out")
        .arg(&dataset)
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("already holds a dataset"));
    let minimal = dir.path().join("minimal");
    ok(&bin()
        .args([
            "eval",
            "exp1",
            "--tasks",
            "push_cube",
            "--methods",
            "single",
        ])
        .args(["--episodes", "1", "--adapter-samples", "400", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(&minimal)
        .output()
        .unwrap());
    let refused = bin()
        .args(["export", "lerobot"])
        .arg(&minimal)
        .arg("--out")
        .arg(dir.path().join("none"))
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(e.contains("--record full"), "{e}");
}
