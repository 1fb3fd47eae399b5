//! The optimizer on the shipped shader library (`shaders/lib`, the files
//! `nimbus_shaders::SOURCES` embeds, read from disk here because `lang`
//! cannot depend on the shaders crate):
//!
//! - differential: for every shader, `optimize` alone, and `specialize`
//!   with random instance values inside each parameter's `[[min, max]]`
//!   followed by `optimize`, evaluate (interpreter) to exactly what the
//!   original gives with those values as inputs — outputs and `Ci` bit for
//!   bit (compared through their `Debug` text, which tells -0 from 0),
//!   index clamps, budget stops and messages equal — on a grid of points;
//! - the optimized IR is valid;
//! - specializing `fbm_fog`'s octaves shrinks its IR by a stated amount;
//! - the per-shader expression and statement counts are printed (run with
//!   `--nocapture`).

use crate::support::library::{compile_file, lib_dir, library_paths, meta_f32, sample_grid};
use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, ShaderResult, Value};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::{Literal, Module};
use nimbus_lang_front::types::BaseType;

fn library() -> Vec<(String, Module)> {
    library_paths()
        .iter()
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), compile_file(p)))
        .collect()
}

/// The points every comparison runs at.
fn grid() -> Vec<ShaderGlobals> {
    sample_grid(12)
}

fn run(m: &Module, inputs: &ShaderInputs, g: &ShaderGlobals) -> ShaderResult {
    interp::run_shader(m, inputs, g, &InterpOptions::default()).unwrap_or_else(|e| panic!("run: {e}"))
}

/// Asserts two evaluations agree as the optimizer guarantees.
fn assert_same(what: &str, a: &ShaderResult, b: &ShaderResult) {
    assert_eq!(format!("{:?}", a.outputs), format!("{:?}", b.outputs), "{what}: outputs");
    assert_eq!(format!("{:?}", a.ci), format!("{:?}", b.ci), "{what}: Ci");
    assert_eq!(a.stats.index_clamps, b.stats.index_clamps, "{what}: clamps");
    assert_eq!(a.stats.budget_stopped, b.stats.budget_stopped, "{what}: budget stop");
    assert_eq!(a.stats.messages, b.stats.messages, "{what}: messages");
    assert_eq!(a.stats.nan_results, b.stats.nan_results, "{what}: NaN count");
    assert!(b.stats.loop_iterations <= a.stats.loop_iterations, "{what}: spends more budget");
}

/// A small deterministic generator (64-bit LCG, high bits).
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

