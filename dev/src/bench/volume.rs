//! `nimbus-dev bench volume`: the speed/accuracy trade of volume transport on
//! cloud64 (issue 7's report).
//!
//! Two scenes, each with its Mitsuba reference: single scattering
//! (`cloud64.toml` against `ref_a0.9_d2.exr`) and multiple scattering
//! (`cloud64_ms.toml` against `ref_a0.9_d64.exr`). Each row renders one
//! scene with `--set`-style overrides (spp, method, marching steps, ms)
//! and reports render time, RMSE against the reference (all pixels and
//! channels), mean pixel, efficiency `1 / (RMSE^2 time)` and, for rows
//! marked so, the noise alone: the RMS difference of two renders with
//! different seeds over sqrt 2 (so bias does not count). Work per row:
//! medium evaluations per camera path, the all-in cost per evaluation
//! (render time times threads over evaluations: transport included, so
//! it is the figure the per-sample path is judged by) and free flights'
//! null collisions per real one (how tight the majorants are). The
//! figures before the speed work (issue 15) are printed under the table
//! ([`BEFORE`]). The
//! single-scattering tracking rows are the baseline every other row is
//! compared with in the same run. Times are wall-clock on this machine
//! with its load: compare ratios within one run.
//!
//! Defaults find `examples/cloud64*.toml` and the references by walking
//! up from the current directory (`examples/`, `shared/reference/cloud64`
//! or `reference/cloud64` in an ancestor); `--scene-dir` and
//! `--reference-dir` override. `--quick` runs a short ladder.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use nimbus_runtime::build::{Overrides, load};
use nimbus_runtime::output::read_exr_channels;
use nimbus_runtime::render::{Silent, render};

/// One rung of the ladder.
struct Rung {
    /// `ss` or `ms` (which scene and reference).
    case: &'static str,
    label: String,
    spp: u32,
    set: Vec<String>,
    noise: bool,
}

struct Row {
    case: &'static str,
    label: String,
    spp: u32,
    seconds: f64,
    rmse: f64,
    mean: f64,
    noise: Option<f64>,
    violations: u64,
    nan: u64,
    /// Medium evaluations per camera path, all-in ns per evaluation, null
    /// collisions per real one.
    evals_per_path: f64,
    ns_per_eval: f64,
    null_per_real: f64,
}

/// The same figures for the code before issue 15 (`nimbus-dev bench volume
/// --quick`, release, the ms and ss tracking rows at 16 spp, 2 threads, on
/// this machine): (case, evals per path, ns per eval, null per real).
pub const BEFORE: [(&str, f64, f64, f64); 2] = [("ss", 21.5, 550.0, f64::NAN), ("ms", 28.0, 490.0, f64::NAN)];

fn rung(case: &'static str, label: &str, spp: u32, set: &[&str], noise: bool) -> Rung {
    Rung { case, label: label.to_string(), spp, set: set.iter().map(|s| s.to_string()).collect(), noise }
}

fn ladder(quick: bool) -> Vec<Rung> {
    let mut v = Vec::new();
    let spps: &[u32] = if quick { &[4, 16] } else { &[4, 16, 64, 256] };
    let steps: &[&str] = if quick { &["0.0625", "0.015625"] } else { &["0.0625", "0.015625", "0.00390625"] };
    for &spp in spps {
        v.push(rung("ss", "tracking", spp, &["render.method=\"tracking\""], spp == 16));
    }
    for &step in steps {
        v.push(rung(
            "ss",
            &format!("decoupled step {step}"),
            16,
            &[
                "render.method=\"decoupled\"",
                &format!("render.march_step={step}"),
                &format!("render.shadow_step={step}"),
            ],
            step == "0.0625",
        ));
    }
    if !quick {
        v.push(rung(
            "ss",
            "decoupled, ratio shadows",
            16,
            &["render.method=\"decoupled\"", "render.shadow=\"ratio\""],
            false,
        ));
    }
    for &spp in spps {
        v.push(rung("ms", "tracking (brute force)", spp, &["render.method=\"tracking\""], spp == 16));
    }
    v.push(rung(
        "ms",
        "decoupled step 0.0625",
        16,
        &["render.method=\"decoupled\"", "render.march_step=0.0625", "render.shadow_step=0.0625"],
        false,
    ));
    let approx: &[(&str, u32)] = if quick {
        &[("camera", 16), ("camera_indirect", 16)]
    } else {
        &[("camera", 16), ("camera", 64), ("camera_indirect", 16)]
    };
    for &(mode, spp) in approx {
        v.push(rung("ms", &format!("ms approx {mode}"), spp, &[&format!("render.ms=\"{mode}\"")], spp == 16));
    }
    v
}

