//! `nimbus sim PRESET`: runs one of the solver's presets (fire, smoke,
//! explosion, ash) and writes its frames as a VDB or Field3D sequence, with
//! a line of progress per frame (time, active cells, pressure iterations,
//! file size). See `nimbus_sim` for the model and `nimbus::sim` for the
//! files.
//!
//! Exit codes: 0 written; 1 a frame could not be simulated or written;
//! 2 bad arguments.

use std::process::ExitCode;

use nimbus::sim::SimOptions;

#[derive(clap::Args)]
pub struct Args {
    /// The preset: fire, smoke, explosion or ash.
    preset: String,
    /// Output path with a frame token (`$F4` or `####`); .vdb or .f3d.
    #[arg(short, long)]
    output: Option<String>,
    /// Cells across x (default: the preset's; the other axes follow the
    /// domain's aspect).
    #[arg(long)]
    res: Option<usize>,
    /// Frames to write, `A-B` or `N` (1..=N); the run simulates from 1.
    #[arg(long)]
    frames: Option<String>,
    /// Scalars below this are written as 0 (larger: smaller files, fewer
    /// faint wisps).
    #[arg(long, default_value_t = nimbus_sim::output::CUTOFF)]
    cutoff: f32,
    /// Worker threads (0: all cores). The frames are the same bits at any count.
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

fn parse_frames(s: &str) -> Result<(i64, i64), String> {
    let bad = || format!("--frames {s}: expected N or A-B with 1 <= A <= B");
    let (a, b) = match s.split_once('-') {
        Some((a, b)) => {
            (a.trim().parse::<i64>().map_err(|_| bad())?, b.trim().parse::<i64>().map_err(|_| bad())?)
        }
        None => (1, s.trim().parse::<i64>().map_err(|_| bad())?),
    };
    if a < 1 || b < a {
        return Err(bad());
    }
    Ok((a, b))
}

pub fn run_cmd(args: Args) -> Result<(), (String, u8)> {
    let preset = nimbus_sim::presets::by_name(&args.preset).ok_or_else(|| {
        let names: Vec<&str> = nimbus_sim::presets::all().iter().map(|p| p.name).collect();
        (format!("unknown preset `{}` (presets: {})", args.preset, names.join(", ")), 2)
    })?;
    let frames = args.frames.as_deref().map(parse_frames).transpose().map_err(|e| (e, 2))?;
    let output = args.output.unwrap_or_else(|| format!("{}.$F4.vdb", preset.name));
    nimbus::sim::Format::of(&output).map_err(|e| (e, 2))?;
    if !(args.cutoff >= 0.0 && args.cutoff.is_finite()) {
        return Err((format!("--cutoff {}: a finite value >= 0 is expected", args.cutoff), 2));
    }
    let opts = SimOptions { preset, res: args.res, frames, output, cutoff: args.cutoff };
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(args.threads).build().map_err(|e| (e.to_string(), 1))?;
    let started = std::time::Instant::now();
    let sim = pool
        .install(|| {
            nimbus::sim::run(&opts, |r| {
                let iters: Vec<String> = r.steps.iter().map(|s| s.solve.iterations.to_string()).collect();
                let active = r.steps.last().map_or(0, |s| s.active.cells());
                let (adv, frc, prj) = r.steps.iter().fold((0.0, 0.0, 0.0), |a, s| {
                    (a.0 + s.seconds_advect, a.1 + s.seconds_forces, a.2 + s.seconds_project)
                });
                let written = match &r.path {
                    Some(p) => format!(", {} ({:.1} MB)", p.display(), r.bytes as f64 / 1e6),
                    None => String::new(),
                };
                eprintln!(
                    "frame {}/{}: {:.2} s (advect {adv:.2}, forces {frc:.2}, project {prj:.2}; CG iterations {}), {:.2}M active cells{written}",
                    r.frame,
                    r.last,
                    r.seconds,
                    iters.join("+"),
                    active as f64 / 1e6,
                );
            })
        })
        .map_err(|e| (e, 1))?;
    eprintln!(
        "{}: {} x {} x {} cells of {:.4} m, {} steps in {:.1} s",
        sim.preset.name,
        sim.n[0],
        sim.n[1],
        sim.n[2],
        sim.h,
        sim.steps,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

pub fn run(args: Args) -> ExitCode {
    match run_cmd(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err((msg, code)) => {
            eprintln!("error: {msg}");
            ExitCode::from(code)
        }
    }
}
