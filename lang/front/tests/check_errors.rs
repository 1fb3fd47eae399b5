//! Golden tests of the checker's diagnostics: each
//! `tests/errors/check/<case>.osl` must parse, fail to check, and render
//! exactly `<case>.stderr`. `NIMBUS_BLESS=1 cargo test` rewrites the
//! goldens (review the diff before committing).

use crate::support::golden;

use nimbus_lang_front::check::check;
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::report;
use nimbus_lang_front::span::SourceMap;

/// Renders the check diagnostics of one case; the file is named by its
/// path relative to the crate, so goldens do not depend on the checkout.
fn render_case(rel: &str, text: &str) -> String {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_str(&mut sm, rel, text, &FrontEndOptions::default());
    let unit = unit.unwrap_or_else(|| panic!("{rel} must parse:\n{}", report::render(&diags, &sm, false)));
    let (module, diags) = check(&unit);
    assert!(module.is_none(), "{rel}: expected an error");
    assert!(diags.iter().any(|d| d.is_error()), "{rel}: no error reported");
    report::render(&diags, &sm, false)
}

#[test]
fn check_error_goldens() {
    let cases = golden::check_dir("tests/errors/check", "osl", 18, render_case);
    golden::assert_distinct_first_lines(&cases);
}
