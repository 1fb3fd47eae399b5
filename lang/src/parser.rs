//! The parser and the front door of the syntax front end.
//!
//! [`parse_file`] / [`parse_str`] run the whole front end: the
//! [`crate::preprocess`]or (which lexes every file) and the lalrpop grammar
//! (`grammar.lalrpop`), and return the [`ast::TranslationUnit`] and every
//! diagnostic found on the way. The unit is `Some` only if there was no
//! error at all (warnings allowed); otherwise the diagnostics say why, and
//! as many independent syntax errors as recovery allows are reported (a
//! broken statement is skipped to its `;`, a broken item to a `}`).
//!
//! Spans: the parser's locations are [`Pos`] values, which remember for each
//! token both where its text is (its own span; inside a macro body for an
//! expanded token) and where the outermost macro invocation that produced it
//! is. A node made of one token gets that token's own span; a node made of
//! several tokens gets the range between its first and last token, taken
//! from the invocation sites when macro-expanded tokens are involved, so a
//! node span always lies in one file with `lo <= hi` (see [`mk`]).

use std::path::{Path, PathBuf};

use lalrpop_util::{ErrorRecovery, ParseError};

use crate::ast;
use crate::diagnostics::Diagnostic;
use crate::lexer::Tok;
use crate::preprocess::{self, PpToken};
use crate::span::{SourceMap, Span};

#[allow(clippy::all, clippy::pedantic, unused_parens, unused_imports, dead_code)]
mod grammar {
    include!(concat!(env!("OUT_DIR"), "/grammar.rs"));
}

/// Options of the syntax front end.
#[derive(Clone, Debug, Default)]
pub struct FrontEndOptions {
    /// Folders searched by `#include "..."` after the including file's own
    /// folder, in order.
    pub include_paths: Vec<PathBuf>,
    /// In-memory files `(name, text)`, found by `#include "name"` after the
    /// folders.
    pub virtual_files: Vec<(String, String)>,
    /// Predefined macros `(name, value)`, as `-DNAME=VALUE`.
    pub defines: Vec<(String, String)>,
}

/// A parser location: one edge (left or right) of a token.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Pos {
    /// Index of the token in the preprocessed stream (left edge: its index;
    /// right edge: its index + 1).
    pub idx: u32,
    /// This edge of the token's own span.
    pub pos: u32,
    /// This edge of the span of the outermost macro invocation that produced
    /// the token (equal to `pos` for a token written in the file).
    pub site: u32,
    /// The file (index in the source map) that holds `site`.
    pub site_file: u32,
}

/// The span of a node from its left and right locations (see module docs).
/// Always lies in one file with `lo <= hi`.
pub fn mk(l: Pos, r: Pos) -> Span {
    if r.idx == l.idx + 1 {
        // One token: its own span.
        Span { lo: l.pos, hi: r.pos }
    } else if r.idx <= l.idx {
        // An empty production.
        Span { lo: l.pos, hi: l.pos }
    } else if l.site_file == r.site_file && l.site <= r.site {
        Span { lo: l.site, hi: r.site }
    } else {
        Span { lo: l.site, hi: l.site }
    }
}

/// Errors raised by grammar actions (none at present; kept so the grammar's
/// error type can grow without touching the driver).
#[derive(Clone, Debug, PartialEq)]
pub struct ParseErr(pub String);

pub(crate) fn for_stmt(
    head: (Option<Box<ast::Stmt>>, Option<ast::Expr>, Option<ast::Expr>),
    body: ast::Stmt,
    span: Span,
) -> ast::Stmt {
    let (init, cond, step) = head;
    ast::Stmt { kind: ast::StmtKind::For { init, cond, step, body: Box::new(body) }, span }
}

/// Parses the file at `path` (and everything it includes).
pub fn parse_file(
    sm: &mut SourceMap,
    path: &Path,
    opts: &FrontEndOptions,
) -> (Option<ast::TranslationUnit>, Vec<Diagnostic>) {
    let (toks, mut diags) = preprocess::preprocess_file(sm, path, opts);
    finish(sm, toks, &mut diags)
}

