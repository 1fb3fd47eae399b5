//! Source-level differential tests: OSL source goes through the real front
//! end (preprocess with include path `shaders/lib`, parse, check), then
//! through the reference interpreter and the JIT at opt levels none and
//! speed (`common::run_both`), at a grid of points and times. Outputs and
//! `Ci` must agree bit for bit (NaN payloads aside, see `common::fbits`):
//! every builtin the JIT cannot inline goes through the interpreter's own
//! `call_pure_builtin`, and every inline operation is the same IEEE
//! operation in both, so no tolerance is needed.

mod common;

use std::path::PathBuf;

use common::run_both;
use nimbus_jit::ShaderGlobals;
use nimbus_lang::ir::Module;
use nimbus_lang::parser::{FrontEndOptions, parse_str};
use nimbus_lang::span::SourceMap;

fn lib_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shaders/lib")
}

fn front_end(name: &str, text: &str) -> Module {
    let mut sm = SourceMap::default();
    let opts = FrontEndOptions { include_paths: vec![lib_dir()], ..FrontEndOptions::default() };
    let (unit, diags) = parse_str(&mut sm, name, text, &opts);
    let unit = unit.unwrap_or_else(|| panic!("{name}: parse failed: {diags:?}"));
    let (module, diags) = nimbus_lang::check::check(&unit);
    module.unwrap_or_else(|| panic!("{name}: check failed: {diags:?}"))
}

/// Points spread over a few noise periods, including negative coordinates,
/// lattice points and points between them, at three shutter times.
fn grid() -> Vec<ShaderGlobals> {
    let mut out = Vec::new();
    for &x in &[-2.75f32, -1.0, 0.0, 0.3, 1.5, 4.125] {
        for &y in &[-0.5f32, 0.0, 0.7, 2.0] {
            for &z in &[-1.25f32, 0.0, 0.45, 3.0] {
                for &t in &[0.0f32, 0.5, 1.0] {
                    let g = ShaderGlobals { P: [x, y, z], time: t, ..ShaderGlobals::default() };
                    out.push(g);
                }
            }
        }
    }
    out
}

fn agree_on_grid(name: &str, m: &Module) {
    let params = vec![None; m.functions.iter().next().map(|(_, f)| f.arguments.len()).unwrap_or(0)];
    for g in grid() {
        run_both(m, &g, &params, 10_000);
    }
    eprintln!("{name}: agrees on {} points", grid().len());
}

#[test]
fn every_library_shader_agrees() {
    let mut n = 0;
    let mut entries: Vec<_> = std::fs::read_dir(lib_dir()).expect("shaders/lib").flatten().collect();
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let path = e.path();
        if path.extension().and_then(|x| x.to_str()) != Some("osl") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("read shader");
        let name = path.file_name().and_then(|x| x.to_str()).unwrap_or("?").to_owned();
        let m = front_end(&name, &text);
        agree_on_grid(&name, &m);
        n += 1;
    }
    assert!(n >= 10, "only {n} library shaders found");
}

fn program(body: &str) -> Module {
    let text =
        format!("#include \"stdosl.h\"\nshader t(output float f = 0, output color c = 0) {{\n{body}\n}}\n");
    front_end("t.osl", &text)
}

#[test]
fn noise_family_agrees() {
    let m = program(
        r#"
        float x = P[0] + 0.37 * P[1];
        point q = P * 1.7 + vector(0.1, 0.2, 0.3);
        f = noise(x) + snoise(x, P[2]) + noise(q) + snoise(q, time)
          + cellnoise(q) + hashnoise(q, time) + cellnoise(x) + hashnoise(x, P[1])
          + noise("perlin", q) + noise("uperlin", x) + noise("simplex", q, time)
          + noise("usimplex", x, P[1]) + noise("cell", q) + noise("hash", x)
          + pnoise(q, vector(2, 3, 4)) + psnoise(x, 3.0) + pnoise(x, P[1], 2.0, 5.0)
          + psnoise(q, time, vector(4), 2.0) + pnoise("perlin", q, vector(3));
        c = color(noise(q)) + color(snoise(x)) + color(cellnoise(q, time))
          + color(pnoise(q, vector(2))) + color(noise("simplex", x, P[2]))
          + color(psnoise(x, P[1], 3.0, 2.0));
    "#,
    );
    agree_on_grid("noise", &m);
}

