//! Full unrolling of counted loops: `for (int i = A; i < N; i += S)` with
//! literal `A`, `N` and `S` (what specialization leaves of an octave count
//! or a loop over the three axes) becomes its iterations one after the
//! other, each a copy of the body in which `i` reads as its literal value,
//! so indices become constant (no clamp to count) and the body folds per
//! iteration.
//!
//! The loop qualifies when:
//! - the statement before it stores a literal int into a local `i`;
//! - its body starts with emits and then `if (i OP N) {} else { break }`,
//!   `OP` one of `< <= > >= !=` and `N` a literal int;
//! - its `continuing` is emits and `i = i + S` (or `i - S`) for a literal
//!   `S`, and it has
//!   no `break_if`;
//! - the body never stores to `i` or passes a pointer into it to a call,
//!   and has no `continue` of its own (those of nested loops are fine);
//! - it runs at most [`MAX_TRIPS`] iterations, the copies add at most
//!   [`MAX_EXPRESSIONS`] expressions, and the body looks up no noise
//!   (see [`weight`]).
//!
//! Each copy is preceded by `i = k` and the iterations by nothing else;
//! after the last, `i` gets its exit value, so code after the loop (and a
//! `break` out of copy `k`, which leaves `i = k` as the loop would) sees
//! what it saw before. Without a `break` of its own the copies are a plain
//! block; with one, they sit in a loop that runs once (body: the copies,
//! then `break`), so that `break` still leaves them.
//!
//! Budget: the loop spent one unit per iteration plus one for the failing
//! test; the unrolled form spends none (a block) or one (the run-once
//! loop). Never more, as `optimize` promises; an evaluation that ran out
//! of budget inside such a loop now runs on (the same kind of difference
//! as a removed loop, see the module docs of `opt`).

use super::stats::OptStats;
use super::walk::{H, map_operands, map_stmt_uses, pointer_root, sub_blocks, sub_blocks_mut};
use nimbus_lang_front::ir::{BinaryOp, Block, Expression, Function, Handle, Literal, Range, Statement};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::Type;

/// Iterations a loop may have to be unrolled.
pub const MAX_TRIPS: usize = 16;

/// Expressions the copies of one loop may add (weighted, see [`weight`]).
pub const MAX_EXPRESSIONS: usize = 150;

/// What an expression counts towards [`MAX_EXPRESSIONS`]: one, except a
/// noise lookup, which stays a call in generated code. Copies of a call
/// cost compile time (every call clobbers the registers, so the values
/// live across it spill, in each copy) and save little, since the call
/// outweighs the loop's own overhead; so a loop around noise stays a loop.
fn weight(e: &Expression) -> usize {
    const NOISE: &[&str] = &["noise", "snoise", "pnoise", "psnoise", "cellnoise", "hashnoise"];
    match e {
        Expression::Builtin { func, .. } if NOISE.contains(&func.name()) => MAX_EXPRESSIONS,
        _ => 1,
    }
}

/// Unrolls every qualifying loop of `func` (see the module docs). Returns
/// true if any was.
pub(super) fn unroll_loops(func: &mut Function, stats: &mut OptStats) -> bool {
    let mut body = std::mem::take(&mut func.body);
    let changed = unroll_block(func, &mut body, stats);
    func.body = body;
    changed
}

fn unroll_block(func: &mut Function, block: &mut Block, stats: &mut OptStats) -> bool {
    let mut changed = false;
    let mut i = 0;
    while i < block.stmts.len() {
        for sub in sub_blocks_mut(&mut block.stmts[i]) {
            changed |= unroll_block(func, sub, stats);
        }
        if i > 0
            && let Some(plan) = plan(func, &block.stmts[i - 1], &block.stmts[i])
        {
            let span = block.spans[i];
            let new = unrolled(func, &plan, span);
            block.stmts[i] = new;
            stats.unrolled_loops += 1;
            changed = true;
        }
        i += 1;
    }
    changed
}

/// What [`plan`] found: the body without its loop test, the counter's
/// pointer expression, its values per iteration and at exit, whether the
/// body breaks out.
struct Plan {
    body: Block,
    counter: H,
    values: Vec<i32>,
    exit: i32,
    breaks: bool,
}

fn ex(func: &Function, h: H) -> Option<&Expression> {
    (h.index() < func.expressions.len()).then(|| &func.expressions[h])
}

