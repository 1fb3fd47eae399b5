//! The `nimbus-dev` crate's tests, one binary (a module per command).

mod example_fields;
