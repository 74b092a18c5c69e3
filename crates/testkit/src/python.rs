//! Test peers written in Python with vendors' own packages (Ray, Cyclone
//! DDS, pyarrow, openpi-client): whether they can run here.

use std::process::{Command, Stdio};

/// Whether `python3` can `import {modules}` (a comma-separated Python
/// import list). When it cannot, the test should say so and pass: this
/// prints how to install them (`install`), unless the environment variable
/// `require` is set (CI sets it once the install worked), where it panics.
pub fn python_can_import(modules: &str, require: &str, install: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os(require).is_none(),
            "python3 that can import {modules} is required here ({require} is set)"
        );
        eprintln!("skipped: python3 cannot import {modules} ({install})");
    }
    ok
}
