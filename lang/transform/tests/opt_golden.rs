//! Golden IR dumps of small shaders before and after optimization, showing
//! each fold (`tests/opt_data/<name>.txt`, reviewed as diffs; run with
//! `NIMBUS_BLESS=1` to rewrite them). Each case is also run before and
//! after, and must agree exactly; and the stats must show the pass at work.
//! Also: specialization's error cases and output parameters, and a shader
//! that loops forever still reports its budget stop after optimization.

use crate::support::golden;

use crate::support::interp::{FnBuilder, module_of};
use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, ShaderResult, Value};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::{Literal, Module};
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::span::SourceMap;
use nimbus_lang_transform::opt::{OptStats, optimize, specialize};

fn front_end(name: &str, text: &str) -> Module {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_str(&mut sm, name, text, &FrontEndOptions::default());
    let unit = unit.unwrap_or_else(|| panic!("{name}: parse failed: {diags:#?}"));
    let (module, diags) = nimbus_lang_transform::checked::check(&unit);
    assert!(diags.iter().all(|d| !d.is_error()), "{name}: {diags:#?}");
    let module = module.unwrap_or_else(|| panic!("{name}: no module"));
    nimbus_lang_front::validate::validate(&module).unwrap();
    module
}

fn run(m: &Module, g: &ShaderGlobals, budget: u64) -> ShaderResult {
    let opts = InterpOptions { loop_budget: budget, ..InterpOptions::default() };
    interp::run_shader(m, &ShaderInputs::defaults(), g, &opts).unwrap_or_else(|e| panic!("{e}"))
}

fn globals() -> Vec<ShaderGlobals> {
    [(0.0, 0.0), (0.25, 0.75), (-1.5, 2.0), (3.0, -0.5)]
        .iter()
        .map(|&(u, v)| ShaderGlobals { u, v, P: [u, v, u - v], ..Default::default() })
        .collect()
}

/// Optimizes `before`, checks the golden text of both dumps, and that both
/// evaluate alike. Returns the stats.
fn golden(name: &str, before: &Module) -> OptStats {
    let mut after = before.clone();
    let stats = optimize(&mut after);
    nimbus_lang_front::validate::validate(&after).unwrap_or_else(|e| panic!("{name}: invalid {e:#?}"));
    let text = format!(
        "# {name}: before optimization\n{}\n# after optimization\n{}\n# {} -> {} expressions, {} -> {} statements\n",
        nimbus_lang_front::dump::dump_module(before),
        nimbus_lang_front::dump::dump_module(&after),
        stats.expressions_before,
        stats.expressions_after,
        stats.statements_before,
        stats.statements_after,
    );
    golden::assert_golden(&format!("tests/opt_data/{name}.txt"), &text);
    for g in globals() {
        let (a, b) = (run(before, &g, 1000), run(&after, &g, 1000));
        assert_eq!(format!("{:?}", a.outputs), format!("{:?}", b.outputs), "{name}");
        assert_eq!(format!("{:?}", a.ci), format!("{:?}", b.ci), "{name}");
        assert_eq!(a.stats.messages, b.stats.messages, "{name}");
        assert_eq!(a.stats.index_clamps, b.stats.index_clamps, "{name}");
    }
    stats
}

#[test]
fn folds_operators_and_builtins_with_osl_semantics() {
    let m = front_end(
        "fold_arith.osl",
        r#"
shader fold_arith(output float a = 0, output int q = 0, output color c = 0, output float z = 0)
{
    a = 2.0 * 3.0 + sqrt(16.0);
    q = 7 / 2 + (-7) % 3 + 5 / 0 + (-7) / 2;
    c = color(1, 2, 3) * 0.5 / 0.0;
    z = u * 1.0 - 0.0;
}
"#,
    );
    let stats = golden("fold_arith", &m);
    assert!(stats.folded_constants >= 8, "{stats:?}");
    assert!(stats.aliased >= 2, "{stats:?}");
    // The folded values are the interpreter's: 7/2 + -7%3 + 5/0 + -7/2 = 3 - 1 + 0 - 3.
    let r = run(&m, &ShaderGlobals::default(), 10);
    assert_eq!(r.output("q"), Some(&Value::Int(-1)));
    assert_eq!(r.output("c"), Some(&Value::Triple([0.0; 3])));
}

