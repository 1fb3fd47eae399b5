//! `nimbus render SCENE.toml [overrides]`: load a scene file, render it,
//! write the EXR/PNG outputs and print a summary.
//!
//! Exit status: 0 on success, 1 on a scene or output error, 130 when
//! interrupted by Ctrl-C (after writing what was done).
//!
//! `--preview` is a quick look: the `preview` quality preset (4 spp, one
//! volume bounce with the multiple-scattering approximation on camera
//! vertices, or the scene's own single scattering), the longer image side
//! scaled down to [`PREVIEW_MAX_SIDE`], every bound field loaded at the
//! coarse level whose voxels are about a pixel (`field::coarse`), and
//! outputs renamed `NAME.preview.EXT` so the full render's files are never
//! overwritten. Explicit options (`--quality`, `--spp`, `--res`,
//! `--field-level`, `-o`) win over what preview picks; the summary says
//! what it picked.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Instant;

use nimbus::render::{Options, SceneSource, field_levels, load, render, write_outputs};
use nimbus_runtime::field::coarse;
use nimbus_runtime::render::{Progress, install_ctrlc, summary};
use nimbus_runtime::settings::Crop;
use nimbus_runtime::settings::quality::Quality;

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
    /// Quality preset: preview, draft, production or reference (explicit
    /// options such as --spp override it).
    #[arg(long, value_parser = parse_quality)]
    pub quality: Option<Quality>,
    /// Adaptive sampling: stop each pixel when its estimated relative error
    /// falls below this (e.g. 0.02 = 2%).
    #[arg(long, value_parser = parse_positive)]
    pub target_error: Option<f32>,
    /// Adaptive sampling: samples every pixel takes first.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub min_spp: Option<u32>,
    /// Cap on samples per pixel for adaptive and time-limited renders
    /// (adaptive default: --spp).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub max_spp: Option<u32>,
    /// Render whole progressive passes for this many seconds and keep the
    /// last complete one (the first pass always completes).
    #[arg(long, value_name = "SECONDS", value_parser = parse_positive)]
    pub time_limit: Option<f32>,
    /// Quick look: preview preset, longer side at most 160, coarse fields,
    /// output NAME.preview.exr/png (explicit options still win).
    #[arg(long)]
    pub preview: bool,
    /// Load every field at this coarse level (voxels 2^K times as large;
    /// default: as stored, or with --preview about a pixel per voxel).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(0..=coarse::MAX_LEVEL as i64))]
    pub field_level: Option<u32>,
    /// Render only this window, X0,Y0,X1,Y1 in pixels (half-open): its
    /// pixels are exactly the whole render's, written as an EXR data
    /// window inside the whole image (`nimbus merge` assembles crops).
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = Crop::parse)]
    pub crop: Option<Crop>,
    /// The frame `$F`, `$F4` and `####` in the scene's paths resolve to
    /// (replaces `[render] frame`).
    #[arg(long, allow_negative_numbers = true)]
    pub frame: Option<i64>,
    /// Progress as plain lines even on a terminal.
    #[arg(long)]
    pub plain: bool,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `--preview`'s longest image side.
pub const PREVIEW_MAX_SIDE: u32 = nimbus::render::PREVIEW_MAX_SIDE;

fn parse_quality(s: &str) -> Result<Quality, String> {
    Quality::parse(s).ok_or_else(|| format!("unknown quality `{s}` (expected {})", Quality::names()))
}

fn parse_positive(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("expected a positive number, got `{s}`")),
    }
}

fn parse_res(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or("expected WxH, e.g. 640x360")?;
    let w: u32 = w.trim().parse().map_err(|_| format!("bad width `{w}`"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("bad height `{h}`"))?;
    nimbus::render::check_resolution(w, h)?;
    Ok((w, h))
}

pub fn run(args: Args) -> ExitCode {
    let t0 = Instant::now();
    let opts = Options {
        spp: args.spp,
        resolution: args.res,
        seed: args.seed,
        threads: args.threads,
        output: args.output.clone(),
        set: args.set.clone(),
        quality: args.quality,
        target_error: args.target_error,
        min_spp: args.min_spp,
        max_spp: args.max_spp,
        time_limit: args.time_limit,
        preview: args.preview,
        field_level: args.field_level,
        frame: args.frame,
        crop: args.crop,
    };
    let scene = match load(SceneSource::File(&args.scene), &opts) {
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
        let sp = &st.sampling;
        let mut spp = match (sp.target_error, sp.time_limit) {
            (Some(e), _) => format!(
                "adaptive to {}% rel. error, {}..{} spp",
                100.0 * e,
                sp.min_spp.min(sp.max_spp.unwrap_or(st.spp)),
                sp.max_spp.unwrap_or(st.spp)
            ),
            (None, Some(_)) => format!("progressive up to {} spp", sp.max_spp.unwrap_or(65536)),
            (None, None) => format!("{} spp", st.spp),
        };
        if let Some(t) = sp.time_limit {
            spp += &format!(", time limit {t} s");
        }
        if let Some(q) = st.quality {
            spp += &format!(", quality {}", q.name());
        }
        eprintln!(
            "rendering {} at {}x{}, {spp}, {} lights, {} primitives, {} volumes",
            args.scene.display(),
            st.width,
            st.height,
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
    let (film, stats) = match render(&scene, progress, &cancel, None) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let t1 = Instant::now();
    let mut failed = false;
    for (p, r) in write_outputs(st, &film, &stats) {
        match r {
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
    if args.preview || args.field_level.is_some() {
        let levels = field_levels(&scene.media);
        eprintln!(
            "{}: {}x{}, {} spp, fields: {}",
            if args.preview { "preview" } else { "field levels" },
            st.width,
            st.height,
            st.spp,
            if levels.is_empty() { "none (procedural)".to_string() } else { levels.join(", ") }
        );
    }
    if failed {
        ExitCode::FAILURE
    } else if stats.interrupted || cancel.load(Ordering::Relaxed) {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    }
}
