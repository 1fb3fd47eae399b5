//! OSL's math: the "safe" scalar operations, pattern functions, geometry,
//! and 4x4 matrices, each as OSL defines it.
//!
//! Sources (cited per function): OSL `src/shaders/stdosl.h` (functions OSL
//! writes in OSL itself: `mod`, `clamp`, `mix`, `hypot`, `linearstep`,
//! `smooth_linearstep`, `reflect`, `refract`, `faceforward`, `fresnel`,
//! `rotate`), OSL `src/liboslexec/opmath*.cpp` / `llvm_ops.cpp` (which call
//! OpenImageIO `fmath.h`: `safe_sqrt`, `safe_inversesqrt`, `safe_log*`,
//! `safe_pow`, `safe_acos`, `safe_asin`, `safe_fmod`, `safe_div`,
//! `smoothstep`, `fast_logb`), OSL `Imathx.h` (`robust_multVecMatrix`) and
//! Imath `ImathMatrix.h` (`gjInverse`, `determinant`, `multDirMatrix`).
//!
//! Conventions and invariants:
//! - Matrices are `[f32; 16]`, row-major (`m[4*row + col]`), and points are
//!   row vectors: `p' = p * M`, as in OSL/Imath. Translation is row 3.
//! - Nothing here panics or produces NaN/Inf from finite inputs where OSL's
//!   safe versions avoid it: division and modulo by zero give 0 (int and
//!   float), logs clamp their argument to [FLT_MIN, FLT_MAX], square roots
//!   of negatives give 0, `pow` of out-of-domain arguments gives 0, `acos`/
//!   `asin` clamp, a singular matrix inverts to the identity (Imath's answer
//!   without exceptions). NaN inputs propagate where OSL's would.
//! - Integer arithmetic wraps (OSL/C leave `INT_MIN / -1` undefined).

/// A 4x4 row-major matrix.
pub type Mat4 = [f32; 16];
/// A point, vector, normal or colour.
pub type Vec3 = [f32; 3];

/// The identity matrix.
pub const IDENTITY: Mat4 = [
    1.0, 0.0, 0.0, 0.0, //
    0.0, 1.0, 0.0, 0.0, //
    0.0, 0.0, 1.0, 0.0, //
    0.0, 0.0, 0.0, 1.0,
];

// ---------------------------------------------------------------------------
// Safe arithmetic.

/// Float `a / b`; 0 when `b == 0` (OSL `safe_div`, used for every `/`).
#[inline]
pub fn div(a: f32, b: f32) -> f32 {
    if b != 0.0 { a / b } else { 0.0 }
}

/// Int `a / b` truncating; 0 when `b == 0`; wraps on `i32::MIN / -1`.
#[inline]
pub fn div_i(a: i32, b: i32) -> i32 {
    if b != 0 { a.wrapping_div(b) } else { 0 }
}

/// Int `a % b` (C remainder, sign of `a`); 0 when `b == 0`.
#[inline]
pub fn rem_i(a: i32, b: i32) -> i32 {
    if b != 0 { a.wrapping_rem(b) } else { 0 }
}

/// `fmod(a, b)` and float `%`: C `fmod`, 0 when `b == 0` (OIIO
/// `safe_fmod`).
#[inline]
pub fn fmod(a: f32, b: f32) -> f32 {
    if b != 0.0 { a % b } else { 0.0 }
}

/// OSL `mod(a, b) = a - b*floor(a/b)` (stdosl.h), with OSL's safe division,
/// so `mod(a, 0) = a`. The result has the sign of `b`.
#[inline]
pub fn mod_f(a: f32, b: f32) -> f32 {
    a - b * div(a, b).floor()
}

/// OSL's int `mod(a, b) = a - b*(int)floor(a/b)` (stdosl.h). `a/b` is int
/// division (truncating, safe), so this is the C remainder, not a floored
/// modulo: `mod(-7, 3) == -1` in OSL. The float round trip of the quotient
/// is kept (it matters only beyond 2^24).
#[inline]
pub fn mod_i(a: i32, b: i32) -> i32 {
    let q = (div_i(a, b) as f32).floor() as i32;
    a.wrapping_sub(b.wrapping_mul(q))
}

/// OIIO `safe_sqrt`: `x >= 0 ? sqrt(x) : 0` (so NaN gives 0).
#[inline]
pub fn sqrt(x: f32) -> f32 {
    if x >= 0.0 { x.sqrt() } else { 0.0 }
}

