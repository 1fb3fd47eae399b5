//! Light selection by power (pbrt-v4's `PowerLightSampler`, with a
//! uniform floor).
//!
//! Next-event estimation picks one light per event. Picking uniformly
//! spends as many samples on a dim sky as on the sun: on cloud64 (a sun of
//! irradiance 10 and a sky of radiance 0.1) half the shadow rays went to
//! the sky, whose light phase sampling finds well anyway. A light is
//! picked instead with probability
//!
//! `P(i) = (1 - FLOOR) Phi_i / sum_j Phi_j + FLOOR / n`
//!
//! over the `n` lights a table covers, `Phi` the light's emitted power
//! (luminance of the RGB power, [`light_power`]). The floor keeps every
//! light sampled now and then: power is a poor guess of a light's
//! contribution where it is far away or occluded, and a light that light
//! sampling never picks would be left to phase and BSDF sampling alone.
//!
//! Powers of lights at infinity (distant lights, the sky) are defined over
//! a disk of the scene's bounding radius, as in pbrt: `Phi = pi r^2 E` for
//! a distant light, `4 pi^2 r^2 L` for a uniform sky.
//!
//! Two tables serve the integrator (module docs of
//! [`crate::transport`]): every light (every vertex; a medium vertex
//! whose ray ran the ray estimator skips the local lights it picks, which
//! that estimator has covered) and the local lights (the ray estimator of
//! equiangular sampling). An emitter hit by a phase- or BSDF-sampled ray
//! weighs its MIS with the table that sampled it there.

// `!(x > 0.0)` is deliberate: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::lights::Light;
use crate::math::{PI, Rgb};

/// Share of the selection probability spread uniformly (module docs).
pub const FLOOR: f32 = 0.1;

/// A discrete distribution over a scene's lights.
#[derive(Clone, Debug, Default)]
pub struct LightSelect {
    /// Per light, its selection probability (0 for lights outside the
    /// table).
    pdf: Vec<f32>,
    /// Running sums of `pdf`, ending at 1 (when any light is in).
    cdf: Vec<f32>,
}

impl LightSelect {
    /// The table over the lights `i` with `include(i)`, from their powers.
    pub fn new(power: &[f32], include: impl Fn(usize) -> bool) -> LightSelect {
        let members: Vec<usize> = (0..power.len()).filter(|&i| include(i)).collect();
        let mut pdf = vec![0.0f32; power.len()];
        if members.is_empty() {
            return LightSelect { cdf: vec![0.0; power.len()], pdf };
        }
        let clean = |p: f32| if p.is_finite() && p > 0.0 { p } else { 0.0 };
        let total: f64 = members.iter().map(|&i| f64::from(clean(power[i]))).sum();
        let n = members.len() as f64;
        let floor = if total > 0.0 { f64::from(FLOOR) } else { 1.0 };
        for &i in &members {
            let share = if total > 0.0 { f64::from(clean(power[i])) / total } else { 0.0 };
            pdf[i] = ((1.0 - floor) * share + floor / n) as f32;
        }
        let mut cdf = Vec::with_capacity(pdf.len());
        let mut run = 0.0f64;
        for &p in &pdf {
            run += f64::from(p);
            cdf.push(run as f32);
        }
        LightSelect { pdf, cdf }
    }

    /// Whether the table holds no light.
    pub fn is_empty(&self) -> bool {
        self.cdf.last().is_none_or(|&c| !(c > 0.0))
    }

    /// A light for `u` in [0, 1): `(index, probability)`.
    pub fn sample(&self, u: f32) -> Option<(usize, f32)> {
        let total = *self.cdf.last()?;
        if !(total > 0.0) {
            return None;
        }
        let x = u * total;
        // The first light whose running sum passes x, skipping lights
        // outside the table (their sum does not grow).
        let i = self.cdf.partition_point(|&c| c <= x).min(self.cdf.len() - 1);
        let i = (i..self.pdf.len()).chain((0..i).rev()).find(|&k| self.pdf[k] > 0.0)?;
        Some((i, self.pdf[i]))
    }

    /// The probability of light `i`.
    pub fn pdf(&self, i: usize) -> f32 {
        self.pdf.get(i).copied().unwrap_or(0.0)
    }
}

fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// A light's emitted power (the luminance of its RGB power), lights at
/// infinity over a disk of radius `scene_radius` (module docs).
pub fn light_power(light: &Light, scene_radius: f32) -> f32 {
    let disk = PI * scene_radius * scene_radius;
    let phi = match light {
        Light::Point { intensity, .. } => luminance(*intensity) * 4.0 * PI,
        Light::Spot { intensity, cos_outer, cos_inner, .. } => {
            // The smoothstep edge's cone, taken at its mid angle.
            luminance(*intensity) * 2.0 * PI * (1.0 - 0.5 * (cos_outer + cos_inner))
        }
        Light::Distant { irradiance, .. } => luminance(*irradiance) * disk,
        Light::Quad { edge1, edge2, radiance, two_sided, .. } => {
            let sides = if *two_sided { 2.0 } else { 1.0 };
            luminance(*radiance) * PI * edge1.cross(*edge2).length() * sides
        }
        Light::Disk { radius, radiance, two_sided, .. } => {
            let sides = if *two_sided { 2.0 } else { 1.0 };
            luminance(*radiance) * PI * PI * radius * radius * sides
        }
        Light::Sphere { radius, radiance, .. } => luminance(*radiance) * PI * 4.0 * PI * radius * radius,
        Light::Sky(sky) => luminance(sky.mean_radiance()) * 4.0 * PI * disk,
        Light::Media(m) => luminance(m.power()),
    };
    if phi.is_finite() && phi > 0.0 { phi } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probabilities_follow_power_with_a_floor() {
        let t = LightSelect::new(&[9.0, 1.0, 0.0], |_| true);
        let (a, b, c) = (t.pdf(0), t.pdf(1), t.pdf(2));
        assert!((a - (0.9 * 0.9 + 0.1 / 3.0)).abs() < 1e-6, "{a}");
        assert!((b - (0.9 * 0.1 + 0.1 / 3.0)).abs() < 1e-6, "{b}");
        assert!((c - 0.1 / 3.0).abs() < 1e-6, "{c}");
        assert!((a + b + c - 1.0).abs() < 1e-6);
    }

    /// Sampling with stratified u reproduces the probabilities, and never
    /// returns a light outside the table.
    #[test]
    fn sampling_matches_pdf() {
        let t = LightSelect::new(&[3.0, 5.0, 2.0, 7.0], |i| i != 1);
        let n = 100_000;
        let mut counts = [0usize; 4];
        for k in 0..n {
            let (i, p) = t.sample((k as f32 + 0.5) / n as f32).unwrap();
            assert_eq!(p, t.pdf(i));
            counts[i] += 1;
        }
        assert_eq!(counts[1], 0);
        for i in [0, 2, 3] {
            let f = counts[i] as f32 / n as f32;
            assert!((f - t.pdf(i)).abs() < 1e-3, "light {i}: {f} vs {}", t.pdf(i));
        }
        assert_eq!(t.pdf(1), 0.0);
    }

    #[test]
    fn empty_and_zero_power_tables() {
        let t = LightSelect::new(&[1.0, 2.0], |_| false);
        assert!(t.is_empty());
        assert!(t.sample(0.5).is_none());
        let z = LightSelect::new(&[0.0, 0.0], |_| true);
        assert_eq!((z.pdf(0), z.pdf(1)), (0.5, 0.5));
        assert!(LightSelect::new(&[], |_| true).sample(0.3).is_none());
    }
}
