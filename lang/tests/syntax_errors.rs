//! Golden tests of syntax and preprocessor diagnostics.
//!
//! Each `tests/errors/syntax/<case>.osl` is parsed (with its folder as the
//! only include folder) and the FULL rendered diagnostic text, without
//! colour, must equal `<case>.stderr`. Paths are relative to the crate
//! (`tests/errors/syntax/...`), so the goldens are the same on any machine.
//! `NIMBUS_BLESS=1 cargo test -p nimbus-lang --test syntax_errors` rewrites
//! the goldens; review the diff before committing.

use std::path::Path;

use nimbus_lang::span::SourceMap;
use nimbus_lang::{FrontEndOptions, parse_file, report};

const DIR: &str = "tests/errors/syntax";

#[test]
fn syntax_error_goldens() {
    // Integration tests run with the crate root as working directory.
    let dir = Path::new(DIR);
    let bless = std::env::var_os("NIMBUS_BLESS").is_some_and(|v| v == "1");
    let mut cases: Vec<_> = std::fs::read_dir(dir)
        .expect("tests/errors/syntax exists")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "osl"))
        .collect();
    cases.sort();
    assert!(cases.len() >= 10, "at least 10 error cases, found {}", cases.len());
    let mut failures = Vec::new();
    for path in &cases {
        let mut sm = SourceMap::new();
        let opts = FrontEndOptions::default();
        let (tu, diags) = parse_file(&mut sm, path, &opts);
        assert!(tu.is_none(), "{}: must not parse", path.display());
        assert!(diags.iter().any(|d| d.is_error()), "{}: must report an error", path.display());
        let text = report::render(&diags, &sm, false);
        let golden = path.with_extension("stderr");
        if bless {
            std::fs::write(&golden, &text).expect("write golden");
            continue;
        }
        match std::fs::read_to_string(&golden) {
            Ok(expected) if expected == text => {}
            Ok(expected) => failures.push(format!(
                "{}: rendered diagnostics differ from {}\n--- expected\n{expected}\n--- actual\n{text}",
                path.display(),
                golden.display()
            )),
            Err(_) => {
                failures.push(format!("{}: missing golden {}\n{text}", path.display(), golden.display()))
            }
        }
    }
    assert!(failures.is_empty(), "{}\n(run with NIMBUS_BLESS=1 to accept)", failures.join("\n"));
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