/// Parses `text` as a file named `name` (includes are searched relative to
/// the folder of `name`, then the options' paths).
pub fn parse_str(
    sm: &mut SourceMap,
    name: &str,
    text: &str,
    opts: &FrontEndOptions,
) -> (Option<ast::TranslationUnit>, Vec<Diagnostic>) {
    let (toks, mut diags) = preprocess::preprocess_str(sm, name, text, opts);
    finish(sm, toks, &mut diags)
}

fn finish(
    sm: &SourceMap,
    toks: Option<Vec<PpToken>>,
    diags: &mut Vec<Diagnostic>,
) -> (Option<ast::TranslationUnit>, Vec<Diagnostic>) {
    let Some(toks) = toks else { return (None, std::mem::take(diags)) };
    let tu = parse_tokens(sm, &toks, diags);
    let ok = !diags.iter().any(|d| d.is_error());
    (if ok { tu } else { None }, std::mem::take(diags))
}

/// Parses a preprocessed token stream, appending syntax errors to `diags`.
pub fn parse_tokens(
    sm: &SourceMap,
    toks: &[PpToken],
    diags: &mut Vec<Diagnostic>,
) -> Option<ast::TranslationUnit> {
    let triples = toks.iter().enumerate().map(|(i, t)| {
        let site_file = sm.file_of(t.site.lo).map_or(u32::MAX, |f| f.0);
        let l = Pos { idx: i as u32, pos: t.span.lo, site: t.site.lo, site_file };
        let r = Pos { idx: i as u32 + 1, pos: t.span.hi, site: t.site.hi, site_file };
        Ok::<_, ParseErr>((l, t.tok.clone(), r))
    });
    let mut recovered: Vec<ErrorRecovery<Pos, Tok, ParseErr>> = Vec::new();
    let result = grammar::TranslationUnitParser::new().parse(&mut recovered, triples);
    for e in recovered {
        diags.push(syntax_error(&e.error, toks));
    }
    match result {
        Ok(tu) => Some(tu),
        Err(e) => {
            diags.push(syntax_error(&e, toks));
            None
        }
    }
}

/// Turns a lalrpop error into a readable diagnostic.
fn syntax_error(e: &ParseError<Pos, Tok, ParseErr>, toks: &[PpToken]) -> Diagnostic {
    match e {
        ParseError::UnrecognizedToken { token: (l, tok, r), expected } => {
            let idx = l.idx as usize;
            let span = Span { lo: l.pos, hi: r.pos };
            let exp = describe_expected(expected);
            let found = tok.describe();
            let prev = idx.checked_sub(1).and_then(|i| toks.get(i));
            let mut d = match (&exp, prev) {
                // A missing `;` (or `)`...) at the end of a line is best shown
                // right after the previous token, where it belongs.
                (Some(_), Some(p)) if expected_contains(expected, ";") && toks[idx].bol => {
                    let at = Span { lo: p.span.hi, hi: p.span.hi };
                    Diagnostic::error(format!("expected `;`, found {found}"), at)
                        .with_label_text("expected `;` here")
                        .with_secondary(span, "unexpected token")
                }
                (Some(x), _) => Diagnostic::error(format!("expected {x}, found {found}"), span)
                    .with_label_text(format!("unexpected {found}")),
                (None, _) => Diagnostic::error(format!("unexpected {found}"), span),
            };
            if let Some(t) = toks.get(idx)
                && t.site != t.span
            {
                d = d.with_secondary(t.site, "in this macro expansion");
            }
            d
        }
        ParseError::UnrecognizedEof { location, expected } => {
            let span = Span { lo: location.pos, hi: location.pos };
            let exp = describe_expected(expected).unwrap_or_else(|| "more input".into());
            Diagnostic::error(format!("expected {exp}, found end of file"), span)
                .with_label_text("the file ends here")
        }
        ParseError::ExtraToken { token: (l, tok, r) } => Diagnostic::error(
            format!("unexpected {} after the end of the file's items", tok.describe()),
            Span { lo: l.pos, hi: r.pos },
        ),
        ParseError::InvalidToken { location } => {
            Diagnostic::error("invalid token", Span { lo: location.pos, hi: location.pos })
        }
        ParseError::User { error } => Diagnostic::error(error.0.clone(), Span::DUMMY),
    }
}

