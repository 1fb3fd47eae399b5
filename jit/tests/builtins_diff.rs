//! Builtins through the JIT (opt none and speed) and the reference
//! interpreter, on edge and ordinary arguments, float and color forms:
//! all three must agree bit for bit (`common::run_both`).

use crate::common::*;
use nimbus_jit::ShaderGlobals;
use nimbus_lang::builtins::{BuiltinRef, TABLE, lookup};
use nimbus_lang::ir::{Expression, Literal};
use nimbus_lang::types::Type;

const UNARY: &[&str] = &[
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "sinh",
    "cosh",
    "tanh",
    "exp",
    "exp2",
    "expm1",
    "log",
    "log2",
    "log10",
    "cbrt",
    "round",
    "sqrt",
    "inversesqrt",
    "floor",
    "ceil",
    "trunc",
    "abs",
    "fabs",
    "sign",
    "radians",
    "degrees",
];
const BINARY: &[&str] = &["atan2", "pow", "fmod", "hypot", "min", "max", "step"];
const TERNARY: &[&str] = &["clamp", "mix", "smoothstep", "linearstep"];

const VALUES: &[f32] =
    &[0.0, -0.0, 0.5, -0.75, 1.0, 2.5, -3.0, 100.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN];

fn bref_int(name: &str, arity: usize) -> BuiltinRef {
    let b = lookup(name).unwrap_or_else(|| panic!("`{name}` is not in the builtin table"));
    let overload = TABLE[b as usize]
        .overloads
        .iter()
        .position(|o| o.params.len() == arity && o.params.iter().all(|p| *p == "int") && o.ret == "int")
        .unwrap_or_else(|| panic!("`{name}` has no {arity}-argument int overload"));
    BuiltinRef { builtin: b, overload: overload as u16 }
}

fn bref(name: &str, arity: usize) -> BuiltinRef {
    let b = lookup(name).unwrap_or_else(|| panic!("`{name}` is not in the builtin table"));
    let entry = &TABLE[b as usize];
    let overload = entry
        .overloads
        .iter()
        .position(|o| o.params.len() == arity && o.params.first() != Some(&"int"))
        .unwrap_or_else(|| panic!("`{name}` has no {arity}-argument float overload"));
    BuiltinRef { builtin: b, overload: overload as u16 }
}

fn check(name: &str, arity: usize, ty: Type) {
    check_to(name, arity, ty, ty)
}

fn check_to(name: &str, arity: usize, ty: Type, rty: Type) {
    let mut s = FB::shader("b");
    let ps: Vec<H> = (0..arity).map(|i| s.arg(&format!("a{i}"), ty, false, None)).collect();
    let r = s.arg("r", rty, true, None);
    let args: Vec<H> = ps.iter().map(|p| s.load(*p)).collect();
    let v = s.x(Expression::Builtin { func: bref(name, arity), args }, rty);
    s.store(r, v);
    let m = module(s, vec![]);
    // Every combination for unary; a diagonal-ish sweep for more args.
    let n = VALUES.len();
    for i in 0..n {
        for j in 0..if arity == 1 { 1 } else { n } {
            let pick = [VALUES[i], VALUES[j], VALUES[(i + j) % n], VALUES[(i + 2 * j + 1) % n]];
            let params: Vec<Option<Literal>> = (0..arity)
                .map(|k| {
                    let x = pick[k];
                    Some(if ty == Type::FLOAT {
                        Literal::Float(x)
                    } else {
                        Literal::Triple([x, x * 0.5, -x])
                    })
                })
                .collect();
            eprintln!("case {name} {ty} {params:?}");
            run_both(&m, &ShaderGlobals::default(), &params, 100);
        }
    }
}

#[test]
fn unary_builtins_agree() {
    for name in UNARY {
        check(name, 1, Type::FLOAT);
        check(name, 1, Type::COLOR);
    }
}

#[test]
fn binary_builtins_agree() {
    for name in BINARY {
        check(name, 2, Type::FLOAT);
    }
}

#[test]
fn ternary_builtins_agree() {
    for name in TERNARY {
        check(name, 3, Type::FLOAT);
    }
}

#[test]
fn geometric_builtins_agree() {
    for (name, arity, rty) in [
        ("dot", 2, Type::FLOAT),
        ("length", 1, Type::FLOAT),
        ("distance", 2, Type::FLOAT),
        ("normalize", 1, Type::VECTOR),
        ("cross", 2, Type::VECTOR),
    ] {
        check_to(name, arity, Type::VECTOR, rty);
    }
    check_to("luminance", 1, Type::COLOR, Type::FLOAT);
}

/// The scalar math shims added for builtins that used to take the generic
/// path, on the same edge values (NaN, infinities, signed zeros).
#[test]
fn shimmed_math_agrees() {
    for name in ["erf", "erfc", "logb"] {
        check(name, 1, Type::FLOAT);
    }
    check("logb", 1, Type::COLOR);
    check("log", 2, Type::FLOAT);
    check("mod", 2, Type::FLOAT);
    check("mod", 2, Type::COLOR);
    check("hypot", 3, Type::FLOAT);
    check("smooth_linearstep", 4, Type::FLOAT);
}

/// Integer `fmod`, `mod` and `select` on edge values (zero divisors,
/// `INT_MIN / -1`).
#[test]
fn int_builtins_agree() {
    const INTS: &[i32] = &[0, 1, -1, 7, -7, 3, i32::MIN, i32::MAX];
    for (name, arity) in [("fmod", 2), ("mod", 2), ("select", 3)] {
        let mut s = FB::shader("b");
        let ps: Vec<H> = (0..arity).map(|i| s.arg(&format!("a{i}"), Type::INT, false, None)).collect();
        let r = s.arg("r", Type::INT, true, None);
        let args: Vec<H> = ps.iter().map(|p| s.load(*p)).collect();
        let v = s.x(Expression::Builtin { func: bref_int(name, arity), args }, Type::INT);
        s.store(r, v);
        let m = module(s, vec![]);
        let both = Both::new(&m);
        for a in INTS {
            for b in INTS {
                let params: Vec<Option<Literal>> =
                    [*a, *b, a ^ b].iter().take(arity).map(|x| Some(Literal::Int(*x))).collect();
                both.check(&ShaderGlobals::default(), &params, 100);
            }
        }
    }
}

/// `min`/`max`/`clamp` with a constant operand take a shorter inline form
/// (one unordered compare when the constant is not NaN): every edge value
/// against every edge constant, signed zeros and NaN included.
#[test]
fn min_max_clamp_with_constant_operands_agree() {
    for &c in VALUES {
        let mut s = FB::shader("b");
        let pa = s.arg("a", Type::FLOAT, false, None);
        let outs: Vec<H> = (0..5).map(|i| s.arg(&format!("r{i}"), Type::FLOAT, true, None)).collect();
        let a = s.load(pa);
        let k = s.float(c);
        let one = s.float(1.0);
        let zero = s.float(0.0);
        let calls = [
            ("min", vec![a, k]),
            ("max", vec![a, k]),
            ("clamp", vec![a, k, one]),
            ("clamp", vec![a, zero, k]),
            ("clamp", vec![a, k, k]),
        ];
        for ((name, args), r) in calls.into_iter().zip(&outs) {
            let n = args.len();
            let v = s.x(Expression::Builtin { func: bref(name, n), args }, Type::FLOAT);
            s.store(*r, v);
        }
        let m = module(s, vec![]);
        let both = Both::new(&m);
        for &x in VALUES {
            both.check(&ShaderGlobals::default(), &[Some(Literal::Float(x))], 100);
        }
    }
}
