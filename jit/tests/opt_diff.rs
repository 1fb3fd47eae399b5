//! The optimizer under the JIT: every library shader (`shaders/lib`),
//! specialized with random instance values inside each parameter's
//! `[[min, max]]` and optimized by `nimbus_lang::opt`, compiled at both
//! Cranelift levels, gives bit for bit (NaN payloads aside,
//! `common::fbits`) what the unspecialized shader compiled by the JIT
//! gives with those values passed as parameters, and what the interpreter
//! gives on the optimized module — outputs, `Ci`, index clamps, budget
//! stops — on a grid of points. Plus: the optimized infinite loop still
//! stops on its budget in generated code.

use crate::common::{LEVELS, compile, fbits, front_end, library_modules};
use nimbus_jit::{RunResult, ShaderGlobals};
use nimbus_lang::interp::{InterpOptions, NoFields, ShaderInputs, Value, run_shader};
use nimbus_lang::ir::{Literal, Module};
use nimbus_lang::types::BaseType;

fn grid() -> Vec<ShaderGlobals> {
    let mut out = Vec::new();
    for &x in &[-2.75f32, 0.0, 0.3, 4.125] {
        for &y in &[-0.5f32, 0.7] {
            for &t in &[0.0f32, 0.5] {
                out.push(ShaderGlobals {
                    P: [x, y, 0.45 - x],
                    I: [0.0, 0.0, 1.0],
                    time: t,
                    ..ShaderGlobals::default()
                });
            }
        }
    }
    out
}

/// 64-bit LCG, high bits: deterministic instance values.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / ((1u64 << 24) as f32)
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next()
    }
}

fn meta_f(meta: &[nimbus_lang::ir::Metadata], name: &str) -> Option<f32> {
    meta.iter().find(|m| m.name == name).and_then(|m| match m.value {
        Literal::Float(f) => Some(f),
        Literal::Int(i) => Some(i as f32),
        _ => None,
    })
}

/// A value inside the parameter's `[[min, max]]` (4 wide past a single
/// bound, [-2, 2] without metadata); `None` leaves the default (strings,
/// matrices, arrays, structs, closures).
fn random_value(arg: &nimbus_lang::ir::Argument, rng: &mut Lcg) -> Option<Literal> {
    let (lo, hi) = match (meta_f(&arg.metadata, "min"), meta_f(&arg.metadata, "max")) {
        (Some(lo), Some(hi)) => (lo, hi),
        (Some(lo), None) => (lo, lo + 4.0),
        (None, Some(hi)) => (hi - 4.0, hi),
        (None, None) => (-2.0, 2.0),
    };
    if arg.ty.is_array() {
        return None;
    }
    Some(match arg.ty.base {
        BaseType::Int => {
            let (lo, hi) = (lo.ceil() as i32, hi.floor() as i32);
            Literal::Int(lo + ((rng.next() * (hi - lo + 1) as f32) as i32).min(hi - lo))
        }
        BaseType::Float => Literal::Float(rng.range(lo, hi)),
        b if b.is_triple() => Literal::Triple([rng.range(lo, hi), rng.range(lo, hi), rng.range(lo, hi)]),
        _ => return None,
    })
}

/// Outputs and `Ci` as text with NaNs made canonical, and the counters.
fn observable(r: &RunResult) -> (String, String, u64, bool) {
    let norm = |s: String| s.replace("NaN", "nan");
    let bits: Vec<(String, Vec<u32>)> = r
        .outputs
        .iter()
        .map(|(n, l)| {
            let v = match l {
                Literal::Float(x) => vec![fbits(*x)],
                Literal::Triple(t) => t.iter().map(|x| fbits(*x)).collect(),
                Literal::Int(i) => vec![*i as u32],
                other => vec![format!("{other:?}").len() as u32],
            };
            (n.clone(), v)
        })
        .collect();
    (
        norm(format!("{:?} {bits:?}", r.outputs)),
        norm(format!("{:?}", r.ci)),
        r.stats.index_clamps,
        r.stats.budget_stops > 0,
    )
}

fn interp_observable(m: &Module, g: &ShaderGlobals, budget: u64) -> (String, String, u64, bool) {
    let opts = InterpOptions { loop_budget: budget, lookup: &NoFields };
    let r = run_shader(m, &ShaderInputs::defaults(), g, &opts).unwrap_or_else(|e| panic!("interpreter: {e}"));
    let outputs: Vec<(String, Literal)> = r
        .outputs
        .iter()
        .map(|(n, v)| {
            let l = match v {
                Value::Int(i) => Literal::Int(*i),
                Value::Float(f) => Literal::Float(*f),
                Value::Triple(t) => Literal::Triple(*t),
                other => Literal::String(format!("{other:?}")),
            };
            (n.clone(), l)
        })
        .collect();
    let fake = RunResult {
        outputs,
        ci: r.ci,
        stats: nimbus_jit::ExecContext {
            index_clamps: r.stats.index_clamps,
            budget_stops: u64::from(r.stats.budget_stopped),
            ..nimbus_jit::ExecContext::new(budget)
        },
    };
    observable(&fake)
}

