//! The OSL-compatibility cases of issue 17 (`lang/tests/osl_compat/*.osl`,
//! whose IR dumps are golden in `lang/tests/osl_compat.rs`) through the
//! reference interpreter and the JIT at both opt levels
//! (`common::Both`): outputs and `Ci` agree bit for bit at a grid of
//! points, times and parameter values.

use crate::common;

use nimbus_jit::ShaderGlobals;
use nimbus_lang::ir::{Literal, Module};
use nimbus_lang::parser::{FrontEndOptions, parse_str};

fn cases_dir() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../lang/tests/osl_compat")
}

/// As `nimbus check` sees a file: the library on the include path and
/// `stdosl.h` included implicitly.
fn front_end(name: &str, text: &str) -> Module {
    let mut sm = nimbus_lang::span::SourceMap::default();
    let opts = FrontEndOptions {
        include_paths: vec![common::lib_dir()],
        implicit_includes: vec!["stdosl.h".into()],
        ..FrontEndOptions::default()
    };
    let (unit, diags) = parse_str(&mut sm, name, text, &opts);
    let unit = unit.unwrap_or_else(|| panic!("{name}: parse failed: {diags:?}"));
    let (module, diags) = nimbus_lang::check::check(&unit);
    module.unwrap_or_else(|| panic!("{name}: check failed: {diags:?}"))
}

/// Points, times, ray differentials (none, or a footprint that grows
/// with the point) and ray types (none, camera, shadow, volume scatter).
fn grid() -> Vec<ShaderGlobals> {
    let mut out = Vec::new();
    let mut k = 0usize;
    for &x in &[-2.75f32, -0.6, 0.0, 0.3, 1.5, 4.125] {
        for &y in &[-0.5f32, 0.0, 0.7, 2.0] {
            for &z in &[-1.25f32, 0.0, 0.45] {
                for &t in &[0.0f32, 0.5] {
                    k += 1;
                    let w = if k.is_multiple_of(3) { 0.0 } else { 0.01 * (1.0 + x.abs() + z.abs()) };
                    out.push(ShaderGlobals {
                        P: [x, y, z],
                        time: t,
                        dPdx: [w, 0.1 * w, 0.0],
                        dPdy: [-0.2 * w, w, 0.3 * w],
                        dPdz: [0.0, 0.5 * w, w],
                        raytype: [0, 1, 2, 256 | 1024][k % 4],
                        ..ShaderGlobals::default()
                    });
                }
            }
        }
    }
    out
}

/// The defaults, then each float/int input parameter scaled: so code that
/// depends on an input (written, compared, passed on) is exercised away
/// from its default too.
fn param_sets(m: &Module) -> Vec<Vec<Option<Literal>>> {
    let f = &m.functions[m.shader.expect("a shader")];
    let mut sets = vec![vec![None; f.arguments.len()]];
    for scale in [-1.5f32, 3.0] {
        let set = f
            .arguments
            .iter()
            .map(|a| match (&a.default_value, a.is_output) {
                (Some(Literal::Float(x)), false) => Some(Literal::Float(x * scale + 0.25)),
                (Some(Literal::Int(i)), false) => Some(Literal::Int(i + scale as i32)),
                _ => None,
            })
            .collect();
        sets.push(set);
    }
    sets
}

#[test]
fn every_osl_compat_case_agrees() {
    let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(cases_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "osl"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no cases in {}", cases_dir().display());
    for p in &paths {
        let name = p.file_name().unwrap().to_str().unwrap();
        let m = front_end(name, &std::fs::read_to_string(p).unwrap());
        let both = common::Both::new(&m);
        let sets = param_sets(&m);
        for g in grid() {
            for params in &sets {
                both.check(&g, params, 100_000);
            }
        }
        eprintln!("{name}: agrees on {} points x {} parameter sets", grid().len(), sets.len());
    }
}
