//! OSL's math semantics: safe operations at edge inputs, pattern functions,
//! geometry, and matrices (checked against analytic answers).

use nimbus_lang_exec::library::math::{self as m, IDENTITY, Mat4};

const NAN: f32 = f32::NAN;
const INF: f32 = f32::INFINITY;

#[test]
fn division_and_modulo_by_zero_give_zero() {
    assert_eq!(m::div(5.0, 0.0), 0.0);
    assert_eq!(m::div(-5.0, -0.0), 0.0);
    assert_eq!(m::div(0.0, 0.0), 0.0);
    assert_eq!(m::div(7.0, 2.0), 3.5);
    assert_eq!(m::div_i(7, 0), 0);
    assert_eq!(m::div_i(-7, 2), -3);
    assert_eq!(m::div_i(i32::MIN, -1), i32::MIN); // wraps, no panic
    assert_eq!(m::rem_i(7, 0), 0);
    assert_eq!(m::rem_i(-7, 3), -1);
    assert_eq!(m::rem_i(i32::MIN, -1), 0);
    assert_eq!(m::fmod(7.5, 0.0), 0.0);
    assert_eq!(m::fmod(-7.5, 2.0), -1.5);
    assert_eq!(m::fmod(7.5, -2.0), 1.5);
}

#[test]
fn osl_mod_is_floored_for_floats_and_truncated_for_ints() {
    assert_eq!(m::mod_f(-7.5, 2.0), 0.5);
    assert_eq!(m::mod_f(7.5, -2.0), -0.5);
    assert_eq!(m::mod_f(5.0, 0.0), 5.0); // a - 0*floor(0)
    assert_eq!(m::mod_f(6.0, 3.0), 0.0);
    // Int mod goes through int division: OSL's mod(-7, 3) is -1.
    assert_eq!(m::mod_i(-7, 3), -1);
    assert_eq!(m::mod_i(7, 3), 1);
    assert_eq!(m::mod_i(7, 0), 7);
    assert_eq!(m::mod_i(i32::MIN, -1), 0); // wraps, no panic
}

#[test]
fn domain_errors_are_clamped() {
    assert_eq!(m::sqrt(-4.0), 0.0);
    assert_eq!(m::sqrt(4.0), 2.0);
    assert_eq!(m::sqrt(-0.0), -0.0);
    assert_eq!(m::sqrt(NAN), 0.0); // OIIO: `x >= 0 ? sqrt(x) : 0`
    assert_eq!(m::inversesqrt(0.0), 0.0);
    assert_eq!(m::inversesqrt(-1.0), 0.0);
    assert_eq!(m::inversesqrt(4.0), 0.5);
    let log_min = f32::MIN_POSITIVE.ln();
    assert_eq!(m::log(0.0), log_min);
    assert_eq!(m::log(-3.0), log_min);
    assert_eq!(m::log(INF), f32::MAX.ln());
    assert!((m::log(std::f32::consts::E) - 1.0).abs() < 1e-7);
    assert_eq!(m::log2(8.0), 3.0);
    assert_eq!(m::log2(0.0), -126.0);
    assert_eq!(m::log10(1000.0), 3.0);
    assert!((m::log_base(8.0, 2.0) - 3.0).abs() < 1e-6);
    assert_eq!(m::log_base(8.0, 1.0), 0.0); // division by log(1) = 0
    assert_eq!(m::logb(8.0), 3.0);
    assert_eq!(m::logb(-0.3), -2.0);
    assert_eq!(m::logb(0.0), -126.0);
    assert_eq!(m::acos(2.0), 0.0);
    assert_eq!(m::acos(-2.0), std::f32::consts::PI);
    assert_eq!(m::asin(5.0), std::f32::consts::FRAC_PI_2);
    assert_eq!(m::asin(-5.0), -std::f32::consts::FRAC_PI_2);
    assert!((m::acos(0.5) - std::f32::consts::FRAC_PI_3).abs() < 1e-6);
}

#[test]
fn safe_pow_cases() {
    assert_eq!(m::pow(0.0, 0.0), 1.0);
    assert_eq!(m::pow(NAN, 0.0), 1.0);
    assert_eq!(m::pow(0.0, -2.0), 0.0); // not Inf
    assert_eq!(m::pow(-8.0, 1.0 / 3.0), 0.0); // not NaN
    assert_eq!(m::pow(-2.0, 3.0), -8.0);
    assert_eq!(m::pow(-2.0, 2.0), 4.0);
    assert_eq!(m::pow(10.0, 100.0), f32::MAX); // clamped, not Inf
    assert_eq!(m::pow(2.0, 0.5), 2f32.sqrt());
}

