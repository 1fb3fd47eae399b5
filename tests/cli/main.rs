//! End-to-end tests of the `nimbus` binary, one test binary with a module
//! per area. It belongs to the root `nimbus` package so that Cargo builds
//! the binary and names it in `CARGO_BIN_EXE_nimbus`.

mod commands;
mod denoise;
mod library;
mod preview;
mod python_package;
mod render_trade;
mod serve;
mod serve_browser;
mod serve_util;
mod shade;
mod sim;
