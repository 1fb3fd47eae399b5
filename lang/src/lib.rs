//! nimbus-lang: the Nimbus shading language (an OSL subset with OSL's
//! meaning) from source text to checked IR, and the reference interpreter
//! that defines what the IR means.
//!
//! Phases, one module each: [`span`] (source positions) -> preprocess ->
//! lex -> parse ([`ast`]) -> check and lower ([`ir`], [`types`],
//! [`builtins`]) -> interpret.

pub mod ast;
pub mod builtins;
pub mod diagnostics;
pub mod ir;
pub mod span;
pub mod types;
