//! Builtins through the JIT (opt none and speed) and the reference
//! interpreter, on edge and ordinary arguments, float and color forms:
//! all three must agree bit for bit (`common::run_both`).

mod common;

use common::*;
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
            let pick = [VALUES[i], VALUES[j], VALUES[(i + j) % n]];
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
