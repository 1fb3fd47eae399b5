//! Running a render: rounds of tiles over a rayon pool, progress with the
//! estimated error reported to an [`Observer`], adaptive sampling and time
//! limits, cancellation and the end-of-render summary.
//!
//! Showing progress and catching Ctrl-C are the caller's: the command
//! line draws a bar and sets the cancel flag from a signal handler
//! (`src/cmd/terminal.rs`), the Python package calls back into Python and
//! checks its signals. This module only reports and polls.
//!
//! A render is a sequence of rounds. A plain render is one round of `spp`
//! samples per pixel. An adaptive render ([`crate::film::adaptive`]) is rounds in
//! which the pixels still above the target error double their samples; a
//! time-limited render is whole passes over the image until the time is
//! up. In every round each pixel continues its own sample sequence (image
//! samples `n..n'` under the scene seed), so a pixel's value depends only
//! on its final count.
//!
//! Determinism: the image is cut into fixed tiles (row-major order); each
//! tile renders its pixels' samples in index order into its own buffer, and
//! tiles are placed into the film by position. Sample values depend only on
//! (seed, pixel, sample index), and the adaptive decisions only on
//! per-pixel data, so the film is identical at any thread count (for a time
//! limit: at the same number of passes, which the summary reports).
//!
//! Cancellation: a shared flag (the command line sets it on Ctrl-C) is
//! checked before each tile and each pixel row. In a single-round render
//! finished tiles are kept and the rest are left empty (sample count 0); in
//! a multi-round render the unfinished round is discarded, leaving the
//! previous rounds' complete image. Either way the render reports itself
//! as interrupted so the caller still writes what is done.

use std::ops::Range;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::build::Scene;
use crate::camera::CameraSample;
use crate::film::adaptive::{DECISION_SALT, Decision, decision_count, pass_size};
use crate::film::{ErrorSum, Film, Pixel};
use crate::math::luminance;
use crate::sampler::{MAX_SPP, Sampler};
use crate::transport::{Counters, PathSample, Scratch, Tracer};

/// What a render reports as it goes, to whoever shows it. The methods are
/// called from the render threads and default to doing nothing.
pub trait Observer: Sync {
    /// A round of `tiles` tiles starts. `label` names the round of a
    /// multi-round render (`"pass 3"`, `"round 2"`); it is empty for a
    /// plain render.
    fn round_started(&self, _label: &str, _tiles: usize) {}
    /// A tile of the round `label` finished.
    fn tile_done(&self, _label: &str, _progress: TileProgress) {}
    /// A round of a multi-round render finished; `line` says what it did
    /// (`"pass 3: 4 spp, rel. RMSE 2.10%"`).
    fn round_done(&self, _line: &str) {}
}

/// An observer that shows nothing.
pub struct Silent;

impl Observer for Silent {}

/// What a render did.
#[derive(Clone, Debug, Default)]
pub struct RenderStats {
    pub render_time: Duration,
    pub counters: Counters,
    /// Camera samples accepted into the film.
    pub samples: u64,
    /// Samples of the adaptive decision stream (not in the image).
    pub decision_samples: u64,
    /// Samples dropped because a component was NaN or infinite.
    pub nan_samples: u64,
    /// Tiles of the last round that finished, out of the tiles per round.
    pub tiles_done: usize,
    pub tiles_total: usize,
    pub interrupted: bool,
    pub threads: usize,
    /// Rounds (passes) whose samples are in the image.
    pub passes: u32,
    /// Fewest and most samples of any pixel.
    pub spp_min: u32,
    pub spp_max: u32,
    /// Estimated relative RMSE of the image ([`crate::film`]).
    pub rel_rmse: Option<f64>,
    /// Adaptive renders: pixels that reached the target error.
    pub converged_pixels: u64,
    pub pixels: u64,
    /// Why the render stopped, for the summary.
    pub stop: StopReason,
    /// Shader evaluations of shaded volumes during this render, and their
    /// safety counters.
    pub shaders: crate::media::volume::ShaderStats,
    /// The same counters per shaded volume (the summary names the volumes
    /// whose shaders were guarded, clamped or stopped).
    pub volumes: Vec<crate::media::volume::VolumeReport>,
}

