//! The transform crate's tests, one binary: the optimizer (`opt_*`),
//! derivative expansion (`derivatives`), shader-group linking (`group_*`),
//! and the checked-and-expanded shader library through the interpreter
//! (`interp_shader_library`, `interp_mutation`). Data lives beside them:
//! `opt_data/` and `group_data/`.

mod support;

mod opt_golden;
mod opt_random;
mod opt_library;
mod derivatives;
mod group_errors;
mod interp_shader_library;
mod interp_mutation;
