//! Empty. With a build script the crate's build-dependencies are part of
//! the build, so their features unify with the proc-macros' (the way
//! cargo-hakari's workspace-hack crates do it).
fn main() {}