fn int_literal(func: &Function, h: H) -> Option<i32> {
    match ex(func, h)? {
        Expression::Literal(Literal::Int(v)) => Some(*v),
        _ => None,
    }
}

/// Whether `h` is a load of exactly the local `local` points to.
fn loads_local(func: &Function, h: H, local: &Expression) -> bool {
    matches!(ex(func, h), Some(Expression::Load { pointer }) if ex(func, *pointer) == Some(local))
}

fn plan(func: &Function, init: &Statement, lp: &Statement) -> Option<Plan> {
    let Statement::Loop { body, continuing, break_if: None } = lp else { return None };
    let Statement::Store { pointer: counter, value: init_v } = init else { return None };
    let local @ Expression::Local(_) = ex(func, *counter)? else { return None };
    if func.expr_type(*counter).base != Type::INT.base {
        return None;
    }
    let start = int_literal(func, *init_v)?;
    // The header: emits, then `if (i OP N) {} else { break }`.
    let header = body.stmts.iter().position(|s| !matches!(s, Statement::Emit(_)))?;
    let Statement::If { condition, accept, reject } = &body.stmts[header] else { return None };
    if !accept.is_empty() || !matches!(reject.stmts.as_slice(), [Statement::Break]) {
        return None;
    }
    let Some(Expression::Binary { op, left, right }) = ex(func, *condition) else { return None };
    if !loads_local(func, *left, local) {
        return None;
    }
    let bound = int_literal(func, *right)?;
    let test = |v: i32| match op {
        BinaryOp::Lt => Some(v < bound),
        BinaryOp::Le => Some(v <= bound),
        BinaryOp::Gt => Some(v > bound),
        BinaryOp::Ge => Some(v >= bound),
        BinaryOp::Ne => Some(v != bound),
        _ => None,
    };
    // The step: `continuing { emit ..; i = i + S }`.
    let Some((Statement::Store { pointer, value }, emits)) = continuing.stmts.split_last() else {
        return None;
    };
    if !emits.iter().all(|s| matches!(s, Statement::Emit(_))) {
        return None;
    }
    if ex(func, *pointer) != Some(local) {
        return None;
    }
    let Some(Expression::Binary { op: op @ (BinaryOp::Add | BinaryOp::Sub), left, right }) = ex(func, *value)
    else {
        return None;
    };
    if !loads_local(func, *left, local) {
        return None;
    }
    let step = int_literal(func, *right)?;
    let step = if *op == BinaryOp::Sub { step.checked_neg()? } else { step };
    let mut values = Vec::new();
    let mut v = start;
    while test(v)? {
        if values.len() >= MAX_TRIPS {
            return None;
        }
        values.push(v);
        v = v.wrapping_add(step);
    }
    // The body (its test, which every copy passes, dropped) must leave
    // the counter alone and have no `continue`.
    let mut body = body.clone();
    body.stmts.remove(header);
    body.spans.remove(header);
    let mut ok = true;
    let mut breaks = false;
    scan(func, &body, *counter, true, &mut ok, &mut breaks);
    if !ok {
        return None;
    }
    let size: usize =
        copied(func, &body).iter().map(|&i| weight(&func.expressions[Handle::from_index(i)])).sum();
    if size.saturating_mul(values.len()) > MAX_EXPRESSIONS {
        return None;
    }
    Some(Plan { body, counter: *counter, values, exit: v, breaks })
}

/// Checks that `b` never writes through a pointer into the counter's
/// local nor passes one to a call, and (`own`: at the loop's own level,
/// outside nested loops) has no `continue`; notes a `break` of its own.
fn scan(func: &Function, b: &Block, counter: H, own: bool, ok: &mut bool, breaks: &mut bool) {
    let local = &func.expressions[counter];
    let at_counter = |h: H| pointer_root(func, h).is_some_and(|r| &func.expressions[r] == local);
    for s in &b.stmts {
        match s {
            Statement::Continue if own => *ok = false,
            Statement::Break if own => *breaks = true,
            Statement::Store { pointer, .. } if at_counter(*pointer) => *ok = false,
            Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. }
                if arguments.iter().any(|a| at_counter(*a)) =>
            {
                *ok = false
            }
            Statement::Loop { body, continuing, .. } => {
                scan(func, body, counter, false, ok, breaks);
                scan(func, continuing, counter, false, ok, breaks);
            }
            other => {
                for sub in sub_blocks(other) {
                    scan(func, sub, counter, own, ok, breaks);
                }
            }
        }
    }
}

