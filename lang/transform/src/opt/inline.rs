//! Inlining of user-function calls into the shader, so that specialized
//! values flow into the callee's code and fold there.
//!
//! A callee is inlined when it is not too large, has no `Return` in a
//! loop's `continuing` block, and (unless void) ends with a `return v` as
//! the last statement of its body. The call statement is replaced, in
//! place, by: stores of the argument values into fresh locals (output
//! arguments: the current value read through the caller's pointer), zero
//! stores for the callee's locals that might be read before they are
//! written (each call of a function starts with zeroed locals, and an
//! inlined body may run several times in the same frame), the callee's
//! body in a block with its returns lowered (below), the copy-back of
//! output arguments, and an `Emit` of the call's result, which becomes a
//! load of the result local.
//!
//! Returns. `return v` becomes a store of `v` into the result local. An
//! early return (any but the body's last statement) must also skip the
//! rest of the callee, which structured IR does without a jump:
//! - an `If` of which one branch always returns and the other never does
//!   takes the statements after it into the branch that does not return
//!   (the common guard `if (c) return a; ...`), so no flag is needed and
//!   both paths fold independently;
//! - a return inside a loop sets a `returned` flag local (zeroed in the
//!   prologue) and breaks; after that loop, an enclosing loop breaks too
//!   if the flag is set, and outside loops the statements after it run
//!   only if the flag is clear (`if returned {} else {rest}`); every other
//!   mixed case is guarded by the flag the same way. Each return sets the
//!   flag; when no guard reads it, dead-code elimination removes it.
//!
//! This is exactly the interpreter's call semantics: inputs are copied in,
//! outputs copied in and back at the end; a budget stop inside the callee
//! stops the shader before the copy-back in both; calls spend no budget.
//!
//! The callee's expressions are inserted into the caller's arena at the
//! call result's position (or at the end for a void call), shifting later
//! handles, so operands stay earlier than their users; no `Emit` range
//! spans that position (a range never covers a call result).

use super::stats::OptStats;
use super::walk::{H, map_operands, map_stmt_uses, pointer_root, remap_all, sub_blocks, visit_blocks_mut};
use nimbus_lang_exec::interp::Value;
use nimbus_lang_front::ir::{
    Block, Expression, Function, Handle, Literal, LocalVariable, Module, Range, Statement,
};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::Type;

/// Callees larger than this (expressions) are left as calls.
pub const MAX_INLINE_EXPRESSIONS: usize = 2000;

/// Inlined calls per `optimize` run. OSL has no recursion, but the IR
/// does not forbid it; this bounds the growth on a recursive module (the
/// calls left over simply stay calls).
pub const MAX_INLINED_CALLS: usize = 256;

fn has_inner_return(block: &Block, top: bool) -> bool {
    block.stmts.iter().enumerate().any(|(i, s)| match s {
        Statement::Return { .. } => !(top && i + 1 == block.stmts.len()),
        other => sub_blocks(other).into_iter().any(|b| has_inner_return(b, false)),
    })
}

fn contains_return(s: &Statement) -> bool {
    match s {
        Statement::Return { .. } => true,
        other => sub_blocks(other).into_iter().any(|b| b.stmts.iter().any(contains_return)),
    }
}

/// Whether a `Return` sits in some loop's `continuing` block (where it
/// cannot become a `break`).
fn returns_in_continuing(block: &Block) -> bool {
    block.stmts.iter().any(|s| match s {
        Statement::Loop { body, continuing, .. } => {
            continuing.stmts.iter().any(contains_return) || returns_in_continuing(body)
        }
        other => sub_blocks(other).into_iter().any(returns_in_continuing),
    })
}

fn inlinable(callee: &Function) -> bool {
    if callee.expressions.len() > MAX_INLINE_EXPRESSIONS || returns_in_continuing(&callee.body) {
        return false;
    }
    let ends_with_value = matches!(callee.body.stmts.last(), Some(Statement::Return { value: Some(_) }));
    callee.result == Type::VOID || ends_with_value
}

