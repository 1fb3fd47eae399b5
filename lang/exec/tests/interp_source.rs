//! Parse + check + interpret: every language construct through the whole
//! front end, with OSL's semantics pinned. Every module is validated.

use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, ShaderResult, Value};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::Module;
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::span::SourceMap;

fn compile(src: &str) -> Module {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_str(&mut sm, "test.osl", src, &FrontEndOptions::default());
    let unit = unit.unwrap_or_else(|| panic!("parse failed: {diags:#?}"));
    let (module, diags) = nimbus_lang_front::check::check(&unit);
    let errors: Vec<_> = diags.iter().filter(|d| d.is_error()).collect();
    assert!(errors.is_empty(), "check failed: {errors:#?}");
    let module = module.expect("a module");
    if let Err(errors) = nimbus_lang_front::validate::validate(&module) {
        panic!("invalid IR: {errors:#?}\n{}", nimbus_lang_front::dump::dump_module(&module));
    }
    module
}

fn run_with(
    m: &Module,
    inputs: &[(&str, Value)],
    globals: &ShaderGlobals,
    opts: &InterpOptions,
) -> ShaderResult {
    let mut ins = ShaderInputs::defaults();
    for (name, v) in inputs {
        ins.set(m, name, v.clone()).unwrap();
    }
    interp::run_shader(m, &ins, globals, opts)
        .unwrap_or_else(|e| panic!("interpreter error: {e}\n{}", nimbus_lang_front::dump::dump_module(m)))
}

fn run(src: &str, inputs: &[(&str, Value)]) -> ShaderResult {
    let m = compile(src);
    run_with(&m, inputs, &ShaderGlobals::default(), &InterpOptions::default())
}

fn out<'a>(r: &'a ShaderResult, name: &str) -> &'a Value {
    r.output(name).unwrap_or_else(|| panic!("no output {name}"))
}

fn int(v: &Value) -> i32 {
    v.as_int().unwrap_or_else(|| panic!("not an int: {v:?}"))
}

fn float(v: &Value) -> f32 {
    match v {
        Value::Float(f) => *f,
        _ => panic!("not a float: {v:?}"),
    }
}

fn triple(v: &Value) -> [f32; 3] {
    match v {
        Value::Triple(t) => *t,
        _ => panic!("not a triple: {v:?}"),
    }
}

#[test]
fn integer_division_and_modulo_of_negatives_follow_osl() {
    let m = compile(
        "shader t(int a = 0, int b = 1, output int q = 0, output int r = 0, output int md = 0) {
            q = a / b; r = a % b; md = mod(a, b);
        }",
    );
    // (a, b, a/b, a%b, mod(a,b)) with OSL's SDiv/SRem, x/0 = x%0 = 0, and
    // stdosl.h's mod = a - b*(a/b) (so mod(a, 0) == a).
    for (a, b, q, r, md) in [
        (7, 2, 3, 1, 1),
        (-7, 2, -3, -1, -1),
        (7, -2, -3, 1, 1),
        (-7, -2, 3, -1, -1),
        (9, 0, 0, 0, 9),
        (i32::MIN, -1, i32::MIN, 0, 0),
    ] {
        let res = run_with(
            &m,
            &[("a", Value::Int(a)), ("b", Value::Int(b))],
            &Default::default(),
            &Default::default(),
        );
        assert_eq!(int(out(&res, "q")), q, "{a} / {b}");
        assert_eq!(int(out(&res, "r")), r, "{a} % {b}");
        assert_eq!(int(out(&res, "md")), md, "mod({a}, {b})");
    }
}

#[test]
fn float_arithmetic_and_safe_division() {
    let res = run(
        "shader t(output float d = 1, output float m = 1, output float fm = 1, output float neg = 0) {
            float zero = 0;
            d = 3.0 / zero;
            m = fmod(-7.5, 2.0);
            fm = fmod(7.5, -2.0);
            neg = -(1.5 + 2 * 3);
        }",
        &[],
    );
    assert_eq!(float(out(&res, "d")), 0.0);
    assert_eq!(float(out(&res, "m")), -1.5);
    assert_eq!(float(out(&res, "fm")), 1.5);
    assert_eq!(float(out(&res, "neg")), -7.5);
}

