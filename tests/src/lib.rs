//! Support for Nimbus's tests, shared by every crate's test binary instead
//! of helpers copied between test files.
//!
//! It owns: where the repository, its examples and the shared reference
//! data are ([`paths`]); scratch directories ([`temp`]); sample
//! statistics and image comparison ([`stats`]); the FNV-1a hash that pins
//! outputs ([`hash`]); a small deterministic generator ([`rng`]).
//!
//! It may import nothing but the standard library: no Nimbus crate (so any
//! crate may dev-depend on it without an arrow back up the pipeline, see
//! `docs/architecture.md`) and no third-party crate.

pub mod hash;
pub mod paths;
pub mod rng;
pub mod stats;
pub mod temp;

pub use hash::Fnv1a;
pub use paths::{examples, reference, repo, shader_library};
pub use rng::SplitMix64;
pub use stats::{Moments, mean_rgb, rmse_rgb};
pub use temp::{fresh_dir, scratch_dir};
