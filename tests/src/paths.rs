//! Where the repository and the shared reference data are.
//!
//! `shared/` sits beside the checkout (on developer machines and in CI
//! alike), and worktrees and the main checkout sit at different depths
//! below it, so it is found by walking up from the repository.

use std::path::{Path, PathBuf};

/// The repository's root (the workspace this crate belongs to).
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf()
}

/// The shipped example scenes, `examples/` of the repository.
pub fn examples() -> PathBuf {
    repo().join("examples")
}

/// The shader library, `shaders/lib/` of the repository.
pub fn shader_library() -> PathBuf {
    repo().join("shaders/lib")
}

/// `shared/reference/<sub>`, from the nearest ancestor of the repository
/// holding it. Panics when there is none: a test that needs reference data
/// cannot pass without it.
pub fn reference(sub: &str) -> PathBuf {
    let repo = repo();
    repo.ancestors()
        .map(|a| a.join("shared/reference").join(sub))
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("shared/reference/{sub} not found above {}", repo.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_repository_holds_the_workspace_manifest_and_examples() {
        assert!(repo().join("Cargo.toml").is_file());
        assert!(examples().is_dir());
    }
}
