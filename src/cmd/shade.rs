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
//! Grid layout: pixel (i, j), i in 0..W left to right and j in 0..H top to
//! bottom, is evaluated at the centre of its cell,
//! `origin + ((i + 0.5) / W) * size * A + (1 - (j + 0.5) / H) * size * B`,
//! where (A, B) are the plane's axes: xy = (X, Y), xz = (X, Z),
//! yz = (Y, Z). Rows go down the image and up the second axis, so the EXR
//! looks like the plane seen from its positive normal side.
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

use nimbus_jit::{Jit, JitError, JitOptions};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::globals::ShaderGlobals;
use nimbus_lang::group::{FieldInput, ParamValue};
use nimbus_lang::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang::ir::{self, Literal};
use nimbus_lang::span::SourceMap;
use nimbus_lang::types::{BaseType, Type};
use nimbus_runtime::field::{Field, Interp};
use serde_json::json;
use std::sync::Arc;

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

/// A value printed for one output, independent of the engine.
#[derive(Clone, Debug, PartialEq)]
enum OutValue {
    Int(i32),
    Float(f32),
    Triple([f32; 3]),
    Matrix([f32; 16]),
    Str(String),
    Closure(Box<ClosureValue>),
    List(Vec<OutValue>),
}

impl OutValue {
    fn from_value(v: &Value) -> OutValue {
        match v {
            Value::Int(i) => OutValue::Int(*i),
            Value::Float(f) => OutValue::Float(*f),
            Value::Triple(t) => OutValue::Triple(*t),
            Value::Matrix(m) => OutValue::Matrix(*m),
            Value::String(s) => OutValue::Str(s.clone()),
            Value::Closure(c) => OutValue::Closure(Box::new(*c)),
            Value::Aggregate(a) => OutValue::List(a.iter().map(OutValue::from_value).collect()),
        }
    }

    fn from_literal(v: &Literal) -> OutValue {
        match v {
            Literal::Int(i) => OutValue::Int(*i),
            Literal::Float(f) => OutValue::Float(*f),
            Literal::Triple(t) => OutValue::Triple(*t),
            Literal::Matrix(m) => OutValue::Matrix(*m),
            Literal::String(s) => OutValue::Str(s.clone()),
            Literal::NullClosure => OutValue::Closure(Box::new(ClosureValue::NULL)),
            Literal::Aggregate(a) => OutValue::List(a.iter().map(OutValue::from_literal).collect()),
        }
    }

    fn to_json(&self) -> serde_json::Value {
        match self {
            OutValue::Int(i) => json!(i),
            OutValue::Float(f) => json!(f),
            OutValue::Triple(t) => json!(t),
            OutValue::Matrix(m) => json!(m.to_vec()),
            OutValue::Str(s) => json!(s),
            OutValue::Closure(c) => closure_json(c),
            OutValue::List(l) => serde_json::Value::Array(l.iter().map(OutValue::to_json).collect()),
        }
    }

    fn to_text(&self) -> String {
        match self {
            OutValue::Int(i) => i.to_string(),
            OutValue::Float(f) => f.to_string(),
            OutValue::Triple(t) => triple_text(t),
            OutValue::Matrix(m) => {
                format!("({})", m.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" "))
            }
            OutValue::Str(s) => format!("{s:?}"),
            OutValue::Closure(c) => closure_text(c),
            OutValue::List(l) => {
                format!("{{{}}}", l.iter().map(OutValue::to_text).collect::<Vec<_>>().join(", "))
            }
        }
    }
}

fn triple_text(t: &[f32; 3]) -> String {
    format!("{} {} {}", t[0], t[1], t[2])
}

fn lobes(c: &ClosureValue) -> &[nimbus_lang::closure::Lobe] {
    let n = (c.lobe_count as usize).min(c.lobes.len());
    &c.lobes[..n]
}

fn closure_json(c: &ClosureValue) -> serde_json::Value {
    json!({
        "sigma_a": c.sigma_a,
        "sigma_s": c.sigma_s(),
        "lobes": lobes(c).iter().map(lobe_json).collect::<Vec<_>>(),
        "emission": c.emission,
    })
}

