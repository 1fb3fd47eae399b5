//! `nimbus bench` (to be written).

use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> ExitCode {
    eprintln!("nimbus bench: not available yet");
    ExitCode::FAILURE
}
