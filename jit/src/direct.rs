//! Typed `extern "C"` shims for the builtins that are not inline
//! Cranelift code: the noise family, splines, colour, the remaining math
//! and geometry, matrices and strings. Each takes scalars and pointers and
//! calls `nimbus_lang::library` (or the interpreter's exported integer ops)
//! directly: no `Value`s, no allocation, no dispatch by name at run time.
//! The interpreter calls the same library functions, so the two agree bit
//! for bit by construction.
//!
//! Enumerations cross the ABI as `i32` codes ([`noise_code`],
//! [`basis_code`], [`space_code`]). A code of [`UNKNOWN`] comes from a
//! string that named no kind (only possible for a string resolved at run
//! time); the shim then writes zeros, where the interpreter reports an
//! error. Codes for constant names are resolved at compile time, and an
//! unknown constant name is a compile error.
//!
//! Pointer arguments: `out` points to writable `f32`s (3 for a triple, 16
//! for a matrix); a `*const f32` triple or matrix argument to that many
//! readable `f32`s; knot arrays to `n` consecutive elements. Every pointer
//! is 4-byte aligned (generated code passes stack slots and buffers laid
//! out by `abi`).
//!
//! Imports `strings` of the crate; never the lowering.

use nimbus_lang::library::color::{self, ColorSpace};
use nimbus_lang::library::math;
use nimbus_lang::library::noise::{self as n, NoiseKind};
use nimbus_lang::library::spline::{self as sp, Basis};

use crate::strings::StringTable;

/// The code of a name that resolved to nothing.
pub const UNKNOWN: i32 = -1;

const KINDS: [NoiseKind; 6] = [
    NoiseKind::Perlin,
    NoiseKind::UPerlin,
    NoiseKind::Simplex,
    NoiseKind::USimplex,
    NoiseKind::Cell,
    NoiseKind::Hash,
];
const BASES: [Basis; 6] =
    [Basis::CatmullRom, Basis::Bezier, Basis::BSpline, Basis::Hermite, Basis::Linear, Basis::Constant];
const SPACES: [ColorSpace; 7] = [
    ColorSpace::Rgb,
    ColorSpace::Srgb,
    ColorSpace::Hsv,
    ColorSpace::Hsl,
    ColorSpace::Yiq,
    ColorSpace::Xyz,
    ColorSpace::XyY,
];

/// The ABI code of a noise kind.
pub fn noise_code(k: NoiseKind) -> i32 {
    KINDS.iter().position(|x| *x == k).map_or(UNKNOWN, |i| i as i32)
}
/// The ABI code of a spline basis.
pub fn basis_code(b: Basis) -> i32 {
    BASES.iter().position(|x| *x == b).map_or(UNKNOWN, |i| i as i32)
}
/// The ABI code of a colour space.
pub fn space_code(s: ColorSpace) -> i32 {
    SPACES.iter().position(|x| *x == s).map_or(UNKNOWN, |i| i as i32)
}

fn kind(code: i32) -> Option<NoiseKind> {
    usize::try_from(code).ok().and_then(|i| KINDS.get(i)).copied()
}
fn basis(code: i32) -> Basis {
    // Resolution never yields UNKNOWN for a basis (OSL: any other name is
    // linear); a bad code from corrupted memory is linear too.
    usize::try_from(code).ok().and_then(|i| BASES.get(i)).copied().unwrap_or(Basis::Linear)
}
fn space(code: i32) -> Option<ColorSpace> {
    usize::try_from(code).ok().and_then(|i| SPACES.get(i)).copied()
}

/// # Safety
/// `p` points to 3 writable `f32`s.
unsafe fn put3(p: *mut f32, v: [f32; 3]) {
    // SAFETY: see the function docs.
    unsafe { (p as *mut [f32; 3]).write_unaligned(v) }
}
/// # Safety
/// `p` points to 3 readable `f32`s.
unsafe fn get3(p: *const f32) -> [f32; 3] {
    // SAFETY: see the function docs.
    unsafe { (p as *const [f32; 3]).read_unaligned() }
}
/// # Safety
/// `p` points to 16 readable `f32`s.
unsafe fn get16(p: *const f32) -> [f32; 16] {
    // SAFETY: see the function docs.
    unsafe { (p as *const [f32; 16]).read_unaligned() }
}
/// # Safety
/// `p` points to 16 writable `f32`s.
unsafe fn put16(p: *mut f32, v: [f32; 16]) {
    // SAFETY: see the function docs.
    unsafe { (p as *mut [f32; 16]).write_unaligned(v) }
}

