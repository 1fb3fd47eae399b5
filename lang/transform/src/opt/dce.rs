//! Dead-code elimination and arena compaction.
//!
//! An expression is *live* when a statement uses it (a store, a condition,
//! a return value, a call argument or result), when a live expression has
//! it as an operand, or when evaluating it has an observable effect: a
//! dynamic index that may be out of range (its clamp is counted), on a
//! value or anywhere in the pointer chain of a load. Everything else is
//! removed from the arena, which is compacted in order (so operands stay
//! earlier than their users); `Emit` ranges are remapped and split around
//! expressions that no longer need evaluation (folded literals).
//!
//! A store is dead when it writes a local that nothing reads (no live
//! load, no call receives a pointer into it) and its pointer has no
//! clamping index. Stores to arguments (shader outputs and parameters) and
//! to `Ci` are never removed. Locals nothing refers to any more are removed
//! from the locals arena.
//!
//! User functions that the shader cannot reach through calls are removed
//! (only in modules that have a shader; a module of functions alone is a
//! library and kept whole).

use super::stats::OptStats;
use super::walk::{H, pointer_root, remap_all, stmt_uses, visit_function};
use nimbus_lang_front::ir::{
    Arena, Block, Expression, Function, Handle, LocalVariable, Module, Range, Statement,
};
use nimbus_lang_front::validate::is_pointer_expr;

/// True if `h` is a literal int in `[0, len)`.
fn literal_in_range(func: &Function, h: H, len: usize) -> bool {
    matches!(func.expressions[h], Expression::Literal(nimbus_lang_front::ir::Literal::Int(i)) if i >= 0 && (i as usize) < len)
}

/// Number of elements a dynamic index into a value of the type of `base`
/// can address.
fn index_len(func: &Function, base: H) -> usize {
    let t = func.expr_type(base);
    match t.array {
        Some(n) => n as usize,
        None if t.is_triple() => 3,
        None => 0,
    }
}

/// True if evaluating `h` may count an index clamp: a dynamic index that
/// is not a literal in range, in `h` itself or (for pointers and loads)
/// anywhere in its pointer chain.
pub(super) fn may_clamp(func: &Function, h: H) -> bool {
    match &func.expressions[h] {
        Expression::Access { base, index } => {
            !literal_in_range(func, *index, index_len(func, *base))
                || (is_pointer_expr(func, *base) && may_clamp(func, *base))
        }
        Expression::AccessMatrix { base, row, col } => {
            !literal_in_range(func, *row, 4)
                || !literal_in_range(func, *col, 4)
                || (is_pointer_expr(func, *base) && may_clamp(func, *base))
        }
        Expression::AccessIndex { base, .. } => is_pointer_expr(func, *base) && may_clamp(func, *base),
        Expression::Load { pointer } => may_clamp(func, *pointer),
        _ => false,
    }
}

fn local_root(func: &Function, h: H) -> Option<usize> {
    match &func.expressions[pointer_root(func, h)?] {
        Expression::Local(l) => Some(l.index()),
        _ => None,
    }
}

/// Live expressions of the function as it stands.
fn live_expressions(func: &Function) -> Vec<bool> {
    let n = func.expressions.len();
    let mut live = vec![false; n];
    visit_function(func, &mut |s| {
        for h in stmt_uses(s) {
            live[h.index()] = true;
        }
        if let Statement::Emit(r) = s {
            for h in r.iter() {
                if may_clamp(func, h) {
                    live[h.index()] = true;
                }
            }
        }
    });
    for i in (0..n).rev() {
        if live[i] {
            for op in func.expressions[Handle::from_index(i)].operands() {
                live[op.index()] = true;
            }
        }
    }
    live
}

/// Removes dead stores from `block` (recursively); returns how many.
fn remove_stores(block: &mut Block, dead: &impl Fn(&Statement) -> bool) -> usize {
    let mut removed = 0;
    let old = std::mem::take(block);
    for (mut s, span) in old.stmts.into_iter().zip(old.spans) {
        if dead(&s) {
            removed += 1;
            continue;
        }
        for b in super::walk::sub_blocks_mut(&mut s) {
            removed += remove_stores(b, dead);
        }
        block.push(s, span);
    }
    removed
}

/// Removes dead stores, dead expressions and dead locals of one function.
/// Always rebuilds the arena and the `Emit` ranges (so literals folded in
/// place leave their `Emit`). Returns true if anything was removed.
pub(super) fn eliminate(func: &mut Function, stats: &mut OptStats) -> bool {
    let mut changed = false;
    // Dead stores, to a fixed point (a removed store can make the value it
    // stored, and so loads of other locals, dead).
    let live = loop {
        let live = live_expressions(func);
        let mut read = vec![false; func.locals.len()];
        for (h, e) in func.expressions.iter() {
            if live[h.index()]
                && let Expression::Load { pointer } = e
                && let Some(l) = local_root(func, *pointer)
            {
                read[l] = true;
            }
        }
        visit_function(func, &mut |s| {
            if let Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } = s {
                for a in arguments {
                    if let Some(l) = local_root(func, *a) {
                        read[l] = true;
                    }
                }
            }
        });
        let mut body = std::mem::take(&mut func.body);
        let mut defaults: Vec<Option<Block>> = func.arguments.iter_mut().map(|a| a.default.take()).collect();
        let f: &Function = func;
        let dead = |s: &Statement| match s {
            Statement::Store { pointer, .. } => {
                local_root(f, *pointer).is_some_and(|l| !read[l]) && !may_clamp(f, *pointer)
            }
            _ => false,
        };
        let mut removed = remove_stores(&mut body, &dead);
        for d in defaults.iter_mut().flatten() {
            removed += remove_stores(d, &dead);
        }
        func.body = body;
        for (a, d) in func.arguments.iter_mut().zip(defaults) {
            a.default = d;
        }
        if removed == 0 {
            break live;
        }
        stats.removed_statements += removed;
        stats.dead_stores += removed;
        changed = true;
    };
    changed |= compact(func, &live, stats);
    changed
}

