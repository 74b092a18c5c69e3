//! Each image-to-video provider against a local server speaking its real
//! protocol and serving a real H.264 MP4.

use std::sync::{Arc, Mutex};

use base64::Engine;
use pa_core::{Cancel, Image, Subtask, Video, VideoRequest, WorldModel};
use pa_models::config::{ModelsConfig, WorldModelProvider};
use pa_models::RemoteWorldModel;
use pa_testkit::{FakeServer, Reply};
use serde_json::json;

const KEY: &str = "r8_test_abcdefghijklmnop";

/// A real H.264 MP4 of 8 frames, 64x48, at 16 fps.
fn mp4() -> Vec<u8> {
    let frames = (0..8)
        .map(|k| {
            let mut f = Image::filled(64, 48, [20, 40, 80]);
            for y in 10..30 {
                for x in 0..16 {
                    f.put_pixel(x + 4 * k, y, [240, 200, 30]);
                }
            }
            f
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.mp4");
    pa_video::write_mp4(&Video { frames, fps: 16.0 }, &path).unwrap();
    std::fs::read(path).unwrap()
}

fn request() -> VideoRequest {
    VideoRequest {
        prompt: "Static camera. The left gripper closes on the red cube.".into(),
        subtask: Subtask {
            name: "grasp".into(),
            description: "close on the cube".into(),
        },
        first_frame: Image::filled(32, 24, [100, 100, 100]),
        seed: 42,
        after: None,
    }
}

fn config(provider: WorldModelProvider, server: &FakeServer) -> ModelsConfig {
    let mut c = ModelsConfig::default();
    c.world_model.provider = provider;
    c.world_model.base_url = Some(server.url());
    c.world_model.api_key_env = Some("TEST_KEY".into());
    c.world_model.video.poll_interval_s = 0.01;
    c.cache.enabled = false;
    c.http.backoff_initial_s = 0.01;
    c.http.backoff_max_s = 0.02;
    c
}

fn world_model(c: &ModelsConfig, cancel: &Cancel) -> RemoteWorldModel {
    let env = |k: &str| (k == "TEST_KEY").then(|| KEY.to_string());
    c.build_world_model(cancel, &env).unwrap().unwrap()
}

fn assert_video(v: &Video) {
    assert_eq!(v.frames.len(), 8);
    assert!((v.fps - 16.0).abs() < 0.01, "{}", v.fps);
    // Resized to the first frame's size, as the adapter expects.
    assert!(v.frames.iter().all(|f| (f.width, f.height) == (32, 24)));
}

fn png_of_data_uri(uri: &str) -> (u32, u32) {
    let b64 = uri
        .strip_prefix("data:image/png;base64,")
        .expect("a PNG data URI");
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    image::load_from_memory(&bytes)
        .unwrap()
        .to_rgb8()
        .dimensions()
}

/// A file host on its own origin, like replicate.delivery.
fn file_host() -> FakeServer {
    let video = mp4();
    FakeServer::start(move |_, _| Reply::bytes(200, "video/mp4", video.clone()))
}

#[test]
fn replicate_with_prefer_wait_and_a_download_elsewhere() {
    let files = file_host();
    let out = format!("{}/xezq/out.mp4", files.url());
    let server = FakeServer::start(move |r, _| {
        assert_eq!(
            r.route(),
            "/v1/models/wan-video/wan-2.2-i2v-fast/predictions"
        );
        Reply::json(
            201,
            json!({"id": "p1", "status": "succeeded", "output": out, "urls": {"get": "x", "cancel": "y"}}),
        )
    });
    let mut wm = world_model(
        &config(WorldModelProvider::Replicate, &server),
        &Cancel::new(),
    );
    assert_video(&wm.generate(&request()).unwrap());
    let q = &server.requests()[0];
    assert_eq!(
        q.header("authorization"),
        Some(format!("Bearer {KEY}").as_str())
    );
    assert_eq!(q.header("prefer"), Some("wait"));
    let input = &q.json()["input"];
    assert_eq!(png_of_data_uri(input["image"].as_str().unwrap()), (32, 24));
    assert_eq!(input["prompt"], request().prompt);
    assert_eq!(input["num_frames"], 81);
    assert_eq!(input["frames_per_second"], 16);
    assert_eq!(input["resolution"], "480p");
    assert_eq!(input["seed"], 42);
    // The key goes to the provider only, never to the file host.
    let download = &files.requests()[0];
    assert_eq!(download.route(), "/xezq/out.mp4");
    assert!(!download.as_text().contains(KEY));
    let calls = wm.drain_calls();
    assert_eq!(calls.len(), 1);
    assert_eq!(calls[0].purpose, "generate");
    assert_eq!(calls[0].answer["frames"], 8);
    let record = serde_json::to_string(&calls).unwrap();
    assert!(
        !record.contains(KEY) && !record.contains("iVBOR"),
        "{record}"
    );
}

#[test]
fn replicate_polls_until_the_prediction_succeeds() {
    let video = mp4();
    let base = Arc::new(Mutex::new(String::new()));
    let b2 = base.clone();
    let server = FakeServer::start(move |r, i| {
        let url = b2.lock().unwrap().clone();
        match (r.method.as_str(), r.route()) {
            ("POST", _) => Reply::json(
                201,
                json!({"id": "p2", "status": "starting", "urls": {"get": format!("{url}/v1/predictions/p2"), "cancel": format!("{url}/v1/predictions/p2/cancel")}}),
            ),
            ("GET", "/v1/predictions/p2") if i < 3 => {
                Reply::json(200, json!({"id": "p2", "status": "processing"}))
            }
            ("GET", "/v1/predictions/p2") => Reply::json(
                200,
                json!({"id": "p2", "status": "succeeded", "output": [format!("{url}/out.mp4")]}),
            ),
            ("GET", "/out.mp4") => Reply::bytes(200, "video/mp4", video.clone()),
            _ => Reply::json(404, json!({"detail": "not found"})),
        }
    });
    *base.lock().unwrap() = server.url();
    let mut c = config(WorldModelProvider::Replicate, &server);
    c.world_model.model = Some("someone/wan-fork:5f3a".into());
    let mut wm = world_model(&c, &Cancel::new());
    assert_video(&wm.generate(&request()).unwrap());
    let reqs = server.requests();
    assert_eq!(reqs[0].route(), "/v1/predictions");
    assert_eq!(reqs[0].json()["version"], "5f3a");
    assert_eq!(
        reqs.iter()
            .filter(|r| r.route() == "/v1/predictions/p2")
            .count(),
        3
    );
}

#[test]
fn a_failed_prediction_reports_its_error() {
    let server = FakeServer::start(|_, _| {
        Reply::json(
            201,
            json!({"id": "p3", "status": "failed", "error": "CUDA out of memory"}),
        )
    });
    let mut wm = world_model(
        &config(WorldModelProvider::Replicate, &server),
        &Cancel::new(),
    );
    let e = wm.generate(&request()).unwrap_err().to_string();
    assert!(
        e.contains("replicate") && e.contains("p3 failed: CUDA out of memory"),
        "{e}"
    );
    assert!(wm.drain_calls()[0].error.is_some());
}

/// A Replicate server whose prediction never finishes.
fn endless_replicate() -> FakeServer {
    let base = Arc::new(Mutex::new(String::new()));
    let b2 = base.clone();
    let server = FakeServer::start(move |r, _| {
        let url = b2.lock().unwrap().clone();
        match (r.method.as_str(), r.route()) {
            ("POST", "/v1/predictions/p4/cancel") => {
                Reply::json(200, json!({"id": "p4", "status": "canceled"}))
            }
            ("POST", _) => Reply::json(
                201,
                json!({"id": "p4", "status": "starting", "urls": {"get": format!("{url}/v1/predictions/p4"), "cancel": format!("{url}/v1/predictions/p4/cancel")}}),
            ),
            _ => Reply::json(200, json!({"id": "p4", "status": "processing"})),
        }
    });
    *base.lock().unwrap() = server.url();
    server
}

#[test]
fn stopping_the_run_cancels_the_remote_prediction() {
    let server = endless_replicate();
    let cancel = Cancel::new();
    let mut wm = world_model(&config(WorldModelProvider::Replicate, &server), &cancel);
    let c2 = cancel.clone();
    std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(200));
        c2.cancel();
    });
    let e = wm.generate(&request()).unwrap_err().to_string();
    assert!(e.contains("cancelled"), "{e}");
    let cancels = server
        .requests()
        .iter()
        .filter(|r| r.method == "POST" && r.route() == "/v1/predictions/p4/cancel")
        .count();
    assert_eq!(cancels, 1);
}

