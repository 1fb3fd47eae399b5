//! `nimbus info` (to be written).

use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> ExitCode {
    eprintln!("nimbus info: not available yet");
    ExitCode::FAILURE
}
