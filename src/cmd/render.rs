//! `nimbus render SCENE.toml [overrides]`: load a scene file, render it,
//! write the EXR/PNG outputs and print a summary.
//!
//! Exit status: 0 on success, 1 on a scene or output error, 130 when
//! interrupted by Ctrl-C (after writing what was done).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Instant;

use nimbus_runtime::render::{Progress, install_ctrlc, render, summary};
use nimbus_runtime::scene::{Overrides, load};

#[derive(clap::Args)]
pub struct Args {
    /// The scene file (TOML).
    pub scene: PathBuf,
    /// Samples per pixel (1..=65536).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub spp: Option<u32>,
    /// Image size, WxH (e.g. 640x360).
    #[arg(long, value_parser = parse_res)]
    pub res: Option<(u32, u32)>,
    /// Random seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Render threads (0 = all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output file: `.png` replaces the PNG output, anything else the EXR.
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// Override any scene key: `--set render.spp=64`,
    /// `--set lights.0.intensity=[1,2,3]`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Progress as plain lines even on a terminal.
    #[arg(long)]
    pub plain: bool,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

fn parse_res(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or("expected WxH, e.g. 640x360")?;
    let w: u32 = w.trim().parse().map_err(|_| format!("bad width `{w}`"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("bad height `{h}`"))?;
    if w == 0 || h == 0 || w > 65536 || h > 65536 || (w as u64) * (h as u64) > 1 << 28 {
        return Err(format!(
            "image size must be between 1x1 and 65536x65536 (at most 2^28 pixels), got {w}x{h}"
        ));
    }
    Ok((w, h))
}

pub fn run(args: Args) -> ExitCode {
    let t0 = Instant::now();
    let ov = Overrides {
        spp: args.spp,
        resolution: args.res,
        seed: args.seed,
        threads: args.threads,
        output: args.output.clone(),
        set: args.set.clone(),
    };
    let scene = match load(&args.scene, &ov) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let t_load = t0.elapsed();
    let st = &scene.settings;
    if st.exr.is_none() && st.png.is_none() {
        eprintln!(
            "error: {}: no output: set [output] exr/png in the scene or pass -o FILE",
            args.scene.display()
        );
        return ExitCode::FAILURE;
    }
    if !args.quiet {
        eprintln!(
            "rendering {} at {}x{}, {} spp, {} lights, {} primitives, {} volumes",
            args.scene.display(),
            st.width,
            st.height,
            st.spp,
            scene.lights.len(),
            scene.shapes.len(),
            scene.media.len()
        );
    }
    let cancel = install_ctrlc();
    let progress = if args.quiet {
        Progress::Quiet
    } else if args.plain {
        Progress::Plain
    } else {
        Progress::Auto
    };
    let (film, stats) = match render(&scene, progress, &cancel) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let t1 = Instant::now();
    let mut failed = false;
    if let Some(p) = &st.exr {
        match nimbus_runtime::output::write_exr(p, &film, st.half) {
            Ok(()) => eprintln!("wrote {}", p.display()),
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if let Some(p) = &st.png {
        match nimbus_runtime::output::write_png(p, &film) {
            Ok(()) => eprintln!("wrote {}", p.display()),
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    let t_write = t1.elapsed();
    eprint!(
        "{}",
        summary(&stats, &[("load+build", t_load), ("render", stats.render_time), ("write", t_write)])
    );
    if failed {
        ExitCode::FAILURE
    } else if stats.interrupted || cancel.load(Ordering::Relaxed) {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    }
}
