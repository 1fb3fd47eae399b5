//! The lexer: OSL source text to tokens (logos).
//!
//! [`lex`] turns the text of one file into [`Token`]s with *global* spans
//! (the file's base position is added, see [`crate::span`]). Whitespace and
//! comments are dropped, but each token records whether it is the first on
//! its line ([`Token::bol`], which the preprocessor needs to find
//! directives) and whether whitespace preceded it ([`Token::space_before`],
//! which distinguishes `#define F(x)` from `#define F (x)`).
//!
//! Decisions:
//! - Numbers are lexed as C "preprocessing numbers" (`1.5e-3f`, `0x1F`,
//!   also malformed ones like `1e` or `12abc`) and then validated, so a bad
//!   literal is one located error rather than a confusing token split.
//!   Integer literals are decimal (as in OSL, a leading `0` is not octal) or
//!   hexadecimal; hexadecimal literals up to `0xFFFFFFFF` wrap to `int` as in
//!   C. Float literals need a `.` or an exponent; an `f`/`F` suffix is
//!   accepted on them (as OSL does).
//! - `[[` is one token (metadata open); `]]` is lexed as two `]`, so that
//!   `a[b[0]]` still indexes twice. The grammar closes metadata with two `]`.
//! - A lexical error never stops lexing: the bad text becomes a
//!   [`Tok::Error`] token (or, for literals, a best-effort literal plus an
//!   error), so later phases can report it only where it matters (the
//!   preprocessor ignores errors inside skipped `#if` groups, as C does).
//! - A backslash-newline is a line continuation (whitespace, not a newline).
//! - As in OSL, the shader kinds (`shader volume surface displacement
//!   light`) are not keywords but identifiers; the grammar recognizes them
//!   before a shader's name, so `float light = 1;` stays valid.
//! - As in C, a preprocessing number swallows `e+`/`e-`, so `0xE+1` is one
//!   (invalid) literal; write `0xE + 1`.

use std::fmt;

use logos::Logos;

use crate::span::Span;

/// A lexical error kind, carried by [`Tok::Error`].
#[derive(Clone, Debug, PartialEq, Default)]
pub enum LexError {
    /// A character that starts no token.
    #[default]
    UnexpectedChar,
    /// A malformed number such as `1e` or `0x` or `12abc`.
    BadNumber(String),
    /// An integer literal that does not fit in 32 bits.
    IntOutOfRange(String),
    /// A `"` without a closing `"` on the same line.
    UnterminatedString,
    /// An unknown escape sequence in a string, e.g. `\q`.
    BadEscape(String),
    /// A `/*` without a closing `*/`.
    UnterminatedComment,
}

impl LexError {
    /// The diagnostic message for this error (`slice` is the offending text).
    pub fn message(&self, slice: &str) -> String {
        match self {
            LexError::UnexpectedChar => {
                let c = slice.chars().next().unwrap_or('?');
                format!("unexpected character `{}`", c.escape_debug())
            }
            LexError::BadNumber(s) => format!("invalid numeric literal `{s}`"),
            LexError::IntOutOfRange(s) => format!("integer literal `{s}` does not fit in 32 bits"),
            LexError::UnterminatedString => "unterminated string literal".to_string(),
            LexError::BadEscape(s) => format!("unknown escape sequence `{s}` in string literal"),
            LexError::UnterminatedComment => "unterminated block comment".to_string(),
        }
    }
}

/// A token. The variants marked "trivia" are consumed by [`lex`] and never
/// reach the preprocessor or parser.
#[derive(Logos, Clone, Debug, PartialEq)]
#[logos(error = LexError)]
pub enum Tok {
    // ---- trivia (never returned by `lex`)
    #[regex(r"[ \t\r\x0b\x0c]+")]
    #[regex(r"\\\r?\n")]
    Space,
    #[token("\n")]
    Newline,
    #[regex(r"//[^\n]*", allow_greedy = true)]
    LineComment,
    #[token("/*", block_comment)]
    BlockComment,