#[test]
fn a_generation_past_its_deadline_is_cancelled() {
    let server = endless_replicate();
    let mut c = config(WorldModelProvider::Replicate, &server);
    c.world_model.video.generation_timeout_s = 0.2;
    let mut wm = world_model(&c, &Cancel::new());
    let e = wm.generate(&request()).unwrap_err().to_string();
    assert!(e.contains("timed out"), "{e}");
    assert!(server
        .requests()
        .iter()
        .any(|r| r.route() == "/v1/predictions/p4/cancel"));
}

#[test]
fn fal_queue_from_submission_to_result() {
    let video = mp4();
    let base = Arc::new(Mutex::new(String::new()));
    let b2 = base.clone();
    let app = "fal-ai/wan/v2.2-a14b/image-to-video";
    let server = FakeServer::start(move |r, i| {
        let url = format!("{}/{app}/requests/f1", b2.lock().unwrap());
        match (r.method.as_str(), r.route()) {
            ("POST", p) if p == format!("/{app}") => Reply::json(
                200,
                json!({"request_id": "f1", "status_url": format!("{url}/status"), "response_url": url, "cancel_url": format!("{url}/cancel")}),
            ),
            ("GET", p) if p.ends_with("/status") => Reply::json(
                200,
                json!({"status": if i < 2 { "IN_QUEUE" } else if i < 3 { "IN_PROGRESS" } else { "COMPLETED" }}),
            ),
            ("GET", p) if p.ends_with("/requests/f1") => Reply::json(
                200,
                json!({"video": {"url": format!("{}/v.mp4", url)}, "seed": 42}),
            ),
            ("GET", p) if p.ends_with("/v.mp4") => Reply::bytes(200, "video/mp4", video.clone()),
            _ => Reply::json(404, json!({"detail": "Not Found"})),
        }
    });
    *base.lock().unwrap() = server.url();
    let mut wm = world_model(&config(WorldModelProvider::Fal, &server), &Cancel::new());
    assert_video(&wm.generate(&request()).unwrap());
    let q = &server.requests()[0];
    assert_eq!(
        q.header("authorization"),
        Some(format!("Key {KEY}").as_str())
    );
    let body = q.json();
    assert_eq!(
        png_of_data_uri(body["image_url"].as_str().unwrap()),
        (32, 24)
    );
    assert_eq!(body["num_frames"], 81);
    assert_eq!(body["frames_per_second"], 16);
}