/// A random value for a parameter inside its `[[min, max]]` metadata (a
/// stated range where metadata gives only one bound or none), or `None`
/// for parameters this test leaves at their default (strings, matrices,
/// closures, arrays and structs).
fn random_value(arg: &nimbus_lang_front::ir::Argument, rng: &mut Lcg) -> Option<Literal> {
    let (lo, hi) = match (meta_f32(&arg.metadata, "min"), meta_f32(&arg.metadata, "max")) {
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

fn shader_args(m: &Module) -> &[nimbus_lang_front::ir::Argument] {
    &m.functions[m.shader.unwrap()].arguments
}

fn validated(name: &str, m: &Module) {
    nimbus_lang_front::validate::validate(m)
        .unwrap_or_else(|e| panic!("{name}: invalid IR after optimization {e:#?}"));
}

#[test]
fn optimized_library_shaders_evaluate_like_the_originals() {
    for (name, module) in library() {
        let mut opt = module.clone();
        let stats = nimbus_lang_transform::opt::optimize(&mut opt);
        validated(&name, &opt);
        assert!(!stats.input_invalid, "{name}");
        assert!(stats.expressions_after <= stats.expressions_before, "{name}: {stats:?}");
        println!(
            "{name:20} defaults:    expressions {:4} -> {:4}, statements {:4} -> {:4}",
            stats.expressions_before,
            stats.expressions_after,
            stats.statements_before,
            stats.statements_after
        );
        for g in grid() {
            let a = run(&module, &ShaderInputs::defaults(), &g);
            let b = run(&opt, &ShaderInputs::defaults(), &g);
            assert_same(&format!("{name} at {:?}", g.P), &a, &b);
        }
    }
}

#[test]
fn specialized_library_shaders_evaluate_like_the_originals_with_inputs() {
    let mut rng = Lcg(0x5eed_0f09_7100);
    for (name, module) in library() {
        for trial in 0..4 {
            let values: Vec<(String, Literal)> = shader_args(&module)
                .iter()
                .filter_map(|a| random_value(a, &mut rng).map(|v| (a.name.clone(), v)))
                .collect();
            let mut inputs = ShaderInputs::defaults();
            for (n, v) in &values {
                inputs.set(&module, n, Value::from_literal(v)).unwrap();
            }
            let mut spec = module.clone();
            nimbus_lang_transform::opt::specialize(&mut spec, &values)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            validated(&name, &spec);
            let stats = nimbus_lang_transform::opt::optimize(&mut spec);
            validated(&name, &spec);
            if trial == 0 {
                println!(
                    "{name:20} specialized: expressions {:4} -> {:4}, statements {:4} -> {:4} ({} params fixed)",
                    stats.expressions_before,
                    stats.expressions_after,
                    stats.statements_before,
                    stats.statements_after,
                    values.len()
                );
            }
            for g in grid() {
                let a = run(&module, &inputs, &g);
                let b = run(&spec, &ShaderInputs::defaults(), &g);
                assert_same(&format!("{name} trial {trial} {values:?} at {:?}", g.P), &a, &b);
            }
        }
    }
}

#[test]
fn fixing_fbm_fog_octaves_shrinks_its_ir() {
    let module = compile_file(&lib_dir().join("fbm_fog.osl"));
    let mut plain = module.clone();
    let plain_stats = nimbus_lang_transform::opt::optimize(&mut plain);
    let mut spec = module.clone();
    let values = vec![
        ("octaves".to_string(), Literal::Int(3)),
        ("frequency".to_string(), Literal::Float(1.0)),
        ("velocity".to_string(), Literal::Triple([0.0; 3])),
        ("amplitude".to_string(), Literal::Float(1.0)),
    ];
    nimbus_lang_transform::opt::specialize(&mut spec, &values).unwrap();
    let stats = nimbus_lang_transform::opt::optimize(&mut spec);
    validated("fbm_fog", &spec);
    println!("fbm_fog: plain {plain_stats:?}\nspecialized {stats:?}");
    // Measured (fbm_fog over nimbus_noise.h): 616 expressions as checked
    // (the header's unused functions included), 116 optimized with the
    // parameters free (`nimbus_fbm` and its helper inlined, argument copies
    // forwarded, unused functions removed), 102 specialized and optimized:
    // the parameter reads fold and `* frequency` and `amplitude *` (both 1)
    // are elided. The octave loop stays a loop: its count is known, but
    // its body is a noise call, which `unroll` leaves looped. Asserted: at
    // least 20 fewer than the checked IR and 8 fewer than optimizing
    // without specialization.
    assert!(
        stats.expressions_after + 20 <= plain_stats.expressions_before,
        "specialized {} vs checked {}",
        stats.expressions_after,
        plain_stats.expressions_before
    );
    assert!(
        stats.expressions_after + 8 <= plain_stats.expressions_after,
        "specialized {} vs plain {}",
        stats.expressions_after,
        plain_stats.expressions_after
    );
    assert_eq!(stats.unrolled_loops, 0, "{stats:?}");
    assert!(stats.aliased >= 2, "{stats:?}");
    assert_eq!(stats.inlined_calls, 2, "{stats:?}");
    let inputs = ShaderInputs::defaults().with(&module, "octaves", Value::Int(3)).unwrap();
    for g in grid() {
        assert_same("fbm_fog", &run(&module, &inputs, &g), &run(&spec, &ShaderInputs::defaults(), &g));
    }
}