fn expected_contains(expected: &[String], tok: &str) -> bool {
    expected.iter().any(|e| e.trim_matches('"') == tok)
}

/// Turns lalrpop's expected terminal list (`"\";\""`, `"Ident"`) into text
/// such as "`;`, `,` or an operator". Families are collapsed: all operators
/// to "an operator", expression starters to "an expression", statement
/// keywords to "a statement", type names to "a type".
fn describe_expected(expected: &[String]) -> Option<String> {
    if expected.is_empty() {
        return None;
    }
    let names: Vec<&str> = expected.iter().map(|e| e.trim_matches('"')).collect();
    let has = |n: &str| names.contains(&n);
    const OPERATORS: &[&str] = &[
        "+", "-", "*", "/", "%", "==", "!=", "<", "<=", ">", ">=", "&&", "||", "&", "|", "^", "<<", ">>",
        "?", "=", "+=", "-=", "*=", "/=", "%=", "&=", "|=", "^=", "<<=", ">>=", "++", "--", "[", ".", "(",
    ];
    const EXPR_START: &[&str] =
        &["Ident", "IntLit", "FloatLit", "StrLit", "(", "-", "+", "!", "~", "++", "--"];
    const TYPES: &[&str] = &[
        "int", "float", "color", "point", "vector", "normal", "matrix", "string", "void", "closure", "struct",
    ];
    const STMT_START: &[&str] = &["if", "for", "while", "do", "return", "break", "continue", "{", ";"];
    const KINDS: &[&str] = &["shader", "volume", "surface", "displacement", "light"];
    let mut groups: Vec<String> = Vec::new();
    let mut used: Vec<&str> = Vec::new();
    if has("if") && has("Ident") {
        groups.push("a statement".into());
        used.extend(STMT_START);
        used.extend(EXPR_START);
        used.extend(TYPES);
    }
    if has("shader") && has("volume") {
        groups.push("a shader or function".into());
        used.extend(KINDS);
        used.extend(TYPES);
        used.push("Ident");
    }
    if has("Ident") && has("IntLit") && !used.contains(&"IntLit") {
        groups.push("an expression".into());
        used.extend(EXPR_START);
        used.extend(["int", "float", "color", "point", "vector", "normal", "matrix", "string", "{"]);
    }
    if has("int") && has("float") && has("color") && !used.contains(&"float") {
        groups.push("a type".into());
        used.extend(TYPES);
        used.push("Ident");
    }
    if has("+") && has("*") {
        groups.push("an operator".into());
        used.extend(OPERATORS);
    }
    let mut singles: Vec<String> = Vec::new();
    for n in &names {
        if used.contains(n) {
            continue;
        }
        let s = match *n {
            "Ident" => "an identifier".to_string(),
            "IntLit" => "an integer literal".to_string(),
            "FloatLit" => "a float literal".to_string(),
            "StrLit" => "a string literal".to_string(),
            other => format!("`{other}`"),
        };
        if !singles.contains(&s) {
            singles.push(s);
        }
    }
    // Explicit tokens first, families last: "`;`, `,` or an operator".
    singles.extend(groups);
    let mut items = singles;
    if items.len() > 8 {
        items.truncate(8);
        items.push("...".into());
    }
    Some(match items.len() {
        1 => items.remove(0),
        n => format!("{} or {}", items[..n - 1].join(", "), items[n - 1]),
    })
}
