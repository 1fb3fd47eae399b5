//! Running a render: tiles over a rayon pool, progress reporting,
//! cancellation and the end-of-render summary.
//!
//! Determinism: the image is cut into fixed tiles (row-major order); each
//! tile renders its pixels' samples in index order into its own buffer, and
//! tiles are placed into the film by position. Sample values depend only on
//! (seed, pixel, sample index), so the film is identical at any thread
//! count.
//!
//! Cancellation: a shared flag (set by Ctrl-C, see [`install_ctrlc`]) is
//! checked before each tile and each pixel row; finished tiles are kept, the
//! rest are left empty (sample count 0), and the render reports itself as
//! interrupted so the caller still writes what is done.

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::camera::CameraSample;
use crate::film::{Film, Pixel};
use crate::integrator::{Counters, Scratch, trace_path};
use crate::sampler::Sampler;
use crate::scene::Scene;

/// How progress is shown.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Progress {
    /// A bar with ETA on a terminal, plain periodic lines otherwise.
    Auto,
    /// Plain lines every few seconds on stderr.
    Plain,
    Quiet,
}

/// What a render did.
#[derive(Clone, Debug, Default)]
pub struct RenderStats {
    pub render_time: Duration,
    pub counters: Counters,
    /// Camera samples accepted into the film.
    pub samples: u64,
    /// Samples dropped because a component was NaN or infinite.
    pub nan_samples: u64,
    pub tiles_done: usize,
    pub tiles_total: usize,
    pub interrupted: bool,
    pub threads: usize,
    /// Shader evaluations of shaded volumes during this render, and their
    /// safety counters.
    pub shaders: crate::volume::ShaderStats,
}

struct Tile {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
}

struct TileResult {
    pixels: Vec<Pixel>,
    counters: Counters,
    samples: u64,
    nans: u64,
    done: bool,
}

/// Renders one pixel's samples `0..spp` into `px`.
pub fn render_pixel(
    scene: &Scene,
    x: u32,
    y: u32,
    px: &mut Pixel,
    scratch: &mut Scratch,
    ctr: &mut Counters,
) -> u64 {
    let mut nans = 0;
    for i in 0..scene.settings.spp {
        let mut sampler = Sampler::new(scene.settings.seed, x, y, i);
        let j = sampler.get2();
        let lens = sampler.get2();
        let time = sampler.get1();
        let cs = CameraSample { raster: [x as f32 + j[0], y as f32 + j[1]], lens, time };
        let ray = scene.camera.generate_ray(&cs);
        let s = trace_path(scene, ray, &mut sampler, scratch, ctr);
        if s.is_finite() {
            px.add(&s);
        } else {
            nans += 1;
        }
    }
    nans
}

fn render_tile(scene: &Scene, t: &Tile, cancel: &AtomicBool) -> TileResult {
    let mut res = TileResult {
        pixels: vec![Pixel::default(); (t.w * t.h) as usize],
        counters: Counters::default(),
        samples: 0,
        nans: 0,
        done: false,
    };
    if cancel.load(Ordering::Relaxed) {
        return res;
    }
    let mut scratch = Scratch::default();
    for y in 0..t.h {
        if cancel.load(Ordering::Relaxed) {
            // A partial tile is discarded whole: partially sampled rows
            // would be indistinguishable from finished ones but for the
            // sample count.
            res.pixels.iter_mut().for_each(|p| *p = Pixel::default());
            res.counters = Counters::default();
            res.samples = 0;
            res.nans = 0;
            return res;
        }
        for x in 0..t.w {
            let px = &mut res.pixels[(y * t.w + x) as usize];
            res.nans += render_pixel(scene, t.x0 + x, t.y0 + y, px, &mut scratch, &mut res.counters);
            res.samples += px.count as u64;
        }
    }
    res.done = true;
    res
}

