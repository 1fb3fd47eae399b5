//! The IR optimizer: specialization of shader parameters, constant
//! folding, store-to-load forwarding, branch folding and dead-code
//! elimination (see `docs/architecture.md`).
//!
//! [`specialize`] turns named parameters into constants (a layer's instance
//! values); [`optimize`] then runs its passes over every function to a
//! fixed point:
//!
//! 0. inlining of user-function calls into the shader, so instance values
//!    reach the callee's code (`inline`);
//! 1. constant folding of pure operations and pure builtins on literals,
//!    with the interpreter's own operator and builtin functions, so folding
//!    is bit-identical to evaluation (`fold`);
//! 2. statement simplification: `If` on a literal condition, loops whose
//!    condition folded to false, unreachable statements after `Break`,
//!    `Continue` and `Return`, empty blocks (`fold`);
//! 3. store-to-load forwarding for locals assigned once before any read
//!    (`forward`), and full unrolling of counted loops with literal
//!    bounds, so each iteration's counter is a literal (`unroll`);
//! 4. dead-code elimination: stores to locals nothing reads, unused
//!    expressions and locals (arenas compacted, handles and `Emit` ranges
//!    remapped), user functions no longer called (`dce`).
//!
//! # Invariants and guarantees
//!
//! - The output passes [`nimbus_lang_front::validate::validate`] whenever the input
//!   does (checked by a debug assertion, and by every test). An input that
//!   does not validate is returned unchanged, with
//!   [`OptStats::input_invalid`] set.
//! - Side effects are never removed: `printf`/`warning`/`error` and every
//!   other `CallBuiltin`, user calls, stores to arguments (outputs and
//!   parameters) and to `Ci`, and evaluations that count an index clamp
//!   (a dynamic index not provably in range).
//! - For any inputs and globals, an evaluation of the optimized module
//!   gives the same outputs, `Ci`, messages and index-clamp count as the
//!   original, bit for bit, when the original completes within its loop
//!   budget. The optimized module never spends more loop budget: removed
//!   loops are only those that run no body statement (their condition
//!   folded to false), each of which would have spent one unit, and
//!   unrolled counted loops (at most [`unroll::MAX_TRIPS`] iterations)
//!   spend at most one unit instead of one per iteration (see `unroll`).
//!   So with a budget the original does not exhaust, the optimized module
//!   does not stop either; `loop_iterations` may be smaller. A loop that
//!   does not provably exit (an infinite loop) is never removed, so a
//!   shader that hangs still reports a budget stop after optimization. (If
//!   the original exhausts the budget exactly at a removed or unrolled
//!   loop, the optimized module runs on further before stopping; this is
//!   the one difference.)
//! - Inlining keeps the interpreter's call semantics exactly (see
//!   `inline`); at most [`inline::MAX_INLINED_CALLS`] calls are inlined per
//!   run, so a (malformed) recursive module cannot grow without bound.
//! - Deterministic: the result depends only on the input module.

mod stats;
mod dce;
mod fold;
mod forward;
pub mod inline;
mod specialize;
pub mod unroll;
pub(crate) mod walk;

pub use specialize::specialize;
pub use stats::OptStats;

use nimbus_lang_front::ir::{Function, FunctionKind, Handle, Module};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::Type;

/// Bound on the fixed-point iterations (each removes or folds something,
/// so real modules converge in a handful).
pub const MAX_ITERATIONS: usize = 100;

fn count_expressions(module: &Module) -> usize {
    module.functions.iter().map(|(_, f)| f.expressions.len()).sum()
}

fn count_statements(module: &Module) -> usize {
    module
        .functions
        .iter()
        .map(|(_, f)| {
            fold::count_stmts(&f.body)
                + f.arguments.iter().filter_map(|a| a.default.as_ref()).map(fold::count_stmts).sum::<usize>()
        })
        .sum()
}

/// Optimizes every function of the module to a fixed point (see the
/// module docs for the passes and what they guarantee).
pub fn optimize(module: &mut Module) -> OptStats {
    let mut stats = OptStats {
        expressions_before: count_expressions(module),
        statements_before: count_statements(module),
        ..OptStats::default()
    };
    if nimbus_lang_front::validate::validate(module).is_err() {
        stats.input_invalid = true;
        stats.expressions_after = stats.expressions_before;
        stats.statements_after = stats.statements_before;
        return stats;
    }
    // Functions the shader never calls are not worth optimizing.
    stats.removed_functions += dce::remove_unreachable_functions(module);
    for _ in 0..MAX_ITERATIONS {
        stats.iterations += 1;
        let mut changed = false;
        for i in 0..module.functions.len() {
            let fh = Handle::from_index(i);
            let placeholder = Function::new("", FunctionKind::User, Type::VOID, Span::DUMMY);
            let mut func = std::mem::replace(&mut module.functions[fh], placeholder);
            if module.shader == Some(fh) {
                changed |= inline::inline_calls(module, &mut func, &mut stats);
            }
            changed |= fold::fold_expressions(module, &mut func, &mut stats);
            changed |= unroll::unroll_loops(&mut func, &mut stats);
            changed |= fold::simplify_statements(&mut func, &mut stats);
            changed |= forward::forward_locals(&mut func, &mut stats);
            changed |= dce::eliminate(&mut func, &mut stats);
            module.functions[fh] = func;
        }
        let removed = dce::remove_unreachable_functions(module);
        stats.removed_functions += removed;
        changed |= removed > 0;
        if !changed {
            break;
        }
    }
    stats.expressions_after = count_expressions(module);
    stats.statements_after = count_statements(module);
    debug_assert!(
        nimbus_lang_front::validate::validate(module).is_ok(),
        "optimize produced invalid IR: {:?}",
        nimbus_lang_front::validate::validate(module).err()
    );
    stats
}
