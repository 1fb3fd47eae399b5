//! Constant folding of expressions and simplification of statements.
//!
//! Expression folding evaluates a pure expression whose operands are
//! literals with the interpreter's own functions (`interp::ops` for
//! operators and conversions, [`call_pure_builtin`] for builtins,
//! [`format_osl`] for `format`), so a folded value is bit for bit the value
//! the interpreter would compute. An expression that would make the
//! interpreter fail (an operator on the wrong shapes) is left alone, and so
//! is a dynamic index out of range (its clamp is counted at run time), and
//! `faceforward(N, I)`, which reads the geometric normal.
//!
//! A `Select` with a literal condition, a `Convert` to the operand's own
//! type, and the identities `x * 1`, `1 * x`, `x / 1`, `x - (+0)`,
//! `x + (-0)` (and `x + 0` for ints), a constant element of a `Compose`
//! (the part itself), which are exact for every float
//! including signed zeros, infinities and NaN (a NaN stays a NaN), become
//! *aliases* of an operand: every use is redirected to it. An
//! operand is always available wherever its user is (the validator checks
//! that at the user's `Emit`), so redirecting keeps the IR valid.
//!
//! Statement simplification (per block, children first): an `If` with a
//! literal condition is replaced by the chosen branch; nested plain blocks
//! are flattened into their parent (this only widens where emitted values
//! are visible); an `If` with two empty branches and empty `Emit`s are
//! dropped; statements after a `Break`, `Continue` or `Return` in the same
//! block are unreachable and dropped; a `Loop` whose body begins with
//! `Break` (a `for`/`while` whose condition folded to false) runs no body
//! statement and is dropped. Dropping such a loop saves the one budget unit
//! its single iteration would have spent (see the module docs of
//! [`crate::opt`] for what this means for budget stops).

use super::stats::OptStats;
use super::walk::{H, map_operands, map_stmt_uses, visit_blocks_mut};
use nimbus_lang_exec::interp::{self, Value, call_pure_builtin, format_osl};
use nimbus_lang_front::ir::{
    Arena, BinaryOp, Block, Expression, Function, Handle, Literal, Module, Statement,
};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::validate::is_pointer_expr;

/// The literal for a value, if it has one (closures only when empty).
pub(super) fn value_to_literal(v: &Value) -> Option<Literal> {
    Some(match v {
        Value::Int(i) => Literal::Int(*i),
        Value::Float(f) => Literal::Float(*f),
        Value::Triple(t) => Literal::Triple(*t),
        Value::Matrix(m) => Literal::Matrix(*m),
        Value::String(s) => Literal::String(s.clone()),
        Value::Closure(c) if *c == nimbus_lang_exec::closure::ClosureValue::NULL => Literal::NullClosure,
        Value::Closure(_) => return None,
        Value::Aggregate(items) => {
            Literal::Aggregate(items.iter().map(value_to_literal).collect::<Option<_>>()?)
        }
    })
}

/// Element `idx` of a value, as the interpreter reads it.
pub(super) fn element(v: &Value, idx: usize) -> Option<Value> {
    match v {
        Value::Aggregate(items) => items.get(idx).cloned(),
        Value::Triple(t) => t.get(idx).map(|x| Value::Float(*x)),
        Value::Matrix(m) => m.get(idx).map(|x| Value::Float(*x)),
        _ => None,
    }
}

/// `x * 1`, `1 * x`, `x / 1`, `x - (+0)` and `x + (-0)` are exactly `x`
/// in IEEE arithmetic (and in wrapping int arithmetic) for every `x`, signed
/// zeros and infinities included: the operand that is kept, if any.
fn identity_operand(op: BinaryOp, l: H, lv: Option<&Value>, r: H, rv: Option<&Value>) -> Option<H> {
    let one = |v: Option<&Value>| match v {
        Some(Value::Int(1)) => true,
        Some(Value::Float(f)) => f.to_bits() == 1.0f32.to_bits(),
        Some(Value::Triple(t)) => t.iter().all(|f| f.to_bits() == 1.0f32.to_bits()),
        _ => false,
    };
    let zero_bits = |v: Option<&Value>, bits: u32| match v {
        Some(Value::Int(0)) => true,
        Some(Value::Float(f)) => f.to_bits() == bits,
        Some(Value::Triple(t)) => t.iter().all(|f| f.to_bits() == bits),
        _ => false,
    };
    match op {
        BinaryOp::Mul if one(rv) => Some(l),
        BinaryOp::Mul if one(lv) => Some(r),
        BinaryOp::Div if one(rv) => Some(l),
        BinaryOp::Sub if zero_bits(rv, 0.0f32.to_bits()) => Some(l),
        BinaryOp::Add if zero_bits(rv, (-0.0f32).to_bits()) && !matches!(rv, Some(Value::Int(_))) => Some(l),
        BinaryOp::Add if zero_bits(lv, (-0.0f32).to_bits()) && !matches!(lv, Some(Value::Int(_))) => Some(r),
        BinaryOp::Add if matches!(rv, Some(Value::Int(0))) => Some(l),
        BinaryOp::Add if matches!(lv, Some(Value::Int(0))) => Some(r),
        _ => None,
    }
}

