//! Pages built from run and evaluation folders on disk, including ones a
//! crash left unfinished.

use std::path::Path;

use pa_core::{Image, Video};
use serde_json::json;

fn write(path: &Path, value: serde_json::Value) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, serde_json::to_string(&value).unwrap()).unwrap();
}

/// A complete `config.json` as a run writes it.
fn config(instruction: &str) -> serde_json::Value {
    json!({"format_version": 2, "task": "pick_cube", "instruction": instruction, "seed": 3,
           "max_attempts": 10, "speed_scale": 1.0, "embodiment": "ur3-bimanual",
           "view": "third-person", "reasoner": "oracle", "world_model": "imagination",
           "robot": "simulated"})
}

/// A step folder with a real video and keypoints, but no overlay yet.
fn step(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("prompt.txt"), "the <left> arm grasps").unwrap();
    let video = Video {
        frames: vec![Image::filled(32, 32, [30, 30, 30]); 4],
        fps: 16.0,
    };
    pa_video::write_mp4(&video, &dir.join("video.mp4")).unwrap();
    write(
        &dir.join("keypoints.json"),
        json!(vec![vec![Some([5.0, 5.0]), Some([20.0, 20.0])]; 4]),
    );
    write(
        &dir.join("verdict.json"),
        json!({"kind": "retry", "reason": "missed"}),
    );
}

#[test]
fn an_unfinished_run_shows_what_was_recorded() {
    let root = tempfile::tempdir().unwrap();
    let run = root.path().join("run");
    write(&run.join("config.json"), config("pick the cube"));
    write(
        &run.join("plans/plan_01.json"),
        json!({"instruction": "pick the cube", "subtasks": [{"name": "grasp the cube", "description": "close on it"}]}),
    );
    step(&run.join("attempt_01/step_1_grasp_the_cube"));
    let page = pa_report::write_run_report(&run, Some(&[(0, 1)])).unwrap();
    let html = std::fs::read_to_string(page).unwrap();
    assert!(html.contains("unfinished"));
    assert!(html.contains("grasp the cube") && html.contains("close on it"));
    assert!(
        html.contains("the &lt;left&gt; arm grasps"),
        "prompts are escaped"
    );
    assert_eq!(
        html.matches("<video").count(),
        2,
        "the video and its overlay"
    );
    assert!(html.contains("data:video/mp4;base64,"));
    // The overlay was drawn for the older run.
    assert!(run
        .join("attempt_01/step_1_grasp_the_cube/overlay.mp4")
        .exists());
    assert!(
        !html.contains("src=\"attempt_"),
        "nothing refers to files beside the page"
    );
}

#[test]
fn a_folder_that_is_not_a_run_is_refused() {
    let root = tempfile::tempdir().unwrap();
    let e = pa_report::write_run_report(root.path(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a run folder"), "{e}");
    let e = pa_report::write_eval_report(root.path(), &|_| None, pa_report::RunPages::BuildMissing)
        .unwrap_err()
        .to_string();
    assert!(e.contains("results.json"), "{e}");
}

#[test]
fn a_broken_or_newer_run_folder_is_an_error_naming_its_file() {
    let root = tempfile::tempdir().unwrap();
    let run = root.path().join("run");
    // A field renamed: an error, not a page of zeros.
    let mut c = config("pick the cube");
    let seed = c.as_object_mut().unwrap().remove("seed").unwrap();
    c["random_seed"] = seed;
    write(&run.join("config.json"), c.clone());
    let e = pa_report::write_run_report(&run, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("config.json") && e.contains("seed"), "{e}");
    c["seed"] = 3.into();
    c["format_version"] = 99.into();
    write(&run.join("config.json"), c);
    let e = pa_report::write_run_report(&run, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("format version 99"), "{e}");
}

#[test]
fn an_evaluation_index_links_every_episode_and_writes_missing_pages() {
    let root = tempfile::tempdir().unwrap();
    let eval = root.path().join("exp");
    let run = eval.join("runs/iterative/pick_cube/third-person/20261212T000000Z-pick_cube");
    write(&run.join("config.json"), config("pick the cube"));
    write(
        &run.join("summary.json"),
        json!({"task": "pick_cube", "instruction": "pick the cube", "embodiment": "ur3-bimanual",
               "seed": 1, "first_attempt_success": true, "success": true, "attempts": 1, "executions": 2, "ending": "plan_completed", "wall_time_s": 1.5,
               "history": [{"attempt": 1, "subtask": "grasp the cube", "verdict": "continue", "reason": "held",
                            "executed": true, "folder": "attempt_01/step_1", "wall_time_s": 1.0, "started_s": 0.1,
                            "stage_times_s": [["generate", 0.6], ["execute", 0.4]]}]}),
    );
    step(&run.join("attempt_01/step_1"));
    write(
        &eval.join("results.json"),
        json!([{"method": "iterative", "task": "pick_cube", "embodiment": "ur3-bimanual", "view": "third-person",
                "seed": 1, "success": true, "attempts": 1, "first_attempt_success": true, "executions": 2,
                "wall_time_s": 1.5, "run_dir": run.display().to_string()},
               {"method": "iterative", "task": "pick_cube", "embodiment": "ur3-bimanual", "view": "third-person",
                "seed": 2, "success": false, "attempts": 3, "first_attempt_success": false, "executions": 3,
                "wall_time_s": 2.0, "run_dir": "/nowhere/runs/gone"}]),
    );
    std::fs::write(
        eval.join("report.md"),
        "# Experiment\n\n| a | b |\n|---|---|\n| 1 | 2 |\n",
    )
    .unwrap();
    let index = pa_report::write_eval_report(
        &eval,
        &|name| (name == "ur3-bimanual").then(|| vec![(0, 1)]),
        pa_report::RunPages::BuildMissing,
    )
    .unwrap();
    let html = std::fs::read_to_string(index).unwrap();
    assert!(
        html.contains("<table>") && html.contains("<td>2</td>"),
        "report.md tables are rendered"
    );
    assert!(
        html.contains(
            "href=\"runs/iterative/pick_cube/third-person/20261212T000000Z-pick_cube/report.html\""
        ),
        "{html}"
    );
    assert!(
        html.contains("missing"),
        "a moved episode is marked, not a broken link"
    );
    let page = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(
        page.contains("generate: 0.60 s"),
        "the timeline shows the stages"
    );
    assert!(page.contains("badge success"));
}
