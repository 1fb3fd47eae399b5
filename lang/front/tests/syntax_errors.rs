//! Golden tests of syntax and preprocessor diagnostics.
//!
//! Each `tests/errors/syntax/<case>.osl` is parsed (with its folder as the
//! only include folder) and the FULL rendered diagnostic text, without
//! colour, must equal `<case>.stderr`. Paths are relative to the crate
//! (`tests/errors/syntax/...`), so the goldens are the same on any machine.
//! `NIMBUS_BLESS=1 cargo test -p nimbus-lang --test syntax_errors` rewrites
//! the goldens; review the diff before committing.

use crate::support::golden;

use std::path::Path;

use nimbus_lang_front::span::SourceMap;
use nimbus_lang_front::{FrontEndOptions, parse_file, report};

const DIR: &str = "tests/errors/syntax";

#[test]
fn syntax_error_goldens() {
    // Integration tests run with the crate root as working directory, so
    // `rel` is also the path to parse from (includes resolve beside it).
    golden::check_dir(DIR, "osl", 10, |rel, _| {
        let mut sm = SourceMap::new();
        let (tu, diags) = parse_file(&mut sm, Path::new(rel), &FrontEndOptions::default());
        assert!(tu.is_none(), "{rel}: must not parse");
        assert!(diags.iter().any(|d| d.is_error()), "{rel}: must report an error");
        report::render(&diags, &sm, false)
    });
}

#[test]
fn colour_output_differs_only_by_escapes() {
    let mut sm = SourceMap::new();
    let (_, diags) =
        parse_file(&mut sm, &Path::new(DIR).join("missing_semicolon.osl"), &FrontEndOptions::default());
    let plain = report::render(&diags, &sm, false);
    let colour = report::render(&diags, &sm, true);
    assert!(colour.contains('\u{1b}'));
    // Strip ANSI escapes (ESC [ ... m).
    let mut stripped = String::new();
    let mut chars = colour.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for d in chars.by_ref() {
                if d == 'm' {
                    break;
                }
            }
        } else {
            stripped.push(c);
        }
    }
    assert_eq!(stripped, plain);
}
