//! The extinction-only entry (`JitOptions::extinction`): over the library
//! shaders and groups at many points, and on edge weights, its `Ci`'s
//! sigma_a and summed lobe sigma_s are bit-identical to the full entry's and
//! to the interpreter's, and it leaves `out` untouched.

use crate::common::*;
use nimbus_jit::{CompiledShader, ExecContext, Jit, JitOptions, OptLevel, ShaderFn, ShaderGlobals};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::interp::{InterpOptions, NoFields, ShaderInputs, run_shader};
use nimbus_lang::ir::{Literal, Module};

fn compile_ext(m: &Module, level: OptLevel) -> CompiledShader {
    Jit::compile(m, &JitOptions { opt_level: level, verify: true, extinction: true }).unwrap()
}

/// Runs `f` of `s` with `params`; returns `Ci` and the outputs' words.
fn call(
    s: &CompiledShader,
    f: ShaderFn,
    g: &ShaderGlobals,
    params: &[Option<Literal>],
) -> (ClosureValue, Vec<u32>) {
    let lay = s.layout();
    let mut block = vec![0u32; (lay.params_size as usize).div_ceil(4).max(1)];
    // SAFETY: reinterpreting the u32 buffer as bytes.
    let bytes = unsafe { std::slice::from_raw_parts_mut(block.as_mut_ptr() as *mut u8, block.len() * 4) };
    for (i, (a, p)) in lay.args.iter().zip(params).enumerate() {
        if let Some(v) = p {
            let mut enc = Vec::new();
            s.encode(a.ty, v, &mut enc).unwrap();
            bytes[a.offset as usize..][..enc.len()].copy_from_slice(&enc);
            bytes[i] = 1;
        }
    }
    let mut out = vec![0xdead_beefu32; (lay.out_size as usize).div_ceil(4).max(1)];
    let mut ci = ClosureValue::NULL;
    let mut ctx = ExecContext::new(10_000);
    // SAFETY: buffers of the layout's sizes, 4-byte aligned, live across
    // the call.
    unsafe { f(g, block.as_ptr() as *const u8, out.as_mut_ptr() as *mut u8, &mut ci, &mut ctx) };
    (ci, out)
}

fn extinction_bits(c: &ClosureValue) -> Vec<u32> {
    c.sigma_a.iter().chain(&c.sigma_s()).map(|x| fbits(*x)).collect()
}

fn agree(name: &str, m: &Module, points: &[ShaderGlobals], params: &[Vec<Option<Literal>>]) {
    for level in LEVELS {
        let s = compile_ext(m, level);
        let ext = s.extinction_function().unwrap_or_else(|| panic!("{name}: no extinction entry"));
        for p in params {
            for g in points {
                let (full, _) = call(&s, s.function(), g, p);
                let (part, out) = call(&s, ext, g, p);
                assert_eq!(extinction_bits(&part), extinction_bits(&full), "{name} at {:?} {p:?}", g.P);
                assert!(out.iter().all(|w| *w == 0xdead_beef), "{name}: the extinction entry wrote out");
                let inputs = ShaderInputs { params: p.iter().map(|v| v.as_ref().map(to_value)).collect() };
                let opts = InterpOptions { loop_budget: 10_000, lookup: &NoFields };
                let r = run_shader(m, &inputs, g, &opts).unwrap();
                assert_eq!(extinction_bits(&part), extinction_bits(&r.ci), "{name}: interpreter");
            }
        }
    }
}

fn points(n: usize) -> Vec<ShaderGlobals> {
    (0..n)
        .map(|k| {
            let t = k as f32 * 0.731;
            ShaderGlobals {
                P: [t.sin() * 3.5, (t * 1.3).cos() * 2.5, t % 4.0 - 2.0],
                time: (k % 4) as f32 * 0.25,
                u: (k % 7) as f32 / 6.0,
                ..ShaderGlobals::default()
            }
        })
        .collect()
}

#[test]
fn library_extinction_entries_match_the_full_entries() {
    let mut all = library_modules();
    all.extend(library_groups());
    for (name, m) in &all {
        let n = m.shader.map(|h| m.functions[h].arguments.len()).unwrap_or(0);
        agree(name, m, &points(60), &[vec![None; n]]);
    }
}