#[test]
fn folds_branches_dead_loops_and_unreachable_code() {
    let m = front_end(
        "fold_branches.osl",
        r#"
float unused_after_folding(float x) { return x * 2; }

shader fold_branches(output float a = 0, output float b = 0)
{
    if (1 < 2) {
        a = u;
    } else {
        a = unused_after_folding(v);
    }
    for (int i = 0; 0; i++) {
        b += 1;
    }
    while (0) {
        b += 2;
    }
    if (v > 0) {
        b = 3;
        return;
        b = 4;
    }
    b = b + 5;
}
"#,
    );
    let stats = golden("fold_branches", &m);
    assert!(stats.folded_branches >= 3, "{stats:?}");
    assert_eq!(stats.removed_functions, 1, "{stats:?}");
}

#[test]
fn forwards_once_assigned_locals_and_removes_dead_ones() {
    let m = front_end(
        "forwarding.osl",
        r#"
shader forwarding(output float a = 0, output color c = 0)
{
    float k = 3;
    float x = u * k;
    float dead = sin(v);
    color tint = color(0.5, x, 2);
    float y = x + tint[1] + tint.b;
    a = y;
    c = tint;
}
"#,
    );
    let stats = golden("forwarding", &m);
    assert!(stats.forwarded_loads >= 5, "{stats:?}");
    assert!(stats.removed_locals >= 5, "{stats:?}");
}

#[test]
fn specialization_folds_instance_values() {
    let source = r#"
shader spec(float gain = 0.5, int mode = 0, color tint = color(1, 0, 0), output float out = 0)
{
    if (mode == 1) {
        out = u * gain * tint[1];
    } else {
        out = v * gain + tint.r;
    }
}
"#;
    let mut m = front_end("spec.osl", source);
    specialize(
        &mut m,
        &[("mode".into(), Literal::Int(1)), ("tint".into(), Literal::Triple([0.0, 2.0, 4.0]))],
    )
    .unwrap();
    nimbus_lang_front::validate::validate(&m).unwrap();
    let stats = golden("specialize", &m);
    assert_eq!(stats.folded_branches, 1, "{stats:?}");
    // Same as the original with those inputs.
    let orig = front_end("spec.osl", source);
    let inputs = ShaderInputs::defaults()
        .with(&orig, "mode", Value::Int(1))
        .unwrap()
        .with(&orig, "tint", Value::Triple([0.0, 2.0, 4.0]))
        .unwrap();
    let mut opt = m.clone();
    optimize(&mut opt);
    for g in globals() {
        let a = interp::run_shader(&orig, &inputs, &g, &InterpOptions::default()).unwrap();
        let b = run(&opt, &g, 1000);
        assert_eq!(format!("{:?}", a.outputs), format!("{:?}", b.outputs));
    }
}

#[test]
fn specialized_outputs_keep_their_initial_value_and_body_writes() {
    let source = r#"
shader outs(output float acc = 1, output float untouched = 2)
{
    acc += u;
}
"#;
    let orig = front_end("outs.osl", source);
    let mut m = orig.clone();
    specialize(&mut m, &[("acc".into(), Literal::Float(10.0)), ("untouched".into(), Literal::Float(7.0))])
        .unwrap();
    optimize(&mut m);
    nimbus_lang_front::validate::validate(&m).unwrap();
    let g = ShaderGlobals { u: 0.5, ..Default::default() };
    let r = run(&m, &g, 10);
    assert_eq!(r.output("acc"), Some(&Value::Float(10.5)));
    assert_eq!(r.output("untouched"), Some(&Value::Float(7.0)));
    let inputs = ShaderInputs::defaults()
        .with(&orig, "acc", Value::Float(10.0))
        .unwrap()
        .with(&orig, "untouched", Value::Float(7.0))
        .unwrap();
    let a = interp::run_shader(&orig, &inputs, &g, &InterpOptions::default()).unwrap();
    assert_eq!(a.outputs, r.outputs);
}