/// Why a render stopped.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum StopReason {
    /// All samples asked for were taken.
    #[default]
    Done,
    /// Adaptive: every pixel converged or reached `max_spp`.
    Converged,
    /// The time limit came before the next pass could finish.
    TimeLimit,
    /// Ctrl-C (or the caller's cancel flag).
    Interrupted,
}

/// A tile of the rendered window, in window coordinates.
struct Tile {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
}

/// What one pixel does in a round.
#[derive(Clone, Debug, Default)]
struct Work {
    image: Range<u32>,
    decision: Range<u32>,
}

struct TileResult {
    pixels: Vec<Pixel>,
    decisions: Vec<Decision>,
    counters: Counters,
    samples: u64,
    decision_samples: u64,
    nans: u64,
    done: bool,
}

/// Renders sample `i` of pixel (`x`, `y`) under sampler seed `seed`.
fn camera_sample(
    scene: &Scene,
    seed: u64,
    x: u32,
    y: u32,
    i: u32,
    scratch: &mut Scratch,
    ctr: &mut Counters,
) -> PathSample {
    let mut sampler = Sampler::new(seed, x, y, i);
    let j = sampler.get2();
    // Lens and time only where they vary (a Sobol value costs ~240
    // instructions: three of them were 4% of a cloud's render).
    let cam = &scene.camera;
    let lens = if cam.aperture_radius > 0.0 { sampler.get2() } else { [0.5; 2] };
    let time = if cam.shutter[1] > cam.shutter[0] {
        sampler.set_dimension(4);
        sampler.get1()
    } else {
        0.0
    };
    let cs = CameraSample { raster: [x as f32 + j[0], y as f32 + j[1]], lens, time };
    let ray = scene.camera.generate_ray(&cs);
    Tracer::new(scene, &mut sampler, scratch, ctr).trace_path(ray)
}

/// Renders one pixel's samples `range` into `px`; returns how many were
/// dropped as non-finite.
pub fn render_samples(
    scene: &Scene,
    x: u32,
    y: u32,
    range: Range<u32>,
    px: &mut Pixel,
    scratch: &mut Scratch,
    ctr: &mut Counters,
) -> u64 {
    let mut nans = 0;
    for i in range {
        let s = camera_sample(scene, scene.settings.seed, x, y, i, scratch, ctr);
        if s.is_finite() {
            px.add(&s);
        } else {
            nans += 1;
        }
    }
    nans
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
    render_samples(scene, x, y, 0..scene.settings.spp, px, scratch, ctr)
}

/// When to give up on a round.
struct Stop<'a> {
    cancel: &'a AtomicBool,
    deadline: Option<Instant>,
}

