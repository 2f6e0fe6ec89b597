//! Studies: many runs of variants of one spec on common Brownian paths.

pub mod convergence;
