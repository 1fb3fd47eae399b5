//! `nimbus render SCENE.toml [overrides]`: load a scene file, render it,
//! write the EXR/PNG outputs and print a summary.
//!
//! Exit status: 0 on success, 1 on a scene or output error, 130 when
//! interrupted by Ctrl-C (after writing what was done).
//!
//! Sequences and farms: `--frames A-B[xSTEP]` renders each frame in turn
//! (a frame that fails is reported and the others still render; the exit
//! status is then 1). `--print-tasks [--tiles N]` renders nothing: it
//! prints, as JSON, one command line per frame and tile, and per frame
//! the `nimbus merge` command that assembles the tiles: what a Deadline,
//! Tractor or OpenCue job template needs ([`nimbus::tasks`]).
//!
//! `--preview` is a quick look: the `preview` quality preset (4 spp, one
//! volume bounce with the multiple-scattering approximation on camera
//! vertices, or the scene's own single scattering), the longer image side
//! scaled down to [`nimbus::render::PREVIEW_MAX_SIDE`], every bound field loaded at the
//! coarse level whose voxels are about a pixel (`field::coarse`), and
//! outputs renamed `NAME.preview.EXT` so the full render's files are never
//! overwritten. Explicit options (`--quality`, `--spp`, `--res`,
//! `--field-level`, `-o`) win over what preview picks; the summary says
//! what it picked.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Instant;

use nimbus::render::{Flags, Options, SceneSource, field_levels, load, render, write_outputs};
use nimbus::tasks;
use nimbus_runtime::output::merge;
use nimbus_runtime::render::summary;

use super::terminal::{Mode, ProgressDisplay, install_ctrlc};

#[derive(clap::Args)]
pub struct Args {
    /// The scene file (TOML).
    pub scene: PathBuf,
    // The options of each frame's render: `nimbus::render::Flags`, which
    // the Python farm (`python -m nimbus.farm render`) parses too.
    #[command(flatten)]
    pub flags: Flags,
    /// The frame `$F`, `$F4` and `####` in the scene's paths resolve to
    /// (replaces `[render] frame`).
    #[arg(long, allow_negative_numbers = true, conflicts_with = "frames")]
    pub frame: Option<i64>,
    /// Render frames A to B (every STEPth): `--frames 1-24`, `1-24x2`.
    #[arg(long, value_name = "A-B[xSTEP]", allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// Print the farm tasks (one command per frame and tile, and the merge
    /// commands) as JSON instead of rendering.
    #[arg(long)]
    pub print_tasks: bool,
    /// With --print-tasks: split each frame into this many crops (bands of
    /// rows).
    #[arg(long, value_name = "N", requires = "print_tasks", value_parser = clap::value_parser!(u32).range(1..=i64::from(nimbus::tasks::MAX_TILES)))]
    pub tiles: Option<u32>,
    /// Progress as plain lines even on a terminal.
    #[arg(long)]
    pub plain: bool,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

/// How one frame's render ended.
#[derive(Copy, Clone, PartialEq, Eq)]
enum Outcome {
    Done,
    Failed,
    Interrupted,
}

pub fn run(args: Args) -> ExitCode {
    let frames: Vec<Option<i64>> = match &args.frames {
        Some(s) => match tasks::parse_frames(s) {
            Ok(f) => f.into_iter().map(Some).collect(),
            Err(e) => {
                eprintln!("error: --frames: {e}");
                return ExitCode::FAILURE;
            }
        },
        None => vec![args.frame],
    };
    if args.print_tasks {
        return print_tasks(&args, &frames);
    }
    let mut failed = Vec::new();
    let mut written = std::collections::HashSet::new();
    for (i, &frame) in frames.iter().enumerate() {
        if let (Some(f), true) = (frame, frames.len() > 1) {
            eprintln!("frame {f} ({}/{})", i + 1, frames.len());
        }
        match render_frame(&args, frame, &mut written) {
            Outcome::Done => {}
            Outcome::Failed => failed.push(frame),
            Outcome::Interrupted => return ExitCode::from(130),
        }
    }
    if failed.is_empty() {
        return ExitCode::SUCCESS;
    }
    if frames.len() > 1 {
        let list: Vec<String> = failed.iter().flatten().map(i64::to_string).collect();
        eprintln!("error: {} of {} frames failed: {}", failed.len(), frames.len(), list.join(", "));
    }
    ExitCode::FAILURE
}

/// The command line's options for `frame` (or the file's own frame).
fn options(args: &Args, frame: Option<i64>) -> Options {
    args.flags.options(frame)
}

/// Renders one frame. `written` holds the outputs earlier frames of this
/// run wrote: a frame whose output would overwrite one is refused (its
/// path needs a frame token).
fn render_frame(
    args: &Args,
    frame: Option<i64>,
    written: &mut std::collections::HashSet<PathBuf>,
) -> Outcome {
    let t0 = Instant::now();
    let opts = options(args, frame);
    let scene = match load(SceneSource::File(&args.scene), &opts) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return Outcome::Failed;
        }
    };
    for p in scene.settings.exr.iter().chain(&scene.settings.png) {
        if !written.insert(p.clone()) {
            eprintln!(
                "error: frame {}: {} was written by an earlier frame (put $F4 or #### in the output path)",
                frame.map_or("-".into(), |f| f.to_string()),
                p.display()
            );
            return Outcome::Failed;
        }
    }
    let t_load = t0.elapsed();
    let st = &scene.settings;
    if st.exr.is_none() && st.png.is_none() {
        eprintln!(
            "error: {}: no output: set [output] exr/png in the scene or pass -o FILE",
            args.scene.display()
        );
        return Outcome::Failed;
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
            (None, Some(_)) => {
                format!("progressive up to {} spp", sp.max_spp.unwrap_or(nimbus::render::MAX_SPP))
            }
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
    let progress = ProgressDisplay::new(if args.quiet {
        Mode::Quiet
    } else if args.plain {
        Mode::Plain
    } else {
        Mode::Auto
    });
    let rendered = render(&scene, &progress, &cancel);
    progress.finish();
    let (film, stats) = match rendered {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return Outcome::Failed;
        }
    };
    let t1 = Instant::now();
    let mut failed = false;
    for (p, r) in write_outputs(st, &film, &merge::summary_attr(&stats)) {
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
    if args.flags.preview || args.flags.field_level.is_some() {
        let levels = field_levels(&scene.media);
        eprintln!(
            "{}: {}x{}, {} spp, fields: {}",
            if args.flags.preview { "preview" } else { "field levels" },
            st.width,
            st.height,
            st.spp,
            if levels.is_empty() { "none (procedural)".to_string() } else { levels.join(", ") }
        );
    }
    if failed {
        Outcome::Failed
    } else if stats.interrupted || cancel.load(Ordering::Relaxed) {
        Outcome::Interrupted
    } else {
        Outcome::Done
    }
}

