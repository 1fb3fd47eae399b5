//! The front end never panics: random bytes and random token sequences
//! (including preprocessor directives and macro definitions) go through
//! preprocessing and parsing, and the result is `Ok` or a diagnostic.
//! 5,000 cases each (10,000 in all) in the normal test run.

use nimbus_lang_front::span::SourceMap;
use nimbus_lang_front::{FrontEndOptions, parse_str, report};
use proptest::prelude::*;

/// Tokens of the language plus preprocessor pieces and a few broken ones.
const VOCAB: &[&str] = &[
    "shader",
    "volume",
    "surface",
    "displacement",
    "light",
    "float",
    "int",
    "color",
    "point",
    "vector",
    "normal",
    "matrix",
    "string",
    "void",
    "closure",
    "struct",
    "output",
    "if",
    "else",
    "for",
    "while",
    "do",
    "break",
    "continue",
    "return",
    "x",
    "y",
    "Ci",
    "P",
    "foo",
    "S",
    "0",
    "1",
    "2.5",
    "1e3",
    "0x1F",
    "1e",
    "\"str\"",
    "\"unterminated",
    "(",
    ")",
    "{",
    "}",
    "[",
    "]",
    "[[",
    "]]",
    ";",
    ",",
    ".",
    "?",
    ":",
    "+",
    "-",
    "*",
    "/",
    "%",
    "++",
    "--",
    "=",
    "+=",
    "-=",
    "*=",
    "/=",
    "==",
    "!=",
    "<",
    "<=",
    ">",
    ">=",
    "&&",
    "||",
    "!",
    "~",
    "&",
    "|",
    "^",
    "<<",
    ">>",
    "<<=",
    "#",
    "##",
    "\n",
    "\n#define A B\n",
    "\n#define F(x) x F(x)\n",
    "\n#define G(a,b) a ## b #a\n",
    "\n#if 1\n",
    "\n#if defined(A) && 1/0\n",
    "\n#ifdef A\n",
    "\n#elif A\n",
    "\n#else\n",
    "\n#endif\n",
    "\n#undef A\n",
    "\n#include \"v.h\"\n",
    "\n#include \"self.h\"\n",
    "\n#include \"missing.h\"\n",
    "\n#pragma once\n",
    "\n#error boom\n",
    "\n#bogus\n",
    "/*",
    "*/",
    "//",
    "A",
    "F",
    "G",
    "defined",
    "@",
    "\\",
];

fn run(src: &str) {
    let mut sm = SourceMap::new();
    let opts = FrontEndOptions {
        virtual_files: vec![
            ("v.h".into(), "#define A 1\nfloat f(float x) { return x; }\n".into()),
            ("self.h".into(), "#include \"self.h\"\n".into()),
        ],
        ..Default::default()
    };
    let (tu, diags) = parse_str(&mut sm, "fuzz.osl", src, &opts);
    // Ok, or Err with at least one error that renders.
    if tu.is_none() {
        assert!(diags.iter().any(|d| d.is_error()), "no unit but no error for {src:?}");
    }
    let _ = report::render(&diags, &sm, false);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        run(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_tokens_never_panic(toks in proptest::collection::vec(proptest::sample::select(VOCAB), 0..60)) {
        run(&toks.join(" "));
    }
}

#[test]
fn valid_programs_with_random_noise_never_panic() {
    // Every prefix of a real shader (cut mid-token too) must be handled.
    let src = "#include \"v.h\"\n#define SQ(x) ((x)*(x))\nstruct S { float a; };\n\
               shader s(float d = 1 [[ string help = \"h\" ]], output color c = 0) {\n\
               for (int i = 0; i < 3; ++i) { c += SQ(d) * f(i); if (i) break; else continue; }\n\
               S v; v.a = d > 0 ? 1 : 2; /* done */ }\n";
    for cut in 0..=src.len() {
        if src.is_char_boundary(cut) {
            run(&src[..cut]);
        }
    }
}