impl Stop<'_> {
    fn now(&self) -> bool {
        self.cancel.load(Ordering::Relaxed) || self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

fn render_tile(
    scene: &Scene,
    t: &Tile,
    film: &Film,
    decisions: &[Decision],
    work: &(dyn Fn(usize) -> Work + Sync),
    stop: &Stop,
) -> TileResult {
    let mut res = TileResult {
        pixels: film.get_tile(t.x0, t.y0, t.w, t.h),
        decisions: Vec::new(),
        counters: Counters::default(),
        samples: 0,
        decision_samples: 0,
        nans: 0,
        done: false,
    };
    if stop.now() {
        return res;
    }
    let dseed = scene.settings.seed ^ DECISION_SALT;
    let mut scratch = Scratch::default();
    for y in 0..t.h {
        // A partial tile is discarded whole (by the caller): partially
        // sampled rows would be indistinguishable from finished ones but
        // for the sample count.
        if stop.now() {
            return res;
        }
        for x in 0..t.w {
            // Window coordinates (film, decisions), then image ones (camera).
            let (wx, wy) = (t.x0 + x, t.y0 + y);
            let idx = wy as usize * film.width as usize + wx as usize;
            let (gx, gy) = (film.origin[0] + wx, film.origin[1] + wy);
            let w = work(idx);
            let px = &mut res.pixels[(y * t.w + x) as usize];
            let before = px.count;
            res.nans += render_samples(scene, gx, gy, w.image, px, &mut scratch, &mut res.counters);
            res.samples += (px.count - before) as u64;
            // Adaptive rounds return every pixel's decision state, in
            // tile order (the caller writes them back by position).
            if !decisions.is_empty() {
                let mut d = decisions[idx];
                for i in w.decision {
                    let s = camera_sample(scene, dseed, gx, gy, i, &mut scratch, &mut res.counters);
                    res.decision_samples += 1;
                    d.taken += 1;
                    if s.is_finite() {
                        d.add(luminance(s.l) as f64);
                    }
                }
                res.decisions.push(d);
            }
        }
    }
    res.done = true;
    res
}

/// Shared state of a render.
struct Ctx<'a> {
    scene: &'a Scene,
    pool: rayon::ThreadPool,
    tiles: Vec<Tile>,
    observer: &'a dyn Observer,
    stats: RenderStats,
    on_pass: Option<&'a mut OnPass<'a>>,
}

/// Called after each complete pass of a progressive render with the film
/// so far and its samples per pixel ([`render_with`]).
pub type OnPass<'a> = dyn FnMut(&Film, u32) + 'a;

/// Where a render is, passed to its [`Observer`] after each finished tile.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TileProgress {
    /// Rounds (passes) completed before the current one.
    pub rounds_done: u32,
    /// Tiles of the current round finished so far, out of `tiles`.
    pub done: u64,
    pub tiles: usize,
    /// The estimated relative RMSE of the round's pixels finished so far,
    /// once there is one.
    pub rel_rmse: Option<f64>,
}

impl Ctx<'_> {
    /// Runs one round. A round that does not finish is applied only with
    /// `keep_partial` (its finished tiles); returns whether it finished.
    fn round(
        &mut self,
        label: &str,
        film: &mut Film,
        decisions: &mut [Decision],
        work: &(dyn Fn(usize) -> Work + Sync),
        stop: &Stop,
        keep_partial: bool,
    ) -> bool {
        let total = self.tiles.len();
        self.observer.round_started(label, total);
        let done = AtomicU64::new(0);
        let err = Mutex::new(ErrorSum::default());
        let (scene, tiles, observer, f, d) = (self.scene, &self.tiles, self.observer, &*film, &*decisions);
        let rounds_done = self.stats.passes;
        let results: Vec<TileResult> = self.pool.install(|| {
            tiles
                .par_iter()
                .map(|t| {
                    let r = render_tile(scene, t, f, d, work, stop);
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    let e = err.lock().ok().and_then(|mut e| {
                        if r.done {
                            e.add_tile(&r.pixels);
                        }
                        e.rmse()
                    });
                    observer
                        .tile_done(label, TileProgress { rounds_done, done: n, tiles: total, rel_rmse: e });
                    r
                })
                .collect()
        });
        let finished = results.iter().filter(|r| r.done).count();
        let complete = finished == total;
        if !complete && !keep_partial {
            // The film keeps the previous rounds' complete image.
            return false;
        }
        self.stats.tiles_done = finished;
        for (t, r) in self.tiles.iter().zip(results) {
            if !r.done {
                continue;
            }
            film.put_tile(t.x0, t.y0, t.w, t.h, &r.pixels);
            if !r.decisions.is_empty() {
                let mut k = 0;
                for y in t.y0..t.y0 + t.h {
                    for x in t.x0..t.x0 + t.w {
                        decisions[y as usize * film.width as usize + x as usize] = r.decisions[k];
                        k += 1;
                    }
                }
            }
            self.stats.counters.add(&r.counters);
            self.stats.samples += r.samples;
            self.stats.decision_samples += r.decision_samples;
            self.stats.nan_samples += r.nans;
        }
        self.stats.passes += 1;
        complete
    }
}