/// OIIO `safe_inversesqrt`: `x > 0 ? 1/sqrt(x) : 0`.
#[inline]
pub fn inversesqrt(x: f32) -> f32 {
    if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 }
}

/// The clamp OIIO's `safe_log*` apply: [FLT_MIN, FLT_MAX] (NaN passes).
#[inline]
fn log_domain(x: f32) -> f32 {
    x.clamp(f32::MIN_POSITIVE, f32::MAX)
}

/// OIIO `safe_log`: natural log of the argument clamped to
/// [FLT_MIN, FLT_MAX], so `log(0) = log(FLT_MIN) ~ -87.34`.
#[inline]
pub fn log(x: f32) -> f32 {
    log_domain(x).ln()
}

/// OIIO `safe_log2`.
#[inline]
pub fn log2(x: f32) -> f32 {
    log_domain(x).log2()
}

/// OIIO `safe_log10`.
#[inline]
pub fn log10(x: f32) -> f32 {
    log_domain(x).log10()
}

/// OSL `log(a, b) = log(a)/log(b)` (stdosl.h), safe division.
#[inline]
pub fn log_base(a: f32, b: f32) -> f32 {
    div(log(a), log(b))
}

/// OSL `logb` (OIIO `fast_logb`): the unbiased exponent of `|x|` clamped to
/// [FLT_MIN, FLT_MAX], as a float; denormals and 0 give -126.
#[inline]
pub fn logb(x: f32) -> f32 {
    let x = log_domain(x.abs());
    ((x.to_bits() >> 23) as i32 - 127) as f32
}

/// OIIO `safe_pow`: `y == 0 -> 1`, `x == 0 -> 0`, negative `x` with a
/// non-integer `y -> 0`, and the result clamped to ±FLT_MAX.
#[inline]
pub fn pow(x: f32, y: f32) -> f32 {
    if y == 0.0 {
        return 1.0;
    }
    if x == 0.0 {
        return 0.0;
    }
    if x < 0.0 && y != y.floor() {
        return 0.0;
    }
    let r = x.powf(y);
    r.clamp(-f32::MAX, f32::MAX)
}

/// OIIO `safe_acos`: clamps to the domain (`x <= -1 -> pi`, `x >= 1 -> 0`).
#[inline]
pub fn acos(x: f32) -> f32 {
    if x <= -1.0 {
        std::f32::consts::PI
    } else if x >= 1.0 {
        0.0
    } else {
        x.acos()
    }
}

/// OIIO `safe_asin`: clamps to the domain (±pi/2).
#[inline]
pub fn asin(x: f32) -> f32 {
    if x <= -1.0 {
        -std::f32::consts::FRAC_PI_2
    } else if x >= 1.0 {
        std::f32::consts::FRAC_PI_2
    } else {
        x.asin()
    }
}

/// OSL `sign`: -1, 0 or 1 (NaN gives 1, as OSL's `x < 0 ? -1 : x == 0 ?
/// 0 : 1`).
#[inline]
pub fn sign(x: f32) -> f32 {
    if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        1.0
    }
}

/// OSL `round` (C `roundf`): halves round away from zero.
#[inline]
pub fn round(x: f32) -> f32 {
    x.round()
}

/// OSL `hypot(a, b) = sqrt(a*a + b*b)` (stdosl.h, not C `hypot`).
#[inline]
pub fn hypot(a: f32, b: f32) -> f32 {
    sqrt(a * a + b * b)
}

/// OSL `hypot(a, b, c) = sqrt(a*a + b*b + c*c)`.
#[inline]
pub fn hypot3(a: f32, b: f32, c: f32) -> f32 {
    sqrt(a * a + b * b + c * c)
}

/// `isnan(x)` as OSL's int.
#[inline]
pub fn isnan(x: f32) -> i32 {
    x.is_nan() as i32
}

/// `isinf(x)` as OSL's int.
#[inline]
pub fn isinf(x: f32) -> i32 {
    x.is_infinite() as i32
}

/// `isfinite(x)` as OSL's int.
#[inline]
pub fn isfinite(x: f32) -> i32 {
    x.is_finite() as i32
}

// erf/erfc: OSL calls C `erff`/`erfcf`. Rust's std has no erf, so: the
// Maclaurin series for |x| < 0.5 (relative error < 1e-15 after 12 terms,
// since each term shrinks by >= 4x) and Numerical Recipes' Chebyshev fit
// of erfc (fractional error < 1.2e-7 everywhere) otherwise, in f64.

