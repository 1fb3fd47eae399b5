//! The integration tests of nimbus-jit, one test binary: each module is
//! one concern, and `common` is their shared IR builder and the helpers
//! that run a module through the interpreter and the JIT at both
//! optimisation levels and compare the results bit for bit.

mod common;

mod builtins_diff;
mod closures;
mod derivatives_diff;
mod extinction;
mod group_link;
mod lowering;
mod opt_diff;
mod osl_compat_diff;
mod proptest_exprs;
mod source_diff;
