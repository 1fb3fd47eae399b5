//! Random well-typed expression programs (int and float arithmetic,
//! comparisons, selects, conversions, branches and loops over runtime
//! parameters) agree bit for bit between the reference interpreter and the
//! JIT at both optimisation levels (`common::run_both` checks all three).

use crate::common::*;
use nimbus_jit::ShaderGlobals;
use nimbus_lang::ir::{BinaryOp, Expression, Literal, UnaryOp};
use nimbus_lang::types::Type;
use proptest::prelude::*;

#[derive(Clone, Debug)]
enum E {
    ParamI(usize),
    ParamF(usize),
    ConstI(i32),
    ConstF(f32),
    Bin(BinaryOp, Box<E>, Box<E>),
    Neg(Box<E>),
    Not(Box<E>),
    ToF(Box<E>),
    ToI(Box<E>),
    Sel(Box<E>, Box<E>, Box<E>),
}

const OPS: [BinaryOp; 10] = [
    BinaryOp::Add,
    BinaryOp::Sub,
    BinaryOp::Mul,
    BinaryOp::Div,
    BinaryOp::Mod,
    BinaryOp::Lt,
    BinaryOp::Eq,
    BinaryOp::Ne,
    BinaryOp::LogicalAnd,
    BinaryOp::BitXor,
];

fn edge_f() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(0.0f32),
        Just(-0.0f32),
        Just(f32::INFINITY),
        Just(f32::NAN),
        Just(f32::MAX),
        -1e6f32..1e6f32
    ]
}

fn edge_i() -> impl Strategy<Value = i32> {
    prop_oneof![Just(0), Just(-1), Just(i32::MIN), Just(i32::MAX), -100i32..100]
}

/// (expression, is_float)
fn expr() -> impl Strategy<Value = (E, bool)> {
    let leaf = prop_oneof![
        (0usize..2).prop_map(|i| (E::ParamI(i), false)),
        (0usize..2).prop_map(|i| (E::ParamF(i), true)),
        edge_i().prop_map(|i| (E::ConstI(i), false)),
        edge_f().prop_map(|x| (E::ConstF(x), true)),
    ];
    leaf.prop_recursive(5, 32, 3, |inner| {
        prop_oneof![
            (0usize..OPS.len(), inner.clone(), inner.clone()).prop_map(|(k, (a, af), (b, bf))| {
                let op = OPS[k];
                // Make both sides the same type (the checker's job).
                let (a, b, fl) = match (af, bf) {
                    (true, false) => (a, E::ToF(Box::new(b)), true),
                    (false, true) => (E::ToF(Box::new(a)), b, true),
                    _ => (a, b, af),
                };
                if fl && op == BinaryOp::BitXor {
                    return (E::Bin(BinaryOp::Add, Box::new(a), Box::new(b)), true);
                }
                let is_cmp = matches!(op, BinaryOp::Lt | BinaryOp::Eq | BinaryOp::Ne | BinaryOp::LogicalAnd);
                (E::Bin(op, Box::new(a), Box::new(b)), fl && !is_cmp)
            }),
            inner.clone().prop_map(|(a, f)| (E::Neg(Box::new(a)), f)),
            inner.clone().prop_map(|(a, _)| (E::Not(Box::new(a)), false)),
            inner.clone().prop_map(|(a, f)| if f {
                (E::ToI(Box::new(a)), false)
            } else {
                (E::ToF(Box::new(a)), true)
            }),
            (inner.clone(), inner.clone(), inner).prop_map(|((c, _), (a, af), (b, bf))| {
                let (a, b, fl) = match (af, bf) {
                    (true, false) => (a, E::ToF(Box::new(b)), true),
                    (false, true) => (E::ToF(Box::new(a)), b, true),
                    _ => (a, b, af),
                };
                (E::Sel(Box::new(c), Box::new(a), Box::new(b)), fl)
            }),
        ]
    })
}

fn build(s: &mut FB, e: &E, pi: &[H], pf: &[H]) -> H {
    match e {
        E::ParamI(i) => s.load(pi[*i]),
        E::ParamF(i) => s.load(pf[*i]),
        E::ConstI(i) => s.int(*i),
        E::ConstF(x) => s.float(*x),
        E::Bin(op, a, b) => {
            let a = build(s, a, pi, pf);
            let b = build(s, b, pi, pf);
            s.bin(*op, a, b)
        }
        E::Neg(a) => {
            let a = build(s, a, pi, pf);
            s.un(UnaryOp::Negate, a)
        }
        E::Not(a) => {
            let a = build(s, a, pi, pf);
            s.un(UnaryOp::Not, a)
        }
        E::ToF(a) => {
            let a = build(s, a, pi, pf);
            s.convert(a, Type::FLOAT)
        }
        E::ToI(a) => {
            let a = build(s, a, pi, pf);
            s.convert(a, Type::INT)
        }
        E::Sel(c, a, b) => {
            let c = build(s, c, pi, pf);
            let a = build(s, a, pi, pf);
            let b = build(s, b, pi, pf);
            let ty = s.f.expr_type(a);
            s.x(Expression::Select { condition: c, accept: a, reject: b }, ty)
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, .. ProptestConfig::default() })]

    #[test]
    fn random_programs_agree(
        (e, is_f) in expr(),
        (cond, _) in expr(),
        ints in prop::array::uniform2(edge_i()),
        floats in prop::array::uniform2(edge_f()),
        trips in 0i32..5,
    ) {
        let mut s = FB::shader("random");
        let pi = [s.arg("i0", Type::INT, false, None), s.arg("i1", Type::INT, false, None)];
        let pf = [s.arg("f0", Type::FLOAT, false, None), s.arg("f1", Type::FLOAT, false, None)];
        let pn = s.arg("n", Type::INT, false, None);
        let ty = if is_f { Type::FLOAT } else { Type::INT };
        let r = s.arg("r", ty, true, None);
        // r = e; then, in a loop of n trips, if (cond) r = r + e else r = e.
        let v = build(&mut s, &e, &pi, &pf);
        s.store(r, v);
        let k = s.local("k", Type::INT);
        s.loop_(
            |b| {
                let kv = b.load(k);
                let n = b.load(pn);
                let c = b.bin(BinaryOp::Ge, kv, n);
                b.if_(c, |b| b.brk(), |_| {});
                let c = build(b, &cond, &pi, &pf);
                b.if_(
                    c,
                    |b| {
                        let rv = b.load(r);
                        let v = build(b, &e, &pi, &pf);
                        let sum = b.bin(BinaryOp::Add, rv, v);
                        b.store(r, sum);
                    },
                    |b| {
                        let v = build(b, &e, &pi, &pf);
                        b.store(r, v);
                    },
                );
            },
            |b| {
                let kv = b.load(k);
                let one = b.int(1);
                let n = b.bin(BinaryOp::Add, kv, one);
                b.store(k, n);
                None
            },
        );
        let m = module(s, vec![]);
        let params = vec![
            Some(Literal::Int(ints[0])),
            Some(Literal::Int(ints[1])),
            Some(Literal::Float(floats[0])),
            Some(Literal::Float(floats[1])),
            Some(Literal::Int(trips)),
        ];
        // run_both asserts JIT none == JIT speed == interpreter, bit for bit.
        run_both(&m, &ShaderGlobals::default(), &params, 1000);
    }
}
