//! The reference interpreter on hand-built IR: every construct of `ir.rs`,
//! with OSL's semantics pinned. Every module is validated before it runs.

use crate::support::interp::*;
use nimbus_lang_exec::closure::ClosureValue;
use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::{BinaryOp, ClosureKind, Expression, Global, Statement, UnaryOp};
use nimbus_lang_front::types::{BaseType, StructId, Type};

/// `output int q = a / b; output int r = a % b;` for params a, b.
fn divmod_module() -> nimbus_lang_front::ir::Module {
    let mut b = FnBuilder::shader("divmod");
    let a = b.arg("a", Type::INT, false);
    let bb = b.arg("b", Type::INT, false);
    let q = b.arg("q", Type::INT, true);
    let r = b.arg("r", Type::INT, true);
    let (pa, pb, pq, pr) = (b.arg_ptr(a), b.arg_ptr(bb), b.arg_ptr(q), b.arg_ptr(r));
    let va = b.load(pa);
    let vb = b.load(pb);
    let d = b.bin(BinaryOp::Div, va, vb);
    let m = b.bin(BinaryOp::Mod, va, vb);
    b.store(pq, d);
    b.store(pr, m);
    module_of(vec![b.finish()])
}

#[test]
fn integer_division_truncates_and_remainder_takes_the_dividend_sign() {
    let m = divmod_module();
    // (a, b, a/b, a%b) as OSL computes them (SDiv / SRem, x/0 = x%0 = 0).
    let cases = [(7, 2, 3, 1), (-7, 2, -3, -1), (7, -2, -3, 1), (-7, -2, 3, -1), (5, 0, 0, 0), (-5, 0, 0, 0)];
    for (a, bv, q, r) in cases {
        let inputs = ShaderInputs::defaults()
            .with(&m, "a", Value::Int(a))
            .unwrap()
            .with(&m, "b", Value::Int(bv))
            .unwrap();
        let res = run(&m, &inputs);
        assert_eq!(out(&res, "q"), &Value::Int(q), "{a} / {bv}");
        assert_eq!(out(&res, "r"), &Value::Int(r), "{a} % {bv}");
    }
}

#[test]
fn float_division_by_zero_is_zero_and_float_promotes_to_triple() {
    let mut b = FnBuilder::shader("promote");
    let o = b.arg("o", Type::COLOR, true);
    let z = b.arg("z", Type::FLOAT, true);
    let one = b.float(1.0);
    let zero = b.float(0.0);
    let dz = b.bin(BinaryOp::Div, one, zero);
    let pz = b.arg_ptr(z);
    b.store(pz, dz);
    // color(0.5) + color(1, 2, 3): the float is splatted by Convert.
    let half = b.float(0.5);
    let splat = b.convert(half, Type::COLOR);
    let c = b.triple([1.0, 2.0, 3.0], Type::COLOR);
    let sum = b.bin(BinaryOp::Add, splat, c);
    let po = b.arg_ptr(o);
    b.store(po, sum);
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    assert_eq!(out(&res, "z"), &Value::Float(0.0));
    assert_eq!(out(&res, "o"), &Value::Triple([1.5, 2.5, 3.5]));
    assert_eq!(res.stats.nan_results, 0);
}

#[test]
fn float_to_int_conversion_truncates_toward_zero() {
    let mut b = FnBuilder::shader("f2i");
    let o = b.arg("o", Type::INT, true);
    let x = b.float(-2.75);
    let i = b.convert(x, Type::INT);
    let neg = b.un(UnaryOp::Negate, i);
    let po = b.arg_ptr(o);
    b.store(po, neg);
    let m = module_of(vec![b.finish()]);
    assert_eq!(out(&run(&m, &ShaderInputs::defaults()), "o"), &Value::Int(2));
}

