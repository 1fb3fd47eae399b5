//! Every IR construct through the JIT at opt_level none and speed (the two
//! must agree bit for bit, see `common::run_both`), with edge values and
//! analytic answers.

use crate::common::*;
use nimbus_jit::{ExecContext, Jit, JitError, JitOptions, ShaderGlobals};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::ir::{BinaryOp, ClosureKind, Expression, Global, Literal, Statement, UnaryOp};
use nimbus_lang::span::Span;
use nimbus_lang::types::{BaseType, StructId, Type};

const BUDGET: u64 = ExecContext::DEFAULT_LOOP_BUDGET;

fn g() -> ShaderGlobals {
    ShaderGlobals::default()
}

/// `r = a op b` with `a`, `b` runtime parameters of type `ty`.
fn binop(op: BinaryOp, ty: Type, a: Literal, b: Literal) -> (Literal, ExecContext) {
    let mut s = FB::shader("t");
    let pa = s.arg("a", ty, false, None);
    let pb = s.arg("b", ty, false, None);
    let rty = match op {
        BinaryOp::Eq | BinaryOp::Ne | BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge => Type::INT,
        _ => ty,
    };
    let r = s.arg("r", rty, true, None);
    let x = s.load(pa);
    let y = s.load(pb);
    let v = s.bin(op, x, y);
    s.store(r, v);
    let m = module(s, vec![]);
    let res = run_both(&m, &g(), &[Some(a), Some(b)], BUDGET);
    (out(&res, "r").clone(), res.stats)
}

fn int_op(op: BinaryOp, a: i32, b: i32) -> i32 {
    match binop(op, Type::INT, Literal::Int(a), Literal::Int(b)).0 {
        Literal::Int(i) => i,
        l => panic!("{l:?}"),
    }
}

fn float_op(op: BinaryOp, a: f32, b: f32) -> f32 {
    match binop(op, Type::FLOAT, Literal::Float(a), Literal::Float(b)).0 {
        Literal::Float(x) => x,
        l => panic!("{l:?}"),
    }
}

fn float_cmp(op: BinaryOp, a: f32, b: f32) -> i32 {
    match binop(op, Type::FLOAT, Literal::Float(a), Literal::Float(b)).0 {
        Literal::Int(i) => i,
        l => panic!("{l:?}"),
    }
}

#[test]
fn int_arithmetic_wraps_and_never_traps() {
    use BinaryOp::*;
    assert_eq!(int_op(Add, i32::MAX, 1), i32::MIN);
    assert_eq!(int_op(Sub, i32::MIN, 1), i32::MAX);
    assert_eq!(int_op(Mul, 65536, 65536), 0);
    assert_eq!(int_op(Div, 7, 2), 3);
    assert_eq!(int_op(Div, -7, 2), -3, "truncates toward zero");
    assert_eq!(int_op(Div, 7, 0), 0);
    assert_eq!(int_op(Div, i32::MIN, -1), i32::MIN);
    assert_eq!(int_op(Mod, -7, 3), -1, "C remainder has the sign of the dividend");
    assert_eq!(int_op(Mod, 7, -3), 1);
    assert_eq!(int_op(Mod, 7, 0), 0);
    assert_eq!(int_op(Mod, i32::MIN, -1), 0);
    assert_eq!(int_op(Shl, 1, 31), i32::MIN);
    assert_eq!(int_op(Shl, 1, 33), 2, "shift amounts are taken mod 32");
    assert_eq!(int_op(Shr, -8, 1), -4, "arithmetic shift");
    assert_eq!(int_op(BitAnd, 0b1100, 0b1010), 0b1000);
    assert_eq!(int_op(BitOr, 0b1100, 0b1010), 0b1110);
    assert_eq!(int_op(BitXor, 0b1100, 0b1010), 0b0110);
    assert_eq!(int_op(LogicalAnd, 2, 0), 0);
    assert_eq!(int_op(LogicalAnd, 2, -3), 1);
    assert_eq!(int_op(LogicalOr, 0, 0), 0);
    assert_eq!(int_op(LogicalOr, 0, 5), 1);
    for (op, want) in [(Eq, 0), (Ne, 1), (Lt, 1), (Le, 1), (Gt, 0), (Ge, 0)] {
        assert_eq!(int_op(op, -1, 1), want, "{op:?}");
    }
}