#[test]
fn fal_cancels_with_put() {
    let base = Arc::new(Mutex::new(String::new()));
    let b2 = base.clone();
    let server = FakeServer::start(move |r, _| {
        let url = format!("{}/app/requests/f2", b2.lock().unwrap());
        match r.method.as_str() {
            "POST" => Reply::json(
                200,
                json!({"request_id": "f2", "status_url": format!("{url}/status"), "response_url": url, "cancel_url": format!("{url}/cancel")}),
            ),
            "PUT" => Reply::json(202, json!({"status": "CANCELLATION_REQUESTED"})),
            _ => Reply::json(200, json!({"status": "IN_QUEUE", "queue_position": 3})),
        }
    });
    *base.lock().unwrap() = server.url();
    let mut c = config(WorldModelProvider::Fal, &server);
    c.world_model.model = Some("app".into());
    c.world_model.video.generation_timeout_s = 0.15;
    let mut wm = world_model(&c, &Cancel::new());
    assert!(wm.generate(&request()).is_err());
    assert!(server
        .requests()
        .iter()
        .any(|r| r.method == "PUT" && r.route() == "/app/requests/f2/cancel"));
}

#[test]
fn veo_long_running_operation_and_an_authenticated_download() {
    let video = mp4();
    let base = Arc::new(Mutex::new(String::new()));
    let b2 = base.clone();
    let server = FakeServer::start(move |r, i| {
        let url = b2.lock().unwrap().clone();
        match (r.method.as_str(), r.route()) {
            ("POST", "/v1beta/models/veo-3.0-fast-generate-001:predictLongRunning") => {
                Reply::json(200, json!({"name": "operations/op7"}))
            }
            ("GET", "/v1beta/operations/op7") if i < 2 => {
                Reply::json(200, json!({"name": "operations/op7", "done": false}))
            }
            ("GET", "/v1beta/operations/op7") => Reply::json(
                200,
                json!({"name": "operations/op7", "done": true, "response": {"generateVideoResponse": {"generatedSamples": [{"video": {"uri": format!("{url}/v1beta/files/abc:download?alt=media")}}]}}}),
            ),
            ("GET", "/v1beta/files/abc:download") if r.header("x-goog-api-key") == Some(KEY) => {
                Reply::bytes(200, "video/mp4", video.clone())
            }
            _ => Reply::json(
                403,
                json!({"error": {"code": 403, "message": "PERMISSION_DENIED", "status": "PERMISSION_DENIED"}}),
            ),
        }
    });
    *base.lock().unwrap() = server.url();
    let mut wm = world_model(&config(WorldModelProvider::Veo, &server), &Cancel::new());
    assert_video(&wm.generate(&request()).unwrap());
    let body = server.requests()[0].json();
    let image = &body["instances"][0]["image"];
    assert_eq!(image["mimeType"], "image/png");
    assert!(image["bytesBase64Encoded"].as_str().unwrap().len() > 20);
    assert_eq!(body["instances"][0]["prompt"], request().prompt);
}

