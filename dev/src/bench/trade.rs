//! `nimbus-dev bench trade`: the speed/accuracy trade as a user sees it, knob
//! by knob (issue 9's report).
//!
//! Scenes and their references:
//! - cloud64 single and multiple scattering (`examples/cloud64*.toml`)
//!   against the shipped Mitsuba images (`ref_a0.9_d2.exr`,
//!   `ref_a0.9_d64.exr`);
//! - `examples/fog_bank.toml` (a procedural group, surfaces and a sky) at
//!   160x90 against a reference rendered in the same run: unbiased tracking
//!   at 1024 spp with a different seed (its own noise is reported, so an
//!   error near it is the reference's, not the row's).
//!
//! Knobs, one series each: samples per pixel (tracking), quality presets,
//! the decoupled marching step, and the multiple-scattering approximation
//! against brute-force bounces. Every row prints time, RMSE against its
//! reference (all pixels and channels) and efficiency `1 / (RMSE^2 t)`.
//! `--plot out.svg` draws error against time on log-log axes, one polyline
//! per (scene, knob). SVG rather than PNG: it carries its own text (axis
//! labels, legend) without a font rasterizer, and opens in any browser.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use nimbus_runtime::build::{Overrides, load};
use nimbus_runtime::render::{Silent, render};
use nimbus_runtime::settings::quality::Quality;

use super::volume::{find_up, read_rgb, rms_diff};

/// One render of the ladder.
struct Rung {
    scene: &'static str,
    knob: &'static str,
    setting: String,
    ov: Overrides,
}

struct Row {
    scene: &'static str,
    knob: &'static str,
    setting: String,
    seconds: f64,
    rmse: f64,
}

const FOG_RES: (u32, u32) = (160, 90);

fn rung(scene: &'static str, knob: &'static str, setting: String, ov: Overrides) -> Rung {
    Rung { scene, knob, setting, ov }
}

fn with(spp: Option<u32>, set: &[&str], res: Option<(u32, u32)>) -> Overrides {
    Overrides {
        spp,
        resolution: res,
        seed: Some(0),
        set: set.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    }
}

fn ladder(quick: bool) -> Vec<Rung> {
    let mut v = Vec::new();
    let spps: &[u32] = if quick { &[4, 16] } else { &[4, 16, 64] };
    let presets: &[Quality] = if quick {
        &[Quality::Preview, Quality::Draft]
    } else {
        &[Quality::Preview, Quality::Draft, Quality::Production]
    };
    for (scene, res) in [("cloud64", None), ("cloud64_ms", None), ("fog_bank", Some(FOG_RES))] {
        for &spp in spps {
            v.push(rung(
                scene,
                "spp",
                format!("tracking {spp} spp"),
                with(Some(spp), &["render.method=\"tracking\""], res),
            ));
        }
        for &q in presets {
            let mut ov = with(None, &[], res);
            ov.quality = Some(q);
            v.push(rung(scene, "preset", format!("--quality {}", q.name()), ov));
        }
    }
    for step in ["0.125", "0.0625", "0.03125"] {
        let set = [
            "render.method=\"decoupled\"",
            &format!("render.march_step={step}"),
            &format!("render.shadow_step={step}"),
        ];
        v.push(rung(
            "cloud64",
            "march step",
            format!("decoupled step {step}, 16 spp"),
            with(Some(16), &set, None),
        ));
    }
    for spp in [4, 16] {
        v.push(rung(
            "cloud64_ms",
            "ms approx",
            format!("ms camera, {spp} spp"),
            with(Some(spp), &["render.ms=\"camera\""], None),
        ));
        v.push(rung(
            "cloud64_ms",
            "ms approx",
            format!("ms camera_indirect, {spp} spp"),
            with(Some(spp), &["render.ms=\"camera_indirect\""], None),
        ));
    }
    v
}

/// Renders `scene` with `ov`: (pixels, seconds).
fn render_with(scene: &Path, ov: &Overrides) -> Result<(Vec<[f32; 3]>, f64), String> {
    let mut sc = load(scene, ov).map_err(|e| e.to_string())?;
    sc.settings.exr = None;
    sc.settings.png = None;
    let t = Instant::now();
    let (film, _) = render(&sc, &Silent, &AtomicBool::new(false))?;
    let secs = t.elapsed().as_secs_f64();
    Ok((film.beauty_rgb(), secs))
}

