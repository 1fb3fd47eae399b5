//! `nimbus-dev`: the developer commands, kept out of the product binary
//! `nimbus`. Run them with `cargo run --release -p nimbus-dev -- COMMAND`.
//!
//! - [`bench`]: the benchmarks behind the measured tables in
//!   `docs/benchmarks.md` (`nimbus-dev bench NAME [--json]`);
//! - [`example_fields`]: the generator of the example scenes' fields in
//!   `examples/data/` (`nimbus-dev make-example-fields [DIR]`).
//!
//! This crate comes after the CLI in the pipeline: it may use the `nimbus`
//! library and every crate before it; nothing in the workspace depends on
//! it.

pub mod bench;
pub mod example_fields;
