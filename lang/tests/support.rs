//! Helpers of the facade's tests: the front end's golden files.

#[path = "../front/tests/support/golden.rs"]
pub mod golden;
