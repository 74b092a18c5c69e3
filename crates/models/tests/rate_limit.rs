//! A provider's rate limit holds across every client of it in the process
//! (episodes in flight each have their own), and a `Retry-After` that one
//! request got holds back the others too. Against a local server that notes
//! when each request arrives.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pa_core::Cancel;
use pa_models::http::{Call, Client, HttpSettings};
use pa_testkit::{FakeServer, Reply};

fn arrivals_server(first_is_429: bool) -> (FakeServer, Arc<Mutex<Vec<Instant>>>) {
    let arrivals = Arc::new(Mutex::new(Vec::new()));
    let seen = arrivals.clone();
    let server = FakeServer::start(move |_, n| {
        seen.lock().unwrap().push(Instant::now());
        if first_is_429 && n == 0 {
            Reply::json(429, serde_json::json!({"error": {"message": "slow down"}}))
                .with_header("Retry-After", "1")
        } else {
            Reply::json(200, serde_json::json!({"ok": true}))
        }
    });
    (server, arrivals)
}

fn client(url: &str, per_minute: f64) -> Client {
    let settings = HttpSettings {
        backoff_initial_s: 0.01,
        ..Default::default()
    };
    Client::new("test", url, Vec::new(), settings, Cancel::default())
        .with_rate_limit(Some(per_minute))
}

/// Sends `per_client` requests from each of `clients` threads at once.
fn send_from_threads(url: &str, clients: usize, per_client: usize, per_minute: f64) {
    std::thread::scope(|s| {
        for _ in 0..clients {
            s.spawn(|| {
                let c = client(url, per_minute);
                for _ in 0..per_client {
                    c.send(&Call::get(format!("{url}/x"))).unwrap();
                }
            });
        }
    });
}

#[test]
fn clients_of_one_provider_share_its_requests_per_minute() {
    let (server, arrivals) = arrivals_server(false);
    // 300 a minute: one every 0.2 s, whatever the number of clients.
    send_from_threads(&server.url(), 4, 2, 300.0);
    let t = arrivals.lock().unwrap().clone();
    assert_eq!(t.len(), 8);
    for pair in t.windows(2) {
        let gap = pair[1] - pair[0];
        assert!(gap >= Duration::from_millis(150), "requests {gap:?} apart");
    }
}

#[test]
fn a_retry_after_holds_back_every_client() {
    let (server, arrivals) = arrivals_server(true);
    let url = server.url();
    let first = client(&url, 6000.0);
    let started = Instant::now();
    std::thread::scope(|s| {
        // The first request gets the 429; the others start just after it.
        s.spawn(|| first.send(&Call::get(format!("{url}/x"))).unwrap());
        std::thread::sleep(Duration::from_millis(200));
        send_from_threads(&url, 2, 1, 6000.0);
    });
    let t = arrivals.lock().unwrap().clone();
    assert_eq!(t.len(), 4);
    // Everything after the 429 waited for its second.
    for at in &t[1..] {
        assert!(
            *at - started >= Duration::from_millis(900),
            "{:?}",
            *at - started
        );
    }
}
