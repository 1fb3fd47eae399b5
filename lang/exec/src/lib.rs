//! nimbus-lang-exec: what runs the Nimbus IR.
//!
//! Modules, in stage order; each imports only modules declared before it:
//! - [`library`]: the numeric implementations of the standard library
//!   (noise, splines, color, math), plain functions on plain values,
//!   shared by the interpreter here and the JIT (`nimbus-jit`);
//! - [`closure`]: the closure value a shader's `Ci` evaluates to, the same
//!   for the interpreter and the JIT;
//! - [`interp`]: the reference interpreter, which defines what the IR
//!   means.
//!
//! It reads IR from `nimbus-lang-front` and may import nothing else of the
//! language: not `nimbus-lang-transform` (the optimizer, derivatives and
//! group linking), which comes after it and uses the interpreter to fold
//! constants. See `docs/architecture.md`.

pub mod library;
pub mod closure;
pub mod interp;
