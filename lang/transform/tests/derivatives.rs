//! Derivatives (issue 17, item 8): `Dx`, `Dy`, `Dz` and what is built on
//! them match finite differences of the shader itself, on a battery of
//! expressions, with `P`'s differentials seeded in the globals (as the
//! renderer does). See `nimbus_lang_transform::deriv` for what is differentiated.

use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::Module;
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::report;
use nimbus_lang_front::span::SourceMap;

fn compile(text: &str) -> Module {
    let mut sm = SourceMap::new();
    let opts = FrontEndOptions {
        include_paths: vec![std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shaders/lib")],
        implicit_includes: vec!["stdosl.h".into()],
        ..Default::default()
    };
    let (unit, diags) = parse_str(&mut sm, "t.osl", text, &opts);
    let unit = unit.unwrap_or_else(|| panic!("parse failed:\n{}", report::render(&diags, &sm, false)));
    let (module, diags) = nimbus_lang_transform::checked::check(&unit);
    assert!(diags.is_empty(), "diagnostics:\n{}\n{text}", report::render(&diags, &sm, false));
    let m = module.expect("a module");
    if let Err(e) = nimbus_lang_front::validate::validate(&m) {
        panic!("invalid IR {e:#?}\n{}", nimbus_lang_front::dump::dump_module(&m));
    }
    m
}

fn run(m: &Module, g: &ShaderGlobals, outs: &[&str]) -> Vec<Value> {
    let r = interp::run_shader(m, &ShaderInputs::defaults(), g, &InterpOptions::default())
        .unwrap_or_else(|e| panic!("interpreter error: {e}"));
    outs.iter().map(|n| r.output(n).unwrap().clone()).collect()
}

fn f(v: &Value) -> f32 {
    match v {
        Value::Float(x) => *x,
        other => panic!("{other:?}"),
    }
}

const DX: [f32; 3] = [0.8, 0.3, -0.2];
const DY: [f32; 3] = [-0.1, 0.7, 0.4];
const DZ: [f32; 3] = [0.2, -0.3, 0.9];

fn globals(p: [f32; 3]) -> ShaderGlobals {
    ShaderGlobals { P: p, dPdx: DX, dPdy: DY, dPdz: DZ, ..ShaderGlobals::default() }
}

/// The shader for float expression `e` of P (after `prelude` statements).
fn shader(prelude: &str, e: &str) -> String {
    format!(
        "float twice(float x) {{ return 2 * x; }}
        shader t(output float v = 0, output float dx = 0, output float dy = 0, output float dz = 0) {{
            {prelude}
            float e = {e};
            v = e; dx = Dx(e); dy = Dy(e); dz = Dz(e);
        }}"
    )
}

/// Central difference of the shader's value along `dir` at `p`.
fn fd(m: &Module, p: [f32; 3], dir: [f32; 3]) -> f32 {
    let h = 1e-3f32;
    let at = |s: f32| {
        let q = [p[0] + s * dir[0], p[1] + s * dir[1], p[2] + s * dir[2]];
        f(&run(m, &globals(q), &["v"])[0]) as f64
    };
    ((at(h) - at(-h)) / (2.0 * h as f64)) as f32
}

const BATTERY: &[(&str, &str)] = &[
    ("", "P[0] * P[1] + sin(P[2])"),
    ("", "cos(P[0]) * tan(0.3 * P[1]) - P[2] / (1 + P[0] * P[0])"),
    ("", "sqrt(dot(P, P)) + length(P - point(1, 2, 3)) + distance(P, point(-1, 0, 2))"),
    ("", "pow(abs(P[0]) + 1, P[1]) + exp(0.5 * P[2]) + log(P[0] + 3)"),
    ("", "atan2(P[1], P[0]) + asin(0.2 * P[2]) + acos(0.1 * P[1]) + atan(P[0])"),
    ("", "inversesqrt(P[0] * P[0] + 1) + exp2(P[1]) + log2(P[2] + 4) + log10(P[0] + 5)"),
    ("", "smoothstep(0, 2, P[0]) + linearstep(-1, 3, P[1]) + clamp(P[2] * 0.3, 0, 1)"),
    ("", "mix(P[0], P[1] * P[1], 0.3 * P[2]) + min(P[0], P[1]) + max(P[2], 0.1)"),
    ("", "fmod(P[0] * 3 + 10, 2) + hypot(P[0], P[1])"),
    ("", "noise(P * 3) + snoise(P * 1.7)"),
    ("", "noise(P, P[0]) + noise(P[1] * 2) + noise(P[0], P[2])"),
    ("", "noise(\"perlin\", P * 2) + noise(\"uperlin\", P * 0.5, 1.5)"),
    ("", "pnoise(P * 2, point(4)) + psnoise(P * 2, P[1], point(3), 5)"),
    ("", "noise(\"simplex\", P * 1.3) + noise(\"usimplex\", P[0], P[1])"),
    ("", "luminance(color(noise(P * 2)) * color(0.2, 0.7, 0.1))"),
    ("", "length(normalize(P) * P[0]) + dot(cross(P, vector(1, 2, 3)), vector(0.3, 0.1, 0.2))"),
    ("", "P[0] > 0.5 ? P[1] * P[1] : -P[2]"),
    (
        "float s = 0; float fr = 1;
      for (int i = 0; i < 4; i++) { s += noise(P * fr) / fr; fr *= 2.03; }",
        "s",
    ),
    ("float s = 0; if (P[1] > 0) s = P[0] * P[0]; else s = P[2]; s += 1;", "s * s"),
    ("vector q = P * 2; q[1] += P[0]; color c = color(P[0], 0.5, P[2]);", "q[1] * q.x + c[2] * c.r"),
    ("", "twice(P[0] * P[1])"),
    ("", "float(P[0]) * 3 + P.y"),
];

#[test]
fn derivatives_match_finite_differences() {
    let points = [[0.31f32, 0.57, 0.13], [1.37, -0.61, 2.23], [-2.71, 0.83, -1.19]];
    for (prelude, e) in BATTERY {
        let m = compile(&shader(prelude, e));
        for p in points {
            let got = run(&m, &globals(p), &["dx", "dy", "dz"]);
            for (k, dir) in [DX, DY, DZ].into_iter().enumerate() {
                let (d, want) = (f(&got[k]), fd(&m, p, dir));
                let tol = 3e-3 * want.abs().max(1.0);
                assert!(
                    (d - want).abs() <= tol,
                    "{e} at {p:?}, direction {k}: {d} vs finite difference {want}"
                );
            }
        }
    }
}

#[test]
fn triples_filterwidth_area_and_calculatenormal() {
    let m = compile(
        "shader t(output vector d = 0, output vector fw = 0, output float a = 0, output normal n = 0,
                  output float fp = 0, output vector dc = 0) {
            vector q = P * P;
            d = Dx(q);
            fw = filterwidth(P);
            a = area(P);
            n = calculatenormal(P);
            fp = filterwidth(P[0] * 2);
            dc = Dy(color(noise(P)));
        }",
    );
    let p = [0.3f32, 0.5, 0.7];
    let v = run(&m, &globals(p), &["d", "fw", "a", "n", "fp", "dc"]);
    let t = |v: &Value| match v {
        Value::Triple(t) => *t,
        other => panic!("{other:?}"),
    };
    let d = t(&v[0]);
    for i in 0..3 {
        assert!((d[i] - 2.0 * p[i] * DX[i]).abs() < 1e-6, "{d:?}");
        assert!((t(&v[1])[i] - DX[i].hypot(DY[i])).abs() < 1e-6);
    }
    let c = [DX[1] * DY[2] - DX[2] * DY[1], DX[2] * DY[0] - DX[0] * DY[2], DX[0] * DY[1] - DX[1] * DY[0]];
    let len = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    assert!((f(&v[2]) - len).abs() < 1e-6);
    assert_eq!(t(&v[3]).map(|x| (x * 1e5).round()), c.map(|x| (x * 1e5).round()));
    assert!((f(&v[4]) - 2.0 * DX[0].hypot(DY[0])).abs() < 1e-6);
    // Channel 0 of triple noise is the float noise.
    let m2 = compile(shader("", "noise(P)").as_str());
    let dy = f(&run(&m2, &globals(p), &["dy"])[0]);
    assert!((t(&v[5])[0] - dy).abs() < 1e-6);
}

