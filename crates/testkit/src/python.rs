//! Test peers written in Python with vendors' own packages (Ray, Cyclone
//! DDS, pyarrow, openpi-client, Unitree's SDK): whether they can run here.

use std::path::Path;
use std::process::{Command, Stdio};

/// Whether `python3` can `import {modules}` (a comma-separated Python
/// import list). When it cannot, the test should say so and pass: this
/// prints how to install them (`install`), unless the environment variable
/// `require` is set (CI sets it once the install worked), where it panics.
pub fn python_can_import(modules: &str, require: &str, install: &str) -> bool {
    python_succeeds(
        &["-c", &format!("import {modules}")],
        modules,
        require,
        install,
    )
}

/// Whether the peer `script` loads what it needs: `python3 SCRIPT --check`
/// exits 0. Otherwise as [`python_can_import`].
pub fn python_peer_loads(script: &Path, require: &str, install: &str) -> bool {
    let path = script.to_string_lossy();
    python_succeeds(&[&path, "--check"], &path, require, install)
}

fn python_succeeds(args: &[&str], what: &str, require: &str, install: &str) -> bool {
    let ok = Command::new("python3")
        .args(args)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os(require).is_none(),
            "python3 that can load {what} is required here ({require} is set)"
        );
        eprintln!("skipped: python3 cannot load {what} ({install})");
    }
    ok
}