fn erf_series(x: f64) -> f64 {
    // 2/sqrt(pi) * sum_n (-1)^n x^(2n+1) / (n! (2n+1))
    let x2 = x * x;
    let mut term = x;
    let mut sum = x;
    for n in 1..16 {
        term *= -x2 / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    sum * std::f64::consts::FRAC_2_SQRT_PI
}

fn erfc_cheb(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let ans = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 { ans } else { 2.0 - ans }
}

/// The error function (to f32 precision; see the note above).
pub fn erf(x: f32) -> f32 {
    let x = x as f64;
    if x.is_nan() {
        return f32::NAN;
    }
    if x.abs() < 0.5 { erf_series(x) as f32 } else { (1.0 - erfc_cheb(x)) as f32 }
}

/// The complementary error function, with relative accuracy in the tail.
pub fn erfc(x: f32) -> f32 {
    let x = x as f64;
    if x.is_nan() {
        return f32::NAN;
    }
    if x.abs() < 0.5 { (1.0 - erf_series(x)) as f32 } else { erfc_cheb(x) as f32 }
}

// ---------------------------------------------------------------------------
// Pattern functions.

/// OSL `step(edge, x)`: `x < edge ? 0 : 1`.
#[inline]
pub fn step(edge: f32, x: f32) -> f32 {
    if x < edge { 0.0 } else { 1.0 }
}

/// OIIO `smoothstep`: 0 below `e0`, 1 at or above `e1`, else the cubic
/// `(3 - 2t) t^2` with `t = (x - e0)/(e1 - e0)`. Coincident edges act as a
/// step (no division by zero).
#[inline]
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    if x < e0 {
        0.0
    } else if x >= e1 {
        1.0
    } else {
        let t = (x - e0) / (e1 - e0);
        (3.0 - 2.0 * t) * (t * t)
    }
}

/// OSL `clamp(x, lo, hi) = max(min(x, hi), lo)` (stdosl.h).
#[inline]
pub fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    x.min(hi).max(lo)
}

/// OSL's int `clamp`.
#[inline]
pub fn clamp_i(x: i32, lo: i32, hi: i32) -> i32 {
    x.min(hi).max(lo)
}

/// OSL `mix(x, y, a) = x*(1-a) + y*a`.
#[inline]
pub fn mix(x: f32, y: f32, a: f32) -> f32 {
    x * (1.0 - a) + y * a
}

/// OSL `linearstep` (stdosl.h): a clamped ramp from `e0` to `e1`; coincident
/// edges act as `step(e0, x)`.
#[inline]
pub fn linearstep(e0: f32, e1: f32, x: f32) -> f32 {
    if e0 != e1 {
        let xc = clamp(x, e0, e1);
        div(xc - e0, e1 - e0)
    } else {
        step(e0, x)
    }
}

/// OSL `smooth_linearstep(e0, e1, x, eps)` (stdosl.h): `linearstep` with
/// its corners rounded by quadratic ramps of half-width `eps`.
pub fn smooth_linearstep(e0: f32, e1: f32, x_: f32, eps_: f32) -> f32 {
    if e0 == e1 {
        return step(e0, x_);
    }
    let rampup = |x: f32, r: f32| div(0.5, r) * x * x;
    let width_inv = div(1.0, e1 - e0);
    let eps = eps_ * width_inv;
    let x = (x_ - e0) * width_inv;
    if x <= -eps {
        0.0
    } else if x >= eps && x <= 1.0 - eps {
        x
    } else if x >= 1.0 + eps {
        1.0
    } else if x < eps {
        rampup(x + eps, 2.0 * eps)
    } else {
        1.0 - rampup(1.0 + eps - x, 2.0 * eps)
    }
}

// ---------------------------------------------------------------------------
// Geometry.

#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline]
pub fn length(v: Vec3) -> f32 {
    dot(v, v).sqrt()
}

#[inline]
pub fn distance(a: Vec3, b: Vec3) -> f32 {
    length(sub(a, b))
}

/// `normalize(v)`; the zero vector stays zero (Imath `normalized`).
#[inline]
pub fn normalize(v: Vec3) -> Vec3 {
    let l = length(v);
    if l == 0.0 { [0.0; 3] } else { [v[0] / l, v[1] / l, v[2] / l] }
}

#[inline]
fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn scale(v: Vec3, s: f32) -> Vec3 {
    [v[0] * s, v[1] * s, v[2] * s]
}

/// OSL `reflect(I, N) = I - 2*dot(N, I)*N` (stdosl.h).
#[inline]
pub fn reflect(i: Vec3, n: Vec3) -> Vec3 {
    sub(i, scale(n, 2.0 * dot(n, i)))
}

