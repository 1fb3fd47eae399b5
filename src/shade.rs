//! Evaluating a shader or a shader group at points: what `nimbus shade`
//! (OSL's testshade) does, shared by the CLI and the Python package.
//!
//! A [`Shader`] is a checked module ready to run: its fixed parameter
//! values (one per argument of the entry function, `None` for a default)
//! and, for a group, the fields bound by name to its unconnected
//! parameters (field `k` is argument `k` of the linked group function).
//! [`evaluate`] runs it at each point with the JIT or the reference
//! interpreter. Each evaluation is independent and gets these globals (the
//! rest are [`ShaderGlobals::default`]): `P` = the point, `Ps` = the point
//! (the ray origin is unknown, so the sample itself), `I` = (0, 0, -1),
//! `time` = the time given, `dtime` = 0, `N` = `Ng` = 0 (volumes have no
//! surface). A bound field is sampled at `P` in world space through its
//! mapping at that time, trilinearly.
//!
//! Parameter values are text, parsed by the parameter's type exactly as
//! `--param NAME=VALUE` is ([`parse_params`]; groups: [`group_value`]), so
//! the Python package and the CLI give a value one meaning.
//!
//! Invariants: nothing here prints; [`evaluate`] returns one [`Sample`]
//! per point, in order, or the first failure with the run-time messages
//! logged before it.

use std::path::Path;
use std::sync::Arc;

use nimbus_jit::{Jit, JitError, JitOptions};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::diagnostics::Diagnostic;
use nimbus_lang::globals::ShaderGlobals;
use nimbus_lang::group::{FieldInput, LibraryResolver, ParamValue, ShaderRequest};
use nimbus_lang::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang::ir::{self, Literal};
use nimbus_lang::parser::FrontEndOptions;
use nimbus_lang::span::SourceMap;
use nimbus_lang::types::{BaseType, Type};
use nimbus_runtime::field::{Field, Interp};
use nimbus_runtime::io::VolumeFile;
use serde_json::json;

use crate::compile::{self, Compiled};

/// A value printed for one output, independent of the engine.
#[derive(Clone, Debug, PartialEq)]
pub enum OutValue {
    Int(i32),
    Float(f32),
    Triple([f32; 3]),
    Matrix([f32; 16]),
    Str(String),
    Closure(Box<ClosureValue>),
    List(Vec<OutValue>),
}