// ---------------------------------------------------------------------------
// Run-time resolution of string ids (a `string` parameter naming a kind).

/// The noise-kind code of string `id` of `table`, or [`UNKNOWN`].
///
/// # Safety
/// `table` is the live string table of the shader being run.
pub unsafe extern "C" fn nimbus_noise_kind(table: *const StringTable, id: i32) -> i32 {
    // SAFETY: see the function docs.
    let t = unsafe { &*table };
    t.with(id, |s| s.and_then(NoiseKind::from_name).map_or(UNKNOWN, noise_code))
}
/// The spline-basis code of string `id` (OSL: unknown names are linear).
///
/// # Safety
/// As [`nimbus_noise_kind`].
pub unsafe extern "C" fn nimbus_spline_basis(table: *const StringTable, id: i32) -> i32 {
    // SAFETY: see the function docs.
    let t = unsafe { &*table };
    t.with(id, |s| basis_code(Basis::from_name(s.unwrap_or(""))))
}
/// The colour-space code of string `id`, or [`UNKNOWN`].
///
/// # Safety
/// As [`nimbus_noise_kind`].
pub unsafe extern "C" fn nimbus_color_space(table: *const StringTable, id: i32) -> i32 {
    // SAFETY: see the function docs.
    let t = unsafe { &*table };
    t.with(id, |s| s.and_then(ColorSpace::from_name).map_or(UNKNOWN, space_code))
}
/// `strlen(s)` (bytes, as OSL).
///
/// # Safety
/// As [`nimbus_noise_kind`].
pub unsafe extern "C" fn nimbus_strlen(table: *const StringTable, id: i32) -> i32 {
    // SAFETY: see the function docs.
    let t = unsafe { &*table };
    t.with(id, |s| i32::try_from(s.unwrap_or("").len()).unwrap_or(i32::MAX))
}
/// `startswith(a, b)`.
///
/// # Safety
/// As [`nimbus_noise_kind`].
pub unsafe extern "C" fn nimbus_startswith(table: *const StringTable, a: i32, b: i32) -> i32 {
    // SAFETY: see the function docs.
    let t = unsafe { &*table };
    t.with2(a, b, |a, b| a.starts_with(b) as i32)
}
/// `endswith(a, b)`.
///
/// # Safety
/// As [`nimbus_noise_kind`].
pub unsafe extern "C" fn nimbus_endswith(table: *const StringTable, a: i32, b: i32) -> i32 {
    // SAFETY: see the function docs.
    let t = unsafe { &*table };
    t.with2(a, b, |a, b| a.ends_with(b) as i32)
}

// ---------------------------------------------------------------------------
// Noise: `noise snoise cellnoise hashnoise pnoise psnoise` and the named
// forms. The kind is a code (the builtin's own kind, a constant name, or a
// name resolved at run time); an unknown kind gives 0.

macro_rules! noise_shims {
    ($( $f:ident / $v:ident ( $($a:ident),* ) => $lib:ident / $vlib:ident ( $($e:expr),* ) ; )*) => {$(
        pub extern "C" fn $f(k: i32, $($a: f32),*) -> f32 {
            match kind(k) {
                Some(k) => n::$lib(k, $($e),*),
                None => 0.0,
            }
        }
        /// # Safety
        /// `out` points to 3 writable `f32`s.
        pub unsafe extern "C" fn $v(out: *mut f32, k: i32, $($a: f32),*) {
            let r = match kind(k) {
                Some(k) => n::$vlib(k, $($e),*),
                None => [0.0; 3],
            };
            // SAFETY: see the function docs.
            unsafe { put3(out, r) }
        }
    )*};
}

noise_shims! {
    nimbus_noise1 / nimbus_vnoise1 (x) => noise1 / vnoise1 (x);
    nimbus_noise2 / nimbus_vnoise2 (x, y) => noise2 / vnoise2 (x, y);
    nimbus_noise3 / nimbus_vnoise3 (x, y, z) => noise3 / vnoise3 ([x, y, z]);
    nimbus_noise4 / nimbus_vnoise4 (x, y, z, t) => noise4 / vnoise4 ([x, y, z], t);
    nimbus_pnoise1 / nimbus_vpnoise1 (x, px) => pnoise1 / vpnoise1 (x, px);
    nimbus_pnoise2 / nimbus_vpnoise2 (x, y, px, py) => pnoise2 / vpnoise2 (x, y, px, py);
    nimbus_pnoise3 / nimbus_vpnoise3 (x, y, z, px, py, pz) => pnoise3 / vpnoise3 ([x, y, z], [px, py, pz]);
    nimbus_pnoise4 / nimbus_vpnoise4 (x, y, z, t, px, py, pz, pt)
        => pnoise4 / vpnoise4 ([x, y, z], t, [px, py, pz], pt);
}

