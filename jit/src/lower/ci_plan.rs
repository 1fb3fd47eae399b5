//! How the shader writes `Ci`, decided before any code is emitted: the
//! [`CiPlan`] that the prologue and epilogue (`entry`) follow.
//!
//! The plan is one of: `Ci` *deferred* to variables (the shader stores `Ci`
//! once, with a closure of static shape, and nothing else names `Ci`);
//! `Ci` cleared on entry unless a store to `Ci` provably runs before
//! anything can read `Ci` or end the shader (`first_store`); or neither
//! (cleared on entry, in memory). `entry`'s module docs say why each keeps
//! the ABI's guarantees.
//!
//! Pure analysis of the IR: imports nothing of `lower/`.

use nimbus_lang::ir::{self, Block, Expression, Function, Global, Handle, Statement};

/// What [`ci_plan`] found about the shader's writes of `Ci`.
#[derive(Copy, Clone, Debug, Default)]
pub(super) struct CiPlan {
    /// The top-level statement (index into the body) that stores `Ci`
    /// before anything can read `Ci` or end the shader.
    pub first_store: Option<usize>,
    /// `Ci` lives in variables (see `entry`): the one store of
    /// `Ci` (none: the shader never names `Ci`, which stays the null
    /// closure) and its value's static lobe count.
    pub deferred: Option<(Option<Handle<Expression>>, u8)>,
}

/// Expression `h` of `f`, if in range.
pub(super) fn expr(f: &Function, h: Handle<Expression>) -> Option<&Expression> {
    (h.index() < f.expressions.len()).then(|| &f.expressions[h])
}

/// Whether `h` is a pointer expression rooted at `Ci`.
fn rooted_at_ci(f: &Function, h: Handle<Expression>) -> bool {
    let mut h = h;
    // Bounded by the arena: each step goes to an earlier expression in
    // valid IR; the count guards invalid IR.
    for _ in 0..f.expressions.len() + 1 {
        if h.index() >= f.expressions.len() {
            return false;
        }
        match &f.expressions[h] {
            Expression::Global(Global::Ci) => return true,
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => h = *base,
            _ => return false,
        }
    }
    false
}

/// Whether running `b` can neither read nor write `Ci` nor leave the
/// shader early (no loop, which may stop on the budget; no return; no user
/// call).
fn quiet(f: &Function, b: &Block) -> bool {
    b.stmts.iter().all(|s| match s {
        Statement::Emit(range) => range.iter().all(|h| match expr(f, h) {
            Some(Expression::Load { pointer }) => !rooted_at_ci(f, *pointer),
            Some(_) => true,
            None => false,
        }),
        Statement::Store { pointer, .. } => !rooted_at_ci(f, *pointer),
        Statement::Block(b) => quiet(f, b),
        Statement::If { accept, reject, .. } => quiet(f, accept) && quiet(f, reject),
        Statement::CallBuiltin { arguments, .. } => arguments.iter().all(|a| !rooted_at_ci(f, *a)),
        Statement::Loop { .. }
        | Statement::Return { .. }
        | Statement::Call { .. }
        | Statement::Break
        | Statement::Continue => false,
    })
}

/// Every use of a pointer rooted at `Ci` in `b` (and its nested blocks):
/// `Some(store value)` for a direct `Ci = value`, `None` for anything else
/// (a load, an argument of a call or builtin, a store through an access).
fn ci_uses(f: &Function, b: &Block, out: &mut Vec<Option<Handle<Expression>>>) {
    for s in &b.stmts {
        match s {
            Statement::Emit(range) => {
                for h in range.iter() {
                    if let Some(Expression::Load { pointer }) = expr(f, h)
                        && rooted_at_ci(f, *pointer)
                    {
                        out.push(None);
                    }
                }
            }
            Statement::Store { pointer, value } if rooted_at_ci(f, *pointer) => {
                let direct = matches!(expr(f, *pointer), Some(Expression::Global(Global::Ci)));
                out.push(direct.then_some(*value));
            }
            Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } => {
                out.extend(arguments.iter().filter(|a| rooted_at_ci(f, **a)).map(|_| None));
            }
            Statement::Block(b) => ci_uses(f, b, out),
            Statement::If { accept, reject, .. } => {
                ci_uses(f, accept, out);
                ci_uses(f, reject, out);
            }
            Statement::Loop { body, continuing, .. } => {
                ci_uses(f, body, out);
                ci_uses(f, continuing, out);
            }
            _ => {}
        }
    }
}

/// See [`CiPlan`]. `shapes` are the shader's static lobe counts
/// (`super::shape::static_lobes`); `callees_name_ci` says whether any user
/// function the shader calls has a `Ci` expression. The parameters'
/// default code runs first, so it is scanned (and must be quiet) too.
pub(super) fn ci_plan(f: &Function, shapes: &[Option<u8>], callees_name_ci: bool) -> CiPlan {
    let mut uses = Vec::new();
    ci_uses(f, &f.body, &mut uses);
    for d in f.arguments.iter().filter_map(|a| a.default.as_ref()) {
        ci_uses(f, d, &mut uses);
    }
    if let ([Some(v)], false) = (uses.as_slice(), callees_name_ci)
        && let Some(Some(n)) = shapes.get(v.index())
    {
        return CiPlan { first_store: None, deferred: Some((Some(*v), *n)) };
    }
    if uses.is_empty() && !callees_name_ci {
        return CiPlan { first_store: None, deferred: Some((None, 0)) };
    }
    if !f.arguments.iter().filter_map(|a| a.default.as_ref()).all(|d| quiet(f, d)) {
        return CiPlan::default();
    }
    for (i, s) in f.body.stmts.iter().enumerate() {
        if let Statement::Store { pointer, .. } = s
            && matches!(expr(f, *pointer), Some(Expression::Global(Global::Ci)))
        {
            return CiPlan { first_store: Some(i), deferred: None };
        }
        if !quiet(f, &Block { stmts: vec![s.clone()], spans: Vec::new() }) {
            break;
        }
    }
    CiPlan::default()
}

/// Whether any user function `f` calls (directly or not) has a `Ci`
/// expression (reads or writes `Ci` through the pointer it is passed).
pub(super) fn reachable_name_ci(module: &ir::Module, f: &ir::Function) -> bool {
    fn calls(b: &ir::Block, out: &mut Vec<Handle<ir::Function>>) {
        for s in &b.stmts {
            match s {
                Statement::Call { function, .. } => out.push(*function),
                Statement::Block(b) => calls(b, out),
                Statement::If { accept, reject, .. } => {
                    calls(accept, out);
                    calls(reject, out);
                }
                Statement::Loop { body, continuing, .. } => {
                    calls(body, out);
                    calls(continuing, out);
                }
                _ => {}
            }
        }
    }
    let mut todo = Vec::new();
    calls(&f.body, &mut todo);
    for a in &f.arguments {
        if let Some(d) = &a.default {
            calls(d, &mut todo);
        }
    }
    let mut seen = vec![false; module.functions.len()];
    while let Some(h) = todo.pop() {
        if h.index() >= module.functions.len() {
            // Invalid IR: be conservative (the call fails to lower anyway).
            return true;
        }
        if std::mem::replace(&mut seen[h.index()], true) {
            continue;
        }
        let g = &module.functions[h];
        if g.expressions.iter().any(|(_, e)| matches!(e, Expression::Global(ir::Global::Ci))) {
            return true;
        }
        calls(&g.body, &mut todo);
    }
    false
}
