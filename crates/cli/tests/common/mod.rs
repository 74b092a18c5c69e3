//! Helpers shared by the command line's tests.
// Each test binary uses its own subset.
#![allow(dead_code)]

use std::path::Path;
use std::process::Output;

/// Standard output of a command that must have succeeded (else both
/// streams are shown).
pub fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `results.json` in `dir` without what differs between runs of the same
/// seeds: wall times and where each run folder is.
pub fn results(dir: &Path) -> Vec<serde_json::Value> {
    let v: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    v.into_iter()
        .map(|mut r| {
            let o = r.as_object_mut().unwrap();
            o.remove("wall_time_s");
            o.remove("run_dir");
            r
        })
        .collect()
}

/// A vendor's single-arm URDF used twice, as published
/// (`tests/data/vendor_pair`): the embodiment file.
pub fn vendor_pair() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/vendor_pair/pair.toml")
}
