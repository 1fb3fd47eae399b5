//! Macro expansion: Prosser's hide-set algorithm over [`PpToken`]s, with
//! argument pre-expansion, `#` (stringify) and `##` (paste), bounded by
//! [`MAX_MACRO_DEPTH`] and [`MAX_EXPANDED_TOKENS`]. Methods of the
//! preprocessor state ([`Pp`]) of the parent module, which calls them and
//! imports nothing from here.

use std::rc::Rc;

use super::token::PpToken;
use super::{MAX_EXPANDED_TOKENS, MAX_MACRO_DEPTH, Macro, Pp};
use crate::diagnostics::Diagnostic;
use crate::lexer::{self, Tok};
use crate::span::Span;

impl Pp<'_> {
    /// Macro-expands `input` (a run of text tokens) fully.
    pub(super) fn expand(&mut self, input: Vec<PpToken>, depth: usize) -> Vec<PpToken> {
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
}