    // ---- keywords
    #[token("break")]
    Break,
    #[token("closure")]
    Closure,
    #[token("color")]
    Color,
    #[token("continue")]
    Continue,
    #[token("do")]
    Do,
    #[token("else")]
    Else,
    #[token("float")]
    Float,
    #[token("for")]
    For,
    #[token("if")]
    If,
    #[token("int")]
    Int,
    #[token("matrix")]
    Matrix,
    #[token("normal")]
    Normal,
    #[token("output")]
    Output,
    #[token("point")]
    Point,
    #[token("return")]
    Return,
    #[token("string")]
    String,
    #[token("struct")]
    Struct,
    #[token("vector")]
    Vector,
    #[token("void")]
    Void,
    #[token("while")]
    While,

    // ---- names and literals
    #[regex(r"[A-Za-z_][A-Za-z0-9_]*", |lex| lex.slice().to_string())]
    Ident(String),
    /// Produced from [`Tok::Number`] by [`lex`].
    IntLit(i32),
    /// Produced from [`Tok::Number`] by [`lex`].
    FloatLit(f32),
    /// A preprocessing number, validated by [`lex`] into `IntLit`/`FloatLit`.
    #[regex(r"\.?[0-9]([0-9A-Za-z_.]|[eEpP][+-])*", |lex| lex.slice().to_string())]
    Number(String),
    /// A string literal, escapes already decoded.
    #[regex(r#""([^"\\\n]|\\[^\n])*""#, string_literal)]
    StrLit(String),
    #[regex(r#""([^"\\\n]|\\[^\n])*"#, unterminated_string)]
    UnterminatedStr,

    // ---- punctuation
    #[token("(")]
    LParen,
    #[token(")")]
    RParen,
    #[token("{")]
    LBrace,
    #[token("}")]
    RBrace,
    #[token("[")]
    LBracket,
    #[token("]")]
    RBracket,
    #[token("[[")]
    MetaOpen,
    #[token(";")]
    Semi,
    #[token(",")]
    Comma,
    #[token(".")]
    Dot,
    #[token("?")]
    Question,
    #[token(":")]
    Colon,
    #[token("#")]
    Hash,
    #[token("##")]
    HashHash,

    // ---- operators
    #[token("+")]
    Plus,
    #[token("-")]
    Minus,
    #[token("*")]
    Star,
    #[token("/")]
    Slash,
    #[token("%")]
    Percent,
    #[token("++")]
    PlusPlus,
    #[token("--")]
    MinusMinus,
    #[token("=")]
    Assign,
    #[token("+=")]
    PlusAssign,
    #[token("-=")]
    MinusAssign,
    #[token("*=")]
    StarAssign,
    #[token("/=")]
    SlashAssign,
    #[token("%=")]
    PercentAssign,
    #[token("&=")]
    AmpAssign,
    #[token("|=")]
    PipeAssign,
    #[token("^=")]
    CaretAssign,
    #[token("<<=")]
    ShlAssign,
    #[token(">>=")]
    ShrAssign,
    #[token("==")]
    EqEq,
    #[token("!=")]
    NotEq,
    #[token("<")]
    Lt,
    #[token("<=")]
    Le,
    #[token(">")]
    Gt,
    #[token(">=")]
    Ge,
    #[token("&&")]
    AndAnd,
    #[token("||")]
    OrOr,
    #[token("!")]
    Not,
    #[token("~")]
    Tilde,
    #[token("&")]
    Amp,
    #[token("|")]
    Pipe,
    #[token("^")]
    Caret,
    #[token("<<")]
    Shl,
    #[token(">>")]
    Shr,

    /// Text that is not a valid token (never produced by logos directly).
    Error(LexError),
}

fn block_comment(lex: &mut logos::Lexer<Tok>) -> Result<(), LexError> {
    match lex.remainder().find("*/") {
        Some(i) => {
            lex.bump(i + 2);
            Ok(())
        }
        None => {
            let n = lex.remainder().len();
            lex.bump(n);
            Err(LexError::UnterminatedComment)
        }
    }
}