#[test]
fn float_arithmetic_edges() {
    use BinaryOp::*;
    assert_eq!(float_op(Add, 0.1, 0.2), 0.1f32 + 0.2f32);
    assert_eq!(float_op(Div, 1.0, 0.0), 0.0);
    assert_eq!(float_op(Div, 1.0, -0.0), 0.0);
    assert_eq!(float_op(Div, f32::NAN, 0.0), 0.0);
    assert_eq!(float_op(Div, 1.0, 4.0), 0.25);
    assert_eq!(float_op(Div, 1.0, f32::INFINITY), 0.0);
    assert!(float_op(Mul, f32::INFINITY, 0.0).is_nan());
    assert_eq!(float_op(Mod, 5.5, 2.0), 1.5);
    assert_eq!(float_op(Mod, -5.5, 2.0), -1.5);
    assert_eq!(float_op(Mod, 5.5, 0.0), 0.0);
    assert_eq!(float_op(Sub, 0.0, 0.0).to_bits(), 0.0f32.to_bits());
    assert_eq!(float_op(Mul, -0.0, 1.0).to_bits(), (-0.0f32).to_bits(), "-0 survives");
    assert_eq!(float_op(Add, f32::MAX, f32::MAX), f32::INFINITY);
    // NaN: only != is true; -0 == +0.
    for (op, want) in [(Eq, 0), (Ne, 1), (Lt, 0), (Le, 0), (Gt, 0), (Ge, 0)] {
        assert_eq!(float_cmp(op, f32::NAN, f32::NAN), want, "{op:?}");
    }
    assert_eq!(float_cmp(Eq, -0.0, 0.0), 1);
    assert_eq!(float_cmp(Lt, f32::NEG_INFINITY, -f32::MAX), 1);
}

#[test]
fn unary_ops_and_conversions() {
    let mut s = FB::shader("t");
    let pi = s.arg("i", Type::INT, false, None);
    let pf = s.arg("f", Type::FLOAT, false, None);
    let neg_i = s.arg("neg_i", Type::INT, true, None);
    let not_i = s.arg("not_i", Type::INT, true, None);
    let bnot_i = s.arg("bnot_i", Type::INT, true, None);
    let neg_f = s.arg("neg_f", Type::FLOAT, true, None);
    let not_f = s.arg("not_f", Type::INT, true, None);
    let f2i = s.arg("f2i", Type::INT, true, None);
    let i2f = s.arg("i2f", Type::FLOAT, true, None);
    let splat = s.arg("splat", Type::COLOR, true, None);
    let i = s.load(pi);
    let f = s.load(pf);
    for (p, v) in [
        (neg_i, s.un(UnaryOp::Negate, i)),
        (not_i, s.un(UnaryOp::Not, i)),
        (bnot_i, s.un(UnaryOp::BitNot, i)),
        (neg_f, s.un(UnaryOp::Negate, f)),
        (not_f, s.un(UnaryOp::Not, f)),
        (f2i, s.convert(f, Type::INT)),
        (i2f, s.convert(i, Type::FLOAT)),
        (splat, s.convert(f, Type::COLOR)),
    ] {
        s.store(p, v);
    }
    let m = module(s, vec![]);
    let run = |i: i32, f: f32| run_both(&m, &g(), &[Some(Literal::Int(i)), Some(Literal::Float(f))], BUDGET);
    let r = run(i32::MIN, -2.75);
    assert_eq!(out_i(&r, "neg_i"), i32::MIN, "negation wraps");
    assert_eq!(out_i(&r, "not_i"), 0);
    assert_eq!(out_i(&r, "bnot_i"), i32::MAX);
    assert_eq!(out_f(&r, "neg_f"), 2.75);
    assert_eq!(out_i(&r, "not_f"), 0);
    assert_eq!(out_i(&r, "f2i"), -2, "truncation toward zero");
    assert_eq!(out_f(&r, "i2f"), i32::MIN as f32);
    assert_eq!(out_t(&r, "splat"), [-2.75; 3]);
    let r = run(0, f32::NAN);
    assert_eq!(out_i(&r, "not_i"), 1);
    assert_eq!(out_i(&r, "not_f"), 0, "NaN is true");
    assert_eq!(out_i(&r, "f2i"), 0, "NaN converts to 0");
    assert_eq!(r.stats.nonfinite_results, 4, "neg_f and the three splat components are NaN");
    let r = run(0, 1e20);
    assert_eq!(out_i(&r, "f2i"), i32::MAX, "saturates");
    let r = run(0, -0.0);
    assert_eq!(out_i(&r, "not_f"), 1, "-0 is false");
    assert_eq!(out_f(&r, "neg_f").to_bits(), 0.0f32.to_bits());
}