#[test]
fn sign_round_and_classification() {
    assert_eq!(m::sign(-3.0), -1.0);
    assert_eq!(m::sign(0.0), 0.0);
    assert_eq!(m::sign(-0.0), 0.0);
    assert_eq!(m::sign(2.0), 1.0);
    assert_eq!(m::sign(NAN), 1.0);
    assert_eq!(m::round(2.5), 3.0);
    assert_eq!(m::round(-2.5), -3.0);
    assert_eq!(m::round(0.49999997), 0.0);
    assert_eq!(m::round(-0.5), -1.0);
    assert_eq!((m::isnan(NAN), m::isnan(1.0)), (1, 0));
    assert_eq!((m::isinf(-INF), m::isinf(NAN)), (1, 0));
    assert_eq!((m::isfinite(1.0), m::isfinite(INF), m::isfinite(NAN)), (1, 0, 0));
    assert_eq!(m::hypot(3.0, 4.0), 5.0);
    assert_eq!(m::hypot3(2.0, 3.0, 6.0), 7.0);
}

#[test]
fn erf_matches_reference_values() {
    // Reference values (to double precision) from standard tables.
    let cases: [(f32, f64, f64); 8] = [
        (0.0, 0.0, 1.0),
        (1e-4, 1.1283791633342e-4, 0.99988716208366),
        (0.25, 0.27632639016823696, 0.723673609831763),
        (0.5, 0.5204998778130465, 0.4795001221869535),
        (1.0, 0.8427007929497149, 0.15729920705028513),
        (2.0, 0.9953222650189527, 0.004677734981047266),
        (3.0, 0.9999779095030014, 2.209049699858544e-05),
        (5.0, 1.0, 1.537_459_794_428_035e-12),
    ];
    for (x, erf, erfc) in cases {
        let e = m::erf(x) as f64;
        let c = m::erfc(x) as f64;
        assert!((e - erf).abs() <= 2e-7 * erf.abs().max(1e-30) + 1e-12, "erf({x}) = {e}, want {erf}");
        assert!((c - erfc).abs() <= 3e-7 * erfc, "erfc({x}) = {c}, want {erfc}");
        // Odd / reflection symmetry.
        assert_eq!(m::erf(-x), -m::erf(x));
        assert!((m::erfc(-x) as f64 - (2.0 - erfc)).abs() < 3e-7);
    }
    assert!(m::erf(NAN).is_nan());
    assert_eq!(m::erf(INF), 1.0);
    assert_eq!(m::erfc(INF), 0.0);
}

#[test]
fn step_smoothstep_linearstep() {
    assert_eq!(m::step(1.0, 0.999), 0.0);
    assert_eq!(m::step(1.0, 1.0), 1.0);
    assert_eq!(m::smoothstep(0.0, 1.0, -1.0), 0.0);
    assert_eq!(m::smoothstep(0.0, 1.0, 1.0), 1.0);
    assert_eq!(m::smoothstep(0.0, 1.0, 0.5), 0.5);
    assert_eq!(m::smoothstep(0.0, 2.0, 0.5), (3.0 - 2.0 * 0.25) * 0.0625);
    // Coincident edges: a step, no NaN.
    assert_eq!(m::smoothstep(1.0, 1.0, 0.5), 0.0);
    assert_eq!(m::smoothstep(1.0, 1.0, 1.0), 1.0);
    assert_eq!(m::linearstep(0.0, 4.0, 1.0), 0.25);
    assert_eq!(m::linearstep(0.0, 4.0, -1.0), 0.0);
    assert_eq!(m::linearstep(0.0, 4.0, 9.0), 1.0);
    assert_eq!(m::linearstep(2.0, 2.0, 1.0), 0.0);
    assert_eq!(m::linearstep(2.0, 2.0, 2.0), 1.0);
    assert_eq!(m::mix(2.0, 4.0, 0.25), 2.5);
    assert_eq!(m::clamp(5.0, 0.0, 1.0), 1.0);
    assert_eq!(m::clamp(-5.0, 0.0, 1.0), 0.0);
    assert_eq!(m::clamp_i(7, 0, 3), 3);
}