#[test]
fn specialization_errors_name_the_parameter_and_change_nothing() {
    let source = r#"
shader errs(float k[] = {1, 2, 3}, float f = 1, output float out = 0)
{
    out = k[1] + f + arraylength(k);
}
"#;
    let orig = front_end("errs.osl", source);
    let err = |values: Vec<(String, Literal)>| {
        let mut m = orig.clone();
        let e = specialize(&mut m, &values).unwrap_err();
        assert_eq!(
            nimbus_lang_front::dump::dump_module(&m),
            nimbus_lang_front::dump::dump_module(&orig),
            "{e}"
        );
        e
    };
    let e = err(vec![("nope".into(), Literal::Float(1.0))]);
    assert!(e.contains("has no parameter `nope`"), "{e}");
    let e = err(vec![("f".into(), Literal::Float(1.0)), ("f".into(), Literal::Float(2.0))]);
    assert!(e.contains("`f`") && e.contains("twice"), "{e}");
    let e = err(vec![("f".into(), Literal::Int(1))]);
    assert!(e.contains("does not fit parameter `f`"), "{e}");
    let e = err(vec![("k".into(), Literal::Aggregate(vec![Literal::Float(1.0); 5]))]);
    assert!(e.contains("unsized array") && e.contains("3 elements") && e.contains("5 elements"), "{e}");
    // The checked length works, and `arraylength` stays what the checker folded.
    let mut m = orig.clone();
    let k = Literal::Aggregate(vec![Literal::Float(4.0), Literal::Float(5.0), Literal::Float(6.0)]);
    specialize(&mut m, &[("k".into(), k)]).unwrap();
    optimize(&mut m);
    let r = run(&m, &ShaderGlobals::default(), 10);
    assert_eq!(r.output("out"), Some(&Value::Float(5.0 + 1.0 + 3.0)));
}

#[test]
fn an_infinite_loop_still_stops_on_its_budget() {
    let m = front_end(
        "spin.osl",
        r#"
shader spin(output float x = 0)
{
    while (1 > 0) {
        x += 1;
        if (0) break;
    }
    x = -1;
}
"#,
    );
    let mut opt = m.clone();
    let stats = optimize(&mut opt);
    nimbus_lang_front::validate::validate(&opt).unwrap();
    assert!(stats.folded_branches >= 1, "{stats:?}");
    for budget in [1, 10, 1000] {
        let (a, b) =
            (run(&m, &ShaderGlobals::default(), budget), run(&opt, &ShaderGlobals::default(), budget));
        assert!(a.stats.budget_stopped && b.stats.budget_stopped, "budget {budget}");
        assert_eq!(a.outputs, b.outputs, "budget {budget}");
        assert_eq!(b.output("x"), Some(&Value::Float(budget as f32)));
        assert_eq!(a.stats.loop_iterations, b.stats.loop_iterations);
    }
}

#[test]
fn invalid_input_is_left_unchanged() {
    let mut m = front_end("ok.osl", "shader ok(output float a = 0) { a = 1 + 2; }");
    let sh = m.shader.unwrap();
    m.functions[sh].expr_types.pop();
    let before = format!("{m:?}");
    let stats = optimize(&mut m);
    assert!(stats.input_invalid);
    assert_eq!(format!("{m:?}"), before);
    assert!(specialize(&mut m, &[]).unwrap_err().contains("not valid IR"));
}

#[test]
fn inlines_calls_with_outputs_results_and_fresh_locals() {
    let m = front_end(
        "inline.osl",
        r#"
float acc(float x) { float s; s += x; return s; }
void nudge(output float a, float d) { a += d; a *= 0.5; }

shader inl(output float a = 0, output float b = 0)
{
    float t = u;
    for (int i = 0; i < 3; i++) {
        b += acc(t);
    }
    nudge(t, 2);
    a = t;
}
"#,
    );
    let stats = golden("inline", &m);
    assert_eq!(stats.inlined_calls, 2, "{stats:?}");
    assert_eq!(stats.removed_functions, 2, "{stats:?}");
    let r = run(&m, &ShaderGlobals { u: 1.0, ..Default::default() }, 100);
    assert_eq!(r.output("a"), Some(&Value::Float(1.5)));
    assert_eq!(r.output("b"), Some(&Value::Float(3.0)));
}

