//! The crate's integration tests, one binary: each file beside this
//! one is a module (one link on CI instead of one per file).

mod composition;
mod errors;
mod shipped;
