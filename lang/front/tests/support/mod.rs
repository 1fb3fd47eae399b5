//! Helpers shared by the front end's tests (and, through `#[path]`, by the
//! tests of the later lang crates): golden files and an IR builder.

pub mod golden;
pub mod ir_builder;