#[test]
fn triples_components_and_clamped_dynamic_index() {
    let mut s = FB::shader("t");
    let pc = s.arg("c", Type::COLOR, false, None);
    let pi = s.arg("i", Type::INT, false, None);
    let sum = s.arg("sum", Type::COLOR, true, None);
    let quo = s.arg("quo", Type::COLOR, true, None);
    let comp = s.arg("comp", Type::FLOAT, true, None);
    let eq = s.arg("eq", Type::INT, true, None);
    let y = s.arg("y", Type::FLOAT, true, None);
    let c = s.load(pc);
    let k = s.color([1.0, 0.0, -2.0]);
    let a = s.bin(BinaryOp::Add, c, k);
    s.store(sum, a);
    let d = s.bin(BinaryOp::Div, c, k);
    s.store(quo, d);
    let i = s.load(pi);
    let e = s.index(c, i);
    s.store(comp, e);
    let q = s.bin(BinaryOp::Eq, c, c);
    s.store(eq, q);
    let f1 = s.field(c, 1, Type::FLOAT);
    s.store(y, f1);
    // Store through a clamped dynamic-index pointer into the output.
    let p = s.index(sum, i);
    let z = s.float(100.0);
    s.store(p, z);
    let m = module(s, vec![]);
    let run =
        |i: i32| run_both(&m, &g(), &[Some(Literal::Triple([1.0, 2.0, 3.0])), Some(Literal::Int(i))], BUDGET);
    let r = run(1);
    assert_eq!(out_t(&r, "sum"), [2.0, 100.0, 1.0]);
    assert_eq!(out_t(&r, "quo"), [1.0, 0.0, -1.5], "component-wise safe division");
    assert_eq!(out_f(&r, "comp"), 2.0);
    assert_eq!(out_i(&r, "eq"), 1);
    assert_eq!(out_f(&r, "y"), 2.0);
    assert_eq!(r.stats.index_clamps, 0);
    let r = run(7);
    assert_eq!(out_f(&r, "comp"), 3.0, "clamped to the last component");
    assert_eq!(out_t(&r, "sum"), [2.0, 2.0, 100.0]);
    assert_eq!(r.stats.index_clamps, 2, "one read and one write clamped");
    let r = run(-5);
    assert_eq!(out_f(&r, "comp"), 1.0);
    assert_eq!(r.stats.index_clamps, 2);
}

#[test]
fn arrays_locals_and_aggregate_literals() {
    let arr = Type::array_of(BaseType::Float, 4);
    let mut s = FB::shader("t");
    let pi = s.arg("i", Type::INT, false, None);
    let pk =
        s.arg("k", arr, false, Some(Literal::Aggregate((1..=4).map(|x| Literal::Float(x as f32)).collect())));
    let r_at = s.arg("at", Type::FLOAT, true, None);
    let r_sum = s.arg("sum", Type::FLOAT, true, None);
    let r_copy = s.arg("copy", arr, true, None);
    let a = s.local("a", arr);
    // a = k; a[i] = 10; copy = a; at = a[i+1]; sum = a[0]+..+a[3]
    let kv = s.load(pk);
    s.store(a, kv);
    let i = s.load(pi);
    let p = s.index(a, i);
    let ten = s.float(10.0);
    s.store(p, ten);
    let av = s.load(a);
    s.store(r_copy, av);
    let one = s.int(1);
    let i1 = s.bin(BinaryOp::Add, i, one);
    let e = s.index(av, i1);
    s.store(r_at, e);
    let mut acc = s.float(0.0);
    for k in 0..4 {
        let e = s.field(av, k, Type::FLOAT);
        acc = s.bin(BinaryOp::Add, acc, e);
    }
    s.store(r_sum, acc);
    let m = module(s, vec![]);
    let r = run_both(&m, &g(), &[Some(Literal::Int(1)), None], BUDGET);
    assert_eq!(out(&r, "copy"), &Literal::Aggregate([1.0, 10.0, 3.0, 4.0].map(Literal::Float).to_vec()));
    assert_eq!(out_f(&r, "at"), 3.0);
    assert_eq!(out_f(&r, "sum"), 18.0);
    assert_eq!(r.stats.index_clamps, 0);
    let given = Literal::Aggregate([5.0, 6.0, 7.0, 8.0].map(Literal::Float).to_vec());
    let r = run_both(&m, &g(), &[Some(Literal::Int(99)), Some(given)], BUDGET);
    assert_eq!(out(&r, "copy"), &Literal::Aggregate([5.0, 6.0, 7.0, 10.0].map(Literal::Float).to_vec()));
    assert_eq!(out_f(&r, "at"), 10.0);
    assert_eq!(r.stats.index_clamps, 2);
}