enum Fold {
    None,
    Literal(Literal),
    Alias(H),
}

fn literal_value(func: &Function, h: H) -> Option<Value> {
    match &func.expressions[h] {
        Expression::Literal(l) => Some(Value::from_literal(l)),
        _ => None,
    }
}

/// A literal int index in `[0, len)`, or `None` (not literal, or it would
/// be clamped).
fn index_in_range(func: &Function, h: H, len: usize) -> Option<usize> {
    match literal_value(func, h)? {
        Value::Int(i) if i >= 0 && (i as usize) < len => Some(i as usize),
        _ => None,
    }
}

fn fold_one(module: &Module, func: &Function, h: H, e: &Expression) -> Fold {
    let ty = func.expr_type(h);
    let lit = |x: H| literal_value(func, x);
    let value: Option<Value> = match e {
        Expression::Unary { op, operand } => lit(*operand).and_then(|v| interp::unary_op(*op, &v).ok()),
        Expression::Binary { op, left, right } => match (lit(*left), lit(*right)) {
            (Some(a), Some(b)) => interp::binary_op(*op, &a, &b).ok(),
            (a, b) => {
                if let Some(keep) = identity_operand(*op, *left, a.as_ref(), *right, b.as_ref())
                    && func.expr_type(keep) == ty
                {
                    return Fold::Alias(keep);
                }
                None
            }
        },
        Expression::Convert { operand, to } => {
            if func.expr_type(*operand) == *to {
                return Fold::Alias(*operand);
            }
            lit(*operand).and_then(|v| interp::convert_value(&v, *to).ok())
        }
        Expression::Select { condition, accept, reject } => match lit(*condition).and_then(|c| c.truthy()) {
            Some(c) => {
                let chosen = if c { *accept } else { *reject };
                if func.expr_type(chosen) == ty {
                    return Fold::Alias(chosen);
                }
                lit(chosen)
            }
            None => None,
        },
        Expression::Compose { components } => {
            let values: Option<Vec<Value>> = components.iter().map(|c| lit(*c)).collect();
            values.and_then(|vals| {
                if ty.is_array() || matches!(ty.base, nimbus_lang_front::types::BaseType::Struct(_)) {
                    return Some(Value::Aggregate(vals));
                }
                let floats: Option<Vec<f32>> = vals.iter().map(Value::as_float).collect();
                let floats = floats?;
                match floats.len() {
                    3 if ty.is_triple() => Some(Value::Triple([floats[0], floats[1], floats[2]])),
                    16 if ty == nimbus_lang_front::types::Type::MATRIX => {
                        Some(Value::Matrix(std::array::from_fn(|i| floats[i])))
                    }
                    _ => None,
                }
            })
        }
        Expression::AccessIndex { base, index } if !is_pointer_expr(func, *base) => {
            // An element of a value just composed is that part.
            if let Expression::Compose { components } = &func.expressions[*base]
                && let Some(&part) = components.get(*index as usize)
                && func.expr_type(part) == ty
            {
                return Fold::Alias(part);
            }
            lit(*base).and_then(|b| element(&b, *index as usize))
        }
        Expression::Access { base, index } if !is_pointer_expr(func, *base) => lit(*base).and_then(|b| {
            let len = match &b {
                Value::Aggregate(items) => items.len(),
                Value::Triple(_) => 3,
                _ => return None,
            };
            element(&b, index_in_range(func, *index, len)?)
        }),
        Expression::AccessMatrix { base, row, col } if !is_pointer_expr(func, *base) => {
            match (lit(*base), index_in_range(func, *row, 4), index_in_range(func, *col, 4)) {
                (Some(Value::Matrix(m)), Some(r), Some(c)) => Some(Value::Float(m[r * 4 + c])),
                _ => None,
            }
        }
        Expression::Builtin { func: b, args } => {
            let values: Option<Vec<Value>> = args.iter().map(|a| lit(*a)).collect();
            let name = nimbus_lang_front::builtins::TABLE.get(b.builtin as usize).map(|e| e.name);
            match (values, name) {
                // faceforward(N, I) reads the geometric normal Ng.
                (Some(vals), Some("faceforward")) if vals.len() == 2 => None,
                (Some(vals), Some("format")) => match vals.first() {
                    Some(Value::String(f)) => Some(Value::String(format_osl(f, &vals[1..]))),
                    _ => None,
                },
                (Some(vals), Some(name)) => call_pure_builtin(name, &vals, ty).ok(),
                _ => None,
            }
        }
        _ => None,
    };
    match value.filter(|v| v.fits(module, ty, false)).and_then(|v| value_to_literal(&v)) {
        Some(l) => Fold::Literal(l),
        None => Fold::None,
    }
}