/// The command-line words that pass through to every task: the scene's
/// own options, less those a task sets itself.
fn passthrough_args() -> Vec<String> {
    let own = ["--frame", "--frames", "--tiles", "-o", "--output", "--crop"];
    let mut out = Vec::new();
    let mut words = std::env::args().skip(2).peekable();
    while let Some(w) = words.next() {
        if w == "--print-tasks" {
            continue;
        }
        if own.contains(&w.as_str()) {
            words.next();
            continue;
        }
        if own.iter().any(|o| w.starts_with(&format!("{o}="))) {
            continue;
        }
        out.push(w);
    }
    out
}

/// `--print-tasks`: the farm tasks as JSON (module docs). Each frame's
/// scene is loaded to learn its resolution and resolved output.
fn print_tasks(args: &Args, frames: &[Option<i64>]) -> ExitCode {
    let exe = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| "nimbus".into());
    let base = passthrough_args();
    let mut task_list = Vec::new();
    let mut merges = Vec::new();
    for &frame in frames {
        let scene = match load(SceneSource::File(&args.scene), &options(args, frame)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        };
        let st = &scene.settings;
        let Some(output) = st.exr.clone() else {
            eprintln!(
                "error: {}: farm tasks need an EXR output ([output] exr or -o FILE.exr)",
                args.scene.display()
            );
            return ExitCode::FAILURE;
        };
        let command = |extra: Vec<String>| {
            let mut c = vec![exe.clone(), "render".to_string()];
            c.extend(base.iter().cloned());
            if let Some(f) = frame {
                c.extend(["--frame".to_string(), f.to_string()]);
            }
            c.extend(extra);
            c
        };
        let (tasks, merge) =
            tasks::frame_tasks(frame, &output, (st.width, st.height), args.tiles, &exe, &command);
        task_list.extend(tasks);
        merges.extend(merge);
    }
    let doc = serde_json::json!({ "scene": args.scene.display().to_string(), "tasks": task_list, "merges": merges });
    println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    ExitCode::SUCCESS
}
