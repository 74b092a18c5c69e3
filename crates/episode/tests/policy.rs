//! A policy served over the openpi protocol acts in the embedded world: a
//! server written with the openpi-client package's own codec (Python)
//! receives the frame, the joints and the prompt and answers action
//! chunks, which are executed and recorded; a server that disconnects,
//! answers garbage, reports an error or stalls ends the episode with a
//! clear error, not a hang; so does one that stops answering but keeps the
//! connection alive with websocket keepalive pings (the timeout is a
//! deadline for the whole answer, which pings do not extend).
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

    /// In the pinging modes: the round trip of the last keepalive ping the
    /// client answered, seconds (0 until one was).
    fn ping_latency_s(&self) -> f64 {
        let text = std::fs::read_to_string(&self.record).unwrap_or("{}".into());
        serde_json::from_str::<serde_json::Value>(&text).unwrap()["ping_latency_s"]
            .as_f64()
            .unwrap_or(0.0)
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

/// The observation the peer reads: an image, the joints and the prompt.
fn small_observation() -> Vec<(&'static str, pa_policy::Field)> {
    use pa_policy::{Array, Field};
    vec![
        (
            "observation/image",
            Field::Array(Array::U8 {
                data: vec![0; 4 * 4 * 3],
                shape: vec![4, 4, 3],
            }),
        ),
        (
            "observation/state",
            Field::Array(Array::F32 {
                data: vec![0.0; 14],
                shape: vec![14],
            }),
        ),
        ("prompt", Field::Text("push the cube".into())),
    ]
}

#[test]
fn a_server_that_stalls_but_keeps_pinging_fails_by_the_deadline() {
    if !server_available() {
        return;
    }
    use pa_policy::PolicyClient;
    // A 2 s deadline; the server pings every 0.25 s, so a per-read timeout
    // would never run out. Failing takes the deadline and a little more.
    let timeout = Duration::from_secs(2);
    let margin = Duration::from_millis(1500);
    let in_time = |took: Duration, what: &str| {
        eprintln!("{what}: failed after {:.2} s", took.as_secs_f64());
        assert!(
            took >= timeout - Duration::from_millis(50),
            "{what}: {took:?}"
        );
        assert!(took < timeout + margin, "{what} took {took:?}");
    };
    let dir = tempfile::tempdir().unwrap();

    // The handshake is answered, the metadata never comes.
    let silent = Server::start("ping-silent", dir.path());
    let started = Instant::now();
    let error = PolicyClient::connect(&silent.address(""), timeout)
        .unwrap_err()
        .to_string();
    in_time(started.elapsed(), "client, metadata");
    assert!(
        error.contains("no answer within 2 s of connecting"),
        "{error}"
    );
    assert!(error.contains(&silent.address("")), "{error}");
    assert!(silent.ping_latency_s() > 0.0, "the client answered no ping");

    // The metadata comes, the action chunk never does.
    let stall = Server::start("ping-stall", dir.path());
    let mut client = PolicyClient::connect(&stall.address(""), timeout).unwrap();
    let started = Instant::now();
    let error = client.infer(&small_observation()).unwrap_err().to_string();
    in_time(started.elapsed(), "client, action chunk");
    assert!(
        error.contains("no answer within 2 s of sending the observation"),
        "{error}"
    );
    assert!(error.contains(&stall.address("")), "{error}");
    assert!(stall.ping_latency_s() > 0.0, "the client answered no ping");
    drop(client);

    // An episode: the chunk ends as an error with the message, in
    // summary.json too.
    let e = pa_sim::ur3::embodiment();
    let stall = Server::start("ping-stall", dir.path());
    let started = Instant::now();
    let (summary, run) =
        run_policy_episode(&episode(&stall.address("?timeout_s=2")), &e, dir.path()).unwrap();
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "the episode hung"
    );
    let error = summary.error.clone().unwrap_or_default();
    assert!(
        error.contains("no answer within 2 s of sending the observation"),
        "{error}"
    );
    assert!(error.contains(&stall.address("")), "{error}");
    assert_eq!(summary.ending, pa_record::Ending::Error);
    assert_eq!(summary.executions, 0);
    in_time(
        Duration::from_secs_f64(summary.history[0].wall_time_s),
        "episode, chunk 1",
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(written["ending"], "error");
    assert!(
        written["error"]
            .as_str()
            .unwrap()
            .contains("no answer within 2 s"),
        "{written}"
    );

    // An episode whose server never sends its metadata: no run starts.
    let silent = Server::start("ping-silent", dir.path());
    let started = Instant::now();
    let error = run_policy_episode(&episode(&silent.address("?timeout_s=2")), &e, dir.path())
        .unwrap_err()
        .to_string();
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "the episode hung"
    );
    assert!(
        error.contains("no answer within 2 s of connecting"),
        "{error}"
    );
    assert!(error.contains(&silent.address("")), "{error}");
}