#[test]
fn conversions_and_float_to_triple_promotion() {
    let res = run(
        "shader t(output color c = 0, output int i = 0, output float f = 0, output point p = 0) {
            c = 0.5;
            c = c + 1;
            i = (int) -2.75;
            f = 7 / 2;
            p = point(1, 2, 3) * 2;
        }",
        &[],
    );
    assert_eq!(triple(out(&res, "c")), [1.5; 3]);
    assert_eq!(int(out(&res, "i")), -2);
    // 7 / 2 is an int division, then converted: 3, not 3.5.
    assert_eq!(float(out(&res, "f")), 3.0);
    assert_eq!(triple(out(&res, "p")), [2.0, 4.0, 6.0]);
}

#[test]
fn component_access_and_assignment() {
    let res = run(
        "shader t(int k = 5, output color c = 0, output float g = 0, output float h = 0) {
            c = color(1, 2, 3);
            c[0] = 10;
            c.g = 20;
            c[k] = 30;
            g = c[1];
            vector vv = vector(4, 5, 6);
            h = vv.x + vv[2] + c.b;
        }",
        &[],
    );
    assert_eq!(triple(out(&res, "c")), [10.0, 20.0, 30.0]);
    assert_eq!(float(out(&res, "g")), 20.0);
    assert_eq!(float(out(&res, "h")), 4.0 + 6.0 + 30.0);
    assert_eq!(res.stats.index_clamps, 1, "c[5] clamps to c[2]");
}

#[test]
fn arrays_with_dynamic_indices_and_unsized_params() {
    let m = compile(
        "shader t(float k[] = {1, 2, 4}, int i = 0, output float sum = 0, output float at = 0, output int n = 0) {
            float a[4];
            for (int j = 0; j < 4; j++) a[j] = j * j;
            for (int j = 0; j < arraylength(k); j++) sum += k[j];
            at = a[i];
            n = arraylength(k);
        }",
    );
    let res = run_with(&m, &[("i", Value::Int(3))], &Default::default(), &Default::default());
    assert_eq!(float(out(&res, "sum")), 7.0);
    assert_eq!(float(out(&res, "at")), 9.0);
    assert_eq!(int(out(&res, "n")), 3);
    assert_eq!(res.stats.index_clamps, 0);
    let res = run_with(&m, &[("i", Value::Int(-1))], &Default::default(), &Default::default());
    assert_eq!(float(out(&res, "at")), 0.0);
    assert_eq!(res.stats.index_clamps, 1);
    // The checked function has k's length built in (arraylength folds), so
    // a value of another length must be re-specialized by group linking
    // first; the interpreter refuses it rather than mixing lengths.
    let k = Value::Aggregate((1..=5).map(|x| Value::Float(x as f32)).collect());
    let ins = ShaderInputs::defaults().with(&m, "k", k).unwrap();
    let err = interp::run_shader(&m, &ins, &ShaderGlobals::default(), &InterpOptions::default()).unwrap_err();
    assert!(err.message.contains("`k`"), "{err}");
    let k = Value::Aggregate((1..=3).map(|x| Value::Float(x as f32)).collect());
    let res = run_with(&m, &[("k", k)], &Default::default(), &Default::default());
    assert_eq!(float(out(&res, "sum")), 6.0);
}

#[test]
fn structs_fields_and_struct_functions() {
    let res = run(
        "struct Ramp { float lo; float hi; color tint; };
        float apply(Ramp r, float x) { return r.lo + (r.hi - r.lo) * x; }
        shader t(output float y = 0, output color c = 0) {
            Ramp r;
            r.lo = 1; r.hi = 3; r.tint = color(0.5, 0.25, 1);
            y = apply(r, 0.25);
            c = r.tint * 2;
        }",
        &[],
    );
    assert_eq!(float(out(&res, "y")), 1.5);
    assert_eq!(triple(out(&res, "c")), [1.0, 0.5, 2.0]);
}

#[test]
fn loops_break_continue_while_and_do_while() {
    let m = compile(
        "shader t(int n = 10, int stop = -1, output int sum = 0, output int w = 0, output int d = 0) {
            for (int i = 0; i < n; i++) {
                if (i == stop) break;
                if (i % 2) continue;
                sum += i;
            }
            int j = 0;
            while (j < n) { j += 3; w += 1; }
            int k = 100;
            do { d += 1; k -= 1; } while (k > 1000);
        }",
    );
    for (n, stop) in [(10, -1), (10, 7), (0, -1), (25, 100), (6, 0)] {
        let res = run_with(
            &m,
            &[("n", Value::Int(n)), ("stop", Value::Int(stop))],
            &Default::default(),
            &Default::default(),
        );
        let expected: i32 = (0..n).take_while(|&i| i != stop).filter(|i| i % 2 == 0).sum();
        assert_eq!(int(out(&res, "sum")), expected, "n={n} stop={stop}");
        assert_eq!(int(out(&res, "w")), (n + 2) / 3, "while with n={n}");
        assert_eq!(int(out(&res, "d")), 1, "do-while runs once");
    }
}

