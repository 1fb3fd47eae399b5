//! nimbus-jit: lowers checked, linked shader-group IR (from `nimbus-lang`) to
//! native code with Cranelift. Filled in by the JIT issue.