/// OSL `refract(I, N, eta)` (stdosl.h): zero on total internal reflection.
#[inline]
pub fn refract(i: Vec3, n: Vec3, eta: f32) -> Vec3 {
    let idotn = dot(i, n);
    let k = 1.0 - eta * eta * (1.0 - idotn * idotn);
    if k < 0.0 { [0.0; 3] } else { sub(scale(i, eta), scale(n, eta * idotn + sqrt(k))) }
}

/// OSL `faceforward(N, I, Nref)`: `-N` if `dot(I, Nref) > 0`, else `N`.
/// (The 2-argument form passes the geometric normal `Ng` as `Nref`.)
#[inline]
pub fn faceforward(n: Vec3, i: Vec3, nref: Vec3) -> Vec3 {
    if dot(i, nref) > 0.0 { [-n[0], -n[1], -n[2]] } else { n }
}

/// Outputs of OSL's `fresnel(I, N, eta, Kr, Kt, R, T)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fresnel {
    pub kr: f32,
    pub kt: f32,
    pub r: Vec3,
    pub t: Vec3,
}

/// OSL `fresnel` (stdosl.h): unpolarized dielectric reflectance `Kr`,
/// transmittance `Kt = (1 - Kr) eta^2`, and the reflected/refracted
/// directions; total internal reflection gives `Kr = 1, Kt = 0, T = 0`.
pub fn fresnel(i: Vec3, n: Vec3, eta: f32) -> Fresnel {
    let sqr = |x: f32| x * x;
    let c = dot(i, n).abs();
    let r = reflect(i, n);
    let g = div(1.0, sqr(eta)) - 1.0 + c * c;
    if g >= 0.0 {
        let g = sqrt(g);
        let beta = g - c;
        let mut f = div(c * (g + c) - 1.0, c * beta + 1.0);
        f = 0.5 * (1.0 + sqr(f));
        f *= sqr(div(beta, g + c));
        Fresnel { kr: f, kt: (1.0 - f) * eta * eta, r, t: refract(i, n, eta) }
    } else {
        Fresnel { kr: 1.0, kt: 0.0, r, t: [0.0; 3] }
    }
}

/// OSL `rotate(p, angle, a, b)` (stdosl.h): rotate point `p` by `angle`
/// radians about the axis through `a` and `b` (right-handed about b - a).
pub fn rotate(p: Vec3, angle: f32, a: Vec3, b: Vec3) -> Vec3 {
    let axis = normalize(sub(b, a));
    let (sinang, cosang) = angle.sin_cos();
    let cosang1 = 1.0 - cosang;
    let [x, y, z] = axis;
    let m: Mat4 = [
        x * x + (1.0 - x * x) * cosang,
        x * y * cosang1 + z * sinang,
        x * z * cosang1 - y * sinang,
        0.0,
        x * y * cosang1 - z * sinang,
        y * y + (1.0 - y * y) * cosang,
        y * z * cosang1 + x * sinang,
        0.0,
        x * z * cosang1 + y * sinang,
        y * z * cosang1 - x * sinang,
        z * z + (1.0 - z * z) * cosang,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
    ];
    let v = transform_vector(&m, sub(p, a));
    [v[0] + a[0], v[1] + a[1], v[2] + a[2]]
}

// ---------------------------------------------------------------------------
// Matrices (row-major, row vectors).

#[inline(always)]
fn at(m: &Mat4, r: usize, c: usize) -> f32 {
    m[4 * r + c]
}

/// `a * b` (Imath order: `p * (a*b) == (p*a) * b`).
pub fn mat_mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[4 * r + c] = at(a, r, 0) * at(b, 0, c)
                + at(a, r, 1) * at(b, 1, c)
                + at(a, r, 2) * at(b, 2, c)
                + at(a, r, 3) * at(b, 3, c);
        }
    }
    out
}

/// Transpose.
pub fn transpose(m: &Mat4) -> Mat4 {
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[4 * c + r] = at(m, r, c);
        }
    }
    out
}

fn minor3(m: &Mat4, r: [usize; 3], c: [usize; 3]) -> f32 {
    at(m, r[0], c[0]) * (at(m, r[1], c[1]) * at(m, r[2], c[2]) - at(m, r[1], c[2]) * at(m, r[2], c[1]))
        + at(m, r[0], c[1]) * (at(m, r[1], c[2]) * at(m, r[2], c[0]) - at(m, r[1], c[0]) * at(m, r[2], c[2]))
        + at(m, r[0], c[2]) * (at(m, r[1], c[0]) * at(m, r[2], c[1]) - at(m, r[1], c[1]) * at(m, r[2], c[0]))
}

