//! Constant expressions: metadata values, array lengths, and the constant
//! defaults of shader parameters (`ir::Argument::default_value`).
//!
//! A constant expression is built from literals, the unary and binary
//! operators, `?:`, casts, type constructors of numbers and triples (no
//! space names), and `{...}` lists of constants. Names (parameters,
//! globals, variables) are never constant. Arithmetic follows the
//! interpreter's OSL semantics: int division and `%` truncate toward zero,
//! and dividing by zero gives 0.

use super::Checker;
use super::conv;
use crate::ast::{self, ExprKind};
use crate::ir::Literal;
use crate::types::{BaseType, Type};

/// Evaluates `e` if it is a constant expression.
pub fn eval(_ck: &Checker<'_>, e: &ast::Expr) -> Option<Literal> {
    eval_typed(e).map(|(l, _)| l)
}

/// Evaluates `e` if it is a constant, with its type.
pub fn eval_typed(e: &ast::Expr) -> Option<(Literal, Type)> {
    match &e.kind {
        ExprKind::IntLit(i) => Some((Literal::Int(*i), Type::INT)),
        ExprKind::FloatLit(f) => Some((Literal::Float(*f), Type::FLOAT)),
        ExprKind::StringLit(s) => Some((Literal::String(s.clone()), Type::STRING)),
        ExprKind::Unary { op, operand } => {
            let (v, t) = eval_typed(operand)?;
            let r = match (op, v) {
                (ast::UnaryOp::Plus, v) if t.base.is_numeric() => v,
                (ast::UnaryOp::Neg, Literal::Int(i)) => Literal::Int(i.wrapping_neg()),
                (ast::UnaryOp::Neg, Literal::Float(f)) => Literal::Float(-f),
                (ast::UnaryOp::Neg, Literal::Triple(a)) => Literal::Triple([-a[0], -a[1], -a[2]]),
                (ast::UnaryOp::Not, Literal::Int(i)) => {
                    return Some((Literal::Int((i == 0) as i32), Type::INT));
                }
                (ast::UnaryOp::Not, Literal::Float(f)) => {
                    return Some((Literal::Int((f == 0.0) as i32), Type::INT));
                }
                (ast::UnaryOp::BitNot, Literal::Int(i)) => Literal::Int(!i),
                _ => return None,
            };
            Some((r, t))
        }
        ExprKind::Binary { op, lhs, rhs } => {
            let (a, ta) = eval_typed(lhs)?;
            let (b, tb) = eval_typed(rhs)?;
            binary(*op, a, ta, b, tb)
        }
        ExprKind::Ternary { cond, then_expr, else_expr } => {
            let (c, _) = eval_typed(cond)?;
            let truth = match c {
                Literal::Int(i) => i != 0,
                Literal::Float(f) => f != 0.0,
                _ => return None,
            };
            let (a, ta) = eval_typed(then_expr)?;
            let (b, tb) = eval_typed(else_expr)?;
            let t = conv::arith_common(ta, tb).or(if ta == tb { Some(ta) } else { None })?;
            let (a, b) = (convert(a, ta, t)?, convert(b, tb, t)?);
            Some((if truth { a } else { b }, t))
        }
        ExprKind::Cast { ty, operand } => {
            let to = simple_type(&ty.name)?;
            let (v, t) = eval_typed(operand)?;
            Some((explicit(v, t, to)?, to))
        }
        ExprKind::TypeCtor { ty, args } => {
            let to = simple_type(&ty.name)?;
            let vals: Option<Vec<(Literal, Type)>> = args.iter().map(eval_typed).collect();
            let vals = vals?;
            if to.base.is_triple() {
                match vals.as_slice() {
                    [(v, t)] => Some((explicit(v.clone(), *t, to)?, to)),
                    [a, b, c] => {
                        let f = |x: &(Literal, Type)| match convert(x.0.clone(), x.1, Type::FLOAT) {
                            Some(Literal::Float(f)) => Some(f),
                            _ => None,
                        };
                        Some((Literal::Triple([f(a)?, f(b)?, f(c)?]), to))
                    }
                    _ => None,
                }
            } else if to.base == BaseType::Int || to.base == BaseType::Float {
                match vals.as_slice() {
                    [(v, t)] => Some((explicit(v.clone(), *t, to)?, to)),
                    _ => None,
                }
            } else {
                None
            }
        }
        ExprKind::InitList(items) => {
            let vals: Option<Vec<(Literal, Type)>> = items.iter().map(eval_typed).collect();
            let vals = vals?;
            let first = vals.first()?.1;
            let elem = vals.iter().try_fold(first, |acc, (_, t)| {
                if *t == acc { Some(acc) } else { conv::arith_common(acc, *t) }
            })?;
            let lits: Option<Vec<Literal>> = vals.into_iter().map(|(l, t)| convert(l, t, elem)).collect();
            let n = u32::try_from(items.len()).ok()?;
            Some((Literal::Aggregate(lits?), Type::array_of(elem.base, n)))
        }
        _ => None,
    }
}

fn simple_type(n: &ast::TypeName) -> Option<Type> {
    Some(match n {
        ast::TypeName::Int => Type::INT,
        ast::TypeName::Float => Type::FLOAT,
        ast::TypeName::Color => Type::COLOR,
        ast::TypeName::Point => Type::POINT,
        ast::TypeName::Vector => Type::VECTOR,
        ast::TypeName::Normal => Type::NORMAL,
        ast::TypeName::String => Type::STRING,
        _ => return None,
    })
}