#[test]
fn an_infinite_loop_reports_budget_stopped() {
    let m = compile(
        "shader t(output int o = 0) {
            o = 1;
            while (1) { o += 1; }
            o = -5;
        }",
    );
    let opts = InterpOptions { loop_budget: 500, ..InterpOptions::default() };
    let res = run_with(&m, &[], &ShaderGlobals::default(), &opts);
    assert!(res.stats.budget_stopped);
    assert_eq!(int(out(&res, "o")), 501);
}

#[test]
fn functions_with_output_params_and_overloading() {
    let res = run(
        "float f(float x) { return x * 2; }
        color f(color x) { return x + 1; }
        int f(int x) { return x - 1; }
        void split(float x, output float whole, output float frac) {
            whole = floor(x);
            frac = x - whole;
        }
        shader t(output float a = 0, output color b = 0, output int c = 0,
                 output float w = 0, output float fr = 0) {
            a = f(1.5);
            b = f(color(1, 2, 3));
            c = f(10);
            split(3.25, w, fr);
        }",
        &[],
    );
    assert_eq!(float(out(&res, "a")), 3.0);
    assert_eq!(triple(out(&res, "b")), [2.0, 3.0, 4.0]);
    assert_eq!(int(out(&res, "c")), 9);
    assert_eq!(float(out(&res, "w")), 3.0);
    assert_eq!(float(out(&res, "fr")), 0.25);
}

#[test]
fn closures_are_scaled_and_added() {
    let res = run(
        "volume t(float density = 2, color scatter = color(0.5, 0.25, 1), float g = 0.3) {
            Ci = density * scatter * henyey_greenstein(g)
               + absorption() * density * 0.5
               + emission() * color(1, 2, 3);
        }",
        &[],
    );
    assert_eq!(res.ci.emission, [1.0, 2.0, 3.0]);
    assert_eq!(res.ci.sigma_a, [1.0; 3]);
    assert_eq!(res.ci.lobe_count, 1);
    assert_eq!(res.ci.lobes[0].g, 0.3);
    assert_eq!(res.ci.sigma_s(), [1.0, 0.5, 2.0]);
    assert_eq!(res.ci.sigma_t(), [2.0, 1.5, 3.0]);
}

#[test]
fn closure_variables_and_outputs() {
    let res = run(
        "volume t(output closure color extra = 0) {
            closure color c = isotropic();
            c = c * 4;
            extra = absorption() * color(0.1, 0.2, 0.3);
            Ci = c + anisotropic_vdf(color(0.5), color(10), 0.5);
        }",
        &[],
    );
    let Value::Closure(extra) = out(&res, "extra") else { panic!() };
    assert_eq!(extra.sigma_a, [0.1, 0.2, 0.3]);
    assert_eq!(res.ci.lobe_count, 2);
    assert_eq!(res.ci.sigma_s(), [9.0; 3]);
    assert_eq!(res.ci.sigma_a, [5.0; 3]);
}

#[test]
fn params_defaults_read_earlier_params_and_instance_values_override() {
    let m = compile("shader t(float a = 2, float b = a * 3, output float o = b + 1) { }");
    let res = run_with(&m, &[], &Default::default(), &Default::default());
    assert_eq!(float(out(&res, "o")), 7.0);
    let res = run_with(&m, &[("a", Value::Float(5.0))], &Default::default(), &Default::default());
    assert_eq!(float(out(&res, "o")), 16.0);
    let res = run_with(&m, &[("b", Value::Float(-1.0))], &Default::default(), &Default::default());
    assert_eq!(float(out(&res, "o")), 0.0);
}

#[test]
fn globals_are_visible() {
    let m = compile(
        "volume t(output point p = 0, output float tm = 0, output vector i = 0) {
            p = P * 2;
            tm = time + dtime;
            i = normalize(I);
        }",
    );
    let g = ShaderGlobals {
        P: [1.0, -2.0, 0.5],
        time: 0.25,
        dtime: 0.5,
        I: [0.0, 3.0, 4.0],
        ..Default::default()
    };
    let res = run_with(&m, &[], &g, &InterpOptions::default());
    assert_eq!(triple(out(&res, "p")), [2.0, -4.0, 1.0]);
    assert_eq!(float(out(&res, "tm")), 0.75);
    assert_eq!(triple(out(&res, "i")), [0.0, 0.6, 0.8]);
}