/// The derivative of noise of kind code `k` in `n` (1 to 4) dimensions at
/// `x` along `dx` (`nimbus_lang::library::noise::deriv::dnoise`), per
/// channel; `periods` (`n` floats) for the periodic forms, else null.
///
/// # Safety
/// `out` points to 3 writable `f32`s; `x` and `dx` to `n` readable ones,
/// and `periods` too unless it is null.
pub unsafe extern "C" fn nimbus_dnoise(
    out: *mut f32,
    k: i32,
    n: i32,
    x: *const f32,
    dx: *const f32,
    periods: *const f32,
) {
    use nimbus_lang::library::noise::deriv::{Coords, dnoise};
    let n = n.clamp(1, 4) as usize;
    let read = |p: *const f32, pad: f32| {
        let mut v = [pad; 4];
        for (i, v) in v.iter_mut().enumerate().take(n) {
            // SAFETY: see the function docs.
            *v = unsafe { p.add(i).read_unaligned() };
        }
        v
    };
    let r = match kind(k) {
        Some(kind) => {
            let periods = (!periods.is_null()).then(|| read(periods, 1.0));
            dnoise(kind, Coords { n, x: read(x, 0.0) }, Coords { n, x: read(dx, 0.0) }, periods)
        }
        None => [0.0; 3],
    };
    // SAFETY: see the function docs.
    unsafe { put3(out, r) }
}

// Hot paths with the kind fixed, so the common `snoise(p)`/`noise(p)` of
// an fBm loop is one direct call with no kind dispatch.

/// `snoise(p)`: signed 3D Perlin noise.
pub extern "C" fn nimbus_perlin3(x: f32, y: f32, z: f32) -> f32 {
    n::perlin3([x, y, z])
}
/// `noise(p)`: unsigned 3D Perlin noise.
pub extern "C" fn nimbus_uperlin3(x: f32, y: f32, z: f32) -> f32 {
    n::uperlin3([x, y, z])
}
/// `snoise(p, t)`: signed 4D Perlin noise.
pub extern "C" fn nimbus_perlin4(x: f32, y: f32, z: f32, t: f32) -> f32 {
    n::perlin4([x, y, z], t)
}
/// `noise(p, t)`: unsigned 4D Perlin noise.
pub extern "C" fn nimbus_uperlin4(x: f32, y: f32, z: f32, t: f32) -> f32 {
    n::uperlin4([x, y, z], t)
}

// ---------------------------------------------------------------------------
// Splines. `knots` points to `n` floats (or `n` triples); the lowering
// clamps an explicit count to the array length, so `n` never exceeds the
// storage.

/// The knots as a slice; no pointer is read for `n <= 0` (so a null or
/// dangling pointer is fine then).
///
/// # Safety
/// For `n > 0`, `knots` points to `n` readable, 4-byte aligned elements.
unsafe fn knot_slice<'a, T>(knots: *const T, n: i32) -> &'a [T] {
    match usize::try_from(n) {
        Ok(n) if n > 0 && !knots.is_null() => {
            // SAFETY: see the function docs.
            unsafe { std::slice::from_raw_parts(knots, n) }
        }
        _ => &[],
    }
}

/// `spline(basis, x, knots)` with float knots.
///
/// # Safety
/// `knots` points to `n` readable `f32`s (`n >= 0`).
pub unsafe extern "C" fn nimbus_spline(b: i32, x: f32, knots: *const f32, n: i32) -> f32 {
    // SAFETY: see the function docs.
    let k = unsafe { knot_slice(knots, n) };
    sp::spline(basis(b), x, k)
}
/// `spline(basis, x, knots)` with triple knots.
///
/// # Safety
/// `knots` points to `n` readable triples, `out` to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_spline3(out: *mut f32, b: i32, x: f32, knots: *const f32, n: i32) {
    // SAFETY: see the function docs; `[f32; 3]` has the alignment of f32.
    unsafe {
        let k = knot_slice(knots as *const [f32; 3], n);
        put3(out, sp::spline3(basis(b), x, k))
    }
}
/// `splineinverse(basis, y, knots)`.
///
/// # Safety
/// As [`nimbus_spline`].
pub unsafe extern "C" fn nimbus_splineinverse(b: i32, y: f32, knots: *const f32, n: i32) -> f32 {
    // SAFETY: see the function docs.
    let k = unsafe { knot_slice(knots, n) };
    sp::splineinverse(basis(b), y, k)
}