/// The first ancestor of the current directory holding `rel`.
pub(super) fn find_up(rel: &str) -> Option<PathBuf> {
    let mut d = std::env::current_dir().ok()?;
    loop {
        let p = d.join(rel);
        if p.exists() {
            return Some(p);
        }
        if !d.pop() {
            return None;
        }
    }
}

pub(super) fn read_rgb(path: &Path) -> Result<(usize, usize, Vec<[f32; 3]>), String> {
    let (w, h, ch) = read_exr_channels(path)?;
    let get = |n: &str| {
        ch.iter()
            .find(|(name, _)| name == n)
            .map(|(_, v)| v)
            .ok_or_else(|| format!("{}: no channel {n}", path.display()))
    };
    let (r, g, b) = (get("R")?, get("G")?, get("B")?);
    Ok((w, h, (0..w * h).map(|i| [r[i], g[i], b[i]]).collect()))
}

pub(super) fn rms_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let s: f64 =
        a.iter().zip(b).flat_map(|(x, y)| (0..3).map(move |c| (x[c] as f64 - y[c] as f64).powi(2))).sum();
    (s / (3 * a.len()) as f64).sqrt()
}

/// What one render gives: pixels, seconds and the render's statistics.
pub(super) type Rendered = (Vec<[f32; 3]>, f64, nimbus_runtime::render::RenderStats);

/// Renders `scene` with `set` overrides at `spp` and `seed`.
pub(super) fn render_once(scene: &Path, set: &[String], spp: u32, seed: u64) -> Result<Rendered, String> {
    let ov = Overrides { spp: Some(spp), seed: Some(seed), set: set.to_vec(), ..Default::default() };
    let mut sc = load(scene, &ov).map_err(|e| e.to_string())?;
    // The bench never writes images.
    sc.settings.exr = None;
    sc.settings.png = None;
    let cancel = AtomicBool::new(false);
    let t = Instant::now();
    let (film, stats) = render(&sc, &Silent, &cancel)?;
    let secs = t.elapsed().as_secs_f64();
    let px = film.beauty_rgb();
    Ok((px, secs, stats))
}

