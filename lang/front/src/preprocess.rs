//! The C-style preprocessor, over tokens.
//!
//! Each file is lexed once ([`crate::lexer::lex`]); a line whose first
//! token is `#` is a directive. Text lines in active groups are collected
//! and macro-expanded before the next directive, then appended to the output
//! stream that the parser reads.
//!
//! Spans: every output token keeps the span of the text it came from: a
//! token written in a file its own place, a token produced by a macro its
//! place in the macro body (or, for argument tokens, in the argument), and
//! [`PpToken::site`] is the span of the outermost macro invocation that
//! produced it (equal to `span` for a token not produced by a macro). So a
//! diagnostic can always point into a real file at a real line.
//!
//! Supported: `#include "file"` and `#include <file>` (searched in the
//! including file's folder (not for `<>`), then the include paths in order,
//! then the virtual files by name), object-like and function-like `#define`
//! with `#` (stringify) and `##` (paste), `#undef`, `#if #ifdef #ifndef
//! #elif #else #endif` with `defined X` / `defined(X)` and C integer
//! constant expressions (64-bit, unknown identifiers are 0), `#pragma once`
//! (other pragmas are ignored, as C does), `#error`, `#warning`, `#line`
//! and `# N "file"` line markers (accepted and ignored: spans already name
//! the real place), and the null
//! directive `#`. `__FILE__` and `__LINE__` expand to the invocation's file
//! and line. Predefined: `__OSL__`, `OSL_VERSION_MAJOR` (1),
//! `OSL_VERSION_MINOR` (13), `OSL_VERSION_PATCH` (0), `OSL_VERSION` (11300)
//! and `__NIMBUS__`, in a file named `<built-in>`; the caller's defines
//! follow in `<command line>`.
//!
//! Not supported (a located error): variadic macros.
//!
//! Termination: macro expansion follows Prosser's hide-set algorithm (a
//! macro is never re-expanded inside its own expansion), argument
//! pre-expansion is limited to [`MAX_MACRO_DEPTH`] nested levels, and the
//! total number of tokens produced by expansion is bounded by
//! [`MAX_EXPANDED_TOKENS`], so no input loops forever or overflows the stack.
//! Includes nest at most [`MAX_INCLUDE_DEPTH`] deep and cycles are errors.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use crate::diagnostics::Diagnostic;
use crate::lexer::{self, LexError, Tok, Token};
use crate::span::{FileId, SourceMap, Span};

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
    /// Files included before the main file, as if it began with
    /// `#include "name"` for each (like `cc -include`). The CLI passes
    /// `stdosl.h`, as `oslc` includes it implicitly, so shaders that use
    /// `M_PI` without including it check as under OSL.
    pub implicit_includes: Vec<String>,
}

/// Deepest allowed `#include` nesting.
pub const MAX_INCLUDE_DEPTH: usize = 64;
/// Deepest allowed nesting of macro invocations inside macro arguments.
pub const MAX_MACRO_DEPTH: usize = 128;
/// Bound on the tokens produced by macro expansion in one compilation.
pub const MAX_EXPANDED_TOKENS: usize = 1_000_000;
/// Largest source file read.
pub const MAX_FILE_BYTES: u64 = 64 << 20;
/// Deepest nesting of parentheses in an `#if` expression.
const MAX_IF_DEPTH: usize = 256;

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
    space_before: bool,
    /// Made by `##`: its text is not the text under `span`.
    pasted: bool,
    /// Stands in for a malformed literal that was already reported; the
    /// parser reports no second error at it.
    pub stand_in: bool,
    /// Names of macros that must not expand this token (Prosser's hide set).
    hide: Option<Rc<Vec<Rc<str>>>>,
}

impl PpToken {
    fn from_lexed(t: &Token) -> PpToken {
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

    fn hidden(&self, name: &str) -> bool {
        self.hide.as_ref().is_some_and(|h| h.iter().any(|n| &**n == name))
    }
}

#[derive(Debug, PartialEq)]
struct Macro {
    /// `None`: object-like.
    params: Option<Vec<String>>,
    body: Vec<PpToken>,
    /// The macro name in its `#define`.
    def_span: Span,
}

/// One `#if` group being read.
struct Cond {
    /// Lines of the current branch are taken.
    active: bool,
    /// The enclosing group is active.
    parent_active: bool,
    /// Some branch of this group was taken.
    any_taken: bool,
    seen_else: bool,
    /// The `#if`/`#ifdef`/`#ifndef` line.
    span: Span,
}

/// Preprocesses the file at `path`. `None` if the main file cannot be read
/// (the diagnostics say why).
pub fn preprocess_file(
    sm: &mut SourceMap,
    path: &Path,
    opts: &FrontEndOptions,
) -> (Option<Vec<PpToken>>, Vec<Diagnostic>) {
    let mut pp = Pp::new(sm, opts);
    pp.prelude();
    let text = match read_source(path) {
        Ok(t) => t,
        Err(msg) => {
            pp.diags.push(Diagnostic::error(msg, Span::DUMMY));
            return (None, pp.diags);
        }
    };
    let name = path.to_string_lossy().into_owned();
    pp.run_main(&name, text, path.parent().map(Path::to_path_buf), key_of_path(path));
    (Some(pp.out), pp.diags)
}

/// Preprocesses `text` as a file named `name`.
pub fn preprocess_str(
    sm: &mut SourceMap,
    name: &str,
    text: &str,
    opts: &FrontEndOptions,
) -> (Option<Vec<PpToken>>, Vec<Diagnostic>) {
    let mut pp = Pp::new(sm, opts);
    pp.prelude();
    let dir = Path::new(name).parent().map(Path::to_path_buf);
    pp.run_main(name, text.to_string(), dir, format!("str:{name}"));
    (Some(pp.out), pp.diags)
}

fn read_source(path: &Path) -> Result<String, String> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read `{shown}`: {e}"))?;
    if !meta.is_file() {
        return Err(format!("cannot read `{shown}`: not a file"));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!("`{shown}` is too large ({} bytes; the limit is {MAX_FILE_BYTES})", meta.len()));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read `{shown}`: {e}"))?;
    String::from_utf8(bytes)
        .map_err(|e| format!("`{shown}` is not valid UTF-8 (at byte {})", e.utf8_error().valid_up_to()))
}

