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
//!
//! Limits: brackets nest at most [`MAX_NESTING`] deep and one path of an
//! expression holds at most [`MAX_CHAIN`] operators (likewise nested control
//! statements), so the recursive passes after the parser (checker, drop of
//! the tree) cannot overflow the stack; real shaders are far below both.
//!
//! The shader kinds (`shader volume surface ...`) are names, not keywords,
//! as in OSL: a shader and a function share one production and the leading
//! name decides ([`shader_or_function`]).

use std::path::Path;

use lalrpop_util::{ErrorRecovery, ParseError};

use crate::ast;
use crate::diagnostics::Diagnostic;
use crate::lexer::Tok;
pub use crate::preprocess::FrontEndOptions;
use crate::preprocess::{self, PpToken};
use crate::span::{SourceMap, Span};

#[allow(clippy::all, clippy::pedantic, unused_parens, unused_imports, dead_code)]
mod grammar {
    include!(concat!(env!("OUT_DIR"), "/grammar.rs"));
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

/// An error found by a grammar action (a message and where).
#[derive(Clone, Debug, PartialEq)]
pub struct ParseErr(pub String, pub Span);

type Recovered = Vec<ErrorRecovery<Pos, Tok, ParseErr>>;

fn action_error(errors: &mut Recovered, msg: String, span: Span) {
    errors.push(ErrorRecovery {
        error: ParseError::User { error: ParseErr(msg, span) },
        dropped_tokens: Vec::new(),
    });
}

/// Builds a shader if the leading name is a shader kind, else a function.
/// Function parameters take no defaults or metadata; function metadata
/// (`[[ ]]` after the name or the parameter list) is kept on the
/// declaration (the checker reads `int builtin = 1` off prototypes and
/// otherwise ignores it, as OSL does for user functions). A shader needs a
/// body; a function without one is a prototype.
#[allow(clippy::too_many_arguments)]
pub fn shader_or_function(
    errors: &mut Recovered,
    ty: ast::TypeSpec,
    name: ast::Ident,
    m1: Option<Vec<ast::Metadata>>,
    params: Vec<ast::ShaderParam>,
    m2: Option<Vec<ast::Metadata>>,
    body: Option<ast::Block>,
    span: Span,
) -> ast::Item {
    use ast::ShaderKind as K;
    let kind = match &ty.name {
        ast::TypeName::Struct(n) => match n.as_str() {
            "shader" => Some(K::Shader),
            "volume" => Some(K::Volume),
            "surface" => Some(K::Surface),
            "displacement" => Some(K::Displacement),
            "light" => Some(K::Light),
            _ => None,
        },
        _ => None,
    };
    let mut metadata = m1.unwrap_or_default();
    metadata.extend(m2.unwrap_or_default());
    if let Some(kind) = kind {
        let body = body.unwrap_or_else(|| {
            let msg = format!("shader `{}` needs a body", name.name);
            action_error(errors, msg, name.span);
            ast::Block { stmts: Vec::new(), span: Span { lo: span.hi, hi: span.hi } }
        });
        return ast::Item::Shader(ast::ShaderDecl {
            kind,
            kind_span: ty.span,
            name,
            metadata,
            params,
            body,
            span,
        });
    }
    ast::Item::Function(function_decl(errors, ty, name, params, metadata, body, span))
}

/// A function definition or prototype inside a shader or function body.
pub fn nested_function(
    errors: &mut Recovered,
    ty: ast::TypeSpec,
    name: ast::Ident,
    params: Vec<ast::ShaderParam>,
    metadata: Option<Vec<ast::Metadata>>,
    body: Option<ast::Block>,
    span: Span,
) -> ast::Stmt {
    if let ast::TypeName::Struct(n) = &ty.name
        && matches!(n.as_str(), "shader" | "volume" | "surface" | "displacement" | "light")
    {
        action_error(errors, format!("a shader cannot be declared inside a body (`{n}`)"), ty.span);
    }
    let f = function_decl(errors, ty, name, params, metadata.unwrap_or_default(), body, span);
    ast::Stmt { kind: ast::StmtKind::Function(std::rc::Rc::new(f)), span }
}

fn function_decl(
    errors: &mut Recovered,
    ty: ast::TypeSpec,
    name: ast::Ident,
    params: Vec<ast::ShaderParam>,
    metadata: Vec<ast::Metadata>,
    body: Option<ast::Block>,
    span: Span,
) -> ast::FunctionDecl {
    let mut fparams = Vec::with_capacity(params.len());
    for p in params {
        if let Some(d) = &p.default {
            let msg = format!("function parameter `{}` cannot have a default value", p.name.name);
            action_error(errors, msg, d.span);
        }
        if let Some(m) = p.metadata.first() {
            let msg = format!("function parameter `{}` cannot have metadata", p.name.name);
            action_error(errors, msg, m.span);
        }
        fparams.push(ast::FunctionParam {
            is_output: p.is_output,
            ty: p.ty,
            name: p.name,
            array: p.array,
            span: p.span,
        });
    }
    ast::FunctionDecl { ret: ty, name, params: fparams, body, metadata, span }
}

pub fn for_stmt(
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
    let pp_failed = diags.iter().any(|d| d.is_error());
    let mut syntax = Vec::new();
    let tu = parse_tokens(sm, &toks, &mut syntax);
    // After a preprocessing error (an unterminated comment or macro call
    // swallowed the rest), "found end of file" only repeats it.
    diags.extend(syntax.into_iter().filter(|d| !(pp_failed && d.message.ends_with("found end of file"))));
    let ok = !diags.iter().any(|d| d.is_error());
    (if ok { tu } else { None }, std::mem::take(diags))
}

/// Parses a preprocessed token stream, appending syntax errors to `diags`.
pub fn parse_tokens(
    sm: &SourceMap,
    toks: &[PpToken],
    diags: &mut Vec<Diagnostic>,
) -> Option<ast::TranslationUnit> {
    if let Some(d) = check_nesting(toks) {
        diags.push(d);
        return None;
    }
    let triples = toks.iter().enumerate().map(|(i, t)| {
        let site_file = sm.file_of(t.site.lo).map_or(u32::MAX, |f| f.0);
        let l = Pos { idx: i as u32, pos: t.span.lo, site: t.site.lo, site_file };
        let r = Pos { idx: i as u32 + 1, pos: t.span.hi, site: t.site.hi, site_file };
        Ok::<_, ParseErr>((l, t.tok.clone(), r))
    });
    let mut recovered: Vec<ErrorRecovery<Pos, Tok, ParseErr>> = Vec::new();
    let result = grammar::TranslationUnitParser::new().parse(&mut recovered, triples);
    let mut errors: Vec<ParseError<Pos, Tok, ParseErr>> = recovered.into_iter().map(|e| e.error).collect();
    let tu = match result {
        Ok(tu) => Some(tu),
        Err(e) => {
            errors.push(e);
            None
        }
    };
    for (k, e) in errors.iter().enumerate() {
        // After an earlier error, a stray `}` at the top level is almost
        // always the end of the body that recovery already left: skip it.
        let cascade = k > 0
            && matches!(e, ParseError::UnrecognizedToken { token: (_, Tok::RBrace, _), expected }
                if is_item_level(expected));
        // A stand-in for a malformed literal was reported by the lexer.
        let at_stand_in = matches!(e, ParseError::UnrecognizedToken { token: (l, _, _), .. }
            if toks.get(l.idx as usize).is_some_and(|t| t.stand_in));
        if at_stand_in {
            continue;
        }
        if !cascade {
            diags.push(syntax_error(e, toks));
        }
    }
    tu
}

/// Deepest nesting of brackets the parser accepts.
pub const MAX_NESTING: usize = 256;
/// Most operators on one path of an expression, and most nested
/// control statements in one block.
pub const MAX_CHAIN: usize = 1024;

/// Rejects inputs whose syntax tree would be deep enough to overflow the
/// stack of the recursive passes after the parser (the parser itself uses
/// an explicit stack). Real shaders are far below these limits.
fn check_nesting(toks: &[PpToken]) -> Option<Diagnostic> {
    // Per open bracket: (operator count, control-statement count) at entry.
    let mut frames: Vec<(usize, usize)> = vec![(0, 0)];
    let (mut ops, mut ctl) = (0usize, 0usize);
    for t in toks {
        match t.tok {
            Tok::LParen | Tok::LBracket | Tok::LBrace | Tok::MetaOpen => {
                if frames.len() > MAX_NESTING {
                    return Some(
                        Diagnostic::error(
                            format!("brackets nested too deeply (more than {MAX_NESTING} levels)"),
                            t.span,
                        )
                        .with_label_text("too deep here"),
                    );
                }
                if t.tok != Tok::LBrace {
                    ops += 1;
                }
                frames.push((ops, ctl));
                if t.tok == Tok::LBrace {
                    ctl = 0;
                }
            }
            Tok::RParen | Tok::RBracket | Tok::RBrace => {
                if frames.len() > 1
                    && let Some((o, c)) = frames.pop()
                {
                    ops = o;
                    ctl = c;
                }
            }
            Tok::Comma | Tok::Semi => ops = frames.last().map_or(0, |f| f.0),
            Tok::If | Tok::Else | Tok::While | Tok::For | Tok::Do => ctl += 1,
            Tok::Ident(_) | Tok::IntLit(_) | Tok::FloatLit(_) | Tok::StrLit(_) | Tok::Colon => {}
            _ => ops += 1,
        }
        if ops > MAX_CHAIN || ctl > MAX_CHAIN {
            return Some(
                Diagnostic::error(
                    format!("statement too complex (more than {MAX_CHAIN} nested operators or statements)"),
                    t.span,
                )
                .with_help("split it into several statements"),
            );
        }
    }
    None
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
            let prev_tok = prev.map(|p| &p.tok);
            let only_paren = expected_contains(expected, "(")
                && expected.iter().all(|e| matches!(e.trim_matches('"'), "(" | "[["));
            if only_paren {
                if matches!(prev_tok, Some(Tok::If | Tok::While | Tok::For)) {
                    d = d.with_help("the condition goes in parentheses, e.g. `if (x > 0)`");
                } else if *tok == Tok::Assign || *tok == Tok::Semi || *tok == Tok::Comma {
                    d = d.with_help(
                        "a file holds only shaders, functions and structs; declare variables inside a body",
                    );
                }
            }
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
        ParseError::User { error } => Diagnostic::error(error.0.clone(), error.1),
    }
}

/// The expected set of the top level (a new item).
fn is_item_level(expected: &[String]) -> bool {
    expected_contains(expected, "struct")
        && expected_contains(expected, "void")
        && !["IntLit", "output", ")", "}"].iter().any(|t| expected_contains(expected, t))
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
    let mut groups: Vec<String> = Vec::new();
    let mut used: Vec<&str> = Vec::new();
    if has("if") && has("Ident") {
        groups.push("a statement".into());
        used.extend(STMT_START);
        used.extend(EXPR_START);
        used.extend(TYPES);
    }
    if is_item_level(expected) {
        groups.push("a shader, function or struct".into());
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