#[test]
fn veo_operation_errors_are_reported() {
    let server = FakeServer::start(|r, _| match r.method.as_str() {
        "POST" => Reply::json(
            200,
            json!({"name": "operations/bad", "done": true, "error": {"code": 3, "message": "Image violates policy"}}),
        ),
        _ => Reply::json(404, json!({})),
    });
    let mut wm = world_model(&config(WorldModelProvider::Veo, &server), &Cancel::new());
    let e = wm.generate(&request()).unwrap_err().to_string();
    assert!(
        e.contains("veo") && e.contains("Image violates policy"),
        "{e}"
    );
}

#[test]
fn luma_generation_until_completed_and_its_failures() {
    let video = mp4();
    let base = Arc::new(Mutex::new(String::new()));
    let b2 = base.clone();
    let server = FakeServer::start(move |r, i| {
        let url = b2.lock().unwrap().clone();
        match (r.method.as_str(), r.route()) {
            ("POST", "/dream-machine/v1/generations") => {
                Reply::json(201, json!({"id": "g1", "state": "queued"}))
            }
            ("GET", "/dream-machine/v1/generations/g1") if i < 3 => {
                Reply::json(200, json!({"id": "g1", "state": "dreaming"}))
            }
            ("GET", "/dream-machine/v1/generations/g1") => Reply::json(
                200,
                json!({"id": "g1", "state": "completed", "assets": {"video": format!("{url}/g1.mp4")}}),
            ),
            ("GET", "/g1.mp4") => Reply::bytes(200, "video/mp4", video.clone()),
            _ => Reply::json(404, json!({"detail": "no"})),
        }
    });
    *base.lock().unwrap() = server.url();
    let mut wm = world_model(&config(WorldModelProvider::Luma, &server), &Cancel::new());
    assert_video(&wm.generate(&request()).unwrap());
    let q = &server.requests()[0];
    assert_eq!(
        q.header("authorization"),
        Some(format!("Bearer {KEY}").as_str())
    );
    let body = q.json();
    assert_eq!(body["model"], "ray-2");
    assert_eq!(body["keyframes"]["frame0"]["type"], "image");
    assert_eq!(
        png_of_data_uri(body["keyframes"]["frame0"]["url"].as_str().unwrap()),
        (32, 24)
    );

    let failing = FakeServer::start(|r, _| match r.method.as_str() {
        "POST" => Reply::json(201, json!({"id": "g2", "state": "queued"})),
        _ => Reply::json(
            200,
            json!({"id": "g2", "state": "failed", "failure_reason": "400: prompt not allowed"}),
        ),
    });
    let mut wm = world_model(&config(WorldModelProvider::Luma, &failing), &Cancel::new());
    let e = wm.generate(&request()).unwrap_err().to_string();
    assert!(e.contains("g2 failed: 400: prompt not allowed"), "{e}");
}