#[test]
fn recursion_is_inlined_a_bounded_number_of_times() {
    use nimbus_lang_front::ir::{BinaryOp, Handle};
    use nimbus_lang_front::types::Type;
    // f(x) = f(x + 1): not OSL (no recursion), but valid IR.
    let mut f = FnBuilder::user("f", Type::FLOAT);
    let x = f.arg("x", Type::FLOAT, false);
    let px = f.arg_ptr(x);
    let xv = f.load(px);
    let one = f.float(1.0);
    let next = f.bin(BinaryOp::Add, xv, one);
    let r = f.call(Handle::from_index(0), &[next], Some(Type::FLOAT)).unwrap();
    f.ret(Some(r));
    let mut s = FnBuilder::shader("rec");
    let out = s.arg("out", Type::FLOAT, true);
    let po = s.arg_ptr(out);
    let two = s.float(2.0);
    let r = s.call(Handle::from_index(0), &[two], Some(Type::FLOAT)).unwrap();
    s.store(po, r);
    let mut m = module_of(vec![f.finish(), s.finish()]);
    nimbus_lang_front::validate::validate(&m).unwrap();
    let stats = optimize(&mut m);
    nimbus_lang_front::validate::validate(&m).unwrap_or_else(|e| panic!("{e:#?}"));
    assert_eq!(stats.inlined_calls, nimbus_lang_transform::opt::inline::MAX_INLINED_CALLS, "{stats:?}");
    // Both versions end in the interpreter's call-depth error, not a hang.
    let e = interp::run_shader(
        &m,
        &ShaderInputs::defaults(),
        &ShaderGlobals::default(),
        &InterpOptions::default(),
    );
    assert!(e.is_err_and(|e| e.message.contains("call depth")));
}

#[test]
fn inlines_callees_with_early_returns() {
    // A guard (`if (c) return; rest` takes the rest into the other
    // branch, no flag), a return inside a loop (a `returned` flag and a
    // break), returns in both branches of an `if` (the flag guards the
    // rest), and a void callee's early return.
    let m = front_end(
        "inline_returns.osl",
        r#"
float guard(float x) { if (!(x > 0.0)) return 0.0; return x * 2.0; }
float scan(float x, int n)
{
    for (int i = 0; i < n; i++) {
        if (x < i)
            return i;
    }
    return -1.0;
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
void clip(output float v) { if (v <= 1.0) return; v = 1.0; }

shader inline_returns(output float a = 0, output float b = 0, output float c = 0, output float d = 0)
{
    a = guard(u - 0.5);
    b = scan(v * 4.0, 3 + int(u));
    c = mixed(u * 2.0) + mixed(v);
    d = v * 2.0;
    clip(d);
}
"#,
    );
    let stats = golden("inline_returns", &m);
    assert_eq!(stats.inlined_calls, 5, "{stats:?}");
    assert_eq!(stats.removed_functions, 4, "{stats:?}");
}

#[test]
fn unrolls_counted_loops() {
    // Literal bounds: unrolled, the counter a literal in each copy and its
    // exit value stored after (read by `k`); one with a `break` of its own
    // sits in a loop that runs once. A loop that writes its counter, one
    // with a `continue` and one with a varying bound stay loops.
    let m = front_end(
        "unroll.osl",
        r#"
shader unroll(output float a = 0, output int k = 0, output float b = 0, output float c = 0,
              output float d = 0)
{
    color col = color(u, v, 0.5);
    int i;
    for (i = 0; i < 3; i++)
        a += col[i] * (i + 1);
    k = i;
    for (int j = 4; j > 0; j -= 2) {
        if (u * j > 1.0)
            break;
        b += j;
    }
    for (int m = 0; m < 4; m++) {
        if (v > 0.5)
            m++;
        c += 1;
    }
    for (int m = 0; m < 3; m++) {
        if (m == 1)
            continue;
        d += col[m];
    }
    for (int m = 0; m < int(u * 4.0); m++)
        d += 1;
}
"#,
    );
    let stats = golden("unroll", &m);
    assert_eq!(stats.unrolled_loops, 2, "{stats:?}");
}