#[test]
fn matrices() {
    let mut s = FB::shader("t");
    let pa = s.arg("a", Type::MATRIX, false, None);
    let pr = s.arg("row", Type::INT, false, None);
    let prod = s.arg("prod", Type::MATRIX, true, None);
    let quot = s.arg("quot", Type::MATRIX, true, None);
    let elem = s.arg("elem", Type::FLOAT, true, None);
    let eq = s.arg("eq", Type::INT, true, None);
    let scaled = s.arg("scaled", Type::MATRIX, true, None);
    let a = s.load(pa);
    let two = s.float(2.0);
    let two_m = s.convert(two, Type::MATRIX);
    let p = s.bin(BinaryOp::Mul, a, two_m);
    s.store(prod, p);
    let q = s.bin(BinaryOp::Div, a, a);
    s.store(quot, q);
    let r = s.load(pr);
    let c = s.int(3);
    let e = s.x(Expression::AccessMatrix { base: a, row: r, col: c }, Type::FLOAT);
    s.store(elem, e);
    let ne = s.bin(BinaryOp::Eq, a, a);
    s.store(eq, ne);
    let sum = s.bin(BinaryOp::Add, a, a);
    let neg = s.un(UnaryOp::Negate, sum);
    s.store(scaled, neg);
    let m = module(s, vec![]);
    let am = [2.0, 0.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 3.0, -1.0, 2.0, 1.0];
    let r = run_both(&m, &g(), &[Some(Literal::Matrix(am)), Some(Literal::Int(9))], BUDGET);
    let Literal::Matrix(p) = out(&r, "prod") else { panic!() };
    let want: Vec<f32> = am.iter().map(|x| x * 2.0).collect();
    assert_eq!(p.to_vec(), want);
    let Literal::Matrix(qm) = out(&r, "quot") else { panic!() };
    for (k, x) in qm.iter().enumerate() {
        assert!((x - if k % 5 == 0 { 1.0 } else { 0.0 }).abs() < 1e-6, "a/a is the identity: {qm:?}");
    }
    assert_eq!(out_f(&r, "elem"), 1.0, "row 9 clamps to 3: m[3][3]");
    assert_eq!(r.stats.index_clamps, 1);
    assert_eq!(out_i(&r, "eq"), 1);
    let Literal::Matrix(n) = out(&r, "scaled") else { panic!() };
    assert_eq!(n[12], -6.0);
}

#[test]
fn structs_compose_field_access_and_field_store() {
    let mut m0 = nimbus_lang::ir::Module::default();
    m0.structs.push(nimbus_lang::ir::StructDef {
        name: "S".into(),
        fields: vec![
            nimbus_lang::ir::StructFieldDef { name: "a".into(), ty: Type::FLOAT },
            nimbus_lang::ir::StructFieldDef { name: "c".into(), ty: Type::COLOR },
            nimbus_lang::ir::StructFieldDef { name: "n".into(), ty: Type::array_of(BaseType::Int, 2) },
        ],
        span: Span::DUMMY,
    });
    let st = Type::scalar(BaseType::Struct(StructId(0)));
    let mut s = FB::shader("t");
    let ra = s.arg("a", Type::FLOAT, true, None);
    let rc = s.arg("c", Type::COLOR, true, None);
    let rn = s.arg("n1", Type::INT, true, None);
    let v = s.local("v", st);
    let f = s.float(1.5);
    let c = s.color([1.0, 2.0, 3.0]);
    let n =
        s.lit(Literal::Aggregate(vec![Literal::Int(7), Literal::Int(8)]), Type::array_of(BaseType::Int, 2));
    let composed = s.compose(&[f, c, n], st);
    s.store(v, composed);
    // v.c[2] = 9
    let vc = s.field(v, 1, Type::COLOR);
    let vc2 = s.field(vc, 2, Type::FLOAT);
    let nine = s.float(9.0);
    s.store(vc2, nine);
    let val = s.load(v);
    let a = s.field(val, 0, Type::FLOAT);
    s.store(ra, a);
    let cc = s.field(val, 1, Type::COLOR);
    s.store(rc, cc);
    let nn = s.field(val, 2, Type::array_of(BaseType::Int, 2));
    let n1 = s.field(nn, 1, Type::INT);
    s.store(rn, n1);
    let mut m = module(s, vec![]);
    m.structs = m0.structs;
    let r = run_both(&m, &g(), &[], BUDGET);
    assert_eq!(out_f(&r, "a"), 1.5);
    assert_eq!(out_t(&r, "c"), [1.0, 2.0, 9.0]);
    assert_eq!(out_i(&r, "n1"), 8);
}

