//! Every shader of the shipped library (`shaders/lib`) runs in the
//! reference interpreter: validated IR, no interpreter error, no NaN, the
//! same result twice, at a grid of sample points. The root volume shader is
//! also checked against its analytic coefficients.

use crate::support::library::{
    compile_file, lib_dir, library_paths, literal_f32, meta, meta_f32, sample_grid,
};
use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::Literal;

#[test]
fn every_library_shader_runs_cleanly_and_deterministically() {
    for path in &library_paths() {
        let module = compile_file(path);
        for globals in sample_grid(27) {
            let p = globals.P;
            let run = || {
                interp::run_shader(&module, &ShaderInputs::defaults(), &globals, &InterpOptions::default())
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            };
            let a = run();
            assert_eq!(a, run(), "{}: not deterministic", path.display());
            assert_eq!(a.stats.nan_results, 0, "{} at {p:?}: {:?}", path.display(), a);
            assert!(!a.stats.budget_stopped, "{}", path.display());
            let errors: Vec<_> =
                a.stats.messages.iter().filter(|m| m.kind == interp::MessageKind::Error).collect();
            assert!(errors.is_empty(), "{}: {errors:?}", path.display());
        }
    }
}

#[test]
fn root_volume_gives_the_documented_coefficients() {
    let module = compile_file(&lib_dir().join("root_volume.osl"));
    let inputs = ShaderInputs::defaults()
        .with(&module, "density", Value::Float(2.0))
        .unwrap()
        .with(&module, "emission", Value::Triple([0.5, 1.0, 0.0]))
        .unwrap()
        .with(&module, "emission_scale", Value::Float(4.0))
        .unwrap()
        .with(&module, "anisotropy", Value::Float(1.5))
        .unwrap();
    let r =
        interp::run_shader(&module, &inputs, &ShaderGlobals::default(), &InterpOptions::default()).unwrap();
    // sigma_s = 0.8 * 2, sigma_a = 0.1 * 2, Le = emission * 4, g clamped to 0.99.
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
    assert!(close(r.ci.sigma_s(), [1.6; 3]), "{:?}", r.ci);
    assert!(close(r.ci.sigma_a, [0.2; 3]), "{:?}", r.ci);
    assert_eq!(r.ci.emission, [2.0, 4.0, 0.0]);
    assert_eq!(r.ci.lobe_count, 1);
    assert!((r.ci.lobes[0].g - 0.99).abs() < 1e-6);
    let Some(Value::Triple(st)) = r.output("sigma_t_out") else { panic!("{r:?}") };
    assert!(close(*st, [1.8; 3]));
}

/// Every library shader documents itself: a non-empty `help` on the shader
/// and on every parameter; `min <= max` where both are given; and a
/// constant numeric default within the declared range.
#[test]
fn every_library_shader_and_parameter_has_help_and_a_consistent_range() {
    for path in library_paths() {
        let module = compile_file(&path);
        let f = &module.functions[module.shader.unwrap()];
        let name = path.display();
        let help = |m: &[nimbus_lang_front::ir::Metadata]| matches!(meta(m, "help"), Some(Literal::String(s)) if !s.trim().is_empty());
        assert!(help(&f.metadata), "{name}: the shader has no help");
        for a in &f.arguments {
            assert!(help(&a.metadata), "{name}: parameter `{}` has no help", a.name);
            let lo = meta_f32(&a.metadata, "min");
            let hi = meta_f32(&a.metadata, "max");
            if let (Some(lo), Some(hi)) = (lo, hi) {
                assert!(lo <= hi, "{name}: `{}` has min {lo} > max {hi}", a.name);
            }
            if let Some(d) = a.default_value.as_ref().and_then(literal_f32) {
                assert!(lo.is_none_or(|lo| d >= lo), "{name}: `{}` default {d} below its min", a.name);
                assert!(hi.is_none_or(|hi| d <= hi), "{name}: `{}` default {d} above its max", a.name);
            }
        }
    }
}

/// The pattern nodes' outputs stay in their documented ranges over many
/// points and times, with default parameters.
#[test]
fn pattern_node_outputs_stay_in_their_documented_ranges() {
    let ranges: &[(&str, &str, f32, f32)] = &[
        ("fbm_fog.osl", "density", 0.0, 1.0),
        ("turbulence.osl", "result", 0.0, 1.0),
        ("billow.osl", "result", 0.0, 1.0),
        ("ridged_noise.osl", "result", 0.0, 1.0),
        ("domain_warp.osl", "result", 0.0, 1.0),
        ("worley.osl", "F1", 0.0, 3f32.sqrt()),
        ("worley.osl", "F2", 0.0, 6f32.sqrt()),
        ("worley.osl", "edge", 0.0, 6f32.sqrt()),
        ("worley.osl", "cells", 0.0, 1.0),
        ("ground_fog.osl", "density", 0.0, 0.5),
        ("fog_box.osl", "density", 0.0, 1.0),
        ("fog_sphere.osl", "density", 0.0, 1.0),
    ];
    let mut modules = std::collections::HashMap::new();
    for &(file, output, lo, hi) in ranges {
        let module = modules.entry(file).or_insert_with(|| compile_file(&lib_dir().join(file)));
        let (mut min, mut max) = (f32::INFINITY, f32::NEG_INFINITY);
        for i in 0..300 {
            let p = [
                (i as f32 * 0.618).rem_euclid(6.0) - 3.0,
                (i as f32 * 0.414).rem_euclid(6.0) - 3.0,
                (i as f32 * 0.732).rem_euclid(6.0) - 3.0,
            ];
            let globals = ShaderGlobals { P: p, time: (i % 5) as f32 * 0.4, ..Default::default() };
            let r =
                interp::run_shader(module, &ShaderInputs::defaults(), &globals, &InterpOptions::default())
                    .unwrap_or_else(|e| panic!("{file}: {e}"));
            let Some(Value::Float(v)) = r.output(output) else { panic!("{file}: no float output {output}") };
            assert!((lo..=hi).contains(v), "{file}: {output} = {v} at {p:?} outside [{lo}, {hi}]");
            min = min.min(*v);
            max = max.max(*v);
        }
        // A range test over a constant would prove nothing.
        assert!(max > min, "{file}: {output} is constant {min}");
    }
}
