//! The run page in a real browser: a run's `report.html` opened from disk
//! in headless Chromium, its videos loaded and played, every section there,
//! and a screenshot saved for a person to look at.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Chromium, or why the test cannot run. CI sets
/// `PHYSICAL_AGENT_REQUIRE_BROWSER=1` so a missing browser fails there.
fn chromium() -> Option<PathBuf> {
    let candidates = [
        "chromium",
        "chromium-browser",
        "google-chrome",
        "google-chrome-stable",
    ];
    let found = std::env::var_os("PHYSICAL_AGENT_CHROMIUM")
        .map(PathBuf::from)
        .or_else(|| {
            candidates.iter().find_map(|name| {
                std::env::split_paths(&std::env::var_os("PATH")?)
                    .map(|dir| dir.join(name))
                    .find(|p| p.is_file())
            })
        });
    if found.is_none() {
        assert!(
            std::env::var_os("PHYSICAL_AGENT_REQUIRE_BROWSER").is_none(),
            "PHYSICAL_AGENT_REQUIRE_BROWSER is set but no Chromium was found (install Debian's chromium)"
        );
        eprintln!("skipped: no Chromium found (install Debian's `chromium`, or set PHYSICAL_AGENT_CHROMIUM)");
    }
    found
}

fn headless(browser: &Path) -> Command {
    let mut c = Command::new(browser);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--hide-scrollbars",
        "--mute-audio",
        "--autoplay-policy=no-user-gesture-required",
    ]);
    c
}

#[test]
fn a_run_page_plays_its_videos_and_shows_every_section_in_chromium() {
    let Some(browser) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args([
            "run",
            "--task",
            "lift the ball",
            "--seed",
            "2",
            "--max-attempts",
            "3",
        ])
        .args(["--adapter-samples", "800", "--data"])
        .arg(dir.path().join("data"))
        .arg("--out")
        .arg(dir.path().join("runs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let run = PathBuf::from(stdout.lines().last().unwrap().trim());
    let page = run.join("report.html");
    assert!(page.exists());
    let url = format!("file://{}", page.canonicalize().unwrap().display());

    let profile = tempfile::tempdir().unwrap();
    let dom = headless(&browser)
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(["--virtual-time-budget=30000", "--dump-dom"])
        .arg(format!("{url}#selftest"))
        .output()
        .unwrap();
    let html = String::from_utf8_lossy(&dom.stdout);
    let start = html.find("<pre id=\"selftest\">").unwrap_or_else(|| {
        panic!(
            "the self-check did not report; stderr: {}",
            String::from_utf8_lossy(&dom.stderr)
        )
    });
    let rest = &html[start + "<pre id=\"selftest\">".len()..];
    let json = &rest[..rest.find("</pre>").unwrap()];
    let report: serde_json::Value =
        serde_json::from_str(&json.replace("&quot;", "\"").replace("&amp;", "&"))
            .unwrap_or_else(|e| panic!("{e}: {json}"));

    let sections: Vec<&str> = report["sections"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|s| s.as_str())
        .collect();
    for wanted in [
        "summary",
        "configuration",
        "plan",
        "timeline",
        "steps",
        "step",
        "prompt",
        "video",
        "overlay",
        "images",
        "joints",
        "verifier",
        "verdict",
    ] {
        assert!(
            sections.contains(&wanted),
            "section {wanted} missing: {sections:?}"
        );
    }
    let videos = report["videos"].as_array().unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    // Each step with an imagined video shows it and its overlay.
    let with_video = summary["history"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|h| {
            run.join(h["folder"].as_str().unwrap())
                .join("video.mp4")
                .exists()
        })
        .count();
    assert!(with_video > 0);
    assert_eq!(videos.len(), 2 * with_video, "{report}");
    for v in videos {
        assert!(v["error"].is_null(), "a video failed: {v}");
        assert!(
            v["duration"].as_f64().unwrap_or(0.0) > 0.0,
            "no duration: {v}"
        );
        assert_eq!(v["played"], true, "did not play: {v}");
    }

    let shot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let status = headless(&browser)
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(["--window-size=1280,3600", "--virtual-time-budget=5000"])
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(
        shot.exists(),
        "no screenshot: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    eprintln!("screenshot: {}", shot.display());
}
