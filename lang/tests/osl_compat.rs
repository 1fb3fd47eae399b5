//! The OSL that TDs bring (issue 17): each `tests/osl_compat/<case>.osl`
//! is a small shader written the way real ones use one construct. It must
//! check through the real front end (include path `shaders/lib`,
//! `stdosl.h` included implicitly as `nimbus check` and `oslc` do), give
//! valid IR, and dump to exactly `<case>.ir` (`NIMBUS_BLESS=1` rewrites
//! the dumps; review the diff). `jit/tests/osl_compat_diff.rs` runs the
//! same cases through the interpreter and the JIT. The misuse of each
//! construct is under `tests/errors/check/`. Below the goldens, a few
//! cases are run in the interpreter to pin their meaning.

use crate::support::golden;

use std::path::{Path, PathBuf};

use nimbus_lang::globals::ShaderGlobals;
use nimbus_lang::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang::ir::Module;
use nimbus_lang::parser::{FrontEndOptions, parse_str};
use nimbus_lang::report;
use nimbus_lang::span::SourceMap;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn front_end(rel: &str, text: &str) -> Module {
    let mut sm = SourceMap::new();
    let opts = FrontEndOptions {
        include_paths: vec![root().join("../shaders/lib")],
        implicit_includes: vec!["stdosl.h".into()],
        ..Default::default()
    };
    let (unit, diags) = parse_str(&mut sm, rel, text, &opts);
    let unit = unit.unwrap_or_else(|| panic!("{rel}: parse failed:\n{}", report::render(&diags, &sm, false)));
    let (module, diags) = nimbus_lang::check::check(&unit);
    assert!(diags.is_empty(), "{rel}: diagnostics:\n{}", report::render(&diags, &sm, false));
    let module = module.expect("a module");
    if let Err(e) = nimbus_lang::validate::validate(&module) {
        panic!("{rel}: invalid IR {e:#?}\n{}", nimbus_lang::dump::dump_module(&module));
    }
    module
}

fn cases() -> Vec<(String, String)> {
    let dir = root().join("tests/osl_compat");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "osl"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            let name = p.file_stem().unwrap().to_str().unwrap().to_string();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect()
}

fn case(name: &str) -> Module {
    let rel = format!("tests/osl_compat/{name}.osl");
    let text = std::fs::read_to_string(root().join(&rel)).unwrap();
    front_end(&rel, &text)
}

#[test]
fn every_case_checks_and_dumps_its_golden_ir() {
    let cases = cases();
    assert!(!cases.is_empty(), "expected the osl_compat cases");
    for (name, text) in cases {
        let rel = format!("tests/osl_compat/{name}.osl");
        let m = front_end(&rel, &text);
        let dump = nimbus_lang::dump::dump_module(&m);
        golden::assert_golden(&format!("tests/osl_compat/{name}.ir"), &dump);
        assert!(Path::new(&root().join(format!("tests/osl_compat/{name}.ir"))).exists());
    }
}

/// Runs the shader of `m` at `P` with its defaults; the named outputs.
fn run(m: &Module, p: [f32; 3], outputs: &[&str]) -> Vec<Value> {
    let g = ShaderGlobals { P: p, ..ShaderGlobals::default() };
    let r = interp::run_shader(m, &ShaderInputs::defaults(), &g, &InterpOptions::default())
        .unwrap_or_else(|e| panic!("interpreter error: {e}"));
    outputs.iter().map(|n| r.output(n).unwrap_or_else(|| panic!("no output {n}")).clone()).collect()
}

#[test]
fn a_forward_declared_function_means_its_definition() {
    let m = case("prototypes");
    // Near the origin the shell is far inside (d < -1): falloff 1, so
    // the density is the noise alone.
    let v = run(&m, [0.3, 0.1, 0.2], &["density"]);
    let Value::Float(d) = v[0] else { panic!("{v:?}") };
    assert_eq!(d, nimbus_lang::library::noise::uperlin3([0.6, 0.2, 0.4]));
    // Far outside: falloff 0.
    let v = run(&m, [3.0, 0.0, 0.0], &["density"]);
    assert_eq!(v[0], Value::Float(0.0));
}

