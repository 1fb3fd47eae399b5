//! Which locals can live in Cranelift variables (SSA registers) instead of
//! stack slots.
//!
//! A local is promoted when its type is `int`, `string`, `float` or a
//! triple (not an array) and every `Local` expression naming it is used
//! only as the `pointer` of a `Load` or of a `Store`: then its address is
//! never taken (no access chain, no `output` argument of a call or
//! builtin), so reads and writes can be `use_var`/`def_var` and Cranelift's
//! SSA construction keeps the value in registers across loops. Anything
//! else keeps its stack slot. Promotion changes no result: a variable is
//! zero-initialised at entry exactly as the slot would be.
//!
//! The shader's own parameters are promoted by the same rule
//! ([`promotable_args`]): the prologue then reads a given value straight
//! from the parameter block into the variable, and the epilogue writes an
//! output from its variable, with no frame slot in between.

use nimbus_lang::ir::{Block, Expression, Function, Handle, Statement};

/// `promotable[i]` for local `i` of `f`.
pub(super) fn promotable_locals(
    f: &Function,
    scalar: impl Fn(nimbus_lang::types::Type) -> bool,
) -> Vec<bool> {
    let ok: Vec<bool> = f.locals.iter().map(|(_, l)| scalar(l.ty)).collect();
    promotable(f, ok, |e| match e {
        Expression::Local(l) => Some(l.index()),
        _ => None,
    })
}

/// `promotable[i]` for argument `i` of `f` (meaningful for the shader,
/// whose arguments live in its own frame).
pub(super) fn promotable_args(f: &Function, scalar: impl Fn(nimbus_lang::types::Type) -> bool) -> Vec<bool> {
    let ok: Vec<bool> = f.arguments.iter().map(|a| scalar(a.ty)).collect();
    promotable(f, ok, |e| match e {
        Expression::Argument(i) => Some(*i as usize),
        _ => None,
    })
}

/// Clears `ok[i]` for every variable `i` (as `name_of` maps a naming
/// expression to it) whose naming expression has a use other than the
/// pointer of a `Load` or a `Store`.
fn promotable(f: &Function, mut ok: Vec<bool>, name_of: impl Fn(&Expression) -> Option<usize>) -> Vec<bool> {
    // For each expression: the variable it names, if any.
    let local_of = |h: Handle<Expression>| -> Option<usize> {
        if h.index() >= f.expressions.len() {
            return None;
        }
        name_of(&f.expressions[h])
    };
    let mut bad = |h: Handle<Expression>, ok: &mut Vec<bool>| {
        if let Some(i) = local_of(h)
            && let Some(o) = ok.get_mut(i)
        {
            *o = false;
        }
    };
    for (_, e) in f.expressions.iter() {
        match e {
            // The one allowed expression use.
            Expression::Load { .. } => {}
            Expression::Access { base, index } => {
                bad(*base, &mut ok);
                bad(*index, &mut ok);
            }
            Expression::AccessIndex { base, .. } => bad(*base, &mut ok),
            Expression::AccessMatrix { base, row, col } => {
                for h in [base, row, col] {
                    bad(*h, &mut ok);
                }
            }
            Expression::Unary { operand, .. } | Expression::Convert { operand, .. } => bad(*operand, &mut ok),
            Expression::Binary { left, right, .. } | Expression::ClosureAdd { left, right } => {
                bad(*left, &mut ok);
                bad(*right, &mut ok);
            }
            Expression::Select { condition, accept, reject } => {
                for h in [condition, accept, reject] {
                    bad(*h, &mut ok);
                }
            }
            Expression::Compose { components } => components.iter().for_each(|h| bad(*h, &mut ok)),
            Expression::Builtin { args, .. } | Expression::Closure { args, .. } => {
                args.iter().for_each(|h| bad(*h, &mut ok))
            }
            Expression::ClosureMul { closure, weight } => {
                bad(*closure, &mut ok);
                bad(*weight, &mut ok);
            }
            Expression::Literal(_)
            | Expression::Local(_)
            | Expression::Argument(_)
            | Expression::Global(_)
            | Expression::CallResult => {}
        }
    }
    fn stmts(b: &Block, ok: &mut Vec<bool>, bad: &mut dyn FnMut(Handle<Expression>, &mut Vec<bool>)) {
        for s in &b.stmts {
            match s {
                Statement::Emit(_) | Statement::Break | Statement::Continue => {}
                Statement::Block(b) => stmts(b, ok, bad),
                Statement::If { condition, accept, reject } => {
                    bad(*condition, ok);
                    stmts(accept, ok, bad);
                    stmts(reject, ok, bad);
                }
                Statement::Loop { body, continuing, break_if } => {
                    stmts(body, ok, bad);
                    stmts(continuing, ok, bad);
                    if let Some(c) = break_if {
                        bad(*c, ok);
                    }
                }
                Statement::Return { value } => {
                    if let Some(v) = value {
                        bad(*v, ok);
                    }
                }
                // The one allowed statement use: the pointer of a store.
                Statement::Store { value, .. } => bad(*value, ok),
                Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } => {
                    arguments.iter().for_each(|h| bad(*h, ok))
                }
            }
        }
    }
    stmts(&f.body, &mut ok, &mut bad);
    for a in &f.arguments {
        if let Some(d) = &a.default {
            stmts(d, &mut ok, &mut bad);
        }
    }
    ok
}
