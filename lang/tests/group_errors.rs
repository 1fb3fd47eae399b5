//! Golden tests of shader-group diagnostics: each
//! `tests/group_data/errors/<case>.group` is parsed and linked against the
//! test shaders, and the rendered diagnostics must equal `<case>.stderr`
//! exactly. `NIMBUS_BLESS=1 cargo test` rewrites the goldens (review the
//! diff before committing).

use std::path::Path;

use nimbus_lang::group::{self, LibraryResolver, LinkOptions};
use nimbus_lang::report;
use nimbus_lang::span::SourceMap;

#[path = "group_data/shaders.rs"]
mod shaders;

/// Parses and links one case; returns the rendered diagnostics and
/// whether linking succeeded.
fn render_case(rel: &str, text: &str) -> (String, bool) {
    let mut sm = SourceMap::new();
    let file = sm.add(rel, text).unwrap();
    let (g, mut diags) = group::parse(&sm, file);
    let mut ok = false;
    if let Some(g) = g {
        let mut r = LibraryResolver::new(&mut sm, ".");
        r.library = shaders::SHADERS;
        match group::link(&g, &LinkOptions::default(), &mut |req| r.resolve(req)) {
            Ok(l) => {
                ok = true;
                diags.extend(l.warnings);
            }
            Err(d) => diags.extend(d),
        }
    }
    (report::render(&diags, &sm, false), ok)
}

#[test]
fn group_error_goldens() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("tests/group_data/errors");
    let bless = std::env::var_os("NIMBUS_BLESS").is_some();
    let mut cases: Vec<_> = std::fs::read_dir(&dir)
        .expect("tests/group_data/errors exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("group"))
        .collect();
    cases.sort();
    let mut failures = Vec::new();
    let mut firsts = std::collections::BTreeSet::new();
    for case in &cases {
        let name = case.file_name().unwrap().to_str().unwrap();
        let rel = format!("tests/group_data/errors/{name}");
        let text = std::fs::read_to_string(case).unwrap();
        let (got, ok) = render_case(&rel, &text);
        // Only the warning case links; every other case is an error.
        let warning_case = name.starts_with("connected_and_valued");
        assert_eq!(ok, warning_case, "{rel}: link result\n{got}");
        assert!(!got.is_empty(), "{rel}: no diagnostic");
        let first = got.lines().next().unwrap_or_default().to_string();
        assert!(first.starts_with(if warning_case { "warning:" } else { "error:" }), "{rel}: {first}");
        firsts.insert(first);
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
    assert!(cases.len() >= 17, "only {} cases", cases.len());
    assert_eq!(firsts.len(), cases.len(), "two cases report the same first diagnostic");
    assert!(failures.is_empty(), "{} golden mismatches:\n{}", failures.len(), failures.join("\n"));
}
