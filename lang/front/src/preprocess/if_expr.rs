//! `#if` expressions: C integer constant expressions (64-bit, wrapping)
//! over the tokens of an `#if`/`#elif` line after `defined` and macro
//! expansion. Imports only the lexer's tokens and the preprocessor's
//! [`PpToken`](super::token::PpToken).

use super::token::{PpToken, word};
use crate::lexer::Tok;
use crate::span::Span;

/// Deepest nesting of parentheses in an `#if` expression.
const MAX_IF_DEPTH: usize = 256;

/// Evaluator of `#if` integer constant expressions (after `defined` and
/// macro expansion). `live == false` parses without evaluating (the
/// unevaluated side of `&&`, `||`, `?:`), so `0 && 1/0` is fine as in C.
struct IfEval<'t> {
    toks: &'t [PpToken],
    i: usize,
    depth: usize,
}

/// Why an `#if` expression has no value, and where.
pub(super) struct EvalError {
    pub message: String,
    pub span: Span,
}

type EvalResult = Result<i64, EvalError>;

fn fail(message: impl Into<String>, span: Span) -> EvalResult {
    Err(EvalError { message: message.into(), span })
}

/// Evaluates the tokens of an `#if` line (after `defined` and macro
/// expansion) as one C integer constant expression.
pub(super) fn evaluate(toks: &[PpToken]) -> EvalResult {
    let mut ev = IfEval { toks, i: 0, depth: 0 };
    let v = ev.ternary(true)?;
    match toks.get(ev.i) {
        None => Ok(v),
        Some(t) => fail(format!("unexpected {} in `#if` expression", t.tok.describe()), t.span),
    }
}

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
            return fail("`#if` expression nested too deeply", self.here());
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
                return fail("expected `:` in `#if` expression", self.here());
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
                            return fail("division by zero in `#if` expression", op_span);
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
            return fail("`#if` expression nested too deeply", self.here());
        }
        let span = self.here();
        let r = match self.peek().cloned() {
            None => fail("expected a value in `#if` expression, found end of line", span),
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
                    return fail("expected `)` in `#if` expression", self.here());
                }
                self.i += 1;
                Ok(v)
            }
            Some(Tok::IntLit(v)) => {
                self.i += 1;
                Ok(v as i64)
            }
            Some(Tok::FloatLit(_)) => fail("floating-point literal in `#if` expression", span),
            Some(t) if word(&t).is_some() => {
                // An identifier that is not a macro (or a keyword) is 0, as in C.
                self.i += 1;
                Ok(0)
            }
            Some(t) => fail(format!("unexpected {} in `#if` expression", t.describe()), span),
        };
        self.depth -= 1;
        r
    }
}
