//! Phase functions: the closed set a medium's lobes use ([`Phase`]), each
//! with evaluation, sampling and its mean cosine.
//!
//! - Henyey-Greenstein (docs/architecture.md, "Henyey-Greenstein"), the `henyey_greenstein`,
//!   `isotropic`, `anisotropic_vdf` and `medium_vdf` closures;
//! - Rayleigh, `3 / (16 pi) (1 + cos^2)` (Cycles' `rayleigh()`);
//! - Draine (2003), `HG(g) (1 + alpha cos^2) / (1 + alpha (1 + 2 g^2) / 3)`
//!   (Cycles' `draine(g, alpha)`): alpha = 0 is HG, g = 0 and alpha = 1 is
//!   Rayleigh, alpha = 1 is Cornette-Shanks;
//! - Fournier-Forand (Fournier and Forand 1994, in the closed form of
//!   Fournier and Jonasz 1999), parameterised as Cycles does by the
//!   backscatter fraction B and the particle IOR n (Cycles'
//!   `fournier_forand(B, IOR)`): with `delta(s) = 4 s / (3 (n - 1)^2)`,
//!   `s = sin^2(theta / 2)`, the Junge exponent `nu` is the one that gives
//!   backscatter B, `nu = -ln(1 + 2 B (delta_90 - 1)) / ln(delta_90)`;
//! - and, built from HG and Draine lobes, the Mie approximation for water
//!   droplets of Jendersie and d'Eon 2023 ([`mie_fit`]).
//!
//! Conventions: `cos` is the cosine between the propagation directions
//! before and after scattering (forward scattering is `cos = 1`); every
//! phase function integrates to 1 over the sphere.
//!
//! Invariants:
//! - Sampling returns `pdf == eval` at the returned direction, bit for bit
//!   (the pdf is evaluated there), so a single lobe's weight `f / pdf` is
//!   exactly 1.
//! - Rayleigh and HG are sampled by their closed-form inverses. Draine and
//!   Fournier-Forand invert their closed-form CDFs by safeguarded Newton
//!   iteration (bracketed, bisecting when a step leaves the bracket) in
//!   f64, to 1e-12 in the variable solved for: Nimbus's own choice over
//!   Cycles' quartic root for Draine, because it is exact for every
//!   (g, alpha) including g -> 0, where the closed form divides by g.
//! - Fournier-Forand is singular (integrably) at `cos = 1`, so it is
//!   evaluated from `s = |w - d|^2 / 4` rather than from `cos` when the
//!   directions are known ([`Phase::eval_dirs`]): that keeps small angles
//!   accurate in f32. `s` is floored at [`FF_S_MIN`], so no direction gives
//!   an infinite value. Its formulas are evaluated in f64 (they cancel
//!   near `delta = 1`, where a first-order Taylor form takes over).
//! - Parameters reach here clamped (`nimbus_lang::closure::limits`);
//!   [`Phase::from_closure`] clamps again, so any bit pattern gives a
//!   finite, normalised phase function.

use std::cell::Cell;
use std::f64::consts::PI as PI64;

use glam::Vec3;
use nimbus_lang::closure::{limits, phase};

use crate::math::{INV_4PI, PI, from_local, safe_sqrt};

/// Henyey-Greenstein phase function (docs/architecture.md, "Henyey-Greenstein"):
/// `p = (1 - g^2) / (4 pi (1 + g^2 - 2 g cos)^(3/2))`, with `cos` the cosine
/// between the propagation directions before and after scattering.
pub fn hg_eval(g: f32, cos_theta: f32) -> f32 {
    let denom = 1.0 + g * g - 2.0 * g * cos_theta;
    INV_4PI * (1.0 - g * g) / (denom * safe_sqrt(denom))
}

/// The cosine of an HG sample for uniform `u`.
fn hg_sample_cos(g: f32, u: f32) -> f32 {
    if g.abs() < 1e-3 {
        1.0 - 2.0 * u
    } else {
        let s = (1.0 - g * g) / (1.0 + g - 2.0 * g * u);
        ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
    }
}