#[test]
fn component_assignment_and_clamped_dynamic_indices() {
    // color c = 0; c[1] = 5; c.b = 7; c[idx] = 9 (idx = 10 clamps to 2);
    // output float got = c[-3] (clamps to 0).
    let mut b = FnBuilder::shader("components");
    let idx = b.arg("idx", Type::INT, false);
    let o = b.arg("o", Type::COLOR, true);
    let got = b.arg("got", Type::FLOAT, true);
    let c = b.local("c", Type::COLOR);
    let pc = b.local_ptr(c);
    let one = b.int(1);
    let five = b.float(5.0);
    let c1 = b.index(pc, one, Type::FLOAT, true);
    b.store(c1, five);
    let seven = b.float(7.0);
    let cb = b.field(pc, 2, Type::FLOAT, true);
    b.store(cb, seven);
    let pidx = b.arg_ptr(idx);
    let vidx = b.load(pidx);
    let nine = b.float(9.0);
    let cdyn = b.index(pc, vidx, Type::FLOAT, true);
    b.store(cdyn, nine);
    let cv = b.load(pc);
    let po = b.arg_ptr(o);
    b.store(po, cv);
    let m3 = b.int(-3);
    let first = b.index(cv, m3, Type::FLOAT, false);
    let pg = b.arg_ptr(got);
    b.store(pg, first);
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults().with(&m, "idx", Value::Int(10)).unwrap());
    assert_eq!(out(&res, "o"), &Value::Triple([0.0, 5.0, 9.0]));
    assert_eq!(out(&res, "got"), &Value::Float(0.0));
    assert_eq!(res.stats.index_clamps, 2);
    // In range: no clamps.
    let res = run(&m, &ShaderInputs::defaults().with(&m, "idx", Value::Int(0)).unwrap());
    assert_eq!(out(&res, "o"), &Value::Triple([9.0, 5.0, 7.0]));
    assert_eq!(res.stats.index_clamps, 1);
}

#[test]
fn arrays_structs_and_aggregate_params() {
    // struct S { float w; color c; }; float k[3] param;
    // S s; s.c = color(k[0], k[1], k[2]); s.w = k[2]; outputs s.w and s.c.
    let mut b = FnBuilder::shader("aggregates");
    let k = b.arg("k", Type::array_of(BaseType::Float, 3), false);
    let ow = b.arg("w", Type::FLOAT, true);
    let oc = b.arg("c", Type::COLOR, true);
    let sty = Type::scalar(BaseType::Struct(StructId(0)));
    let s = b.local("s", sty);
    let pk = b.arg_ptr(k);
    let kv = b.load(pk);
    let parts: Vec<_> = (0..3).map(|i| b.field(kv, i, Type::FLOAT, false)).collect();
    let col = b.compose(&parts, Type::COLOR);
    let ps = b.local_ptr(s);
    let psc = b.field(ps, 1, Type::COLOR, true);
    b.store(psc, col);
    let psw = b.field(ps, 0, Type::FLOAT, true);
    b.store(psw, parts[2]);
    let sv = b.load(ps);
    let w = b.field(sv, 0, Type::FLOAT, false);
    let c = b.field(sv, 1, Type::COLOR, false);
    let (pw, pcc) = (b.arg_ptr(ow), b.arg_ptr(oc));
    b.store(pw, w);
    b.store(pcc, c);
    let mut m = module_of(vec![b.finish()]);
    m.structs.push(nimbus_lang_front::ir::StructDef {
        name: "S".into(),
        fields: vec![
            nimbus_lang_front::ir::StructFieldDef { name: "w".into(), ty: Type::FLOAT },
            nimbus_lang_front::ir::StructFieldDef { name: "c".into(), ty: Type::COLOR },
        ],
        span: Default::default(),
    });
    let k = Value::Aggregate(vec![Value::Float(1.0), Value::Float(2.0), Value::Float(3.0)]);
    let res = run(&m, &ShaderInputs::defaults().with(&m, "k", k).unwrap());
    assert_eq!(out(&res, "w"), &Value::Float(3.0));
    assert_eq!(out(&res, "c"), &Value::Triple([1.0, 2.0, 3.0]));
    // A value of the wrong shape for a parameter is an error, not a guess.
    let bad = ShaderInputs::defaults().with(&m, "k", Value::Float(1.0)).unwrap();
    let err = interp::run_shader(&m, &bad, &ShaderGlobals::default(), &InterpOptions::default()).unwrap_err();
    assert!(err.message.contains("parameter `k`"), "{err}");
}

