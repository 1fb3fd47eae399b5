//! Scratch directories under the system's temporary directory, named by
//! the test's tag and the process id: the tests of one binary share a
//! process, so each test (or test module) passes its own tag.

use std::path::PathBuf;

fn dir_for(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("nimbus-{tag}-{}", std::process::id()))
}

/// An empty directory for `tag`: whatever an earlier run left there is
/// removed first.
pub fn fresh_dir(tag: &str) -> PathBuf {
    let d = dir_for(tag);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
    d
}

/// The directory for `tag`, created if missing and kept as it is: for
/// tests that add files to one directory side by side.
pub fn scratch_dir(tag: &str) -> PathBuf {
    let d = dir_for(tag);
    std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_dir_is_empty_and_a_scratch_dir_keeps_its_files() {
        let s = scratch_dir("support-scratch");
        std::fs::write(s.join("a"), "x").unwrap();
        assert!(scratch_dir("support-scratch").join("a").is_file());
        let f = fresh_dir("support-scratch");
        assert_eq!(std::fs::read_dir(&f).unwrap().count(), 0);
        let _ = std::fs::remove_dir_all(f);
    }
}