/// Renders the scene into a film.
pub fn render(scene: &Scene, progress: Progress, cancel: &AtomicBool) -> Result<(Film, RenderStats), String> {
    let st = &scene.settings;
    let threads = if st.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        st.threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start {threads} render threads: {e}"))?;
    let ts = st.tile_size.max(1);
    let mut tiles = Vec::new();
    for y0 in (0..st.height).step_by(ts as usize) {
        for x0 in (0..st.width).step_by(ts as usize) {
            tiles.push(Tile { x0, y0, w: ts.min(st.width - x0), h: ts.min(st.height - y0) });
        }
    }
    let total = tiles.len();
    let start = Instant::now();
    let shaders_before = crate::volume::stats_of(&scene.media);
    let done = AtomicU64::new(0);
    let bar = match progress {
        Progress::Auto if std::io::stderr().is_terminal() => {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "render {bar:40} {pos}/{len} tiles  {elapsed_precise} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            Some(b)
        }
        _ => None,
    };
    let plain = matches!(progress, Progress::Plain) || (matches!(progress, Progress::Auto) && bar.is_none());
    let last_print = Mutex::new(Instant::now());
    let results: Vec<TileResult> = pool.install(|| {
        tiles
            .par_iter()
            .map(|t| {
                let r = render_tile(scene, t, cancel);
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                if let Some(b) = &bar {
                    b.inc(1);
                } else if plain
                    && let Ok(mut lp) = last_print.lock()
                    && lp.elapsed() >= Duration::from_secs(5)
                {
                    *lp = Instant::now();
                    let el = start.elapsed().as_secs_f64();
                    let eta = el * (total as f64 - n as f64) / n as f64;
                    eprintln!(
                        "render: {:5.1}% ({n}/{total} tiles), elapsed {el:.1}s, eta {eta:.1}s",
                        100.0 * n as f64 / total as f64
                    );
                }
                r
            })
            .collect()
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let mut film = Film::new(st.width, st.height);
    let mut stats = RenderStats { tiles_total: total, threads, ..Default::default() };
    for (t, r) in tiles.iter().zip(&results) {
        film.put_tile(t.x0, t.y0, t.w, t.h, &r.pixels);
        stats.counters.add(&r.counters);
        stats.samples += r.samples;
        stats.nan_samples += r.nans;
        stats.tiles_done += r.done as usize;
    }
    stats.interrupted = stats.tiles_done < total;
    stats.shaders = crate::volume::stats_of(&scene.media).since(&shaders_before);
    stats.render_time = start.elapsed();
    Ok((film, stats))
}

/// Peak resident memory of this process in bytes (Linux `VmHWM`), if known.
pub fn peak_memory_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Sets `flag` on Ctrl-C (once per process; later calls reuse the first
/// handler's flag and return it).
pub fn install_ctrlc() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        // If a handler cannot be installed, Ctrl-C keeps its default
        // meaning (terminate); rendering still works.
        let _ = ctrlc::set_handler(move || {
            if g.swap(true, Ordering::SeqCst) {
                // Second Ctrl-C: the user insists.
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: finishing the tiles in flight, then writing what is done (Ctrl-C again to abort)");
        });
        f
    })
    .clone()
}

/// The end-of-render summary, one fact per line.
pub fn summary(stats: &RenderStats, phases: &[(&str, Duration)]) -> String {
    let mut s = String::new();
    use std::fmt::Write;
    let _ = writeln!(s, "summary:");
    for (name, d) in phases {
        let _ = writeln!(s, "  {name:<12} {:>9.3} s", d.as_secs_f64());
    }
    let c = &stats.counters;
    let secs = stats.render_time.as_secs_f64().max(1e-9);
    let _ = writeln!(s, "  threads      {}", stats.threads);
    let _ = writeln!(
        s,
        "  tiles        {}/{}{}",
        stats.tiles_done,
        stats.tiles_total,
        if stats.interrupted { " (interrupted)" } else { "" }
    );
    let _ = writeln!(s, "  samples      {} ({:.0}/s)", stats.samples, stats.samples as f64 / secs);
    let _ = writeln!(
        s,
        "  rays         camera {}, indirect {}, shadow {}",
        c.camera_rays, c.indirect_rays, c.shadow_rays
    );
    let _ = writeln!(s, "  medium evals {}", c.medium_evals);
    let sh = &stats.shaders;
    if sh.evals > 0 {
        let _ = writeln!(
            s,
            "  shaders      {} evals, {} guarded coefficients, {} non-finite results, {} budget stops, {} index clamps",
            sh.evals, sh.guarded, sh.nonfinite_results, sh.budget_stops, sh.index_clamps
        );
    }
    let _ = writeln!(s, "  NaN/Inf      {} samples dropped", stats.nan_samples);
    let _ = writeln!(s, "  majorant     {} violations", c.majorant_violations);
    match peak_memory_bytes() {
        Some(b) => {
            let _ = writeln!(s, "  memory       {:.1} MiB peak", b as f64 / (1024.0 * 1024.0));
        }
        None => {
            let _ = writeln!(s, "  memory       unknown");
        }
    }
    s
}
