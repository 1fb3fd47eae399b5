//! The runtime's layout shows its data flow (issue 21): `lib.rs` declares
//! the top-level modules in stage order, and each imports only the ones
//! declared before it, so there is no circle of imports among them. A
//! source file stays under 1000 lines.
//!
//! Imports are read from the source text: every `crate::name` outside a
//! comment (doc links do not count), including `use crate::{a, b}` groups
//! and test modules. A module's children may name each other and their
//! parent; only the first path component after `crate::` counts.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const MAX_LINES: usize = 1000;

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `pub mod x;` lines of lib.rs, in order.
fn stage_order() -> Vec<String> {
    let lib = std::fs::read_to_string(src_dir().join("lib.rs")).unwrap();
    lib.lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod ").and_then(|r| r.strip_suffix(';')))
        .map(str::to_string)
        .collect()
}

/// The text of `src` without `//` comments (so doc links are not imports).
fn code_of(src: &str) -> String {
    src.lines().map(|l| l.find("//").map_or(l, |i| &l[..i])).collect::<Vec<_>>().join("\n")
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// The top-level modules `code` names through `crate::`.
fn imports(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        // `$crate::` in macros names the macro's own crate root items.
        if code[..i].ends_with('$') {
            continue;
        }
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let body = &group[..group.find('}').unwrap_or(group.len())];
            for item in body.split(',') {
                let name = ident_at(item.trim());
                if !name.is_empty() {
                    out.insert(name.to_string());
                }
            }
        } else {
            out.insert(ident_at(rest).to_string());
        }
    }
    out
}

#[test]
fn each_module_imports_only_the_stages_before_it() {
    let order = stage_order();
    assert!(order.len() > 10, "lib.rs lists its modules as `pub mod x;`: {order:?}");
    let mut files = Vec::new();
    rust_files(&src_dir(), &mut files);
    let mut wrong = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(src_dir()).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_str().unwrap().trim_end_matches(".rs");
        if top == "lib" {
            continue;
        }
        let pos = order.iter().position(|m| m == top).unwrap_or_else(|| panic!("{top} is not in lib.rs"));
        for m in imports(&code_of(&std::fs::read_to_string(f).unwrap())) {
            match order.iter().position(|o| *o == m) {
                Some(p) if p < pos || m == top => {}
                Some(_) => wrong.push(format!("{} imports `{m}`, a later stage than `{top}`", rel.display())),
                // Macros exported at the crate root (`crate::with_voxels!`).
                None => {}
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn no_source_file_is_over_1000_lines() {
    let mut files = Vec::new();
    rust_files(&src_dir(), &mut files);
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).unwrap().lines().count();
            (n > MAX_LINES).then(|| format!("{}: {n} lines", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "{}", long.join("\n"));
}

/// The checker itself: it sees grouped and plain imports, and skips
/// comments and `$crate`.
#[test]
fn imports_are_read_from_code_only() {
    let code = code_of(
        "use crate::{a, b::c};\nuse crate::d::E; // crate::z\n/// [`crate::y`]\nlet x = crate::f::g();\n$crate::w::v",
    );
    let got: Vec<String> = imports(&code).into_iter().collect();
    assert_eq!(got, ["a", "b", "d", "f"]);
}