#[test]
fn comfyui_uploads_the_frame_injects_the_prompt_and_fetches_the_output() {
    let video = mp4();
    let server = FakeServer::start(move |r, i| match (r.method.as_str(), r.route()) {
        ("POST", "/upload/image") => Reply::json(
            200,
            json!({"name": "physical-agent-frame.png", "subfolder": "", "type": "input"}),
        ),
        ("POST", "/prompt") => Reply::json(
            200,
            json!({"prompt_id": "c9", "number": 1, "node_errors": {}}),
        ),
        ("GET", "/history/c9") if i < 4 => Reply::json(200, json!({})),
        ("GET", "/history/c9") => Reply::json(
            200,
            json!({"c9": {"status": {"status_str": "success", "completed": true}, "outputs": {"12": {"gifs": [{"filename": "wan 00001.mp4", "subfolder": "", "type": "output", "format": "video/h264-mp4"}]}}}}),
        ),
        ("GET", "/view")
            if r.path.contains("filename=wan%2000001.mp4") && r.path.contains("type=output") =>
        {
            Reply::bytes(200, "video/mp4", video.clone())
        }
        _ => Reply::json(404, json!({"error": "not found"})),
    });
    let dir = tempfile::tempdir().unwrap();
    let workflow = dir.path().join("wan_i2v_api.json");
    std::fs::write(
        &workflow,
        json!({
            "6": {"class_type": "CLIPTextEncode", "inputs": {"text": "PLACEHOLDER", "clip": ["38", 0]}},
            "52": {"class_type": "LoadImage", "inputs": {"image": "example.png"}},
            "3": {"class_type": "KSampler", "inputs": {"seed": 0, "steps": 20}},
        })
        .to_string(),
    )
    .unwrap();
    let mut c = config(WorldModelProvider::Comfyui, &server);
    c.world_model.api_key_env = None;
    c.world_model.workflow = Some(workflow);
    c.world_model.comfyui.prompt_node = "6".into();
    c.world_model.comfyui.image_node = "52".into();
    c.world_model.comfyui.seed_node = Some("3".into());
    let mut wm = c
        .build_world_model(&Cancel::new(), &|_| None)
        .unwrap()
        .unwrap();
    assert_video(&wm.generate(&request()).unwrap());
    let reqs = server.requests();
    let upload = &reqs[0];
    assert!(upload
        .header("content-type")
        .unwrap()
        .starts_with("multipart/form-data; boundary="));
    let text = String::from_utf8_lossy(&upload.body);
    assert!(
        text.contains("name=\"image\"; filename=\"physical-agent-")
            && text.contains("Content-Type: image/png")
    );
    assert!(upload.body.windows(4).any(|w| w == b"\x89PNG"));
    let queued = reqs[1].json();
    assert_eq!(queued["prompt"]["6"]["inputs"]["text"], request().prompt);
    assert_eq!(queued["prompt"]["6"]["inputs"]["clip"], json!(["38", 0]));
    assert_eq!(
        queued["prompt"]["52"]["inputs"]["image"],
        "physical-agent-frame.png"
    );
    assert_eq!(queued["prompt"]["3"]["inputs"]["seed"], 42);
    assert!(queued["client_id"]
        .as_str()
        .unwrap()
        .starts_with("physical-agent-"));
}

#[test]
fn an_output_that_is_not_a_video_is_a_clear_error() {
    let server = FakeServer::start(|r, _| match r.method.as_str() {
        "POST" => Reply::json(
            201,
            json!({"id": "p5", "status": "succeeded", "output": "data:video/mp4;base64,PGh0bWw+"}),
        ),
        _ => Reply::json(404, json!({})),
    });
    let mut wm = world_model(
        &config(WorldModelProvider::Replicate, &server),
        &Cancel::new(),
    );
    let e = wm.generate(&request()).unwrap_err().to_string();
    assert!(e.contains("cannot be decoded"), "{e}");
}

#[test]
fn identical_generations_come_from_the_cache() {
    let video = mp4();
    let b64 = base64::engine::general_purpose::STANDARD.encode(&video);
    let server = FakeServer::start(move |_, _| {
        Reply::json(
            201,
            json!({"id": "p6", "status": "succeeded", "output": format!("data:video/mp4;base64,{b64}")}),
        )
    });
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(WorldModelProvider::Replicate, &server);
    c.cache.enabled = true;
    c.cache.dir = Some(dir.path().to_path_buf());
    assert_video(
        &world_model(&c, &Cancel::new())
            .generate(&request())
            .unwrap(),
    );
    let mut again = world_model(&c, &Cancel::new());
    assert_video(&again.generate(&request()).unwrap());
    assert_eq!(server.requests().len(), 1);
    assert!(again.drain_calls()[0].cached);
    let mut other = request();
    other.seed = 43;
    again.generate(&other).unwrap();
    assert_eq!(server.requests().len(), 2, "another seed is another video");
}