// ---------------------------------------------------------------------------
// Colour.

/// # Safety
/// `out` points to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_blackbody(out: *mut f32, t: f32) {
    // SAFETY: see the function docs.
    unsafe { put3(out, color::blackbody(t)) }
}
/// # Safety
/// `out` points to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_wavelength_color(out: *mut f32, nm: f32) {
    // SAFETY: see the function docs.
    unsafe { put3(out, color::wavelength_color(nm)) }
}
/// `transformc(from, to, c)`; an unknown space gives black.
///
/// # Safety
/// `out` points to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_transformc(out: *mut f32, from: i32, to: i32, r: f32, g: f32, b: f32) {
    let v = match (space(from), space(to)) {
        (Some(f), Some(t)) => color::transformc(f, t, [r, g, b]),
        _ => [0.0; 3],
    };
    // SAFETY: see the function docs.
    unsafe { put3(out, v) }
}

// ---------------------------------------------------------------------------
// Math without an inline lowering.

pub extern "C" fn nimbus_erf(x: f32) -> f32 {
    math::erf(x)
}
pub extern "C" fn nimbus_erfc(x: f32) -> f32 {
    math::erfc(x)
}
pub extern "C" fn nimbus_logb(x: f32) -> f32 {
    math::logb(x)
}
/// `log(x, base)`.
pub extern "C" fn nimbus_log_base(x: f32, b: f32) -> f32 {
    math::log_base(x, b)
}
/// `mod(a, b) = a - b * floor(a / b)` with safe division.
pub extern "C" fn nimbus_mod(a: f32, b: f32) -> f32 {
    math::mod_f(a, b)
}
pub extern "C" fn nimbus_hypot3(a: f32, b: f32, c: f32) -> f32 {
    math::hypot3(a, b, c)
}
pub extern "C" fn nimbus_smooth_linearstep(e0: f32, e1: f32, x: f32, eps: f32) -> f32 {
    math::smooth_linearstep(e0, e1, x, eps)
}
/// Integer `fmod` (C `%`, 0 for a zero divisor).
pub extern "C" fn nimbus_fmod_i(a: i32, b: i32) -> i32 {
    nimbus_lang::interp::int_mod(a, b)
}
/// Integer `mod` (stdosl.h: `a - b * (a / b)` with OSL's int division).
pub extern "C" fn nimbus_mod_i(a: i32, b: i32) -> i32 {
    a.wrapping_sub(b.wrapping_mul(nimbus_lang::interp::int_div(a, b)))
}
pub extern "C" fn nimbus_hash_i(x: i32) -> i32 {
    n::hash_int(x)
}
pub extern "C" fn nimbus_hash1(x: f32) -> i32 {
    n::hash_int_f([x])
}
pub extern "C" fn nimbus_hash2(x: f32, y: f32) -> i32 {
    n::hash_int_f([x, y])
}
pub extern "C" fn nimbus_hash3(x: f32, y: f32, z: f32) -> i32 {
    n::hash_int_f([x, y, z])
}
pub extern "C" fn nimbus_hash4(x: f32, y: f32, z: f32, t: f32) -> i32 {
    n::hash_int_f(n::xyzt([x, y, z], t))
}

// ---------------------------------------------------------------------------
// Geometry. `args` points to consecutive triples.

/// `faceforward(N, I, Nref)`.
///
/// # Safety
/// `args` points to 3 triples, `out` to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_faceforward(out: *mut f32, args: *const f32) {
    // SAFETY: see the function docs.
    unsafe { put3(out, math::faceforward(get3(args), get3(args.add(3)), get3(args.add(6)))) }
}
/// `reflect(I, N)`.
///
/// # Safety
/// `args` points to 2 triples, `out` to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_reflect(out: *mut f32, args: *const f32) {
    // SAFETY: see the function docs.
    unsafe { put3(out, math::reflect(get3(args), get3(args.add(3)))) }
}
/// `refract(I, N, eta)`.
///
/// # Safety
/// As [`nimbus_reflect`].
pub unsafe extern "C" fn nimbus_refract(out: *mut f32, args: *const f32, eta: f32) {
    // SAFETY: see the function docs.
    unsafe { put3(out, math::refract(get3(args), get3(args.add(3)), eta)) }
}
/// `rotate(p, angle, a, b)` (the 3-argument form passes `a = 0`).
///
/// # Safety
/// `args` points to 3 triples (p, a, b), `out` to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_rotate(out: *mut f32, args: *const f32, angle: f32) {
    // SAFETY: see the function docs.
    unsafe { put3(out, math::rotate(get3(args), angle, get3(args.add(3)), get3(args.add(6)))) }
}
/// `distance(a, b, q)`: from q to the segment a-b (stdosl.h), as the
/// interpreter computes it.
///
/// # Safety
/// `args` points to 3 triples.
pub unsafe extern "C" fn nimbus_distance_segment(args: *const f32) -> f32 {
    // SAFETY: see the function docs.
    let (a, b, q) = unsafe { (get3(args), get3(args.add(3)), get3(args.add(6))) };
    let sub = |x: [f32; 3], y: [f32; 3]| [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
    let d = sub(b, a);
    let dd = math::dot(d, d);
    if dd == 0.0 {
        math::length(sub(q, a))
    } else {
        let t = math::clamp(math::div(math::dot(sub(q, a), d), dd), 0.0, 1.0);
        let c = [a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]];
        math::length(sub(q, c))
    }
}

