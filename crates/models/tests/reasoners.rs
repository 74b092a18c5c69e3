//! Each VLM provider against a local server that checks the real request
//! shape (path, headers, body, image encoding) and answers as the real API
//! does, faults included.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use base64::Engine;
use pa_core::{Cancel, Image, JointState, Observation, Reasoner, Subtask, VerdictKind};
use pa_models::config::{ModelsConfig, ReasonerProvider};
use pa_models::VlmReasoner;
use pa_testkit::{FakeServer, Reply};
use serde_json::{json, Value};

const KEY: &str = "sk-test-0123456789abcdef";

fn observation(shade: u8) -> Observation {
    let mut image = Image::filled(40, 30, [shade, 90, 160]);
    image.put_pixel(5, 5, [255, 0, 0]);
    Observation {
        image,
        joints: JointState {
            names: vec!["j".into()],
            positions: vec![0.0],
        },
        cameras: Vec::new(),
    }
}

fn subtask() -> Subtask {
    Subtask {
        name: "grasp the cube".into(),
        description: "close the left gripper on the red cube".into(),
    }
}

fn config(provider: ReasonerProvider, server: &FakeServer) -> ModelsConfig {
    let mut c = ModelsConfig::default();
    c.reasoner.provider = provider;
    c.reasoner.base_url = Some(match provider {
        ReasonerProvider::Openai => format!("{}/v1", server.url()),
        _ => server.url(),
    });
    c.reasoner.api_key_env = Some("TEST_KEY".into());
    c.cache.enabled = false;
    c.http.backoff_initial_s = 0.01;
    c.http.backoff_max_s = 0.05;
    c.http.request_timeout_s = 5.0;
    c
}

fn reasoner(c: &ModelsConfig) -> VlmReasoner {
    let env = |k: &str| (k == "TEST_KEY").then(|| KEY.to_string());
    let e = pa_sim::ur3::embodiment();
    c.build_reasoner(&e, &Cancel::new(), &env).unwrap().unwrap()
}

/// The PNG in a base64 string decodes to the observation's size.
fn assert_png(b64: &str, obs: &Observation) {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .unwrap()
        .to_rgb8();
    assert_eq!(img.dimensions(), (obs.image.width, obs.image.height));
    assert_eq!(img.into_raw(), obs.image.rgb);
}

