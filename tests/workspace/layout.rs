//! The workspace's layout reads as its pipeline (docs/architecture.md,
//! "Crates"), and this test holds it to that:
//!
//! - **crates**: every workspace member is in [`PIPELINE`], and depends
//!   (normal, build or dev) only on members listed before it, so there is
//!   no back-arrow between crates, not even a test-only one;
//! - **stages**: inside a crate, the root (`lib.rs`, or `main.rs` for a
//!   binary) declares its top-level modules in stage order, and a module
//!   names (through `crate::`) only modules declared before it;
//! - **no two-file circles**: no two source files name each other, whether
//!   through `crate::`, `super::`, `self::` or a child module's name;
//! - **size**: no Rust source file in the workspace is over 1,000 lines
//!   (generated parsers are written to `OUT_DIR`, outside the tree).
//!
//! Imports are read from the source text with comments removed (so doc
//! links do not count). A path counts as naming the deepest module file
//! it reaches: `crate::io::vdb::Tree` names `io/vdb.rs` (or
//! `io/vdb/mod.rs`), never a file it does not spell out.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The crates in pipeline order: the test-support library (which depends
/// on no Nimbus crate, so any crate may use it), the shader sources, the
/// language's phases and their facade, the JIT, the runtime and its
/// solver, the library and CLI, then what sits on top of them.
const PIPELINE: &[&str] = &[
    "nimbus-tests",
    "nimbus-shaders",
    "nimbus-lang-front",
    "nimbus-lang-exec",
    "nimbus-lang-transform",
    "nimbus-lang",
    "nimbus-jit",
    "nimbus-runtime",
    "nimbus-sim",
    "nimbus-usd",
    "nimbus",
    "nimbus-python",
    "nimbus-dev",
];

const MAX_LINES: usize = 1000;

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A workspace member: its package name, folder, and the workspace
/// crates it depends on (any kind of dependency).
struct Member {
    name: String,
    dir: PathBuf,
    deps: BTreeSet<String>,
}

fn members(root: &Path) -> Vec<Member> {
    let manifest: toml::Table = read(&root.join("Cargo.toml")).parse().unwrap();
    let mut dirs = vec![root.to_path_buf()];
    for m in manifest["workspace"]["members"].as_array().unwrap() {
        dirs.push(root.join(m.as_str().unwrap()));
    }
    dirs.into_iter()
        .map(|dir| {
            let t: toml::Table = read(&dir.join("Cargo.toml")).parse().unwrap();
            let name = t["package"]["name"].as_str().unwrap().to_string();
            let mut deps = BTreeSet::new();
            for kind in ["dependencies", "dev-dependencies", "build-dependencies"] {
                if let Some(d) = t.get(kind).and_then(|d| d.as_table()) {
                    deps.extend(d.keys().filter(|k| k.starts_with("nimbus")).cloned());
                }
            }
            Member { name, dir, deps }
        })
        .collect()
}

/// Every dependency of a member on a later (or unlisted) member.
fn crate_back_arrows(members: &[(String, BTreeSet<String>)], order: &[&str]) -> Vec<String> {
    let pos = |n: &str| order.iter().position(|o| *o == n);
    let mut wrong = Vec::new();
    for (name, deps) in members {
        let Some(p) = pos(name) else {
            wrong.push(format!("crate {name} is not in the pipeline list"));
            continue;
        };
        for d in deps {
            match pos(d) {
                Some(q) if q < p => {}
                _ => wrong.push(format!("crate {name} depends on {d}, which is not before it")),
            }
        }
    }
    wrong
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = rd.map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().unwrap().to_str().unwrap();
        if p.is_dir() {
            // Build output, VCS data and Python virtual environments.
            if !matches!(name, "target" | ".git" | "node_modules") && !name.starts_with('.') {
                rust_files(&p, out);
            }
        } else if name.ends_with(".rs") {
            out.push(p);
        }
    }
}

