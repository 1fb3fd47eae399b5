//! `nimbus-dev bench denoise`: what OIDN buys (issue 30's table).
//!
//! For cloud64 single and multiple scattering, the fire and the
//! explosion, at a reduced resolution: RMSE against a reference rendered
//! in the same run (1024 spp, another seed; `--quick`: 256) of the beauty
//! denoised at 16, 32 and 64 spp and undenoised at 64 and 256 spp, with
//! the render and denoise times. RMSE is over all pixels and channels of
//! linear RGB. `--pictures DIR` writes, per scene, a strip of PNGs side by
//! side: 16 spp, 16 spp denoised, the reference.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use nimbus_runtime::build::{Overrides, load};
use nimbus_runtime::render::{Silent, render};

use super::volume::rms_diff;

/// The scenes: file, resolution, `--set` overrides.
const SCENES: &[(&str, (u32, u32), &[&str])] = &[
    ("cloud64.toml", (128, 128), &[]),
    ("cloud64_ms.toml", (128, 128), &[]),
    ("fire.toml", (192, 108), &[]),
    ("explosion.toml", (192, 108), &[]),
];

struct Row {
    scene: String,
    spp: u32,
    denoised: bool,
    render_s: f64,
    denoise_s: f64,
    rmse: f64,
}

fn render_rgb(
    file: &Path,
    res: (u32, u32),
    set: &[&str],
    spp: u32,
    seed: u64,
) -> Result<(Vec<[f32; 3]>, f64), String> {
    let ov = Overrides {
        spp: Some(spp),
        resolution: Some(res),
        seed: Some(seed),
        set: set.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    let scene = load(file, &ov).map_err(|e| e.to_string())?;
    let t = Instant::now();
    let (film, _) = render(&scene, &Silent, &AtomicBool::new(false))?;
    Ok((film.beauty_rgb(), t.elapsed().as_secs_f64()))
}

pub fn run(json: bool, quick: bool, pictures: Option<PathBuf>) -> ExitCode {
    match table(quick, pictures.as_deref()) {
        Ok(rows) => {
            if json {
                let v: Vec<serde_json::Value> = rows
                    .iter()
                    .map(|r| {
                        serde_json::json!({"scene": r.scene, "spp": r.spp, "denoised": r.denoised,
                            "render_s": r.render_s, "denoise_s": r.denoise_s, "rmse": r.rmse})
                    })
                    .collect();
                println!("{}", serde_json::to_string_pretty(&v).expect("JSON values serialise"));
            } else {
                print!("{}", format_table(&rows));
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("bench denoise: {e}");
            ExitCode::FAILURE
        }
    }
}

fn table(quick: bool, pictures: Option<&Path>) -> Result<Vec<Row>, String> {
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("examples");
    let oidn = nimbus::render::oidn()?;
    let reference_spp = if quick { 256 } else { 1024 };
    let mut rows = Vec::new();
    for &(name, res, set) in SCENES {
        let file = examples.join(name);
        let (reference, _) = render_rgb(&file, res, set, reference_spp, 1_000_003)?;
        for (spp, denoised) in [(16, true), (32, true), (64, true), (64, false), (256, false)] {
            let (rgb, render_s) = render_rgb(&file, res, set, spp, 7)?;
            let (img, denoise_s) = if denoised {
                let t = Instant::now();
                let d = oidn.denoise(
                    &rgb,
                    None,
                    res.0 as usize,
                    res.1 as usize,
                    nimbus_runtime::output::denoise::THREADS,
                )?;
                (d, t.elapsed().as_secs_f64())
            } else {
                (rgb.clone(), 0.0)
            };
            if let (Some(dir), 16) = (pictures, spp) {
                std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
                let stem = name.trim_end_matches(".toml");
                let strip = side_by_side(res, &[&rgb, &img, &reference]);
                nimbus_runtime::output::write_png_rgb(
                    &dir.join(format!("{stem}_denoise.png")),
                    res.0 * 3,
                    res.1,
                    &strip,
                )?;
            }
            rows.push(Row {
                scene: name.trim_end_matches(".toml").into(),
                spp,
                denoised,
                render_s,
                denoise_s,
                rmse: rms_diff(&img, &reference),
            });
        }
    }
    Ok(rows)
}

/// Images of size `res` placed left to right.
fn side_by_side(res: (u32, u32), images: &[&Vec<[f32; 3]>]) -> Vec<[f32; 3]> {
    let (w, h) = (res.0 as usize, res.1 as usize);
    let mut out = Vec::with_capacity(w * h * images.len());
    for y in 0..h {
        for img in images {
            out.extend_from_slice(&img[y * w..(y + 1) * w]);
        }
    }
    out
}

fn format_table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ =
        writeln!(s, "| scene | spp | denoised | render s | denoise s | RMSE | RMSE / 256 spp undenoised |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for r in rows {
        let base = rows
            .iter()
            .find(|b| b.scene == r.scene && b.spp == 256 && !b.denoised)
            .map_or(f64::NAN, |b| b.rmse);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.2} | {:.3} | {:.5} | {:.2} |",
            r.scene,
            r.spp,
            if r.denoised { "yes" } else { "no" },
            r.render_s,
            r.denoise_s,
            r.rmse,
            r.rmse / base
        );
    }
    s
}