/// The direction at cosine `cos` (and sine `sin`) from unit `d`, at
/// azimuth `2 pi u`.
fn direction(d: Vec3, cos: f32, sin: f32, u: f32) -> Vec3 {
    let phi = 2.0 * PI * u;
    from_local(d, Vec3::new(sin * phi.cos(), sin * phi.sin(), cos)).normalize()
}

/// Samples a new propagation direction for a ray travelling along unit `d`:
/// `(direction, pdf)` with `pdf == hg_eval(g, d.dot(direction))` exactly,
/// because the pdf is evaluated at the returned direction.
pub fn hg_sample(g: f32, d: Vec3, u: [f32; 2]) -> (Vec3, f32) {
    let cos_theta = hg_sample_cos(g, u[0]);
    let w = direction(d, cos_theta, safe_sqrt(1.0 - cos_theta * cos_theta), u[1]);
    (w, hg_eval(g, d.dot(w)))
}

/// Rayleigh: `3 / (16 pi) (1 + cos^2)`.
pub fn rayleigh_eval(cos: f32) -> f32 {
    (3.0 / (16.0 * PI)) * (1.0 + cos * cos)
}

/// The cosine of a Rayleigh sample: the real root of `mu^3 + 3 mu + 4 (1 -
/// 2 u) = 0` (the CDF `(mu + mu^3 / 3 + 4 / 3) 3 / 8 = u`), by Cardano:
/// `mu = c - 1 / c` with `c = cbrt(q + sqrt(q^2 + 1))`, `q = 2 (2 u - 1)`.
pub fn rayleigh_sample_cos(u: f32) -> f32 {
    let q = 2.0 * (2.0 * u as f64 - 1.0);
    // Symmetric in q: solve for |q| (no cancellation in q + sqrt), then
    // take the sign.
    let c = (q.abs() + (q * q + 1.0).sqrt()).cbrt();
    ((c - 1.0 / c).copysign(q) as f32).clamp(-1.0, 1.0)
}

/// Draine's normalisation `1 + alpha (1 + 2 g^2) / 3` (the HG mean of
/// `1 + alpha cos^2`).
fn draine_norm(g: f64, alpha: f64) -> f64 {
    1.0 + alpha * (1.0 + 2.0 * g * g) / 3.0
}

/// Draine: `HG(g, cos) (1 + alpha cos^2) / (1 + alpha (1 + 2 g^2) / 3)`.
pub fn draine_eval(g: f32, alpha: f32, cos: f32) -> f32 {
    hg_eval(g, cos) * (1.0 + alpha * cos * cos) / (1.0 + alpha * (1.0 + 2.0 * g * g) * (1.0 / 3.0))
}

/// Draine's mean cosine, from HG's moments `<mu> = g`, `<mu^2> = (1 + 2
/// g^2) / 3`, `<mu^3> = g (3 + 2 g^2) / 5`: `(g + alpha <mu^3>) / (1 +
/// alpha <mu^2>)`.
pub fn draine_mean_cos(g: f32, alpha: f32) -> f32 {
    let (g, a) = (g as f64, alpha as f64);
    ((g + a * g * (3.0 + 2.0 * g * g) / 5.0) / draine_norm(g, a)) as f32
}

/// Draine's CDF in `mu = cos`, `P(cos <= mu)`, and its density `dP/dmu`,
/// in f64. For |g| >= 1e-3 the closed form in `t = sqrt(1 + g^2 - 2 g
/// mu)`: `P = (1 - g^2) / (2 N g) [H(1 + g) - H(t)]` with `H(t) = -1/t +
/// alpha / (4 g^2) (-(1 + g^2)^2 / t - 2 (1 + g^2) t + t^3 / 3)`. It
/// cancels as 1/g^3 towards g = 0, so below 1e-3 the expansion to second
/// order in g takes over (error O(g^3) < 1e-9).
fn draine_cdf(g: f64, alpha: f64, mu: f64) -> (f64, f64) {
    let n = draine_norm(g, alpha);
    let fac = 1.0 + g * g - 2.0 * g * mu;
    let t = fac.max(0.0).sqrt();
    let density = (1.0 - g * g) * (1.0 + alpha * mu * mu) / (2.0 * n * fac * t);
    if g.abs() < 1e-3 {
        let (m2, m3) = (mu * mu, mu * mu * mu);
        let i0 = (mu + 1.0) + alpha * (m3 + 1.0) / 3.0;
        let i1 = (m2 - 1.0) / 2.0 + alpha * (m2 * m2 - 1.0) / 4.0;
        let i2 = 0.5
            * (5.0 * (m3 + 1.0) - 5.0 * (mu + 1.0)
                + alpha * (3.0 * (m3 * m2 + 1.0) - 5.0 * (m3 + 1.0) / 3.0));
        return ((i0 + 3.0 * g * i1 + g * g * i2) / (2.0 * n), density);
    }
    let a = 1.0 + g * g;
    let h = |t: f64| -1.0 / t + alpha / (4.0 * g * g) * (-a * a / t - 2.0 * a * t + t * t * t / 3.0);
    ((1.0 - g * g) / (2.0 * n * g) * (h(1.0 + g) - h(t)), density)
}