pub fn run(json: bool, quick: bool, plot: Option<PathBuf>) -> ExitCode {
    match bench(quick) {
        Ok((rows, notes)) => {
            if json {
                print_json(&rows);
            } else {
                print_table(&rows, &notes);
            }
            if let Some(p) = plot {
                if let Err(e) = write_plot(&p, &rows) {
                    eprintln!("nimbus-dev bench trade: {}: {e}", p.display());
                    return ExitCode::FAILURE;
                }
                eprintln!("wrote {}", p.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("nimbus-dev bench trade: {e}");
            ExitCode::FAILURE
        }
    }
}

fn bench(quick: bool) -> Result<(Vec<Row>, Vec<String>), String> {
    let examples = find_up("examples/cloud64.toml")
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .ok_or("cannot find examples/cloud64.toml above the current directory")?;
    let refs = find_up("shared/reference/cloud64")
        .or_else(|| find_up("reference/cloud64"))
        .ok_or("cannot find reference/cloud64 above the current directory")?;
    let mut references = vec![
        ("cloud64", read_rgb(&refs.join("ref_a0.9_d2.exr"))?.2),
        ("cloud64_ms", read_rgb(&refs.join("ref_a0.9_d64.exr"))?.2),
    ];
    let fog = examples.join("fog_bank.toml");
    let spp = if quick { 256 } else { 1024 };
    let reference_ov = |seed| Overrides {
        spp: Some(spp),
        resolution: Some(FOG_RES),
        seed: Some(seed),
        ..Default::default()
    };
    eprintln!("bench trade: fog_bank reference, tracking at {spp} spp ...");
    let (fog_ref, secs) = render_with(&fog, &reference_ov(1000))?;
    let (fog_ref2, _) = render_with(&fog, &reference_ov(1001))?;
    let notes = vec![format!(
        "fog_bank reference: tracking, {spp} spp, {secs:.1} s; its own noise (RMS over two seeds / sqrt 2) is {:.5}",
        rms_diff(&fog_ref, &fog_ref2) / 2f64.sqrt()
    )];
    references.push(("fog_bank", fog_ref));
    let mut rows = Vec::new();
    for r in ladder(quick) {
        let reference = &references.iter().find(|(n, _)| *n == r.scene).ok_or("unknown scene")?.1;
        let (px, seconds) = render_with(&examples.join(format!("{}.toml", r.scene)), &r.ov)?;
        if px.len() != reference.len() {
            return Err(format!("{}: image size differs from its reference", r.scene));
        }
        let row =
            Row { scene: r.scene, knob: r.knob, setting: r.setting, seconds, rmse: rms_diff(&px, reference) };
        eprintln!("bench trade: {} {}: {:.2} s, rmse {:.5}", row.scene, row.setting, row.seconds, row.rmse);
        rows.push(row);
    }
    Ok((rows, notes))
}

fn efficiency(r: &Row) -> f64 {
    1.0 / (r.rmse * r.rmse * r.seconds.max(1e-9))
}

fn print_table(rows: &[Row], notes: &[String]) {
    println!(
        "{:<11} {:<11} {:<30} {:>9} {:>9} {:>11}",
        "scene", "knob", "setting", "time s", "RMSE", "1/(E^2 t)"
    );
    for r in rows {
        println!(
            "{:<11} {:<11} {:<30} {:>9.2} {:>9.5} {:>11.1}",
            r.scene,
            r.knob,
            r.setting,
            r.seconds,
            r.rmse,
            efficiency(r)
        );
    }
    for n in notes {
        println!("{n}");
    }
}

fn print_json(rows: &[Row]) {
    let v: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "scene": r.scene, "knob": r.knob, "setting": r.setting,
                "seconds": r.seconds, "rmse": r.rmse, "efficiency": efficiency(r),
            })
        })
        .collect();
    match serde_json::to_string_pretty(&v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("nimbus-dev bench trade: {e}"),
    }
}

