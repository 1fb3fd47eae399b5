//! Directional derivatives of the noise family, for the derivative pass
//! (`nimbus_lang_transform::deriv`): `d/ds noise(x + s * dx)` at `s = 0`, one direction
//! per call.
//!
//! - Perlin noise (signed, unsigned, periodic; 1-4 D; float and triple):
//!   analytic, by forward-mode differentiation of the same lattice sum the
//!   value uses. A corner's gradient term `gradN(h, r)` is linear in the
//!   offset `r`, and `r` moves with `x` (the floor is locally constant), so
//!   its derivative is `gradN(h, dx)`; the blend weights are `fade(f)`
//!   with `fade'(t) = 30 t^2 (t - 1)^2`. The value computed alongside
//!   equals the library's value up to rounding (the blend order differs;
//!   derivatives need no bit-exactness), which a test checks.
//! - Cell and hash noise are piecewise constant: derivative 0, as OSL.
//! - Simplex noise: a central difference over a step of 1e-3 along the
//!   direction (OSL differentiates its simplex analytically; Nimbus does
//!   not yet; the difference's error is ~1e-6 of the noise's range).

use super::NoiseKind;
use super::hash::floorfrac;
use super::perlin::{
    Lattice, Periodic, Plain, SCALE1, SCALE2, SCALE3, SCALE4, byte, fade, grad1, grad2, grad3, grad4,
};
use super::simplex::{simplex1_seed, simplex2_seed, simplex3_seed, simplex4_seed};

/// `fade'(t)`.
#[inline]
fn dfade(t: f32) -> f32 {
    30.0 * t * t * (t - 1.0) * (t - 1.0)
}

/// `gradN(hash, r)` for the dimension `N` of `r`.
#[inline]
fn grad_n<const N: usize>(h: u32, r: [f32; N]) -> f32 {
    let c = |i: usize| r.get(i).copied().unwrap_or(0.0);
    match N {
        1 => grad1(h, c(0)),
        2 => grad2(h, c(0), c(1)),
        3 => grad3(h, c(0), c(1), c(2)),
        _ => grad4(h, c(0), c(1), c(2), c(3)),
    }
}

fn scale<const N: usize>() -> f32 {
    match N {
        1 => SCALE1,
        2 => SCALE2,
        3 => SCALE3,
        _ => SCALE4,
    }
}

/// Signed Perlin noise of `x` (channel `ch`) and its derivative along `dx`:
/// `(value, derivative)`.
fn perlin_dual<L: Lattice, const N: usize>(l: &L, x: [f32; N], dx: [f32; N], ch: u32) -> (f32, f32) {
    let mut cell = [0i32; N];
    let mut f = [0.0f32; N];
    for i in 0..N {
        (cell[i], f[i]) = floorfrac(x[i]);
    }
    // Corner values and derivatives, corner `m` at cell + bits of m.
    let mut v = [0.0f32; 16];
    let mut d = [0.0f32; 16];
    for m in 0..(1usize << N) {
        let mut c = [0i32; N];
        let mut r = [0.0f32; N];
        for i in 0..N {
            let bit = (m >> i) & 1;
            c[i] = cell[i].wrapping_add(bit as i32);
            r[i] = f[i] - bit as f32;
        }
        let h = byte(l.h(c), ch);
        v[m] = grad_n(h, r);
        d[m] = grad_n(h, dx);
    }
    // Blend along each axis in turn (lerp(a, b, u) = a + u (b - a)).
    let mut n = 1usize << N;
    for i in 0..N {
        let (u, du) = (fade(f[i]), dfade(f[i]) * dx[i]);
        n /= 2;
        for k in 0..n {
            let (a, b, da, db) = (v[2 * k], v[2 * k + 1], d[2 * k], d[2 * k + 1]);
            v[k] = a * (1.0 - u) + b * u;
            d[k] = da * (1.0 - u) + db * u + (b - a) * du;
        }
    }
    (scale::<N>() * v[0], scale::<N>() * d[0])
}

/// The coordinates of one noise call: 1 to 4 floats (`x`, `x y`, `p`,
/// `p t`), padded with zeros, and how many there are.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Coords {
    pub n: usize,
    pub x: [f32; 4],
}