/// Solves `cdf(x) = u` for `x` in `[lo, hi]` by safeguarded Newton from
/// `x0`: `cdf` returns the CDF and its derivative and is increasing.
fn invert_cdf(u: f64, mut lo: f64, mut hi: f64, x0: f64, cdf: impl Fn(f64) -> (f64, f64)) -> f64 {
    let mut x = x0.clamp(lo, hi);
    for _ in 0..100 {
        let (f, df) = cdf(x);
        let r = f - u;
        if r > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let mut next = x - r / df;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - x).abs() < 1e-12 || hi - lo < 1e-12 {
            return next;
        }
        x = next;
    }
    x
}

/// The cosine of a Draine sample for uniform `u` (see the module docs).
pub fn draine_sample_cos(g: f32, alpha: f32, u: f32) -> f32 {
    let (gd, ad) = (g as f64, alpha as f64);
    let x0 = hg_sample_cos(g, u) as f64;
    invert_cdf(u as f64, -1.0, 1.0, x0, |mu| draine_cdf(gd, ad, mu)) as f32
}

/// The smallest `s = sin^2(theta / 2)` Fournier-Forand is evaluated at:
/// below it f32 directions cannot resolve the angle (theta ~ 2e-6).
pub const FF_S_MIN: f64 = 1e-12;

/// Fournier-Forand, precomputed from (B, IOR) at conversion: `delta = k s`
/// with `k = 4 / (3 (n - 1)^2)`, the exponent `nu` in (-1, 0), the
/// coefficient `c3 = (delta_180^-nu - 1) / (delta_180 - 1)` of the
/// `3 cos^2 - 1` term, and the mean cosine (for the multiple-scattering
/// octaves).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FfCoeffs {
    pub k: f32,
    pub nu: f32,
    pub c3: f32,
    pub mean_cos: f32,
}

impl FfCoeffs {
    /// The coefficients for backscatter fraction `b` and IOR `ior`
    /// (clamped as the closure does). The mean cosine is a quadrature
    /// (about 10 us); the last pair per thread is remembered, since a
    /// shader usually gives the same pair at every point.
    pub fn new(b: f32, ior: f32) -> FfCoeffs {
        let b = nimbus_lang::closure::clamp_param(b.abs(), limits::FF_B.0, limits::FF_B.1, limits::FF_B.2);
        let ior =
            nimbus_lang::closure::clamp_param(ior, limits::FF_IOR.0, limits::FF_IOR.1, limits::FF_IOR.2);
        thread_local! {
            static LAST: Cell<Option<((u32, u32), FfCoeffs)>> = const { Cell::new(None) };
        }
        let key = (b.to_bits(), ior.to_bits());
        if let Some((k, c)) = LAST.with(Cell::get)
            && k == key
        {
            return c;
        }
        let (bd, n) = (b as f64, ior as f64);
        let k = 4.0 / (3.0 * (n - 1.0) * (n - 1.0));
        // nu = -ln(1 + 2 B x) / ln(1 + x), x = delta_90 - 1; its limit at
        // x = 0 (IOR = 1 + sqrt(2/3)) is -2 B.
        let x = 0.5 * k - 1.0;
        let nu = if x.abs() < 1e-9 { -2.0 * bd } else { -(2.0 * bd * x).ln_1p() / x.ln_1p() };
        let c3 = if (k - 1.0).abs() < 1e-9 { -nu } else { (k.powf(-nu) - 1.0) / (k - 1.0) };
        let mut c = FfCoeffs { k: k as f32, nu: nu as f32, c3: c3 as f32, mean_cos: 0.0 };
        c.mean_cos = c.mean_cos_quadrature() as f32;
        LAST.with(|l| l.set(Some((key, c))));
        c
    }