fn key_of_path(path: &Path) -> String {
    match std::fs::canonicalize(path) {
        Ok(p) => format!("file:{}", p.display()),
        Err(_) => format!("file:{}", path.display()),
    }
}

/// The name of a directive token (`define`, `if`, `else`, ...).
fn word(t: &Tok) -> Option<&str> {
    match t {
        Tok::Ident(s) => Some(s),
        other => other.fixed_text().filter(|s| s.chars().all(|c| c.is_ascii_alphabetic())),
    }
}

struct Pp<'a> {
    sm: &'a mut SourceMap,
    opts: &'a FrontEndOptions,
    macros: HashMap<String, Rc<Macro>>,
    once: HashSet<String>,
    /// (key, display name) of the files being read, outermost first.
    stack: Vec<(String, String)>,
    out: Vec<PpToken>,
    diags: Vec<Diagnostic>,
    expanded_tokens: usize,
    budget_reported: bool,
}

impl<'a> Pp<'a> {
    fn new(sm: &'a mut SourceMap, opts: &'a FrontEndOptions) -> Pp<'a> {
        Pp {
            sm,
            opts,
            macros: HashMap::new(),
            once: HashSet::new(),
            stack: Vec::new(),
            out: Vec::new(),
            diags: Vec::new(),
            expanded_tokens: 0,
            budget_reported: false,
        }
    }

    /// Predefined macros, then the caller's defines.
    fn prelude(&mut self) {
        let builtin = "#define __OSL__ 1\n#define OSL_VERSION_MAJOR 1\n#define OSL_VERSION_MINOR 13\n\
                       #define OSL_VERSION_PATCH 0\n#define OSL_VERSION 11300\n#define __NIMBUS__ 1\n";
        self.run_file("<built-in>", builtin.to_string(), None, "<built-in>".into(), Span::DUMMY);
        if !self.opts.defines.is_empty() {
            let mut text = String::new();
            for (n, v) in &self.opts.defines {
                let v = v.replace(['\n', '\r'], " ");
                text.push_str(&format!("#define {n} {v}\n"));
            }
            self.run_file("<command line>", text, None, "<command line>".into(), Span::DUMMY);
        }
        // Tokens of the prelude are definitions only; nothing is emitted.
        self.out.clear();
    }

    fn run_main(&mut self, name: &str, text: String, dir: Option<PathBuf>, key: String) {
        if !self.opts.implicit_includes.is_empty() {
            let text: String =
                self.opts.implicit_includes.iter().map(|f| format!("#include \"{f}\"\n")).collect();
            self.run_file("<command line>", text, None, "<implicit includes>".into(), Span::DUMMY);
        }
        self.run_file(name, text, dir, key, Span::DUMMY);
    }

    /// Registers and reads one file. `from` is the `#include` line (dummy for
    /// the main file), used to locate errors.
    fn run_file(&mut self, name: &str, text: String, dir: Option<PathBuf>, key: String, from: Span) {
        let id = match self.sm.add(name, text) {
            Ok(id) => id,
            Err(msg) => {
                self.diags.push(Diagnostic::error(msg, from));
                return;
            }
        };
        self.stack.push((key, name.to_string()));
        self.process(id, dir);
        self.stack.pop();
    }

    fn process(&mut self, id: FileId, dir: Option<PathBuf>) {
        let (toks, eof) = {
            let f = self.sm.file(id);
            (lexer::lex(&f.text, f.base), f.base + f.text.len() as u32)
        };
        let mut conds: Vec<Cond> = Vec::new();
        let mut pending: Vec<PpToken> = Vec::new();
        let mut i = 0;
        while i < toks.len() {
            let t = &toks[i];
            let active = conds.last().is_none_or(|c| c.active);
            if t.bol && t.tok == Tok::Hash {
                let mut j = i + 1;
                while j < toks.len() && !toks[j].bol {
                    j += 1;
                }
                if !pending.is_empty() {
                    let p = std::mem::take(&mut pending);
                    let e = self.expand(p, 0);
                    self.out.extend(e);
                }
                self.directive(t, &toks[i + 1..j], &mut conds, dir.as_deref());
                i = j;
                continue;
            }
            if let Tok::Error(e) = &t.tok {
                // Inside skipped groups only an unterminated comment matters.
                if active || *e == LexError::UnterminatedComment {
                    self.lex_error(e, t.span);
                }
                // A bad literal still stands for a literal, so the parser
                // does not report a second, confusing error about it.
                let stand_in = match e {
                    LexError::BadNumber(s) if s.contains(['.', 'e', 'E']) && !s.starts_with("0x") => {
                        Some(Tok::FloatLit(0.0))
                    }
                    LexError::BadNumber(_) | LexError::IntOutOfRange(_) => Some(Tok::IntLit(0)),
                    LexError::UnterminatedString | LexError::BadEscape(_) => Some(Tok::StrLit(String::new())),
                    LexError::UnexpectedChar | LexError::UnterminatedComment => None,
                };
                if let (true, Some(tok)) = (active, stand_in) {
                    pending.push(PpToken { tok, stand_in: true, ..PpToken::from_lexed(t) });
                }
            } else if active {
                pending.push(PpToken::from_lexed(t));
            }
            i += 1;
        }
        if !pending.is_empty() {
            let e = self.expand(pending, 0);
            self.out.extend(e);
        }
        for c in conds.iter().rev() {
            self.diags.push(
                Diagnostic::error("unterminated conditional directive", c.span)
                    .with_label_text("this group has no `#endif`")
                    .with_secondary(Span::new(eof, eof), "the file ends here"),
            );
        }
    }

    fn lex_error(&mut self, e: &LexError, span: Span) {
        let slice = self.sm.snippet(span).to_string();
        let mut d = Diagnostic::error(e.message(&slice), span);
        d = match e {
            LexError::UnterminatedComment => {
                let lo = span.lo;
                Diagnostic::error(e.message(&slice), Span::new(lo, lo + 2))
                    .with_label_text("this comment is never closed")
                    .with_help("close it with `*/`")
            }
            LexError::UnterminatedString => d.with_label_text("missing closing `\"`"),
            LexError::BadNumber(_) => d.with_help(
                "float literals need a `.` or an exponent (`1.0`, `1e3`); hex integers look like `0x1F`",
            ),
            _ => d,
        };
        self.diags.push(d);
    }

    fn err(&mut self, msg: impl Into<String>, span: Span) {
        self.diags.push(Diagnostic::error(msg, span));
    }

    /// Handles the directive whose `#` is `hash` and whose other tokens are
    /// `line`.
    fn directive(&mut self, hash: &Token, line: &[Token], conds: &mut Vec<Cond>, dir: Option<&Path>) {
        let Some(first) = line.first() else { return }; // the null directive
        let full = Span::new(hash.span.lo, line.last().map_or(hash.span.hi, |t| t.span.hi));
        let active = conds.last().is_none_or(|c| c.active);
        let name = word(&first.tok).map(str::to_string);
        let rest = &line[1..];
        match name.as_deref() {
            Some("if") | Some("ifdef") | Some("ifndef") => {
                let taken = if !active {
                    false
                } else if name.as_deref() == Some("if") {
                    self.eval_if(rest, full)
                } else {
                    let def = match rest {
                        [t] if matches!(t.tok, Tok::Ident(_)) => {
                            let Tok::Ident(n) = &t.tok else { unreachable!() };
                            self.macros.contains_key(n)
                        }
                        _ => {
                            self.err(
                                format!("`#{}` needs exactly one macro name", name.as_deref().unwrap_or("")),
                                full,
                            );
                            false
                        }
                    };
                    if name.as_deref() == Some("ifdef") { def } else { !def }
                };
                conds.push(Cond {
                    active: taken,
                    parent_active: active,
                    any_taken: taken || !active,
                    seen_else: false,
                    span: full,
                });
            }
            Some("elif") => {
                let Some(c) = conds.last() else {
                    self.err("`#elif` without `#if`", full);
                    return;
                };
                if c.seen_else {
                    let s = c.span;
                    self.diags.push(
                        Diagnostic::error("`#elif` after `#else`", full)
                            .with_secondary(s, "in the group opened here"),
                    );
                    return;
                }
                let evaluate = c.parent_active && !c.any_taken;
                let taken = evaluate && self.eval_if(rest, full);
                let c = conds.last_mut().expect("checked above");
                c.active = taken;
                c.any_taken |= taken;
            }
            Some("else") => {
                let Some(c) = conds.last_mut() else {
                    self.err("`#else` without `#if`", full);
                    return;
                };
                if c.seen_else {
                    let s = c.span;
                    self.diags.push(
                        Diagnostic::error("`#else` after `#else`", full)
                            .with_secondary(s, "in the group opened here"),
                    );
                    return;
                }
                c.seen_else = true;
                c.active = c.parent_active && !c.any_taken;
                c.any_taken = true;
            }
            Some("endif") => {
                if conds.pop().is_none() {
                    self.diags.push(
                        Diagnostic::error("`#endif` without `#if`", full)
                            .with_label_text("no conditional group is open here"),
                    );
                }
            }
            _ if !active => {} // other directives in skipped groups are ignored
            Some("define") => self.define(rest, full),
            Some("undef") => match rest {
                [t] if matches!(t.tok, Tok::Ident(_)) => {
                    if let Tok::Ident(n) = &t.tok {
                        self.macros.remove(n);
                    }
                }
                _ => self.err("`#undef` needs exactly one macro name", full),
            },
            Some("include") => self.include(rest, full, dir),
            Some("pragma") => {
                if rest.len() == 1
                    && word(&rest[0].tok) == Some("once")
                    && let Some((key, _)) = self.stack.last()
                {
                    let key = key.clone();
                    self.once.insert(key);
                }
            }
            Some("error") | Some("warning") => {
                let text = match (rest.first(), rest.last()) {
                    (Some(a), Some(b)) => self.sm.snippet(Span::new(a.span.lo, b.span.hi)).to_string(),
                    _ => String::new(),
                };
                let is_error = name.as_deref() == Some("error");
                let msg = if is_error { format!("#error {text}") } else { format!("#warning {text}") };
                let d = if is_error { Diagnostic::error(msg, full) } else { Diagnostic::warning(msg, full) };
                self.diags.push(d);
            }
            Some("line") => {}
            // A `# 12 "file"` line marker from another preprocessor's output.
            None if matches!(first.tok, Tok::IntLit(_)) => {}
            _ => {
                let shown = self.sm.snippet(first.span).to_string();
                self.diags.push(
                    Diagnostic::error(format!("unknown preprocessor directive `#{shown}`"), Span::new(hash.span.lo, first.span.hi))
                        .with_help("known directives: #include #define #undef #if #ifdef #ifndef #elif #else #endif #pragma #error #warning #line"),
                );
            }
        }
    }

    fn define(&mut self, rest: &[Token], full: Span) {
        let Some(nt) = rest.first() else {
            self.err("`#define` needs a macro name", full);
            return;
        };
        let Tok::Ident(name) = &nt.tok else {
            self.diags.push(Diagnostic::error(
                format!("macro name must be an identifier, found {}", nt.tok.describe()),
                nt.span,
            ));
            return;
        };
        if name == "defined" || name == "__FILE__" || name == "__LINE__" {
            self.err(format!("`{name}` cannot be defined as a macro"), nt.span);
            return;
        }
        let mut body_start = 1;
        let params = if rest.get(1).is_some_and(|t| t.tok == Tok::LParen && !t.space_before) {
            let mut params = Vec::new();
            let mut k = 2;
            let mut expect_name = true;
            loop {
                let Some(t) = rest.get(k) else {
                    self.err(format!("missing `)` in the parameter list of macro `{name}`"), full);
                    return;
                };
                match (&t.tok, expect_name) {
                    (Tok::RParen, _) if !expect_name || params.is_empty() => {
                        k += 1;
                        break;
                    }
                    (Tok::Ident(p), true) => {
                        if params.contains(p) {
                            self.err(format!("duplicate macro parameter `{p}`"), t.span);
                            return;
                        }
                        params.push(p.clone());
                        expect_name = false;
                    }
                    (Tok::Comma, false) => expect_name = true,
                    (Tok::Dot, _) => {
                        self.err("variadic macros are not supported", t.span);
                        return;
                    }
                    _ => {
                        self.diags.push(Diagnostic::error(
                            format!(
                                "expected a parameter name, `,` or `)` in macro `{name}`, found {}",
                                t.tok.describe()
                            ),
                            t.span,
                        ));
                        return;
                    }
                }
                k += 1;
            }
            body_start = k;
            Some(params)
        } else {
            None
        };
        let body: Vec<PpToken> = rest[body_start..].iter().map(PpToken::from_lexed).collect();
        if let Some(e) = body
            .iter()
            .find_map(|t| if let Tok::Error(e) = &t.tok { Some((e.clone(), t.span)) } else { None })
        {
            self.lex_error(&e.0, e.1);
            return;
        }
        if body.first().is_some_and(|t| t.tok == Tok::HashHash)
            || body.last().is_some_and(|t| t.tok == Tok::HashHash)
        {
            self.err("`##` cannot be at either end of a macro body", full);
            return;
        }
        if let Some(ps) = &params {
            for (k, t) in body.iter().enumerate() {
                if t.tok == Tok::Hash {
                    let ok = matches!(body.get(k + 1).map(|t| &t.tok), Some(Tok::Ident(n)) if ps.contains(n));
                    if !ok {
                        self.err("`#` must be followed by a macro parameter", t.span);
                        return;
                    }
                }
            }
        }
        let m = Macro { params, body, def_span: nt.span };
        if let Some(old) = self.macros.get(name) {
            let same = old.params == m.params
                && old.body.len() == m.body.len()
                && old.body.iter().zip(&m.body).all(|(a, b)| a.tok == b.tok);
            if !same {
                self.diags.push(
                    Diagnostic::warning(format!("macro `{name}` redefined"), nt.span)
                        .with_secondary(old.def_span, "previous definition"),
                );
            }
        }
        self.macros.insert(name.clone(), Rc::new(m));
    }

    fn include(&mut self, rest: &[Token], full: Span, dir: Option<&Path>) {
        // `#include "x"`, `#include <x>`, or a macro that expands to "x".
        let (name, angled) = match rest {
            [t] if matches!(t.tok, Tok::StrLit(_)) => {
                let Tok::StrLit(s) = &t.tok else { unreachable!() };
                (s.clone(), false)
            }
            [lt, .., gt] if lt.tok == Tok::Lt && gt.tok == Tok::Gt && rest.len() > 2 => {
                (self.sm.snippet(Span::new(lt.span.hi, gt.span.lo)).to_string(), true)
            }
            _ => {
                let toks: Vec<PpToken> = rest.iter().map(PpToken::from_lexed).collect();
                let e = self.expand(toks, 0);
                match e.as_slice() {
                    [t] if matches!(t.tok, Tok::StrLit(_)) => {
                        let Tok::StrLit(s) = &t.tok else { unreachable!() };
                        (s.clone(), false)
                    }
                    _ => {
                        self.diags.push(
                            Diagnostic::error("`#include` expects \"FILENAME\" or <FILENAME>", full)
                                .with_help("write e.g. `#include \"stdosl.h\"`"),
                        );
                        return;
                    }
                }
            }
        };
        if self.stack.len() >= MAX_INCLUDE_DEPTH {
            self.diags.push(
                Diagnostic::error(
                    format!("`#include` nested too deeply (more than {MAX_INCLUDE_DEPTH} levels)"),
                    full,
                )
                .with_note("an include cycle without `#pragma once` or include guards?"),
            );
            return;
        }
        // Resolve.
        let mut found: Option<(PathBuf, String)> = None;
        let p = Path::new(&name);
        if !name.is_empty() {
            let mut candidates: Vec<PathBuf> = Vec::new();
            if p.is_absolute() {
                candidates.push(p.to_path_buf());
            } else {
                // Virtual and predefined files have no folder of their own.
                if let (false, Some(d)) = (angled, dir) {
                    candidates.push(d.join(p));
                }
                candidates.extend(self.opts.include_paths.iter().map(|d| d.join(p)));
            }
            for c in candidates {
                if c.is_file() {
                    let key = key_of_path(&c);
                    found = Some((c, key));
                    break;
                }
            }
        }
        let (display, key, text, sub_dir) = match found {
            Some((path, key)) => {
                if self.once.contains(&key) {
                    return;
                }
                let display = path.to_string_lossy().into_owned();
                match read_source(&path) {
                    Ok(text) => (display, key, text, path.parent().map(Path::to_path_buf)),
                    Err(msg) => {
                        self.err(msg, full);
                        return;
                    }
                }
            }
            None => match self.opts.virtual_files.iter().find(|(n, _)| *n == name) {
                Some((n, text)) => {
                    let key = format!("virtual:{n}");
                    if self.once.contains(&key) {
                        return;
                    }
                    (n.clone(), key, text.clone(), None)
                }
                None => {
                    let mut d = Diagnostic::error(format!("cannot find include file `{name}`"), full)
                        .with_label_text("not found");
                    let mut searched: Vec<String> = Vec::new();
                    if let (false, Some(d)) = (angled, dir) {
                        let s = d.to_string_lossy().into_owned();
                        searched.push(if s.is_empty() { ".".into() } else { s });
                    }

                    searched.extend(self.opts.include_paths.iter().map(|p| p.to_string_lossy().into_owned()));
                    d = if searched.is_empty() {
                        d.with_note("no include folders were searched (the including file is not on disk)")
                    } else {
                        d.with_note(format!("searched: {}", searched.join(", ")))
                    };
                    if searched.len() < 2 {
                        d = d.with_help("add the folder that holds it to the include paths (`-I DIR`)");
                    }
                    self.diags.push(d);
                    return;
                }
            },
        };
        if let Some(pos) = self.stack.iter().position(|(k, _)| *k == key) {
            let chain: Vec<&str> = self.stack[pos..].iter().map(|(_, n)| n.as_str()).collect();
            self.diags.push(
                Diagnostic::error(format!("`#include` cycle: {} -> {display}", chain.join(" -> ")), full)
                    .with_help("guard the header with `#pragma once`"),
            );
            return;
        }
        self.run_file(&display, text, sub_dir, key, full);
    }

    // ------------------------------------------------------------ expansion

    /// Macro-expands `input` (a run of text tokens) fully.
    fn expand(&mut self, input: Vec<PpToken>, depth: usize) -> Vec<PpToken> {
        let mut out = Vec::with_capacity(input.len());
        let mut inp = input;
        inp.reverse();
        while let Some(t) = inp.pop() {
            let Tok::Ident(name) = &t.tok else {
                out.push(t);
                continue;
            };
            if t.hidden(name) {
                out.push(t);
                continue;
            }
            if name == "__LINE__" || name == "__FILE__" {
                let (file, line) = match self.sm.location(t.site.lo) {
                    Some((f, l, _)) => (self.sm.file(f).name.clone(), l),
                    None => (String::new(), 0),
                };
                let tok = if name == "__LINE__" { Tok::IntLit(line as i32) } else { Tok::StrLit(file) };
                out.push(PpToken { tok, ..t });
                continue;
            }
            let Some(m) = self.macros.get(name).cloned() else {
                out.push(t);
                continue;
            };
            let name = name.clone();
            let (args, site) = match &m.params {
                None => (Vec::new(), t.site),
                Some(params) => {
                    if inp.last().is_none_or(|n| n.tok != Tok::LParen) {
                        out.push(t);
                        continue;
                    }
                    inp.pop();
                    let mut args: Vec<Vec<PpToken>> = vec![Vec::new()];
                    let mut level = 1usize;
                    let close = loop {
                        let Some(a) = inp.pop() else { break None };
                        match a.tok {
                            Tok::LParen => level += 1,
                            Tok::RParen => {
                                level -= 1;
                                if level == 0 {
                                    break Some(a);
                                }
                            }
                            Tok::Comma if level == 1 => {
                                args.push(Vec::new());
                                continue;
                            }
                            _ => {}
                        }
                        args.last_mut().expect("never empty").push(a);
                    };
                    let Some(close) = close else {
                        self.diags.push(
                            Diagnostic::error(
                                format!("unterminated argument list invoking macro `{name}`"),
                                t.span,
                            )
                            .with_label_text("this invocation has no closing `)`"),
                        );
                        return out;
                    };
                    let site = if close.site.lo >= t.site.hi
                        && self.sm.file_of(close.site.lo) == self.sm.file_of(t.site.lo)
                    {
                        Span::new(t.site.lo, close.site.hi)
                    } else {
                        t.site
                    };
                    if params.is_empty() && args.len() == 1 && args[0].is_empty() {
                        args.clear();
                    }
                    if args.len() != params.len() {
                        let plural = |n: usize| if n == 1 { "argument" } else { "arguments" };
                        self.diags.push(
                            Diagnostic::error(
                                format!(
                                    "macro `{name}` takes {} {}, but {} {} given",
                                    params.len(),
                                    plural(params.len()),
                                    args.len(),
                                    if args.len() == 1 { "was" } else { "were" }
                                ),
                                site,
                            )
                            .with_secondary(m.def_span, "macro defined here"),
                        );
                        continue;
                    }
                    (args, site)
                }
            };
            if depth >= MAX_MACRO_DEPTH {
                self.err(
                    format!("macro invocations nested too deeply (more than {MAX_MACRO_DEPTH}) in arguments"),
                    site,
                );
                return out;
            }
            let mut hide: Vec<Rc<str>> = t.hide.as_deref().cloned().unwrap_or_default();
            hide.push(Rc::from(name.as_str()));
            let hide = Rc::new(hide);
            let mut body = self.substitute(&m, args, depth);
            self.expanded_tokens += body.len();
            if self.expanded_tokens > MAX_EXPANDED_TOKENS {
                if !self.budget_reported {
                    self.budget_reported = true;
                    self.err(
                        format!("macro expansion produces too many tokens (more than {MAX_EXPANDED_TOKENS})"),
                        site,
                    );
                }
                return out;
            }
            for (k, b) in body.iter_mut().enumerate() {
                b.site = site;
                b.bol = false;
                if k == 0 {
                    b.space_before = t.space_before;
                }
                // Body tokens (no hide set yet) share the invocation's set;
                // argument tokens get the union.
                b.hide = match b.hide.take() {
                    None => Some(Rc::clone(&hide)),
                    Some(own) => {
                        let mut h: Vec<Rc<str>> = (*own).clone();
                        for n in hide.iter() {
                            if !h.contains(n) {
                                h.push(Rc::clone(n));
                            }
                        }
                        Some(Rc::new(h))
                    }
                };
            }
            inp.extend(body.into_iter().rev());
        }
        out
    }

    /// The body of `m` with parameters replaced (`#`, `##` applied).
    fn substitute(&mut self, m: &Macro, args: Vec<Vec<PpToken>>, depth: usize) -> Vec<PpToken> {
        let params: &[String] = m.params.as_deref().unwrap_or(&[]);
        let param_index = |t: &Tok| match t {
            Tok::Ident(n) => params.iter().position(|p| p == n),
            _ => None,
        };
        let mut expanded: Vec<Option<Vec<PpToken>>> = vec![None; args.len()];
        let mut out: Vec<PpToken> = Vec::new();
        // Whether the previous piece was an empty argument (a placemarker).
        let mut last_empty = false;
        let mut paste_next = false;
        let body = &m.body;
        let mut k = 0;
        while k < body.len() {
            let t = &body[k];
            let piece: Vec<PpToken> = if t.tok == Tok::HashHash {
                paste_next = true;
                k += 1;
                continue;
            } else if t.tok == Tok::Hash && m.params.is_some() {
                // `#param` (validated at definition).
                let p = param_index(&body[k + 1].tok).unwrap_or(0);
                let text = self.stringify(&args[p]);
                let span = Span::new(t.span.lo, body[k + 1].span.hi);
                k += 1;
                vec![PpToken {
                    tok: Tok::StrLit(text),
                    span,
                    site: span,
                    bol: false,
                    space_before: t.space_before,
                    pasted: true,
                    stand_in: false,
                    hide: None,
                }]
            } else if let Some(p) = param_index(&t.tok) {
                let raw = paste_next || body.get(k + 1).is_some_and(|n| n.tok == Tok::HashHash);
                let mut v = if raw {
                    args[p].clone()
                } else {
                    if expanded[p].is_none() {
                        expanded[p] = Some(self.expand(args[p].clone(), depth + 1));
                    }
                    expanded[p].clone().unwrap_or_default()
                };
                if let Some(f) = v.first_mut() {
                    f.space_before = t.space_before;
                }
                v
            } else {
                vec![t.clone()]
            };
            k += 1;
            if paste_next {
                paste_next = false;
                if !last_empty && !piece.is_empty() && !out.is_empty() {
                    let lhs = out.pop().expect("checked non-empty");
                    let mut rest = piece.into_iter();
                    let rhs = rest.next().expect("checked non-empty");
                    out.extend(self.paste(lhs, rhs));
                    out.extend(rest);
                    last_empty = false;
                    continue;
                }
            }
            last_empty = piece.is_empty();
            out.extend(piece);
        }
        out
    }

    fn spelling(&self, t: &PpToken) -> String {
        if !t.pasted {
            let s = self.sm.snippet(t.span);
            if !s.is_empty() {
                return s.to_string();
            }
        }
        t.tok.spelling()
    }

    fn stringify(&self, arg: &[PpToken]) -> String {
        let mut s = String::new();
        for (i, t) in arg.iter().enumerate() {
            if i > 0 && t.space_before {
                s.push(' ');
            }
            s.push_str(&self.spelling(t));
        }
        s
    }

    fn paste(&mut self, lhs: PpToken, rhs: PpToken) -> Vec<PpToken> {
        let (a, b) = (self.spelling(&lhs), self.spelling(&rhs));
        let text = format!("{a}{b}");
        let toks = lexer::lex(&text, 0);
        match toks.as_slice() {
            [one] if !matches!(one.tok, Tok::Error(_)) && one.span.hi as usize == text.len() => {
                vec![PpToken { tok: one.tok.clone(), pasted: true, ..lhs }]
            }
            _ => {
                self.diags.push(Diagnostic::error(
                    format!("pasting `{a}` and `{b}` does not give a valid token"),
                    lhs.span,
                ));
                vec![lhs, rhs]
            }
        }
    }

    // ------------------------------------------------------------ #if

    fn eval_if(&mut self, rest: &[Token], full: Span) -> bool {
        if rest.is_empty() {
            self.err("`#if` with no expression", full);
            return false;
        }
        let mut toks: Vec<PpToken> = Vec::new();
        let mut i = 0;
        while i < rest.len() {
            let t = &rest[i];
            if t.tok == Tok::Ident("defined".into()) {
                let name = match (rest.get(i + 1), rest.get(i + 2), rest.get(i + 3)) {
                    (Some(a), _, _) if matches!(a.tok, Tok::Ident(_)) => {
                        i += 2;
                        Some(a)
                    }
                    (Some(l), Some(a), Some(r))
                        if l.tok == Tok::LParen && matches!(a.tok, Tok::Ident(_)) && r.tok == Tok::RParen =>
                    {
                        i += 4;
                        Some(a)
                    }
                    _ => None,
                };
                let Some(n) = name else {
                    self.err("`defined` must be followed by a macro name", t.span);
                    return false;
                };
                let Tok::Ident(n_str) = &n.tok else { return false };
                let v = self.macros.contains_key(n_str) as i32;
                toks.push(PpToken { tok: Tok::IntLit(v), ..PpToken::from_lexed(t) });
                continue;
            }
            if let Tok::Error(e) = &t.tok {
                self.lex_error(e, t.span);
                return false;
            }
            toks.push(PpToken::from_lexed(t));
            i += 1;
        }
        let toks = self.expand(toks, 0);
        let mut ev = IfEval { toks: &toks, i: 0, depth: 0 };
        let r = ev.ternary(true).and_then(|v| match toks.get(ev.i) {
            None => Ok(v),
            Some(t) => Err((format!("unexpected {} in `#if` expression", t.tok.describe()), t.span)),
        });
        match r {
            Ok(v) => v != 0,
            Err((msg, span)) => {
                let span = if span.is_dummy() { full } else { span };
                self.err(msg, span);
                false
            }
        }
    }
}