#[test]
fn a_written_input_is_a_local_initialized_with_its_value() {
    let m = case("assign_inputs");
    let p = [0.5f32, 1.0, 0.25];
    let v = run(&m, p, &["result", "col"]);
    // By hand, as OSL runs it.
    let before = 1.0f32;
    let density = 1.0f32.clamp(0.0, 10.0) * (1.0 + 0.5 * p[0].sin());
    let knots = [0.0f32, 0.5 * p[2], 1.0];
    let sum: f32 = (0..4).map(|i| knots[i % 3]).sum();
    let (s, c) = (p[2].sin(), p[2].cos());
    let want = before + density + sum + s + c;
    let Value::Float(got) = v[0] else { panic!("{v:?}") };
    assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    assert_eq!(v[1], Value::Triple([0.5, 0.4, 0.3]));
}

#[test]
fn isconnected_of_a_written_input_asks_about_the_parameter() {
    use nimbus_lang::ir::{Expression, Statement};
    let text = "shader s(float d = 1, output int c = 0) { d *= 2; c = isconnected(d); }";
    let mut sm = SourceMap::new();
    let (unit, _) = parse_str(&mut sm, "t.osl", text, &FrontEndOptions::default());
    let (m, diags) = nimbus_lang::check::check(&unit.unwrap());
    assert!(diags.is_empty(), "{diags:?}");
    let m = m.unwrap();
    let f = &m.functions[m.shader.unwrap()];
    let arg = f.body.stmts.iter().find_map(|s| match s {
        Statement::CallBuiltin { func, arguments, .. } if func.name() == "isconnected" => Some(arguments[0]),
        _ => None,
    });
    assert_eq!(f.expressions[arg.expect("an isconnected call")], Expression::Argument(0));
}

#[test]
fn a_nested_function_hides_an_outer_one_only_in_its_block() {
    let m = case("nested_functions");
    let v = run(&m, [0.3, 0.1, 0.2], &["density", "tint"]);
    let (Value::Float(d), Value::Triple(t)) = (&v[0], &v[1]) else { panic!("{v:?}") };
    let outer = 0.25f32.powf(0.7f32.ln() / 0.5f32.ln());
    let want = d * 0.5 + outer;
    assert!((t[0] - want).abs() < 1e-6, "{t:?} vs {want}");
}

#[test]
fn renderer_queries_have_their_volume_answers() {
    let m = case("renderer_queries");
    let p = [0.3f32, 0.1, 0.2];
    let v = run(&m, p, &["sigma", "flags", "area"]);
    let want = 1.0 + nimbus_lang::library::noise::uperlin3(p);
    assert_eq!(v, vec![Value::Float(want), Value::Int(0), Value::Float(0.0)]);
}

#[test]
fn operators_on_structs_call_the_operator_functions() {
    let m = case("operators");
    let v = run(&m, [0.3, 0.1, 0.2], &["fx", "fy", "cmp", "h"]);
    // By hand, in f32 as the shader computes.
    let (p, q) = ([0.3f32, 0.1], [1.5f32, 0.2]);
    let r = [(p[0] + q[0]) * 0.5 - (-q[0] / 2.0) + 1.0, (p[1] + q[1]) * 0.5 - (-q[1] / 4.0) + 1.0];
    let fx = (p[0] + q[0]) + 2.0 * r[1] + 0.2;
    // p != q, p < q, p <= q, !(p - p).
    let cmp = 2 + 4 + 8 + 64;
    // k = (2, 1): ((k << 3) ^ (k >> 1)) & 255 = (17, 8); | ~k = (-3, -2).
    let h = -3 * 131 - 2;
    assert_eq!(v, vec![Value::Float(fx), Value::Float(r[1]), Value::Int(cmp), Value::Int(h)]);
}

