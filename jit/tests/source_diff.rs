//! Source-level differential tests: OSL source goes through the real front
//! end (preprocess with include path `shaders/lib`, parse, check), then
//! through the reference interpreter and the JIT at opt levels none and
//! speed (`common::run_both`), at a grid of points and times. Outputs and
//! `Ci` must agree bit for bit (NaN payloads aside, see `common::fbits`):
//! every builtin the JIT cannot inline goes through the interpreter's own
//! `call_pure_builtin`, and every inline operation is the same IEEE
//! operation in both, so no tolerance is needed.

use crate::common;

use crate::common::{front_end, library_modules, run_both};

use nimbus_jit::ShaderGlobals;
use nimbus_lang::ir::Module;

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
    // Compiles at both levels and checks no builtin is left on the
    // generic shim.
    common::Both::new(m);
    for g in grid() {
        run_both(m, &g, &params, 10_000);
    }
    eprintln!("{name}: agrees on {} points", grid().len());
}

#[test]
fn every_library_shader_agrees() {
    for (name, m) in library_modules() {
        agree_on_grid(&name, &m);
    }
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
        let err = match Jit::compile(
            &m,
            &JitOptions { opt_level: OptLevel::None, verify: true, ..JitOptions::default() },
        ) {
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

fn program_with(params: &str, body: &str) -> Module {
    let text = format!(
        "#include \"stdosl.h\"\nshader t({params}, output float f = 0, output color c = 0) {{\n{body}\n}}\n"
    );
    front_end("t.osl", &text)
}

/// A smaller grid for the many-variant tests below (each variant is one
/// compile at both levels, then every point).
fn small_grid() -> Vec<ShaderGlobals> {
    grid().into_iter().step_by(5).collect()
}

fn agree_with(m: &Module, params: &[Option<nimbus_lang::ir::Literal>]) {
    let both = common::Both::new(m);
    for g in small_grid() {
        both.check(&g, params, 10_000);
    }
}

/// Every noise form with a float and a triple result (1-4D, periodic or
/// not), once with the kind as a constant and once from a `string`
/// parameter resolved at run time: each is compared with the interpreter
/// bit for bit at both opt levels.
#[test]
fn every_noise_form_agrees_with_constant_and_runtime_kinds() {
    use nimbus_lang::ir::Literal;
    let body = |k: &str, pk: &str| {
        format!(
            r#"
        float x = P[0] + 0.37 * P[1];
        point q = P * 1.7 + vector(0.1, 0.2, 0.3);
        f = noise({k}, x) + noise({k}, x, P[1]) + noise({k}, q) + noise({k}, q, time)
          + pnoise({pk}, x, 3.0) + pnoise({pk}, x, P[1], 2.0, 5.0) + pnoise({pk}, q, vector(2, 3, 4))
          + pnoise({pk}, q, time, vector(4), 2.0);
        color c1 = noise({k}, x); color c2 = noise({k}, x, P[1]);
        color c3 = noise({k}, q); color c4 = noise({k}, q, time);
        color c5 = pnoise({pk}, x, 3.0); color c6 = pnoise({pk}, x, P[1], 2.0, 5.0);
        vector c7 = pnoise({pk}, q, vector(2, 3, 4)); point c8 = pnoise({pk}, q, time, vector(4), 2.0);
        c = c1 + 2 * c2 + 3 * c3 + 4 * c4 + 5 * c5 + 6 * c6 + 7 * color(c7) + 8 * color(c8);
    "#
        )
    };
    let kinds = ["perlin", "uperlin", "simplex", "usimplex", "cell", "hash"];
    let periodic = ["perlin", "uperlin", "cell", "hash"];
    for (i, k) in kinds.iter().enumerate() {
        let pk = periodic[i % periodic.len()];
        let constant = program(&body(&format!("\"{k}\""), &format!("\"{pk}\"")));
        agree_with(&constant, &[None, None]);
        let runtime = program_with("string kind = \"none\", string pkind = \"none\"", &body("kind", "pkind"));
        let s = |x: &str| Some(Literal::String(x.into()));
        agree_with(&runtime, &[s(k), s(pk), None, None]);
        eprintln!("noise kind {k} / {pk}: agrees");
    }
    // The kind-specific builtins, every form and result.
    let m = program(
        r#"
        float x = P[0] + 0.37 * P[1];
        point q = P * 1.7 + vector(0.1, 0.2, 0.3);
        color a = snoise(x) + snoise(x, P[2]) + snoise(q) + snoise(q, time);
        color b = cellnoise(x) + cellnoise(x, P[2]) + cellnoise(q) + cellnoise(q, time);
        color d = hashnoise(x) + hashnoise(x, P[2]) + hashnoise(q) + hashnoise(q, time);
        color e = psnoise(x, 3.0) + psnoise(x, P[1], 2.0, 5.0) + psnoise(q, vector(2, 3, 4))
                + psnoise(q, time, vector(4), 2.0);
        color g = noise(x) + noise(x, P[2]) + noise(q) + noise(q, time) + pnoise(q, vector(3));
        c = a + 2 * b + 3 * d + 4 * e + 5 * g;
        f = snoise(q, time) + noise(q, time) + noise(q) + snoise(q);
    "#,
    );
    agree_with(&m, &[None, None]);
}

/// Splines in every knot form (array, count + array, separate values), with
/// float and colour knots, and the basis as a constant or a run-time string.
#[test]
fn splines_agree_with_constant_and_runtime_bases() {
    use nimbus_lang::ir::Literal;
    let body = |b: &str| {
        format!(
            r#"
        float k[7] = {{ 0.0, 0.2, 0.9, 0.4, 1.0, 0.3, 0.8 }};
        color ck[7] = {{ color(0), color(1, 0.5, 0), color(0, 1, 0), color(0.2, 0.3, 1), color(1),
                         color(0.5), color(0.1, 0.9, 0.4) }};
        float u = fmod(abs(P[0] * 0.31 + P[1] * 0.17 + time), 1.2) - 0.1;
        int n = 4 + int(abs(P[2]) * 2) % 6;
        f = spline({b}, u, k) + spline({b}, u, n, k) + spline({b}, u, 0, 0.5, 1, 0.25, 0.75, 0.1, 0.6)
          + splineinverse({b}, u, 0, 0.5, 1, 1.5) + splineinverse({b}, u, k) + splineinverse({b}, u, n, k);
        color c1 = spline({b}, u, ck);
        color c2 = spline({b}, u, n, ck);
        color c3 = spline({b}, u, color(0), color(1, 0, 0), color(0, 1, 0), color(0, 0, 1));
        c = c1 + 2 * c2 + 3 * c3;
    "#
        )
    };
    for b in ["catmull-rom", "bezier", "bspline", "hermite", "linear", "constant", "not-a-basis"] {
        agree_with(&program(&body(&format!("\"{b}\""))), &[None, None]);
        let runtime = program_with("string basis = \"linear\"", &body("basis"));
        agree_with(&runtime, &[Some(Literal::String(b.into())), None, None]);
        eprintln!("spline basis {b}: agrees");
    }
}

/// Colour builtins, with constant and run-time colour-space names.
#[test]
fn color_builtins_agree_with_constant_and_runtime_spaces() {
    use nimbus_lang::ir::Literal;
    let body = |a: &str, b: &str| {
        format!(
            r#"
        float u = fmod(abs(P[0] * 0.31 + P[1] * 0.17 + time), 1.0);
        color x = color(u, 0.5 * u + 0.1, 0.7 - 0.3 * u);
        c = blackbody(500 + 12000 * u) + wavelength_color(350 + 450 * u)
          + transformc({a}, x) + transformc({a}, {b}, x) + transformc({b}, {a}, x);
        f = luminance(c);
    "#
        )
    };
    for (a, b) in [("hsv", "rgb"), ("hsl", "XYZ"), ("YIQ", "xyY"), ("sRGB", "hsv"), ("RGB", "linear")] {
        agree_with(&program(&body(&format!("\"{a}\""), &format!("\"{b}\""))), &[None, None]);
        let runtime = program_with("string sa = \"rgb\", string sb = \"rgb\"", &body("sa", "sb"));
        let s = |x: &str| Some(Literal::String(x.into()));
        agree_with(&runtime, &[s(a), s(b), None, None]);
    }
}

/// The remaining math, geometry, matrix and string builtins that used to go
/// through the generic shim.
#[test]
fn remaining_builtins_agree() {
    use nimbus_lang::ir::Literal;
    let m = program_with(
        "string name = \"density\", string pre = \"den\"",
        r#"
        float a = P[0], b = P[1] + 0.25;
        int i = int(P[0] * 3), j = int(P[1] * 2);
        vector v = vector(P) + vector(0.1, 0.2, 0.3);
        vector n = normalize(vector(0.3, 1, P[2] + 0.01));
        matrix M = matrix(2, P[0], 0, 0, 0, 1, 0, 0, P[1], 0, 3, 0, 1, 2, 3, 1);
        f = erf(a) + erfc(b) + logb(b + 5.0) + log(abs(a) + 1, 3.0) + mod(a, b) + mod(a, 0.0)
          + hypot(a, b, P[2]) + smooth_linearstep(0.0, 1.0, b, 0.2)
          + isnan(a / 0.0) + isinf(b) + isfinite(a) + select(a, b, i > 0) + select(a, b, 0.5 - a)
          + fmod(i, j) + mod(i, j) + mod(i, 0) + fmod(i, 0) + select(i, j, j)
          + hash(i) + hash(a) + hash(a, b) + hash(P) + hash(P, time)
          + distance(P, vector(1, 2, 3), vector(0.5)) + distance(P, P, vector(1))
          + determinant(M) + determinant(inverse(M)) + determinant(transpose(M))
          + strlen(name) + startswith(name, pre) + endswith(name, "ity") + endswith(pre, name)
          + stoi("42x") + stof("2.5e1");
        c = color(reflect(v, n)) + color(refract(v, n, 1.3)) + color(refract(v, n, 0.2))
          + color(faceforward(n, v, vector(0, 1, 0))) + color(faceforward(n, v))
          + color(rotate(P, a, vector(0, 0, 1))) + color(rotate(P, b, point(1, 0, 0), point(1, 1, 1)))
          + color(select(v, n, vector(1, 0, P[2] > 0)))
          + color(transform(M, P)) + color(transform(M, v)) + color(transform(M, normal(n)))
          + color(transform("object", P)) + color(transform("world", "common", normal(n)))
          + color(transform(inverse(M), v));
    "#,
    );
    let s = |x: &str| Some(Literal::String(x.into()));
    for (name, pre) in [("density", "den"), ("", "x"), ("temperature", "")] {
        let params = [s(name), s(pre), None, None];
        let both = common::Both::new(&m);
        for mut g in small_grid() {
            g.Ng = [0.0, 0.0, 1.0];
            both.check(&g, &params, 10_000);
        }
    }
}

/// Builtins that create strings at run time are a clear compile error
/// naming the builtin (the interpreter runs them).
#[test]
fn string_creating_builtins_are_rejected_by_name() {
    use nimbus_jit::{Jit, JitOptions, OptLevel};
    for (body, needle) in [
        ("string s = concat(name, \"b\"); f = strlen(s);", "concat"),
        ("string s = substr(name, 1); f = strlen(s);", "substr"),
        ("string s = format(\"%d\", int(P[0])); f = strlen(s);", "format"),
    ] {
        let m = program_with("string name = \"abc\"", body);
        match Jit::compile(
            &m,
            &JitOptions { opt_level: OptLevel::None, verify: true, ..JitOptions::default() },
        ) {
            Ok(_) => panic!("`{body}` compiled"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(needle) && e.contains("not supported"), "`{body}`: {e}");
            }
        }
    }
}

/// `printf`, `warning` and `error` produce the interpreter's messages:
/// same kind, shader name, text (its own formatter on the same values) and
/// source span, in the same order, at both opt levels.
#[test]
fn messages_match_the_interpreter() {
    use nimbus_jit::MessageLog;
    use nimbus_lang::interp::{InterpOptions, NoFields, ShaderInputs, Value, run_shader};
    use nimbus_lang::ir::Literal;
    let m = program_with(
        "string who = \"fog\"",
        r#"
        int i = int(P[0] * 3);
        printf("P = %g, i = %d, who = %s\n", P, i, who);
        warning("%.3f %5.2e [%s] %%", P[1], time, "const");
        if (P[2] > 0) error("positive %g %d %x", P[2], i, i);
        float k[3] = { 1, 2.5, 3 };
        matrix M = matrix(P[0]);
        printf("%g | %g | %s\n", k, M, who);
        f = P[0];
    "#,
    );
    let params = [Some(Literal::String("cloud".into())), None, None];
    let shaders: Vec<_> = common::LEVELS.iter().map(|l| common::compile(&m, *l)).collect();
    let mut total = 0;
    for g in small_grid() {
        let inputs = ShaderInputs { params: vec![Some(Value::String("cloud".into())), None, None] };
        let opts = InterpOptions { loop_budget: 10_000, lookup: &NoFields };
        let want = run_shader(&m, &inputs, &g, &opts).expect("interpreter").stats.messages;
        assert!(want.len() >= 3);
        for s in &shaders {
            let mut log = MessageLog::new(MessageLog::DEFAULT_LIMIT);
            let r = s.run_logged(&g, &params, 10_000, &mut log).expect("run");
            assert_eq!(log.messages(), want.as_slice(), "at P = {:?}", g.P);
            assert_eq!(r.stats.messages, want.len() as u64);
        }
        total += want.len();
    }
    eprintln!("{total} messages agree");
}

/// A log keeps the first N messages of each shader and counts the rest;
/// the quota is per log (per thread), so it stays spent across
/// evaluations; without a log, messages are only counted.
#[test]
fn messages_are_rate_limited_per_shader() {
    use std::sync::{Arc, Mutex};

    use nimbus_jit::MessageLog;
    let m = program(r#"for (int i = 0; i < 10; i++) printf("i=%d\n", i); f = 1;"#);
    for level in common::LEVELS {
        let s = common::compile(&m, level);
        let g = ShaderGlobals::default();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let sink = {
            let seen = seen.clone();
            move |msg: &nimbus_lang::interp::Message| seen.lock().unwrap().push(msg.text.clone())
        };
        let mut log = MessageLog::new(3).with_sink(sink);
        let r = s.run_logged(&g, &[None, None], 1000, &mut log).unwrap();
        assert_eq!(r.stats.messages, 10);
        let texts: Vec<&str> = log.messages().iter().map(|m| m.text.as_str()).collect();
        assert_eq!(texts, ["i=0\n", "i=1\n", "i=2\n"]);
        assert!(log.messages().iter().all(|m| m.shader == "t"));
        assert_eq!(log.suppressed("t"), 7);
        assert_eq!(*seen.lock().unwrap(), ["i=0\n", "i=1\n", "i=2\n"]);
        let r = s.run_logged(&g, &[None, None], 1000, &mut log).unwrap();
        assert_eq!(r.stats.messages, 10);
        assert_eq!(log.messages().len(), 3);
        assert_eq!(log.suppressed("t"), 17);
        assert_eq!(log.suppressed_total(), 17);
        assert_eq!(log.take_messages().len(), 3);
        let r = s.run(&g, &[None, None], 1000).unwrap();
        assert_eq!(r.stats.messages, 10);
    }
}
