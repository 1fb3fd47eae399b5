//! nimbus-lang-front: the front end of the Nimbus shading language (an OSL
//! subset with OSL's meaning), from source text to checked, validated IR.
//!
//! Modules, in stage order; each imports only modules declared before it:
//! - [`span`] and [`diagnostics`] locate and describe problems, [`report`]
//!   renders them as text;
//! - [`types`] is the checked type system (and the one table from type
//!   names to types), [`ast`] the syntax tree;
//! - [`lexer`] -> [`preprocess`] (includes, macros, conditionals) ->
//!   [`parser`] (the lalrpop grammar, `grammar.lalrpop`) build the tree;
//! - [`builtins`] is the one table of builtin functions (with the closure
//!   primitives and spline basis names), [`ir`] the intermediate
//!   representation every later phase reads, [`globals`] the shader
//!   globals a shader reads;
//! - [`check`] resolves names, types and overloads and lowers the tree to
//!   IR; [`validate`] checks the IR's invariants; [`dump`] prints IR as
//!   text.
//!
//! It owns no execution and no IR rewriting: it may not import
//! `nimbus-lang-exec` (the interpreter and numeric library) or
//! `nimbus-lang-transform` (optimizer, derivatives, group linking), which
//! come after it. Derivative calls leave [`check::check`] as builtin
//! calls; `nimbus_lang_transform::checked::check` expands them. See
//! `docs/architecture.md`.

pub mod span;
pub mod diagnostics;
pub mod report;
pub mod types;
pub mod ast;
pub mod lexer;
pub mod preprocess;
pub mod parser;
pub use parser::{FrontEndOptions, parse_file, parse_str};
pub mod builtins;
pub mod ir;
pub mod globals;
pub mod check;
pub mod validate;
pub mod dump;
