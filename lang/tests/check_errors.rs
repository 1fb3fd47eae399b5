//! Golden tests of the checker's diagnostics: each
//! `tests/errors/check/<case>.osl` must parse, fail to check, and render
//! exactly `<case>.stderr`. `NIMBUS_BLESS=1 cargo test` rewrites the
//! goldens (review the diff before committing).

use std::path::Path;

use nimbus_lang::check::check;
use nimbus_lang::parser::{FrontEndOptions, parse_str};
use nimbus_lang::report;
use nimbus_lang::span::SourceMap;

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
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("tests/errors/check");
    let bless = std::env::var_os("NIMBUS_BLESS").is_some();
    let mut cases: Vec<_> = std::fs::read_dir(&dir)
        .expect("tests/errors/check exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("osl"))
        .collect();
    cases.sort();
    let mut failures = Vec::new();
    let mut messages = std::collections::BTreeSet::new();
    for case in &cases {
        let name = case.file_name().unwrap().to_str().unwrap();
        let rel = format!("tests/errors/check/{name}");
        let text = std::fs::read_to_string(case).unwrap();
        let got = render_case(&rel, &text);
        messages.insert(got.lines().next().unwrap_or_default().to_string());
        let golden = case.with_extension("stderr");
        if bless {
            std::fs::write(&golden, &got).unwrap();
            continue;
        }
        let want = std::fs::read_to_string(&golden)
            .unwrap_or_else(|_| panic!("missing golden {}", golden.display()));
        if got != want {
            failures.push(format!("--- {rel}\nexpected:\n{want}\ngot:\n{got}"));
        }
    }
    assert!(cases.len() >= 18, "only {} cases", cases.len());
    assert_eq!(messages.len(), cases.len(), "two cases report the same first error");
    assert!(failures.is_empty(), "{} golden mismatches:\n{}", failures.len(), failures.join("\n"));
}
