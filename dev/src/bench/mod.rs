//! `nimbus-dev bench <name> [--json]`: runs a benchmark and prints its table.
//!
//! One file per benchmark; this one only parses the arguments and
//! dispatches.

use std::path::PathBuf;
use std::process::ExitCode;

mod denoise;
mod emission;
mod jit;
mod jit_reference;
mod serve;
mod trade;
mod traversal;
mod volume;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    which: Which,
}

#[derive(clap::Subcommand)]
enum Which {
    /// Traversal of occupied space (DDA and kd-tree).
    Traversal {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// Rays per row.
        #[arg(long, default_value_t = 20_000)]
        rays: usize,
        /// The cloud64 raw volume (density_64.raw or its .json).
        #[arg(long, default_value = "/work/shared/reference/cloud64/density_64.raw")]
        cloud64: PathBuf,
    },
    /// Volume transport on cloud64: spp, marching step, tracking, the
    /// multiple-scattering approximation against brute force; time, RMSE
    /// against the Mitsuba references, efficiency.
    Volume {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// A short ladder (fewer spp rungs).
        #[arg(long)]
        quick: bool,
        /// Directory holding cloud64.toml and cloud64_ms.toml.
        #[arg(long)]
        scene_dir: Option<PathBuf>,
        /// Directory holding ref_a0.9_d2.exr and ref_a0.9_d64.exr.
        #[arg(long)]
        reference_dir: Option<PathBuf>,
    },
    /// Next-event estimation toward emitting media, on and off: a glowing
    /// sphere lighting a plane and the fire example; time, relative RMSE
    /// against a reference rendered in the same run, efficiency.
    Emission {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// One spp rung and a quarter of the reference's spp.
        #[arg(long)]
        quick: bool,
        /// Directory holding glowing_sphere.toml and fire.toml.
        #[arg(long)]
        scene_dir: Option<PathBuf>,
    },
    /// The speed/accuracy trade knob by knob (spp, presets, marching step,
    /// MS approximation) on cloud64 and fog_bank: time, RMSE against a
    /// reference, efficiency; optionally an error-against-time plot.
    Trade {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// A short ladder.
        #[arg(long)]
        quick: bool,
        /// Write an error-against-time plot (SVG).
        #[arg(long, value_name = "OUT.svg")]
        plot: Option<PathBuf>,
    },
    /// Denoising with OIDN: RMSE against a same-run reference of the
    /// beauty denoised at 16/32/64 spp and undenoised at 64/256 spp, with
    /// times, on cloud64 (single and multiple scattering), fire, explosion.
    Denoise {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// A 256-spp reference instead of 1024.
        #[arg(long)]
        quick: bool,
        /// Write side-by-side PNGs (16 spp, denoised, reference) here.
        #[arg(long, value_name = "DIR")]
        pictures: Option<PathBuf>,
    },
    /// JIT compile time and ns/sample of the JIT, the interpreter and
    /// hand-written Rust, for every library shader.
    Jit {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// Compilations per shader for the median compile time (at least 9).
        #[arg(long, default_value_t = 15)]
        repeats: usize,
        /// Sample points per pass.
        #[arg(long, default_value_t = 4096)]
        points: usize,
        /// Print, for the row NAME (e.g. `smoke_remap`, `group:smoke`),
        /// the specialized IR the JIT compiles, its Cranelift IR after
        /// optimization, the machine code and Cranelift's pass timings,
        /// instead of the table.
        #[arg(long, value_name = "NAME")]
        dump: Option<String>,
        /// Run only the rows whose name contains this.
        #[arg(long, value_name = "TEXT")]
        only: Option<String>,
    },
    /// `nimbus serve`: time from saving a shader file to the first
    /// refreshed image, on a temporary copy of a library example.
    Serve {
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
        /// The example scene (its first group layer or library shader is
        /// copied next to it as a file to edit).
        #[arg(long, default_value = "examples/fog_bank.toml")]
        scene: PathBuf,
        /// Saves to time.
        #[arg(long, default_value_t = 10)]
        edits: usize,
    },
}

pub fn run(args: Args) -> ExitCode {
    match args.which {
        Which::Traversal { json, rays, cloud64 } => traversal::run(json, rays, &cloud64),
        Which::Volume { json, quick, scene_dir, reference_dir } => {
            volume::run(json, quick, scene_dir, reference_dir)
        }
        Which::Emission { json, quick, scene_dir } => emission::run(json, quick, scene_dir),
        Which::Jit { dump: Some(name), .. } => jit::dump(&name),
        Which::Jit { dump: None, json, repeats, points, only } => {
            jit::run(json, repeats, points, only.as_deref())
        }
        Which::Trade { json, quick, plot } => trade::run(json, quick, plot),
        Which::Denoise { json, quick, pictures } => denoise::run(json, quick, pictures),
        Which::Serve { json, scene, edits } => serve::run(json, &scene, edits),
    }
}
