//! Small numeric helpers shared by the renderer: colours, sampling warps and
//! the MIS heuristic.
//!
//! Conventions: colours are linear Rec.709 RGB stored in [`Rgb`] (a glam
//! `Vec3`); every warp maps `[0,1)^n` to its domain and states its pdf with
//! respect to the measure named in its docs (area, solid angle).

use glam::Vec3;

/// Linear Rec.709 RGB.
pub type Rgb = Vec3;

pub const PI: f32 = std::f32::consts::PI;
pub const INV_PI: f32 = std::f32::consts::FRAC_1_PI;
pub const INV_4PI: f32 = 0.25 * std::f32::consts::FRAC_1_PI;

/// Rec.709 luminance.
pub fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Mean of the three channels.
pub fn average(c: Rgb) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

/// Square root clamped at 0 so rounding never produces NaN.
pub fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

/// `acos` clamped to its domain.
pub fn safe_acos(x: f32) -> f32 {
    x.clamp(-1.0, 1.0).acos()
}

/// Power heuristic (beta = 2) for two strategies; `f` is the pdf of the
/// strategy that generated the sample. Returns 0 when both pdfs are 0.
pub fn power_heuristic(f: f32, g: f32) -> f32 {
    let (f2, g2) = (f * f, g * g);
    if f2.is_infinite() {
        return 1.0;
    }
    let d = f2 + g2;
    if d > 0.0 { f2 / d } else { 0.0 }
}

/// Two unit vectors orthogonal to unit `n` and to each other (Duff et al.
/// 2017), forming a right-handed frame `(t, b, n)`.
pub fn coordinate_system(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3::new(b, sign + n.y * n.y * a, -n.y))
}

/// Express local direction `v` (z = along `n`) in world space.
pub fn from_local(n: Vec3, v: Vec3) -> Vec3 {
    let (t, b) = coordinate_system(n);
    t * v.x + b * v.y + n * v.z
}

/// Concentric map of the unit square onto the unit disk (Shirley-Chiu);
/// uniform in area.
pub fn sample_concentric_disk(u: [f32; 2]) -> (f32, f32) {
    let (ox, oy) = (2.0 * u[0] - 1.0, 2.0 * u[1] - 1.0);
    if ox == 0.0 && oy == 0.0 {
        return (0.0, 0.0);
    }
    let (r, theta) = if ox.abs() > oy.abs() {
        (ox, std::f32::consts::FRAC_PI_4 * (oy / ox))
    } else {
        (oy, std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_4 * (ox / oy))
    };
    (r * theta.cos(), r * theta.sin())
}

/// Cosine-weighted hemisphere around +z; pdf = cos(theta) / pi per solid angle.
pub fn sample_cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let (x, y) = sample_concentric_disk(u);
    Vec3::new(x, y, safe_sqrt(1.0 - x * x - y * y))
}

/// Uniform direction on the unit sphere; pdf = 1 / (4 pi).
pub fn sample_uniform_sphere(u: [f32; 2]) -> Vec3 {
    let z = 1.0 - 2.0 * u[0];
    let r = safe_sqrt(1.0 - z * z);
    let phi = 2.0 * PI * u[1];
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Uniform direction in the cone of directions within acos(1 - `omc`) of
/// +z. The cone is given by `omc = 1 - cos(theta_max)` because for small
/// cones (a 0.53 degree sun) `1 - cos` computed from the cosine loses most
/// of its digits in f32. pdf = 1 / (2 pi omc).
pub fn sample_uniform_cone(u: [f32; 2], omc: f32) -> Vec3 {
    let omc_t = u[0] * omc;
    let cos_t = 1.0 - omc_t;
    let sin_t = safe_sqrt(omc_t * (2.0 - omc_t));
    let phi = 2.0 * PI * u[1];
    Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// Pdf of [`sample_uniform_cone`] per solid angle.
pub fn uniform_cone_pdf(omc: f32) -> f32 {
    1.0 / (2.0 * PI * omc)
}

/// `1 - cos(alpha)` without cancellation.
pub fn one_minus_cos(alpha: f32) -> f32 {
    let s = (0.5 * alpha).sin();
    2.0 * s * s
}

/// `1 - sqrt(1 - sin2)` without cancellation (a cone of half-angle with
/// squared sine `sin2`).
pub fn one_minus_cos_from_sin2(sin2: f32) -> f32 {
    sin2 / (1.0 + safe_sqrt(1.0 - sin2))
}

/// Hermite smoothstep of `x` between `a` and `b` (0 below a, 1 above b).
pub fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    if a == b {
        return if x < a { 0.0 } else { 1.0 };
    }
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// `integral_0^dt exp(-s x) dx`, stable as `s dt -> 0` (a marched step's
/// emission and scattering mass; the emission density along rays).
pub fn exp_integral(s: f32, dt: f32) -> f32 {
    let x = s * dt;
    if x < 1e-4 { dt * (1.0 - 0.5 * x) } else { -(-x).exp_m1() / s }
}

/// A 64-bit mix (splitmix64 finaliser): decorrelates structured inputs such
/// as (seed, pixel) into sampler seeds.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal() {
        for n in [Vec3::Z, -Vec3::Z, Vec3::X, Vec3::new(0.3, -0.4, 0.866).normalize()] {
            let (t, b) = coordinate_system(n);
            assert!(t.dot(b).abs() < 1e-6 && t.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6);
            assert!((t.cross(b) - n).length() < 1e-5, "right-handed for {n}");
        }
    }

    #[test]
    fn power_heuristic_weights_sum_to_one() {
        let (a, b) = (0.3, 1.7);
        assert!((power_heuristic(a, b) + power_heuristic(b, a) - 1.0).abs() < 1e-6);
        assert_eq!(power_heuristic(0.0, 0.0), 0.0);
    }
}