/// smooth_linearstep equals linearstep away from the corners, is continuous
/// everywhere (steps of 1e-4 change it by < 2e-4 with eps = 0.1), and stays
/// in [0, 1].
#[test]
fn smooth_linearstep_properties() {
    let (e0, e1, eps) = (1.0, 3.0, 0.1);
    assert_eq!(m::smooth_linearstep(e0, e1, 2.0, eps), m::linearstep(e0, e1, 2.0));
    assert_eq!(m::smooth_linearstep(e0, e1, 0.0, eps), 0.0);
    assert_eq!(m::smooth_linearstep(e0, e1, 4.0, eps), 1.0);
    let mut last = m::smooth_linearstep(e0, e1, 0.5, eps);
    let mut x = 0.5f32;
    while x < 3.5 {
        x += 1e-4;
        let v = m::smooth_linearstep(e0, e1, x, eps);
        assert!((0.0..=1.0).contains(&v));
        assert!((v - last).abs() < 2e-4, "jump at {x}: {last} -> {v}");
        assert!(v >= last - 1e-7, "not monotonic at {x}");
        last = v;
    }
    assert_eq!(m::smooth_linearstep(2.0, 2.0, 2.0, eps), 1.0);
}

#[test]
fn reflect_refract_faceforward() {
    let n = [0.0, 0.0, 1.0];
    let i = m::normalize([1.0, 0.0, -1.0]);
    let r = m::reflect(i, n);
    assert!((r[0] - i[0]).abs() < 1e-7 && (r[2] + i[2]).abs() < 1e-7);
    // Snell: sin(t) = eta sin(i); eta = 1 gives the same direction.
    let t = m::refract(i, n, 1.0);
    assert!((0..3).all(|k| (t[k] - i[k]).abs() < 1e-6), "{t:?}");
    let eta = 1.0 / 1.5;
    let t = m::refract(i, n, eta);
    let sin_t = (t[0] * t[0] + t[1] * t[1]).sqrt() / m::length(t);
    assert!((sin_t - eta * i[0]).abs() < 1e-6);
    // Total internal reflection from the dense side.
    assert_eq!(m::refract(i, n, 1.5), [0.0; 3]);
    assert_eq!(m::faceforward(n, [0.0, 0.0, 1.0], n), [-0.0, -0.0, -1.0]);
    assert_eq!(m::faceforward(n, [0.0, 0.0, -1.0], n), n);
}

#[test]
fn fresnel_known_answers() {
    let n = [0.0, 0.0, 1.0];
    // Normal incidence: Kr = ((1 - eta)/(1 + eta))^2 = 0.04 for eta = 1/1.5.
    let eta = 1.0 / 1.5;
    let f = m::fresnel([0.0, 0.0, -1.0], n, eta);
    assert!((f.kr - 0.04).abs() < 1e-6, "{f:?}");
    // Energy: Kr + Kt/eta^2 = 1.
    for deg in [0.0f32, 20.0, 45.0, 70.0, 89.0] {
        let a = deg.to_radians();
        let i = [a.sin(), 0.0, -a.cos()];
        let f = m::fresnel(i, n, eta);
        assert!((f.kr + f.kt / (eta * eta) - 1.0).abs() < 1e-5);
        assert_eq!(f.r, m::reflect(i, n));
        assert_eq!(f.t, m::refract(i, n, eta));
    }
    // Total internal reflection.
    let a = 60f32.to_radians();
    let f = m::fresnel([a.sin(), 0.0, -a.cos()], n, 1.5);
    assert_eq!((f.kr, f.kt, f.t), (1.0, 0.0, [0.0; 3]));
}

