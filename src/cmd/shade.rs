//! `nimbus shade` (to be written).

use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> ExitCode {
    eprintln!("nimbus shade: not available yet");
    ExitCode::FAILURE
}