fn openai_reply(text: &str) -> Reply {
    Reply::json(
        200,
        json!({"id": "c1", "object": "chat.completion", "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}]}),
    )
}

const PLAN: &str = r#"```json
{"subtasks": [{"name": "reach", "description": "move over the cube"}, {"name": "grasp", "description": "close on it"}]}
```"#;

#[test]
fn openai_compatible_requests_have_the_real_shape() {
    let server = FakeServer::start(|r, _| {
        let body = r.json();
        let prompt = body.to_string();
        if prompt.contains("Before:") {
            openai_reply(r#"{"verdict": "continue", "reason": "the cube is held"}"#)
        } else if prompt.contains("image-to-video") {
            openai_reply(r#"{"prompt": "Static camera; the left arm grasps the red cube."}"#)
        } else {
            openai_reply(PLAN)
        }
    });
    let mut r = reasoner(&config(ReasonerProvider::Openai, &server));
    let obs = observation(10);
    let plan = r.plan("pick the cube", &obs).unwrap();
    assert_eq!(plan.subtasks.len(), 2);
    assert_eq!(plan.subtasks[1].name, "grasp");
    let prompt = r.video_prompt("pick the cube", &subtask(), &obs).unwrap();
    assert!(prompt.contains("left arm"));
    let v = r
        .judge("pick the cube", &subtask(), &obs, &observation(200))
        .unwrap();
    assert_eq!(v.kind, VerdictKind::Continue);

    let requests = server.requests();
    assert_eq!(requests.len(), 3);
    for q in &requests {
        assert_eq!(q.method, "POST");
        assert_eq!(q.path, "/v1/chat/completions");
        assert_eq!(
            q.header("authorization"),
            Some(format!("Bearer {KEY}").as_str())
        );
        assert_eq!(q.header("content-type"), Some("application/json"));
        let b = q.json();
        assert_eq!(b["model"], "gpt-4o");
        assert_eq!(b["response_format"]["type"], "json_object");
        assert_eq!(b["messages"][0]["role"], "system");
        assert_eq!(b["messages"][1]["role"], "user");
    }
    let plan_body = requests[0].json();
    let parts = plan_body["messages"][1]["content"].as_array().unwrap();
    let url = parts[0]["image_url"]["url"].as_str().unwrap();
    assert_png(url.strip_prefix("data:image/png;base64,").unwrap(), &obs);
    let text = parts[1]["text"].as_str().unwrap();
    assert!(
        text.contains("\"pick the cube\"") && text.contains("ur3-bimanual"),
        "{text}"
    );
    // The monitor sees the before and the after image, labelled.
    let judge = requests[2].json();
    let parts = judge["messages"][1]["content"].as_array().unwrap();
    let images: Vec<&Value> = parts.iter().filter(|p| p["type"] == "image_url").collect();
    assert_eq!(images.len(), 2);
    assert_eq!(parts[0]["text"], "Before:");
    // The video prompt carries the plan and the subtask.
    let vp = requests[1].json().to_string();
    assert!(
        vp.contains("1. reach; 2. grasp") && vp.contains("close the left gripper"),
        "{vp}"
    );

    let calls = r.drain_calls();
    assert_eq!(
        calls.iter().map(|c| c.purpose.as_str()).collect::<Vec<_>>(),
        ["plan", "video_prompt", "judge"]
    );
    let record = serde_json::to_string(&calls).unwrap();
    assert!(!record.contains(KEY), "the key leaked into the record");
    assert!(
        !record.contains("iVBOR"),
        "PNG bytes were recorded instead of summarised"
    );
    assert!(calls
        .iter()
        .all(|c| c.latency_s >= 0.0 && !c.cached && c.error.is_none()));
    assert!(r.drain_calls().is_empty());
}

#[test]
fn gemini_native_requests_have_the_real_shape() {
    let server = FakeServer::start(|r, _| {
        assert_eq!(r.path, "/v1beta/models/gemini-2.5-flash:generateContent");
        Reply::json(
            200,
            json!({"candidates": [{"content": {"role": "model", "parts": [{"text": "{\"verdict\": \"retry\", \"reason\": \"missed the cube\"}"}]}, "finishReason": "STOP"}]}),
        )
    });
    let mut r = reasoner(&config(ReasonerProvider::Gemini, &server));
    let (a, b) = (observation(1), observation(2));
    let v = r.judge("pick the cube", &subtask(), &a, &b).unwrap();
    assert_eq!(
        (v.kind, v.reason.as_str()),
        (VerdictKind::Retry, "missed the cube")
    );
    let q = &server.requests()[0];
    assert_eq!(q.header("x-goog-api-key"), Some(KEY));
    assert!(q.header("authorization").is_none());
    let body = q.json();
    assert!(body["systemInstruction"]["parts"][0]["text"].is_string());
    assert_eq!(
        body["generationConfig"]["responseMimeType"],
        "application/json"
    );
    let parts = body["contents"][0]["parts"].as_array().unwrap();
    let images: Vec<&Value> = parts
        .iter()
        .filter(|p| p.get("inline_data").is_some())
        .collect();
    assert_eq!(images.len(), 2);
    assert_eq!(images[0]["inline_data"]["mime_type"], "image/png");
    assert_png(images[1]["inline_data"]["data"].as_str().unwrap(), &b);
}

#[test]
fn gemini_safety_blocks_are_clear_errors() {
    let server = FakeServer::start(|_, _| {
        Reply::json(200, json!({"promptFeedback": {"blockReason": "SAFETY"}}))
    });
    let mut r = reasoner(&config(ReasonerProvider::Gemini, &server));
    let e = r
        .plan("pick the cube", &observation(1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("gemini") && e.contains("SAFETY"), "{e}");
}

#[test]
fn anthropic_requests_have_the_real_shape() {
    let server = FakeServer::start(|r, _| {
        assert_eq!(r.path, "/v1/messages");
        Reply::json(
            200,
            json!({"id": "msg_1", "type": "message", "role": "assistant", "content": [{"type": "text", "text": "{\"prompt\": \"The right gripper pushes the box.\"}"}], "stop_reason": "end_turn"}),
        )
    });
    let mut r = reasoner(&config(ReasonerProvider::Anthropic, &server));
    let obs = observation(7);
    let p = r.video_prompt("push the box", &subtask(), &obs).unwrap();
    assert_eq!(p, "The right gripper pushes the box.");
    let q = &server.requests()[0];
    assert_eq!(q.header("x-api-key"), Some(KEY));
    assert_eq!(q.header("anthropic-version"), Some("2023-06-01"));
    let body = q.json();
    assert!(body["system"].is_string());
    assert!(body["max_tokens"].as_u64().unwrap() > 0);
    let block = &body["messages"][0]["content"][0];
    assert_eq!(block["type"], "image");
    assert_eq!(block["source"]["type"], "base64");
    assert_eq!(block["source"]["media_type"], "image/png");
    assert_png(block["source"]["data"].as_str().unwrap(), &obs);
}

#[test]
fn a_bad_answer_gets_one_corrective_re_ask_quoting_the_error() {
    let server = FakeServer::start(|_, i| {
        if i == 0 {
            openai_reply("The robot should reach and then grasp.")
        } else {
            openai_reply(PLAN)
        }
    });
    let mut r = reasoner(&config(ReasonerProvider::Openai, &server));
    let plan = r.plan("pick the cube", &observation(1)).unwrap();
    assert_eq!(plan.subtasks.len(), 2);
    let second = server.requests()[1].json();
    let messages = second["messages"].as_array().unwrap();
    assert_eq!(messages.len(), 4);
    assert_eq!(messages[2]["role"], "assistant");
    assert_eq!(
        messages[2]["content"],
        "The robot should reach and then grasp."
    );
    let reask = messages[3].to_string();
    assert!(
        reask.contains("no JSON object") && reask.contains("subtasks"),
        "{reask}"
    );
    let purposes: Vec<String> = r.drain_calls().into_iter().map(|c| c.purpose).collect();
    assert_eq!(purposes, ["plan", "plan (re-ask)"]);
}

#[test]
fn two_bad_answers_are_a_clear_error() {
    let server = FakeServer::start(|_, _| openai_reply(r#"{"verdict": "perhaps"}"#));
    let mut r = reasoner(&config(ReasonerProvider::Openai, &server));
    let e = r
        .judge("pick", &subtask(), &observation(1), &observation(2))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("re-ask") && e.contains("unknown verdict \"perhaps\""),
        "{e}"
    );
    assert_eq!(server.requests().len(), 2);
}

#[test]
fn error_bodies_are_reported_with_provider_status_and_message_without_the_key() {
    let server = FakeServer::start(|_, _| {
        Reply::json(
            401,
            json!({"error": {"message": format!("Incorrect API key provided: {KEY}"), "type": "invalid_request_error"}}),
        )
    });
    let mut r = reasoner(&config(ReasonerProvider::Openai, &server));
    let e = r.plan("pick", &observation(1)).unwrap_err().to_string();
    assert!(
        e.contains("openai: HTTP 401: Incorrect API key provided"),
        "{e}"
    );
    assert!(!e.contains(KEY), "{e}");
    assert_eq!(server.requests().len(), 1, "4xx must not be retried");
    let calls = serde_json::to_string(&r.drain_calls()).unwrap();
    assert!(calls.contains("HTTP 401") && !calls.contains(KEY));
}

#[test]
fn anthropic_overload_errors_are_retried() {
    let server = FakeServer::start(|_, i| {
        if i == 0 {
            Reply::json(
                529,
                json!({"type": "error", "error": {"type": "overloaded_error", "message": "Overloaded"}}),
            )
        } else {
            Reply::json(
                200,
                json!({"content": [{"type": "text", "text": "{\"verdict\": \"abort\", \"reason\": \"fell\"}"}]}),
            )
        }
    });
    let mut r = reasoner(&config(ReasonerProvider::Anthropic, &server));
    let v = r
        .judge("pick", &subtask(), &observation(1), &observation(2))
        .unwrap();
    assert_eq!(v.kind, VerdictKind::Abort);
    assert_eq!(server.requests().len(), 2);
}

/// Makes the reply of a failing request.
type Fault = fn() -> Reply;

/// A server that fails the first `n` requests with `fault`, then answers.
fn flaky(n: usize, fault: Fault) -> FakeServer {
    FakeServer::start(move |_, i| if i < n { fault() } else { openai_reply(PLAN) })
}

#[test]
fn transient_faults_are_retried_until_an_answer_comes() {
    let faults: [(&str, Fault); 4] = [
        ("500", || {
            Reply::json(500, json!({"error": {"message": "internal"}}))
        }),
        ("dropped connection", || Reply::Drop),
        ("truncated body", || Reply::Truncated {
            status: 200,
            body: br#"{"choices": [{"message": {"content": "{\"subt"#.to_vec(),
            missing: 200,
        }),
        ("503 html", || {
            Reply::bytes(503, "text/html", b"<html>upstream down</html>".to_vec())
        }),
    ];
    for (what, fault) in faults {
        let server = flaky(2, fault);
        let mut r = reasoner(&config(ReasonerProvider::Openai, &server));
        let plan = r
            .plan("pick", &observation(1))
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(plan.subtasks.len(), 2, "{what}");
        assert_eq!(server.requests().len(), 3, "{what}");
    }
}

#[test]
fn retry_after_is_honoured_on_429() {
    let server = FakeServer::start(|_, i| {
        if i == 0 {
            Reply::json(429, json!({"error": {"message": "Rate limit reached"}}))
                .with_header("Retry-After", "1")
        } else {
            openai_reply(PLAN)
        }
    });
    let mut r = reasoner(&config(ReasonerProvider::Openai, &server));
    let t0 = Instant::now();
    r.plan("pick", &observation(1)).unwrap();
    // The configured backoff is 10 ms; only the header explains a 1 s wait.
    assert!(t0.elapsed().as_secs_f64() >= 0.95, "{:?}", t0.elapsed());
    assert_eq!(server.requests().len(), 2);
}

#[test]
fn retries_are_bounded_and_the_last_error_is_reported() {
    let server =
        FakeServer::start(|_, _| Reply::json(503, json!({"error": {"message": "overloaded"}})));
    let mut c = config(ReasonerProvider::Openai, &server);
    c.http.max_retries = 2;
    let mut r = reasoner(&c);
    let e = r.plan("pick", &observation(1)).unwrap_err().to_string();
    assert!(e.contains("HTTP 503: overloaded (after 3 tries)"), "{e}");
    assert_eq!(server.requests().len(), 3);
}

#[test]
fn slow_answers_time_out() {
    let server = FakeServer::start(|_, _| openai_reply(PLAN).after(3.0));
    let mut c = config(ReasonerProvider::Openai, &server);
    c.http.request_timeout_s = 0.3;
    c.http.max_retries = 1;
    let mut r = reasoner(&c);
    let t0 = Instant::now();
    let e = r.plan("pick", &observation(1)).unwrap_err().to_string();
    assert!(
        e.contains("openai") && e.to_lowercase().contains("timeout"),
        "{e}"
    );
    assert!(t0.elapsed().as_secs_f64() < 2.5);
    assert_eq!(server.requests().len(), 2);
}

#[test]
fn identical_calls_come_from_the_cache_unless_it_is_off() {
    let dir = tempfile::tempdir().unwrap();
    let server = FakeServer::start(|_, _| openai_reply(PLAN));
    let mut c = config(ReasonerProvider::Openai, &server);
    c.cache.enabled = true;
    c.cache.dir = Some(dir.path().join("cache"));
    let obs = observation(3);
    reasoner(&c).plan("pick", &obs).unwrap();
    let mut again = reasoner(&c);
    let plan = again.plan("pick", &obs).unwrap();
    assert_eq!(plan.subtasks.len(), 2);
    assert_eq!(
        server.requests().len(),
        1,
        "the second run must be served from the cache"
    );
    assert!(again.drain_calls()[0].cached);
    // A different image is a different request.
    again.plan("pick", &observation(4)).unwrap();
    assert_eq!(server.requests().len(), 2);
    c.cache.enabled = false;
    reasoner(&c).plan("pick", &obs).unwrap();
    assert_eq!(server.requests().len(), 3);
}

#[test]
fn stopping_the_run_interrupts_a_backoff() {
    let seen: Arc<Mutex<usize>> = Arc::default();
    let s2 = seen.clone();
    let server = FakeServer::start(move |_, _| {
        *s2.lock().unwrap() += 1;
        Reply::json(429, json!({"error": {"message": "slow down"}}))
            .with_header("Retry-After", "30")
    });
    let c = config(ReasonerProvider::Openai, &server);
    let cancel = Cancel::new();
    let env = |k: &str| (k == "TEST_KEY").then(|| KEY.to_string());
    let mut r = c
        .build_reasoner(&pa_sim::ur3::embodiment(), &cancel, &env)
        .unwrap()
        .unwrap();
    let c2 = cancel.clone();
    std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(300));
        c2.cancel();
    });
    let t0 = Instant::now();
    let e = r.plan("pick", &observation(1)).unwrap_err().to_string();
    assert!(e.contains("cancelled"), "{e}");
    assert!(t0.elapsed().as_secs_f64() < 5.0);
    assert_eq!(*seen.lock().unwrap(), 1);
}

#[test]
fn the_verifier_s_refusal_reaches_the_next_video_prompt() {
    let server = FakeServer::start(|_, _| openai_reply(r#"{"prompt": "again, higher"}"#));
    let mut r = reasoner(&config(ReasonerProvider::Openai, &server));
    let obs = observation(1);
    r.video_prompt("pick", &subtask(), &obs).unwrap();
    r.feedback(&subtask(), "the left gripper goes 0.03 m into the table");
    r.video_prompt("pick", &subtask(), &obs).unwrap();
    let reqs = server.requests();
    let first = reqs[0].json().to_string();
    let second = reqs[1].json().to_string();
    assert!(first.contains("this subtask: none"), "{first}");
    assert!(second.contains("0.03 m into the table"), "{second}");
}