fn unterminated_string(_: &mut logos::Lexer<Tok>) -> Result<(), LexError> {
    Err(LexError::UnterminatedString)
}

fn string_literal(lex: &mut logos::Lexer<Tok>) -> Result<String, LexError> {
    let s = lex.slice();
    unescape(&s[1..s.len() - 1])
}

/// Decodes C escapes (`\n \t \r \a \b \f \v \\ \" \' \? \0..\377 \xHH`).
fn unescape(s: &str) -> Result<String, LexError> {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        let Some(e) = chars.next() else { return Err(LexError::BadEscape("\\".into())) };
        let decoded = match e {
            'n' => '\n',
            't' => '\t',
            'r' => '\r',
            'a' => '\x07',
            'b' => '\x08',
            'f' => '\x0c',
            'v' => '\x0b',
            '\\' => '\\',
            '"' => '"',
            '\'' => '\'',
            '?' => '?',
            '0'..='7' => {
                let mut v = e.to_digit(8).unwrap_or(0);
                for _ in 0..2 {
                    match chars.peek().and_then(|c| c.to_digit(8)) {
                        Some(d) => {
                            v = v * 8 + d;
                            chars.next();
                        }
                        None => break,
                    }
                }
                char::from_u32(v).unwrap_or('\u{fffd}')
            }
            'x' => {
                let mut v = 0u32;
                let mut n = 0;
                while let Some(d) = chars.peek().and_then(|c| c.to_digit(16)) {
                    v = (v * 16 + d) & 0xFF;
                    chars.next();
                    n += 1;
                }
                if n == 0 {
                    return Err(LexError::BadEscape("\\x".into()));
                }
                char::from_u32(v).unwrap_or('\u{fffd}')
            }
            other => return Err(LexError::BadEscape(format!("\\{other}"))),
        };
        out.push(decoded);
    }
    Ok(out)
}

/// Validates a preprocessing number: an int or float literal, or an error.
pub fn parse_number(s: &str) -> Result<Tok, LexError> {
    let bad = || LexError::BadNumber(s.to_string());
    if let Some(hex) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        if hex.is_empty() || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad());
        }
        let v = u64::from_str_radix(hex, 16).ok();
        return match v {
            Some(v) if v <= u32::MAX as u64 => Ok(Tok::IntLit(v as u32 as i32)),
            _ => Err(LexError::IntOutOfRange(s.to_string())),
        };
    }
    if s.bytes().all(|b| b.is_ascii_digit()) {
        return match s.parse::<i32>() {
            Ok(v) => Ok(Tok::IntLit(v)),
            Err(_) => Err(LexError::IntOutOfRange(s.to_string())),
        };
    }
    // Float: digits [. digits] [e[+-]digits] [f], with a '.' or an exponent.
    let body = s.strip_suffix(['f', 'F']).unwrap_or(s);
    let b = body.as_bytes();
    let mut i = 0;
    let mut mantissa_digits = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
        mantissa_digits += 1;
    }
    let mut has_dot = false;
    if i < b.len() && b[i] == b'.' {
        has_dot = true;
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
            mantissa_digits += 1;
        }
    }
    let mut has_exp = false;
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        has_exp = true;
        i += 1;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            i += 1;
        }
        let start = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if i == start {
            return Err(bad());
        }
    }
    if i != b.len() || mantissa_digits == 0 || !(has_dot || has_exp) {
        return Err(bad());
    }
    body.parse::<f32>().map(Tok::FloatLit).map_err(|_| bad())
}

/// One token of a file, with its global span.
#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    pub tok: Tok,
    pub span: Span,
    /// First token on its line (only whitespace or comments before it).
    pub bol: bool,
    /// Whitespace or a comment immediately precedes it.
    pub space_before: bool,
}

