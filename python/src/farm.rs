//! The command line of `python -m nimbus.farm` (`nimbus/farm.py` runs the
//! job on Ray). It is parsed here, with clap, so that the per-frame
//! options are `nimbus render`'s own ([`nimbus::render::Flags`],
//! flattened as the CLI flattens them): the same names, help, ranges and
//! error messages. `--frame`, `--frames` and `--tiles` are declared as
//! `nimbus render` declares them (`src/cmd/render.rs`).

use std::path::PathBuf;

use clap::{Args, FromArgMatches, Subcommand};
use nimbus::render::Flags;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::options;

#[derive(clap::Parser)]
#[command(
    name = "python -m nimbus.farm",
    about = "Render a shot on a Ray cluster: each task renders one frame, or one crop of a frame"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene's frames and tiles on Ray (the options after the
    /// scene are `nimbus render`'s).
    Render(Render),
}

#[derive(Args)]
struct Render {
    /// The scene file (TOML).
    scene: PathBuf,
    // The options of each frame's render, as `nimbus render` takes them.
    #[command(flatten)]
    flags: Flags,
    /// The frame `$F`, `$F4` and `####` in the scene's paths resolve to
    /// (replaces `[render] frame`).
    #[arg(long, allow_negative_numbers = true, conflicts_with = "frames")]
    frame: Option<i64>,
    /// Render frames A to B (every STEPth): `--frames 1-24`, `1-24x2`.
    #[arg(long, value_name = "A-B[xSTEP]", allow_hyphen_values = true)]
    frames: Option<String>,
    /// Split each frame into this many crops (bands of rows), rendered as
    /// separate tasks and merged (`nimbus.merge`) into the frame's EXR.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=i64::from(nimbus::tasks::MAX_TILES)))]
    tiles: u32,
    /// CPUs of the local Ray cluster started without --address (default:
    /// all of this machine's).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    workers: Option<u32>,
    /// Join this Ray cluster instead of starting a local one.
    #[arg(long)]
    address: Option<String>,
    /// Progress as plain lines (the farm's progress always is; accepted
    /// as `nimbus render` accepts it).
    #[arg(long)]
    plain: bool,
    /// No progress output (errors are still printed).
    #[arg(long, short)]
    quiet: bool,
    /// Fault injection for the tests: the first task to find this file
    /// missing creates it and kills its own worker.
    #[arg(long, value_name = "MARKER", hide = true)]
    kill_one_worker: Option<PathBuf>,
}

/// `python -m nimbus.farm`'s command line (`argv` without the program
/// name) as a dict: `scene`, `frame`, `frames`, `tiles`, `workers`,
/// `address`, `quiet`, `kill_one_worker`, and `render`, the keyword
/// arguments of `nimbus.render` that the flags give. On `--help` or an
/// error: `{"exit": status, "message": text, "stderr": bool}` with
/// clap's text, for the caller to print and exit with.
#[pyfunction]
#[pyo3(name = "_farm_args")]
pub fn farm_args<'py>(py: Python<'py>, argv: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let command =
        <Cli as clap::CommandFactory>::command().no_binary_name(true).bin_name("python -m nimbus.farm");
    let parsed = command.try_get_matches_from(argv).and_then(|m| Cli::from_arg_matches(&m));
    let Command::Render(r) = match parsed {
        Ok(cli) => cli.command,
        Err(e) => {
            d.set_item("exit", e.exit_code())?;
            d.set_item("message", e.render().to_string())?;
            d.set_item("stderr", e.use_stderr())?;
            return Ok(d);
        }
    };
    d.set_item("scene", r.scene.display().to_string())?;
    d.set_item("frame", r.frame)?;
    d.set_item("frames", r.frames)?;
    d.set_item("tiles", r.tiles)?;
    d.set_item("workers", r.workers)?;
    d.set_item("address", r.address)?;
    d.set_item("quiet", r.quiet)?;
    d.set_item("kill_one_worker", r.kill_one_worker.map(|p| p.display().to_string()))?;
    d.set_item("render", options::flags_kwargs(py, &r.flags)?)?;
    Ok(d)
}
