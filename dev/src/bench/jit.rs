//! `nimbus-dev bench jit [--json]`: for every shader of the library (and any
//! other `(name, ir::Module)` list, e.g. linked groups), the JIT compile
//! time and the evaluation cost per sample of the JIT, the reference
//! interpreter and, where one exists, a hand-written Rust version
//! (`jit_reference.rs`).
//!
//! Every shader is first specialized as a volume compiles it: the
//! constant defaults of its parameters folded in, except the parameter
//! the bench varies per sample ([`VARYING`]).
//!
//! Method: compile time is the median of `--repeats` (at least 9)
//! compilations at `OptLevel::Speed` without the verifier. Every version
//! evaluates the same fixed set of `--points` sample points (a
//! deterministic pseudo-random cloud in [-4, 4]^3, times and `u` in
//! [0, 1]); the cost is the best of several timed passes over all points,
//! divided by the point count (best-of, because the machine is shared and
//! interference only ever adds time). Before timing, the hand-written Rust
//! outputs and `Ci` must match the JIT's within 1e-5 relative (or 1e-6
//! absolute near zero) at every point, so the comparison is of the same
//! computation. Speed ratios are time ratios: `jit/rust` = Rust ns / JIT
//! ns (1.0 = as fast as Rust), `jit/interp` = interpreter ns / JIT ns.
//! `ext ns` is the extinction-only entry (`JitOptions::extinction`,
//! compiled separately so `compile ms` stays the default compile) on the
//! same points.

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use nimbus_jit::{CompiledShader, ExecContext, Jit, JitOptions, OptLevel, ShaderGlobals};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::interp::{self, InterpOptions, NoFields, ShaderInputs, Value};
use nimbus_lang::ir;
use nimbus_lang::span::SourceMap;

use super::jit_reference::{REFERENCES, VARYING, flat_ci};

/// One row of the table.
#[derive(Clone, Debug)]
pub struct Row {
    pub name: String,
    pub compile_ms: f64,
    pub jit_ns: f64,
    /// The extinction-only entry, where the JIT built one.
    pub ext_ns: Option<f64>,
    pub interp_ns: f64,
    pub rust_ns: Option<f64>,
}

impl Row {
    fn jit_vs_rust(&self) -> Option<f64> {
        self.rust_ns.map(|r| r / self.jit_ns)
    }
    fn jit_vs_interp(&self) -> f64 {
        self.interp_ns / self.jit_ns
    }
}

pub fn run(json: bool, repeats: usize, points: usize, only: Option<&str>) -> ExitCode {
    let modules = match library_modules() {
        Ok(m) => m,
        Err(e) => {
            eprintln!("nimbus-dev bench jit: {e}");
            return ExitCode::FAILURE;
        }
    };
    let pts = sample_points(points.max(1));
    let mut rows = Vec::new();
    for (name, m) in modules.iter().filter(|(n, _)| only.is_none_or(|o| n.contains(o))) {
        match bench_one(name, m, &pts, repeats.max(9)) {
            Ok(r) => rows.push(r),
            Err(e) => {
                eprintln!("nimbus-dev bench jit: {name}: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                serde_json::json!({
                    "name": r.name,
                    "compile_ms": r.compile_ms,
                    "jit_ns": r.jit_ns,
                    "ext_ns": r.ext_ns,
                    "interp_ns": r.interp_ns,
                    "rust_ns": r.rust_ns,
                    "jit_vs_rust": r.jit_vs_rust(),
                    "jit_vs_interp": r.jit_vs_interp(),
                    "points": pts.len(),
                })
            })
            .collect();
        match serde_json::to_string_pretty(&v) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("nimbus-dev bench jit: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        print_table(&rows, pts.len());
    }
    ExitCode::SUCCESS
}