/// Error against time, log-log, one polyline per (scene, knob), as SVG,
/// written atomically (a temporary file, then a rename).
fn write_plot(path: &Path, rows: &[Row]) -> Result<(), String> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.seconds > 0.0 && r.rmse > 0.0)
        .map(|r| (r.seconds.log10(), r.rmse.log10()))
        .collect();
    if pts.is_empty() {
        return Err("no rows to plot".into());
    }
    let (mut x0, mut x1) = (
        pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min).floor(),
        pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max).ceil(),
    );
    let (mut y0, mut y1) = (
        pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min).floor(),
        pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max).ceil(),
    );
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    x0 = x0.min(x1 - 1.0);
    y0 = y0.min(y1 - 1.0);
    let (w, h, left, bottom, top, right) = (900.0, 600.0, 80.0, 60.0, 30.0, 260.0);
    let sx = |x: f64| left + (x - x0) / (x1 - x0) * (w - left - right);
    let sy = |y: f64| top + (y1 - y) / (y1 - y0) * (h - top - bottom);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for d in (x0 as i32)..=(x1 as i32) {
        let x = sx(d as f64);
        let _ = writeln!(
            s,
            r##"<line x1="{x}" y1="{}" x2="{x}" y2="{}" stroke="#ddd"/><text x="{x}" y="{}" text-anchor="middle">1e{d} s</text>"##,
            sy(y0),
            sy(y1),
            sy(y0) + 18.0
        );
    }
    for d in (y0 as i32)..=(y1 as i32) {
        let y = sy(d as f64);
        let _ = writeln!(
            s,
            r##"<line x1="{}" y1="{y}" x2="{}" y2="{y}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">1e{d}</text>"##,
            sx(x0),
            sx(x1),
            sx(x0) - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">render time (log)</text>"#,
        sx((x0 + x1) / 2.0),
        h - 15.0
    );
    let _ = writeln!(
        s,
        r#"<text x="18" y="{}" text-anchor="middle" transform="rotate(-90 18 {})">RMSE against the reference (log)</text>"#,
        sy((y0 + y1) / 2.0),
        sy((y0 + y1) / 2.0)
    );
    const COLOURS: [&str; 10] = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
        "#17becf",
    ];
    let mut series: Vec<(&str, &str)> = Vec::new();
    for r in rows {
        if !series.contains(&(r.scene, r.knob)) {
            series.push((r.scene, r.knob));
        }
    }
    for (i, (scene, knob)) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        let mut p: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.scene == *scene && r.knob == *knob && r.seconds > 0.0 && r.rmse > 0.0)
            .map(|r| (sx(r.seconds.log10()), sy(r.rmse.log10())))
            .collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        let line: Vec<String> = p.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let _ = writeln!(
            s,
            r#"<polyline fill="none" stroke="{c}" stroke-width="2" points="{}"/>"#,
            line.join(" ")
        );
        for (x, y) in &p {
            let _ = writeln!(s, r#"<circle cx="{x:.1}" cy="{y:.1}" r="3.5" fill="{c}"/>"#);
        }
        let ly = top + 18.0 * i as f64;
        let _ = writeln!(
            s,
            r#"<rect x="{}" y="{}" width="14" height="4" fill="{c}"/><text x="{}" y="{}">{scene}: {knob}</text>"#,
            w - right + 20.0,
            ly + 4.0,
            w - right + 40.0,
            ly + 9.0
        );
    }
    s.push_str("</svg>\n");
    let tmp = path.with_extension("svg.tmp");
    std::fs::write(&tmp, s).map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        e.to_string()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plot has one polyline per (scene, knob) with its points in time
    /// order, a legend entry each, decade grid lines covering the data, and
    /// is replaced atomically.
    #[test]
    fn plot_draws_one_series_per_scene_and_knob() {
        let row = |scene, knob, seconds, rmse| Row { scene, knob, setting: String::new(), seconds, rmse };
        let rows = [
            row("a", "spp", 4.0, 0.1),
            row("a", "spp", 1.0, 0.2),
            row("a", "preset", 2.0, 0.05),
            row("b", "spp", 30.0, 0.003),
        ];
        let path = std::env::temp_dir().join(format!("nimbus_trade_plot_{}.svg", std::process::id()));
        write_plot(&path, &rows).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert_eq!(svg.matches("<polyline").count(), 3, "{svg}");
        for legend in ["a: spp", "a: preset", "b: spp"] {
            assert!(svg.contains(legend), "{legend}");
        }
        // Decades 1e0..1e2 s and 1e-3..1e0 RMSE.
        for label in ["1e0 s", "1e2 s", ">1e-3<", ">1e0<"] {
            assert!(svg.contains(label), "{label}");
        }
        // Series a/spp: the 1 s point comes first (left), then the 4 s one.
        let line = svg.lines().find(|l| l.starts_with("<polyline")).unwrap();
        let xs: Vec<f64> = line
            .split("points=\"")
            .nth(1)
            .unwrap()
            .trim_end_matches("\"/>")
            .split(' ')
            .map(|p| p.split(',').next().unwrap().parse().unwrap())
            .collect();
        assert!(xs.len() == 2 && xs[0] < xs[1], "{xs:?}");
        assert!(!path.with_extension("svg.tmp").exists());
        assert!(write_plot(&path, &[]).is_err());
        std::fs::remove_file(&path).unwrap();
    }
}