#[test]
fn derivatives_are_zero_without_differentials_and_for_constants() {
    let m = compile(&shader("", "noise(P * 3) + P[0]"));
    let g = ShaderGlobals { P: [0.3, 0.2, 0.1], ..ShaderGlobals::default() };
    assert_eq!(run(&m, &g, &["dx", "dy", "dz"]), vec![Value::Float(0.0); 3]);
    let m = compile(&shader("", "cellnoise(P * 3) + time + floor(P[0])"));
    assert_eq!(run(&m, &globals([0.3, 0.2, 0.1]), &["dx", "dy", "dz"]), vec![Value::Float(0.0); 3]);
}

#[test]
fn a_shader_without_derivatives_compiles_to_the_same_ir() {
    // The pass is the last step of checking; without derivative calls it
    // must not touch the module. Compare with the checker's output when
    // the pass is skipped: dump before and after calling it again.
    let src = "shader t(float k = 2, output float v = 0) { float s = 0;
        for (int i = 0; i < 3; i++) s += noise(P * k * i); v = s; }";
    let mut m = compile(src);
    let before = nimbus_lang_front::dump::dump_module(&m);
    assert!(!nimbus_lang_transform::deriv::expand(&mut m));
    assert_eq!(nimbus_lang_front::dump::dump_module(&m), before);
}
