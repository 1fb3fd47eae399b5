//! Differential property test: random integer and float expressions,
//! written as OSL source, go through parse + check + interpret and must
//! equal a direct evaluation with OSL's rules (wrapping int arithmetic,
//! truncating division, C remainder, x/0 = x%0 = 0, `fmod` for floats). This pins
//! the checker's constant folding and the interpreter to the same meaning.

use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::span::SourceMap;
use proptest::prelude::*;

#[derive(Clone, Debug)]
enum E {
    A,
    B,
    Lit(i32),
    Bin(u8, Box<E>, Box<E>),
    Neg(Box<E>),
    /// `(x < y) ? p : q`
    Sel(Box<E>, Box<E>, Box<E>, Box<E>),
}

const OPS: [&str; 5] = ["+", "-", "*", "/", "%"];

fn expr() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![Just(E::A), Just(E::B), (-20i32..20).prop_map(E::Lit)];
    leaf.prop_recursive(4, 24, 4, |inner| {
        prop_oneof![
            (0u8..5, inner.clone(), inner.clone()).prop_map(|(o, l, r)| E::Bin(o, Box::new(l), Box::new(r))),
            inner.clone().prop_map(|x| E::Neg(Box::new(x))),
            (inner.clone(), inner.clone(), inner.clone(), inner).prop_map(|(x, y, p, q)| E::Sel(
                Box::new(x),
                Box::new(y),
                Box::new(p),
                Box::new(q)
            )),
        ]
    })
}

fn text(e: &E, float: bool) -> String {
    match e {
        E::A => "a".into(),
        E::B => "b".into(),
        E::Lit(i) if float => format!("({:?})", *i as f32 + 0.5),
        E::Lit(i) => format!("({i})"),
        // `%` is int-only in OSL; floats use `fmod`, which has the same rule.
        E::Bin(4, l, r) if float => format!("fmod({}, {})", text(l, float), text(r, float)),
        E::Bin(o, l, r) => format!("({} {} {})", text(l, float), OPS[*o as usize], text(r, float)),
        E::Neg(x) => format!("(-{})", text(x, float)),
        E::Sel(x, y, p, q) => {
            format!("(({} < {}) ? {} : {})", text(x, float), text(y, float), text(p, float), text(q, float))
        }
    }
}

fn eval_int(e: &E, a: i32, b: i32) -> i32 {
    match e {
        E::A => a,
        E::B => b,
        E::Lit(i) => *i,
        E::Bin(o, l, r) => {
            let (l, r) = (eval_int(l, a, b), eval_int(r, a, b));
            match o {
                0 => l.wrapping_add(r),
                1 => l.wrapping_sub(r),
                2 => l.wrapping_mul(r),
                3 => {
                    if r == 0 {
                        0
                    } else {
                        l.wrapping_div(r)
                    }
                }
                _ => {
                    if r == 0 {
                        0
                    } else {
                        l.wrapping_rem(r)
                    }
                }
            }
        }
        E::Neg(x) => eval_int(x, a, b).wrapping_neg(),
        E::Sel(x, y, p, q) => {
            if eval_int(x, a, b) < eval_int(y, a, b) {
                eval_int(p, a, b)
            } else {
                eval_int(q, a, b)
            }
        }
    }
}

fn eval_float(e: &E, a: f32, b: f32) -> f32 {
    match e {
        E::A => a,
        E::B => b,
        E::Lit(i) => *i as f32 + 0.5,
        E::Bin(o, l, r) => {
            let (l, r) = (eval_float(l, a, b), eval_float(r, a, b));
            match o {
                0 => l + r,
                1 => l - r,
                2 => l * r,
                3 => {
                    if r == 0.0 {
                        0.0
                    } else {
                        l / r
                    }
                }
                _ => {
                    if r == 0.0 {
                        0.0
                    } else {
                        l % r
                    }
                }
            }
        }
        E::Neg(x) => -eval_float(x, a, b),
        E::Sel(x, y, p, q) => {
            if eval_float(x, a, b) < eval_float(y, a, b) {
                eval_float(p, a, b)
            } else {
                eval_float(q, a, b)
            }
        }
    }
}

fn run(src: &str, a: Value, b: Value) -> Value {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_str(&mut sm, "diff.osl", src, &FrontEndOptions::default());
    let unit = unit.unwrap_or_else(|| panic!("{src}: {diags:#?}"));
    let (module, diags) = nimbus_lang_front::check::check(&unit);
    let module = module.unwrap_or_else(|| panic!("{src}: {diags:#?}"));
    nimbus_lang_front::validate::validate(&module).unwrap_or_else(|e| panic!("{src}: {e:#?}"));
    let inputs = ShaderInputs::defaults().with(&module, "a", a).unwrap().with(&module, "b", b).unwrap();
    let r = interp::run_shader(&module, &inputs, &ShaderGlobals::default(), &InterpOptions::default())
        .unwrap_or_else(|e| panic!("{src}: {e}"));
    r.output("o").cloned().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    #[test]
    fn int_expressions_match_osl_rules(e in expr(), a in -100i32..100, b in -100i32..100) {
        let src = format!("shader t(int a = 0, int b = 0, output int o = 0) {{ o = {}; }}", text(&e, false));
        let got = run(&src, Value::Int(a), Value::Int(b));
        prop_assert_eq!(got, Value::Int(eval_int(&e, a, b)), "{}", src);
    }

    #[test]
    fn float_expressions_match_osl_rules(e in expr(), a in -100i32..100, b in -100i32..100) {
        let (a, b) = (a as f32 * 0.25, b as f32 * 0.5);
        let src = format!("shader t(float a = 0, float b = 0, output float o = 0) {{ o = {}; }}", text(&e, true));
        let got = run(&src, Value::Float(a), Value::Float(b));
        let want = eval_float(&e, a, b);
        match got {
            Value::Float(g) => prop_assert!(g.to_bits() == want.to_bits() || (g.is_nan() && want.is_nan()),
                "{}: got {} want {}", src, g, want),
            other => prop_assert!(false, "{}: {:?}", src, other),
        }
    }
}