/// sum of i for i in 0..n, skipping 3 (continue), stopping at 7 (break).
#[test]
fn loops_with_break_continue_and_do_while() {
    let mut s = FB::shader("t");
    let pn = s.arg("n", Type::INT, false, None);
    let rsum = s.arg("sum", Type::INT, true, None);
    let rdo = s.arg("dowhile", Type::INT, true, None);
    let acc = s.local("acc", Type::INT);
    let i = s.local("i", Type::INT);
    let zero = s.int(0);
    s.store(i, zero);
    s.loop_(
        |b| {
            let iv = b.load(i);
            let n = b.load(pn);
            let c = b.bin(BinaryOp::Ge, iv, n);
            b.if_(c, |b| b.brk(), |_| {});
            let seven = b.int(7);
            let c7 = b.bin(BinaryOp::Eq, iv, seven);
            b.if_(c7, |b| b.brk(), |_| {});
            let three = b.int(3);
            let c3 = b.bin(BinaryOp::Eq, iv, three);
            b.if_(c3, |b| b.cont(), |_| {});
            let a = b.load(acc);
            let na = b.bin(BinaryOp::Add, a, iv);
            b.store(acc, na);
        },
        |b| {
            let iv = b.load(i);
            let one = b.int(1);
            let n = b.bin(BinaryOp::Add, iv, one);
            b.store(i, n);
            None
        },
    );
    let a = s.load(acc);
    s.store(rsum, a);
    // do { k = k * 2 } while (k < 100): break_if = !(k < 100)
    let k = s.local("k", Type::INT);
    let one = s.int(1);
    s.store(k, one);
    s.loop_(
        |b| {
            let kv = b.load(k);
            let two = b.int(2);
            let d = b.bin(BinaryOp::Mul, kv, two);
            b.store(k, d);
        },
        |b| {
            let kv = b.load(k);
            let h = b.int(100);
            let c = b.bin(BinaryOp::Lt, kv, h);
            Some(b.un(UnaryOp::Not, c))
        },
    );
    let kv = s.load(k);
    s.store(rdo, kv);
    let m = module(s, vec![]);
    for (n, want) in [(0, 0), (3, 1 + 2), (5, 1 + 2 + 4), (100, 1 + 2 + 4 + 5 + 6)] {
        let r = run_both(&m, &g(), &[Some(Literal::Int(n))], BUDGET);
        assert_eq!(out_i(&r, "sum"), want, "n = {n}");
        assert_eq!(out_i(&r, "dowhile"), 128);
        assert_eq!(r.stats.budget_stops, 0);
    }
}

#[test]
fn infinite_loop_stops_on_budget_and_reports() {
    let mut s = FB::shader("t");
    let rc = s.arg("count", Type::INT, true, None);
    s.loop_(
        |b| {
            let c = b.load(rc);
            let one = b.int(1);
            let n = b.bin(BinaryOp::Add, c, one);
            b.store(rc, n);
        },
        |_| None,
    );
    let after = s.int(-1);
    s.store(rc, after);
    let m = module(s, vec![]);
    let r = run_both(&m, &g(), &[], 1000);
    assert_eq!(r.stats.budget_stops, 1);
    assert_eq!(
        out_i(&r, "count"),
        1000,
        "outputs hold their values at the stop; code after the loop did not run"
    );
    // The budget is per evaluation: a second evaluation gets it again.
    let sh = compile(&m, nimbus_jit::OptLevel::Speed);
    let mut ctx = ExecContext::new(10);
    let lay = sh.layout().clone();
    let params = vec![0u32; (lay.params_size as usize).div_ceil(4).max(1)];
    let mut out = vec![0u32; (lay.out_size as usize).div_ceil(4).max(1)];
    let mut ci = ClosureValue::NULL;
    for _ in 0..3 {
        // SAFETY: buffers sized by the layout, 4-byte aligned.
        unsafe {
            (sh.function())(
                &g(),
                params.as_ptr() as *const u8,
                out.as_mut_ptr() as *mut u8,
                &mut ci,
                &mut ctx,
            )
        };
        assert_eq!(out[0], 10);
    }
    assert_eq!(ctx.budget_stops, 3);
}

