//! The paper's evaluation: [`stats`] (Wilson and t intervals, one-way ANOVA,
//! Kaplan-Meier), the [`published`] tables as data, and their recomputation
//! ([`paper`]); our own experiments' outcomes, reports and comparisons
//! ([`experiment`]), and their [`plots`].

pub mod experiment;
pub mod paper;
pub mod plots;
pub mod published;
pub mod stats;
pub mod sweep;