    fn f64s(&self) -> (f64, f64, f64) {
        (self.k as f64, self.nu as f64, self.c3 as f64)
    }

    /// The density at `s = sin^2(theta / 2)` (per steradian), in f64.
    pub fn eval_s(&self, s: f64) -> f64 {
        let (k, nu, c3) = self.f64s();
        let s = s.clamp(FF_S_MIN, 1.0);
        let mu = 1.0 - 2.0 * s;
        let delta = k * s;
        let e = 1.0 - delta;
        let main = if e.abs() < 1e-4 {
            // First order in e = 1 - delta: the direct form cancels as
            // 1/e^2 here (error ~1e-8 at the switch either way).
            nu / (8.0 * PI64) * ((nu - 1.0) - (nu + 1.0) / s)
                + e * nu * (nu + 1.0) / (24.0 * PI64) * (2.0 * (nu - 1.0) - (2.0 * nu + 1.0) / s)
        } else {
            let l = nu * delta.ln();
            let (dv, one_minus_dv) = (l.exp(), -l.exp_m1());
            (nu * e - one_minus_dv + (delta * one_minus_dv - nu * e) / s) / (4.0 * PI64 * e * e * dv)
        };
        main + c3 / (16.0 * PI64) * (3.0 * mu * mu - 1.0)
    }

    /// `P(angle <= theta)` at `s = sin^2(theta / 2)` and its derivative in
    /// `s` (`4 pi` times the density), in f64.
    fn cdf_s(&self, s: f64) -> (f64, f64) {
        let (k, nu, c3) = self.f64s();
        let delta = k * s;
        let e = 1.0 - delta;
        let main = if e.abs() < 1e-4 {
            1.0 + nu * (1.0 - s) + 0.5 * nu * (nu + 1.0) * (1.0 - s) * e
        } else {
            ((-nu * delta.ln()).exp() * (1.0 - s) + s - delta) / e
        };
        (main + 0.5 * c3 * (1.0 - 2.0 * s) * s * (1.0 - s), 4.0 * PI64 * self.eval_s(s))
    }