/// Lexes the text of one file whose first byte has global position `base`.
/// Never fails: bad text becomes [`Tok::Error`] tokens.
pub fn lex(text: &str, base: u32) -> Vec<Token> {
    let mut out = Vec::new();
    let mut lexer = Tok::lexer(text);
    let mut bol = true;
    let mut space = false;
    while let Some(res) = lexer.next() {
        let r = lexer.span();
        let span = Span::new(base + r.start as u32, base + r.end as u32);
        let tok = match res {
            Ok(Tok::Space) => {
                space = true;
                continue;
            }
            Ok(Tok::Newline) => {
                bol = true;
                space = true;
                continue;
            }
            Ok(Tok::LineComment) => {
                space = true;
                continue;
            }
            Ok(Tok::BlockComment) => {
                if lexer.slice().contains('\n') {
                    bol = true;
                }
                space = true;
                continue;
            }
            Ok(Tok::Number(s)) => parse_number(&s).unwrap_or_else(Tok::Error),
            Ok(t) => t,
            Err(e) => Tok::Error(e),
        };
        out.push(Token { tok, span, bol, space_before: space });
        bol = false;
        space = false;
    }
    out
}

impl Tok {
    /// The canonical spelling of a token (for punctuation and keywords the
    /// token itself; for literals their value written back as source).
    pub fn spelling(&self) -> String {
        match self {
            Tok::Ident(s) | Tok::Number(s) => s.clone(),
            Tok::IntLit(v) => v.to_string(),
            Tok::FloatLit(v) => {
                let s = format!("{v:?}");
                if s.contains(['.', 'e', 'E']) || !s.bytes().all(|b| b.is_ascii_digit() || b == b'-') {
                    s
                } else {
                    format!("{s}.0")
                }
            }
            Tok::StrLit(s) => format!("{s:?}"),
            other => other.fixed_text().unwrap_or("").to_string(),
        }
    }

    /// The text of a keyword or punctuation token.
    pub fn fixed_text(&self) -> Option<&'static str> {
        Some(match self {
            Tok::Break => "break",
            Tok::Closure => "closure",
            Tok::Color => "color",
            Tok::Continue => "continue",
            Tok::Do => "do",
            Tok::Else => "else",
            Tok::Float => "float",
            Tok::For => "for",
            Tok::If => "if",
            Tok::Int => "int",
            Tok::Matrix => "matrix",
            Tok::Normal => "normal",
            Tok::Output => "output",
            Tok::Point => "point",
            Tok::Return => "return",
            Tok::String => "string",
            Tok::Struct => "struct",
            Tok::Vector => "vector",
            Tok::Void => "void",
            Tok::While => "while",
            Tok::LParen => "(",
            Tok::RParen => ")",
            Tok::LBrace => "{",
            Tok::RBrace => "}",
            Tok::LBracket => "[",
            Tok::RBracket => "]",
            Tok::MetaOpen => "[[",
            Tok::Semi => ";",
            Tok::Comma => ",",
            Tok::Dot => ".",
            Tok::Question => "?",
            Tok::Colon => ":",
            Tok::Hash => "#",
            Tok::HashHash => "##",
            Tok::Plus => "+",
            Tok::Minus => "-",
            Tok::Star => "*",
            Tok::Slash => "/",
            Tok::Percent => "%",
            Tok::PlusPlus => "++",
            Tok::MinusMinus => "--",
            Tok::Assign => "=",
            Tok::PlusAssign => "+=",
            Tok::MinusAssign => "-=",
            Tok::StarAssign => "*=",
            Tok::SlashAssign => "/=",
            Tok::PercentAssign => "%=",
            Tok::AmpAssign => "&=",
            Tok::PipeAssign => "|=",
            Tok::CaretAssign => "^=",
            Tok::ShlAssign => "<<=",
            Tok::ShrAssign => ">>=",
            Tok::EqEq => "==",
            Tok::NotEq => "!=",
            Tok::Lt => "<",
            Tok::Le => "<=",
            Tok::Gt => ">",
            Tok::Ge => ">=",
            Tok::AndAnd => "&&",
            Tok::OrOr => "||",
            Tok::Not => "!",
            Tok::Tilde => "~",
            Tok::Amp => "&",
            Tok::Pipe => "|",
            Tok::Caret => "^",
            Tok::Shl => "<<",
            Tok::Shr => ">>",
            _ => return None,
        })
    }

    /// A readable description for diagnostics: "`;`", "identifier `x`".
    pub fn describe(&self) -> String {
        match self {
            Tok::Ident(s) => format!("identifier `{s}`"),
            Tok::IntLit(v) => format!("integer literal `{v}`"),
            Tok::FloatLit(_) => format!("float literal `{}`", self.spelling()),
            Tok::StrLit(_) => "string literal".to_string(),
            Tok::Error(_) => "invalid token".to_string(),
            other => match other.fixed_text() {
                Some(t) if t.chars().all(|c| c.is_ascii_alphabetic()) => format!("keyword `{t}`"),
                Some(t) => format!("`{t}`"),
                None => "token".to_string(),
            },
        }
    }
}