pub fn run(json: bool, quick: bool, scene_dir: Option<PathBuf>, reference_dir: Option<PathBuf>) -> ExitCode {
    match bench(quick, scene_dir, reference_dir) {
        Ok(rows) => {
            if json {
                print_json(&rows);
            } else {
                print_table(&rows);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("nimbus-dev bench volume: {e}");
            ExitCode::FAILURE
        }
    }
}

fn bench(
    quick: bool,
    scene_dir: Option<PathBuf>,
    reference_dir: Option<PathBuf>,
) -> Result<Vec<Row>, String> {
    let scenes = scene_dir
        .or_else(|| find_up("examples/cloud64.toml").and_then(|p| p.parent().map(Path::to_path_buf)))
        .ok_or("cannot find examples/cloud64.toml above the current directory (use --scene-dir)")?;
    let refs = reference_dir
        .or_else(|| find_up("shared/reference/cloud64"))
        .or_else(|| find_up("reference/cloud64"))
        .ok_or("cannot find reference/cloud64 above the current directory (use --reference-dir)")?;
    let case_files = |case: &str| match case {
        "ss" => (scenes.join("cloud64.toml"), refs.join("ref_a0.9_d2.exr")),
        _ => (scenes.join("cloud64_ms.toml"), refs.join("ref_a0.9_d64.exr")),
    };
    let mut references = Vec::new();
    for case in ["ss", "ms"] {
        let (scene, reference) = case_files(case);
        if !scene.is_file() {
            return Err(format!("{}: not found", scene.display()));
        }
        references.push(read_rgb(&reference)?);
    }
    let mut rows = Vec::new();
    for r in ladder(quick) {
        let (scene, _) = case_files(r.case);
        let (w, h, reference) = &references[if r.case == "ss" { 0 } else { 1 }];
        let (px, seconds, stats) = render_once(&scene, &r.set, r.spp, 0)?;
        let c = &stats.counters;
        if px.len() != w * h {
            return Err(format!("{}: image is not {w}x{h} like its reference", scene.display()));
        }
        let noise = if r.noise {
            let (px2, ..) = render_once(&scene, &r.set, r.spp, 1)?;
            Some(rms_diff(&px, &px2) / 2f64.sqrt())
        } else {
            None
        };
        let mean = px.iter().flat_map(|p| p.iter().map(|&x| x as f64)).sum::<f64>() / (3 * px.len()) as f64;
        let row = Row {
            case: r.case,
            label: r.label,
            spp: r.spp,
            seconds,
            rmse: rms_diff(&px, reference),
            mean,
            noise,
            violations: c.majorant_violations,
            nan: stats.nan_samples,
            evals_per_path: c.medium_evals as f64 / c.camera_rays.max(1) as f64,
            ns_per_eval: seconds * stats.threads as f64 * 1e9 / c.medium_evals.max(1) as f64,
            null_per_real: c.null_collisions as f64 / c.real_collisions.max(1) as f64,
        };
        eprintln!(
            "bench volume: {} {} {} spp: {:.2} s, rmse {:.5}",
            row.case, row.label, row.spp, row.seconds, row.rmse
        );
        rows.push(row);
    }
    Ok(rows)
}

fn efficiency(r: &Row) -> f64 {
    1.0 / (r.rmse * r.rmse * r.seconds.max(1e-9))
}

fn print_table(rows: &[Row]) {
    println!(
        "{:<4} {:<28} {:>5} {:>9} {:>9} {:>9} {:>9} {:>11} {:>9} {:>10} {:>8} {:>9}",
        "case",
        "setting",
        "spp",
        "time s",
        "RMSE",
        "noise",
        "mean",
        "1/(E^2 t)",
        "t/base",
        "evals/path",
        "ns/eval",
        "null/real"
    );
    for r in rows {
        let base = rows.iter().find(|b| b.case == "ss" && b.label == "tracking" && b.spp == r.spp);
        println!(
            "{:<4} {:<28} {:>5} {:>9.2} {:>9.5} {:>9} {:>9.5} {:>11.1} {:>9} {:>10.1} {:>8.0} {:>9.2}",
            r.case,
            r.label,
            r.spp,
            r.seconds,
            r.rmse,
            r.noise.map_or("-".to_string(), |n| format!("{n:.5}")),
            r.mean,
            efficiency(r),
            base.map_or("-".to_string(), |b| format!("{:.2}", r.seconds / b.seconds.max(1e-9))),
            r.evals_per_path,
            r.ns_per_eval,
            r.null_per_real,
        );
        if r.violations > 0 || r.nan > 0 {
            println!("     ^ {} majorant violations, {} NaN samples", r.violations, r.nan);
        }
    }
    println!("t/base: time over single-scattering tracking at the same spp (the baseline of this run)");
    for (case, e, ns, _) in BEFORE {
        println!("before issue 15, {case} tracking 16 spp: {e:.1} evals/path, {ns:.0} ns/eval");
    }
}

fn print_json(rows: &[Row]) {
    let v: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "case": r.case,
                "setting": r.label,
                "spp": r.spp,
                "seconds": r.seconds,
                "rmse": r.rmse,
                "noise": r.noise,
                "mean": r.mean,
                "efficiency": efficiency(r),
                "majorant_violations": r.violations,
                "nan_samples": r.nan,
                "evals_per_path": r.evals_per_path,
                "ns_per_eval": r.ns_per_eval,
                "null_per_real": r.null_per_real,
            })
        })
        .collect();
    match serde_json::to_string_pretty(&v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("nimbus-dev bench volume: {e}"),
    }
}