/// A lobe's JSON: `sigma_s` and `g`, plus `phase` and `param` for a
/// phase function other than HG (see `nimbus_lang::closure`).
fn lobe_json(l: &nimbus_lang::closure::Lobe) -> serde_json::Value {
    match phase_name(l) {
        None => json!({"sigma_s": l.sigma_s, "g": l.g}),
        Some(p) => json!({"sigma_s": l.sigma_s, "phase": p, "g": l.g, "param": l.param}),
    }
}

/// The closure name of a lobe's phase function, `None` for HG.
fn phase_name(l: &nimbus_lang::closure::Lobe) -> Option<&'static str> {
    use nimbus_lang::closure::phase;
    match l.kind {
        phase::HG => None,
        phase::RAYLEIGH => Some("rayleigh"),
        phase::DRAINE => Some("draine"),
        phase::FOURNIER_FORAND => Some("fournier_forand"),
        _ => Some("unknown"),
    }
}

fn lobe_text(l: &nimbus_lang::closure::Lobe) -> String {
    let s = triple_text(&l.sigma_s);
    match phase_name(l) {
        None => format!("[{s} g={}]", l.g),
        Some("rayleigh") => format!("[{s} rayleigh]"),
        Some("draine") => format!("[{s} draine g={} alpha={}]", l.g, l.param),
        Some("fournier_forand") => format!("[{s} fournier_forand B={} IOR={}]", l.g, l.param),
        Some(p) => format!("[{s} {p}]"),
    }
}

fn closure_text(c: &ClosureValue) -> String {
    format!(
        "sigma_a={} sigma_s={} lobes={} emission={}",
        triple_text(&c.sigma_a),
        triple_text(&c.sigma_s()),
        lobes_text(c),
        triple_text(&c.emission)
    )
}

fn lobes_text(c: &ClosureValue) -> String {
    let l = lobes(c);
    if l.is_empty() {
        return "-".into();
    }
    l.iter().map(lobe_text).collect::<Vec<_>>().join(" ")
}

/// The result of one evaluation, engine-independent.
struct Sample {
    p: [f32; 3],
    pixel: Option<(u64, u64)>,
    outputs: Vec<(String, OutValue)>,
    ci: ClosureValue,
}

#[derive(Default)]
struct Totals {
    index_clamps: u64,
    budget_stops: u64,
    nonfinite: u64,
}

/// A command-line error: printed, exit 2.
struct UsageError(String);

fn parse_floats(s: &str) -> Result<Vec<f32>, String> {
    s.split(',')
        .map(|t| {
            let t = t.trim();
            t.parse::<f32>().map_err(|_| format!("`{t}` is not a number"))
        })
        .collect()
}

fn parse_point(what: &str, s: &str) -> Result<[f32; 3], UsageError> {
    let v = parse_floats(s).map_err(|e| UsageError(format!("{what} `{s}`: {e}; expected x,y,z")))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        [_, _, _] => Err(UsageError(format!("{what} `{s}`: coordinates must be finite"))),
        _ => Err(UsageError(format!("{what} `{s}`: expected three numbers x,y,z, got {}", v.len()))),
    }
}

/// What a `--param` value of type `ty` must look like.
fn expected_form(ty: Type) -> String {
    let scalar = |b: BaseType| match b {
        BaseType::Int => "an integer".to_string(),
        BaseType::Float => "a number".to_string(),
        b if b.is_triple() => format!("a {} as a,b,c or one number", b.name()),
        BaseType::String => "a string".to_string(),
        BaseType::Matrix => "a matrix as 16 numbers or one number".to_string(),
        b => format!("a {} (not settable from the command line)", b.name()),
    };
    match ty.array {
        Some(n) => format!("{ty}: {n} comma-separated elements, each {}", scalar(ty.base)),
        None => format!("{ty}: {}", scalar(ty.base)),
    }
}