impl fmt::Display for Tok {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.spelling())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> Vec<Tok> {
        lex(s, 1).into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn numbers() {
        assert_eq!(
            toks("12 0x1F 0xFFFFFFFF 010"),
            vec![Tok::IntLit(12), Tok::IntLit(31), Tok::IntLit(-1), Tok::IntLit(10)]
        );
        assert_eq!(
            toks("1.5 .5 1. 1e3 2.5e-2f 1E+2F"),
            vec![
                Tok::FloatLit(1.5),
                Tok::FloatLit(0.5),
                Tok::FloatLit(1.0),
                Tok::FloatLit(1000.0),
                Tok::FloatLit(0.025),
                Tok::FloatLit(100.0)
            ]
        );
        assert_eq!(toks("1e"), vec![Tok::Error(LexError::BadNumber("1e".into()))]);
        assert_eq!(toks("12abc"), vec![Tok::Error(LexError::BadNumber("12abc".into()))]);
        assert_eq!(toks("1f"), vec![Tok::Error(LexError::BadNumber("1f".into()))]);
        assert_eq!(toks("2147483648"), vec![Tok::Error(LexError::IntOutOfRange("2147483648".into()))]);
    }

    #[test]
    fn strings_and_comments() {
        assert_eq!(toks(r#""a\tb\"\x41\101" // c"#), vec![Tok::StrLit("a\tb\"AA".into())]);
        assert_eq!(toks("\"abc\nx"), vec![Tok::Error(LexError::UnterminatedString), Tok::Ident("x".into())]);
        assert_eq!(
            toks("a /* b */ c /* d"),
            vec![Tok::Ident("a".into()), Tok::Ident("c".into()), Tok::Error(LexError::UnterminatedComment)]
        );
        assert_eq!(toks(r#""\q""#), vec![Tok::Error(LexError::BadEscape("\\q".into()))]);
    }

    #[test]
    fn metadata_brackets_and_flags() {
        assert_eq!(
            toks("a[b[0]] [[ ]]"),
            vec![
                Tok::Ident("a".into()),
                Tok::LBracket,
                Tok::Ident("b".into()),
                Tok::LBracket,
                Tok::IntLit(0),
                Tok::RBracket,
                Tok::RBracket,
                Tok::MetaOpen,
                Tok::RBracket,
                Tok::RBracket
            ]
        );
        let t = lex("#define F(x)\n  y /*\n*/ z \\\n w", 10);
        let flags: Vec<(bool, bool)> = t.iter().map(|t| (t.bol, t.space_before)).collect();
        assert_eq!(
            flags,
            vec![
                (true, false),
                (false, false),
                (false, true),
                (false, false),
                (false, false),
                (false, false),
                (true, true),
                (true, true),
                (false, true)
            ]
        );
        assert_eq!(t[0].span, Span::new(10, 11));
    }
}
