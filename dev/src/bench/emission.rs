//! `nimbus-dev bench emission`: next-event estimation toward emitting media
//! (issue 16's report).
//!
//! Two scenes, each rendered with `render.media_lights` on (the emission
//! is a light, and tracked rays gather it by a track-length estimator)
//! and off (only free flights' collisions find it), at the same spp:
//! - `glowing_sphere`: `examples/glowing_sphere.toml`, a homogeneous
//!   glowing sphere lighting a plane, the camera seeing only the plane;
//! - `fire`: `examples/fire.toml` at its defaults, the flame lighting its
//!   smoke and the ground.
//!
//! The reference of each scene is rendered first, in the same run, with
//! the light on at [`REFERENCE_SPP`] (`--quick`: a quarter) and another
//! seed: both settings are unbiased (the transport tests hold them to the
//! same means), so the reference only has to be converged. Its own noise
//! adds to every row's error, by `1 / REFERENCE_SPP` of a 1-spp variance;
//! at the 16-spp rows that is 1/64 of the variance, at most 1% of the
//! relative RMSE. Rows give render time, relative RMSE (the RMS of the
//! pixel differences over the reference's mean pixel), efficiency
//! `1 / (relRMSE^2 time)` and its ratio to the light-off row at the same
//! spp: the figure that counts. Times are wall-clock with this machine's
//! load: compare ratios within one run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use super::volume::{find_up, render_once, rms_diff};

/// Reference spp per scene.
pub const REFERENCE_SPP: [(&str, u32); 2] = [("glowing_sphere", 1024), ("fire", 256)];

struct Row {
    case: &'static str,
    nee: bool,
    spp: u32,
    seconds: f64,
    rel_rmse: f64,
    evals_per_path: f64,
    shadow_per_path: f64,
}

fn efficiency(r: &Row) -> f64 {
    1.0 / (r.rel_rmse * r.rel_rmse * r.seconds.max(1e-9))
}

pub fn run(json: bool, quick: bool, scene_dir: Option<PathBuf>) -> ExitCode {
    match bench(quick, scene_dir) {
        Ok(rows) => {
            if json {
                print_json(&rows);
            } else {
                print_table(&rows);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("nimbus-dev bench emission: {e}");
            ExitCode::FAILURE
        }
    }
}

fn bench(quick: bool, scene_dir: Option<PathBuf>) -> Result<Vec<Row>, String> {
    let scenes = scene_dir
        .or_else(|| find_up("examples/glowing_sphere.toml").and_then(|p| p.parent().map(Path::to_path_buf)))
        .ok_or("cannot find examples/glowing_sphere.toml above the current directory (use --scene-dir)")?;
    let spps: &[u32] = if quick { &[16] } else { &[16, 64] };
    let mut rows = Vec::new();
    for (case, ref_spp) in REFERENCE_SPP {
        let scene = scenes.join(format!("{case}.toml"));
        if !scene.is_file() {
            return Err(format!("{}: not found", scene.display()));
        }
        let ref_spp = if quick { ref_spp / 4 } else { ref_spp };
        let on = vec!["render.media_lights=true".to_string()];
        let (reference, ref_secs, _) = render_once(&scene, &on, ref_spp, 1000)?;
        eprintln!("bench emission: {case} reference, {ref_spp} spp: {ref_secs:.1} s");
        let mean = reference.iter().flat_map(|p| p.iter().map(|&x| x as f64)).sum::<f64>()
            / (3 * reference.len()) as f64;
        if mean.is_nan() || mean <= 0.0 {
            return Err(format!("{}: the reference is black", scene.display()));
        }
        for &spp in spps {
            for nee in [false, true] {
                let set = vec![format!("render.media_lights={nee}")];
                let (px, seconds, stats) = render_once(&scene, &set, spp, 0)?;
                let c = &stats.counters;
                let paths = c.camera_rays.max(1) as f64;
                let row = Row {
                    case,
                    nee,
                    spp,
                    seconds,
                    rel_rmse: rms_diff(&px, &reference) / mean,
                    evals_per_path: c.medium_evals as f64 / paths,
                    shadow_per_path: c.shadow_rays as f64 / paths,
                };
                eprintln!(
                    "bench emission: {case} nee {nee} {spp} spp: {:.2} s, relative RMSE {:.4}",
                    row.seconds, row.rel_rmse
                );
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

fn print_table(rows: &[Row]) {
    println!(
        "{:<15} {:<8} {:>5} {:>8} {:>9} {:>11} {:>9} {:>10} {:>12}",
        "scene", "NEE", "spp", "time s", "rel RMSE", "1/(E^2 t)", "eff/off", "evals/path", "shadow/path"
    );
    for r in rows {
        let off = rows.iter().find(|b| b.case == r.case && b.spp == r.spp && !b.nee);
        println!(
            "{:<15} {:<8} {:>5} {:>8.2} {:>8.2}% {:>11.1} {:>9} {:>10.1} {:>12.2}",
            r.case,
            if r.nee { "on" } else { "off" },
            r.spp,
            r.seconds,
            100.0 * r.rel_rmse,
            efficiency(r),
            off.map_or("-".to_string(), |b| format!("{:.2}", efficiency(r) / efficiency(b))),
            r.evals_per_path,
            r.shadow_per_path,
        );
    }
    println!("eff/off: efficiency over the same scene's light-off row at the same spp (this run)");
}

fn print_json(rows: &[Row]) {
    let v: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "scene": r.case,
                "nee": r.nee,
                "spp": r.spp,
                "seconds": r.seconds,
                "relative_rmse": r.rel_rmse,
                "efficiency": efficiency(r),
                "evals_per_path": r.evals_per_path,
                "shadow_rays_per_path": r.shadow_per_path,
            })
        })
        .collect();
    match serde_json::to_string_pretty(&v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("nimbus-dev bench emission: {e}"),
    }
}
