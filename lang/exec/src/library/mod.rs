//! Numeric implementations of the standard library, shared by the reference
//! interpreter (plain Rust calls) and the JIT (through `extern "C"` shims).
//!
//! Everything here is a pure function on plain values (`f32`, `i32`,
//! `[f32; 3]`, row-major `[f32; 16]` matrices, slices of spline knots): no
//! IR knowledge, no allocation in hot paths, no panics on any input. Each
//! algorithm follows OSL's own source (cited per module) so values agree
//! with a real OSL; `lang/tests/library_osl_values.rs` checks them against
//! values computed by OSL itself (`/work/shared/reference/osl/values.json`):
//! noise (690 values), spline (33) and blackbody (7) are all bit-exact.
//!
//! Modules:
//! - [`noise`]: `noise/snoise/pnoise/psnoise/cellnoise/hashnoise` and
//!   `noise(name, ...)` in 1-4 D with float and triple results. Either call
//!   the per-kind functions (`perlin3`, `vuperlin4`, `pperlin3`,
//!   `simplex2`, ...; what a JIT binds once the kind string is constant;
//!   cell and hash noise take their 1-4 coordinates as one array, `cell(p)`,
//!   `vhash(xyzt(p, t))`) or dispatch with a [`noise::NoiseKind`]
//!   (`noise3(kind, p)`, `vpnoise4(kind, p, t, pp, pt)`, ...). `hash_int`
//!   and `hash_int_f` are OSL's `int hash(...)`.
//! - [`spline`]: `spline`/`splineinverse` for every OSL basis, float
//!   (`spline`) and triple (`spline3`) knots; [`spline::knots_prefix`]
//!   implements the explicit-count form.
//! - [`color`]: `blackbody`, `wavelength_color`, `luminance`, and the
//!   spaces of `color(space, ...)`/`transformc` ([`color::ColorSpace`],
//!   `to_rgb`, `from_rgb`, `transformc`).
//! - [`math`]: OSL's safe scalar operations (`div`, `div_i`, `rem_i`,
//!   `fmod`, `mod_f`, `mod_i`, `sqrt`, `inversesqrt`, `log*`, `logb`, `pow`,
//!   `acos`, `asin`, `sign`, `round`, `hypot`, `erf`, `erfc`, `is*`),
//!   pattern functions (`step`, `smoothstep`, `linearstep`,
//!   `smooth_linearstep`, `mix`, `clamp`), geometry (`reflect`, `refract`,
//!   `faceforward`, `fresnel`, `rotate`, ...) and matrices (`mat_mul`,
//!   `inverse`, `determinant`, `transpose`, `transform_point/vector/normal`).
//!
//! Triple-valued forms of per-component functions (`sqrt(color)` and the
//! like) are the caller's loop over the float function, as in OSL.

pub mod color;
pub mod math;
pub mod noise;
pub mod spline;
