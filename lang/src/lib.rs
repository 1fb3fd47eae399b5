//! nimbus-lang: the Nimbus shading language (an OSL subset with OSL's
//! meaning) under one name, as the JIT, the runtime, the CLI and the
//! Python package use it. A facade: every module is one of the phase
//! crates', re-exported at the path it has always had:
//!
//! - `nimbus-lang-front` (source to checked IR): [`span`], [`diagnostics`],
//!   [`report`], [`types`], [`ast`], [`lexer`], [`preprocess`], [`parser`],
//!   [`builtins`], [`ir`], [`globals`], [`check`], [`validate`], [`dump`];
//! - `nimbus-lang-exec` (what runs IR): [`library`], [`closure`],
//!   [`interp`];
//! - `nimbus-lang-transform` (what rewrites IR): [`opt`], [`deriv`],
//!   [`group`].
//!
//! The one thing it adds is the driver: [`check::check`] is the front's
//! checker followed by derivative expansion
//! (`nimbus_lang_transform::checked::check`), so callers receive IR without
//! derivative calls. It owns no other code and may import only the three
//! phase crates. See `docs/architecture.md`.

pub use nimbus_lang_front::{
    FrontEndOptions, ast, builtins, diagnostics, dump, globals, ir, lexer, parse_file, parse_str, parser,
    preprocess, report, span, types, validate,
};

pub use nimbus_lang_exec::{closure, interp, library};

pub use nimbus_lang_transform::{deriv, group, opt};

/// The checker, as the front end's [`nimbus_lang_front::check`] with one
/// difference: [`check`](self::check) also expands derivative calls, as
/// every consumer of checked IR needs.
pub mod check {
    pub use nimbus_lang_front::check::*;
    pub use nimbus_lang_transform::checked::check;
}