#[test]
fn ternary_logic_and_comparisons() {
    let m = compile(
        "shader t(float x = 0, output int a = 0, output float s = 0, output int e = 0) {
            a = (x > 1 && x < 3) || x == -1;
            s = x > 0 ? sqrt(x) : -1;
            e = color(x) == color(2, 2, 2);
        }",
    );
    for (x, a, s, e) in
        [(2.0f32, 1, 2.0f32.sqrt(), 1), (-1.0, 1, -1.0, 0), (4.0, 0, 2.0, 0), (0.0, 0, -1.0, 0)]
    {
        let res = run_with(&m, &[("x", Value::Float(x))], &Default::default(), &Default::default());
        assert_eq!(int(out(&res, "a")), a, "x = {x}");
        assert_eq!(float(out(&res, "s")), s, "x = {x}");
        assert_eq!(int(out(&res, "e")), e, "x = {x}");
    }
}

#[test]
fn matrices_and_transforms() {
    let res = run(
        "shader t(output point p = 0, output float d = 0, output int same = 0) {
            matrix m = matrix(2, 0, 0, 0,  0, 2, 0, 0,  0, 0, 2, 0,  1, 2, 3, 1);
            p = transform(m, point(1, 1, 1));
            d = determinant(m);
            matrix q = m / m;
            same = q == matrix(1);
        }",
        &[],
    );
    assert_eq!(triple(out(&res, "p")), [3.0, 4.0, 5.0]);
    assert_eq!(float(out(&res, "d")), 8.0);
    assert_eq!(int(out(&res, "same")), 1);
}

#[test]
fn builtins_noise_spline_and_math() {
    use nimbus_lang_exec::library::noise::{self as n, NoiseKind};
    let m = compile(
        "shader t(output float nz = 0, output color cn = 0, output float sp = 0, output float mx = 0, output float ss = 0) {
            nz = noise(P);
            cn = snoise(P, 0.5);
            sp = spline(\"linear\", 0.5, 0.0, 10.0, 30.0);
            mx = mix(1.0, 3.0, 0.25);
            ss = smoothstep(0, 1, 0.25);
        }",
    );
    let g = ShaderGlobals { P: [0.3, 1.7, -2.2], ..Default::default() };
    let res = run_with(&m, &[], &g, &InterpOptions::default());
    assert_eq!(float(out(&res, "nz")), n::noise3(NoiseKind::UPerlin, g.P));
    assert_eq!(triple(out(&res, "cn")), n::vnoise4(NoiseKind::Perlin, g.P, 0.5));
    assert_eq!(
        float(out(&res, "sp")),
        nimbus_lang_exec::library::spline::spline(
            nimbus_lang_exec::library::spline::Basis::Linear,
            0.5,
            &[0.0, 10.0, 30.0]
        )
    );
    assert_eq!(float(out(&res, "mx")), 1.5);
    assert_eq!(float(out(&res, "ss")), 0.15625);
}