/// The local a pointer chain is rooted at, if any.
fn local_root(func: &Function, h: H) -> Option<usize> {
    match func.expressions[pointer_root(func, h)?] {
        Expression::Local(l) => Some(l.index()),
        _ => None,
    }
}

/// Locals of `callee` that need a zero store first: all but those whose
/// first mention at the top level of the body is a whole store.
fn needs_zero(callee: &Function) -> Vec<bool> {
    let mut need = vec![true; callee.locals.len()];
    let mut seen = vec![false; callee.locals.len()];
    for s in &callee.body.stmts {
        let mut mentioned = Vec::new();
        collect_mentions(callee, s, &mut mentioned);
        if let Statement::Store { pointer, .. } = s
            && let Expression::Local(l) = callee.expressions[*pointer]
            && !seen[l.index()]
        {
            // The stored value was emitted by an earlier statement: a load
            // of `l` there would have marked it seen.
            need[l.index()] = false;
        }
        for l in mentioned {
            seen[l] = true;
        }
    }
    need
}

fn collect_mentions(func: &Function, s: &Statement, out: &mut Vec<usize>) {
    match s {
        Statement::Emit(r) => {
            for h in r.iter() {
                let mut stack = vec![h];
                while let Some(x) = stack.pop() {
                    if let Expression::Local(l) = func.expressions[x] {
                        out.push(l.index());
                    }
                    stack.extend(func.expressions[x].operands());
                }
            }
        }
        other => {
            for h in super::walk::stmt_uses(other) {
                if let Some(l) = local_root(func, h) {
                    out.push(l);
                }
            }
            for b in sub_blocks(other) {
                for s in &b.stmts {
                    collect_mentions(func, s, out);
                }
            }
        }
    }
}

/// Finds the first inlinable call in `block` (depth first): its path of
/// (statement index, sub-block index) steps, ending with the statement.
fn find_call(module: &Module, block: &Block, path: &mut Vec<usize>) -> bool {
    for (i, s) in block.stmts.iter().enumerate() {
        path.push(i);
        if let Statement::Call { function, arguments, result } = s
            && function.index() < module.functions.len()
        {
            let callee = &module.functions[*function];
            let args_before = match result {
                Some(r) => arguments.iter().all(|a| a < r),
                None => true,
            };
            if args_before && inlinable(callee) {
                return true;
            }
        }
        for (b, sub) in sub_blocks(s).into_iter().enumerate() {
            path.push(b);
            if find_call(module, sub, path) {
                return true;
            }
            path.pop();
        }
        path.pop();
    }
    false
}

fn block_at<'a>(root: &'a mut Block, path: &[usize]) -> &'a mut Block {
    let mut b = root;
    let mut i = 0;
    while i + 1 < path.len() {
        let s = &mut b.stmts[path[i]];
        b = super::walk::sub_blocks_mut(s).into_iter().nth(path[i + 1]).expect("path");
        i += 2;
    }
    b
}

/// Inlines calls in the shader's body (see the module docs). Returns true
/// if any call was inlined.
pub(crate) fn inline_calls(module: &Module, func: &mut Function, stats: &mut OptStats) -> bool {
    let mut changed = false;
    while stats.inlined_calls < MAX_INLINED_CALLS {
        let mut path = Vec::new();
        if !find_call(module, &func.body, &mut path) {
            break;
        }
        inline_one(module, func, &path);
        stats.inlined_calls += 1;
        changed = true;
    }
    changed
}

