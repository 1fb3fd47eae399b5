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
//!
//! Here: the options, the file and directive handling (includes,
//! definitions, conditionals). Submodules: `token` ([`PpToken`]),
//! `if_expr` (`#if` expressions) and `expand` (macro expansion).

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use crate::diagnostics::Diagnostic;
use crate::lexer::{self, LexError, Tok, Token};
use crate::span::{FileId, SourceMap, Span};

mod token;
mod if_expr;
mod expand;

pub use token::PpToken;
use token::word;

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
        match if_expr::evaluate(&toks) {
            Ok(v) => v != 0,
            Err(e) => {
                let span = if e.span.is_dummy() { full } else { e.span };
                self.err(e.message, span);
                false
            }
        }
    }
}
