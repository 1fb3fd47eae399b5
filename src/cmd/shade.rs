//! `nimbus shade FILE.osl`: evaluate one shader at points, like OSL's
//! `testshade`, for shader unit tests and quick looks.
//!
//! Points come from `--at x,y,z` (repeatable) or from `--grid W H` over a
//! square on a plane; with neither, the shader runs once at the origin.
//! Each evaluation is independent and gets these globals (the rest are
//! [`ShaderGlobals::default`]): `P` = the point, `Ps` = the point (the ray
//! origin is unknown, so the sample itself), `I` = (0, 0, -1), `time` =
//! `--time` (default 0), `dtime` = 0, `N` = `Ng` = 0 (volumes have no
//! surface).
//!
//! Grid layout: [`nimbus::shade::grid_points`]; `-o` writes the grid's
//! outputs as EXR channels ([`nimbus::shade::grid_channels`]).
//!
//! Output: per point, the point, every output parameter, and the volume
//! sample of `Ci` (sigma_a, sigma_s, the phase lobes as (sigma_s, g), and
//! emission). `--json` prints one JSON object per line; otherwise an
//! aligned table. Execution counters (index clamps, loop-budget stops,
//! non-finite results) go to stderr when non-zero.
//!
//! Shader groups: `FILE.group` is linked into one shader (see
//! `nimbus_lang::group`) and evaluated exactly like a shader; its outputs
//! are the root layer's. `--param LAYER.PARAM=VALUE` sets an instance value
//! (replacing the file's): comma-separated numbers, all the scalars of the
//! value (a color is `a,b,c`), or a string. `--field NAME=FILE[:GRID]`
//! opens a volume file (.f3d, .vdb, .raw) and binds its field `GRID`
//! (default: `NAME`) by name to the group's unconnected parameters called
//! `NAME`; only fields the group reads are loaded. Each point samples it at
//! `P` in world space through the field's mapping at `--time`, trilinearly.
//!
//! Exit codes: 0 success; 1 shader diagnostics, a JIT limitation or an
//! evaluation error; 2 bad command-line values (points, params, grid).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use nimbus::shade::{
    FIELDS_NEED_GROUP, FieldSource, LoadError, Plane, Sample, Shader, closure_json, evaluate, grid_points,
    lobes_text, parse_group_values, parse_point, triple_text, write_grid_exr,
};
use serde_json::json;

/// Largest grid evaluated (pixels); larger requests are refused before
/// anything is allocated.
const MAX_GRID_PIXELS: u64 = 1 << 24;

#[derive(clap::Args)]
pub struct Args {
    /// The shader source file (.osl) or shader group (.group).
    file: PathBuf,
    /// Evaluate at this point (repeatable).
    #[arg(long = "at", value_name = "X,Y,Z", allow_hyphen_values = true)]
    at: Vec<String>,
    /// Evaluate over a W x H grid of points on a plane.
    #[arg(long, num_args = 2, value_names = ["W", "H"])]
    grid: Option<Vec<u64>>,
    /// The grid's plane.
    #[arg(long, default_value = "xy", value_parser = ["xy", "xz", "yz"])]
    plane: String,
    /// The grid's corner (minimum of both plane axes).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    origin: Option<String>,
    /// The grid's side length along both plane axes.
    #[arg(long, default_value_t = 1.0)]
    size: f32,
    /// Set a shader parameter (repeatable): int, float, triple as `a,b,c`
    /// or one float, string, arrays as comma lists.
    #[arg(long = "param", value_name = "NAME=VALUE", allow_hyphen_values = true)]
    params: Vec<String>,
    /// Groups: bind field GRID (default NAME) of a volume file by name to
    /// parameters called NAME (repeatable).
    #[arg(long = "field", value_name = "NAME=FILE[:GRID]")]
    fields: Vec<String>,
    /// The shutter time of every sample.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    time: f32,
    /// Print one JSON object per point instead of a table.
    #[arg(long)]
    json: bool,
    /// Run the reference interpreter instead of the JIT.
    #[arg(long)]
    interp: bool,
    /// Add a folder to the #include search path.
    #[arg(short = 'I', value_name = "DIR")]
    include: Vec<PathBuf>,
    /// With --grid: write the float/color outputs and Ci as EXR channels.
    #[arg(short = 'o', value_name = "OUT.exr")]
    output: Option<PathBuf>,
}

/// A command-line error: printed, exit 2.
struct UsageError(String);

/// The points to evaluate, with their grid pixel when on a grid.
/// A point to evaluate and its grid pixel (when on a grid).
type Point = ([f32; 3], Option<(u64, u64)>);

