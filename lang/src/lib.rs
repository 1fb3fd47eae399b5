//! nimbus-lang: the Nimbus shading language (an OSL subset with OSL's
//! meaning) from source text to checked IR, and the reference interpreter
//! that defines what the IR means.
//!
//! Phases, one module each, in order: [`preprocess`] (includes, macros,
//! conditionals) -> [`lexer`] -> [`parser`] ([`ast`]) -> [`check`]
//! (names, types, overloads; lowers to [`ir`]; [`deriv`] expands derivative
//! calls into dual-number IR at its end) -> [`validate`] -> [`interp`]
//! (the reference interpreter); [`opt`] specializes and optimizes IR. [`builtins`] is the one table of builtin
//! functions; [`library`] holds their numeric implementations (noise,
//! splines, color), shared by the interpreter and the JIT. [`closure`] is the
//! closure value both execute to. [`span`] and [`diagnostics`] locate and
//! report problems; [`dump`] prints IR as text. [`group`] links shader
//! networks (layers, connections, instance values, fields bound by name)
//! into one shader function.

pub mod ast;
pub mod builtins;
pub mod check;
pub mod closure;
pub mod deriv;
pub mod diagnostics;
pub mod dump;
pub mod globals;
pub mod group;
pub mod interp;
pub mod ir;
pub mod lexer;
pub mod library;
pub mod opt;
pub mod parser;
pub use parser::{FrontEndOptions, parse_file, parse_str};
pub mod preprocess;
pub mod report;
pub mod span;
pub mod types;
pub mod validate;
