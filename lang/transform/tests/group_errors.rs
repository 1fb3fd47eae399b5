//! Golden tests of shader-group diagnostics: each
//! `tests/group_data/errors/<case>.group` is parsed and linked against the
//! test shaders, and the rendered diagnostics must equal `<case>.stderr`
//! exactly. `NIMBUS_BLESS=1 cargo test` rewrites the goldens (review the
//! diff before committing).

use crate::support::golden;

use nimbus_lang_front::report;
use nimbus_lang_front::span::SourceMap;
use nimbus_lang_transform::group::{self, LibraryResolver, LinkOptions};

use crate::support::shaders;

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
    let cases = golden::check_dir("tests/group_data/errors", "group", 17, |rel, text| {
        let (got, ok) = render_case(rel, text);
        // Only the warning case links; every other case is an error.
        let warning_case = rel.contains("/connected_and_valued");
        assert_eq!(ok, warning_case, "{rel}: link result\n{got}");
        let first = got.lines().next().unwrap_or_else(|| panic!("{rel}: no diagnostic"));
        assert!(first.starts_with(if warning_case { "warning:" } else { "error:" }), "{rel}: {first}");
        got
    });
    golden::assert_distinct_first_lines(&cases);
}