/// Renders the scene into a film: one round of `spp` samples, adaptive
/// rounds when `target_error` is set, progressive passes under a
/// `time_limit` (see [`crate::film::adaptive`]).
pub fn render(
    scene: &Scene,
    observer: &dyn Observer,
    cancel: &AtomicBool,
) -> Result<(Film, RenderStats), String> {
    render_with(scene, observer, cancel, None)
}

/// [`render`], calling `on_pass` after every complete pass of a
/// progressive (`time_limit`) render: `nimbus serve` shows each pass.
pub fn render_with<'a>(
    scene: &'a Scene,
    observer: &'a dyn Observer,
    cancel: &AtomicBool,
    on_pass: Option<&'a mut OnPass<'a>>,
) -> Result<(Film, RenderStats), String> {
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
    // The window rendered: the crop, or the whole image. Tiles and the
    // film are in window coordinates; the camera sees image coordinates.
    let (origin, w, h) = match st.crop {
        Some(c) => ([c.x0, c.y0], c.width(), c.height()),
        None => ([0, 0], st.width, st.height),
    };
    let ts = st.tile_size.max(1);
    let mut tiles = Vec::new();
    for y0 in (0..h).step_by(ts as usize) {
        for x0 in (0..w).step_by(ts as usize) {
            tiles.push(Tile { x0, y0, w: ts.min(w - x0), h: ts.min(h - y0) });
        }
    }
    let start = Instant::now();
    let volumes_before = crate::media::volume::report_of(&scene.media);
    let npix = w as usize * h as usize;
    let mut ctx = Ctx {
        scene,
        pool,
        stats: RenderStats { tiles_total: tiles.len(), threads, pixels: npix as u64, ..Default::default() },
        tiles,
        observer,
        on_pass,
    };
    let mut film =
        Film::window([st.width, st.height], origin, w, h).with_light_groups(&scene.light_groups.names);
    film.render_id = scene.render_id;
    film.depth_aovs = scene.depth_aovs;
    // A limit too large to represent as an instant is no limit.
    let deadline = st
        .sampling
        .time_limit
        .and_then(|s| Duration::try_from_secs_f64(s as f64).ok())
        .and_then(|d| start.checked_add(d));
    if st.sampling.target_error.is_some() {
        adaptive(&mut ctx, &mut film, cancel, deadline, start);
    } else if st.sampling.time_limit.is_some() {
        progressive(&mut ctx, &mut film, cancel, deadline, start);
    } else {
        let spp = st.spp;
        let ok = ctx.round(
            "",
            &mut film,
            &mut [],
            &|_| Work { image: 0..spp, decision: 0..0 },
            &Stop { cancel, deadline: None },
            true,
        );
        ctx.stats.stop = if ok { StopReason::Done } else { StopReason::Interrupted };
    }
    let Ctx { mut stats, .. } = ctx;
    stats.interrupted = stats.stop == StopReason::Interrupted;
    let counts = film.pixels().iter().map(|p| p.count);
    stats.spp_min = counts.clone().min().unwrap_or(0);
    stats.spp_max = counts.max().unwrap_or(0);
    stats.rel_rmse = film.relative_rmse();
    stats.volumes =
        crate::media::volume::report_of(&scene.media).iter().map(|v| v.since(&volumes_before)).collect();
    for v in &stats.volumes {
        stats.shaders.add(&v.stats);
    }
    stats.render_time = start.elapsed();
    Ok((film, stats))
}

/// Whether a round of `samples` image samples, started now, is predicted
/// to end before `deadline` at the time per sample measured so far.
fn fits(stats: &RenderStats, start: Instant, samples: u64, deadline: Option<Instant>) -> bool {
    let Some(d) = deadline else { return true };
    let done = stats.samples + stats.decision_samples;
    if done == 0 {
        return true;
    }
    let per = start.elapsed().as_secs_f64() / done as f64;
    Duration::try_from_secs_f64(per * samples as f64)
        .ok()
        .and_then(|need| Instant::now().checked_add(need))
        .is_some_and(|end| end <= d)
}