impl OutValue {
    pub fn from_value(v: &Value) -> OutValue {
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

    pub fn from_literal(v: &Literal) -> OutValue {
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

    pub fn to_json(&self) -> serde_json::Value {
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

    pub fn to_text(&self) -> String {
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

pub fn triple_text(t: &[f32; 3]) -> String {
    format!("{} {} {}", t[0], t[1], t[2])
}

pub fn lobes(c: &ClosureValue) -> &[nimbus_lang::closure::Lobe] {
    let n = (c.lobe_count as usize).min(c.lobes.len());
    &c.lobes[..n]
}

pub fn closure_json(c: &ClosureValue) -> serde_json::Value {
    json!({
        "sigma_a": c.sigma_a,
        "sigma_s": c.sigma_s(),
        "lobes": lobes(c).iter().map(lobe_json).collect::<Vec<_>>(),
        "emission": c.emission,
    })
}

/// A lobe's JSON: `sigma_s` and `g`, plus `phase` and `param` for a
/// phase function other than HG (see `nimbus_lang::closure`).
pub fn lobe_json(l: &nimbus_lang::closure::Lobe) -> serde_json::Value {
    match phase_name(l) {
        None => json!({"sigma_s": l.sigma_s, "g": l.g}),
        Some(p) => json!({"sigma_s": l.sigma_s, "phase": p, "g": l.g, "param": l.param}),
    }
}

/// The closure name of a lobe's phase function, `None` for HG.
pub fn phase_name(l: &nimbus_lang::closure::Lobe) -> Option<&'static str> {
    use nimbus_lang::closure::phase;
    match l.kind {
        phase::HG => None,
        phase::RAYLEIGH => Some("rayleigh"),
        phase::DRAINE => Some("draine"),
        phase::FOURNIER_FORAND => Some("fournier_forand"),
        _ => Some("unknown"),
    }
}

pub fn lobe_text(l: &nimbus_lang::closure::Lobe) -> String {
    let s = triple_text(&l.sigma_s);
    match phase_name(l) {
        None => format!("[{s} g={}]", l.g),
        Some("rayleigh") => format!("[{s} rayleigh]"),
        Some("draine") => format!("[{s} draine g={} alpha={}]", l.g, l.param),
        Some("fournier_forand") => format!("[{s} fournier_forand B={} IOR={}]", l.g, l.param),
        Some(p) => format!("[{s} {p}]"),
    }
}

pub fn closure_text(c: &ClosureValue) -> String {
    format!(
        "sigma_a={} sigma_s={} lobes={} emission={}",
        triple_text(&c.sigma_a),
        triple_text(&c.sigma_s()),
        lobes_text(c),
        triple_text(&c.emission)
    )
}

pub fn lobes_text(c: &ClosureValue) -> String {
    let l = lobes(c);
    if l.is_empty() {
        return "-".into();
    }
    l.iter().map(lobe_text).collect::<Vec<_>>().join(" ")
}

/// The result of one evaluation, engine-independent.
pub struct Sample {
    pub p: [f32; 3],
    pub outputs: Vec<(String, OutValue)>,
    pub ci: ClosureValue,
}

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Totals {
    pub index_clamps: u64,
    pub budget_stops: u64,
    pub nonfinite: u64,
}

pub fn parse_floats(s: &str) -> Result<Vec<f32>, String> {
    s.split(',')
        .map(|t| {
            let t = t.trim();
            t.parse::<f32>().map_err(|_| format!("`{t}` is not a number"))
        })
        .collect()
}

pub fn parse_point(what: &str, s: &str) -> Result<[f32; 3], String> {
    let v = parse_floats(s).map_err(|e| format!("{what} `{s}`: {e}; expected x,y,z"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        [_, _, _] => Err(format!("{what} `{s}`: coordinates must be finite")),
        _ => Err(format!("{what} `{s}`: expected three numbers x,y,z, got {}", v.len())),
    }
}

/// What a `--param` value of type `ty` must look like.
pub fn expected_form(ty: Type) -> String {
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
pub fn parse_param_value(ty: Type, text: &str) -> Option<Literal> {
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
pub fn parse_params(f: &ir::Function, params: &[String]) -> Result<Vec<Option<Literal>>, String> {
    let mut out = vec![None; f.arguments.len()];
    for p in params {
        let Some((name, text)) = p.split_once('=') else {
            return Err(format!("--param `{p}`: expected NAME=VALUE"));
        };
        let name = name.trim();
        let Some(i) = f.arguments.iter().position(|a| a.name == name) else {
            let names = f.arguments.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ");
            return Err(format!(
                "--param {name}: shader `{}` has no parameter `{name}` (its parameters: {})",
                f.name,
                if names.is_empty() { "none" } else { &names }
            ));
        };
        let ty = f.arguments[i].ty;
        let v = parse_param_value(ty, text).ok_or_else(|| {
            format!("--param {name}: cannot parse `{text}`; expected {}", expected_form(ty))
        })?;
        out[i] = Some(v);
    }
    Ok(out)
}

/// `--param LAYER.PARAM=VALUE` as an instance value: numbers (ints if all
/// are integers) or one string.
pub fn group_value(text: &str) -> ParamValue {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if let Ok(ints) = parts.iter().map(|p| p.parse::<i32>()).collect::<Result<Vec<_>, _>>() {
        return ParamValue::Ints(ints);
    }
    if let Ok(fs) = parts.iter().map(|p| p.parse::<f32>()).collect::<Result<Vec<_>, _>>() {
        return ParamValue::Floats(fs);
    }
    ParamValue::Strings(vec![text.to_string()])
}

/// The message for fields offered to a plain shader.
pub const FIELDS_NEED_GROUP: &str = "--field binds fields to shader-group parameters; use it with a .group file (a shader reads fields with texture3d)";

/// Parses `--param LAYER.PARAM=VALUE` arguments of a group.
pub fn parse_group_values(params: &[String]) -> Result<Vec<(String, String, ParamValue)>, String> {
    let mut values = Vec::new();
    for p in params {
        let Some((name, text)) = p.split_once('=') else {
            return Err(format!("--param `{p}`: expected LAYER.PARAM=VALUE"));
        };
        let Some((layer, param)) = name.trim().split_once('.') else {
            return Err(format!("--param `{p}`: on a group, name the layer too: LAYER.PARAM=VALUE"));
        };
        values.push((layer.to_string(), param.to_string(), group_value(text)));
    }
    Ok(values)
}

/// A field offered to a group's parameters by name.
#[derive(Clone)]
pub enum FieldSource {
    /// Field `index` of an opened volume file (loaded only if it binds).
    File(Arc<VolumeFile>, usize),
    /// A field in memory.
    Field(Arc<Field>),
}

impl FieldSource {
    fn components(&self) -> u32 {
        match self {
            FieldSource::File(vf, i) => vf.fields()[*i].components as u32,
            FieldSource::Field(f) => f.components() as u32,
        }
    }
}

/// A checked shader ready to evaluate.
pub struct Shader {
    /// Locates run-time messages (interpreter errors).
    pub sm: SourceMap,
    pub module: ir::Module,
    /// One per argument of the entry function; `None` leaves the default.
    pub params: Vec<Option<Literal>>,
    /// Field `k` feeds argument `k` (groups only).
    pub bound: Vec<Arc<Field>>,
    /// Offered fields no parameter reads (not loaded).
    pub unused_fields: Vec<String>,
}

/// Why a shader could not be made ready.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LoadError {
    /// A bad value from the caller (the CLI exits 2).
    Usage(String),
    /// Errors among the diagnostics given to the reporter.
    Diagnostics,
    /// Any other failure: the message as printed.
    Failed(String),
}

/// Receives every diagnostic of a compile (warnings too), with their
/// source map, before the compile's result is used.
pub type Report<'a> = dyn FnMut(&SourceMap, &[Diagnostic]) + 'a;

fn entry(m: &ir::Module) -> Option<&ir::Function> {
    m.shader.filter(|h| h.index() < m.functions.len()).map(|h| &m.functions[h])
}

/// The message for a unit without a shader function.
fn no_shader(file: &str) -> String {
    format!("{file}: no shader to evaluate (declare a `volume`, `shader` or other shader function)")
}

fn shader_from(
    c: Compiled<ir::Module>,
    file: &str,
    params: &[String],
    report: &mut Report,
) -> Result<Shader, LoadError> {
    report(&c.sm, &c.diagnostics);
    let Some(module) = c.result else { return Err(LoadError::Diagnostics) };
    let Some(f) = entry(&module) else { return Err(LoadError::Failed(no_shader(file))) };
    let params = parse_params(f, params).map_err(LoadError::Usage)?;
    Ok(Shader { sm: c.sm, module, params, bound: Vec::new(), unused_fields: Vec::new() })
}

/// Compiles a `.osl` file and parses `--param NAME=VALUE` values.
pub fn load_shader(
    file: &Path,
    opts: &FrontEndOptions,
    params: &[String],
    report: &mut Report,
) -> Result<Shader, LoadError> {
    shader_from(compile::compile_file(file, opts), &file.display().to_string(), params, report)
}

/// [`load_shader`] on source text named `name`.
pub fn load_source(
    name: &str,
    text: &str,
    opts: &FrontEndOptions,
    params: &[String],
    report: &mut Report,
) -> Result<Shader, LoadError> {
    shader_from(compile::compile_source(name, text, opts), name, params, report)
}

/// Links a `.group` file with instance `values` ([`parse_group_values`])
/// and the offered `fields` (name, source), then loads the fields that
/// bind.
pub fn load_group(
    file: &Path,
    opts: &FrontEndOptions,
    values: &[(String, String, ParamValue)],
    fields: &[(String, FieldSource)],
    report: &mut Report,
) -> Result<Shader, LoadError> {
    let offered: Vec<FieldInput> =
        fields.iter().map(|(n, s)| FieldInput { name: n.clone(), components: s.components() }).collect();
    let c =
        compile::compile_group(file, opts, values, &offered).map_err(|e| LoadError::Failed(e.to_string()))?;
    report(&c.sm, &c.diagnostics);
    let Some(linked) = c.result else { return Err(LoadError::Diagnostics) };
    let mut bound = Vec::new();
    for name in &linked.field_params {
        let k = offered.iter().position(|f| &f.name == name).expect("bound fields were offered");
        match &fields[k].1 {
            FieldSource::File(vf, i) => match vf.load_index(*i) {
                Ok(f) => bound.push(f),
                Err(e) => return Err(LoadError::Failed(format!("error: --field {name}: {e}"))),
            },
            FieldSource::Field(f) => bound.push(f.clone()),
        }
    }
    let unused_fields =
        offered.iter().filter(|f| !linked.field_params.contains(&f.name)).map(|f| f.name.clone()).collect();
    let n = entry(&linked.module).map_or(0, |f| f.arguments.len());
    Ok(Shader { sm: c.sm, module: linked.module, params: vec![None; n], bound, unused_fields })
}

/// What [`evaluate`] returns: a sample per point, the safety counters, and
/// the shaders' `printf`/`warning`/`error` lines (interpreter only).
pub struct Evaluation {
    pub samples: Vec<Sample>,
    pub totals: Totals,
    pub messages: Vec<String>,
}

/// An evaluation failure: the messages logged before it, then the error
/// lines as the CLI prints them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvalError {
    pub messages: Vec<String>,
    pub lines: Vec<String>,
}

fn globals_at(p: [f32; 3], time: f32) -> ShaderGlobals {
    ShaderGlobals { P: p, Ps: p, time, ..ShaderGlobals::default() }
}

/// Runs `shader` at every point (JIT, or the interpreter with `interp`).
/// `file` names the shader in error lines.
pub fn evaluate(
    shader: &Shader,
    file: &str,
    points: &[[f32; 3]],
    time: f32,
    interp: bool,
) -> Result<Evaluation, EvalError> {
    let Shader { sm, module, params, bound, .. } = shader;
    // The parameters of one point: the fixed ones plus the bound fields
    // sampled at the point (field k is argument k of a group function).
    let params_at = |p: [f32; 3]| -> Vec<Option<Literal>> {
        let mut out = params.clone();
        for (k, f) in bound.iter().enumerate() {
            let v = f.sample_world(
                glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                time as f64,
                Interp::Linear,
            );
            out[k] = Some(if f.components() == 1 { Literal::Float(v[0]) } else { Literal::Triple(v) });
        }
        out
    };
    let mut totals = Totals::default();
    let mut messages = Vec::new();
    let mut samples = Vec::with_capacity(points.len());
    let fail = |messages: Vec<String>, lines: Vec<String>| Err(EvalError { messages, lines });
    if interp {
        let iopts = InterpOptions::default();
        for &p in points {
            let mut inputs = ShaderInputs::defaults();
            inputs.params = params_at(p).iter().map(|p| p.as_ref().map(Value::from_literal)).collect();
            match interp::run_shader(module, &inputs, &globals_at(p, time), &iopts) {
                Ok(r) => {
                    totals.index_clamps += r.stats.index_clamps;
                    totals.budget_stops += u64::from(r.stats.budget_stopped);
                    totals.nonfinite += r.stats.nan_results;
                    for m in &r.stats.messages {
                        messages.push(format!("{}: {:?}: {}", m.shader, m.kind, m.text.trim_end()));
                    }
                    if r.stats.messages_dropped > 0 {
                        messages.push(format!("({} more messages dropped)", r.stats.messages_dropped));
                    }
                    samples.push(Sample {
                        p,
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
                        None => file.to_string(),
                    };
                    let line = format!("{place}: evaluation failed at P = ({}): {e}", triple_text(&p));
                    return fail(messages, vec![line]);
                }
            }
        }
    } else {
        let compiled = match Jit::compile(module, &JitOptions::default()) {
            Ok(c) => c,
            Err(JitError::Unsupported(m)) => {
                return fail(
                    messages,
                    vec![
                        format!("{file}: the JIT cannot compile this shader: {m}"),
                        "note: run with --interp to use the reference interpreter".into(),
                    ],
                );
            }
            Err(e) => {
                return fail(
                    messages,
                    vec![
                        format!("{file}: {e}"),
                        "note: this is a JIT bug; --interp runs the reference interpreter".into(),
                    ],
                );
            }
        };
        for &p in points {
            match compiled.run(&globals_at(p, time), &params_at(p), interp::DEFAULT_LOOP_BUDGET) {
                Ok(r) => {
                    totals.index_clamps += r.stats.index_clamps;
                    totals.budget_stops += r.stats.budget_stops;
                    totals.nonfinite += r.stats.nonfinite_results;
                    samples.push(Sample {
                        p,
                        outputs: r
                            .outputs
                            .iter()
                            .map(|(n, v)| (n.clone(), OutValue::from_literal(v)))
                            .collect(),
                        ci: r.ci,
                    });
                }
                Err(e) => return fail(messages, vec![format!("{file}: {e}")]),
            }
        }
    }
    Ok(Evaluation { samples, totals, messages })
}

/// One parameter of a shader (or of a group's layer) as tools list it.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// `name`, or `layer.name` in a group.
    pub name: String,
    pub ty: Type,
    /// The default when it is a constant expression.
    pub default: Option<Literal>,
    pub is_output: bool,
    /// `[[ type name = value ]]`, in declaration order.
    pub metadata: Vec<(String, Literal)>,
    /// Groups: fed by a connection (an instance value or field would be
    /// ignored).
    pub connected: bool,
    /// Groups: the group file's instance value.
    pub value: Option<ParamValue>,
}

fn param_infos(m: &ir::Module, prefix: &str, out: &mut Vec<ParamInfo>) {
    let Some(f) = entry(m) else { return };
    for a in &f.arguments {
        out.push(ParamInfo {
            name: format!("{prefix}{}", a.name),
            ty: a.ty,
            default: a.default_value.clone(),
            is_output: a.is_output,
            metadata: a.metadata.iter().map(|md| (md.name.clone(), md.value.clone())).collect(),
            connected: false,
            value: None,
        });
    }
}

/// The parameters of a checked shader module.
pub fn shader_params(m: &ir::Module) -> Vec<ParamInfo> {
    let mut out = Vec::new();
    param_infos(m, "", &mut out);
    out
}

/// The parameters of every layer of a `.group` file, as `layer.name`,
/// each layer's shader resolved as the linker resolves it.
pub fn group_params(file: &Path, opts: &FrontEndOptions) -> Result<Vec<ParamInfo>, String> {
    let text = std::fs::read_to_string(file).map_err(|e| format!("cannot read `{}`: {e}", file.display()))?;
    let mut sm = SourceMap::new();
    let id = sm.add(file.display().to_string(), text)?;
    let (g, _) = nimbus_lang::group::parse(&sm, id);
    let g = g.ok_or_else(|| format!("{}: the group does not parse", file.display()))?;
    let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut out = Vec::new();
    for l in &g.layers {
        let mut r = LibraryResolver::new(&mut sm, &base);
        r.options = opts.clone();
        let req = ShaderRequest { shader: &l.shader, array_lengths: &[], span: l.span };
        let m = r
            .resolve(&req)
            .map_err(|_| format!("{}: layer `{}` does not compile", file.display(), l.name))?;
        let start = out.len();
        param_infos(&m, &format!("{}.", l.name), &mut out);
        for p in &mut out[start..] {
            let param = &p.name[l.name.len() + 1..];
            p.connected = g.connections.iter().any(|c| c.dst_layer == l.name && c.dst_param == param);
            p.value = l.values.iter().find(|v| v.param == param).map(|v| v.value.clone());
        }
    }
    Ok(out)
}

/// The plane of a grid of points, named by its two axes (A, B): xy = (X,
/// Y), xz = (X, Z), yz = (Y, Z).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Plane {
    Xy,
    Xz,
    Yz,
}

impl Plane {
    /// `xy`, `xz` or `yz`.
    pub fn parse(s: &str) -> Option<Plane> {
        match s {
            "xy" => Some(Plane::Xy),
            "xz" => Some(Plane::Xz),
            "yz" => Some(Plane::Yz),
            _ => None,
        }
    }

    /// The indices of the axes A and B.
    fn axes(self) -> (usize, usize) {
        match self {
            Plane::Xy => (0, 1),
            Plane::Xz => (0, 2),
            Plane::Yz => (1, 2),
        }
    }
}

/// The points of a `w` x `h` grid over a square of side `size` on `plane`
/// with its corner (the minimum of both axes) at `origin`, in row-major
/// pixel order. Pixel (i, j), i in 0..w left to right and j in 0..h top to
/// bottom, is the centre of its cell,
/// `origin + ((i + 0.5) / w) * size * A + (1 - (j + 0.5) / h) * size * B`:
/// rows go down the image and up the second axis, so the image looks like
/// the plane seen from its positive normal side.
pub fn grid_points(w: u64, h: u64, plane: Plane, origin: [f32; 3], size: f32) -> Vec<[f32; 3]> {
    let (a, b) = plane.axes();
    let mut pts = Vec::with_capacity((w * h) as usize);
    for j in 0..h {
        for i in 0..w {
            let mut p = origin;
            p[a] += ((i as f64 + 0.5) / w as f64 * size as f64) as f32;
            p[b] += ((1.0 - (j as f64 + 0.5) / h as f64) * size as f64) as f32;
            pts.push(p);
        }
    }
    pts
}

/// Adds one channel: its name and how to read it from a sample.
type AddChannel<'a> = dyn FnMut(String, &dyn Fn(&Sample) -> f32) + 'a;

/// EXR channels of the grid: each int/float output as `name`, each triple
/// output (of any triple type) as `name.R/G/B`, and `Ci.sigma_a.*`, `Ci.sigma_s.*`, `Ci.emission.*`, plus
/// `Ci.lobeK.sigma_s.*` and `Ci.lobeK.g` for every lobe any pixel uses.
/// Arrays, strings, matrices and closure outputs have no channel. Samples
/// are in row-major pixel order (row 0 at the top).
pub fn grid_channels(samples: &[Sample]) -> Vec<(String, Vec<f32>)> {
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

/// Writes a grid's samples ([`grid_points`] order) as a single-layer EXR
/// of [`grid_channels`] (32-bit float channels, ZIP compression), through
/// a temporary file in the same folder renamed into place, so a reader
/// never sees a half-written image.
pub fn write_grid_exr(path: &Path, w: usize, h: usize, samples: &[Sample]) -> Result<(), String> {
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