/// `--dump NAME`: the specialized IR of row `name` and what the JIT makes
/// of it (see [`Jit::compile_dump`]).
pub fn dump(name: &str) -> ExitCode {
    let modules = match library_modules() {
        Ok(m) => m,
        Err(e) => {
            eprintln!("nimbus-dev bench jit: {e}");
            return ExitCode::FAILURE;
        }
    };
    let Some((_, m)) = modules.iter().find(|(n, _)| n == name) else {
        let names: Vec<&str> = modules.iter().map(|(n, _)| n.as_str()).collect();
        eprintln!("nimbus-dev bench jit: no row `{name}` (rows: {})", names.join(", "));
        return ExitCode::FAILURE;
    };
    let m = match specialized(name, m) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("nimbus-dev bench jit: {name}: {e}");
            return ExitCode::FAILURE;
        }
    };
    println!("; specialized IR\n{}", nimbus_lang::dump::dump_module(&m));
    match Jit::compile_dump(&m, &bench_options()) {
        Ok((s, d)) => {
            println!("{d}");
            println!("; shim calls: {:?}", s.shim_calls());
            // Where compile time goes: Cranelift's passes summed over many
            // compilations (its timer has millisecond resolution), against
            // the whole of `Jit::compile` (IR lowering included).
            const N: u32 = 100;
            let _ = nimbus_jit::take_pass_timings();
            let t = Instant::now();
            for _ in 0..N {
                drop(black_box(Jit::compile(&m, &bench_options())));
            }
            let total = t.elapsed().as_secs_f64() * 1e3;
            println!("; {N} compilations: {total:.1} ms in all; Cranelift passes:");
            println!("{}", nimbus_jit::take_pass_timings());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("nimbus-dev bench jit: {name}: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The module as a volume compiles it: the constant defaults of every
/// parameter but the varying one folded in (the renderer folds instance
/// values and defaults the same way; nimbus_runtime::media::volume::bind).
fn specialized(name: &str, m: &ir::Module) -> Result<ir::Module, String> {
    let varying_name = VARYING.iter().find(|(s, _)| *s == name).map(|(_, p)| *p);
    nimbus_runtime::media::volume::bind::specialize(m, &[], |p| Some(p) == varying_name)
}

/// The options compile time is measured with.
fn bench_options() -> JitOptions {
    JitOptions { opt_level: OptLevel::Speed, verify: false, extinction: false }
}

fn print_table(rows: &[Row], points: usize) {
    println!("{points} points per pass; ratios are speed (time) ratios");
    println!(
        "{:<16} {:>10} {:>10} {:>8} {:>12} {:>10} {:>9} {:>11}",
        "shader", "compile ms", "JIT ns", "ext ns", "interp ns", "Rust ns", "JIT/Rust", "JIT/interp"
    );
    let opt = |x: Option<f64>, prec: usize| x.map_or("-".to_string(), |v| format!("{v:.prec$}"));
    for r in rows {
        println!(
            "{:<16} {:>10.3} {:>10.1} {:>8} {:>12.0} {:>10} {:>9} {:>10.1}x",
            r.name,
            r.compile_ms,
            r.jit_ns,
            opt(r.ext_ns, 1),
            r.interp_ns,
            opt(r.rust_ns, 1),
            opt(r.jit_vs_rust(), 2),
            r.jit_vs_interp()
        );
    }
}

/// Every `.osl` file of the shader library that defines a shader, checked.
pub fn library_modules() -> Result<Vec<(String, ir::Module)>, String> {
    let opts = nimbus::compile::front_end_options(&[]);
    let mut out = Vec::new();
    for (file, text) in nimbus_shaders::SOURCES {
        let Some(stem) = file.strip_suffix(".osl") else { continue };
        let mut sm = SourceMap::new();
        let (unit, diags) = nimbus_lang::parser::parse_str(&mut sm, file, text, &opts);
        let unit = unit.ok_or_else(|| {
            format!("{file}: does not parse:\n{}", nimbus_lang::report::render(&diags, &sm, false))
        })?;
        let (m, diags) = nimbus_lang::check::check(&unit);
        let m = m.ok_or_else(|| {
            format!("{file}: does not check:\n{}", nimbus_lang::report::render(&diags, &sm, false))
        })?;
        if m.shader.is_some() {
            out.push((stem.to_string(), m));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out.extend(library_groups()?);
    Ok(out)
}

/// Every library group (`shaders/groups/`), linked and optimized, so
/// every layer runs on its instance values and defaults (what a TD's
/// procedural volume compiles to). Named `group:NAME`. No fields are
/// offered, except the one a group's [`VARYING`] entry names (`density`
/// for `group:smoke`, a simulation's grid): it binds by name and becomes
/// the group function's parameter, which the bench feeds per sample.
fn library_groups() -> Result<Vec<(String, ir::Module)>, String> {
    use nimbus_lang::group::{self, LibraryResolver, LinkOptions};
    let mut out = Vec::new();
    for (file, text) in nimbus_shaders::GROUPS {
        let stem = file.strip_suffix(".group").unwrap_or(file);
        let mut sm = SourceMap::new();
        let id = sm.add(file.to_string(), text.to_string()).map_err(|e| format!("{file}: {e}"))?;
        let (g, diags) = group::parse(&sm, id);
        let render = |diags: &[nimbus_lang::diagnostics::Diagnostic], sm: &SourceMap| {
            nimbus_lang::report::render(diags, sm, false)
        };
        let g = g.ok_or_else(|| format!("{file}: does not parse:\n{}", render(&diags, &sm)))?;
        let mut r = LibraryResolver::new(&mut sm, nimbus_shaders::groups_dir());
        let name = format!("group:{stem}");
        let fields =
            VARYING.iter().filter(|(s, _)| *s == name).map(|(_, p)| group::FieldInput::scalar(*p)).collect();
        let linked = group::link(&g, &LinkOptions { fields, optimize: true }, &mut |req| r.resolve(req));
        match linked {
            Ok(l) => out.push((name, l.module)),
            Err(diags) => return Err(format!("{file}: does not link:\n{}", render(&diags, &sm))),
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

/// The fixed sample set: a deterministic LCG, so every run and every
/// version sees the same points.
fn sample_points(n: usize) -> Vec<ShaderGlobals> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 40) as f32) / (1u64 << 24) as f32
    };
    (0..n)
        .map(|_| {
            let p = [next() * 8.0 - 4.0, next() * 8.0 - 4.0, next() * 8.0 - 4.0];
            let (time, u) = (next(), next());
            ShaderGlobals { P: p, Ps: p, time, u, ..ShaderGlobals::default() }
        })
        .collect()
}

/// Calls `f` in timed passes until about 0.3 s is spent (at least 3
/// passes); returns the best pass in ns per point.
fn time_passes(points: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    let start = Instant::now();
    let mut passes = 0;
    while passes < 3 || (start.elapsed().as_secs_f64() < 0.3 && passes < 1000) {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
        passes += 1;
    }
    best * 1e9 / points as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The parameter bound to `u` for this shader, if any: its index.
fn varying_param(name: &str, f: &ir::Function) -> Option<usize> {
    let (_, p) = VARYING.iter().find(|(s, _)| *s == name)?;
    f.arguments.iter().position(|a| a.name == *p)
}

/// A JIT evaluation harness: the buffers of one shader, reused per sample.
struct Harness<'a> {
    shader: &'a CompiledShader,
    block: Vec<u32>,
    out: Vec<u32>,
    ci: ClosureValue,
    ctx: ExecContext,
    varying: Option<(usize, u32)>,
    /// The entry `eval` calls.
    entry: nimbus_jit::ShaderFn,
}

impl<'a> Harness<'a> {
    fn new(shader: &'a CompiledShader, varying: Option<usize>) -> Harness<'a> {
        let lay = shader.layout();
        let mut block = vec![0u32; (lay.params_size as usize).div_ceil(4).max(1)];
        let varying = varying.map(|i| (i, lay.args[i].offset));
        if let Some((i, _)) = varying {
            // SAFETY: reinterpreting the u32 buffer as bytes.
            let bytes =
                unsafe { std::slice::from_raw_parts_mut(block.as_mut_ptr() as *mut u8, block.len() * 4) };
            bytes[i] = 1;
        }
        Harness {
            shader,
            block,
            out: vec![0u32; (lay.out_size as usize).div_ceil(4).max(1)],
            ci: ClosureValue::NULL,
            ctx: ExecContext::new(ExecContext::DEFAULT_LOOP_BUDGET),
            varying,
            entry: shader.function(),
        }
    }

    #[inline]
    fn eval(&mut self, g: &ShaderGlobals) {
        if let Some((_, off)) = self.varying {
            self.block[off as usize / 4] = g.u.to_bits();
        }
        // SAFETY: the buffers have the layout's sizes, are 4-byte aligned
        // and live across the call; `ctx` is exclusive to this harness.
        unsafe {
            (self.entry)(
                g,
                self.block.as_ptr() as *const u8,
                self.out.as_mut_ptr() as *mut u8,
                &mut self.ci,
                &mut self.ctx,
            )
        }
    }

    /// The outputs (floats, in order) and `Ci` of the last evaluation.
    fn flat(&self, out: &mut Vec<f32>) {
        let lay = self.shader.layout();
        for a in lay.args.iter().filter(|a| a.is_output) {
            let o = a.out_offset.unwrap_or(0) as usize / 4;
            for k in 0..a.size as usize / 4 {
                out.push(f32::from_bits(self.out[o + k]));
            }
        }
        flat_ci(&self.ci, out);
    }
}

fn close(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a - b).abs() <= 1e-6_f32.max(1e-5 * a.abs().max(b.abs()))
}

fn bench_one(name: &str, m: &ir::Module, pts: &[ShaderGlobals], repeats: usize) -> Result<Row, String> {
    let m = &specialized(name, m)?;
    let opts = bench_options();
    let mut times = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        let s = Jit::compile(m, &opts).map_err(|e| e.to_string())?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        drop(black_box(s));
    }
    let compile_ms = median(times);
    let shader = Jit::compile(m, &opts).map_err(|e| e.to_string())?;
    let f = m.shader.map(|h| &m.functions[h]).ok_or("no shader")?;
    let varying = varying_param(name, f);
    let mut h = Harness::new(&shader, varying);

    // The hand-written version must compute what the JIT computes.
    let reference = REFERENCES.iter().find(|r| r.shader == name);
    if let Some(r) = reference {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (i, g) in pts.iter().enumerate() {
            a.clear();
            b.clear();
            h.eval(g);
            h.flat(&mut a);
            (r.eval)(g, &mut b);
            if a.len() != b.len() || a.iter().zip(&b).any(|(x, y)| !close(*x, *y)) {
                return Err(format!(
                    "the hand-written Rust version disagrees with the JIT at point {i} {:?}: JIT {a:?}, Rust {b:?}",
                    g.P
                ));
            }
        }
    }

    let jit_ns = time_passes(pts.len(), || {
        for g in pts {
            h.eval(black_box(g));
        }
        black_box(&h.out);
    });
    let ext_shader =
        Jit::compile(m, &JitOptions { extinction: true, ..opts.clone() }).map_err(|e| e.to_string())?;
    let ext_ns = ext_shader.extinction_function().map(|f| {
        let mut eh = Harness::new(&ext_shader, varying);
        eh.entry = f;
        time_passes(pts.len(), || {
            for g in pts {
                eh.eval(black_box(g));
            }
            black_box(&eh.ci);
        })
    });
    let rust_ns = reference.map(|r| {
        let mut buf = Vec::with_capacity(64);
        time_passes(pts.len(), || {
            for g in pts {
                buf.clear();
                (r.eval)(black_box(g), &mut buf);
                black_box(&buf);
            }
        })
    });
    let iopts = InterpOptions { loop_budget: interp::DEFAULT_LOOP_BUDGET, lookup: &NoFields };
    let mut inputs = ShaderInputs::defaults();
    let mut err = None;
    let interp_ns = time_passes(pts.len(), || {
        for g in pts {
            if let Some(i) = varying {
                if inputs.params.len() <= i {
                    inputs.params.resize(i + 1, None);
                }
                inputs.params[i] = Some(Value::Float(g.u));
            }
            match interp::run_shader(m, &inputs, black_box(g), &iopts) {
                Ok(r) => {
                    black_box(r);
                }
                Err(e) => err = Some(e.to_string()),
            }
        }
    });
    if let Some(e) = err {
        return Err(format!("interpreter: {e}"));
    }
    Ok(Row { name: name.to_string(), compile_ms, jit_ns, ext_ns, interp_ns, rust_ns })
}
