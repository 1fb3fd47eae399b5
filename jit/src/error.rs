//! Why compiling a module can fail.
//!
//! Imports nothing of the crate.

/// Why a module could not be compiled.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JitError {
    /// The IR breaks an invariant the validator should have enforced.
    InvalidIr(String),
    /// A construct or builtin this JIT does not implement.
    Unsupported(String),
    /// Cranelift refused the generated code (a JIT bug).
    Codegen(String),
}

impl std::fmt::Display for JitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JitError::InvalidIr(m) => write!(f, "invalid IR: {m}"),
            JitError::Unsupported(m) => write!(f, "not supported by the JIT: {m}"),
            JitError::Codegen(m) => write!(f, "code generation failed: {m}"),
        }
    }
}

impl std::error::Error for JitError {}
