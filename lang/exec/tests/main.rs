//! The execution crate's tests, one binary: the reference interpreter on
//! hand-built IR (`interp_ir`, `ir_dump`: the dump's goldens and what they
//! mean) and from source (`interp_source`, `interp_differential`), and the
//! numeric library (`library_*`). Goldens live in `ir_dump/`.

mod support;

mod library_math;
mod library_color;
mod library_noise_spline;
mod library_osl_values;
mod interp_ir;
mod ir_dump;
mod interp_source;
mod interp_differential;
