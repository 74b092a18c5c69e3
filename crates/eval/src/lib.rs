//! The paper's evaluation: [`stats`] (Wilson and t intervals, one-way ANOVA,
//! Kaplan-Meier), the [`published`] tables as data, and their recomputation
//! ([`paper`]); our own experiments' outcomes, reports and comparisons
//! ([`experiment`]), and their [`plots`].
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod experiment;
pub mod paper;
pub mod plots;
pub mod published;
pub mod stats;
pub mod sweep;
