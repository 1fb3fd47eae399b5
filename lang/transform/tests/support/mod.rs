//! Helpers of the transform tests: golden files, the IR builder and the
//! interpreter runner (shared files of the front and exec tests), the
//! shipped shader library, and the small shaders the group tests link.

#[path = "../../../front/tests/support/golden.rs"]
pub mod golden;
#[path = "../../../front/tests/support/ir_builder.rs"]
pub mod ir_builder;
#[path = "../../../exec/tests/support/interp.rs"]
pub mod interp;
pub mod library;
#[path = "../group_data/shaders.rs"]
pub mod shaders;