#[test]
fn spline_color_and_misc_agree() {
    let m = program(
        r#"
        float k[6] = { 0.0, 0.2, 0.9, 0.4, 1.0, 0.3 };
        color ck[5] = { color(0), color(1, 0.5, 0), color(0, 1, 0), color(0.2, 0.3, 1), color(1) };
        float u = fmod(abs(P[0] * 0.31 + P[1] * 0.17 + time), 1.0);
        f = spline("catmull-rom", u, k) + spline("linear", u, k) + spline("bspline", u, k)
          + spline("bezier", u, 0, 0.5, 1, 0.25) + splineinverse("linear", u, 0, 0.5, 1)
          + splineinverse("catmull-rom", u, k)
          + erf(P[0]) + erfc(P[1]) + logb(P[2] + 5.0) + mod(P[0], 1.5)
          + isnan(P[0]) + isinf(P[1]) + isfinite(P[2]) + arraylength(k)
          + determinant(matrix(1, P[0], 0, 0, 0, 2, P[1], 0, 0, 0, 3, 0, P[2], 0, 0, 1));
        matrix M = matrix(2, P[0], 0, 0, 0, 1, 0, 0, P[1], 0, 3, 0, 1, 2, 3, 1);
        matrix W;
        float ok = getmatrix("world", "object", W);
        float s, co;
        sincos(P[0], s, co);
        vector vs, vc;
        sincos(vector(P), vs, vc);
        vector n = normalize(vector(0.3, 1, P[2] + 0.01));
        c = blackbody(1000 + 500 * u) + wavelength_color(400 + 300 * u)
          + transformc("hsv", color(u, 0.5, 0.25)) + transformc("hsv", "rgb", color(u, 0.5, 0.7))
          + color(reflect(vector(P), n)) + color(refract(vector(1, -1, 0), n, 1.3))
          + color(faceforward(n, vector(P), vector(0, 1, 0))) + color(select(0.5, u, P[0] > 0))
          + color(transform("object", P)) + color(transform("world", "common", vector(P)))
          + color(transform(inverse(M), P)) + color(transform(transpose(M), vector(P)))
          + color(ok + s + co) + color(vs) + color(vc) + color(W[0][0]);
    "#,
    );
    agree_on_grid("misc", &m);
}

/// A constant string the interpreter rejects at run time (an unknown noise
/// kind or space) is a JIT compile error naming the problem,
/// never a panic or a silent guess; the interpreter reports the same.
#[test]
fn unknown_constant_strings_are_errors_in_both() {
    use nimbus_jit::{Jit, JitOptions, OptLevel};
    use nimbus_lang::interp::{InterpOptions, NoFields, ShaderInputs, run_shader};
    for (body, needle) in
        [("f = noise(\"bogus\", P);", "bogus"), ("c = color(transform(\"camera\", P));", "camera")]
    {
        let m = program(body);
        let err = match Jit::compile(&m, &JitOptions { opt_level: OptLevel::None, verify: true }) {
            Ok(_) => panic!("`{body}` compiled"),
            Err(e) => e.to_string(),
        };
        assert!(err.contains(needle), "`{body}`: {err}");
        let inputs = ShaderInputs { params: vec![None, None] };
        let opts = InterpOptions { loop_budget: 100, lookup: &NoFields };
        let r = run_shader(&m, &inputs, &ShaderGlobals::default(), &opts);
        let e = r.err().unwrap_or_else(|| panic!("interpreter accepted `{body}`"));
        assert!(e.to_string().contains(needle), "`{body}`: {e}");
    }
}