#[test]
fn matrices_multiply_divide_and_index() {
    // A = matrix(2) with a translation; A / A == identity; (A*A)[3][0] = 2*tx*... check.
    let mut b = FnBuilder::shader("matrices");
    let oq = b.arg("q", Type::MATRIX, true);
    let oe = b.arg("e", Type::FLOAT, true);
    let mut a = [0.0f32; 16];
    a[0] = 2.0;
    a[5] = 2.0;
    a[10] = 2.0;
    a[15] = 1.0;
    a[12] = 3.0; // translation x
    let am = b.raw(Expression::Literal(nimbus_lang_front::ir::Literal::Matrix(a)), Type::MATRIX);
    let q = b.bin(BinaryOp::Div, am, am);
    let pq = b.arg_ptr(oq);
    b.store(pq, q);
    let sq = b.bin(BinaryOp::Mul, am, am);
    let (r, c) = (b.int(3), b.int(0));
    let e = b.emit(Expression::AccessMatrix { base: sq, row: r, col: c }, Type::FLOAT);
    let pe = b.arg_ptr(oe);
    b.store(pe, e);
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    let Value::Matrix(q) = out(&res, "q") else { panic!() };
    for (i, x) in q.iter().enumerate() {
        assert!((x - interp::IDENTITY[i]).abs() < 1e-6, "element {i} = {x}");
    }
    // Row-vector convention: (A*A) translation = t*S + t = 3*2 + 3.
    assert_eq!(out(&res, "e"), &Value::Float(9.0));
}

/// `for (i = 0; i < n; i++) { if (i == stop) break; if (i % 2) continue; sum += i; }`
fn loop_module() -> nimbus_lang_front::ir::Module {
    let mut b = FnBuilder::shader("loops");
    let n = b.arg("n", Type::INT, false);
    let stop = b.arg("stop", Type::INT, false);
    let sum = b.arg("sum", Type::INT, true);
    let i = b.local("i", Type::INT);
    let pi = b.local_ptr(i);
    let zero = b.int(0);
    b.store(pi, zero);
    let (pn, pstop, psum) = (b.arg_ptr(n), b.arg_ptr(stop), b.arg_ptr(sum));
    let one = b.int(1);
    let two = b.int(2);
    b.loop_(
        |b| {
            let iv = b.load(pi);
            let nv = b.load(pn);
            let lt = b.bin(BinaryOp::Lt, iv, nv);
            let not = b.un(UnaryOp::Not, lt);
            b.if_(not, |b| b.brk(), |_| {});
            let sv = b.load(pstop);
            let eq = b.bin(BinaryOp::Eq, iv, sv);
            b.if_(eq, |b| b.brk(), |_| {});
            let odd = b.bin(BinaryOp::Mod, iv, two);
            b.if_(odd, |b| b.cont(), |_| {});
            let s = b.load(psum);
            let s2 = b.bin(BinaryOp::Add, s, iv);
            b.store(psum, s2);
        },
        |b| {
            let iv = b.load(pi);
            let inc = b.bin(BinaryOp::Add, iv, one);
            b.store(pi, inc);
            None
        },
    );
    module_of(vec![b.finish()])
}

#[test]
fn loops_with_break_and_continue() {
    let m = loop_module();
    let run_n = |n: i32, stop: i32| {
        let inputs = ShaderInputs::defaults()
            .with(&m, "n", Value::Int(n))
            .unwrap()
            .with(&m, "stop", Value::Int(stop))
            .unwrap();
        run(&m, &inputs)
    };
    // Brute-force reference.
    for (n, stop) in [(10, -1), (10, 7), (0, -1), (25, 100), (6, 0)] {
        let expected: i32 = (0..n).take_while(|&i| i != stop).filter(|i| i % 2 == 0).sum();
        let res = run_n(n, stop);
        assert_eq!(out(&res, "sum"), &Value::Int(expected), "n={n} stop={stop}");
        assert!(!res.stats.budget_stopped);
    }
    // Iterations spent: one per body entry, including the one that breaks.
    assert_eq!(run_n(10, -1).stats.loop_iterations, 11);
}