/// Keeps the live expressions (and the locals they name), in order.
fn compact(func: &mut Function, live: &[bool], stats: &mut OptStats) -> bool {
    let n = func.expressions.len();
    let mut rank = vec![0u32; n + 1];
    for i in 0..n {
        rank[i + 1] = rank[i] + u32::from(live[i]);
    }
    let kept = rank[n] as usize;
    // Locals still named by a live expression.
    let mut local_used = vec![false; func.locals.len()];
    for (h, e) in func.expressions.iter() {
        if live[h.index()]
            && let Expression::Local(l) = e
        {
            local_used[l.index()] = true;
        }
    }
    let locals_kept = local_used.iter().filter(|u| **u).count();
    let changed = kept != n || locals_kept != func.locals.len();
    stats.removed_locals += func.locals.len() - locals_kept;

    let mut local_map = vec![None; func.locals.len()];
    let mut locals: Arena<LocalVariable> = Arena::new();
    for (lh, l) in func.locals.iter() {
        if local_used[lh.index()] {
            local_map[lh.index()] = Some(locals.append(l.clone(), func.locals.get_span(lh)));
        }
    }

    let old_exprs = std::mem::take(&mut func.expressions);
    let old_types = std::mem::take(&mut func.expr_types);
    for (h, e) in old_exprs.iter() {
        if !live[h.index()] {
            continue;
        }
        let mut e = e.clone();
        if let Expression::Local(l) = &mut e {
            // Live locals were all kept above.
            *l = local_map[l.index()].unwrap_or(*l);
        }
        func.add_expr(e, old_types[h.index()], old_exprs.get_span(h));
    }
    func.locals = locals;
    remap_all(func, &mut |h| Handle::from_index(rank[h.index()] as usize));

    // Emit ranges: remap, then split around what needs no evaluation.
    rebuild_emits(func, &rank, n);
    changed
}

fn func_needs_no_emit(exprs: &Arena<Expression>, h: H) -> bool {
    let e = &exprs[h];
    if e.needs_no_emit() {
        return true;
    }
    // A pointer chain (access on a pointer) is not evaluated by an Emit.
    let mut cur = h;
    loop {
        match &exprs[cur] {
            Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => return true,
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. }
                if *base < cur =>
            {
                cur = *base
            }
            _ => return false,
        }
    }
}

fn rebuild_emits(func: &mut Function, rank: &[u32], n: usize) {
    fn rec(block: &mut Block, exprs: &Arena<Expression>, rank: &[u32], n: usize) {
        let old = std::mem::take(block);
        for (mut s, span) in old.stmts.into_iter().zip(old.spans) {
            match s {
                Statement::Emit(r) => {
                    let start = rank[(r.start as usize).min(n)] as usize;
                    let end = rank[(r.end as usize).min(n)] as usize;
                    let mut run_start = None;
                    for i in start..=end {
                        let needs = i < end && !func_needs_no_emit(exprs, Handle::from_index(i));
                        match (needs, run_start) {
                            (true, None) => run_start = Some(i),
                            (false, Some(s0)) => {
                                // Adjacent ranges merge into one Emit.
                                match block.stmts.last_mut() {
                                    Some(Statement::Emit(prev)) if prev.end as usize == s0 => {
                                        *prev = Range::from_indices(prev.start as usize, i)
                                    }
                                    _ => block.push(Statement::Emit(Range::from_indices(s0, i)), span),
                                }
                                run_start = None;
                            }
                            _ => {}
                        }
                    }
                }
                _ => {
                    for b in super::walk::sub_blocks_mut(&mut s) {
                        rec(b, exprs, rank, n);
                    }
                    block.push(s, span);
                }
            }
        }
    }
    let exprs = &func.expressions;
    for a in &mut func.arguments {
        if let Some(d) = &mut a.default {
            rec(d, exprs, rank, n);
        }
    }
    rec(&mut func.body, exprs, rank, n);
}

/// Removes the user functions the shader cannot reach. Returns how many.
pub(super) fn remove_unreachable_functions(module: &mut Module) -> usize {
    let Some(shader) = module.shader else { return 0 };
    let nf = module.functions.len();
    if shader.index() >= nf {
        return 0;
    }
    let mut reached = vec![false; nf];
    let mut stack = vec![shader];
    reached[shader.index()] = true;
    while let Some(fh) = stack.pop() {
        visit_function(&module.functions[fh], &mut |s| {
            if let Statement::Call { function, .. } = s
                && function.index() < nf
                && !reached[function.index()]
            {
                reached[function.index()] = true;
                stack.push(*function);
            }
        });
    }
    let removed = reached.iter().filter(|r| !**r).count();
    if removed == 0 {
        return 0;
    }
    let mut map = vec![None; nf];
    let old = std::mem::take(&mut module.functions);
    for (fh, f) in old.iter() {
        if reached[fh.index()] {
            map[fh.index()] = Some(module.functions.append(f.clone(), old.get_span(fh)));
        }
    }
    module.shader = map[shader.index()];
    for i in 0..module.functions.len() {
        let f = &mut module.functions[Handle::from_index(i)];
        super::walk::visit_blocks_mut(f, &mut |b: &mut Block| {
            for s in &mut b.stmts {
                if let Statement::Call { function, .. } = s
                    && let Some(Some(new)) = map.get(function.index())
                {
                    *function = *new;
                }
            }
        });
    }
    removed
}
