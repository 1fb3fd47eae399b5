//! `nimbus check` (to be written).

use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> ExitCode {
    eprintln!("nimbus check: not available yet");
    ExitCode::FAILURE
}