fn inline_one(module: &Module, func: &mut Function, path: &[usize]) {
    let stmt_index = *path.last().expect("path");
    let (callee_h, arguments, result, span) = {
        let b = block_at(&mut func.body, path);
        let span = b.spans[stmt_index];
        match &b.stmts[stmt_index] {
            Statement::Call { function, arguments, result } => (*function, arguments.clone(), *result, span),
            _ => unreachable!("find_call returns a call"),
        }
    };
    let callee = &module.functions[callee_h];
    let nc = callee.expressions.len();
    let p = match result {
        Some(r) => r.index(),
        None => func.expressions.len(),
    };

    // New locals: one per callee argument, per callee local, and the result.
    let arg_locals: Vec<Handle<LocalVariable>> = callee
        .arguments
        .iter()
        .map(|a| {
            func.locals.append(
                LocalVariable { name: format!("{}.{}", callee.name, a.name), ty: a.ty, span: a.span },
                a.span,
            )
        })
        .collect();
    let local_map: Vec<Handle<LocalVariable>> = callee
        .locals
        .iter()
        .map(|(lh, l)| {
            func.locals.append(
                LocalVariable { name: format!("{}.{}", callee.name, l.name), ty: l.ty, span: l.span },
                callee.locals.get_span(lh),
            )
        })
        .collect();
    let result_local = (callee.result != Type::VOID).then(|| {
        func.locals
            .append(LocalVariable { name: format!("{}.result", callee.name), ty: callee.result, span }, span)
    });

    // The inserted expressions: the callee's (shifted by p), then extras.
    let mut new: Vec<(Expression, Type, Span)> = Vec::with_capacity(nc + 8);
    let shift = |h: H| Handle::from_index(h.index() + p);
    for (h, e) in callee.expressions.iter() {
        let mut e = e.clone();
        match &mut e {
            Expression::Argument(i) => e = Expression::Local(arg_locals[*i as usize]),
            Expression::Local(l) => *l = local_map[l.index()],
            other => map_operands(other, &mut |x| shift(x)),
        }
        new.push((e, callee.expr_type(h), callee.expressions.get_span(h)));
    }
    let extra = |e: Expression, ty: Type, new: &mut Vec<(Expression, Type, Span)>| {
        new.push((e, ty, span));
        Handle::<Expression>::from_index(p + new.len() - 1)
    };
    let mut prologue = Block::new();
    let mut epilogue = Block::new();
    for (i, (a, &arg)) in callee.arguments.iter().zip(&arguments).enumerate() {
        let ptr = extra(Expression::Local(arg_locals[i]), a.ty, &mut new);
        let value = if a.is_output {
            let v = extra(Expression::Load { pointer: arg }, a.ty, &mut new);
            prologue.push(Statement::Emit(Range::new_inclusive(v, v)), span);
            v
        } else {
            arg
        };
        prologue.push(Statement::Store { pointer: ptr, value }, span);
        if a.is_output {
            let back = extra(Expression::Local(arg_locals[i]), a.ty, &mut new);
            let v = extra(Expression::Load { pointer: back }, a.ty, &mut new);
            epilogue.push(Statement::Emit(Range::new_inclusive(v, v)), span);
            epilogue.push(Statement::Store { pointer: arg, value: v }, span);
        }
    }
    for (l, need) in needs_zero(callee).into_iter().enumerate() {
        if !need {
            continue;
        }
        let ty = callee.locals[Handle::from_index(l)].ty;
        let Some(zero) = super::fold::value_to_literal(&Value::zero(module, ty)) else { continue };
        let ptr = extra(Expression::Local(local_map[l]), ty, &mut new);
        let z = extra(Expression::Literal(zero), ty, &mut new);
        prologue.push(Statement::Store { pointer: ptr, value: z }, span);
    }
    let result_ptr = result_local.map(|rl| extra(Expression::Local(rl), callee.result, &mut new));

    // The callee body, handles shifted, returns lowered to stores.
    let mut body = callee.body.clone();
    fn shift_block(b: &mut Block, p: usize) {
        for s in &mut b.stmts {
            match s {
                Statement::Emit(r) => {
                    *r = Range::from_indices(r.start as usize + p, r.end as usize + p);
                }
                other => {
                    map_stmt_uses(other, &mut |x| Handle::from_index(x.index() + p));
                    for sub in super::walk::sub_blocks_mut(other) {
                        shift_block(sub, p);
                    }
                }
            }
        }
    }
    shift_block(&mut body, p);
    let done = has_inner_return(&callee.body, true).then(|| {
        let l = func
            .locals
            .append(LocalVariable { name: format!("{}.returned", callee.name), ty: Type::INT, span }, span);
        let ptr = extra(Expression::Local(l), Type::INT, &mut new);
        let zero = extra(Expression::Literal(Literal::Int(0)), Type::INT, &mut new);
        prologue.push(Statement::Store { pointer: ptr, value: zero }, span);
        let one = extra(Expression::Literal(Literal::Int(1)), Type::INT, &mut new);
        (ptr, one)
    });
    let body = {
        let mut add = |e: Expression, ty: Type| extra(e, ty, &mut new);
        let mut r = Returns { result: result_ptr, done, add: &mut add, span };
        r.lower(body, false).0
    };

    // Shift the caller's handles >= p by k and insert the new expressions.
    let k = new.len();
    let up = |h: H| if h.index() >= p { Handle::from_index(h.index() + k) } else { h };
    remap_all(func, &mut |h| up(h));
    visit_blocks_mut(func, &mut |b: &mut Block| {
        for s in &mut b.stmts {
            if let Statement::Emit(r) = s
                && r.start as usize >= p
            {
                *r = Range::from_indices(r.start as usize + k, r.end as usize + k);
            }
        }
    });
    let old_exprs = std::mem::take(&mut func.expressions);
    let old_types = std::mem::take(&mut func.expr_types);
    for (h, e) in old_exprs.iter().take(p) {
        func.add_expr(e.clone(), old_types[h.index()], old_exprs.get_span(h));
    }
    for (e, ty, sp) in new {
        func.add_expr(e, ty, sp);
    }
    for (h, e) in old_exprs.iter().skip(p) {
        func.add_expr(e.clone(), old_types[h.index()], old_exprs.get_span(h));
    }

    // The call statement becomes the inlined sequence.
    let mut seq = prologue;
    seq.push(Statement::Block(body), span);
    for (s, sp) in epilogue.stmts.into_iter().zip(epilogue.spans) {
        seq.push(s, sp);
    }
    if let (Some(r), Some(rp)) = (result, result_ptr) {
        let r = Handle::from_index(r.index() + k);
        func.expressions[r] = Expression::Load { pointer: rp };
        seq.push(Statement::Emit(Range::new_inclusive(r, r)), span);
    }
    // Spliced into the caller's block (not a nested block: the result's
    // Emit must stay visible to the statements after the call).
    let b = block_at(&mut func.body, path);
    b.stmts.splice(stmt_index..=stmt_index, seq.stmts);
    b.spans.splice(stmt_index..=stmt_index, seq.spans);
}