/// Width and height of a grid.
type GridSize = (u64, u64);

/// The points and, for a grid, its size.
fn points(args: &Args) -> Result<(Vec<Point>, Option<GridSize>), UsageError> {
    let Some(grid) = &args.grid else {
        if args.output.is_some() {
            return Err(UsageError("-o needs --grid (an image needs a grid of points)".into()));
        }
        if args.at.is_empty() {
            return Ok((vec![([0.0; 3], None)], None));
        }
        let pts = args
            .at
            .iter()
            .map(|s| parse_point("--at", s).map(|p| (p, None)).map_err(UsageError))
            .collect::<Result<_, _>>()?;
        return Ok((pts, None));
    };
    if !args.at.is_empty() {
        return Err(UsageError("--at and --grid cannot be combined".into()));
    }
    let (w, h) = (grid[0], grid[1]);
    if w == 0 || h == 0 || w.saturating_mul(h) > MAX_GRID_PIXELS {
        return Err(UsageError(format!(
            "--grid {w} {h}: each side must be at least 1 and the grid at most {MAX_GRID_PIXELS} points"
        )));
    }
    if !args.size.is_finite() || args.size <= 0.0 {
        return Err(UsageError(format!("--size {}: must be a positive number", args.size)));
    }
    let origin = match &args.origin {
        Some(s) => parse_point("--origin", s).map_err(UsageError)?,
        None => [0.0; 3],
    };
    let plane = Plane::parse(&args.plane).unwrap_or(Plane::Xy);
    let pixels = (0..h).flat_map(|j| (0..w).map(move |i| Some((i, j))));
    let pts = grid_points(w, h, plane, origin, args.size).into_iter().zip(pixels).collect();
    Ok((pts, Some((w, h))))
}

