//! The derivative rule of each operation: given the operation (already
//! copied into the new arena, operands remapped), its value and its
//! operands' companions along one direction (`None`: zero), the
//! companion of its result. Every companion has the primal's type.

use std::f32::consts::FRAC_2_SQRT_PI;

use super::Expander;
use crate::opt::walk::H;
use nimbus_lang_front::builtins::{BuiltinRef, TABLE};
use nimbus_lang_front::ir::{BinaryOp, Expression, Literal, UnaryOp};
use nimbus_lang_front::types::Type;

/// `v` relabelled to triple type `ty` (or unchanged).
pub(super) fn relabel(x: &mut Expander<'_>, v: H, ty: Type) -> H {
    let vt = x.ty(v);
    if vt == ty {
        v
    } else if vt == Type::FLOAT && ty.is_triple() || vt.is_triple() && ty.is_triple() {
        x.push(Expression::Convert { operand: v, to: ty }, ty)
    } else {
        v
    }
}

/// A float constant of type `ty` (splat for triples).
fn konst(x: &mut Expander<'_>, v: f32, ty: Type) -> H {
    let lit = if ty.is_triple() { Literal::Triple([v; 3]) } else { Literal::Float(v) };
    x.push(Expression::Literal(lit), ty)
}

/// `a op b`, a float operand splatted to the other's triple type; the
/// result has the triple type if either is one.
pub(super) fn bin(x: &mut Expander<'_>, op: BinaryOp, a: H, b: H) -> H {
    let (ta, tb) = (x.ty(a), x.ty(b));
    let ty = if ta.is_triple() { ta } else { tb };
    let (a, b) = (relabel(x, a, ty), relabel(x, b, ty));
    x.push(Expression::Binary { op, left: a, right: b }, ty)
}

fn mul(x: &mut Expander<'_>, a: H, b: H) -> H {
    bin(x, BinaryOp::Mul, a, b)
}

fn neg(x: &mut Expander<'_>, a: H) -> H {
    let ty = x.ty(a);
    x.push(Expression::Unary { op: UnaryOp::Negate, operand: a }, ty)
}

/// `a + b` with zeros left out.
fn add_opt(x: &mut Expander<'_>, a: Option<H>, b: Option<H>) -> Option<H> {
    match (a, b) {
        (Some(a), Some(b)) => Some(bin(x, BinaryOp::Add, a, b)),
        (a, None) => a,
        (None, b) => b,
    }
}

/// `a * k` with a zero `a` left out.
fn scale(x: &mut Expander<'_>, a: Option<H>, k: H) -> Option<H> {
    a.map(|a| mul(x, a, k))
}

/// A call of pure builtin `name` with these arguments, `ret` its result:
/// the first overload whose signature the validator accepts.
pub(super) fn call(x: &mut Expander<'_>, name: &str, args: Vec<H>, ret: Type) -> H {
    let b = nimbus_lang_front::builtins::lookup(name).expect("builtin in the table");
    let types: Vec<(Type, bool)> = args.iter().map(|a| (x.ty(*a), false)).collect();
    let overload = (0..TABLE[b as usize].overloads.len())
        .find(|&o| {
            let r = BuiltinRef { builtin: b, overload: o as u16 };
            nimbus_lang_front::validate::check_signature(r, &types, Some(ret), false).is_ok()
        })
        .unwrap_or(0);
    let func = BuiltinRef { builtin: b, overload: overload as u16 };
    x.push(Expression::Builtin { func, args }, ret)
}

/// `step(edge, v)`: 1 where `v >= edge`.
fn step(x: &mut Expander<'_>, edge: H, v: H) -> H {
    let ty = if x.ty(v).is_triple() { x.ty(v) } else { x.ty(edge) };
    let (edge, v) = (relabel(x, edge, ty), relabel(x, v, ty));
    call(x, "step", vec![edge, v], ty)
}