    /// The mean cosine, `2 int_0^1 P(angle <= theta) ds - 1`, by Simpson's
    /// rule in `t` with `s = t^4` (the CDF grows as `s^-nu` at 0, which
    /// the substitution smooths).
    fn mean_cos_quadrature(&self) -> f64 {
        let n = 256;
        let h = 1.0 / n as f64;
        let f = |t: f64| {
            let s = t * t * t * t;
            if s <= 0.0 { 0.0 } else { self.cdf_s(s).0 * 4.0 * t * t * t }
        };
        let mut sum = f(0.0) + f(1.0);
        for i in 1..n {
            sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        2.0 * sum * h / 3.0 - 1.0
    }

    /// `s = sin^2(theta / 2)` of a sample for uniform `u`, by Newton in
    /// `y = ln s` on `ln P` (which is nearly linear in `y` at small
    /// angles, where `P ~ (k s)^-nu`).
    pub fn sample_s(&self, u: f32) -> f64 {
        let u = (u as f64).clamp(1e-300, 1.0);
        if u >= 1.0 {
            return 1.0;
        }
        let (k, nu) = (self.k as f64, self.nu as f64);
        let y_min = FF_S_MIN.ln();
        // P(y_min) >= u: the sample is below what f32 resolves.
        if self.cdf_s(FF_S_MIN).0 >= u {
            return FF_S_MIN;
        }
        let y0 = ((u.ln() / -nu).exp() / k).clamp(FF_S_MIN, 1.0).ln();
        let ln_u = u.ln();
        let y = invert_cdf(ln_u, y_min, 0.0, y0, |y| {
            let s = y.exp();
            let (p, dp) = self.cdf_s(s);
            let p = p.max(1e-300);
            (p.ln(), s * dp / p)
        });
        y.exp().clamp(FF_S_MIN, 1.0)
    }
}

/// A lobe's phase function (see the module docs).
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Phase {
    Hg { g: f32 },
    Rayleigh,
    Draine { g: f32, alpha: f32 },
    FournierForand(FfCoeffs),
}

impl Default for Phase {
    fn default() -> Self {
        Phase::Hg { g: 0.0 }
    }
}

impl Phase {
    /// The phase function of a closure lobe (`nimbus_lang::closure::Lobe`:
    /// its `kind`, `g` and `param`). An unknown kind is isotropic. Exact
    /// equivalents take the cheaper form: Draine with alpha = 0 is HG, and
    /// with g = 0 and alpha = 1 it is Rayleigh.
    pub fn from_closure(kind: u32, g: f32, param: f32) -> Phase {
        let clamp = |x: f32, l: (f32, f32, f32)| nimbus_lang::closure::clamp_param(x, l.0, l.1, l.2);
        match kind {
            phase::HG => Phase::Hg { g: clamp(g, limits::G) },
            phase::RAYLEIGH => Phase::Rayleigh,
            phase::DRAINE => {
                let (g, alpha) = (clamp(g, limits::G), clamp(param, limits::ALPHA));
                if alpha == 0.0 {
                    Phase::Hg { g }
                } else if g == 0.0 && alpha == 1.0 {
                    Phase::Rayleigh
                } else {
                    Phase::Draine { g, alpha }
                }
            }
            phase::FOURNIER_FORAND => Phase::FournierForand(FfCoeffs::new(g, param)),
            _ => Phase::Hg { g: 0.0 },
        }
    }

    /// The density at cosine `cos`.
    pub fn eval(&self, cos: f32) -> f32 {
        match *self {
            Phase::Hg { g } => hg_eval(g, cos),
            Phase::Rayleigh => rayleigh_eval(cos),
            Phase::Draine { g, alpha } => draine_eval(g, alpha, cos),
            Phase::FournierForand(c) => c.eval_s(0.5 * (1.0 - cos as f64)) as f32,
        }
    }

    /// The density for unit propagation directions `d` (before) and `w`
    /// (after), whose cosine is `cos = d.dot(w)`: [`Self::eval`] at `cos`,
    /// except for Fournier-Forand, which takes `s = |w - d|^2 / 4` (see the
    /// module docs).
    #[inline]
    pub fn eval_dirs(&self, d: Vec3, w: Vec3, cos: f32) -> f32 {
        match *self {
            Phase::Hg { g } => hg_eval(g, cos),
            Phase::FournierForand(c) => c.eval_s(0.25 * (w - d).length_squared() as f64) as f32,
            _ => self.eval(cos),
        }
    }

    /// A sampled direction for a ray along unit `d` (the caller evaluates
    /// the pdf there; [`Self::sample`] does both).
    pub fn sample_dir(&self, d: Vec3, u: [f32; 2]) -> Vec3 {
        let (cos, sin) = match *self {
            Phase::Hg { g } => return hg_sample(g, d, u).0,
            Phase::Rayleigh => {
                let c = rayleigh_sample_cos(u[0]);
                (c, safe_sqrt(1.0 - c * c))
            }
            Phase::Draine { g, alpha } => {
                let c = draine_sample_cos(g, alpha, u[0]);
                (c, safe_sqrt(1.0 - c * c))
            }
            Phase::FournierForand(c) => {
                // From s directly: sin = 2 sqrt(s (1 - s)) keeps small
                // angles that 1 - cos^2 would round away.
                let s = c.sample_s(u[0]);
                ((1.0 - 2.0 * s) as f32, (2.0 * (s * (1.0 - s)).sqrt()) as f32)
            }
        };
        direction(d, cos, sin, u[1])
    }

    /// `(direction, pdf)` with `pdf == self.eval_dirs(d, w, d.dot(w))` bit
    /// for bit.
    pub fn sample(&self, d: Vec3, u: [f32; 2]) -> (Vec3, f32) {
        let w = self.sample_dir(d, u);
        (w, self.eval_dirs(d, w, d.dot(w)))
    }