fn progressive(
    ctx: &mut Ctx,
    film: &mut Film,
    cancel: &AtomicBool,
    deadline: Option<Instant>,
    start: Instant,
) {
    let max = ctx.scene.settings.sampling.max_spp.unwrap_or(MAX_SPP).min(MAX_SPP);
    let npix = ctx.stats.pixels;
    let mut n = 0u32;
    loop {
        if n >= max {
            ctx.stats.stop = StopReason::Done;
            return;
        }
        let k = pass_size(n).min(max - n);
        // The first pass always runs to the end: a complete image.
        let first = n == 0;
        if !first && !fits(&ctx.stats, start, npix * k as u64, deadline) {
            ctx.stats.stop = StopReason::TimeLimit;
            return;
        }
        let stop = Stop { cancel, deadline: if first { None } else { deadline } };
        let label = format!("pass {} ({} spp) ", ctx.stats.passes + 1, n + k);
        if !ctx.round(&label, film, &mut [], &|_| Work { image: n..n + k, decision: 0..0 }, &stop, first) {
            ctx.stats.stop =
                if cancel.load(Ordering::Relaxed) { StopReason::Interrupted } else { StopReason::TimeLimit };
            if first {
                // Only Ctrl-C stops a first pass; its finished tiles are kept.
                ctx.stats.stop = StopReason::Interrupted;
            }
            return;
        }
        n += k;
        if let Some(f) = ctx.on_pass.as_mut() {
            f(film, n);
        }
        let e = film.relative_rmse().map_or(String::new(), |e| format!(", rel. RMSE {:.2}%", 100.0 * e));
        ctx.observer.round_done(&format!("pass {}: {n} spp{e}", ctx.stats.passes));
    }
}

