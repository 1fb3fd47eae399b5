//! The optimizer's counters ([`OptStats`]), which every pass updates. A
//! leaf, so the passes need not import the optimizer's `mod.rs`.

/// What [`optimize`](super::optimize) did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OptStats {
    /// Expressions over all functions, before and after.
    pub expressions_before: usize,
    pub expressions_after: usize,
    /// Statements over all functions (nested ones and default blocks
    /// included), before and after.
    pub statements_before: usize,
    pub statements_after: usize,
    /// Expressions replaced by a literal.
    pub folded_constants: usize,
    /// Expressions redirected to an operand (`Select` on a literal
    /// condition, conversion to the same type).
    pub aliased: usize,
    /// Loads replaced by the value stored into a once-assigned local.
    pub forwarded_loads: usize,
    /// `If`s on a literal condition and loops that never run their body.
    pub folded_branches: usize,
    /// Stores to locals nothing reads.
    pub dead_stores: usize,
    /// Statements removed, by any pass.
    pub removed_statements: usize,
    pub removed_locals: usize,
    pub removed_functions: usize,
    /// User-function calls inlined into the shader.
    pub inlined_calls: usize,
    /// Counted loops fully unrolled.
    pub unrolled_loops: usize,
    /// Fixed-point iterations run.
    pub iterations: usize,
    /// The input did not validate and was left unchanged.
    pub input_invalid: bool,
}
