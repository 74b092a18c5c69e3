//! A policy served over the openpi protocol acts in the embedded world: a
//! server written with the openpi-client package's own codec (Python)
//! receives the frame, the joints and the prompt and answers action
//! chunks, which are executed and recorded; a server that disconnects,
//! answers garbage, reports an error or stalls ends the episode with a
//! clear error, not a hang.
//!
//! Needs `python3` with `openpi-client` and `websockets`; without them the
//! test says so and passes, unless `PHYSICAL_AGENT_REQUIRE_OPENPI` is set
//! (CI sets it once the install worked).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pa_episode::policy::{run_policy_episode, PolicyEpisode};
use pa_record::RecordDetail;
use pa_sim::Task;

fn server_available() -> bool {
    pa_testkit::python::python_can_import(
        "openpi_client.msgpack_numpy, websockets.sync.server, numpy",
        "PHYSICAL_AGENT_REQUIRE_OPENPI",
        "pip install --no-deps openpi-client; pip install msgpack websockets numpy",
    )
}

struct Server {
    child: Child,
    port: u16,
    record: PathBuf,
}

impl Server {
    fn start(mode: &str, dir: &Path) -> Self {
        let record = dir.join(format!("{mode}.json"));
        let mut child = Command::new("python3")
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/openpi_policy.py"))
            .arg(mode)
            .arg(&record)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let line = BufReader::new(child.stdout.take().unwrap())
            .lines()
            .next()
            .unwrap()
            .unwrap();
        let port = line.strip_prefix("ready ").unwrap().parse().unwrap();
        Self {
            child,
            port,
            record,
        }
    }

    fn address(&self, query: &str) -> String {
        format!("ws://127.0.0.1:{}{query}", self.port)
    }

    fn seen(&self) -> Vec<serde_json::Value> {
        serde_json::from_str(&std::fs::read_to_string(&self.record).unwrap_or("[]".into())).unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        drop(self.child.stdin.take());
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn episode(address: &str) -> PolicyEpisode {
    PolicyEpisode::new(
        Task::PushCube,
        1,
        "third-person",
        address,
        RecordDetail::Minimal,
    )
    .unwrap()
}

#[test]
fn a_served_policy_acts_and_broken_servers_end_the_episode_clearly() {
    if !server_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let e = pa_sim::ur3::embodiment();

    let follow = Server::start("follow", dir.path());
    let (summary, run) =
        run_policy_episode(&episode(&follow.address("?chunks=3")), &e, dir.path()).unwrap();
    assert_eq!(summary.executions, 3, "{summary:?}");
    assert!(
        !summary.success,
        "a policy that nudges one joint does not push the cube"
    );
    assert!(summary.error.is_none(), "{:?}", summary.error);
    let seen = follow.seen();
    assert_eq!(seen.len(), 3);
    assert_eq!(seen[0]["image_shape"], serde_json::json!([384, 384, 3]));
    assert_eq!(seen[0]["image_dtype"], "uint8");
    assert_eq!(seen[0]["state_dtype"], "float32");
    assert_eq!(seen[0]["state"].as_array().unwrap().len(), 14);
    assert_eq!(seen[0]["prompt"], "push the cube");
    // The first joint moved as the chunks said: 0.05 rad a chunk.
    let first = |k: usize| seen[k]["state"][0].as_f64().unwrap();
    assert!((first(1) - first(0) - 0.05).abs() < 0.01, "{seen:?}");
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert!(config["reasoner"]
        .as_str()
        .unwrap()
        .contains("policy server ws://127.0.0.1"));
    assert!(run.join("attempt_01/step_1_chunk/executed.json").exists());
    let journal = std::fs::read_to_string(run.join("journal.jsonl")).unwrap();
    assert_eq!(journal.matches("\"policy_chunk\"").count(), 3);

    for (mode, said) in [
        ("disconnect", "closed the connection"),
        ("garbage", "not msgpack"),
        ("error", "ValueError: bad observation"),
        ("stall", "no answer within 1 s"),
    ] {
        let server = Server::start(mode, dir.path());
        let started = Instant::now();
        let (summary, _) = run_policy_episode(
            &episode(&server.address("?chunks=3&timeout_s=1")),
            &e,
            dir.path(),
        )
        .unwrap();
        assert!(started.elapsed() < Duration::from_secs(20), "{mode} hung");
        let error = summary.error.clone().unwrap_or_default();
        assert!(error.contains(said), "{mode}: {error}");
        assert_eq!(summary.executions, 0, "{mode}");
        assert!(!summary.success);
    }

    // Nothing listening: the connection error names the server.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let e2 = run_policy_episode(
        &episode(&format!("ws://127.0.0.1:{port}?timeout_s=1")),
        &e,
        dir.path(),
    )
    .unwrap_err();
    assert!(e2.to_string().contains(&port.to_string()), "{e2}");
    assert!(PolicyEpisode::new(
        Task::PushCube,
        1,
        "third-person",
        "ws://h:1?speed=2",
        RecordDetail::Minimal
    )
    .is_err());
}