/// `text` without `//` comments, so doc links are not imports. String
/// literals that contain `//` (URLs) lose their tail, which can only hide
/// an import, never invent one.
/// An inline `mod tests { ... }` is left out: its `super::` is the file
/// itself, not the file's parent.
fn code_of(text: &str) -> String {
    let code = text.lines().map(|l| l.find("//").map_or(l, |i| &l[..i])).collect::<Vec<_>>().join("\n");
    let Some(start) = code.find("mod tests {") else { return code };
    let open = start + "mod tests ".len();
    let mut depth = 0usize;
    let mut end = code.len();
    for (i, c) in code[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    end = open + i + 1;
                    break;
                }
            }
            _ => {}
        }
    }
    format!("{}{}", &code[..start], &code[end..])
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// The module path (`["io", "vdb"]`) of a source file relative to its
/// crate's `src/`.
fn module_of(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel.iter().map(|c| c.to_str().unwrap().to_string()).collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if !matches!(stem, "mod" | "lib" | "main") {
        parts.push(stem.to_string());
    }
    parts
}

/// The paths `code` spells from a given start: for `crate::{a, b::c}` and
/// `crate::d::e`, the segment lists `[a] [b, c] [d, e]`. A group's items
/// are split at top-level commas; nested groups keep their first name.
fn paths_after(code: &str, prefix: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for (i, _) in code.match_indices(prefix) {
        let before = code[..i].chars().next_back();
        // `$crate::` names a macro's crate root; `x_crate::` or `a::crate`
        // are other names.
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '$' || c == ':') {
            continue;
        }
        out.extend(segments(&code[i + prefix.len()..]));
    }
    out
}

/// Segments of one path starting at `s` (after a `prefix::`), expanding a
/// `{...}` group into several paths.
fn segments(s: &str) -> Vec<Vec<String>> {
    if let Some(group) = s.strip_prefix('{') {
        let mut depth = 0;
        let mut items = Vec::new();
        let mut start = 0;
        for (i, c) in group.char_indices() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => {
                    items.push(&group[start..i]);
                    break;
                }
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    items.push(&group[start..i]);
                    start = i + 1;
                }
                _ => {}
            }
        }
        return items.into_iter().flat_map(|it| segments(it.trim())).collect();
    }
    let mut segs = Vec::new();
    let mut rest = s;
    loop {
        let id = ident_at(rest);
        if id.is_empty() {
            break;
        }
        segs.push(id.to_string());
        match rest[id.len()..].strip_prefix("::") {
            Some(r) if !r.starts_with('{') => rest = r,
            Some(r) => {
                return segments(r).into_iter().map(|tail| [segs.clone(), tail].concat()).collect();
            }
            None => break,
        }
    }
    if segs.is_empty() { Vec::new() } else { vec![segs] }
}

/// One crate's sources: module path -> file.
struct CrateSources {
    files: BTreeMap<Vec<String>, PathBuf>,
}

impl CrateSources {
    fn new(src: &Path) -> CrateSources {
        let mut list = Vec::new();
        rust_files(src, &mut list);
        let files = list
            .into_iter()
            .map(|f| (module_of(f.strip_prefix(src).unwrap()), f))
            .collect::<BTreeMap<_, _>>();
        CrateSources { files }
    }

    /// The deepest module file that `base` + `segs` reaches (`base`'s own
    /// file when `segs` names an item of it, as `super::Header` does).
    fn resolve(&self, base: &[String], segs: &[String]) -> Option<&PathBuf> {
        (0..=segs.len()).rev().find_map(|n| self.files.get(&[base, &segs[..n]].concat()))
    }

    /// The files that the file of module `m` names, other than itself.
    fn imports_of(&self, m: &[String], code: &str) -> BTreeSet<PathBuf> {
        let me = &self.files[m];
        let is_dir_module = me.file_name().is_some_and(|n| n == "mod.rs" || n == "lib.rs" || n == "main.rs");
        // `super::` from `a/b.rs` (module a::b) is `a`; from `a/mod.rs`
        // (module a) it is the root. `self::` and child names start at the
        // file's own module.
        let parent = &m[..m.len().saturating_sub(1)];
        let mut out = BTreeSet::new();
        for segs in paths_after(code, "crate::") {
            out.extend(self.resolve(&[], &segs).cloned());
        }
        for segs in paths_after(code, "super::") {
            out.extend(self.resolve(parent, &segs).cloned());
        }
        for segs in paths_after(code, "self::") {
            out.extend(self.resolve(m, &segs).cloned());
        }
        // A child module named by its bare name (`child::f`, `use
        // child::T`): only a directory module has children of its own.
        if is_dir_module || m.is_empty() {
            for child in declared_modules(code) {
                for segs in paths_after(code, &format!("{child}::")) {
                    let full = [vec![child.clone()], segs].concat();
                    out.extend(self.resolve(m, &full).cloned());
                }
            }
        }
        out.remove(me);
        out
    }
}

