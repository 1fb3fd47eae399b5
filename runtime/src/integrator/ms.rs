//! The multiple-scattering approximation (DESIGN §7 and appendix; Wrenninge,
//! Kulla, Lundqvist 2013).
//!
//! `L_ms = sum_{i<N} b^i L_1(sigma_t -> a^i sigma_t on the shadow ray,
//! g -> c^i g)`. Stochastic form: each shadow ray from a scattering point
//! picks one octave `i` with `P(i) = b^i / S`, `S = sum_j b^j`, and weighs
//! its single-scattering estimate by `S`. The camera ray's transmittance is
//! unchanged. With `N = 1` (or `b = 0`) the only octave is 0 with weight 1
//! and no random number is drawn, so the estimate is bit-identical to
//! single scattering.

use crate::media::{MediumCoefficients, MsParams};
use crate::sampler::Sampler;

/// The octave chosen for one shadow ray.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Octave {
    /// Factor on the shadow ray's extinction: `a^i`.
    pub sigma_scale: f32,
    /// Factor on every lobe's anisotropy: `c^i`.
    pub g_scale: f32,
    /// Estimator weight `S = sum_j b^j`.
    pub weight: f32,
}

impl Octave {
    /// Plain single scattering (octave 0 of one).
    pub const SINGLE: Octave = Octave { sigma_scale: 1.0, g_scale: 1.0, weight: 1.0 };

    /// Picks an octave for `ms` (one sampler dimension when more than one
    /// octave has a non-zero probability).
    pub fn choose(ms: &MsParams, sampler: &mut Sampler) -> Octave {
        let n = ms.octaves.max(1);
        let b = ms.contribution.clamp(0.0, 1.0);
        if n == 1 || b == 0.0 {
            return Octave::SINGLE;
        }
        // S and the inverse CDF by summation: N <= 64 terms, and the
        // closed form (1 - b^N) / (1 - b) loses digits as b -> 1.
        let s: f32 = (0..n).map(|i| b.powi(i as i32)).sum();
        let target = sampler.get1() * s;
        let mut acc = 0.0;
        let mut i = n - 1;
        for k in 0..n {
            acc += b.powi(k as i32);
            if target < acc {
                i = k;
                break;
            }
        }
        Octave {
            sigma_scale: ms.attenuation.powi(i as i32),
            g_scale: ms.eccentricity.powi(i as i32),
            weight: s,
        }
    }

    /// The coefficients with every lobe's `g` scaled (the phase function of
    /// this octave).
    pub fn phase_coefficients(&self, c: &MediumCoefficients) -> MediumCoefficients {
        let mut o = *c;
        if self.g_scale != 1.0 {
            for l in &mut o.lobes[..o.lobe_count] {
                l.g *= self.g_scale;
            }
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The octave frequencies over 20000 draws match P(i) = b^i / S within
    /// 5 binomial standard deviations, and the weight is S.
    #[test]
    fn octave_probabilities() {
        let ms = MsParams { octaves: 4, attenuation: 0.25, contribution: 0.5, eccentricity: 0.8 };
        let s = 1.0 + 0.5 + 0.25 + 0.125;
        let n = 20000;
        let mut counts = [0u32; 4];
        for k in 0..n {
            let mut smp = Sampler::new(1, 2, 3, k);
            smp.start_vertex(0);
            let o = Octave::choose(&ms, &mut smp);
            assert!((o.weight - s).abs() < 1e-6);
            let i = (o.sigma_scale.ln() / 0.25f32.ln()).round() as usize;
            assert!((o.g_scale - 0.8f32.powi(i as i32)).abs() < 1e-6);
            counts[i] += 1;
        }
        for (i, &c) in counts.iter().enumerate() {
            let p = 0.5f64.powi(i as i32) / s as f64;
            let sd = (n as f64 * p * (1.0 - p)).sqrt();
            assert!((c as f64 - n as f64 * p).abs() < 5.0 * sd, "octave {i}: {c}");
        }
    }

    #[test]
    fn one_octave_is_single_scattering_and_draws_nothing() {
        let ms = MsParams { octaves: 1, ..Default::default() };
        let mut a = Sampler::new(0, 0, 0, 0);
        let mut b = a.clone();
        assert_eq!(Octave::choose(&ms, &mut a), Octave::SINGLE);
        assert_eq!(a.get1().to_bits(), b.get1().to_bits());
    }
}
