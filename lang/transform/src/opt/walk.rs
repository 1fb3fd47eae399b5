//! Traversal helpers shared by the passes: rewriting the operands of an
//! expression (reading them is [`Expression::operands`], shared with the
//! validator), the expression uses of a statement, and visitors over every
//! block of a function (its body and the parameter default blocks).

use nimbus_lang_front::ir::{Block, Expression, Function, Handle, Statement};

pub(crate) type H = Handle<Expression>;

/// Rewrites every operand handle of `e` through `f`.
pub(crate) fn map_operands(e: &mut Expression, f: &mut impl FnMut(H) -> H) {
    match e {
        Expression::Literal(_)
        | Expression::Local(_)
        | Expression::Argument(_)
        | Expression::Global(_)
        | Expression::CallResult => {}
        Expression::Access { base, index } => {
            *base = f(*base);
            *index = f(*index);
        }
        Expression::AccessIndex { base, .. } => *base = f(*base),
        Expression::AccessMatrix { base, row, col } => {
            *base = f(*base);
            *row = f(*row);
            *col = f(*col);
        }
        Expression::Load { pointer } => *pointer = f(*pointer),
        Expression::Unary { operand, .. } | Expression::Convert { operand, .. } => *operand = f(*operand),
        Expression::Binary { left, right, .. } | Expression::ClosureAdd { left, right } => {
            *left = f(*left);
            *right = f(*right);
        }
        Expression::Select { condition, accept, reject } => {
            *condition = f(*condition);
            *accept = f(*accept);
            *reject = f(*reject);
        }
        Expression::Compose { components: hs }
        | Expression::Builtin { args: hs, .. }
        | Expression::Closure { args: hs, .. } => hs.iter_mut().for_each(|h| *h = f(*h)),
        Expression::ClosureMul { closure, weight } => {
            *closure = f(*closure);
            *weight = f(*weight);
        }
    }
}

/// The expressions statement `s` itself uses (not those of nested blocks;
/// an `Emit` range is an evaluation, not a use). Call results count as
/// uses, so a call keeps its result expression.
pub(crate) fn stmt_uses(s: &Statement) -> Vec<H> {
    match s {
        Statement::Emit(_)
        | Statement::Block(_)
        | Statement::Break
        | Statement::Continue
        | Statement::Return { value: None } => vec![],
        Statement::If { condition, .. } => vec![*condition],
        Statement::Loop { break_if, .. } => break_if.iter().copied().collect(),
        Statement::Return { value: Some(v) } => vec![*v],
        Statement::Store { pointer, value } => vec![*pointer, *value],
        Statement::Call { arguments, result, .. } | Statement::CallBuiltin { arguments, result, .. } => {
            arguments.iter().copied().chain(result.iter().copied()).collect()
        }
    }
}

/// Rewrites the expression uses of `s` (not nested blocks) through `f`.
pub(crate) fn map_stmt_uses(s: &mut Statement, f: &mut impl FnMut(H) -> H) {
    match s {
        Statement::Emit(_) | Statement::Block(_) | Statement::Break | Statement::Continue => {}
        Statement::If { condition, .. } => *condition = f(*condition),
        Statement::Loop { break_if, .. } => {
            if let Some(c) = break_if {
                *c = f(*c);
            }
        }
        Statement::Return { value } => {
            if let Some(v) = value {
                *v = f(*v);
            }
        }
        Statement::Store { pointer, value } => {
            *pointer = f(*pointer);
            *value = f(*value);
        }
        Statement::Call { arguments, result, .. } | Statement::CallBuiltin { arguments, result, .. } => {
            arguments.iter_mut().for_each(|a| *a = f(*a));
            if let Some(r) = result {
                *r = f(*r);
            }
        }
    }
}

/// The nested blocks of a statement.
pub(crate) fn sub_blocks(s: &Statement) -> Vec<&Block> {
    match s {
        Statement::Block(b) => vec![b],
        Statement::If { accept, reject, .. } => vec![accept, reject],
        Statement::Loop { body, continuing, .. } => vec![body, continuing],
        _ => vec![],
    }
}

pub(crate) fn sub_blocks_mut(s: &mut Statement) -> Vec<&mut Block> {
    match s {
        Statement::Block(b) => vec![b],
        Statement::If { accept, reject, .. } => vec![accept, reject],
        Statement::Loop { body, continuing, .. } => vec![body, continuing],
        _ => vec![],
    }
}

/// Calls `f` on every statement of `block`, nested ones included, parents
/// before children.
pub(crate) fn visit_stmts<'a>(block: &'a Block, f: &mut impl FnMut(&'a Statement)) {
    for s in &block.stmts {
        f(s);
        for b in sub_blocks(s) {
            visit_stmts(b, f);
        }
    }
}

/// Calls `f` on every statement of the function (defaults, then body).
pub(crate) fn visit_function<'a>(func: &'a Function, f: &mut impl FnMut(&'a Statement)) {
    for a in &func.arguments {
        if let Some(d) = &a.default {
            visit_stmts(d, f);
        }
    }
    visit_stmts(&func.body, f);
}

/// Calls `f` on every block of the function, nested ones included,
/// children before parents (so a pass sees simplified children).
pub(crate) fn visit_blocks_mut(func: &mut Function, f: &mut impl FnMut(&mut Block)) {
    fn rec(block: &mut Block, f: &mut impl FnMut(&mut Block)) {
        for s in &mut block.stmts {
            for b in sub_blocks_mut(s) {
                rec(b, f);
            }
        }
        f(block);
    }
    for a in &mut func.arguments {
        if let Some(d) = &mut a.default {
            rec(d, f);
        }
    }
    rec(&mut func.body, f);
}

/// Rewrites every expression handle of the function (operands and
/// statement uses) through `f`. Emit ranges are not touched.
pub(crate) fn remap_all(func: &mut Function, f: &mut impl FnMut(H) -> H) {
    for i in 0..func.expressions.len() {
        map_operands(&mut func.expressions[Handle::from_index(i)], f);
    }
    visit_blocks_mut(func, &mut |b: &mut Block| {
        for s in &mut b.stmts {
            map_stmt_uses(s, f);
        }
    });
}

/// The root (`Local`, `Argument` or `Global` expression) of a pointer
/// chain, or `None` if `h` is not a pointer.
pub(crate) fn pointer_root(func: &Function, h: H) -> Option<H> {
    let mut cur = h;
    loop {
        match &func.expressions[cur] {
            Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => return Some(cur),
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => {
                if *base >= cur {
                    return None;
                }
                cur = *base;
            }
            _ => return None,
        }
    }
}
