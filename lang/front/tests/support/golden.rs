//! Golden files for the lang tests: text a test renders must equal a file
//! checked in under `tests/`, byte for byte. `NIMBUS_BLESS=1 cargo test`
//! writes the rendered text instead (review the diff before committing).
//!
//! Two forms: [`assert_golden`] for one rendered text and its file, and
//! [`check_dir`] for a folder of cases (`<case>.<ext>` rendered and compared
//! with `<case>.stderr`), which reports every mismatch at once.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The crate root: goldens and cases are named relative to it, so the
/// rendered text does not depend on where the checkout is.
fn crate_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn blessing() -> bool {
    std::env::var_os("NIMBUS_BLESS").is_some()
}

/// Compares `got` with the golden file at `path` (or writes it when
/// blessing). A difference or a missing file is an `Err` showing both texts.
fn compare(path: &Path, got: &str) -> Result<(), String> {
    if blessing() {
        return std::fs::write(path, got).map_err(|e| format!("{}: {e}", path.display()));
    }
    match std::fs::read_to_string(path) {
        Ok(want) if want == got => Ok(()),
        Ok(want) => Err(format!("{} differs:\n--- expected\n{want}\n--- got\n{got}", path.display())),
        Err(e) => {
            Err(format!("{}: {e} (run with NIMBUS_BLESS=1 to create it)\n--- got\n{got}", path.display()))
        }
    }
}

/// Asserts that `got` equals the golden file `rel` (relative to the crate).
pub fn assert_golden(rel: &str, got: &str) {
    if let Err(e) = compare(&crate_root().join(rel), got) {
        panic!("{e}");
    }
}

/// One case of a golden folder.
pub struct Case {
    /// The case file's name, e.g. `missing_semicolon.osl`.
    pub name: String,
    /// Its path relative to the crate, e.g. `tests/errors/syntax/missing_semicolon.osl`.
    pub rel: String,
    /// What `render` made of it.
    pub rendered: String,
}

/// Renders every `<case>.<ext>` in the folder `dir` (relative to the crate),
/// in name order, with `render(rel, text)`, and compares each rendering with
/// `<case>.stderr` beside it. Asserts at least `min_cases` cases (a glob
/// that matches nothing must not pass) and no mismatch; returns the cases
/// for the caller's own checks.
pub fn check_dir(
    dir: &str,
    ext: &str,
    min_cases: usize,
    mut render: impl FnMut(&str, &str) -> String,
) -> Vec<Case> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(crate_root().join(dir))
        .unwrap_or_else(|e| panic!("{dir}: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    paths.sort();
    assert!(paths.len() >= min_cases, "{dir}: only {} cases, expected at least {min_cases}", paths.len());
    let mut failures = Vec::new();
    let mut cases = Vec::new();
    for path in &paths {
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        let rel = format!("{dir}/{name}");
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{rel}: {e}"));
        let rendered = render(&rel, &text);
        if let Err(e) = compare(&path.with_extension("stderr"), &rendered) {
            failures.push(format!("--- {rel}\n{e}"));
        }
        cases.push(Case { name, rel, rendered });
    }
    assert!(
        failures.is_empty(),
        "{} golden mismatches (run with NIMBUS_BLESS=1 to accept):\n{}",
        failures.len(),
        failures.join("\n")
    );
    cases
}

/// Asserts that no two cases report the same first line: each case must
/// exercise a diagnostic of its own.
pub fn assert_distinct_first_lines(cases: &[Case]) {
    let mut seen = std::collections::BTreeMap::new();
    for c in cases {
        let first = c.rendered.lines().next().unwrap_or_default();
        if let Some(other) = seen.insert(first, &c.rel) {
            panic!("{} and {other} report the same first line: {first}", c.rel);
        }
    }
}