// ---------------------------------------------------------------------------
// Matrices (row-major, OSL's row-vector convention).

/// # Safety
/// `m` points to 16 readable `f32`s.
pub unsafe extern "C" fn nimbus_determinant(m: *const f32) -> f32 {
    // SAFETY: see the function docs.
    unsafe { math::determinant(&get16(m)) }
}
/// # Safety
/// `m` points to 16 readable, `out` to 16 writable `f32`s (may be equal).
pub unsafe extern "C" fn nimbus_inverse(out: *mut f32, m: *const f32) {
    // SAFETY: see the function docs; the read completes before the write.
    unsafe { put16(out, math::inverse(&get16(m))) }
}
/// # Safety
/// As [`nimbus_inverse`].
pub unsafe extern "C" fn nimbus_transpose(out: *mut f32, m: *const f32) {
    // SAFETY: see the function docs; the read completes before the write.
    unsafe { put16(out, math::transpose(&get16(m))) }
}
/// `transform(M, x)`: `what` 0 for a point, 1 a vector, 2 a normal.
///
/// # Safety
/// `m` points to 16 readable `f32`s, `out` to 3 writable `f32`s.
pub unsafe extern "C" fn nimbus_transform(out: *mut f32, m: *const f32, what: i32, x: f32, y: f32, z: f32) {
    // SAFETY: see the function docs.
    unsafe {
        let m = get16(m);
        let v = match what {
            0 => math::transform_point(&m, [x, y, z]),
            2 => math::transform_normal(&m, [x, y, z]),
            _ => math::transform_vector(&m, [x, y, z]),
        };
        put3(out, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for k in KINDS {
            assert_eq!(kind(noise_code(k)), Some(k));
        }
        for b in BASES {
            assert_eq!(basis(basis_code(b)), b);
        }
        for s in SPACES {
            assert_eq!(space(space_code(s)), Some(s));
        }
        assert_eq!(kind(UNKNOWN), None);
        assert_eq!(kind(99), None);
        assert_eq!(nimbus_noise3(UNKNOWN, 0.3, 0.4, 0.5), 0.0);
    }

    #[test]
    fn shims_call_the_library() {
        let p = [0.3f32, 1.7, -2.2];
        let k = noise_code(NoiseKind::Perlin);
        assert_eq!(nimbus_noise3(k, p[0], p[1], p[2]).to_bits(), n::perlin3(p).to_bits());
        assert_eq!(nimbus_perlin3(p[0], p[1], p[2]).to_bits(), n::perlin3(p).to_bits());
        let mut out = [0f32; 3];
        // SAFETY: `out` has 3 floats.
        unsafe { nimbus_vpnoise3(out.as_mut_ptr(), k, p[0], p[1], p[2], 2.0, 3.0, 4.0) };
        assert_eq!(out, n::vpnoise3(NoiseKind::Perlin, p, [2.0, 3.0, 4.0]));
        let knots = [0.0f32, 10.0, 20.0, 5.0];
        // SAFETY: 4 knots.
        let s = unsafe { nimbus_spline(basis_code(Basis::CatmullRom), 0.4, knots.as_ptr(), 4) };
        assert_eq!(s, sp::spline(Basis::CatmullRom, 0.4, &knots));
        // A zero count reads nothing.
        // SAFETY: no knots are read.
        let s = unsafe { nimbus_spline(basis_code(Basis::Linear), 0.4, std::ptr::null(), 0) };
        assert_eq!(s, sp::spline(Basis::Linear, 0.4, &[]));
        assert_eq!(nimbus_mod_i(-7, 3), -1);
        assert_eq!(nimbus_mod_i(7, 0), 7);
        assert_eq!(nimbus_fmod_i(7, 0), 0);
    }
}