fn adaptive(ctx: &mut Ctx, film: &mut Film, cancel: &AtomicBool, deadline: Option<Instant>, start: Instant) {
    let st = &ctx.scene.settings;
    let target = st.sampling.target_error.unwrap_or(0.0) as f64;
    let max = st.sampling.max_spp.unwrap_or(st.spp).clamp(1, MAX_SPP);
    let min = st.sampling.min_spp.clamp(1, max);
    let npix = ctx.stats.pixels as usize;
    let mut decisions = vec![Decision::default(); npix];
    // Image samples each pixel will have after the current round.
    let mut goal = vec![min; npix];
    // Image samples taken (the next sample index; the film's count can be
    // lower by dropped NaN samples).
    let mut taken = vec![0u32; npix];
    let mut round = 0u32;
    loop {
        let first = round == 0;
        let planned: u64 = (0..npix)
            .filter(|&i| !decisions[i].done)
            .map(|i| {
                (goal[i] - taken[i]) as u64
                    + decision_count(goal[i]).saturating_sub(decisions[i].taken) as u64
            })
            .sum();
        if !first && !fits(&ctx.stats, start, planned, deadline) {
            ctx.stats.stop = StopReason::TimeLimit;
            break;
        }
        let work = |i: usize| {
            if decisions[i].done {
                return Work::default();
            }
            Work { image: taken[i]..goal[i], decision: decisions[i].taken..decision_count(goal[i]) }
        };
        let stop = Stop { cancel, deadline: if first { None } else { deadline } };
        let label = format!("round {} ", round + 1);
        let mut dec = decisions.clone();
        // As in a plain render, an interrupted first round keeps its
        // finished tiles (there is no earlier image to fall back on).
        if !ctx.round(&label, film, &mut dec, &work, &stop, first) {
            ctx.stats.stop = StopReason::Interrupted;
            if !cancel.load(Ordering::Relaxed) {
                ctx.stats.stop = StopReason::TimeLimit;
            }
            break;
        }
        decisions = dec;
        round += 1;
        for i in 0..npix {
            if !decisions[i].done {
                taken[i] = goal[i];
            }
        }
        // Decide, from the decision streams only (the dark-pixel floor
        // too: it scales with the decision streams' mean luminance).
        let eps = crate::film::adaptive::decision_floor(&decisions);
        let mut active = 0u64;
        for i in 0..npix {
            let d = &mut decisions[i];
            if d.done {
                continue;
            }
            let ok = d.relative_error(goal[i], eps).is_some_and(|e| e <= target);
            if ok || goal[i] >= max {
                d.done = true;
                ctx.stats.converged_pixels += ok as u64;
            } else {
                goal[i] = goal[i].saturating_mul(2).min(max);
                active += 1;
            }
        }
        let e = film.relative_rmse().map_or(String::new(), |e| format!(", rel. RMSE {:.2}%", 100.0 * e));
        ctx.observer.round_done(&format!("round {round}: {active}/{npix} pixels still sampling{e}"));
        if active == 0 {
            ctx.stats.stop = StopReason::Converged;
            break;
        }
    }
}
/// Peak resident memory of this process in bytes (Linux `VmHWM`), if known.
pub fn peak_memory_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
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
    let spp = if stats.spp_min == stats.spp_max {
        format!("{}", stats.spp_max)
    } else {
        format!(
            "{}..{} (mean {:.1})",
            stats.spp_min,
            stats.spp_max,
            stats.samples as f64 / stats.pixels.max(1) as f64
        )
    };
    let stop = match stats.stop {
        StopReason::Done => "",
        StopReason::Converged => ", adaptive: done",
        StopReason::TimeLimit => ", stopped by the time limit",
        StopReason::Interrupted => ", interrupted",
    };
    let _ = writeln!(
        s,
        "  spp          {spp} in {} pass{}{stop}",
        stats.passes,
        if stats.passes == 1 { "" } else { "es" }
    );
    if stats.decision_samples > 0 {
        let _ = writeln!(
            s,
            "  adaptive     {}/{} pixels reached the target, {} decision samples",
            stats.converged_pixels, stats.pixels, stats.decision_samples
        );
    }
    match stats.rel_rmse {
        Some(e) => {
            let _ = writeln!(s, "  rel. RMSE    {:.3}% (estimated from the per-pixel variance)", 100.0 * e);
        }
        None => {
            let _ = writeln!(s, "  rel. RMSE    unknown (needs 2 samples per pixel)");
        }
    }
    let _ = writeln!(
        s,
        "  rays         camera {}, indirect {}, shadow {}",
        c.camera_rays, c.indirect_rays, c.shadow_rays
    );
    let per_path = c.medium_evals as f64 / c.camera_rays.max(1) as f64;
    let _ = writeln!(s, "  medium evals {} ({per_path:.1} per camera path)", c.medium_evals);
    if c.real_collisions + c.null_collisions > 0 {
        let _ = writeln!(
            s,
            "  collisions   {} real, {} null in free flights ({:.2} null per real)",
            c.real_collisions,
            c.null_collisions,
            c.null_collisions as f64 / c.real_collisions.max(1) as f64
        );
    }
    let sh = &stats.shaders;
    if sh.evals > 0 {
        let _ = writeln!(
            s,
            "  shaders      {} evals ({} extinction-only), {} guarded coefficients, {} non-finite results, {} budget stops, {} index clamps",
            sh.evals, sh.extinction_evals, sh.guarded, sh.nonfinite_results, sh.budget_stops, sh.index_clamps
        );
    }
    // Name the volumes behind non-zero safety counters, so a TD knows
    // which shader to fix ("volume N" counts [[volumes]] entries from 1).
    for v in stats.volumes.iter().filter(|v| v.has_problems()) {
        let st = &v.stats;
        let _ = writeln!(
            s,
            "  {:<12} \"{}\" (shader {}): {} guarded coefficients (NaN/Inf/negative set to 0), {} non-finite results, {} budget stops, {} index clamps in {} evals",
            format!("volume {}", v.index + 1),
            v.name,
            v.shader,
            st.guarded,
            st.nonfinite_results,
            st.budget_stops,
            st.index_clamps,
            st.evals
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
