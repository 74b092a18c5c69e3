//! An experiment cut into shards (`--shard I/N`) and merged (`eval merge`)
//! gives what one unsharded run gives; shards that do not belong together
//! are refused.

use std::path::Path;
use std::process::{Command, Output};

use crate::common;
use common::{ok, results};

fn eval(data: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["eval", "exp1", "--tasks", "push_cube,pick_cube"])
        .args(["--methods", "single,iterative", "--episodes", "2"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(data)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn merge(out: &Path, shards: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["eval", "merge", "--out"])
        .arg(out)
        .args(shards)
        .output()
        .unwrap()
}

fn refused(o: &Output) -> String {
    assert!(!o.status.success(), "accepted");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn two_shards_merged_give_the_unsharded_results_and_strays_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let (whole, a, b, merged) = (
        dir.path().join("whole"),
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("merged"),
    );
    ok(&eval(&data, &whole, &[]));
    let first = eval(&data, &a, &["--shard", "0/2"]);
    ok(&first);
    let said = String::from_utf8_lossy(&first.stdout);
    assert!(
        said.contains("shard 0/2") && said.contains("eval merge"),
        "{said}"
    );
    // A shard writes its episodes, not the experiment's report.
    assert!(!a.join("results.json").exists());
    ok(&eval(&data, &b, &["--shard", "1/2"]));
    let episodes = |d: &Path| std::fs::read_dir(d.join("episodes")).unwrap().count();
    assert_eq!(episodes(&a) + episodes(&b), episodes(&whole));
    assert_eq!(episodes(&whole), 8);

    // One shard alone is missing the other's episodes.
    let e = refused(&merge(&merged, &[&a]));
    assert!(e.contains("4 of the experiment's 8 episodes"), "{e}");
    // The same shard twice.
    let e = refused(&merge(&merged, &[&a, &a]));
    assert!(e.contains("shard 0/2 is given twice"), "{e}");
    // A shard of another configuration.
    let other = dir.path().join("other");
    ok(&eval(&data, &other, &["--shard", "1/2", "--noise", "2"]));
    let e = refused(&merge(&merged, &[&a, &other]));
    assert!(
        e.contains("noise") && e.contains("different configurations"),
        "{e}"
    );
    // An episode in two shards: the unsharded run's folder holds all of them.
    let e = refused(&merge(&merged, &[&a, &whole]));
    assert!(e.contains("is in two shards"), "{e}");
    // Into one of the shards (it would lose its manifest).
    let e = refused(&merge(&a, &[&a, &b]));
    assert!(e.contains("is one of the shards"), "{e}");
    // Not an experiment's folder.
    let e = refused(&merge(&merged, &[&data]));
    assert!(e.contains("shard.json"), "{e}");

    // A folder of another configuration is not resumed into (its episodes
    // would pass for this one's); the same configuration resumes.
    let e = refused(&eval(&data, &whole, &["--noise", "2"]));
    assert!(
        e.contains("configured otherwise") && e.contains("noise"),
        "{e}"
    );
    ok(&eval(&data, &whole, &[]));

    ok(&merge(&merged, &[&b, &a]));
    assert_eq!(results(&merged), results(&whole));
    for f in ["results.csv", "report.md", "index.html"] {
        assert!(merged.join(f).exists(), "{f} missing");
    }
    let report = |d: &Path| std::fs::read_to_string(d.join("report.md")).unwrap();
    assert_eq!(report(&merged), report(&whole));
}

/// An experiment's folder written as its shards write it, with `outcome`
/// for each episode: what `eval merge` takes.
fn shard_of(
    dir: &Path,
    experiment: &str,
    methods: &[&str],
    tasks: &[&str],
    episodes: usize,
    outcome: &dyn Fn(&pa_eval::sweep::EpisodeKey) -> pa_eval::experiment::Outcome,
) {
    use pa_eval::experiment::{EpisodeResult, Outcome};
    use pa_eval::sweep::{episode_path, Shard, ShardManifest, SweepConfig, EPISODES_DIR};
    let config = SweepConfig {
        experiment: experiment.into(),
        methods: methods.iter().map(|m| m.to_string()).collect(),
        cells: vec![("ur3-bimanual".into(), "third-person".into())],
        tasks: tasks.iter().map(|t| t.to_string()).collect(),
        episodes,
        noise: 1.0,
        latency: Default::default(),
        settings: Default::default(),
    };
    std::fs::create_dir_all(dir.join(EPISODES_DIR)).unwrap();
    let grid = config.grid();
    ShardManifest::new(&config, Shard::WHOLE, &grid)
        .write(dir)
        .unwrap();
    for key in &grid {
        let o = outcome(key);
        let success = o == Outcome::Success;
        let r = EpisodeResult {
            method: key.method.clone(),
            task: key.task.clone(),
            embodiment: key.embodiment.clone(),
            view: key.view.clone(),
            seed: key.seed,
            success,
            attempts: if success { 1 } else { 10 },
            first_attempt_success: success,
            executions: 1,
            wasted_executions: 0,
            ahead_dropped: 0,
            videos_generated: 1,
            wall_time_s: 1.0,
            run_dir: dir.join("runs"),
            outcome: Some(o),
        };
        std::fs::write(episode_path(dir, key), serde_json::to_string(&r).unwrap()).unwrap();
    }
}

/// Fails unless the command failed with a message (exit 1, not a panic's 101).
fn failed_clearly(o: &Output) -> String {
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!e.contains("panicked"), "{e}");
    e
}