#[test]
fn early_return_ends_the_shader() {
    let mut s = FB::shader("t");
    let pf = s.arg("f", Type::FLOAT, false, None);
    let r = s.arg("r", Type::FLOAT, true, Some(Literal::Float(-1.0)));
    let f = s.load(pf);
    let z = s.float(0.0);
    let c = s.bin(BinaryOp::Lt, f, z);
    s.if_(c, |b| b.ret(None), |_| {});
    s.store(r, f);
    let m = module(s, vec![]);
    assert_eq!(out_f(&run_both(&m, &g(), &[Some(Literal::Float(-3.0))], BUDGET), "r"), -1.0);
    assert_eq!(out_f(&run_both(&m, &g(), &[Some(Literal::Float(3.0))], BUDGET), "r"), 3.0);
}

#[test]
fn params_defaults_may_read_earlier_params_and_given_values_win() {
    let mut s = FB::shader("t");
    let pa = s.arg("a", Type::FLOAT, false, Some(Literal::Float(2.0)));
    let pb = s.arg_with("b", Type::FLOAT, false, |b, p| {
        let a = b.load(pa);
        let ten = b.float(10.0);
        let v = b.bin(BinaryOp::Mul, a, ten);
        b.store(p, v);
    });
    let r = s.arg("r", Type::FLOAT, true, None);
    let b = s.load(pb);
    s.store(r, b);
    let m = module(s, vec![]);
    assert_eq!(out_f(&run_both(&m, &g(), &[None, None], BUDGET), "r"), 20.0);
    assert_eq!(out_f(&run_both(&m, &g(), &[Some(Literal::Float(3.0)), None], BUDGET), "r"), 30.0);
    assert_eq!(
        out_f(&run_both(&m, &g(), &[Some(Literal::Float(3.0)), Some(Literal::Float(-1.0))], BUDGET), "r"),
        -1.0
    );
}

#[test]
fn globals_are_read_from_the_globals_block() {
    let mut s = FB::shader("t");
    let rp = s.arg("p", Type::POINT, true, None);
    let ru = s.arg("uv", Type::FLOAT, true, None);
    let gp = s.global(Global::P);
    let p = s.load(gp);
    let gi = s.global(Global::I);
    let i = s.load(gi);
    let sum = s.bin(BinaryOp::Add, p, i);
    s.store(rp, sum);
    let gu = s.global(Global::U);
    let u = s.load(gu);
    let gt = s.global(Global::Time);
    let t = s.load(gt);
    let ut = s.bin(BinaryOp::Mul, u, t);
    s.store(ru, ut);
    let m = module(s, vec![]);
    let gl = ShaderGlobals {
        P: [1.0, 2.0, 3.0],
        I: [0.5, 0.5, 0.5],
        u: 3.0,
        time: 0.25,
        ..ShaderGlobals::default()
    };
    let r = run_both(&m, &gl, &[], BUDGET);
    assert_eq!(out_t(&r, "p"), [1.5, 2.5, 3.5]);
    assert_eq!(out_f(&r, "uv"), 0.75);
}

#[test]
fn select_picks_a_side() {
    let mut s = FB::shader("t");
    let pc = s.arg("c", Type::INT, false, None);
    let r = s.arg("r", Type::COLOR, true, None);
    let c = s.load(pc);
    let a = s.color([1.0, 1.0, 1.0]);
    let b = s.color([2.0, 2.0, 2.0]);
    let v = s.x(Expression::Select { condition: c, accept: a, reject: b }, Type::COLOR);
    s.store(r, v);
    let m = module(s, vec![]);
    assert_eq!(out_t(&run_both(&m, &g(), &[Some(Literal::Int(5))], BUDGET), "r"), [1.0; 3]);
    assert_eq!(out_t(&run_both(&m, &g(), &[Some(Literal::Int(0))], BUDGET), "r"), [2.0; 3]);
}

/// `float f(float x, output float y) { y = x * 2; return x + 1; }`
fn user_f() -> nimbus_lang::ir::Function {
    let mut f = FB::user("f", Type::FLOAT);
    let x = f.arg("x", Type::FLOAT, false, None);
    let y = f.arg("y", Type::FLOAT, true, None);
    let xv = f.load(x);
    // Writing an input argument must not affect the caller (copy-in).
    let z = f.float(0.0);
    f.store(x, z);
    let two = f.float(2.0);
    let d = f.bin(BinaryOp::Mul, xv, two);
    f.store(y, d);
    let one = f.float(1.0);
    let r = f.bin(BinaryOp::Add, xv, one);
    f.ret(Some(r));
    f.finish()
}

