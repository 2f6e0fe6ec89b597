//! backstep: simulation of adaptive neural finite-time control of stochastic pure-feedback
//! systems with full state constraints, actuator faults and backlash-like hysteresis.
//!
//! "SPEC x.y" in these docs, in the command-line help and in the API description means
//! section x.y of `docs/SPEC.md` in the source tree: the model, the decisions where the
//! paper is silent, and the contracts (job spec, results, command line, HTTP).
//!
//! The dependencies point one way: `cli` uses `http` and `report`; `http` uses `jobs`;
//! `jobs` and `report` use `study`, which runs many variants of a spec and reduces them to
//! statistics; everything uses `sim`, the paper's mathematics and nothing else.

pub mod cli;
pub mod csv;
pub mod datadir;
pub mod design_cli;
pub mod http;
pub mod jobs;
pub mod lab;
pub mod presets;
pub mod report;
pub mod sim;
pub mod study;
