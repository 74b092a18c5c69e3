//! Nothing to call. A dev-dependency of the binary whose only job is
//! feature unification: see its `Cargo.toml`.