#[test]
fn user_functions_copy_in_copy_out_and_return() {
    let mut s = FB::shader("t");
    let px = s.arg("x", Type::FLOAT, false, None);
    let ry = s.arg("y", Type::FLOAT, true, None);
    let rr = s.arg("r", Type::FLOAT, true, None);
    let rx = s.arg("x_after", Type::FLOAT, true, None);
    let x = s.load(px);
    let res = s.call(nimbus_lang::ir::Handle::from_index(0), &[x, ry], Some(Type::FLOAT)).unwrap();
    s.store(rr, res);
    let xa = s.load(px);
    s.store(rx, xa);
    let m = module(s, vec![user_f()]);
    let r = run_both(&m, &g(), &[Some(Literal::Float(4.0))], BUDGET);
    assert_eq!(out_f(&r, "y"), 8.0);
    assert_eq!(out_f(&r, "r"), 5.0);
    assert_eq!(out_f(&r, "x_after"), 4.0);
}

#[test]
fn budget_stop_inside_a_callee_stops_the_shader() {
    let mut f = FB::user("spin", Type::VOID);
    f.loop_(|_| {}, |_| None);
    let spin = f.finish();
    let mut s = FB::shader("t");
    let r = s.arg("r", Type::INT, true, Some(Literal::Int(1)));
    s.call(nimbus_lang::ir::Handle::from_index(0), &[], None);
    let two = s.int(2);
    s.store(r, two);
    let m = module(s, vec![spin]);
    let res = run_both(&m, &g(), &[], 500);
    assert_eq!(res.stats.budget_stops, 1);
    assert_eq!(out_i(&res, "r"), 1, "the caller did not continue after the stop");
}

#[test]
fn closures_match_closure_value_methods() {
    let mut s = FB::shader("t");
    let pg = s.arg("g", Type::FLOAT, false, None);
    let gv = s.load(pg);
    let em = s.x(Expression::Closure { kind: ClosureKind::Emission, args: vec![] }, Type::CLOSURE);
    let w = s.color([1.0, 2.0, 3.0]);
    let em_w = s.x(Expression::ClosureMul { closure: em, weight: w }, Type::CLOSURE);
    let hg = s.x(Expression::Closure { kind: ClosureKind::HenyeyGreenstein, args: vec![gv] }, Type::CLOSURE);
    let half = s.float(0.5);
    let hg_w = s.x(Expression::ClosureMul { closure: hg, weight: half }, Type::CLOSURE);
    let ab = s.x(Expression::Closure { kind: ClosureKind::Absorption, args: vec![] }, Type::CLOSURE);
    let alb = s.color([0.9, 0.8, 0.7]);
    let ext = s.color([10.0, 10.0, 10.0]);
    let vdf = s.x(
        Expression::Closure { kind: ClosureKind::AnisotropicVdf, args: vec![alb, ext, gv] },
        Type::CLOSURE,
    );
    let iso = s.x(Expression::Closure { kind: ClosureKind::Isotropic, args: vec![] }, Type::CLOSURE);
    let a1 = s.x(Expression::ClosureAdd { left: em_w, right: hg_w }, Type::CLOSURE);
    let a2 = s.x(Expression::ClosureAdd { left: a1, right: ab }, Type::CLOSURE);
    let a3 = s.x(Expression::ClosureAdd { left: a2, right: vdf }, Type::CLOSURE);
    let a4 = s.x(Expression::ClosureAdd { left: a3, right: iso }, Type::CLOSURE);
    let ci = s.global(Global::Ci);
    s.store(ci, a4);
    let m = module(s, vec![]);
    let gval = 0.3f32;
    let r = run_both(&m, &g(), &[Some(Literal::Float(gval))], BUDGET);
    let want = ClosureValue::emission()
        .scaled([1.0, 2.0, 3.0])
        .added(&ClosureValue::henyey_greenstein(gval).scaled([0.5; 3]))
        .added(&ClosureValue::absorption())
        .added(&ClosureValue::anisotropic_vdf([0.9, 0.8, 0.7], [10.0; 3], gval))
        .added(&ClosureValue::henyey_greenstein(0.0));
    assert_eq!(r.ci, want);
    assert_eq!(r.ci.lobe_count, 2, "equal g lobes merge");
}