#[test]
fn rotate_about_an_axis() {
    let p = m::rotate([1.0, 0.0, 5.0], std::f32::consts::FRAC_PI_2, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    // Right-handed about +z: x goes to y.
    assert!((p[0]).abs() < 1e-6 && (p[1] - 1.0).abs() < 1e-6 && (p[2] - 5.0).abs() < 1e-6, "{p:?}");
    // An axis through (1,1,0): that point is fixed.
    let q = m::rotate([1.0, 1.0, 0.0], 1.0, [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]);
    assert_eq!(q, [1.0, 1.0, 0.0]);
}

fn rng_mat(seed: &mut u32) -> Mat4 {
    let mut next = || {
        *seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
        (*seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
    };
    let mut a = [0.0; 16];
    for (k, v) in a.iter_mut().enumerate() {
        // Diagonally dominant, so well conditioned.
        *v = next() + if k % 5 == 0 { 4.0 } else { 0.0 };
    }
    a
}

fn close_mat(a: &Mat4, b: &Mat4, tol: f32) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn matrix_inverse_determinant_transpose() {
    let mut seed = 7u32;
    for _ in 0..200 {
        let a = rng_mat(&mut seed);
        let b = rng_mat(&mut seed);
        let ai = m::inverse(&a);
        assert!(close_mat(&m::mat_mul(&ai, &a), &IDENTITY, 1e-5));
        assert!(close_mat(&m::mat_mul(&a, &ai), &IDENTITY, 1e-5));
        let dab = m::determinant(&m::mat_mul(&a, &b));
        let da_db = m::determinant(&a) * m::determinant(&b);
        assert!((dab - da_db).abs() <= 1e-4 * da_db.abs());
        assert!((m::determinant(&ai) * m::determinant(&a) - 1.0).abs() < 1e-4);
        assert_eq!(m::transpose(&m::transpose(&a)), a);
        assert!(close_mat(&m::mat_div(&a, &a), &IDENTITY, 1e-5));
    }
    // A row swap is needed for this one (zero leading pivot).
    let p: Mat4 = [0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    assert!(close_mat(&m::mat_mul(&m::inverse(&p), &p), &IDENTITY, 0.0));
    assert_eq!(m::determinant(&p), -2.0);
    // Singular: the identity, never NaN or a panic.
    let mut s = IDENTITY;
    s[10] = 0.0;
    assert_eq!(m::inverse(&s), IDENTITY);
    assert_eq!(m::inverse(&[0.0; 16]), IDENTITY);
    assert_eq!(m::determinant(&s), 0.0);
    assert_eq!(m::determinant(&IDENTITY), 1.0);
}

#[test]
fn transforms_use_row_vectors() {
    // Scale by 2 then translate by (1, 2, 3): row 3 holds the translation.
    let t: Mat4 = [2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 1.0, 2.0, 3.0, 1.0];
    assert_eq!(m::transform_point(&t, [1.0, 1.0, 1.0]), [3.0, 4.0, 5.0]);
    assert_eq!(m::transform_vector(&t, [1.0, 1.0, 1.0]), [2.0, 2.0, 2.0]);
    // Homogeneous divide.
    let mut h = IDENTITY;
    h[15] = 2.0;
    assert_eq!(m::transform_point(&h, [2.0, 4.0, 6.0]), [1.0, 2.0, 3.0]);
    h[15] = 0.0;
    assert_eq!(m::transform_point(&h, [2.0, 4.0, 6.0]), [0.0; 3]);
    // Composition order: p * (A*B) == (p*A) * B, also projectively.
    let mut seed = 99u32;
    for _ in 0..100 {
        let a = rng_mat(&mut seed);
        let b = rng_mat(&mut seed);
        let p = [0.3, -0.7, 1.1];
        let lhs = m::transform_point(&m::mat_mul(&a, &b), p);
        let rhs = m::transform_point(&b, m::transform_point(&a, p));
        assert!((0..3).all(|k| (lhs[k] - rhs[k]).abs() < 1e-4 * (1.0 + lhs[k].abs())), "{lhs:?} vs {rhs:?}");
    }
    // Normals stay perpendicular to transformed tangents under a shear.
    let shear: Mat4 = [1.0, 0.0, 0.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let (tangent, normal) = ([1.0, 1.0, 0.0], [1.0, -1.0, 0.0]);
    let tt = m::transform_vector(&shear, tangent);
    let nn = m::transform_normal(&shear, normal);
    assert!(m::dot(tt, nn).abs() < 1e-6, "{tt:?} . {nn:?}");
    assert!(m::length(nn) > 0.1);
}

#[test]
fn vector_helpers() {
    assert_eq!(m::cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
    assert_eq!(m::normalize([0.0; 3]), [0.0; 3]);
    assert_eq!(m::normalize([0.0, 3.0, 4.0]), [0.0, 0.6, 0.8]);
    assert_eq!(m::distance([1.0, 1.0, 1.0], [1.0, 4.0, 5.0]), 5.0);
}
