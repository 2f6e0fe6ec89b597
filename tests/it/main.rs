//! The one integration test binary: the command line, the HTTP API and the websocket, each
//! driven as a user would.

mod api;
mod assets;
mod backends;
mod chunks;
mod cli;
mod constants;
mod convergence;
mod datadir;
mod docs;
mod ensemble;
mod ensemble_jobs;
mod fuzz;
mod hardening;
mod helpers;
mod housekeeping;
mod lab;
mod openapi;
mod persistence;
mod presets;
mod process;
mod readback;
mod relay;
mod replicas;
mod stream;
mod sweep;
mod walls;
mod workspaces;