/// Non-finite and negative emission weights reach sigma_a through `0 * w`;
/// two lobes keep their `g` (merges change the sums' rounding); outputs
/// read after they are written still feed `Ci`.
#[test]
fn edge_weights_lobes_and_outputs() {
    let params = "float a = 0, float b = 0, color w = 1";
    for body in [
        "Ci = henyey_greenstein(a) * w + absorption() * b + emission() * (w * b);",
        "Ci = absorption() * w + emission() * b + diffuse(N) * a;",
        "Ci = (henyey_greenstein(a) * w + henyey_greenstein(b) * 2) * w + absorption();",
        "o = w * a; Ci = absorption() * o + emission() * w;",
        "for (int i = 0; i < 3; i++) Ci += henyey_greenstein(a + 0.1 * i) * w;",
        "Ci = draine(a, b) * w + absorption() * b + transparent();",
        "Ci = fournier_forand(a, b) * w + rayleigh() * b;",
        "Ci = medium_vdf(w, a, color(b, 0.5, 1), a, 1.33, 0) * b;",
    ] {
        let text = format!("#include \"stdosl.h\"\nvolume t({params}, output color o = 0) {{\n{body}\n}}\n");
        let m = front_end("t.osl", &text);
        let mut sets = Vec::new();
        for &x in &[0.5f32, -0.0, 0.0, -2.0, f32::INFINITY, f32::NAN] {
            for &y in &[0.3f32, -0.0, f32::NAN] {
                sets.push(vec![
                    Some(Literal::Float(y)),
                    Some(Literal::Float(x)),
                    Some(Literal::Triple([x, 1.0, -x])),
                ]);
            }
        }
        agree(body, &m, &points(3), &sets);
    }
}

/// The transform does what its docs say on the root shader: no emission
/// primitive, no store to the output, `g` gone (one lobe).
#[test]
fn root_volume_transform_drops_emission_g_and_outputs() {
    use nimbus_lang::ir::{ClosureKind, Expression, Statement};
    let (_, m) = library_modules().into_iter().find(|(n, _)| n == "root_volume.osl").unwrap();
    let t = nimbus_jit::extinction::transform(&m).expect("transforms");
    let f = &t.functions[t.shader.unwrap()];
    let kinds: Vec<ClosureKind> = f
        .expressions
        .iter()
        .filter_map(|(_, e)| match e {
            Expression::Closure { kind, .. } => Some(*kind),
            _ => None,
        })
        .collect();
    assert_eq!(kinds, vec![ClosureKind::Isotropic, ClosureKind::Absorption]);
    fn stores_to_args(f: &nimbus_lang::ir::Function, b: &nimbus_lang::ir::Block) -> usize {
        b.stmts
            .iter()
            .map(|s| match s {
                Statement::Store { pointer, .. } => {
                    matches!(f.expressions[*pointer], Expression::Argument(_)) as usize
                }
                Statement::Block(b) => stores_to_args(f, b),
                Statement::If { accept, reject, .. } => stores_to_args(f, accept) + stores_to_args(f, reject),
                _ => 0,
            })
            .sum()
    }
    assert_eq!(stores_to_args(f, &f.body), 0, "the body still writes an output");
}

/// What the second entry costs to compile (printed, not asserted: the
/// machine is shared).
#[test]
fn extinction_compile_cost() {
    let mut all = library_modules();
    all.extend(library_groups());
    for (name, m) in &all {
        let time = |ext: bool| {
            let t = std::time::Instant::now();
            for _ in 0..5 {
                Jit::compile(m, &JitOptions { opt_level: OptLevel::Speed, verify: false, extinction: ext })
                    .unwrap();
            }
            t.elapsed().as_secs_f64() * 1e3 / 5.0
        };
        let (a, b) = (time(false), time(true));
        eprintln!("{name}: {a:.2} ms, with the extinction entry {b:.2} ms ({:.2}x)", b / a);
    }
}
