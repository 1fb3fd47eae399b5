//! Store-to-load forwarding for locals assigned once.
//!
//! A local qualifies when, in one function:
//! - exactly one statement stores to it, and that store writes the whole
//!   local (`Store { pointer: Local(l), value: v }`);
//! - nothing else can write it: no store through an access chain on it, no
//!   call or builtin receives a pointer into it;
//! - every load of it reads the whole local or one element of it through a
//!   single `AccessIndex` / `Access` on the local;
//! - every such load is evaluated (its `Emit` sits) after the store in the
//!   store's own block, or in a block nested there.
//!
//! Then every load sees exactly `v`: locals start at zero, but no load can
//! run before the store (it comes later in the same block), and no other
//! write exists. `v` was available at the store, so it is available at each
//! later point of that block and of the blocks nested in it, where the
//! loads are. A whole load becomes an alias of `v` (when `v` is an earlier
//! expression) or a copy of it (when `v` is a literal); an element load
//! becomes the same access on the value `v`, which counts a clamp exactly
//! when the pointer access would have. The store itself is then dead and
//! dead-code elimination removes it with the local.
//!
//! This is the shape the group linker produces (instance values and
//! connections stored into the locals that replace a layer's parameters)
//! and the shape of `T x = expr;` declarations.

use super::stats::OptStats;
use super::walk::{H, sub_blocks};
use nimbus_lang_front::ir::{Block, Expression, Function, Handle, Statement};

/// Where a statement sits: `[root, i0, b0, i1, b1, ..., ik]` — root 0 is
/// the body, root `1 + a` the default block of argument `a`; `i` are
/// statement indices and `b` the sub-block taken (`If` accept 0 / reject 1,
/// `Loop` body 0 / continuing 1, `Block` 0).
type Pos = Vec<u32>;

#[derive(Default)]
struct LocalInfo {
    whole_stores: Vec<(Pos, H)>,
    disqualified: bool,
}

fn walk_positions<'a>(block: &'a Block, prefix: &mut Pos, f: &mut impl FnMut(&Pos, &'a Statement)) {
    for (i, s) in block.stmts.iter().enumerate() {
        prefix.push(i as u32);
        f(prefix, s);
        for (b, sub) in sub_blocks(s).into_iter().enumerate() {
            prefix.push(b as u32);
            walk_positions(sub, prefix, f);
            prefix.pop();
        }
        prefix.pop();
    }
}

fn walk_function<'a>(func: &'a Function, f: &mut impl FnMut(&Pos, &'a Statement)) {
    let mut prefix = vec![0];
    walk_positions(&func.body, &mut prefix, f);
    for (a, arg) in func.arguments.iter().enumerate() {
        if let Some(d) = &arg.default {
            let mut prefix = vec![1 + a as u32];
            walk_positions(d, &mut prefix, f);
        }
    }
}

/// True if `load` is after `store` in the store's block or nested in it.
fn dominated(store: &Pos, load: &Pos) -> bool {
    let k = store.len() - 1;
    load.len() > k && load[..k] == store[..k] && load[k] > store[k]
}

fn local_of(func: &Function, h: H) -> Option<usize> {
    match func.expressions[h] {
        Expression::Local(l) => Some(l.index()),
        _ => None,
    }
}

/// How a load reads its local: the local, and `None` for the whole of it
/// or the access expression for one element.
fn classify_load(func: &Function, pointer: H) -> Option<(usize, Option<H>, bool)> {
    if let Some(l) = local_of(func, pointer) {
        return Some((l, None, true));
    }
    let root = super::walk::pointer_root(func, pointer)?;
    let l = local_of(func, root)?;
    match func.expressions[pointer] {
        Expression::Access { base, .. } | Expression::AccessIndex { base, .. } if base == root => {
            Some((l, Some(pointer), true))
        }
        _ => Some((l, None, false)),
    }
}

/// Forwards stores to loads (see the module docs). Returns true if any
/// load was rewritten.
pub(super) fn forward_locals(func: &mut Function, stats: &mut OptStats) -> bool {
    let nl = func.locals.len();
    if nl == 0 {
        return false;
    }
    let mut info: Vec<LocalInfo> = (0..nl).map(|_| LocalInfo::default()).collect();
    let mut emit_pos: Vec<Option<Pos>> = vec![None; func.expressions.len()];
    walk_function(func, &mut |pos, s| match s {
        Statement::Emit(r) => {
            for h in r.iter() {
                emit_pos[h.index()] = Some(pos.clone());
            }
        }
        Statement::Store { pointer, value } => {
            if let Some(l) = local_of(func, *pointer) {
                info[l].whole_stores.push((pos.clone(), *value));
            } else if let Some(root) = super::walk::pointer_root(func, *pointer)
                && let Some(l) = local_of(func, root)
            {
                info[l].disqualified = true;
            }
        }
        Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } => {
            for a in arguments {
                if let Some(root) = super::walk::pointer_root(func, *a)
                    && let Some(l) = local_of(func, root)
                {
                    info[l].disqualified = true;
                }
            }
        }
        _ => {}
    });
    // Loads per local: (load handle, element access or None).
    let mut loads: Vec<Vec<(H, Option<H>)>> = vec![Vec::new(); nl];
    for (h, e) in func.expressions.iter() {
        if let Expression::Load { pointer } = e
            && let Some((l, access, ok)) = classify_load(func, *pointer)
        {
            if !ok {
                info[l].disqualified = true;
            }
            loads[l].push((h, access));
        }
    }
    let mut alias: Vec<H> = (0..func.expressions.len()).map(Handle::from_index).collect();
    let mut any_alias = false;
    let mut changed = false;
    for l in 0..nl {
        let li = &info[l];
        if li.disqualified || li.whole_stores.len() != 1 {
            continue;
        }
        let (store_pos, v) = li.whole_stores[0].clone();
        // Every evaluated load must come after the store; loads never
        // evaluated are dead and ignored.
        let all_after = loads[l]
            .iter()
            .all(|(h, _)| emit_pos[h.index()].as_ref().is_none_or(|p| dominated(&store_pos, p)));
        if !all_after {
            continue;
        }
        let v_lit = match &func.expressions[v] {
            Expression::Literal(lit) => Some(lit.clone()),
            _ => None,
        };
        for &(h, access) in &loads[l] {
            if emit_pos[h.index()].is_none() {
                continue;
            }
            match access {
                None => {
                    if v < h {
                        alias[h.index()] = v;
                        any_alias = true;
                    } else if let Some(lit) = &v_lit {
                        func.expressions[h] = Expression::Literal(lit.clone());
                    } else {
                        continue;
                    }
                }
                Some(acc) => {
                    // The access becomes a value access on `v`, in place
                    // of the load (so it stays in the load's Emit).
                    let new = match func.expressions[acc].clone() {
                        Expression::AccessIndex { index, .. } => Expression::AccessIndex { base: v, index },
                        Expression::Access { index, .. } => Expression::Access { base: v, index },
                        _ => continue,
                    };
                    if v < h {
                        func.expressions[h] = new;
                    } else {
                        continue;
                    }
                }
            }
            stats.forwarded_loads += 1;
            changed = true;
        }
    }
    if any_alias {
        // Aliases point to earlier handles, so resolving chains ends.
        let resolve = |mut x: H| {
            while alias[x.index()] != x {
                x = alias[x.index()];
            }
            x
        };
        super::walk::remap_all(func, &mut |x| resolve(x));
    }
    changed
}