/// The expressions each copy of `body` needs afresh, ascending: those it
/// emits, its calls' results, and every expression with an operand among
/// them (pointer chains on emitted indices).
fn copied(func: &Function, body: &Block) -> Vec<usize> {
    let n = func.expressions.len();
    let mut mark = vec![false; n];
    fn seeds(b: &Block, mark: &mut [bool]) {
        for s in &b.stmts {
            match s {
                Statement::Emit(r) => {
                    for h in r.iter() {
                        if let Some(m) = mark.get_mut(h.index()) {
                            *m = true;
                        }
                    }
                }
                Statement::Call { result: Some(r), .. } | Statement::CallBuiltin { result: Some(r), .. } => {
                    if let Some(m) = mark.get_mut(r.index()) {
                        *m = true;
                    }
                }
                _ => {}
            }
            for sub in sub_blocks(s) {
                seeds(sub, mark);
            }
        }
    }
    seeds(body, &mut mark);
    let first = mark.iter().position(|m| *m).unwrap_or(n);
    for i in first..n {
        if !mark[i] && func.expressions[Handle::from_index(i)].operands().iter().any(|o| mark[o.index()]) {
            mark[i] = true;
        }
    }
    (first..n).filter(|i| mark[*i]).collect()
}

fn unrolled(func: &mut Function, plan: &Plan, span: Span) -> Statement {
    let body = &plan.body;
    let local = func.expressions[plan.counter].clone();
    let copied = copied(func, body);
    let mut seq = Block::new();
    for &k in &plan.values {
        let lit = func.add_expr(Expression::Literal(Literal::Int(k)), Type::INT, span);
        seq.push(Statement::Store { pointer: plan.counter, value: lit }, span);
        // position: where each copied expression's clone is; value: what
        // its users read (a load of the counter reads the literal).
        let mut position = std::collections::HashMap::with_capacity(copied.len());
        let mut value = std::collections::HashMap::with_capacity(copied.len());
        for &i in &copied {
            let h = Handle::from_index(i);
            let mut e = func.expressions[h].clone();
            map_operands(&mut e, &mut |x| *value.get(&x.index()).unwrap_or(&x));
            let ty = func.expr_type(h);
            let sp = func.expressions.get_span(h);
            let is_counter_load = loads_local(func, h, &local);
            let c = func.add_expr(e, ty, sp);
            position.insert(i, c);
            value.insert(i, if is_counter_load { lit } else { c });
        }
        let mut copy = body.clone();
        remap_block(&mut copy, &position, &value);
        seq.push(Statement::Block(copy), span);
    }
    let exit = func.add_expr(Expression::Literal(Literal::Int(plan.exit)), Type::INT, span);
    seq.push(Statement::Store { pointer: plan.counter, value: exit }, span);
    if plan.breaks {
        seq.push(Statement::Break, span);
        Statement::Loop { body: seq, continuing: Block::new(), break_if: None }
    } else {
        Statement::Block(seq)
    }
}

fn remap_block(
    b: &mut Block,
    position: &std::collections::HashMap<usize, H>,
    value: &std::collections::HashMap<usize, H>,
) {
    for s in &mut b.stmts {
        match s {
            Statement::Emit(r) => {
                let (start, end) = (r.start as usize, r.end as usize);
                if end > start {
                    let a = position.get(&start).map_or(start, |h| h.index());
                    *r = Range::from_indices(a, a + (end - start));
                }
            }
            other => {
                let is_call = matches!(other, Statement::Call { .. } | Statement::CallBuiltin { .. });
                let result = match other {
                    Statement::Call { result, .. } | Statement::CallBuiltin { result, .. } => *result,
                    _ => None,
                };
                map_stmt_uses(other, &mut |x| *value.get(&x.index()).unwrap_or(&x));
                // A call's result is its own (fresh) expression, never a
                // literal stand-in.
                if is_call
                    && let Some(r) = result
                    && let Statement::Call { result: res, .. } | Statement::CallBuiltin { result: res, .. } =
                        other
                {
                    *res = Some(*position.get(&r.index()).unwrap_or(&r));
                }
                for sub in sub_blocks_mut(other) {
                    remap_block(sub, position, value);
                }
            }
        }
    }
}
