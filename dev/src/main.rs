//! The `nimbus-dev` command line: one subcommand per developer tool
//! (see the library's module docs).

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use nimbus_dev::{bench, example_fields};

#[derive(Parser)]
#[command(name = "nimbus-dev", version, about = "Nimbus developer commands: benchmarks and generators")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a benchmark and print its table.
    Bench(bench::Args),
    /// Write the example scenes' generated fields (examples/data/*.f3d).
    MakeExampleFields(example_fields::Args),
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Bench(a) => bench::run(a),
        Command::MakeExampleFields(a) => example_fields::run(a),
    }
}