/// `Ci` of the shader of `m` at `P` with its defaults.
fn ci(m: &Module, p: [f32; 3]) -> nimbus_lang::closure::ClosureValue {
    let g = ShaderGlobals { P: p, ..ShaderGlobals::default() };
    interp::run_shader(m, &ShaderInputs::defaults(), &g, &InterpOptions::default()).unwrap().ci
}

#[test]
fn closures_in_struct_fields_mean_the_same_as_closures_in_variables() {
    let m = case("closure_fields");
    let flat = front_end(
        "flat.osl",
        "volume flat(float density = 1, float g = 0.3, output color tint = 0) {
            float d = density * noise(P);
            color albedo = color(0.8, 0.7, 0.6);
            closure color scatter = d * albedo * henyey_greenstein(g);
            closure color absorb = d * (1 - albedo) * absorption();
            if (P[0] > 1)
                absorb = 0;
            Ci = scatter + absorb + emission() * 0.1;
            tint = albedo * d;
        }",
    );
    for p in [[0.3f32, 0.1, 0.2], [1.5, -0.5, 0.7]] {
        assert_eq!(ci(&m, p), ci(&flat, p), "at {p:?}");
        assert_eq!(run(&m, p, &["tint"]), run(&flat, p, &["tint"]));
    }
}

#[test]
fn a_constant_index_past_the_default_is_judged_by_the_instance_value() {
    use nimbus_lang::group::{self, LibraryResolver, LinkOptions};
    let text = std::fs::read_to_string(root().join("tests/osl_compat/scoping.osl")).unwrap();
    let library: &'static [(&'static str, &'static str)] =
        Box::leak(vec![("scoping.osl", &*Box::leak(text.into_boxed_str()))].into_boxed_slice());
    let run_group = |g: &str| {
        let mut sm = SourceMap::new();
        let file = sm.add("t.group", g).unwrap();
        let (g, diags) = group::parse(&sm, file);
        let g = g.unwrap_or_else(|| panic!("{}", report::render(&diags, &sm, false)));
        let mut r = LibraryResolver::new(&mut sm, ".");
        r.library = library;
        let opts = LinkOptions { fields: Vec::new(), optimize: false };
        let l = group::link(&g, &opts, &mut |req| r.resolve(req)).unwrap_or_else(|d| panic!("{d:?}"));
        run(&l.module, [0.5, 0.0, 0.0], &["result"])
    };
    // 0 + 1 from the loop, 10 from the string block, 0.5 + 2, knots[3].
    assert_eq!(
        run_group("param float knots[] 0 0.25 0.5 0.75 ; shader scoping s ;"),
        vec![Value::Float(88.5)]
    );
    // With the default's two knots the index is clamped to the last one.
    assert_eq!(run_group("shader scoping s ;"), vec![Value::Float(38.5)]);
}

#[test]
fn the_standard_headers_compute_what_they_say() {
    let m = front_end(
        "headers.osl",
        "#include \"vector2.h\"
         #include \"color4.h\"
         #include \"matrix33.h\"
         shader t(output float len = 0, output float nx = 0, output color c = 0, output float a = 0,
                  output float det = 0, output vector v = 0) {
             len = length(vector2(3, 4));
             nx = normalize(vector2(1, 2) * 3 - 1).x;
             color4 k = 2 * color4(color(0.25, 0.5, 1), 0.5) - color4(color(0.5), 1);
             c = k.rgb;
             a = max(k, 0.25).a;
             matrix33 m = make_matrix33(2, 0, 0, 0, 3, 0, 0, 0, 4);
             det = determinant(m * m);
             v = vector(1, 1, 1) * m;
         }",
    );
    let v = run(&m, [0.0; 3], &["len", "nx", "c", "a", "det", "v"]);
    let n = [2.0f32, 5.0];
    let nl = (n[0] * n[0] + n[1] * n[1]).sqrt();
    assert_eq!(
        v,
        vec![
            Value::Float(5.0),
            Value::Float(n[0] / nl),
            Value::Triple([0.0, 0.5, 1.5]),
            Value::Float(0.25),
            Value::Float(576.0),
            Value::Triple([2.0, 3.0, 4.0]),
        ]
    );
}