#[test]
fn do_while_uses_break_if_after_continuing() {
    // i = 0; do { i += 3 } while (i < 10);  -> 12 after 4 iterations.
    let mut b = FnBuilder::shader("dowhile");
    let o = b.arg("o", Type::INT, true);
    let po = b.arg_ptr(o);
    let three = b.int(3);
    let ten = b.int(10);
    b.loop_(
        |b| {
            let v = b.load(po);
            let v2 = b.bin(BinaryOp::Add, v, three);
            b.store(po, v2);
        },
        |b| {
            let v = b.load(po);
            let lt = b.bin(BinaryOp::Lt, v, ten);
            Some(b.un(UnaryOp::Not, lt))
        },
    );
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    assert_eq!(out(&res, "o"), &Value::Int(12));
    assert_eq!(res.stats.loop_iterations, 4);
}

#[test]
fn an_infinite_loop_stops_at_the_budget_and_keeps_outputs() {
    // o = 1; loop { o = o + 1 }  (never breaks); Ci stays what it was.
    let mut b = FnBuilder::shader("forever");
    let o = b.arg("o", Type::INT, true);
    let po = b.arg_ptr(o);
    let one = b.int(1);
    b.store(po, one);
    let ci = b.global(Global::Ci);
    let em = b.closure(ClosureKind::Emission, &[]);
    b.store(ci, em);
    b.loop_(
        |b| {
            let v = b.load(po);
            let v2 = b.bin(BinaryOp::Add, v, one);
            b.store(po, v2);
        },
        |_| None,
    );
    // Never reached.
    let two = b.int(-100);
    b.store(po, two);
    let m = module_of(vec![b.finish()]);
    let opts = InterpOptions { loop_budget: 1000, ..InterpOptions::default() };
    let res = run_with(&m, &ShaderInputs::defaults(), &ShaderGlobals::default(), &opts);
    assert!(res.stats.budget_stopped);
    assert_eq!(res.stats.loop_iterations, 1000);
    assert_eq!(out(&res, "o"), &Value::Int(1001));
    assert_eq!(res.ci, ClosureValue::emission());
    assert!(res.stats.messages.iter().any(|m| m.text.contains("budget") && m.shader == "forever"));
}

#[test]
fn emitted_values_are_fixed_until_their_emit_runs_again() {
    // x = 1; v = load x; x = 5; o1 = v (still 1); loop twice re-emitting load.
    let mut b = FnBuilder::shader("emit_caching");
    let o1 = b.arg("o1", Type::INT, true);
    let o2 = b.arg("o2", Type::INT, true);
    let x = b.local("x", Type::INT);
    let px = b.local_ptr(x);
    let one = b.int(1);
    b.store(px, one);
    let v = b.load(px);
    let five = b.int(5);
    b.store(px, five);
    let po1 = b.arg_ptr(o1);
    b.store(po1, v);
    // o2 accumulates x twice through a loop whose Load is re-evaluated.
    let po2 = b.arg_ptr(o2);
    let count = b.local("count", Type::INT);
    let pcount = b.local_ptr(count);
    let two = b.int(2);
    b.loop_(
        |b| {
            let xv = b.load(px);
            let acc = b.load(po2);
            let s = b.bin(BinaryOp::Add, acc, xv);
            b.store(po2, s);
            let x2 = b.bin(BinaryOp::Add, xv, one);
            b.store(px, x2);
            let c = b.load(pcount);
            let c2 = b.bin(BinaryOp::Add, c, one);
            b.store(pcount, c2);
        },
        |b| {
            let c = b.load(pcount);
            Some(b.bin(BinaryOp::Ge, c, two))
        },
    );
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    assert_eq!(out(&res, "o1"), &Value::Int(1));
    assert_eq!(out(&res, "o2"), &Value::Int(5 + 6));
}