/// Folds every foldable expression of `func`, in arena order (operands
/// first, so chains fold in one sweep). Returns true if anything changed.
pub(super) fn fold_expressions(module: &Module, func: &mut Function, stats: &mut OptStats) -> bool {
    let n = func.expressions.len();
    let mut alias: Vec<H> = (0..n).map(Handle::from_index).collect();
    let mut any_alias = false;
    let mut changed = false;
    for i in 0..n {
        let h = Handle::from_index(i);
        if matches!(func.expressions[h], Expression::Literal(_)) {
            continue;
        }
        if any_alias {
            let mut e = func.expressions[h].clone();
            map_operands(&mut e, &mut |x| alias[x.index()]);
            func.expressions[h] = e;
        }
        let e = func.expressions[h].clone();
        match fold_one(module, func, h, &e) {
            Fold::Literal(l) => {
                func.expressions[h] = Expression::Literal(l);
                stats.folded_constants += 1;
                changed = true;
            }
            Fold::Alias(a) => {
                alias[i] = alias[a.index()];
                any_alias = true;
                stats.aliased += 1;
                changed = true;
            }
            Fold::None => {}
        }
    }
    if any_alias {
        visit_blocks_mut(func, &mut |b: &mut Block| {
            for s in &mut b.stmts {
                map_stmt_uses(s, &mut |x| alias[x.index()]);
            }
        });
    }
    changed
}

fn truthy(exprs: &Arena<Expression>, h: H) -> Option<bool> {
    match &exprs[h] {
        Expression::Literal(l) => Value::from_literal(l).truthy(),
        _ => None,
    }
}

fn is_terminator(s: &Statement) -> bool {
    matches!(s, Statement::Break | Statement::Continue | Statement::Return { .. })
}

/// Simplifies the statements of every block of `func` (see the module
/// docs). Returns true if anything changed.
pub(super) fn simplify_statements(func: &mut Function, stats: &mut OptStats) -> bool {
    let mut changed = false;
    let exprs = &func.expressions;
    for a in &mut func.arguments {
        if let Some(d) = &mut a.default {
            changed |= simplify_block(exprs, d, stats);
        }
    }
    changed |= simplify_block(exprs, &mut func.body, stats);
    changed
}

/// Counts the statements of a block, nested ones included.
pub(super) fn count_stmts(block: &Block) -> usize {
    block
        .stmts
        .iter()
        .map(|s| 1 + super::walk::sub_blocks(s).into_iter().map(count_stmts).sum::<usize>())
        .sum()
}

fn simplify_block(func: &Arena<Expression>, block: &mut Block, stats: &mut OptStats) -> bool {
    let old = std::mem::take(block);
    let mut changed = false;
    let mut terminated = false;
    let mut items: Vec<(Statement, Span)> = old.stmts.into_iter().zip(old.spans).collect::<Vec<_>>();
    items.reverse();
    // A work list: flattened blocks push their statements back on it.
    while let Some((stmt, span)) = items.pop() {
        if terminated {
            stats.removed_statements +=
                1 + super::walk::sub_blocks(&stmt).into_iter().map(count_stmts).sum::<usize>();
            changed = true;
            continue;
        }
        match stmt {
            Statement::Emit(r) if r.is_empty() => {
                changed = true;
            }
            Statement::Block(mut b) => {
                simplify_block(func, &mut b, stats);
                changed = true;
                for item in b.stmts.into_iter().zip(b.spans).rev() {
                    items.push(item);
                }
            }
            Statement::If { condition, mut accept, mut reject } => match truthy(func, condition) {
                Some(c) => {
                    let (chosen, dropped) = if c { (accept, reject) } else { (reject, accept) };
                    stats.removed_statements += 1 + count_stmts(&dropped);
                    stats.folded_branches += 1;
                    changed = true;
                    items.push((Statement::Block(chosen), span));
                }
                None => {
                    changed |= simplify_block(func, &mut accept, stats);
                    changed |= simplify_block(func, &mut reject, stats);
                    if accept.is_empty() && reject.is_empty() {
                        stats.removed_statements += 1;
                        changed = true;
                    } else {
                        block.push(Statement::If { condition, accept, reject }, span);
                    }
                }
            },
            Statement::Loop { mut body, mut continuing, break_if } => {
                changed |= simplify_block(func, &mut body, stats);
                changed |= simplify_block(func, &mut continuing, stats);
                if matches!(body.stmts.first(), Some(Statement::Break)) {
                    stats.removed_statements += 1 + count_stmts(&body) + count_stmts(&continuing);
                    stats.folded_branches += 1;
                    changed = true;
                } else {
                    block.push(Statement::Loop { body, continuing, break_if }, span);
                }
            }
            other => {
                terminated = is_terminator(&other);
                block.push(other, span);
            }
        }
    }
    changed
}