    /// The mean cosine `<cos>`: g for HG, 0 for Rayleigh, Draine's closed
    /// form, Fournier-Forand's quadrature (precomputed).
    pub fn mean_cosine(&self) -> f32 {
        match *self {
            Phase::Hg { g } => g,
            Phase::Rayleigh => 0.0,
            Phase::Draine { g, alpha } => draine_mean_cos(g, alpha),
            Phase::FournierForand(c) => c.mean_cos,
        }
    }

    /// The phase function of a multiple-scattering octave whose anisotropy
    /// is scaled by `scale` (`c^i`; `runtime/src/transport/ms.rs`). HG
    /// scales its g, as the seed does. Any other kind becomes the HG lobe
    /// of its mean cosine, scaled: the octaves stand for light scattered
    /// several times, whose angular detail beyond the first moment is
    /// washed out (each HG convolution multiplies the l-th Legendre moment
    /// by g^l), and the mean cosine is the one quantity the seed's `g c^i`
    /// rule is defined on. `scale == 1` (octave 0) keeps the lobe exactly.
    pub fn scaled_anisotropy(&self, scale: f32) -> Phase {
        match *self {
            _ if scale == 1.0 => *self,
            Phase::Hg { g } => Phase::Hg { g: g * scale },
            _ => Phase::Hg { g: self.mean_cosine() * scale },
        }
    }
}

/// The parameters of Jendersie and d'Eon's Mie approximation for water
/// droplets ("An Approximate Mie Scattering Function for Fog and Cloud
/// Rendering", SIGGRAPH 2023 talks, and its supplement): the phase
/// function `(1 - w_d) HG(g_hg) + w_d Draine(g_d, alpha)`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MieFit {
    pub g_hg: f32,
    pub g_d: f32,
    pub alpha: f32,
    pub w_d: f32,
}

/// [`MieFit`] for droplets of diameter `d` micrometres, by the supplement's
/// fits, as Cycles' Volume Scatter node applies them: Eqs. 11-14 for d <=
/// 0.1, 15-18 below 1.5, 19-22 below 5 and 7-10 from 5 (the paper's range
/// ends at 50). Negative and NaN diameters count as 0. The same mapping in
/// OSL is `mie_droplets()` in `shaders/lib/nimbus_phase.h`.
pub fn mie_fit(d: f32) -> MieFit {
    let d = if d > 0.0 { d } else { 0.0 };
    if d <= 0.1 {
        MieFit {
            g_hg: 13.8 * d * d,
            g_d: 1.1456 * d * (9.29044 * d).sin(),
            alpha: 250.0,
            w_d: 0.252977 - 312.983 * d.powf(4.3),
        }
    } else if d < 1.5 {
        let l = d.ln();
        let a = (l - 0.238604) * (l + 1.00667);
        let b = 0.507522 - 0.15677 * l;
        let c = 1.19692 * (a / b).cos() + 1.37932 * l + 0.0625835;
        MieFit {
            g_hg: 0.862 - 0.143 * l * l,
            g_d: 0.379685 * c.cos() + 0.344213,
            alpha: 250.0,
            w_d: 0.146209 * (3.38707 * l + 2.11193).cos() + 0.316072 + 0.0778917 * l,
        }
    } else if d < 5.0 {
        let l = d.ln();
        let ll = l.ln();
        MieFit {
            g_hg: 0.0604931 * ll + 0.940256,
            g_d: 0.500411 - 0.081287 / (-2.0 * l + l.tan() + 1.27551),
            alpha: 7.30354 * l + 6.31675,
            w_d: 0.026914 * (l - (5.68947 * (ll - 0.0292149)).cos()) + 0.3764,
        }
    } else {
        MieFit {
            g_hg: (-0.0990567 / (d - 1.67154)).exp(),
            g_d: (-2.20679 / (d + 3.91029) - 0.428934).exp(),
            alpha: (3.62489 - 8.29288 / (d + 5.52825)).exp(),
            w_d: (-0.599085 / (d - 0.641583) - 0.665888).exp(),
        }
    }
}