#[test]
fn a_batch_of_candidates_is_sent_at_once() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let video = mp4();
    let b64 = base64::engine::general_purpose::STANDARD.encode(&video);
    let in_flight = Arc::new(AtomicUsize::new(0));
    let most = Arc::new(AtomicUsize::new(0));
    let (f2, m2) = (in_flight.clone(), most.clone());
    let server = FakeServer::start(move |_, _| {
        let now = f2.fetch_add(1, Ordering::SeqCst) + 1;
        m2.fetch_max(now, Ordering::SeqCst);
        std::thread::sleep(std::time::Duration::from_millis(300));
        f2.fetch_sub(1, Ordering::SeqCst);
        Reply::json(
            201,
            json!({"id": "p", "status": "succeeded", "output": format!("data:video/mp4;base64,{b64}")}),
        )
    });
    let mut wm = world_model(
        &config(WorldModelProvider::Replicate, &server),
        &Cancel::new(),
    );
    let requests: Vec<VideoRequest> = (0..4)
        .map(|k| VideoRequest {
            seed: k,
            after: None,
            ..request()
        })
        .collect();
    let videos = wm.generate_batch(&requests);
    assert_eq!(videos.len(), 4);
    videos
        .iter()
        .for_each(|v| assert_video(v.as_ref().unwrap()));
    assert!(
        most.load(Ordering::SeqCst) >= 2,
        "the requests were sent one after another"
    );
    let seeds: Vec<u64> = server
        .requests()
        .iter()
        .map(|r| r.json()["input"]["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds.len(), 4);
    assert_eq!(wm.drain_calls().len(), 4);
}

#[test]
fn veo_and_luma_cancel_their_work_on_the_deadline() {
    let veo = FakeServer::start(|r, _| match (r.method.as_str(), r.route()) {
        ("POST", "/v1beta/operations/slow:cancel") => Reply::json(200, json!({})),
        ("POST", _) => Reply::json(200, json!({"name": "operations/slow"})),
        _ => Reply::json(200, json!({"name": "operations/slow", "done": false})),
    });
    let mut c = config(WorldModelProvider::Veo, &veo);
    c.world_model.video.generation_timeout_s = 0.15;
    assert!(world_model(&c, &Cancel::new())
        .generate(&request())
        .unwrap_err()
        .to_string()
        .contains("timed out"));
    assert!(veo
        .requests()
        .iter()
        .any(|r| r.method == "POST" && r.route() == "/v1beta/operations/slow:cancel"));

    let luma = FakeServer::start(|r, _| match r.method.as_str() {
        "POST" => Reply::json(201, json!({"id": "g9", "state": "queued"})),
        "DELETE" => Reply::bytes(204, "text/plain", Vec::new()),
        _ => Reply::json(200, json!({"id": "g9", "state": "dreaming"})),
    });
    let mut c = config(WorldModelProvider::Luma, &luma);
    c.world_model.video.generation_timeout_s = 0.15;
    assert!(world_model(&c, &Cancel::new())
        .generate(&request())
        .is_err());
    assert!(luma
        .requests()
        .iter()
        .any(|r| r.method == "DELETE" && r.route() == "/dream-machine/v1/generations/g9"));
}

#[test]
fn comfyui_interrupts_and_dequeues_a_workflow_past_its_deadline() {
    let server = FakeServer::start(|r, _| match (r.method.as_str(), r.route()) {
        ("POST", "/upload/image") => Reply::json(
            200,
            json!({"name": "f.png", "subfolder": "", "type": "input"}),
        ),
        ("POST", "/prompt") => Reply::json(
            200,
            json!({"prompt_id": "c1", "number": 1, "node_errors": {}}),
        ),
        ("POST", _) => Reply::json(200, json!({})),
        _ => Reply::json(200, json!({})),
    });
    let dir = tempfile::tempdir().unwrap();
    let workflow = dir.path().join("wf.json");
    std::fs::write(
        &workflow,
        json!({"6": {"inputs": {"text": ""}}, "52": {"inputs": {"image": ""}}}).to_string(),
    )
    .unwrap();
    let mut c = config(WorldModelProvider::Comfyui, &server);
    c.world_model.api_key_env = None;
    c.world_model.workflow = Some(workflow);
    c.world_model.comfyui.prompt_node = "6".into();
    c.world_model.comfyui.image_node = "52".into();
    c.world_model.video.generation_timeout_s = 0.15;
    let mut wm = c
        .build_world_model(&Cancel::new(), &|_| None)
        .unwrap()
        .unwrap();
    assert!(wm
        .generate(&request())
        .unwrap_err()
        .to_string()
        .contains("timed out"));
    let reqs = server.requests();
    assert!(reqs.iter().any(|r| r.route() == "/interrupt"));
    let dequeue = reqs
        .iter()
        .find(|r| r.route() == "/queue")
        .expect("a queue delete");
    assert_eq!(dequeue.json()["delete"], json!(["c1"]));
}
