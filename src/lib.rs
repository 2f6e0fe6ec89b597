//! backstep: simulation of adaptive neural finite-time control of stochastic pure-feedback
//! systems with full state constraints, actuator faults and backlash-like hysteresis.
//!
//! The dependencies point one way: `cli` and `http` use `jobs`, and `jobs` uses `sim`.
//! [`sim`] is the paper's mathematics and nothing else.

pub mod cli;
pub mod http;
pub mod jobs;
pub mod report;
pub mod sim;
pub mod study;