/// `mod x;` declarations (any visibility), in order.
fn declared_modules(code: &str) -> Vec<String> {
    code.lines()
        .filter_map(|l| {
            let l = l.trim();
            let after = l
                .strip_prefix("mod ")
                .or_else(|| l.split_once(" mod ").map(|(_, r)| r).filter(|_| l.starts_with("pub")))?;
            after.strip_suffix(';').map(|n| n.trim().to_string())
        })
        .filter(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        .collect()
}

/// The crate roots under a member: (`src/` folder, root file).
fn crate_roots(dir: &Path) -> Vec<(PathBuf, PathBuf)> {
    let src = dir.join("src");
    ["lib.rs", "main.rs"]
        .iter()
        .map(|r| src.join(r))
        .filter(|r| r.exists())
        .map(|r| (src.clone(), r))
        .collect()
}

/// Stage-order violations of one crate root: a top-level module naming,
/// through `crate::`, a top-level module declared after it.
fn stage_violations(src: &Path, root_file: &Path) -> Vec<String> {
    let order = declared_modules(&code_of(&read(root_file)));
    let sources = CrateSources::new(src);
    let mut wrong = Vec::new();
    for (m, file) in &sources.files {
        let Some(top) = m.first() else { continue };
        let Some(pos) = order.iter().position(|o| o == top) else { continue };
        for segs in paths_after(&code_of(&read(file)), "crate::") {
            if let Some(p) = order.iter().position(|o| *o == segs[0])
                && p > pos
            {
                wrong.push(format!(
                    "{} names `crate::{}`, a stage declared after `{top}` in {}",
                    file.display(),
                    segs[0],
                    root_file.display()
                ));
            }
        }
    }
    wrong.sort();
    wrong.dedup();
    wrong
}

/// Pairs of files in one `src/` that name each other. A folder module and
/// its own child are the one exception, as Rust has it: the parent
/// declares and re-exports the child, and the child uses the parent's
/// shared types (`super::Header`).
fn two_file_circles(src: &Path) -> Vec<String> {
    let sources = CrateSources::new(src);
    let mut edges: BTreeMap<&PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    let mut module: BTreeMap<&PathBuf, &[String]> = BTreeMap::new();
    for (m, file) in &sources.files {
        edges.insert(file, sources.imports_of(m, &code_of(&read(file))));
        module.insert(file, m);
    }
    let parent_and_child = |a: &[String], b: &[String]| {
        let (short, long) = if a.len() < b.len() { (a, b) } else { (b, a) };
        long.len() == short.len() + 1 && long.starts_with(short)
    };
    let mut wrong = Vec::new();
    for (a, to) in &edges {
        for b in to {
            if *a < b
                && edges.get(b).is_some_and(|back| back.contains(*a))
                && !parent_and_child(module[a], module[b])
            {
                wrong.push(format!("{} and {} import each other", a.display(), b.display()));
            }
        }
    }
    wrong
}

#[test]
fn crates_depend_only_on_earlier_crates() {
    let ms = members(&nimbus_tests::repo());
    let graph: Vec<(String, BTreeSet<String>)> =
        ms.iter().map(|m| (m.name.clone(), m.deps.clone())).collect();
    let wrong = crate_back_arrows(&graph, PIPELINE);
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // The list names no crate that is gone.
    for p in PIPELINE {
        assert!(ms.iter().any(|m| m.name == *p), "{p} is in the pipeline list but not in the workspace");
    }
}

#[test]
fn modules_import_only_earlier_stages() {
    let mut wrong = Vec::new();
    for m in members(&nimbus_tests::repo()) {
        for (src, root) in crate_roots(&m.dir) {
            wrong.extend(stage_violations(&src, &root));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn no_two_files_import_each_other() {
    let mut wrong = Vec::new();
    for m in members(&nimbus_tests::repo()) {
        let src = m.dir.join("src");
        // The root package's folder holds its own src/ only.
        wrong.extend(two_file_circles(&src));
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn no_source_file_is_over_1000_lines() {
    let mut files = Vec::new();
    rust_files(&nimbus_tests::repo(), &mut files);
    assert!(files.len() > 100, "found only {} Rust files", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = read(f).lines().count();
            (n > MAX_LINES).then(|| format!("{}: {n} lines", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "{}", long.join("\n"));
}

// ---- the checks themselves, on planted mistakes ----

#[test]
fn a_planted_crate_back_arrow_is_found() {
    let graph = vec![
        ("a".to_string(), BTreeSet::new()),
        ("b".to_string(), BTreeSet::from(["a".to_string()])),
        ("c".to_string(), BTreeSet::from(["b".to_string(), "d".to_string()])),
        ("d".to_string(), BTreeSet::new()),
    ];
    assert_eq!(
        crate_back_arrows(&graph, &["a", "b", "c", "d"]),
        ["crate c depends on d, which is not before it"]
    );
    assert!(crate_back_arrows(&graph, &["a", "b", "d", "c"]).is_empty());
}

/// A fresh scratch copy of a crate's `src/` in which a mistake is planted.
fn plant(name: &str, files: &[(&str, &str)]) -> PathBuf {
    let dir = nimbus_tests::fresh_dir(&format!("layout-{name}"));
    for (path, text) in files {
        let p = dir.join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    dir
}

#[test]
fn a_planted_stage_back_arrow_is_found() {
    let files = [
        ("lib.rs", "//! crate::late is only a doc link\npub mod early;\npub mod late;\n"),
        ("early.rs", "use crate::late::Thing; // the back-arrow\n"),
        ("late.rs", "use crate::early;\n/// [`crate::late`]\npub struct Thing;\n"),
    ];
    let planted = plant("stage", &files);
    let wrong = stage_violations(&planted, &planted.join("lib.rs"));
    assert_eq!(wrong.len(), 1, "{wrong:?}");
    assert!(wrong[0].contains("early.rs names `crate::late`"), "{wrong:?}");

    let fixed = plant("stage-ok", &[files[0], ("early.rs", "pub struct E;\n"), files[2]]);
    assert!(stage_violations(&fixed, &fixed.join("lib.rs")).is_empty());
}

#[test]
fn planted_two_file_circles_are_found() {
    let planted = plant(
        "circle",
        &[
            ("lib.rs", "pub mod io;\npub mod util;\n"),
            // A parent that uses its child, and a child that imports the
            // parent's item back through `super::`.
            ("io/mod.rs", "mod tree;\nmod compression;\npub use tree::Tree;\npub struct Header;\n"),
            (
                "io/tree.rs",
                "use super::Header;\nuse super::compression::{inflate, Codec};\npub struct Tree;\n",
            ),
            ("io/compression.rs", "use crate::{util, io::tree::Tree};\npub fn inflate() {}\n"),
            // Cousins: `util` names `io::tree`, which names `util` back.
            ("io/raw.rs", "pub fn read() { crate::util::f() }\n"),
            ("util/mod.rs", "pub fn f() { crate::io::raw::read() }\n"),
        ],
    );
    let wrong = two_file_circles(&planted);
    let names: Vec<String> =
        wrong.iter().map(|w| w.replace(&format!("{}/", planted.display()), "")).collect();
    assert_eq!(
        names,
        ["io/compression.rs and io/tree.rs import each other", "io/raw.rs and util/mod.rs import each other"]
    );
}

#[test]
fn an_inline_test_module_is_left_out() {
    let code =
        code_of("use crate::a;\nmod tests {\n    use super::b;\n    fn f() { if x { } }\n}\nuse crate::c;\n");
    let got: Vec<String> = paths_after(&code, "crate::").into_iter().map(|s| s.join("::")).collect();
    assert_eq!(got, ["a", "c"]);
    assert!(paths_after(&code, "super::").is_empty());
}

#[test]
fn paths_are_read_from_code_only() {
    let code = code_of(
        "use crate::{a, b::{c, d}, e::f};\nuse crate::g::H; // crate::z\n/// [`crate::y`]\nlet x = crate::i::j();\n$crate::w::v; my_crate::k",
    );
    let got: Vec<String> = paths_after(&code, "crate::").into_iter().map(|s| s.join("::")).collect();
    assert_eq!(got, ["a", "b::c", "b::d", "e::f", "g::H", "i::j"]);
}