#[test]
fn degenerate_experiments_report_what_is_not_defined_and_errors_apart() {
    use pa_eval::experiment::Outcome;
    let dir = tempfile::tempdir().unwrap();
    let json = |d: &Path, f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(f)).unwrap()).unwrap()
    };
    let report = |d: &Path| std::fs::read_to_string(d.join("report.md")).unwrap();

    // Every episode succeeds: no variance, so no ANOVA (it panicked).
    let (shard, merged) = (dir.path().join("all"), dir.path().join("all_merged"));
    shard_of(
        &shard,
        "exp1",
        &["single", "iterative"],
        &["pick_cube", "push_cube"],
        2,
        &|_| Outcome::Success,
    );
    let said = ok(&merge(&merged, &[&shard]));
    assert!(said.contains("8 episodes; results in"), "{said}");
    let r = report(&merged);
    assert!(r.contains("One-way ANOVA of per-task success by configuration: not defined (every value is the same)"), "{r}");
    assert!(r.contains("| single | ur3-bimanual | third-person | 100% [34, 100] | 100% [34, 100] | 100.0% [100.0, 100.0] |"), "{r}");
    let stats = json(&merged, "statistics.json");
    assert_eq!(stats["anova"]["not_defined"], "every value is the same");
    assert_eq!(stats["configurations"][0]["tasks"][0]["successes"], 2);

    // One episode of one task with one method.
    let (shard, merged) = (dir.path().join("one"), dir.path().join("one_merged"));
    shard_of(&shard, "exp1", &["single"], &["pick_cube"], 1, &|_| {
        Outcome::Failure
    });
    ok(&merge(&merged, &[&shard]));
    let r = report(&merged);
    assert!(
        r.contains("not defined (ANOVA needs two groups or more, got 1)"),
        "{r}"
    );
    assert!(
        r.contains("not defined (a t interval needs two values or more, got 1)"),
        "{r}"
    );

    // Nothing solved in Experiment 2: no mean attempts, a flat curve.
    let (shard, merged) = (dir.path().join("none"), dir.path().join("none_merged"));
    shard_of(
        &shard,
        "exp2",
        &["iterative"],
        &["pick_cube", "push_cube"],
        1,
        &|_| Outcome::Failure,
    );
    ok(&merge(&merged, &[&shard]));
    let r = report(&merged);
    assert!(
        r.contains("mean attempts over successes not defined (no task was solved)"),
        "{r}"
    );
    let stats = json(&merged, "statistics.json");
    assert_eq!(
        stats[0]["trials"]["mean_attempts_over_successes"]["not_defined"],
        "no task was solved"
    );

    // Episodes that ended in an error: apart from failures, out of the
    // rates, listed, and the command says so with exit 1.
    let (shard, merged) = (dir.path().join("errors"), dir.path().join("errors_merged"));
    shard_of(
        &shard,
        "first-attempt",
        &["iterative", "iterative+k4"],
        &["pick_cube"],
        2,
        &|k| {
            if k.method == "iterative+k4" && k.seed == 2 {
                Outcome::Error {
                    kind: "policy".into(),
                    message: "no answer within 2 s".into(),
                }
            } else {
                Outcome::Success
            }
        },
    );
    let e = failed_clearly(&merge(&merged, &[&shard]));
    assert!(e.contains("1 of 4 episodes ended in an error"), "{e}");
    assert!(e.contains("iterative+k4, pick_cube, ur3-bimanual/third-person, seed 2: policy: no answer within 2 s"), "{e}");
    let comparison = json(&merged, "comparison.json");
    assert_eq!(comparison[1]["errors"], 1);
    assert_eq!(comparison[1]["episodes"], 1);
    assert_eq!(comparison[1]["final_success"][0], 1.0);
    let csv = std::fs::read_to_string(merged.join("results.csv")).unwrap();
    assert!(
        csv.contains(",2,error,policy,no answer within 2 s,false,"),
        "{csv}"
    );
    // Every episode of a method errored: its rates are not defined.
    let (shard, merged) = (
        dir.path().join("all_errors"),
        dir.path().join("all_errors_merged"),
    );
    shard_of(&shard, "exp1", &["single"], &["pick_cube"], 2, &|_| {
        Outcome::Error {
            kind: "reasoner".into(),
            message: "HTTP 500".into(),
        }
    });
    failed_clearly(&merge(&merged, &[&shard]));
    let r = report(&merged);
    assert!(
        r.contains("not defined (every episode ended in an error) (2 errors)"),
        "{r}"
    );
    assert!(
        r.contains("## Episodes that ended in an error (2 of 2; left out of every rate above)"),
        "{r}"
    );

    // A shard with nothing in it, an empty folder, a broken run folder.
    let (empty_shard, merged) = (
        dir.path().join("empty_shard"),
        dir.path().join("empty_merged"),
    );
    shard_of(
        &empty_shard,
        "exp1",
        &["single"],
        &["pick_cube"],
        1,
        &|_| Outcome::Success,
    );
    std::fs::remove_dir_all(empty_shard.join("episodes")).unwrap();
    let e = failed_clearly(&merge(&merged, &[&empty_shard]));
    assert!(e.contains("1 of the experiment's 1 episodes"), "{e}");
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let bin = || Command::new(env!("CARGO_BIN_EXE_physical-agent"));
    failed_clearly(&merge(&merged, &[&empty]));
    failed_clearly(&bin().arg("report").arg(&empty).output().unwrap());
    let broken = dir.path().join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("config.json"), "{\"seed\": ").unwrap();
    std::fs::write(broken.join("summary.json"), "[").unwrap();
    let e = failed_clearly(&bin().arg("report").arg(&broken).output().unwrap());
    assert!(e.contains("config.json"), "{e}");
}

#[test]
fn a_ray_address_that_does_not_answer_fails_in_seconds_with_nothing_trained() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    // One port that refuses, one that accepts and never answers.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let refused = format!("http://{}", closed.local_addr().unwrap());
    drop(closed);
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let silent_url = format!("http://{}", silent.local_addr().unwrap());
    for url in [refused, silent_url] {
        let started = std::time::Instant::now();
        let o = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
            .args(["eval", "exp1", "--tasks", "pick_cube", "--episodes", "1"])
            .args(["--ray", &url, "--shards", "2", "--data"])
            .arg(&data)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        let took = started.elapsed();
        let e = failed_clearly(&o);
        assert!(
            e.contains(&url[7..]) && e.contains("before any work starts"),
            "{e}"
        );
        assert!(took.as_secs_f64() < 4.0, "{took:?}: {e}");
        assert!(
            !data.exists() || std::fs::read_dir(&data).unwrap().count() == 0,
            "an adapter was trained"
        );
    }
}