#[test]
fn specialized_and_optimized_library_shaders_agree_under_the_jit() {
    let mut rng = Lcg(0x0971_5eed_0f09_7100);
    let budget = 1 << 20;
    for (name, module) in library_modules() {
        let args = module.functions[module.shader.unwrap()].arguments.clone();
        for trial in 0..2 {
            let mut params: Vec<Option<Literal>> = vec![None; args.len()];
            let mut values = Vec::new();
            for (i, a) in args.iter().enumerate() {
                if let Some(v) = random_value(a, &mut rng) {
                    params[i] = Some(v.clone());
                    values.push((a.name.clone(), v));
                }
            }
            let mut spec = module.clone();
            nimbus_lang::opt::specialize(&mut spec, &values).unwrap_or_else(|e| panic!("{name}: {e}"));
            nimbus_lang::opt::optimize(&mut spec);
            nimbus_lang::validate::validate(&spec).unwrap_or_else(|e| panic!("{name}: invalid {e:#?}"));
            let none = vec![None; args.len()];
            for level in LEVELS {
                let original = compile(&module, level);
                let optimized = compile(&spec, level);
                for g in grid() {
                    let want = observable(&original.run(&g, &params, budget).unwrap());
                    let got = observable(&optimized.run(&g, &none, budget).unwrap());
                    let what = format!("{name} trial {trial} {level:?} {values:?} at {:?}", g.P);
                    assert_eq!(want, got, "{what}: JIT original vs JIT optimized");
                    assert_eq!(interp_observable(&spec, &g, budget), got, "{what}: interpreter vs JIT");
                }
            }
        }
    }
}

#[test]
fn an_optimized_infinite_loop_stops_on_its_budget_in_generated_code() {
    let m = front_end(
        "spin.osl",
        "shader spin(output float x = 0) { while (1 > 0) { x += 1; if (0) break; } x = -1; }",
    );
    let mut opt = m.clone();
    nimbus_lang::opt::optimize(&mut opt);
    for level in LEVELS {
        let s = compile(&opt, level);
        for budget in [1u64, 50] {
            let r = s.run(&ShaderGlobals::default(), &[None], budget).unwrap();
            assert_eq!(r.stats.budget_stops, 1, "{level:?}");
            assert_eq!(r.outputs[0].1, Literal::Float(budget as f32), "{level:?}");
            assert_eq!(observable(&r), interp_observable(&m, &ShaderGlobals::default(), budget));
        }
    }
}

/// Callees with early returns (a guard, a return inside a loop, a return
/// in both branches of a mixed `if`, a void callee) and counted loops:
/// after optimization no call is left (every callee inlined), no loop is
/// left (every counted loop unrolled), and the JIT at both levels gives
/// bit for bit what the interpreter gives on the original module.
#[test]
fn callees_with_early_returns_inline_and_counted_loops_unroll() {
    let m = front_end(
        "early.osl",
        r#"
float guard(float x, float t)
{
    float d = x - t;
    if (!(d > 0.0))
        return 0.0;
    return d * 2.0;
}

float first_negative(point p, point lo)
{
    for (int a = 0; a < 3; a++) {
        float inside = p[a] - lo[a];
        if (inside < 0.0)
            return -1.0 - a;
    }
    return 1.0;
}

float mixed(float x)
{
    float y = x;
    if (x > 1.0) {
        if (x > 2.0)
            return 2.0;
        y *= 0.5;
    } else {
        if (x < -1.0)
            return -1.0;
    }
    return y;
}

void clip(output float v, float hi)
{
    if (v <= hi)
        return;
    v = hi;
}

shader early(float t = 0.25, output float a = 0, output float b = 0, output float c = 0,
             output float d = 0, output int n = 0)
{
    a = guard(u, t);
    b = first_negative(P, point(-0.5, 0.0, 0.5));
    c = mixed(P[0]) + mixed(P[1] * 3.0);
    d = P[2];
    clip(d, 0.5);
    int k;
    for (k = 1; k < 5; k += 2)
        n += k;
    n += k;
}
"#,
    );
    let mut opt = m.clone();
    let stats = nimbus_lang::opt::optimize(&mut opt);
    assert_eq!(stats.inlined_calls, 5, "{stats:?}");
    assert!(stats.unrolled_loops >= 2, "{stats:?}");
    let dump = nimbus_lang::dump::dump_module(&opt);
    assert!(!dump.contains("call @"), "a call is left:\n{dump}");
    assert!(!dump.contains("loop {"), "a loop is left:\n{dump}");
    let shaders: Vec<_> = LEVELS.iter().map(|l| compile(&opt, *l)).collect();
    for x in [-3.0f32, -0.75, -0.5, 0.0, 0.25, 0.6, 1.5, 2.5] {
        for y in [-0.4f32, 0.0, 0.5, 0.9] {
            let g = ShaderGlobals { P: [x, y, y - x], u: 0.5 * x, ..ShaderGlobals::default() };
            let want = interp_observable(&m, &g, 1000);
            for s in &shaders {
                let r = s.run(&g, &[const { None }; 6], 1000).unwrap();
                let got = observable(&r);
                assert_eq!((&got.0, &got.1, got.2), (&want.0, &want.1, want.2), "at {:?}", g.P);
            }
        }
    }
}