/// Determinant (Imath: expansion along the last column).
pub fn determinant(m: &Mat4) -> f32 {
    let c = [0, 1, 2];
    let mut sum = 0.0;
    if at(m, 0, 3) != 0.0 {
        sum -= at(m, 0, 3) * minor3(m, [1, 2, 3], c);
    }
    if at(m, 1, 3) != 0.0 {
        sum += at(m, 1, 3) * minor3(m, [0, 2, 3], c);
    }
    if at(m, 2, 3) != 0.0 {
        sum -= at(m, 2, 3) * minor3(m, [0, 1, 3], c);
    }
    if at(m, 3, 3) != 0.0 {
        sum += at(m, 3, 3) * minor3(m, [0, 1, 2], c);
    }
    sum
}

/// Inverse by Gauss-Jordan elimination with partial pivoting (Imath
/// `gjInverse`). A singular matrix (a zero pivot) gives the identity, as
/// Imath does when not asked to throw. (Imath's `inverse()` takes a
/// cofactor shortcut for affine matrices; results agree up to rounding.)
pub fn inverse(m: &Mat4) -> Mat4 {
    let mut t = *m;
    let mut s = IDENTITY;
    let swap_rows = |x: &mut Mat4, a: usize, b: usize| {
        for k in 0..4 {
            x.swap(4 * a + k, 4 * b + k);
        }
    };
    for i in 0..3 {
        let mut pivot = i;
        let mut pivotsize = t[4 * i + i].abs();
        for j in i + 1..4 {
            let tmp = t[4 * j + i].abs();
            if tmp > pivotsize {
                pivot = j;
                pivotsize = tmp;
            }
        }
        if pivotsize == 0.0 {
            return IDENTITY;
        }
        if pivot != i {
            swap_rows(&mut t, i, pivot);
            swap_rows(&mut s, i, pivot);
        }
        for j in i + 1..4 {
            let f = t[4 * j + i] / t[4 * i + i];
            for k in 0..4 {
                t[4 * j + k] -= f * t[4 * i + k];
                s[4 * j + k] -= f * s[4 * i + k];
            }
        }
    }
    for i in (0..4).rev() {
        let f = t[4 * i + i];
        if f == 0.0 {
            return IDENTITY;
        }
        for j in 0..4 {
            t[4 * i + j] /= f;
            s[4 * i + j] /= f;
        }
        for j in 0..i {
            let f = t[4 * j + i];
            for k in 0..4 {
                t[4 * j + k] -= f * t[4 * i + k];
                s[4 * j + k] -= f * s[4 * i + k];
            }
        }
    }
    s
}

/// OSL matrix division `a / b = a * inverse(b)`.
pub fn mat_div(a: &Mat4, b: &Mat4) -> Mat4 {
    mat_mul(a, &inverse(b))
}

/// `transform(M, point)`: `p * M` with the homogeneous divide (OSL
/// `robust_multVecMatrix`: a zero `w` gives the origin instead of Inf).
pub fn transform_point(m: &Mat4, p: Vec3) -> Vec3 {
    let [x, y, z] = p;
    let a = x * at(m, 0, 0) + y * at(m, 1, 0) + z * at(m, 2, 0) + at(m, 3, 0);
    let b = x * at(m, 0, 1) + y * at(m, 1, 1) + z * at(m, 2, 1) + at(m, 3, 1);
    let c = x * at(m, 0, 2) + y * at(m, 1, 2) + z * at(m, 2, 2) + at(m, 3, 2);
    let w = x * at(m, 0, 3) + y * at(m, 1, 3) + z * at(m, 2, 3) + at(m, 3, 3);
    if w != 0.0 { [a / w, b / w, c / w] } else { [0.0; 3] }
}

/// `transform(M, vector)`: the upper 3x3 only (Imath `multDirMatrix`).
pub fn transform_vector(m: &Mat4, v: Vec3) -> Vec3 {
    let [x, y, z] = v;
    [0, 1, 2].map(|c| x * at(m, 0, c) + y * at(m, 1, c) + z * at(m, 2, c))
}

/// `transform(M, normal)`: by the inverse transpose, so normals stay
/// perpendicular to transformed surfaces.
pub fn transform_normal(m: &Mat4, n: Vec3) -> Vec3 {
    transform_vector(&transpose(&inverse(m)), n)
}
