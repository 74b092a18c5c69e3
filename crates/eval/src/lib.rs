//! The paper's evaluation: [`stats`] (Wilson and t intervals, one-way ANOVA,
//! Kaplan-Meier), the [`published`] tables as data, and their recomputation
//! ([`paper`]).

pub mod paper;
pub mod plots;
pub mod published;
pub mod stats;
