//! What a layer reads once `isconnected` is folded: the folded values of
//! its `isconnected` calls and the parameters its reachable code reads
//! (which decides the fields it binds by name). Imports only the IR.

use std::collections::{HashMap, HashSet};

use nimbus_lang_front::ir::{BinaryOp, Block, Expression, Function, Handle, Literal, Statement, UnaryOp};
use nimbus_lang_front::types::Type;

/// CallResult handle -> folded `isconnected` value, for every
/// `isconnected` call of `f` (in its body and its parameters' defaults).
pub(super) fn isconnected_values(f: &Function, connected: &[i32]) -> HashMap<usize, i32> {
    fn walk(f: &Function, b: &Block, connected: &[i32], out: &mut HashMap<usize, i32>) {
        for (s, _) in b.iter() {
            match s {
                Statement::Block(inner) => walk(f, inner, connected, out),
                Statement::If { accept, reject, .. } => {
                    walk(f, accept, connected, out);
                    walk(f, reject, connected, out);
                }
                Statement::Loop { body, continuing, .. } => {
                    walk(f, body, connected, out);
                    walk(f, continuing, connected, out);
                }
                Statement::CallBuiltin { func, arguments, result: Some(r) }
                    if func.name() == "isconnected" =>
                {
                    let v = match arguments.first().map(|a| &f.expressions[*a]) {
                        Some(Expression::Argument(i)) => connected.get(*i as usize).copied().unwrap_or(0),
                        _ => 0,
                    };
                    out.insert(r.index(), v);
                }
                _ => {}
            }
        }
    }
    let mut out = HashMap::new();
    walk(f, &f.body, connected, &mut out);
    for a in &f.arguments {
        if let Some(d) = &a.default {
            walk(f, d, connected, &mut out);
        }
    }
    out
}

/// The value of an int expression that only depends on literals and
/// folded `isconnected` results.
pub(super) fn const_int(
    f: &Function,
    consts: &HashMap<usize, i32>,
    h: Handle<Expression>,
    depth: u32,
) -> Option<i32> {
    if depth > 32 {
        return None;
    }
    let c = |x: Handle<Expression>| const_int(f, consts, x, depth + 1);
    match &f.expressions[h] {
        Expression::Literal(Literal::Int(i)) => Some(*i),
        Expression::CallResult => consts.get(&h.index()).copied(),
        Expression::Unary { op: UnaryOp::Not, operand } => c(*operand).map(|v| i32::from(v == 0)),
        Expression::Binary { op, left, right } if f.expr_type(*left) == Type::INT => {
            let (a, b) = (c(*left)?, c(*right)?);
            Some(match op {
                BinaryOp::Eq => i32::from(a == b),
                BinaryOp::Ne => i32::from(a != b),
                BinaryOp::Lt => i32::from(a < b),
                BinaryOp::Le => i32::from(a <= b),
                BinaryOp::Gt => i32::from(a > b),
                BinaryOp::Ge => i32::from(a >= b),
                BinaryOp::LogicalAnd => i32::from(a != 0 && b != 0),
                BinaryOp::LogicalOr => i32::from(a != 0 || b != 0),
                BinaryOp::BitAnd => a & b,
                BinaryOp::BitOr => a | b,
                BinaryOp::BitXor => a ^ b,
                _ => return None,
            })
        }
        _ => None,
    }
}

/// The shader parameters (argument indices) that the reachable code of
/// `blocks` reads: loads of them (or of their elements) in `Emit`s, and
/// arguments of calls. An `If` whose condition is constant only counts the
/// branch it takes.
pub(super) fn read_params(f: &Function, consts: &HashMap<usize, i32>, blocks: &[&Block]) -> HashSet<usize> {
    fn root_arg(f: &Function, mut h: Handle<Expression>) -> Option<usize> {
        loop {
            match &f.expressions[h] {
                Expression::Argument(i) => return Some(*i as usize),
                Expression::Access { base, .. }
                | Expression::AccessIndex { base, .. }
                | Expression::AccessMatrix { base, .. }
                    if *base < h =>
                {
                    h = *base
                }
                _ => return None,
            }
        }
    }
    fn walk(f: &Function, consts: &HashMap<usize, i32>, b: &Block, out: &mut HashSet<usize>) {
        for (s, _) in b.iter() {
            match s {
                Statement::Emit(r) => {
                    for h in r.iter() {
                        if h.index() < f.expressions.len()
                            && let Expression::Load { pointer } = &f.expressions[h]
                            && let Some(i) = root_arg(f, *pointer)
                        {
                            out.insert(i);
                        }
                    }
                }
                Statement::Block(inner) => walk(f, consts, inner, out),
                Statement::If { condition, accept, reject } => match const_int(f, consts, *condition, 0) {
                    Some(0) => walk(f, consts, reject, out),
                    Some(_) => walk(f, consts, accept, out),
                    None => {
                        walk(f, consts, accept, out);
                        walk(f, consts, reject, out);
                    }
                },
                Statement::Loop { body, continuing, .. } => {
                    walk(f, consts, body, out);
                    walk(f, consts, continuing, out);
                }
                Statement::Call { arguments, .. } => {
                    out.extend(arguments.iter().filter_map(|a| root_arg(f, *a)));
                }
                Statement::CallBuiltin { func, arguments, .. } if func.name() != "isconnected" => {
                    out.extend(arguments.iter().filter_map(|a| root_arg(f, *a)));
                }
                _ => {}
            }
        }
    }
    let mut out = HashSet::new();
    for b in blocks {
        walk(f, consts, b, &mut out);
    }
    out
}
