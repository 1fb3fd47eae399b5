//! The `nimbus` command line: one subcommand per job, each in `cmd/`. A
//! command parses its arguments, calls the `nimbus` library, and prints;
//! the developer commands (benchmarks, generators) are `nimbus-dev`'s
//! (`dev/`).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

#[derive(Parser)]
#[command(
    name = "nimbus",
    version,
    about = "Nimbus: volume shading language and path-traced volume renderer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check shaders and print diagnostics (exit 1 on any error).
    Check(cmd::check::Args),
    /// Evaluate a shader or shader group at points (like OSL's testshade).
    Shade(cmd::shade::Args),
    /// Describe the fields in a .f3d / .vdb / .raw volume file.
    Info(cmd::info::Args),
    /// Render a scene file.
    Render(cmd::render::Args),
    /// Assemble crops of one render (`render --crop`) into the whole image.
    Merge(cmd::merge::Args),
    /// Run shader unit tests (`*_test.osl`) in the interpreter and the JIT.
    TestShaders(cmd::test_shaders::Args),
    /// Write a geometric proxy (OBJ boxes) of a volume file's field.
    Proxy(cmd::proxy::Args),
    /// Run a smoke and fire simulation preset and write its frames (VDB or Field3D).
    Sim(cmd::sim::Args),
    /// Live shader editing: serve the scene's image in a browser, re-rendered
    /// whenever a file it reads is saved or a parameter is moved.
    Serve(cmd::serve::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check(a) => cmd::check::run(a),
        Command::Shade(a) => cmd::shade::run(a),
        Command::Info(a) => cmd::info::run(a),
        Command::Render(a) => cmd::render::run(a),
        Command::Merge(a) => cmd::merge::run(a),
        Command::TestShaders(a) => cmd::test_shaders::run(a),
        Command::Proxy(a) => cmd::proxy::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Serve(a) => cmd::serve::run(a),
    }
}
