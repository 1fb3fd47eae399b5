//! IR -> Cranelift lowering of one function at a time.
//!
//! The files, in the order they build on each other (each imports only
//! the ones above it; all but the analyses add methods to
//! `function::Lower`, the state of one function's lowering):
//!
//! - `promote`: which locals and shader parameters live in variables
//!   (analysis of the IR).
//! - `shape`: closures of statically known shape, their types, and which
//!   expressions have one (analysis).
//! - `ci_plan`: how the shader writes `Ci` (analysis).
//! - `function`: `Lower` itself, how values are represented
//!   (`Lowered`, `Storage`, `Repr`), the module-wide `Shared` state, and
//!   the driver `lower_function`.
//! - `memory`: stack slots, loads, stores, copies, literals, the storage of
//!   emitted expressions, addresses of locals, arguments, globals and
//!   access chains (dynamic indices clamped).
//! - `calls`: user function calls, shim calls, the generic builtin shim,
//!   `printf`/`warning`/`error`.
//! - `math`: builtins lowered inline (component-wise math, geometric,
//!   `sincos`, `getmatrix`).
//! - `direct`: builtins through typed shims (noise, splines, colour,
//!   matrices, strings).
//! - `expressions`: computed expressions: arithmetic, comparisons,
//!   conversions, composition, matrices, the builtin and closure dispatch.
//! - `closures`: closure primitives and closure arithmetic, as shapes or
//!   through memory.
//! - `control`: statements and control flow (loops and their budget).
//! - `entry`: the shader's prologue (parameters, `Ci`) and epilogue
//!   (outputs, the non-finite count).
//!
//! Representation of values (decided by the IR type of an expression):
//! `int` and `string` (an id) are one `i32`, `float` one `f32`: a Cranelift
//! variable per emitted expression; triples are three `f32` variables;
//! matrices, arrays, structs and closures live in memory, a stack slot per
//! emitted expression, written when its `Emit` runs (closures of static
//! shape are variables too). Literals are materialised at each use;
//! pointer expressions are lowered to addresses at each use.
//!
//! Imports `abi`, `builtins`, `direct`, `message`, `strings` and `error` of
//! the crate; nothing imports `lower` but `lib.rs`.

mod promote;
mod shape;
mod ci_plan;
mod function;
mod memory;
mod calls;
mod math;
mod direct;
mod expressions;
mod closures;
mod control;
mod entry;

pub(crate) use function::{FnKind, Shared, lower_function};