#[test]
fn printf_warning_and_error_are_logged_with_the_shader_name() {
    let res = run(
        "shader fogger(float d = 0.5) {
            printf(\"d = %g, i = %d, c = %g\\n\", d, 3, color(1, 0.5, 0));
            warning(\"low %s\", \"density\");
            error(\"bad %.2f\", d);
        }",
        &[],
    );
    let texts: Vec<&str> = res.stats.messages.iter().map(|m| m.text.as_str()).collect();
    assert_eq!(texts, ["d = 0.5, i = 3, c = 1 0.5 0\n", "low density", "bad 0.50"]);
    assert!(res.stats.messages.iter().all(|m| m.shader == "fogger"));
    assert_eq!(res.stats.messages[1].kind, interp::MessageKind::Warning);
    assert_eq!(res.stats.messages[2].kind, interp::MessageKind::Error);
}

struct OneField;

impl interp::FieldLookup for OneField {
    fn texture3d(&self, name: &str, p: [f32; 3], _channels: u32) -> Option<[f32; 3]> {
        (name == "density").then(|| [p[0] + p[1] + p[2]; 3])
    }
    fn getattribute(&self, name: &str, ty: nimbus_lang_front::types::Type) -> Option<Value> {
        (name == "frame" && ty == nimbus_lang_front::types::Type::INT).then_some(Value::Int(42))
    }
}

#[test]
fn texture3d_and_getattribute_use_the_lookup() {
    let m = compile(
        "volume t(output float d = 0, output float missing = 0, output int found = 0, output int frame = 0) {
            d = texture3d(\"density\", P);
            missing = texture3d(\"heat\", P);
            found = getattribute(\"frame\", frame);
        }",
    );
    let g = ShaderGlobals { P: [1.0, 2.0, 3.5], ..Default::default() };
    let opts = InterpOptions { lookup: &OneField, ..InterpOptions::default() };
    let res = run_with(&m, &[], &g, &opts);
    assert_eq!(float(out(&res, "d")), 6.5);
    assert_eq!(float(out(&res, "missing")), 0.0);
    assert_eq!(int(out(&res, "found")), 1);
    assert_eq!(int(out(&res, "frame")), 42);
    assert!(res.stats.messages.iter().any(|m| m.text.contains("heat")));
}

/// Cycles' and MaterialX's volume closures (issue 17): each gives the
/// coefficients and phase parameters of its definition, clamped where the
/// input is out of range (`nimbus_lang_exec::closure::limits`).
#[test]
fn cycles_and_materialx_volume_closures() {
    use nimbus_lang_exec::closure::phase;
    let res = run(
        "volume t(float d = 2, float alpha = 0.5) {
            Ci = d * rayleigh() + color(1, 2, 3) * draine(0.6, alpha)
               + fournier_forand(0.1, 1.33) * 0.5 + transparent();
        }",
        &[],
    );
    let l = &res.ci.lobes;
    assert_eq!(res.ci.lobe_count, 3);
    assert_eq!((l[0].kind, l[0].sigma_s), (phase::RAYLEIGH, [2.0; 3]));
    assert_eq!((l[1].kind, l[1].g, l[1].param, l[1].sigma_s), (phase::DRAINE, 0.6, 0.5, [1.0, 2.0, 3.0]));
    assert_eq!((l[2].kind, l[2].g, l[2].param, l[2].sigma_s), (phase::FOURNIER_FORAND, 0.1, 1.33, [0.5; 3]));
    assert_eq!((res.ci.sigma_a, res.ci.emission), ([0.0; 3], [0.0; 3]));
    // Out of range: clamped, never NaN.
    let res = run("volume t() { Ci = draine(1.5, -2) + fournier_forand(-0.7, 0.2); }", &[]);
    let l = &res.ci.lobes;
    assert_eq!((l[0].g, l[0].param), (0.999, 0.0));
    assert_eq!((l[1].g, l[1].param), (0.499, 1.001));
    // medium_vdf: white light becomes transmission_color after
    // transmission_depth; ior and priority are ignored.
    let res =
        run("volume t() { Ci = medium_vdf(color(0.75), 2.0, color(0.5, 0.25, 1.0), 0.3, 1.5, 1); }", &[]);
    let st = res.ci.sigma_t();
    let want = [0.5f32.ln() / -2.0, 0.25f32.ln() / -2.0, 0.0];
    for k in 0..3 {
        assert!((st[k] - want[k]).abs() < 1e-6, "{st:?}");
        assert!((res.ci.sigma_s()[k] - 0.75 * want[k]).abs() < 1e-6);
    }
    assert_eq!((res.ci.lobes[0].kind, res.ci.lobes[0].g), (phase::HG, 0.3));
}

/// A function of another arity may share a closure's name (sky shaders
/// define `float rayleigh(float mu)`): calls of its arity call it, the
/// others the closure.
#[test]
fn a_user_function_may_share_a_closure_name_at_another_arity() {
    let res = run(
        "float rayleigh(float mu) { return 3.0 / 16.0 * (1 + mu * mu); }
        volume t(output float p = 0) {
            p = rayleigh(1.0);
            Ci = rayleigh() * p;
        }",
        &[],
    );
    assert_eq!(float(out(&res, "p")), 0.375);
    assert_eq!(
        (res.ci.lobes[0].kind, res.ci.lobes[0].sigma_s),
        (nimbus_lang_exec::closure::phase::RAYLEIGH, [0.375; 3])
    );
}

/// A function named like a struct is called at its arity; other arities
/// construct the struct (so a header can offer `matrix33(9 floats)` beside
/// `struct matrix33 { matrix m; }`).
#[test]
fn a_function_named_like_a_struct_is_called_at_its_arity() {
    let res = run(
        "struct pair { float a; float b; };
        pair pair(float x) { return pair(x, 2 * x); }
        volume t(output float s = 0) {
            pair p = pair(1.5);
            pair q = pair(1, 4);
            s = p.a + p.b + 10 * (q.a + q.b);
        }",
        &[],
    );
    assert_eq!(float(out(&res, "s")), 54.5);
}
