//! The one integration test binary: the command line, the HTTP API and the websocket, each
//! driven as a user would.

mod cli;
mod ensemble;