/// Implicit conversion of a constant (see [`conv`]); arrays element-wise.
pub fn convert(v: Literal, from: Type, to: Type) -> Option<Literal> {
    if from == to {
        return Some(v);
    }
    if from.array.is_some() && from.array == to.array {
        // Constant lists convert element-wise (`float k[] = { 0, 1 }`).
        conv::rank(from.element(), to.element())?;
    } else {
        conv::rank(from, to)?;
    }
    if let Literal::Aggregate(items) = v {
        let items: Option<Vec<Literal>> =
            items.into_iter().map(|l| convert(l, from.element(), to.element())).collect();
        return Some(Literal::Aggregate(items?));
    }
    scalar(v, to)
}

/// Explicit conversion (casts and one-argument constructors): also
/// float -> int, truncating toward zero.
fn explicit(v: Literal, from: Type, to: Type) -> Option<Literal> {
    if from.is_array() || to.is_array() {
        return None;
    }
    match (v, to.base) {
        (Literal::Float(f), BaseType::Int) => Some(Literal::Int(float_to_int(f))),
        (v, _) => convert(v, from, to),
    }
}

/// C's truncation, with NaN -> 0 and saturation (as the interpreter).
pub fn float_to_int(f: f32) -> i32 {
    f as i32
}

fn scalar(v: Literal, to: Type) -> Option<Literal> {
    let as_f = |v: &Literal| match v {
        Literal::Int(i) => Some(*i as f32),
        Literal::Float(f) => Some(*f),
        _ => None,
    };
    match to.base {
        BaseType::Float => as_f(&v).map(Literal::Float),
        b if b.is_triple() => match v {
            Literal::Triple(t) => Some(Literal::Triple(t)),
            v => as_f(&v).map(|f| Literal::Triple([f; 3])),
        },
        BaseType::Matrix => as_f(&v).map(|f| {
            let mut m = [0.0; 16];
            for i in 0..4 {
                m[i * 5] = f;
            }
            Literal::Matrix(m)
        }),
        _ => None,
    }
}

fn binary(op: ast::BinaryOp, a: Literal, ta: Type, b: Literal, tb: Type) -> Option<(Literal, Type)> {
    use ast::BinaryOp as B;
    if ta == Type::STRING && tb == Type::STRING {
        let (Literal::String(x), Literal::String(y)) = (&a, &b) else { return None };
        return match op {
            B::Eq => Some((Literal::Int((x == y) as i32), Type::INT)),
            B::Ne => Some((Literal::Int((x != y) as i32), Type::INT)),
            _ => None,
        };
    }
    let t = conv::arith_common(ta, tb)?;
    if t.base == BaseType::Matrix {
        return None;
    }
    let a = convert(a, ta, t)?;
    let b = convert(b, tb, t)?;
    let truth = |l: &Literal| match l {
        Literal::Int(i) => *i != 0,
        Literal::Float(f) => *f != 0.0,
        Literal::Triple(v) => v.iter().any(|x| *x != 0.0),
        _ => false,
    };
    let bool_ = |x: bool| Some((Literal::Int(x as i32), Type::INT));
    match op {
        B::And => return bool_(truth(&a) && truth(&b)),
        B::Or => return bool_(truth(&a) || truth(&b)),
        _ => {}
    }
    match (a, b) {
        (Literal::Int(x), Literal::Int(y)) => {
            let v = match op {
                B::Add => x.wrapping_add(y),
                B::Sub => x.wrapping_sub(y),
                B::Mul => x.wrapping_mul(y),
                B::Div => {
                    if y == 0 {
                        0
                    } else {
                        x.wrapping_div(y)
                    }
                }
                B::Mod => {
                    if y == 0 {
                        0
                    } else {
                        x.wrapping_rem(y)
                    }
                }
                B::Eq => (x == y) as i32,
                B::Ne => (x != y) as i32,
                B::Lt => (x < y) as i32,
                B::Le => (x <= y) as i32,
                B::Gt => (x > y) as i32,
                B::Ge => (x >= y) as i32,
                B::BitAnd => x & y,
                B::BitOr => x | y,
                B::BitXor => x ^ y,
                B::Shl => x.wrapping_shl(y as u32),
                B::Shr => x.wrapping_shr(y as u32),
                B::And | B::Or => unreachable_bool(),
            };
            Some((Literal::Int(v), Type::INT))
        }
        (Literal::Float(x), Literal::Float(y)) => {
            let f = |v: f32| Some((Literal::Float(v), Type::FLOAT));
            match op {
                B::Add => f(x + y),
                B::Sub => f(x - y),
                B::Mul => f(x * y),
                B::Div => f(if y == 0.0 { 0.0 } else { x / y }),
                B::Mod => f(if y == 0.0 { 0.0 } else { x % y }),
                B::Eq => bool_(x == y),
                B::Ne => bool_(x != y),
                B::Lt => bool_(x < y),
                B::Le => bool_(x <= y),
                B::Gt => bool_(x > y),
                B::Ge => bool_(x >= y),
                _ => None,
            }
        }
        (Literal::Triple(x), Literal::Triple(y)) => {
            let m = |g: &dyn Fn(f32, f32) -> f32| {
                Some((Literal::Triple([g(x[0], y[0]), g(x[1], y[1]), g(x[2], y[2])]), t))
            };
            match op {
                B::Add => m(&|a, b| a + b),
                B::Sub => m(&|a, b| a - b),
                B::Mul => m(&|a, b| a * b),
                B::Div => m(&|a, b| if b == 0.0 { 0.0 } else { a / b }),
                B::Eq => bool_(x == y),
                B::Ne => bool_(x != y),
                _ => None,
            }
        }
        _ => None,
    }
}

/// `&&`/`||` return before the integer table; this keeps the match total
/// without a panic path.
fn unreachable_bool() -> i32 {
    0
}
