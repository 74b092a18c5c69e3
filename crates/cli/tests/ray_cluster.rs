//! `eval exp1 --ray URL --shards N` against a real Ray cluster: Ray's own
//! `ray.cluster_utils.Cluster` (PyPI `ray[default]`) with a head and a
//! worker node on this machine, token authentication on (Ray's default
//! since 2.61). The shards run as Ray jobs on the worker node, and the
//! merged results equal the unsharded run's; run again, the experiment
//! finds its finished jobs instead of submitting new ones, and a shard
//! whose episodes were lost is submitted again.
//!
//! Needs `python3` with `ray[default]`; without it the test says so and
//! passes, unless `PHYSICAL_AGENT_REQUIRE_RAY` is set (CI sets it once the
//! install worked).

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common;
use common::{ok, results};

fn ray_available() -> bool {
    pa_testkit::python::python_can_import(
        "ray.cluster_utils, aiohttp_cors",
        "PHYSICAL_AGENT_REQUIRE_RAY",
        "pip install 'ray[default]'",
    )
}

/// The cluster, shut down when dropped.
struct Cluster {
    child: Child,
    dashboard: String,
}

impl Cluster {
    fn start(temp: &Path, token: &str) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let mut child = Command::new("python3")
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/ray_cluster.py"))
            .arg(port.to_string())
            .arg(temp)
            .env("RAY_AUTH_MODE", "token")
            .env("RAY_AUTH_TOKEN", token)
            .env("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
            .env("RAY_TMPDIR", temp)
            .env("RAY_USAGE_STATS_ENABLED", "0")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let ready = lines.next().and_then(Result::ok);
        if ready.as_deref() != Some("ready") {
            let mut err = String::new();
            let _ = child.stderr.take().unwrap().read_to_string(&mut err);
            panic!("the Ray cluster did not start: {ready:?}\n{err}");
        }
        Self {
            child,
            dashboard: format!("http://127.0.0.1:{port}"),
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Closing its input shuts the cluster down; it is killed if it lingers.
        drop(self.child.stdin.take());
        let until = Instant::now() + Duration::from_secs(60);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        let _ = self.child.kill();
    }
}

fn eval(data: &Path, out: &Path, extra: &[&str], token: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["eval", "exp1", "--tasks", "push_cube,pick_cube"])
        .args(["--methods", "single,iterative", "--episodes", "2"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(data)
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("RAY_AUTH_TOKEN", token)
        .output()
        .unwrap()
}

#[test]
fn shards_run_as_ray_jobs_merge_into_the_unsharded_results_and_resume() {
    if !ray_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let (whole, on_ray) = (dir.path().join("whole"), dir.path().join("ray"));
    let token = "pa-test-token-0123456789abcdef";
    ok(&eval(&data, &whole, &[], token));

    let temp = dir.path().join("r");
    let cluster = Cluster::start(&temp, token);
    let ray = [
        "--ray",
        cluster.dashboard.as_str(),
        "--shards",
        "2",
        "--ray-resources",
        "pa_worker=1",
    ];
    let first = eval(&data, &on_ray, &ray, token);
    let said = ok(&first);
    assert_eq!(said.matches(" submitted").count(), 2, "{said}");
    assert_eq!(results(&on_ray), results(&whole));
    // Its output is no terminal: the progress comes as lines, the last
    // with every episode.
    let progress = String::from_utf8_lossy(&first.stderr);
    assert!(progress.contains("episodes: 8/8"), "{progress}");
    for shard in ["0", "1"] {
        let episodes = std::fs::read_dir(on_ray.join("shards").join(shard).join("episodes"))
            .unwrap()
            .count();
        assert!(episodes > 0, "shard {shard} ran nothing");
    }
    assert!(on_ray.join("report.md").exists() && on_ray.join("index.html").exists());

    // Run again: both jobs are found finished; nothing is submitted.
    let said = ok(&eval(&data, &on_ray, &ray, token));
    assert_eq!(said.matches("already finished").count(), 2, "{said}");
    assert!(!said.contains(" submitted"), "{said}");

    // A shard whose episodes were lost is submitted again and resumes.
    let lost = std::fs::read_dir(on_ray.join("shards/1/episodes"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::remove_file(&lost).unwrap();
    let said = ok(&eval(&data, &on_ray, &ray, token));
    assert!(
        said.contains("shard 1/2: job") && said.contains("-r1 submitted"),
        "{said}"
    );
    assert!(lost.exists());
    assert_eq!(results(&on_ray), results(&whole));

    // The wrong token is refused with what to do, before any work.
    let o = eval(&data, &on_ray, &ray, "not-the-token");
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("RAY_AUTH_TOKEN") && e.contains("before any work starts"),
        "{e}"
    );

    // Jobs no node can take stay pending: off a terminal, the hint about
    // their resources still reaches the log (after 2 s here, a minute by
    // default).
    let log = dir.path().join("pending.log");
    let mut pending = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["eval", "exp1", "--tasks", "push_cube,pick_cube"])
        .args([
            "--methods",
            "single,iterative",
            "--episodes",
            "2",
            "--noise",
            "2",
        ])
        .args(["--adapter-samples", "400", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(dir.path().join("pending"))
        .args(["--ray", cluster.dashboard.as_str(), "--shards", "2"])
        .args(["--ray-resources", "no_such_node=1"])
        .env("RAY_AUTH_TOKEN", token)
        .env("PHYSICAL_AGENT_RAY_PENDING_HINT_S", "2")
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(std::fs::File::create(dir.path().join("pending.err")).unwrap())
        .spawn()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(60);
    let read = || {
        std::fs::read_to_string(&log).unwrap_or_default()
            + &std::fs::read_to_string(dir.path().join("pending.err")).unwrap_or_default()
    };
    while !read().contains("is still pending after") && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(250));
    }
    let _ = pending.kill();
    let _ = pending.wait();
    let said = read();
    assert!(said.contains("is still pending after 2 s"), "{said}");
    assert!(said.contains("(1 CPU, no_such_node=1)"), "{said}");
    assert!(said.contains("episodes: 0/8 (2 pending)"), "{said}");
    drop(cluster);
}
