//! The VLM critic against local servers speaking the providers' real
//! shapes: one request carries the before frame, a key-frame grid per
//! candidate and the subtask with its prompt; the answer's scores and
//! reasons come back per candidate; a malformed answer gets one re-ask.

use base64::Engine;
use pa_core::{
    Cancel, CandidateJudge, CandidateView, Image, JointState, JudgeContext, Observation, Subtask,
    Trajectory, Video,
};
use pa_models::config::{ModelsConfig, ReasonerProvider};
use pa_models::VlmCritic;
use pa_testkit::{FakeServer, Reply};
use serde_json::{json, Value};

const KEY: &str = "sk-critic-test-0123456789";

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
    c.http.request_timeout_s = 5.0;
    c
}

fn critic(c: &ModelsConfig) -> VlmCritic {
    let env = |k: &str| (k == "TEST_KEY").then(|| KEY.to_string());
    c.build_critic(&pa_sim::ur3::embodiment(), &Cancel::new(), &env, 0.8)
        .unwrap()
        .unwrap()
}

fn openai_reply(text: &str) -> Reply {
    Reply::json(
        200,
        json!({"choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}]}),
    )
}

/// A video whose frames are all `shade`, 40 x 30 pixels.
fn video(shade: u8) -> Video {
    Video {
        frames: (0..9)
            .map(|_| Image::filled(40, 30, [shade, 0, 0]))
            .collect(),
        fps: 8.0,
    }
}

struct Fixture {
    before: Observation,
    subtask: Subtask,
    videos: Vec<Video>,
    trajectory: Trajectory,
}

fn fixture() -> Fixture {
    Fixture {
        before: Observation {
            image: Image::filled(40, 30, [0, 200, 0]),
            joints: JointState {
                names: vec!["j".into()],
                positions: vec![0.0],
            },
            cameras: Vec::new(),
        },
        subtask: Subtask {
            name: "grasp the cube".into(),
            description: "close the left gripper on the red cube".into(),
        },
        videos: vec![video(10), video(120), video(250)],
        trajectory: Trajectory {
            joint_names: vec!["j".into()],
            times_s: vec![0.0, 1.0],
            positions: vec![vec![0.0], vec![0.1]],
        },
    }
}

fn judge(c: &mut VlmCritic, f: &Fixture) -> pa_core::Result<Vec<pa_core::CandidateScore>> {
    let views: Vec<CandidateView> = f
        .videos
        .iter()
        .map(|v| CandidateView {
            video: v,
            trajectory: &f.trajectory,
        })
        .collect();
    c.judge(
        &JudgeContext {
            instruction: "pick the cube",
            subtask: &f.subtask,
            prompt: "Static camera; the left arm closes on the red cube; nothing else moves.",
            before: &f.before,
        },
        &views,
    )
}

/// The red channel of the first pixel of a base64 PNG.
fn red_of(b64: &str) -> u8 {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    image::load_from_memory(&bytes)
        .unwrap()
        .to_rgb8()
        .get_pixel(0, 0)[0]
}

#[test]
fn one_request_carries_the_scene_every_candidate_and_the_subtask() {
    let server = FakeServer::start(|_, _| {
        openai_reply(
            r#"Here you go: {"candidates": [{"candidate": 2, "score": 90, "reason": "the gripper closes on the cube"}, {"candidate": 1, "score": "40", "reason": "the wrong arm moves"}, {"candidate": 3, "score": 85}]}"#,
        )
    });
    let mut c = critic(&config(ReasonerProvider::Openai, &server));
    assert_eq!(c.threshold(), Some(0.8));
    let f = fixture();
    let scores = judge(&mut c, &f).unwrap();
    // Read by their numbers, not their order in the answer.
    assert_eq!(scores[0].score, 0.4);
    assert_eq!(scores[0].reason, "the wrong arm moves");
    assert_eq!(scores[1].score, 0.9);
    assert_eq!(scores[2].reason, "no reason given");

    let requests = server.requests();
    assert_eq!(requests.len(), 1, "one call for all candidates");
    assert_eq!(
        requests[0].header("authorization"),
        Some(format!("Bearer {KEY}").as_str())
    );
    let body = requests[0].json();
    let parts = body["messages"][1]["content"].as_array().unwrap();
    let images: Vec<&str> = parts
        .iter()
        .filter(|p| p["type"] == "image_url")
        .map(|p| p["image_url"]["url"].as_str().unwrap())
        .collect();
    assert_eq!(images.len(), 4, "the before frame and three candidates");
    let reds: Vec<u8> = images
        .iter()
        .map(|u| red_of(u.strip_prefix("data:image/png;base64,").unwrap()))
        .collect();
    assert_eq!(reds, [0, 10, 120, 250], "in order, each its own video");
    let text = body.to_string();
    assert!(
        text.contains("Candidate 3:")
            && text.contains("close the left gripper on the red cube")
            && text.contains("nothing else moves")
            && text.contains("one of 3 candidate videos"),
        "{text}"
    );
    let calls = c.drain_calls();
    assert_eq!(calls.len(), 1);
    assert_eq!(calls[0].purpose, "critic");
    assert!(!serde_json::to_string(&calls).unwrap().contains(KEY));
}

#[test]
fn a_malformed_answer_is_asked_again_quoting_what_was_wrong() {
    let server = FakeServer::start(|_, n| match n {
        // Two scores for three candidates.
        0 => openai_reply(r#"{"candidates": [{"score": 90}, {"score": 10}]}"#),
        _ => openai_reply(
            r#"[{"score": 70, "reason": "a"}, {"score": 95, "reason": "b"}, {"score": 5, "reason": "c"}]"#,
        ),
    });
    let mut c = critic(&config(ReasonerProvider::Openai, &server));
    let scores = judge(&mut c, &fixture()).unwrap();
    assert_eq!(
        scores.iter().map(|s| s.score).collect::<Vec<_>>(),
        [0.7, 0.95, 0.05]
    );
    let requests = server.requests();
    assert_eq!(requests.len(), 2);
    let reask = requests[1].json().to_string();
    assert!(
        reask.contains("there are 3 candidates, the answer scores 2"),
        "{reask}"
    );
    let purposes: Vec<String> = c.drain_calls().into_iter().map(|c| c.purpose).collect();
    assert_eq!(purposes, ["critic", "critic (re-ask)"]);
}

#[test]
fn scores_out_of_range_twice_are_a_clear_error() {
    let server = FakeServer::start(|_, _| {
        openai_reply(r#"{"candidates": [{"score": 150}, {"score": 10}, {"score": 20}]}"#)
    });
    let mut c = critic(&config(ReasonerProvider::Openai, &server));
    let e = judge(&mut c, &fixture()).unwrap_err().to_string();
    assert!(
        e.contains("outside 0 to 100") && e.contains("re-ask"),
        "{e}"
    );
}

#[test]
fn gemini_and_anthropic_critics_send_every_image_in_their_own_shape() {
    for provider in [ReasonerProvider::Gemini, ReasonerProvider::Anthropic] {
        let server = FakeServer::start(move |_, _| {
            let text = r#"{"candidates": [{"score": 81, "reason": "x"}, {"score": 10, "reason": "y"}, {"score": 99, "reason": "z"}]}"#;
            match provider {
                ReasonerProvider::Gemini => Reply::json(
                    200,
                    json!({"candidates": [{"content": {"parts": [{"text": text}], "role": "model"}, "finishReason": "STOP"}]}),
                ),
                _ => Reply::json(
                    200,
                    json!({"content": [{"type": "text", "text": text}], "stop_reason": "end_turn"}),
                ),
            }
        });
        let mut c = critic(&config(provider, &server));
        let scores = judge(&mut c, &fixture()).unwrap();
        assert_eq!(scores[2].score, 0.99);
        let body: Value = server.requests()[0].json();
        let images = body.to_string().matches("image/png").count();
        assert_eq!(images, 4, "{provider:?}: {body}");
    }
}

#[test]
fn the_oracle_has_no_critic() {
    let c = ModelsConfig::default();
    let env = |_: &str| None;
    assert!(c
        .build_critic(&pa_sim::ur3::embodiment(), &Cancel::new(), &env, 0.8)
        .unwrap()
        .is_none());
}