fn perlin_channel(kind: NoiseKind, x: Coords, dx: Coords, periods: Option<[f32; 4]>, ch: u32) -> (f32, f32) {
    macro_rules! go {
        ($l:expr) => {
            match x.n {
                1 => perlin_dual($l, [x.x[0]], [dx.x[0]], ch),
                2 => perlin_dual($l, [x.x[0], x.x[1]], [dx.x[0], dx.x[1]], ch),
                3 => perlin_dual($l, [x.x[0], x.x[1], x.x[2]], [dx.x[0], dx.x[1], dx.x[2]], ch),
                _ => perlin_dual($l, x.x, dx.x, ch),
            }
        };
    }
    let (v, d) = match periods {
        Some(p) => go!(&Periodic::new(p)),
        None => go!(&Plain),
    };
    if kind == NoiseKind::UPerlin { (0.5 * (v + 1.0), 0.5 * d) } else { (v, d) }
}

/// The value of simplex noise of kind `kind` at `x` (channel `ch`).
fn simplex_at(kind: NoiseKind, x: Coords, ch: u32) -> f32 {
    let s = match x.n {
        1 => simplex1_seed(x.x[0], ch),
        2 => simplex2_seed(x.x[0], x.x[1], ch),
        3 => simplex3_seed([x.x[0], x.x[1], x.x[2]], ch),
        _ => simplex4_seed([x.x[0], x.x[1], x.x[2]], x.x[3], ch),
    };
    if kind == NoiseKind::USimplex { 0.5 * (s + 1.0) } else { s }
}

/// The derivative of noise `kind` at `x` along `dx`, per channel (a float
/// result is channel 0). `periods`: the periodic forms' periods (padded
/// with 1).
pub fn dnoise(kind: NoiseKind, x: Coords, dx: Coords, periods: Option<[f32; 4]>) -> [f32; 3] {
    let mut out = [0.0f32; 3];
    match kind {
        NoiseKind::Cell | NoiseKind::Hash => {}
        NoiseKind::Perlin | NoiseKind::UPerlin => {
            for (ch, o) in out.iter_mut().enumerate() {
                *o = perlin_channel(kind, x, dx, periods, ch as u32).1;
            }
        }
        NoiseKind::Simplex | NoiseKind::USimplex => {
            let len = dx.x.iter().map(|v| v * v).sum::<f32>().sqrt();
            if len > 0.0 && len.is_finite() {
                let h = 1e-3 / len;
                let at = |s: f32| Coords { n: x.n, x: std::array::from_fn(|i| x.x[i] + s * dx.x[i]) };
                for (ch, o) in out.iter_mut().enumerate() {
                    let ch = ch as u32;
                    *o = (simplex_at(kind, at(h), ch) - simplex_at(kind, at(-h), ch)) / (2.0 * h);
                }
            }
        }
    }
    out
}

/// Signed Perlin noise with its derivative, for tests: `(value, d)`.
pub fn perlin_with_derivative(x: Coords, dx: Coords, periods: Option<[f32; 4]>) -> (f32, f32) {
    perlin_channel(NoiseKind::Perlin, x, dx, periods, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(v: &[f32]) -> Coords {
        let mut x = [0.0; 4];
        x[..v.len()].copy_from_slice(v);
        Coords { n: v.len(), x }
    }

    #[test]
    fn value_matches_the_library_and_derivative_matches_differences() {
        let pts: [&[f32]; 4] = [&[0.37], &[1.3, -2.7], &[0.3, 4.6, -1.2], &[0.3, 4.6, -1.2, 2.25]];
        let dirs: [&[f32]; 4] = [&[1.0], &[0.6, -0.8], &[0.2, -0.5, 0.84], &[0.5, 0.5, -0.5, 0.5]];
        for (p, d) in pts.iter().zip(dirs) {
            let (v, dv) = perlin_with_derivative(c(p), c(d), None);
            let lib = match p.len() {
                1 => super::super::perlin1(p[0]),
                2 => super::super::perlin2(p[0], p[1]),
                3 => super::super::perlin3([p[0], p[1], p[2]]),
                _ => super::super::perlin4([p[0], p[1], p[2]], p[3]),
            };
            assert!((v - lib).abs() < 1e-5, "{p:?}: {v} vs {lib}");
            let h = 1e-3f64;
            let at = |s: f64| {
                let q: Vec<f32> = p.iter().zip(d).map(|(a, b)| (*a as f64 + s * *b as f64) as f32).collect();
                perlin_with_derivative(c(&q), c(d), None).0 as f64
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!((dv as f64 - fd).abs() < 2e-3, "{p:?}: {dv} vs {fd}");
        }
        // Periodic: the same lattice wrapped.
        let (v, _) =
            perlin_with_derivative(c(&[0.3, 4.6, -1.2]), c(&[1.0, 0.0, 0.0]), Some([4.0, 4.0, 4.0, 1.0]));
        assert!((v - super::super::pperlin3([0.3, 4.6, -1.2], [4.0; 3])).abs() < 1e-5);
    }
}
