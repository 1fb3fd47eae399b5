//! The multiple-scattering octave tables, prepared once per distinct
//! [`MsParams`] at scene load: the factors and weights of the
//! approximation's formula (the formula and why it departs from the seed's
//! are [`crate::transport::ms`]'s docs).
//!
//! Invariants: `n <= MAX_OCTAVES`; the tables are fixed-size arrays, so
//! evaluating them allocates nothing per ray.

use glam::Vec3;

use crate::math::Rgb;
use crate::media::{Medium, MediumCoefficients, MsParams};

/// Most octaves (`ms_octaves` is range-checked to 1..=64 at load).
pub const MAX_OCTAVES: usize = 64;

/// The per-volume octave table, prepared at scene load.
#[derive(Clone, Debug, PartialEq)]
pub struct Octaves {
    pub params: MsParams,
    /// Octaves in use: `min(N, MAX_OCTAVES)`, and 1 when `b = 0`.
    pub n: usize,
    /// `a^i`: factor on the shadow ray's extinction.
    pub sigma_scale: [f32; MAX_OCTAVES],
    /// `c^i`: factor on every lobe's anisotropy.
    pub g_scale: [f32; MAX_OCTAVES],
    /// The octave's weight `b^i / (1 - a^i)` (octave 0: 1; 0 where `a^i
    /// = 1`).
    pub weight: [f32; MAX_OCTAVES],
}

impl Octaves {
    pub fn new(ms: &MsParams) -> Octaves {
        let b = ms.contribution.clamp(0.0, 1.0);
        let n = if b == 0.0 { 1 } else { (ms.octaves.max(1) as usize).min(MAX_OCTAVES) };
        let mut o = Octaves {
            params: *ms,
            n,
            sigma_scale: [0.0; MAX_OCTAVES],
            g_scale: [0.0; MAX_OCTAVES],
            weight: [0.0; MAX_OCTAVES],
        };
        for i in 0..n {
            o.sigma_scale[i] = ms.attenuation.powi(i as i32);
            o.g_scale[i] = ms.eccentricity.powi(i as i32);
            let gap = 1.0 - o.sigma_scale[i];
            o.weight[i] = if i == 0 {
                1.0
            } else if gap > 0.0 {
                b.powi(i as i32) / gap
            } else {
                0.0
            };
        }
        o
    }

    /// Single scattering only (the integrator's plain path).
    pub fn is_single(&self) -> bool {
        self.n == 1
    }

    /// The coefficients with every lobe's `g` scaled by octave `i`'s `c^i`.
    pub fn phase_coefficients(&self, i: usize, c: &MediumCoefficients) -> MediumCoefficients {
        let mut o = *c;
        if self.g_scale[i] != 1.0 {
            for l in &mut o.lobes[..o.lobe_count] {
                l.phase = l.phase.scaled_anisotropy(self.g_scale[i]);
            }
        }
        o
    }

    /// The bracket of the module docs, `p_0 T_0 + sum_{i>=1} b^i alpha^i
    /// p_i (T_i - T_0) / (1 - a^i)`, per channel, for coefficients `c` at the point,
    /// incoming direction `d`, light direction `wi` and the octaves'
    /// transmittances `tr[..n]`.
    pub fn combine(&self, c: &MediumCoefficients, d: Vec3, wi: Vec3, tr: &[Rgb]) -> Rgb {
        let sigma_s = c.sigma_s();
        let sigma_t = c.sigma_a + sigma_s;
        let alpha = Rgb::new(
            if sigma_t.x > 0.0 { (sigma_s.x / sigma_t.x).clamp(0.0, 1.0) } else { 0.0 },
            if sigma_t.y > 0.0 { (sigma_s.y / sigma_t.y).clamp(0.0, 1.0) } else { 0.0 },
            if sigma_t.z > 0.0 { (sigma_s.z / sigma_t.z).clamp(0.0, 1.0) } else { 0.0 },
        );
        let t0 = tr[0];
        let mut sum = c.phase_eval(d, wi).0 * t0;
        let mut keep = Rgb::ONE;
        for (i, &ti) in tr.iter().enumerate().take(self.n).skip(1) {
            keep *= alpha;
            let f = self.phase_coefficients(i, c).phase_eval(d, wi).0;
            sum += f * (ti - t0) * keep * self.weight[i];
        }
        sum
    }
}

/// The octave tables of every distinct [`MsParams`] in `media` (the
/// scene's [`Scene::ms_octaves`]).
pub fn prepare(media: &[Medium]) -> Vec<Octaves> {
    let mut v: Vec<Octaves> = Vec::new();
    for m in media {
        let ms = match m {
            Medium::Homogeneous(h) => h.ms,
            Medium::Shaded(s) => s.ms(),
        };
        if !v.iter().any(|o| o.params == ms) {
            v.push(Octaves::new(&ms));
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_hold_the_powers() {
        let ms = MsParams { octaves: 4, attenuation: 0.25, contribution: 0.5, eccentricity: 0.8 };
        let o = Octaves::new(&ms);
        assert_eq!(o.n, 4);
        for i in 0..4 {
            assert_eq!(o.sigma_scale[i], 0.25f32.powi(i as i32));
            assert_eq!(o.g_scale[i], 0.8f32.powi(i as i32));
            let want = if i == 0 { 1.0 } else { 0.5f32.powi(i as i32) / (1.0 - 0.25f32.powi(i as i32)) };
            assert_eq!(o.weight[i], want);
        }
        assert!(Octaves::new(&MsParams { octaves: 1, ..ms }).is_single());
        assert!(Octaves::new(&MsParams { contribution: 0.0, ..ms }).is_single());
        assert_eq!(Octaves::new(&MsParams { octaves: 200, ..ms }).n, MAX_OCTAVES);
    }

    /// The bracket: `T_i = T_0` gives single scattering exactly; in a
    /// thick medium (`T_0 = 0`) the octaves add `b^i alpha^i p_i T_i / (1 -
    /// a^i)`.
    #[test]
    fn combine_reduces_to_single_scattering_when_octaves_add_nothing() {
        let ms = MsParams { octaves: 3, attenuation: 0.5, contribution: 0.5, eccentricity: 0.5 };
        let o = Octaves::new(&ms);
        let mut c = MediumCoefficients { sigma_a: Rgb::splat(1.0), lobe_count: 1, ..Default::default() };
        c.lobes[0].sigma_s = Rgb::splat(3.0);
        c.lobes[0].phase = crate::media::Phase::Hg { g: 0.6 };
        let (d, wi) = (Vec3::Z, Vec3::new(0.0, 0.6, 0.8));
        let p0 = c.phase_eval(d, wi).0;
        let same = [Rgb::splat(0.3); 3];
        assert_eq!(o.combine(&c, d, wi, &same), p0 * 0.3);
        let thick = [Rgb::ZERO, Rgb::splat(0.5), Rgb::splat(0.25)];
        let p1 = crate::media::hg_eval(0.3, d.dot(wi));
        let p2 = crate::media::hg_eval(0.15, d.dot(wi));
        let want = 0.5 * 0.75 * p1 * 0.5 / 0.5 + 0.25 * 0.75f32.powi(2) * p2 * 0.25 / 0.75;
        let got = o.combine(&c, d, wi, &thick);
        assert!((got.x - want).abs() < 1e-6 * want, "{got:?} vs {want}");
    }
}
