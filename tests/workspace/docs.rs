//! The documentation holds together: every relative link and image in
//! `README.md` and `docs/*.md` names a file that exists, and a `#anchor`
//! names a heading of its target (GitHub's slug rules); the README stays
//! an introduction (at most 250 lines, with a picture).
//!
//! Links inside code blocks and inline code are not links.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn markdown_files() -> Vec<PathBuf> {
    let mut files = vec![nimbus_tests::repo().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(nimbus_tests::repo().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The text outside fenced code blocks and inline code spans.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        // Inline code: drop what is between pairs of backticks.
        for (i, part) in line.split('`').enumerate() {
            if i % 2 == 0 {
                out.push_str(part);
            }
        }
        out.push('\n');
    }
    out
}

/// GitHub's anchor for a heading: lower case, punctuation dropped (letters,
/// digits, `_`, `-` and spaces kept), spaces as `-`.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '_' | '-' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a markdown file's headings; a repeated heading gets
/// `-1`, `-2`, ... as on GitHub.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        let hashes = line.chars().take_while(|c| *c == '#').count();
        if fenced || !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let s = slug(&line[hashes + 1..]);
        let mut candidate = s.clone();
        let mut n = 0;
        while out.contains(&candidate) {
            n += 1;
            candidate = format!("{s}-{n}");
        }
        out.insert(candidate);
    }
    out
}

/// The targets of `[text](target)` and `![alt](target)` links.
fn link_targets(prose: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, _) in prose.match_indices("](") {
        let rest = &prose[i + 2..];
        let end = rest.find(|c: char| c == ')' || c.is_whitespace()).unwrap_or(rest.len());
        out.push(rest[..end].to_string());
    }
    out
}

/// Problems with one file's relative links.
fn broken_links(file: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(file).unwrap();
    let mut wrong = Vec::new();
    for target in link_targets(&prose(&text)) {
        // URLs (`https:`, `mailto:`) are not checked here.
        if target.split_once(':').is_some_and(|(scheme, _)| scheme.chars().all(|c| c.is_ascii_lowercase())) {
            continue;
        }
        let (path, fragment) = target.split_once('#').unwrap_or((&target, ""));
        let dest = if path.is_empty() { file.to_path_buf() } else { file.parent().unwrap().join(path) };
        if !dest.exists() {
            wrong.push(format!("{}: links to {target}, which does not exist", file.display()));
            continue;
        }
        if !fragment.is_empty() && dest.extension().is_some_and(|x| x == "md") {
            let heads = anchors(&std::fs::read_to_string(&dest).unwrap());
            if !heads.contains(fragment) {
                wrong.push(format!(
                    "{}: links to {target}, but no heading there has that anchor",
                    file.display()
                ));
            }
        }
    }
    wrong
}

#[test]
fn every_relative_link_resolves() {
    let files = markdown_files();
    assert!(files.len() >= 8, "README.md and docs/*.md: {files:?}");
    let wrong: Vec<String> = files.iter().flat_map(|f| broken_links(f)).collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_readme_is_an_introduction_with_a_picture() {
    let text = std::fs::read_to_string(nimbus_tests::repo().join("README.md")).unwrap();
    let lines = text.lines().count();
    assert!(lines <= 250, "README.md has {lines} lines; the detail belongs in docs/");
    let pictures: Vec<String> = link_targets(&prose(&text))
        .into_iter()
        .filter(|t| t.ends_with(".jpg") || t.ends_with(".png"))
        .collect();
    assert!(!pictures.is_empty(), "README.md shows no picture");
}

/// The checker itself, on planted mistakes.
#[test]
fn planted_broken_links_are_found() {
    let dir = nimbus_tests::fresh_dir("docs-planted");
    std::fs::write(dir.join("b.md"), "# Fields and files\n## Fields and files\n```\n# not a heading\n```\n")
        .unwrap();
    let a = dir.join("a.md");
    std::fs::write(
        &a,
        "[ok](b.md#fields-and-files) [ok2](b.md#fields-and-files-1) [bad](b.md#not-a-heading)\n\
         ![img](missing.png) `[code](nowhere.md)` [web](https://example.com/x)\n",
    )
    .unwrap();
    let wrong = broken_links(&a);
    assert_eq!(wrong.len(), 2, "{wrong:?}");
    assert!(wrong[0].contains("b.md#not-a-heading"), "{wrong:?}");
    assert!(wrong[1].contains("missing.png"), "{wrong:?}");
}