/// The companion of `ne` (new handle `p`, type `ty`) from its operands'
/// companions `ops` (not all zero).
pub(super) fn rule(x: &mut Expander<'_>, ne: &Expression, p: H, ty: Type, ops: &[Option<H>]) -> Option<H> {
    let r = match ne {
        Expression::Unary { op: UnaryOp::Negate, .. } => Some(neg(x, ops[0]?)),
        Expression::Binary { op, left, right } => binary(x, *op, *left, *right, p, ops),
        Expression::Select { condition, .. } => {
            let a = ops[1].unwrap_or_else(|| x.zero(ty));
            let b = ops[2].unwrap_or_else(|| x.zero(ty));
            let (a, b) = (relabel(x, a, ty), relabel(x, b, ty));
            Some(x.push(Expression::Select { condition: *condition, accept: a, reject: b }, ty))
        }
        Expression::Convert { operand, to } => {
            let from = x.ty(*operand);
            let ok = (from == Type::FLOAT || from.is_triple())
                && (to.is_triple() || *to == Type::FLOAT && from == Type::FLOAT);
            if ok {
                let c = ops[0]?;
                Some(relabel(x, c, *to))
            } else {
                None
            }
        }
        Expression::Compose { components } if ty.is_triple() && components.len() == 3 => {
            let cs: Vec<H> = (0..3).map(|i| ops[i].unwrap_or_else(|| x.zero(Type::FLOAT))).collect();
            Some(x.push(Expression::Compose { components: cs }, ty))
        }
        Expression::Builtin { func, args } => builtin(x, func.name(), args, p, ty, ops),
        _ => None,
    };
    r.map(|h| relabel(x, h, ty))
}

fn binary(x: &mut Expander<'_>, op: BinaryOp, l: H, r: H, p: H, ops: &[Option<H>]) -> Option<H> {
    let (dl, dr) = (ops[0], ops[1]);
    if x.ty(l) == Type::MATRIX || x.ty(r) == Type::MATRIX {
        return None;
    }
    match op {
        BinaryOp::Add => add_opt(x, dl, dr),
        BinaryOp::Sub => match (dl, dr) {
            (Some(a), Some(b)) => Some(bin(x, BinaryOp::Sub, a, b)),
            (Some(a), None) => Some(a),
            (None, Some(b)) => Some(neg(x, b)),
            (None, None) => None,
        },
        BinaryOp::Mul => {
            let a = scale(x, dl, r);
            let b = scale(x, dr, l);
            add_opt(x, a, b)
        }
        // d(l / r) = (dl - q dr) / r, q = l / r (0 where r is 0, as the
        // division).
        BinaryOp::Div => {
            let t = dr.map(|dr| mul(x, p, dr));
            let num = match (dl, t) {
                (Some(a), Some(b)) => bin(x, BinaryOp::Sub, a, b),
                (Some(a), None) => a,
                (None, Some(b)) => neg(x, b),
                (None, None) => return None,
            };
            Some(bin(x, BinaryOp::Div, num, r))
        }
        // fmod: the derivative of the dividend (the quotient's floor is
        // locally constant).
        BinaryOp::Mod => dl,
        _ => None,
    }
}

