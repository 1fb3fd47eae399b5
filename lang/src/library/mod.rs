//! Numeric implementations of the standard library, shared by the reference
//! interpreter (plain Rust calls) and the JIT (through `extern "C"` shims).
//!
//! Everything here is a pure function on plain values (`f32`, `i32`,
//! `[f32; 3]`, row-major `[f32; 16]` matrices, slices of spline knots): no
//! IR knowledge, no allocation, no panics on any input. Each algorithm
//! follows OSL's own source (cited per module) so values agree with a real
//! OSL; `lang/tests/library_*.rs` checks them against values computed by
//! OSL itself (`/work/shared/reference/osl/values.json`).

pub mod color;
pub mod math;
pub mod noise;
pub mod spline;
