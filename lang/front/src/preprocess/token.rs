//! The preprocessor's output token ([`PpToken`]: a lexed token with the
//! macro invocation that produced it and its hide set) and the word a
//! token spells. A leaf: it imports only the lexer and spans.

use std::rc::Rc;

use crate::lexer::{Tok, Token};
use crate::span::Span;

/// A token after preprocessing.
#[derive(Clone, Debug, PartialEq)]
pub struct PpToken {
    pub tok: Tok,
    /// Where the token's text is (see module docs).
    pub span: Span,
    /// The outermost macro invocation that produced it, or `span`.
    pub site: Span,
    /// First token on its source line (false for macro-produced tokens).
    pub bol: bool,
    pub(super) space_before: bool,
    /// Made by `##`: its text is not the text under `span`.
    pub(super) pasted: bool,
    /// Stands in for a malformed literal that was already reported; the
    /// parser reports no second error at it.
    pub stand_in: bool,
    /// Names of macros that must not expand this token (Prosser's hide set).
    pub(super) hide: Option<Rc<Vec<Rc<str>>>>,
}

impl PpToken {
    pub(super) fn from_lexed(t: &Token) -> PpToken {
        PpToken {
            tok: t.tok.clone(),
            span: t.span,
            site: t.span,
            bol: t.bol,
            space_before: t.space_before,
            pasted: false,
            stand_in: false,
            hide: None,
        }
    }

    pub(super) fn hidden(&self, name: &str) -> bool {
        self.hide.as_ref().is_some_and(|h| h.iter().any(|n| &**n == name))
    }
}

/// The name of a directive token (`define`, `if`, `else`, ...).
pub(super) fn word(t: &Tok) -> Option<&str> {
    match t {
        Tok::Ident(s) => Some(s),
        other => other.fixed_text().filter(|s| s.chars().all(|c| c.is_ascii_alphabetic())),
    }
}