/// What leaving a lowered block normally says about the callee having
/// returned (outside loops; inside one, a return breaks out instead).
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
enum Exit {
    /// It did not return.
    Never,
    /// It returned: what follows in the enclosing blocks must not run.
    Always,
    /// It may have: the `returned` flag says.
    Maybe,
}

/// The lowering of an inlined body's returns (see the module docs).
struct Returns<'a> {
    /// The result local's pointer (non-void callees).
    result: Option<H>,
    /// The `returned` flag's pointer and a literal 1, when the callee has
    /// an early return.
    done: Option<(H, H)>,
    /// Appends an expression to the inserted ones.
    add: &'a mut dyn FnMut(Expression, Type) -> H,
    span: Span,
}

impl Returns<'_> {
    fn returned(&mut self, value: Option<H>, span: Span, out: &mut Block) {
        if let (Some(v), Some(r)) = (value, self.result) {
            out.push(Statement::Store { pointer: r, value: v }, span);
        }
        if let Some((ptr, one)) = self.done {
            out.push(Statement::Store { pointer: ptr, value: one }, span);
        }
    }

    /// Emits a load of the `returned` flag into `out`.
    fn load_done(&mut self, out: &mut Block) -> H {
        let (ptr, _) = self.done.expect("an early return has a flag");
        let h = (self.add)(Expression::Load { pointer: ptr }, Type::INT);
        out.push(Statement::Emit(Range::new_inclusive(h, h)), self.span);
        h
    }

    /// `rest` runs only if the callee has not returned.
    fn guard(&mut self, mut out: Block, rest: Block) -> (Block, Exit) {
        if !rest.is_empty() {
            let (rest, _) = self.lower(rest, false);
            let d = self.load_done(&mut out);
            out.push(Statement::If { condition: d, accept: Block::new(), reject: rest }, self.span);
        }
        (out, Exit::Maybe)
    }

    /// Lowers the returns of `b`; `in_loop`: `b` runs inside a loop of
    /// the callee, so a return breaks out of it.
    fn lower(&mut self, b: Block, in_loop: bool) -> (Block, Exit) {
        let mut out = Block::new();
        let mut stmts = b.stmts.into_iter().zip(b.spans);
        while let Some((s, sp)) = stmts.next() {
            if !contains_return(&s) {
                out.push(s, sp);
                continue;
            }
            let rest = |stmts: std::iter::Zip<std::vec::IntoIter<Statement>, std::vec::IntoIter<Span>>| {
                let mut r = Block::new();
                for (s, sp) in stmts {
                    r.push(s, sp);
                }
                r
            };
            match s {
                Statement::Return { value } => {
                    self.returned(value, sp, &mut out);
                    if in_loop {
                        out.push(Statement::Break, sp);
                    }
                    // What follows is unreachable.
                    return (out, Exit::Always);
                }
                Statement::If { condition, accept, reject } => {
                    let (mut a, ea) = self.lower(accept, in_loop);
                    let (mut r, er) = self.lower(reject, in_loop);
                    if in_loop {
                        // A return broke out of the loop: falling out of
                        // the `If` means it did not return.
                        out.push(Statement::If { condition, accept: a, reject: r }, sp);
                        continue;
                    }
                    match (ea, er) {
                        (Exit::Always, Exit::Always) => {
                            out.push(Statement::If { condition, accept: a, reject: r }, sp);
                            return (out, Exit::Always);
                        }
                        (Exit::Always, Exit::Never) | (Exit::Never, Exit::Always) => {
                            let (tail, et) = self.lower(rest(stmts), false);
                            let open = if ea == Exit::Never { &mut a } else { &mut r };
                            for (s, sp) in tail.stmts.into_iter().zip(tail.spans) {
                                open.push(s, sp);
                            }
                            out.push(Statement::If { condition, accept: a, reject: r }, sp);
                            return (out, if et == Exit::Always { Exit::Always } else { Exit::Maybe });
                        }
                        _ => {
                            out.push(Statement::If { condition, accept: a, reject: r }, sp);
                            return self.guard(out, rest(stmts));
                        }
                    }
                }
                Statement::Block(inner) => {
                    let (inner, e) = self.lower(inner, in_loop);
                    out.push(Statement::Block(inner), sp);
                    match e {
                        _ if in_loop => {}
                        Exit::Never => {}
                        Exit::Always => return (out, Exit::Always),
                        Exit::Maybe => return self.guard(out, rest(stmts)),
                    }
                }
                Statement::Loop { body, continuing, break_if } => {
                    let (body, _) = self.lower(body, true);
                    out.push(Statement::Loop { body, continuing, break_if }, sp);
                    if in_loop {
                        let d = self.load_done(&mut out);
                        let mut brk = Block::new();
                        brk.push(Statement::Break, sp);
                        out.push(Statement::If { condition: d, accept: brk, reject: Block::new() }, sp);
                    } else {
                        return self.guard(out, rest(stmts));
                    }
                }
                other => out.push(other, sp),
            }
        }
        (out, Exit::Never)
    }
}