#[test]
fn user_functions_copy_outputs_back_and_return_values() {
    // float twice(float x, output float y) { y = y + x; return 2 * x; }
    let mut f = FnBuilder::user("twice", Type::FLOAT);
    let x = f.arg("x", Type::FLOAT, false);
    let y = f.arg("y", Type::FLOAT, true);
    let (px, py) = (f.arg_ptr(x), f.arg_ptr(y));
    let xv = f.load(px);
    let yv = f.load(py);
    let s = f.bin(BinaryOp::Add, yv, xv);
    f.store(py, s);
    let two = f.float(2.0);
    let r = f.bin(BinaryOp::Mul, two, xv);
    f.ret(Some(r));
    // Writing the input parameter's storage inside the callee must not leak
    // to the caller (copy-in).
    let twice = f.finish();

    let mut b = FnBuilder::shader("caller");
    let o = b.arg("o", Type::FLOAT, true);
    let acc = b.arg("acc", Type::FLOAT, true);
    let pacc = b.arg_ptr(acc);
    let ten = b.float(10.0);
    b.store(pacc, ten);
    let three = b.float(3.0);
    let fh = nimbus_lang_front::ir::Handle::from_index(0);
    let res1 = b.call(fh, &[three, pacc], Some(Type::FLOAT)).unwrap();
    let res2 = b.call(fh, &[res1, pacc], Some(Type::FLOAT)).unwrap();
    let po = b.arg_ptr(o);
    b.store(po, res2);
    let m = module_of(vec![twice, b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    assert_eq!(out(&res, "o"), &Value::Float(12.0));
    assert_eq!(out(&res, "acc"), &Value::Float(10.0 + 3.0 + 6.0));
}

#[test]
fn closures_scale_add_and_merge_lobes() {
    // Ci = emission() * color(1,2,3) + absorption() * 0.5
    //    + henyey_greenstein(0.3) * 2 + isotropic() + henyey_greenstein(0.3)
    let mut b = FnBuilder::shader("closures");
    let em = b.closure(ClosureKind::Emission, &[]);
    let w = b.triple([1.0, 2.0, 3.0], Type::COLOR);
    let em_w = b.closure_mul(em, w);
    let ab = b.closure(ClosureKind::Absorption, &[]);
    let half = b.float(0.5);
    let ab_w = b.closure_mul(ab, half);
    let g = b.float(0.3);
    let hg = b.closure(ClosureKind::HenyeyGreenstein, &[g]);
    let two = b.float(2.0);
    let hg2 = b.closure_mul(hg, two);
    let iso = b.closure(ClosureKind::Isotropic, &[]);
    let s1 = b.closure_add(em_w, ab_w);
    let s2 = b.closure_add(s1, hg2);
    let s3 = b.closure_add(s2, iso);
    let s4 = b.closure_add(s3, hg);
    let ci = b.global(Global::Ci);
    b.store(ci, s4);
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    assert_eq!(res.ci.emission, [1.0, 2.0, 3.0]);
    assert_eq!(res.ci.sigma_a, [0.5; 3]);
    assert_eq!(res.ci.lobe_count, 2);
    assert_eq!(res.ci.lobes[0].g, 0.3);
    assert_eq!(res.ci.lobes[0].sigma_s, [3.0; 3]);
    assert_eq!(res.ci.lobes[1].g, 0.0);
    assert_eq!(res.ci.sigma_t(), [4.5; 3]);
}

#[test]
fn anisotropic_vdf_splits_extinction_into_absorption_and_scattering() {
    let mut b = FnBuilder::shader("vdf");
    let albedo = b.triple([0.8, 0.5, 0.0], Type::COLOR);
    let ext = b.triple([10.0, 10.0, 4.0], Type::COLOR);
    let g = b.float(-0.2);
    let c = b.closure(ClosureKind::AnisotropicVdf, &[albedo, ext, g]);
    let ci = b.global(Global::Ci);
    b.store(ci, c);
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    assert_eq!(res.ci.sigma_s(), [8.0, 5.0, 0.0]);
    assert_eq!(res.ci.sigma_a, [2.0, 5.0, 4.0]);
    assert_eq!(res.ci.lobes[0].g, -0.2);
}

#[test]
fn parameter_defaults_run_in_order_and_may_read_earlier_params() {
    // float a = 2; float b = a * 3; output float o = b + 1 (default block
    // of an output); body does nothing.
    let mut b = FnBuilder::shader("defaults");
    let a = b.arg("a", Type::FLOAT, false);
    let bb = b.arg("b", Type::FLOAT, false);
    let o = b.arg("o", Type::FLOAT, true);
    let (pa, pb, po) = (b.arg_ptr(a), b.arg_ptr(bb), b.arg_ptr(o));
    let two = b.float(2.0);
    let three = b.float(3.0);
    let one = b.float(1.0);
    b.default_of(a, |b| b.store(pa, two));
    b.default_of(bb, |b| {
        let av = b.load(pa);
        let v = b.bin(BinaryOp::Mul, av, three);
        b.store(pb, v);
    });
    b.default_of(o, |b| {
        let bv = b.load(pb);
        let v = b.bin(BinaryOp::Add, bv, one);
        b.store(po, v);
    });
    let m = module_of(vec![b.finish()]);
    assert_eq!(out(&run(&m, &ShaderInputs::defaults()), "o"), &Value::Float(7.0));
    // An instance value for `a` replaces its default; `b`'s default sees it.
    let res = run(&m, &ShaderInputs::defaults().with(&m, "a", Value::Float(5.0)).unwrap());
    assert_eq!(out(&res, "o"), &Value::Float(16.0));
    // A value for `b` replaces only its default; `a` still takes its own.
    let res = run(&m, &ShaderInputs::defaults().with(&m, "b", Value::Float(-1.0)).unwrap());
    assert_eq!(out(&res, "o"), &Value::Float(0.0));
    assert!(ShaderInputs::defaults().with(&m, "nope", Value::Int(0)).is_err());
}

#[test]
fn globals_are_read_from_shader_globals() {
    // o = P * time + I ; Ci untouched -> null closure.
    let mut b = FnBuilder::shader("globals");
    let o = b.arg("o", Type::POINT, true);
    let p = b.global(Global::P);
    let t = b.global(Global::Time);
    let i = b.global(Global::I);
    let pv = b.load(p);
    let tv = b.load(t);
    let iv = b.load(i);
    let ts = b.convert(tv, Type::POINT);
    let ic = b.convert(iv, Type::POINT);
    let prod = b.bin(BinaryOp::Mul, pv, ts);
    let sum = b.bin(BinaryOp::Add, prod, ic);
    let po = b.arg_ptr(o);
    b.store(po, sum);
    let m = module_of(vec![b.finish()]);
    let globals = ShaderGlobals { P: [1.0, 2.0, 3.0], time: 0.5, I: [0.0, 0.0, -1.0], ..Default::default() };
    let res = run_with(&m, &ShaderInputs::defaults(), &globals, &InterpOptions::default());
    assert_eq!(out(&res, "o"), &Value::Triple([0.5, 1.0, 0.5]));
    assert_eq!(res.ci, ClosureValue::NULL);
}

#[test]
fn select_comparisons_and_logic() {
    // o = (a < b && !(a == 0)) ? color(1) : color(2); also triple equality.
    let mut b = FnBuilder::shader("select");
    let a = b.arg("a", Type::FLOAT, false);
    let o = b.arg("o", Type::COLOR, true);
    let eqo = b.arg("eq", Type::INT, true);
    let pa = b.arg_ptr(a);
    let av = b.load(pa);
    let bv = b.float(1.0);
    let z = b.float(0.0);
    let lt = b.bin(BinaryOp::Lt, av, bv);
    let eq0 = b.bin(BinaryOp::Eq, av, z);
    let neq = b.un(UnaryOp::Not, eq0);
    let both = b.bin(BinaryOp::LogicalAnd, lt, neq);
    let c1 = b.triple([1.0; 3], Type::COLOR);
    let c2 = b.triple([2.0; 3], Type::COLOR);
    let sel = b.emit(Expression::Select { condition: both, accept: c1, reject: c2 }, Type::COLOR);
    let po = b.arg_ptr(o);
    b.store(po, sel);
    let teq = b.bin(BinaryOp::Eq, sel, c1);
    let pe = b.arg_ptr(eqo);
    b.store(pe, teq);
    let m = module_of(vec![b.finish()]);
    for (a, expect) in [(0.5, 1.0), (0.0, 2.0), (3.0, 2.0), (-1.0, 1.0)] {
        let res = run(&m, &ShaderInputs::defaults().with(&m, "a", Value::Float(a)).unwrap());
        assert_eq!(out(&res, "o"), &Value::Triple([expect; 3]), "a = {a}");
        assert_eq!(out(&res, "eq"), &Value::Int((expect == 1.0) as i32));
    }
}

#[test]
fn nan_outputs_are_counted() {
    let mut b = FnBuilder::shader("nan");
    let o = b.arg("o", Type::COLOR, true);
    let n = b.triple([f32::NAN, 1.0, f32::INFINITY], Type::COLOR);
    let po = b.arg_ptr(o);
    b.store(po, n);
    let m = module_of(vec![b.finish()]);
    assert_eq!(run(&m, &ShaderInputs::defaults()).stats.nan_results, 2);
}

#[test]
fn return_in_the_shader_body_ends_the_shader() {
    let mut b = FnBuilder::shader("early");
    let o = b.arg("o", Type::INT, true);
    let po = b.arg_ptr(o);
    let one = b.int(1);
    let two = b.int(2);
    b.store(po, one);
    b.ret(None);
    b.store(po, two);
    let m = module_of(vec![b.finish()]);
    let res = run(&m, &ShaderInputs::defaults());
    assert_eq!(out(&res, "o"), &Value::Int(1));
    assert!(!res.stats.budget_stopped);
}

#[test]
fn malformed_ir_is_an_error_not_a_panic() {
    // A value used without an Emit.
    let mut b = FnBuilder::shader("broken");
    let o = b.arg("o", Type::INT, true);
    let one = b.int(1);
    let sum = b.raw(Expression::Binary { op: BinaryOp::Add, left: one, right: one }, Type::INT);
    let po = b.arg_ptr(o);
    b.store(po, sum);
    let m = module_of(vec![b.finish()]);
    assert!(nimbus_lang_front::validate::validate(&m).is_err());
    let err = interp::run_shader(
        &m,
        &ShaderInputs::defaults(),
        &ShaderGlobals::default(),
        &InterpOptions::default(),
    )
    .unwrap_err();
    assert!(err.message.contains("before it was evaluated"), "{err}");
    // Break outside a loop, with no shader at all.
    let mut b = FnBuilder::shader("nobreak");
    b.push(Statement::Break);
    let mut m = module_of(vec![b.finish()]);
    assert!(nimbus_lang_front::validate::validate(&m).is_err());
    m.shader = None;
    assert!(
        interp::run_shader(
            &m,
            &ShaderInputs::defaults(),
            &ShaderGlobals::default(),
            &InterpOptions::default()
        )
        .is_err()
    );
}

#[test]
fn huge_storage_and_runaway_recursion_are_errors() {
    // A local of 2^31 floats is refused before anything is allocated.
    let mut b = FnBuilder::shader("huge");
    b.local("big", Type::array_of(BaseType::Float, 1 << 31));
    let m = module_of(vec![b.finish()]);
    let err = interp::run_shader(
        &m,
        &ShaderInputs::defaults(),
        &ShaderGlobals::default(),
        &InterpOptions::default(),
    )
    .unwrap_err();
    assert!(err.message.contains("scalars of storage"), "{err}");

    // A function calling itself (OSL forbids recursion; malformed IR must
    // still not overflow the stack).
    let mut f = FnBuilder::user("self_call", Type::VOID);
    f.call(nimbus_lang_front::ir::Handle::from_index(0), &[], None);
    let mut b = FnBuilder::shader("recurse");
    b.call(nimbus_lang_front::ir::Handle::from_index(0), &[], None);
    let m = module_of(vec![f.finish(), b.finish()]);
    let err = interp::run_shader(
        &m,
        &ShaderInputs::defaults(),
        &ShaderGlobals::default(),
        &InterpOptions::default(),
    )
    .unwrap_err();
    assert!(err.message.contains("call depth"), "{err}");
}
