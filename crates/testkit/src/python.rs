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

/// What Debian's Python must run for GStreamer's RTSP server (the camera
/// peer `gst_camera_server.py`).
pub const GST_RTSP_SERVER: &str = "import gi; gi.require_version('GstRtspServer', '1.0'); from gi.repository import GstRtspServer";

/// Whether the Python at `python` runs `code` (for a peer needing a
/// Python other than the one on PATH, such as Debian's with its GObject
/// bindings). Otherwise as [`python_can_import`].
pub fn python_at_runs(python: &str, code: &str, require: &str, install: &str) -> bool {
    succeeds(python, &["-c", code], python, require, install)
}

fn python_succeeds(args: &[&str], what: &str, require: &str, install: &str) -> bool {
    succeeds("python3", args, what, require, install)
}

fn succeeds(python: &str, args: &[&str], what: &str, require: &str, install: &str) -> bool {
    let ok = Command::new(python)
        .args(args)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os(require).is_none(),
            "{python} that can load {what} is required here ({require} is set)"
        );
        eprintln!("skipped: {python} cannot load {what} ({install})");
    }
    ok
}