pub fn run(args: Args) -> ExitCode {
    let opts = nimbus::compile::front_end_options(&args.include);
    let color = std::io::stderr().is_terminal();
    let file = args.file.display().to_string();

    let loaded = if nimbus::compile::is_group_file(&args.file) {
        load_group(&args, &opts, color)
    } else {
        load_shader(&args, &opts, color)
    };
    let (shader, (pts, grid)) = match loaded {
        Ok(Some(x)) => x,
        Ok(None) => return ExitCode::FAILURE,
        Err(UsageError(m)) => {
            eprintln!("nimbus shade: {m}");
            return ExitCode::from(2);
        }
    };
    let points: Vec<[f32; 3]> = pts.iter().map(|p| p.0).collect();
    let pixels: Vec<Option<(u64, u64)>> = pts.iter().map(|p| p.1).collect();
    let ev = match evaluate(&shader, &file, &points, args.time, args.interp) {
        Ok(ev) => ev,
        Err(e) => {
            for m in e.messages.iter().chain(&e.lines) {
                eprintln!("{m}");
            }
            return ExitCode::FAILURE;
        }
    };
    for m in &ev.messages {
        eprintln!("{m}");
    }
    let (samples, totals) = (ev.samples, ev.totals);

    let printed = if args.json { print_json(&samples, &pixels) } else { print_table(&samples) };
    if let Err(e) = printed
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        eprintln!("nimbus shade: writing output: {e}");
        return ExitCode::FAILURE;
    }
    if totals.index_clamps > 0 {
        eprintln!("{file}: {} out-of-range indices clamped", totals.index_clamps);
    }
    if totals.budget_stops > 0 {
        eprintln!("{file}: {} evaluations stopped by the loop budget", totals.budget_stops);
    }
    if totals.nonfinite > 0 {
        eprintln!("{file}: {} NaN or infinite result components", totals.nonfinite);
    }
    if let (Some(out), Some((w, h))) = (&args.output, grid)
        && let Err(e) = write_grid_exr(out, w as usize, h as usize, &samples)
    {
        eprintln!("{}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}

/// What evaluation needs: the ready shader and the points.
type Loaded = (Shader, (Vec<Point>, Option<GridSize>));

/// Prints a load failure; `Err` for a usage error (exit 2).
fn failed(e: LoadError) -> Result<Option<Loaded>, UsageError> {
    match e {
        LoadError::Usage(m) => Err(UsageError(m)),
        LoadError::Diagnostics => Ok(None),
        LoadError::Failed(m) => {
            eprintln!("{m}");
            Ok(None)
        }
    }
}

/// Prints a compile's diagnostics and, on errors, their count.
fn reporter(
    file: &Path,
    color: bool,
) -> impl FnMut(&nimbus_lang::span::SourceMap, &[nimbus_lang::diagnostics::Diagnostic]) {
    move |sm, diags| {
        crate::cmd::check::report(file, diags, sm, color);
    }
}

fn load_shader(
    args: &Args,
    opts: &nimbus_lang::parser::FrontEndOptions,
    color: bool,
) -> Result<Option<Loaded>, UsageError> {
    if !args.fields.is_empty() {
        return Err(UsageError(FIELDS_NEED_GROUP.into()));
    }
    let shader =
        match nimbus::shade::load_shader(&args.file, opts, &args.params, &mut reporter(&args.file, color)) {
            Ok(s) => s,
            Err(e) => return failed(e),
        };
    let pts = points(args)?;
    Ok(Some((shader, pts)))
}

fn load_group(
    args: &Args,
    opts: &nimbus_lang::parser::FrontEndOptions,
    color: bool,
) -> Result<Option<Loaded>, UsageError> {
    let values = parse_group_values(&args.params).map_err(UsageError)?;
    // Open every --field file (directories only: voxels load on demand).
    let mut offered: Vec<(String, FieldSource)> = Vec::new();
    for spec in &args.fields {
        let Some((name, rest)) = spec.split_once('=') else {
            return Err(UsageError(format!("--field `{spec}`: expected NAME=FILE[:GRID]")));
        };
        let name = name.trim();
        if name.is_empty() || rest.is_empty() {
            return Err(UsageError(format!("--field `{spec}`: expected NAME=FILE[:GRID]")));
        }
        if offered.iter().any(|(n, _)| n == name) {
            return Err(UsageError(format!("--field {name}: given twice")));
        }
        let (path, grid) = match rest.rsplit_once(':') {
            Some((p, g)) if !g.is_empty() && Path::new(p).is_file() => (p, g),
            _ => (rest, name),
        };
        let vf = match nimbus_runtime::io::open(path) {
            Ok(v) => v,
            Err(e) => {
                eprintln!("error: --field {name}: {e}");
                return Ok(None);
            }
        };
        let index = match vf.find(grid) {
            Ok(i) => i,
            Err(e) => {
                eprintln!("error: --field {name}: {e}");
                return Ok(None);
            }
        };
        offered.push((name.to_string(), FieldSource::File(Arc::new(vf), index)));
    }
    let shader = match nimbus::shade::load_group(
        &args.file,
        opts,
        &values,
        &offered,
        &mut reporter(&args.file, color),
    ) {
        Ok(s) => s,
        Err(e) => return failed(e),
    };
    for f in &shader.unused_fields {
        eprintln!("note: --field {f}: no parameter of the group reads it; not loaded");
    }
    let pts = points(args)?;
    Ok(Some((shader, pts)))
}

fn print_json(samples: &[Sample], pixels: &[Option<(u64, u64)>]) -> std::io::Result<()> {
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for (s, pixel) in samples.iter().zip(pixels) {
        let mut obj = serde_json::Map::new();
        obj.insert("P".into(), json!(s.p));
        if let Some((i, j)) = pixel {
            obj.insert("pixel".into(), json!([i, j]));
        }
        let outputs: serde_json::Map<String, serde_json::Value> =
            s.outputs.iter().map(|(n, v)| (n.clone(), v.to_json())).collect();
        obj.insert("outputs".into(), serde_json::Value::Object(outputs));
        obj.insert("Ci".into(), closure_json(&s.ci));
        writeln!(out, "{}", serde_json::Value::Object(obj))?;
    }
    out.flush()
}

fn print_table(samples: &[Sample]) -> std::io::Result<()> {
    let Some(first) = samples.first() else { return Ok(()) };
    let mut header = vec!["P".to_string()];
    header.extend(first.outputs.iter().map(|(n, _)| n.clone()));
    header.extend(["sigma_a", "sigma_s", "lobes (sigma_s g)", "emission"].map(String::from));
    let mut rows = vec![header];
    for s in samples {
        let mut row = vec![triple_text(&s.p)];
        row.extend(s.outputs.iter().map(|(_, v)| v.to_text()));
        row.push(triple_text(&s.ci.sigma_a));
        row.push(triple_text(&s.ci.sigma_s()));
        row.push(lobes_text(&s.ci));
        row.push(triple_text(&s.ci.emission));
        rows.push(row);
    }
    let cols = rows[0].len();
    let widths: Vec<usize> = (0..cols)
        .map(|c| rows.iter().map(|r| r.get(c).map_or(0, |x| x.chars().count())).max().unwrap_or(0))
        .collect();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for r in &rows {
        let line =
            r.iter().zip(&widths).map(|(cell, w)| format!("{cell:<w$}")).collect::<Vec<_>>().join("  ");
        writeln!(out, "{}", line.trim_end())?;
    }
    out.flush()
}