/// Parses a `--param` value by the parameter's type.
fn parse_param_value(ty: Type, text: &str) -> Option<Literal> {
    if let Some(n) = ty.array {
        let et = ty.element();
        let parts: Vec<&str> = text.split(',').collect();
        let per = if et.base.is_triple() {
            3
        } else if et.base == BaseType::Matrix {
            16
        } else {
            1
        };
        if et.base == BaseType::String {
            if parts.len() != n as usize {
                return None;
            }
            return Some(Literal::Aggregate(parts.iter().map(|p| Literal::String(p.to_string())).collect()));
        }
        if parts.len() != n as usize * per {
            return None;
        }
        let elems =
            parts.chunks(per).map(|c| parse_param_value(et, &c.join(","))).collect::<Option<Vec<_>>>()?;
        return Some(Literal::Aggregate(elems));
    }
    match ty.base {
        BaseType::Int => text.trim().parse::<i32>().ok().map(Literal::Int),
        BaseType::Float => text.trim().parse::<f32>().ok().map(Literal::Float),
        b if b.is_triple() => match parse_floats(text).ok()?[..] {
            [x] => Some(Literal::Triple([x; 3])),
            [x, y, z] => Some(Literal::Triple([x, y, z])),
            _ => None,
        },
        BaseType::Matrix => {
            let v = parse_floats(text).ok()?;
            match v.len() {
                1 => {
                    let mut m = [0.0; 16];
                    for k in 0..4 {
                        m[5 * k] = v[0];
                    }
                    Some(Literal::Matrix(m))
                }
                16 => Some(Literal::Matrix(std::array::from_fn(|k| v[k]))),
                _ => None,
            }
        }
        BaseType::String => Some(Literal::String(text.to_string())),
        _ => None,
    }
}

/// Resolves every `--param NAME=VALUE` against the shader's parameters:
/// one entry per argument, `None` for those left to their default.
fn parse_params(f: &ir::Function, params: &[String]) -> Result<Vec<Option<Literal>>, UsageError> {
    let mut out = vec![None; f.arguments.len()];
    for p in params {
        let Some((name, text)) = p.split_once('=') else {
            return Err(UsageError(format!("--param `{p}`: expected NAME=VALUE")));
        };
        let name = name.trim();
        let Some(i) = f.arguments.iter().position(|a| a.name == name) else {
            let names = f.arguments.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ");
            return Err(UsageError(format!(
                "--param {name}: shader `{}` has no parameter `{name}` (its parameters: {})",
                f.name,
                if names.is_empty() { "none" } else { &names }
            )));
        };
        let ty = f.arguments[i].ty;
        let v = parse_param_value(ty, text).ok_or_else(|| {
            UsageError(format!("--param {name}: cannot parse `{text}`; expected {}", expected_form(ty)))
        })?;
        out[i] = Some(v);
    }
    Ok(out)
}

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
        let pts =
            args.at.iter().map(|s| parse_point("--at", s).map(|p| (p, None))).collect::<Result<_, _>>()?;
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
        Some(s) => parse_point("--origin", s)?,
        None => [0.0; 3],
    };
    let (a, b) = match args.plane.as_str() {
        "xz" => (0, 2),
        "yz" => (1, 2),
        _ => (0, 1),
    };
    let mut pts = Vec::with_capacity((w * h) as usize);
    for j in 0..h {
        for i in 0..w {
            let mut p = origin;
            p[a] += ((i as f64 + 0.5) / w as f64 * args.size as f64) as f32;
            p[b] += ((1.0 - (j as f64 + 0.5) / h as f64) * args.size as f64) as f32;
            pts.push((p, Some((i, j))));
        }
    }
    Ok((pts, Some((w, h))))
}

fn globals_at(p: [f32; 3], time: f32) -> ShaderGlobals {
    ShaderGlobals { P: p, Ps: p, time, ..ShaderGlobals::default() }
}