#[test]
fn ci_starts_empty_and_nonfinite_results_are_counted() {
    let mut s = FB::shader("t");
    let pf = s.arg("f", Type::FLOAT, false, None);
    let r = s.arg("r", Type::COLOR, true, None);
    let f = s.load(pf);
    let c = s.convert(f, Type::COLOR);
    s.store(r, c);
    let em = s.x(Expression::Closure { kind: ClosureKind::Emission, args: vec![] }, Type::CLOSURE);
    let w = s.x(Expression::ClosureMul { closure: em, weight: f }, Type::CLOSURE);
    let ci = s.global(Global::Ci);
    s.store(ci, w);
    let m = module(s, vec![]);
    let r = run_both(&m, &g(), &[Some(Literal::Float(f32::INFINITY))], BUDGET);
    // 3 output components, 3 emission components (1 * inf), and the zero
    // sigma_a and diffuse channels scaled by inf (0 * inf = NaN).
    assert_eq!(r.stats.nonfinite_results, 12);
    let r = run_both(&m, &g(), &[Some(Literal::Float(1.0))], BUDGET);
    assert_eq!(r.stats.nonfinite_results, 0);
    assert_eq!(r.ci, ClosureValue::emission());
}

#[test]
fn bad_ir_is_an_error_not_a_panic() {
    // An expression used before any Emit evaluated it.
    let mut s = FB::shader("t");
    let r = s.arg("r", Type::FLOAT, true, None);
    let one = s.float(1.0);
    let h = s.f.add_expr(
        Expression::Binary { op: BinaryOp::Add, left: one, right: one },
        Type::FLOAT,
        Span::DUMMY,
    );
    s.store(r, h);
    let m = module(s, vec![]);
    let e = Jit::compile(&m, &JitOptions::default()).err().expect("must fail");
    assert!(matches!(e, JitError::InvalidIr(_)), "{e}");

    // A builtin not in the table.
    let mut s = FB::shader("t");
    let r = s.arg("r", Type::FLOAT, true, None);
    let b = s.x(
        Expression::Builtin {
            func: nimbus_lang::builtins::BuiltinRef { builtin: 60000, overload: 0 },
            args: vec![],
        },
        Type::FLOAT,
    );
    s.store(r, b);
    let m = module(s, vec![]);
    assert!(Jit::compile(&m, &JitOptions::default()).is_err());

    // Break outside a loop; a module without a shader.
    let mut s = FB::shader("t");
    s.brk();
    assert!(Jit::compile(&module(s, vec![]), &JitOptions::default()).is_err());
    assert!(Jit::compile(&nimbus_lang::ir::Module::default(), &JitOptions::default()).is_err());
}

#[test]
fn recursion_is_rejected() {
    let mut f = FB::user("rec", Type::VOID);
    f.call(nimbus_lang::ir::Handle::from_index(0), &[], None);
    let rec = f.finish();
    let mut s = FB::shader("t");
    s.call(nimbus_lang::ir::Handle::from_index(0), &[], None);
    let m = module(s, vec![rec]);
    let e = Jit::compile(&m, &JitOptions::default()).err().expect("must fail");
    assert!(matches!(e, JitError::Unsupported(ref m) if m.contains("recursive")), "{e}");
}

#[test]
fn statements_after_a_terminator_still_lower() {
    let mut s = FB::shader("t");
    let r = s.arg("r", Type::INT, true, None);
    let one = s.int(1);
    s.store(r, one);
    s.ret(None);
    let two = s.int(2);
    s.store(r, two);
    s.f.body = nimbus_lang::ir::Block::new();
    let mut body = nimbus_lang::ir::Block::new();
    body.push(Statement::Store { pointer: r, value: one }, Span::DUMMY);
    body.push(Statement::Return { value: None }, Span::DUMMY);
    body.push(Statement::Store { pointer: r, value: two }, Span::DUMMY);
    let mut f = s.finish();
    f.body = body;
    let mut m = nimbus_lang::ir::Module::default();
    let h = m.functions.append(f, Span::DUMMY);
    m.shader = Some(h);
    assert_eq!(out_i(&run_both(&m, &g(), &[], BUDGET), "r"), 1);
}

#[test]
fn compile_and_drop_repeatedly() {
    let mut s = FB::shader("t");
    let r = s.arg("r", Type::INT, true, None);
    let one = s.int(1);
    s.store(r, one);
    let m = module(s, vec![]);
    for _ in 0..50 {
        let sh = compile(&m, nimbus_jit::OptLevel::Speed);
        assert_eq!(out_i(&sh.run(&g(), &[], 10).unwrap(), "r"), 1);
    }
}