/// Chain rules of the pure builtins (module docs of `deriv` for the rest).
fn builtin(x: &mut Expander<'_>, name: &str, args: &[H], p: H, ty: Type, ops: &[Option<H>]) -> Option<H> {
    let a0 = args.first().copied();
    let d0 = ops.first().copied().flatten();
    // f(a) with f'(a) given: f'(a) * da.
    let unary = |x: &mut Expander<'_>, f1: &dyn Fn(&mut Expander<'_>, H) -> H| -> Option<H> {
        let d = d0?;
        let k = f1(x, a0?);
        Some(mul(x, k, d))
    };
    match name {
        "sin" => unary(x, &|x, a| call(x, "cos", vec![a], ty)),
        "cos" => unary(x, &|x, a| {
            let s = call(x, "sin", vec![a], ty);
            neg(x, s)
        }),
        "tan" => unary(x, &|x, _| {
            let one = konst(x, 1.0, ty);
            let pp = mul(x, p, p);
            bin(x, BinaryOp::Add, one, pp)
        }),
        "asin" | "acos" => unary(x, &|x, a| {
            let one = konst(x, 1.0, ty);
            let aa = mul(x, a, a);
            let s = bin(x, BinaryOp::Sub, one, aa);
            let r = call(x, "inversesqrt", vec![s], ty);
            if name == "acos" { neg(x, r) } else { r }
        }),
        "atan" => unary(x, &|x, a| {
            let one = konst(x, 1.0, ty);
            let aa = mul(x, a, a);
            let s = bin(x, BinaryOp::Add, one, aa);
            bin(x, BinaryOp::Div, one, s)
        }),
        "sinh" => unary(x, &|x, a| call(x, "cosh", vec![a], ty)),
        "cosh" => unary(x, &|x, a| call(x, "sinh", vec![a], ty)),
        "tanh" => unary(x, &|x, _| {
            let one = konst(x, 1.0, ty);
            let pp = mul(x, p, p);
            bin(x, BinaryOp::Sub, one, pp)
        }),
        "exp" => unary(x, &|_, _| p),
        "exp2" => unary(x, &|x, _| {
            let k = konst(x, std::f32::consts::LN_2, ty);
            mul(x, p, k)
        }),
        "expm1" => unary(x, &|x, _| {
            let one = konst(x, 1.0, ty);
            bin(x, BinaryOp::Add, p, one)
        }),
        "log" | "log2" | "log10" if args.len() == 1 => unary(x, &|x, a| {
            let k = match name {
                "log" => 1.0,
                "log2" => std::f32::consts::LOG2_E,
                _ => std::f32::consts::LOG10_E,
            };
            let k = konst(x, k, ty);
            bin(x, BinaryOp::Div, k, a)
        }),
        "sqrt" => unary(x, &|x, _| {
            let half = konst(x, 0.5, ty);
            bin(x, BinaryOp::Div, half, p)
        }),
        // d(x^-1/2) = -1/2 x^-3/2 = -1/2 p / x.
        "inversesqrt" => unary(x, &|x, a| {
            let k = konst(x, -0.5, ty);
            let q = bin(x, BinaryOp::Div, p, a);
            mul(x, k, q)
        }),
        "cbrt" => unary(x, &|x, _| {
            let k = konst(x, 1.0 / 3.0, ty);
            let pp = mul(x, p, p);
            bin(x, BinaryOp::Div, k, pp)
        }),
        "abs" | "fabs" => unary(x, &|x, a| call(x, "sign", vec![a], ty)),
        "radians" => unary(x, &|x, _| konst(x, std::f32::consts::PI / 180.0, ty)),
        "degrees" => unary(x, &|x, _| konst(x, 180.0 / std::f32::consts::PI, ty)),
        "erf" | "erfc" => unary(x, &|x, a| {
            let aa = mul(x, a, a);
            let na = neg(x, aa);
            let e = call(x, "exp", vec![na], ty);
            let k = konst(x, if name == "erf" { FRAC_2_SQRT_PI } else { -FRAC_2_SQRT_PI }, ty);
            mul(x, k, e)
        }),
        // d(a^b) = b a^(b-1) da + a^b ln(a) db.
        "pow" => {
            let (a, b) = (args[0], args[1]);
            let t1 = ops[0].map(|da| {
                let one = konst(x, 1.0, x.ty(b));
                let bm = bin(x, BinaryOp::Sub, b, one);
                let at = x.ty(a);
                let bm = relabel(x, bm, at);
                let pw = call(x, "pow", vec![a, bm], ty);
                let k = mul(x, b, pw);
                mul(x, k, da)
            });
            let t2 = ops[1].map(|db| {
                let la = call(x, "log", vec![a], x.ty(a));
                let k = mul(x, p, la);
                mul(x, k, db)
            });
            add_opt(x, t1, t2)
        }
        // d atan2(y, x) = (x dy - y dx) / (x^2 + y^2).
        "atan2" => {
            let (yv, xv) = (args[0], args[1]);
            let t1 = scale(x, ops[0], xv);
            let t2 = ops[1].map(|dx| {
                let m = mul(x, yv, dx);
                neg(x, m)
            });
            let num = add_opt(x, t1, t2)?;
            let xx = mul(x, xv, xv);
            let yy = mul(x, yv, yv);
            let den = bin(x, BinaryOp::Add, xx, yy);
            Some(bin(x, BinaryOp::Div, num, den))
        }
        "fmod" | "mod" => ops[0],
        // min/max: the derivative of the operand chosen (the first on a tie).
        "min" | "max" => {
            let (a, b) = (args[0], args[1]);
            let s = if name == "min" { step(x, a, b) } else { step(x, b, a) };
            let one = konst(x, 1.0, x.ty(s));
            let ns = bin(x, BinaryOp::Sub, one, s);
            let t1 = scale(x, ops[0], s);
            let t2 = scale(x, ops[1], ns);
            add_opt(x, t1, t2)
        }
        // clamp(v, lo, hi): dv inside [lo, hi], the bound's outside.
        "clamp" => {
            let (v, lo, hi) = (args[0], args[1], args[2]);
            let above_lo = step(x, lo, v);
            let below_hi = step(x, v, hi);
            let inside = mul(x, above_lo, below_hi);
            let t = scale(x, ops[0], inside);
            let tl = ops[1].map(|dl| {
                let one = konst(x, 1.0, x.ty(above_lo));
                let m = bin(x, BinaryOp::Sub, one, above_lo);
                mul(x, dl, m)
            });
            let th = ops[2].map(|dh| {
                let one = konst(x, 1.0, x.ty(below_hi));
                let m = bin(x, BinaryOp::Sub, one, below_hi);
                mul(x, dh, m)
            });
            let s = add_opt(x, t, tl);
            add_opt(x, s, th)
        }
        // mix(a, b, t) = a (1 - t) + b t.
        "mix" => {
            let (a, b, t) = (args[0], args[1], args[2]);
            let one = konst(x, 1.0, x.ty(t));
            let omt = bin(x, BinaryOp::Sub, one, t);
            let t1 = scale(x, ops[0], omt);
            let t2 = scale(x, ops[1], t);
            let t3 = ops[2].map(|dt| {
                let ba = bin(x, BinaryOp::Sub, b, a);
                mul(x, ba, dt)
            });
            let s = add_opt(x, t1, t2);
            add_opt(x, s, t3)
        }
        // smoothstep(e0, e1, v) = s(t), t = clamp((v - e0) / (e1 - e0)):
        // 6 t (1 - t) dt, zero outside (where t is 0 or 1).
        "smoothstep" | "linearstep" => {
            let (e0, e1, v) = (args[0], args[1], args[2]);
            let w = bin(x, BinaryOp::Sub, e1, e0);
            let vr = bin(x, BinaryOp::Sub, v, e0);
            let traw = bin(x, BinaryOp::Div, vr, w);
            // dt = ((dv - de0) - traw (de1 - de0)) / w
            let dv_de0 = match (ops[2], ops[0]) {
                (Some(a), Some(b)) => Some(bin(x, BinaryOp::Sub, a, b)),
                (a, None) => a,
                (None, Some(b)) => Some(neg(x, b)),
            };
            let dw = match (ops[1], ops[0]) {
                (Some(a), Some(b)) => Some(bin(x, BinaryOp::Sub, a, b)),
                (a, None) => a,
                (None, Some(b)) => Some(neg(x, b)),
            };
            let tdw = dw.map(|dw| {
                let m = mul(x, traw, dw);
                neg(x, m)
            });
            let num = add_opt(x, dv_de0, tdw)?;
            let dt = bin(x, BinaryOp::Div, num, w);
            let tt = x.ty(traw);
            let zero = konst(x, 0.0, tt);
            let one = konst(x, 1.0, tt);
            let t = call(x, "clamp", vec![traw, zero, one], tt);
            let k = if name == "smoothstep" {
                let six = konst(x, 6.0, tt);
                let omt = bin(x, BinaryOp::Sub, one, t);
                let a = mul(x, six, t);
                mul(x, a, omt)
            } else {
                let a = step(x, zero, traw);
                let b = step(x, traw, one);
                mul(x, a, b)
            };
            Some(mul(x, k, dt))
        }
        "hypot" => {
            let mut s = None;
            for (i, a) in args.iter().enumerate() {
                let t = scale(x, ops[i], *a);
                s = add_opt(x, s, t);
            }
            Some(bin(x, BinaryOp::Div, s?, p))
        }
        "dot" => {
            let (a, b) = (args[0], args[1]);
            let t1 = ops[0].map(|da| call(x, "dot", vec![da, b], Type::FLOAT));
            let t2 = ops[1].map(|db| call(x, "dot", vec![a, db], Type::FLOAT));
            add_opt(x, t1, t2)
        }
        "cross" => {
            let (a, b) = (args[0], args[1]);
            let t1 = ops[0].map(|da| {
                let da = relabel(x, da, Type::VECTOR);
                call(x, "cross", vec![da, b], Type::VECTOR)
            });
            let t2 = ops[1].map(|db| {
                let db = relabel(x, db, Type::VECTOR);
                call(x, "cross", vec![a, db], Type::VECTOR)
            });
            add_opt(x, t1, t2)
        }
        // d|v| = dot(v, dv) / |v|.
        "length" => {
            let v = args[0];
            let dv = relabel(x, d0?, Type::VECTOR);
            let d = call(x, "dot", vec![v, dv], Type::FLOAT);
            Some(bin(x, BinaryOp::Div, d, p))
        }
        "distance" if args.len() == 2 => {
            let (a, b) = (args[0], args[1]);
            let da = ops[0].unwrap_or_else(|| x.zero(x.ty(a)));
            let db = ops[1].unwrap_or_else(|| x.zero(x.ty(b)));
            let ab = bin(x, BinaryOp::Sub, a, b);
            let dab = bin(x, BinaryOp::Sub, da, db);
            let ab = relabel(x, ab, Type::VECTOR);
            let dab = relabel(x, dab, Type::VECTOR);
            let d = call(x, "dot", vec![ab, dab], Type::FLOAT);
            Some(bin(x, BinaryOp::Div, d, p))
        }
        // d(v / |v|) = (dv - n dot(n, dv)) / |v|.
        "normalize" => {
            let v = args[0];
            let dv = relabel(x, d0?, Type::VECTOR);
            let nd = call(x, "dot", vec![p, dv], Type::FLOAT);
            let nnd = mul(x, p, nd);
            let num = bin(x, BinaryOp::Sub, dv, nnd);
            let len = call(x, "length", vec![v], Type::FLOAT);
            Some(bin(x, BinaryOp::Div, num, len))
        }
        "luminance" => {
            let dc = relabel(x, d0?, Type::COLOR);
            Some(call(x, "luminance", vec![dc], Type::FLOAT))
        }
        "noise" | "snoise" | "pnoise" | "psnoise" => {
            let mut all = args.to_vec();
            for (i, a) in args.iter().enumerate() {
                let at = x.ty(*a);
                if at == Type::STRING {
                    continue;
                }
                let d = match ops[i] {
                    Some(d) => relabel(x, d, at),
                    None => x.zero(at),
                };
                all.push(d);
            }
            Some(call(x, &format!("__d{name}"), all, ty))
        }
        _ => None,
    }
}