/// Evaluator of `#if` integer constant expressions (after `defined` and
/// macro expansion). `live == false` parses without evaluating (the
/// unevaluated side of `&&`, `||`, `?:`), so `0 && 1/0` is fine as in C.
struct IfEval<'t> {
    toks: &'t [PpToken],
    i: usize,
    depth: usize,
}

type EvalResult = Result<i64, (String, Span)>;

impl IfEval<'_> {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.i).map(|t| &t.tok)
    }

    fn here(&self) -> Span {
        self.toks.get(self.i).or(self.toks.last()).map_or(Span::DUMMY, |t| t.span)
    }

    fn ternary(&mut self, live: bool) -> EvalResult {
        self.depth += 1;
        if self.depth > MAX_IF_DEPTH {
            return Err(("`#if` expression nested too deeply".into(), self.here()));
        }
        let r = self.ternary_inner(live);
        self.depth -= 1;
        r
    }

    fn ternary_inner(&mut self, live: bool) -> EvalResult {
        let c = self.binary(0, live)?;
        if self.peek() == Some(&Tok::Question) {
            self.i += 1;
            let a = self.ternary(live && c != 0)?;
            if self.peek() != Some(&Tok::Colon) {
                return Err(("expected `:` in `#if` expression".into(), self.here()));
            }
            self.i += 1;
            let b = self.ternary(live && c == 0)?;
            return Ok(if c != 0 { a } else { b });
        }
        Ok(c)
    }

    fn prec(t: &Tok) -> Option<u8> {
        Some(match t {
            Tok::OrOr => 1,
            Tok::AndAnd => 2,
            Tok::Pipe => 3,
            Tok::Caret => 4,
            Tok::Amp => 5,
            Tok::EqEq | Tok::NotEq => 6,
            Tok::Lt | Tok::Le | Tok::Gt | Tok::Ge => 7,
            Tok::Shl | Tok::Shr => 8,
            Tok::Plus | Tok::Minus => 9,
            Tok::Star | Tok::Slash | Tok::Percent => 10,
            _ => return None,
        })
    }

    /// Precedence climbing over the binary operators above `min`.
    fn binary(&mut self, min: u8, live: bool) -> EvalResult {
        let mut lhs = self.unary(live)?;
        while let Some(op) = self.peek().cloned() {
            let Some(p) = Self::prec(&op) else { break };
            if p <= min {
                break;
            }
            let op_span = self.here();
            self.i += 1;
            let rhs_live = match op {
                Tok::AndAnd => live && lhs != 0,
                Tok::OrOr => live && lhs == 0,
                _ => live,
            };
            let rhs = self.binary(p, rhs_live)?;
            lhs = match op {
                Tok::OrOr => ((lhs != 0) || (rhs != 0)) as i64,
                Tok::AndAnd => ((lhs != 0) && (rhs != 0)) as i64,
                Tok::Pipe => lhs | rhs,
                Tok::Caret => lhs ^ rhs,
                Tok::Amp => lhs & rhs,
                Tok::EqEq => (lhs == rhs) as i64,
                Tok::NotEq => (lhs != rhs) as i64,
                Tok::Lt => (lhs < rhs) as i64,
                Tok::Le => (lhs <= rhs) as i64,
                Tok::Gt => (lhs > rhs) as i64,
                Tok::Ge => (lhs >= rhs) as i64,
                Tok::Shl => lhs.wrapping_shl((rhs & 63) as u32),
                Tok::Shr => lhs.wrapping_shr((rhs & 63) as u32),
                Tok::Plus => lhs.wrapping_add(rhs),
                Tok::Minus => lhs.wrapping_sub(rhs),
                Tok::Star => lhs.wrapping_mul(rhs),
                Tok::Slash | Tok::Percent => {
                    if rhs == 0 {
                        if live {
                            return Err(("division by zero in `#if` expression".into(), op_span));
                        }
                        0
                    } else if op == Tok::Slash {
                        lhs.wrapping_div(rhs)
                    } else {
                        lhs.wrapping_rem(rhs)
                    }
                }
                _ => unreachable!("prec() covers exactly these"),
            };
        }
        Ok(lhs)
    }

    fn unary(&mut self, live: bool) -> EvalResult {
        self.depth += 1;
        if self.depth > MAX_IF_DEPTH {
            return Err(("`#if` expression nested too deeply".into(), self.here()));
        }
        let span = self.here();
        let r = match self.peek().cloned() {
            None => Err(("expected a value in `#if` expression, found end of line".into(), span)),
            Some(Tok::Minus) => {
                self.i += 1;
                self.unary(live).map(i64::wrapping_neg)
            }
            Some(Tok::Plus) => {
                self.i += 1;
                self.unary(live)
            }
            Some(Tok::Not) => {
                self.i += 1;
                self.unary(live).map(|v| (v == 0) as i64)
            }
            Some(Tok::Tilde) => {
                self.i += 1;
                self.unary(live).map(|v| !v)
            }
            Some(Tok::LParen) => {
                self.i += 1;
                let v = self.ternary(live)?;
                if self.peek() != Some(&Tok::RParen) {
                    return Err(("expected `)` in `#if` expression".into(), self.here()));
                }
                self.i += 1;
                Ok(v)
            }
            Some(Tok::IntLit(v)) => {
                self.i += 1;
                Ok(v as i64)
            }
            Some(Tok::FloatLit(_)) => Err(("floating-point literal in `#if` expression".into(), span)),
            Some(t) if word(&t).is_some() => {
                // An identifier that is not a macro (or a keyword) is 0, as in C.
                self.i += 1;
                Ok(0)
            }
            Some(t) => Err((format!("unexpected {} in `#if` expression", t.describe()), span)),
        };
        self.depth -= 1;
        r
    }
}
