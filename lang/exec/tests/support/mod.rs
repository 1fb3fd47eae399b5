//! Helpers of the execution tests: the front end's golden files and IR
//! builder (shared files of `lang/front/tests/support`), and running a
//! built module in the interpreter.

#[path = "../../../front/tests/support/golden.rs"]
pub mod golden;
#[path = "../../../front/tests/support/ir_builder.rs"]
pub mod ir_builder;
pub mod interp;