pub fn run(args: Args) -> ExitCode {
    let opts = crate::cmd::check::front_end_options(&args.include);
    let color = std::io::stderr().is_terminal();
    let file = args.file.display().to_string();

    let loaded = if crate::cmd::check::is_group_file(&args.file) {
        load_group(&args, &opts, color)
    } else {
        load_shader(&args, &opts, color)
    };
    let (sm, module, params, bound, (pts, grid)) = match loaded {
        Ok(Some(x)) => x,
        Ok(None) => return ExitCode::FAILURE,
        Err(UsageError(m)) => {
            eprintln!("nimbus shade: {m}");
            return ExitCode::from(2);
        }
    };
    // The parameters of one point: the fixed ones plus the bound fields
    // sampled at the point (field k is argument k of a group function).
    let params_at = |p: [f32; 3]| -> Vec<Option<Literal>> {
        let mut out = params.clone();
        for (k, f) in bound.iter().enumerate() {
            let v = f.sample_world(
                glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                args.time as f64,
                Interp::Linear,
            );
            out[k] = Some(if f.components() == 1 { Literal::Float(v[0]) } else { Literal::Triple(v) });
        }
        out
    };

    let mut totals = Totals::default();
    let mut samples = Vec::with_capacity(pts.len());
    if args.interp {
        let iopts = InterpOptions::default();
        for &(p, pixel) in &pts {
            let mut inputs = ShaderInputs::defaults();
            inputs.params = params_at(p).iter().map(|p| p.as_ref().map(Value::from_literal)).collect();
            match interp::run_shader(&module, &inputs, &globals_at(p, args.time), &iopts) {
                Ok(r) => {
                    totals.index_clamps += r.stats.index_clamps;
                    totals.budget_stops += u64::from(r.stats.budget_stopped);
                    totals.nonfinite += r.stats.nan_results;
                    for m in &r.stats.messages {
                        eprintln!("{}: {:?}: {}", m.shader, m.kind, m.text.trim_end());
                    }
                    if r.stats.messages_dropped > 0 {
                        eprintln!("({} more messages dropped)", r.stats.messages_dropped);
                    }
                    samples.push(Sample {
                        p,
                        pixel,
                        outputs: r
                            .outputs
                            .iter()
                            .map(|(n, v)| (n.clone(), OutValue::from_value(v)))
                            .collect(),
                        ci: r.ci,
                    });
                }
                Err(e) => {
                    let place = match sm.location(e.span.lo) {
                        Some((id, line, col)) => format!("{}:{line}:{col}", sm.file(id).name),
                        None => file.clone(),
                    };
                    eprintln!("{place}: evaluation failed at P = ({}): {e}", triple_text(&p));
                    return ExitCode::FAILURE;
                }
            }
        }
    } else {
        let compiled = match Jit::compile(&module, &JitOptions::default()) {
            Ok(c) => c,
            Err(JitError::Unsupported(m)) => {
                eprintln!("{file}: the JIT cannot compile this shader: {m}");
                eprintln!("note: run with --interp to use the reference interpreter");
                return ExitCode::FAILURE;
            }
            Err(e) => {
                eprintln!("{file}: {e}");
                eprintln!("note: this is a JIT bug; --interp runs the reference interpreter");
                return ExitCode::FAILURE;
            }
        };
        for &(p, pixel) in &pts {
            match compiled.run(&globals_at(p, args.time), &params_at(p), interp::DEFAULT_LOOP_BUDGET) {
                Ok(r) => {
                    totals.index_clamps += r.stats.index_clamps;
                    totals.budget_stops += r.stats.budget_stops;
                    totals.nonfinite += r.stats.nonfinite_results;
                    samples.push(Sample {
                        p,
                        pixel,
                        outputs: r
                            .outputs
                            .iter()
                            .map(|(n, v)| (n.clone(), OutValue::from_literal(v)))
                            .collect(),
                        ci: r.ci,
                    });
                }
                Err(e) => {
                    eprintln!("{file}: {e}");
                    return ExitCode::FAILURE;
                }
            }
        }
    }

    let printed = if args.json { print_json(&samples) } else { print_table(&samples) };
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
        && let Err(e) = write_exr(out, w as usize, h as usize, &samples)
    {
        eprintln!("{}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}

/// What evaluation needs: the source map, the module, the fixed parameter
/// values, the bound fields (group arguments 0..n), and the points.
type Loaded = (SourceMap, ir::Module, Vec<Option<Literal>>, Vec<Arc<Field>>, (Vec<Point>, Option<GridSize>));

fn load_shader(
    args: &Args,
    opts: &nimbus_lang::parser::FrontEndOptions,
    color: bool,
) -> Result<Option<Loaded>, UsageError> {
    if !args.fields.is_empty() {
        return Err(UsageError(
            "--field binds fields to shader-group parameters; use it with a .group file (a shader reads fields with texture3d)".into(),
        ));
    }
    let file = args.file.display().to_string();
    let Some((sm, module)) = crate::cmd::check::compile_file(&args.file, opts, color) else {
        return Ok(None);
    };
    let Some(entry) = module.shader.filter(|h| h.index() < module.functions.len()) else {
        eprintln!("{file}: no shader to evaluate (declare a `volume`, `shader` or other shader function)");
        return Ok(None);
    };
    let params = parse_params(&module.functions[entry], &args.params)?;
    let pts = points(args)?;
    Ok(Some((sm, module, params, Vec::new(), pts)))
}

/// `--param LAYER.PARAM=VALUE` as an instance value: numbers (ints if all
/// are integers) or one string.
fn group_value(text: &str) -> ParamValue {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if let Ok(ints) = parts.iter().map(|p| p.parse::<i32>()).collect::<Result<Vec<_>, _>>() {
        return ParamValue::Ints(ints);
    }
    if let Ok(fs) = parts.iter().map(|p| p.parse::<f32>()).collect::<Result<Vec<_>, _>>() {
        return ParamValue::Floats(fs);
    }
    ParamValue::Strings(vec![text.to_string()])
}

fn load_group(
    args: &Args,
    opts: &nimbus_lang::parser::FrontEndOptions,
    color: bool,
) -> Result<Option<Loaded>, UsageError> {
    let mut values = Vec::new();
    for p in &args.params {
        let Some((name, text)) = p.split_once('=') else {
            return Err(UsageError(format!("--param `{p}`: expected LAYER.PARAM=VALUE")));
        };
        let Some((layer, param)) = name.trim().split_once('.') else {
            return Err(UsageError(format!(
                "--param `{p}`: on a group, name the layer too: LAYER.PARAM=VALUE"
            )));
        };
        values.push((layer.to_string(), param.to_string(), group_value(text)));
    }
    // Open every --field file (directories only: voxels load on demand).
    let mut offered = Vec::new();
    let mut sources = Vec::new();
    for spec in &args.fields {
        let Some((name, rest)) = spec.split_once('=') else {
            return Err(UsageError(format!("--field `{spec}`: expected NAME=FILE[:GRID]")));
        };
        let name = name.trim();
        if name.is_empty() || rest.is_empty() {
            return Err(UsageError(format!("--field `{spec}`: expected NAME=FILE[:GRID]")));
        }
        if offered.iter().any(|f: &FieldInput| f.name == name) {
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
        offered.push(FieldInput { name: name.to_string(), components: vf.fields()[index].components as u32 });
        sources.push((vf, index));
    }
    let Some((sm, linked)) = crate::cmd::check::compile_group(&args.file, opts, &values, &offered, color)
    else {
        return Ok(None);
    };
    let mut bound = Vec::new();
    for name in &linked.field_params {
        let k = offered.iter().position(|f| &f.name == name).expect("bound fields were offered");
        match sources[k].0.load_index(sources[k].1) {
            Ok(f) => bound.push(f),
            Err(e) => {
                eprintln!("error: --field {name}: {e}");
                return Ok(None);
            }
        }
    }
    for f in offered.iter().filter(|f| !linked.field_params.contains(&f.name)) {
        eprintln!("note: --field {}: no parameter of the group reads it; not loaded", f.name);
    }
    let n = module_args(&linked.module);
    let pts = points(args)?;
    Ok(Some((sm, linked.module, vec![None; n], bound, pts)))
}

fn module_args(m: &ir::Module) -> usize {
    m.shader.filter(|h| h.index() < m.functions.len()).map_or(0, |h| m.functions[h].arguments.len())
}

fn print_json(samples: &[Sample]) -> std::io::Result<()> {
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for s in samples {
        let mut obj = serde_json::Map::new();
        obj.insert("P".into(), json!(s.p));
        if let Some((i, j)) = s.pixel {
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

/// Adds one channel: its name and how to read it from a sample.
type AddChannel<'a> = dyn FnMut(String, &dyn Fn(&Sample) -> f32) + 'a;

/// EXR channels of the grid: each int/float output as `name`, each triple
/// output (of any triple type) as `name.R/G/B`, and `Ci.sigma_a.*`, `Ci.sigma_s.*`, `Ci.emission.*`, plus
/// `Ci.lobeK.sigma_s.*` and `Ci.lobeK.g` for every lobe any pixel uses.
/// Arrays, strings, matrices and closure outputs have no channel. Samples
/// are in row-major pixel order (row 0 at the top).
fn grid_channels(samples: &[Sample]) -> Vec<(String, Vec<f32>)> {
    let mut chans: Vec<(String, Vec<f32>)> = Vec::new();
    let n = samples.len();
    let mut add = |name: String, get: &dyn Fn(&Sample) -> f32| {
        chans.push((name, samples.iter().map(get).collect()));
    };
    if let Some(first) = samples.first() {
        for (k, (name, v)) in first.outputs.iter().enumerate() {
            match v {
                OutValue::Int(_) | OutValue::Float(_) => {
                    add(name.clone(), &|s: &Sample| match s.outputs[k].1 {
                        OutValue::Int(i) => i as f32,
                        OutValue::Float(f) => f,
                        _ => 0.0,
                    })
                }
                OutValue::Triple(_) => {
                    for (c, suffix) in ["R", "G", "B"].iter().enumerate() {
                        add(format!("{name}.{suffix}"), &|s: &Sample| match &s.outputs[k].1 {
                            OutValue::Triple(t) => t[c],
                            _ => 0.0,
                        });
                    }
                }
                _ => {}
            }
        }
    }
    let triple = |add: &mut AddChannel, base: &str, get: &dyn Fn(&Sample) -> [f32; 3]| {
        for (c, suffix) in ["R", "G", "B"].iter().enumerate() {
            add(format!("{base}.{suffix}"), &|s: &Sample| get(s)[c]);
        }
    };
    triple(&mut add, "Ci.sigma_a", &|s| s.ci.sigma_a);
    triple(&mut add, "Ci.sigma_s", &|s| s.ci.sigma_s());
    triple(&mut add, "Ci.emission", &|s| s.ci.emission);
    let max_lobes = samples.iter().map(|s| lobes(&s.ci).len()).max().unwrap_or(0);
    for l in 0..max_lobes {
        triple(&mut add, &format!("Ci.lobe{l}.sigma_s"), &|s| {
            lobes(&s.ci).get(l).map_or([0.0; 3], |x| x.sigma_s)
        });
        add(format!("Ci.lobe{l}.g"), &|s: &Sample| lobes(&s.ci).get(l).map_or(0.0, |x| x.g));
    }
    debug_assert!(chans.iter().all(|(_, v)| v.len() == n));
    chans
}

/// Writes the grid as a single-layer EXR (32-bit float channels, ZIP
/// compression), through a temporary file in the same folder renamed into
/// place, so a reader never sees a half-written image.
fn write_exr(path: &Path, w: usize, h: usize, samples: &[Sample]) -> Result<(), String> {
    use exr::prelude::*;
    let mut channels: Vec<AnyChannel<FlatSamples>> = grid_channels(samples)
        .into_iter()
        .map(|(name, data)| AnyChannel::new(name.as_str(), FlatSamples::F32(data)))
        .collect();
    channels.sort_by(|a, b| a.name.cmp(&b.name));
    let layer = Layer::new(
        (w, h),
        LayerAttributes::named("nimbus shade"),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    let image = Image::from_layer(layer);
    let file_name = path.file_name().ok_or("the output path has no file name")?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    if let Err(e) = image.write().to_file(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(format!("writing EXR: {e}"));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("moving {} into place: {e}", tmp.display())
    })
}
