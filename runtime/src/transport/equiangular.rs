//! Equiangular sampling (Kulla & Fajardo 2012; docs/architecture.md) toward
//! point, spot and area lights, combined with distance sampling, for
//! single scattering along camera and indirect rays.
//!
//! For a ray `o + t d` on `[t_a, t_b]` and a point `x_L`:
//! `delta = dot(x_L - o, d)`, `D = |x_L - o - delta d|`,
//! `theta_{a,b} = atan2(t_{a,b} - delta, D)`,
//! `t = delta + D tan(theta_a + xi (theta_b - theta_a))`,
//! `pdf(t) = D / ((theta_b - theta_a) (D^2 + (t - delta)^2))`.
//! When `D` or `theta_b - theta_a` is too small for this to be evaluated
//! accurately ([`Equiangular::new`] returns `None`) the estimators fall
//! back to uniform (tracking) or distance sampling alone (marching).
//!
//! The ray estimator under tracking ([`super::ray_direct_tracked`]):
//! choose a local light by power, aim at a point on it
//! ([`Light::aim_point`]), and take one equiangular sample `t` on the free
//! flight's extent *up to its collision*, weighted by the flight's
//! throughput there ([`super::tracking::FlightTrace`]). Since
//! `E[beta(t) 1(t < t_collision)] = T(t)` per channel (ratio tracking's
//! identity), this is an unbiased estimate of the single-scattering
//! integral that needs no transmittance walk of its own, and it aims
//! where the camera transmittance is significant: in dense media the
//! interval ends near where the ray enters. The estimator and the
//! collision's light sample share each light by a weight that sums to 1
//! at every `t` (`eq_share`: the power heuristic of the equiangular
//! density over the whole line against the majorant, a stand-in for the
//! collision density), and each skips its shadow ray by Russian roulette
//! where its share is small: thin media leave the light to equiangular
//! sampling, dense media to collisions, so equiangular sampling is never
//! worse than distance sampling alone (`transport_equiangular.rs`).
//! (Measured on `examples/dense_sphere.toml`, single scattering, 16 spp,
//! RMSE outside the light's pixels: 0.0105 against 0.0241 for distance
//! sampling alone, and at 4x its density 0.0186 against 0.0223, where the
//! one-sample MIS this replaced, with a ratio-tracked camera
//! transmittance, was 0.0221 at twice the shader calls.)
//!
//! Under decoupled marching ([`super::ray_direct`]) the march table gives
//! an exact, evaluable distance pdf and a free camera transmittance, so
//! the estimator combines equiangular and the table's distance sampling
//! by one-sample MIS (probability 1/2 each, 1 for distance sampling when
//! equiangular is unavailable), weighing the integrand by
//! `1 / (c_eq p_eq(t) + c_dist p_dist(t))`, the balance heuristic; the
//! collisions there skip local lights.
//!
//! The direction at the sampled point is then MIS-weighted against phase
//! sampling with the same directional weights as next-event estimation at
//! a free-flight vertex, so that phase-sampled rays hitting the light keep
//! their weights: for each `(t, w)` the two directional weights sum to 1,
//! whichever unbiased estimator of the `t` integral each strategy uses.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use crate::geometry::Ray;

/// Equiangular sampling of `t` in `[t_a, t_b]` toward a point.
#[derive(Copy, Clone, Debug)]
pub struct Equiangular {
    delta: f32,
    d: f32,
    theta_a: f32,
    theta_b: f32,
    t_a: f32,
    t_b: f32,
}

impl Equiangular {
    /// `None` when the point is (nearly) on the ray's line or the
    /// interval subtends (nearly) no angle from it: the pdf would be
    /// a spike that f32 cannot represent.
    pub fn new(ray: &Ray, x_l: Vec3, t_a: f32, t_b: f32) -> Option<Equiangular> {
        if !(t_b > t_a) || !t_a.is_finite() || !t_b.is_finite() {
            return None;
        }
        let v = x_l - ray.o;
        let delta = v.dot(ray.d);
        let d = (v - delta * ray.d).length();
        let scale = (t_a - delta).abs().max((t_b - delta).abs()).max(f32::MIN_POSITIVE);
        if !(d > 1e-5 * scale) {
            return None;
        }
        let theta_a = (t_a - delta).atan2(d);
        let theta_b = (t_b - delta).atan2(d);
        if !(theta_b - theta_a > 1e-6) {
            return None;
        }
        Some(Equiangular { delta, d, theta_a, theta_b, t_a, t_b })
    }

    /// A distance in `[t_a, t_b]` for `u` in [0, 1).
    pub fn sample(&self, u: f32) -> f32 {
        let theta = self.theta_a + u * (self.theta_b - self.theta_a);
        (self.delta + self.d * theta.tan()).clamp(self.t_a, self.t_b)
    }

    /// The density of [`Self::sample`] at `t` (0 outside the interval).
    pub fn pdf(&self, t: f32) -> f32 {
        if !(t >= self.t_a && t <= self.t_b) {
            return 0.0;
        }
        let x = t - self.delta;
        self.d / ((self.theta_b - self.theta_a) * (self.d * self.d + x * x))
    }
}

/// The equiangular density toward `x_l` over the whole line of `ray`,
/// `D / (pi (D^2 + (t - delta)^2))`: a fixed function of `t`, for MIS
/// weights (0 when `x_l` is on the line).
pub fn line_pdf(ray: &Ray, x_l: Vec3, t: f32) -> f32 {
    let v = x_l - ray.o;
    let delta = v.dot(ray.d);
    let d = (v - delta * ray.d).length();
    let x = t - delta;
    d / (std::f32::consts::PI * (d * d + x * x))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pdf integrates to 1 over the interval (midpoint rule, 200000
    /// cells) and the sampled CDF matches it: P(t < m) from 20000
    /// stratified samples equals the integral of the pdf up to m.
    #[test]
    fn pdf_normalised_and_matches_sampling() {
        let ray = Ray::new(Vec3::new(0.0, 0.0, 0.0), Vec3::X, 0.0);
        for (xl, ta, tb) in [(Vec3::new(1.0, 0.3, 0.0), 0.0, 4.0), (Vec3::new(-2.0, 0.0, 1.5), 0.5, 2.0)] {
            let e = Equiangular::new(&ray, xl, ta, tb).unwrap();
            let n = 200000;
            let h = (tb - ta) / n as f32;
            let total: f64 = (0..n).map(|i| e.pdf(ta + (i as f32 + 0.5) * h) as f64 * h as f64).sum();
            assert!((total - 1.0).abs() < 1e-3, "{total}");
            let m = 0.5 * (ta + tb);
            let cdf_m: f64 = (0..n / 2).map(|i| e.pdf(ta + (i as f32 + 0.5) * h) as f64 * h as f64).sum();
            let k = 20000;
            let below = (0..k).filter(|&i| e.sample((i as f32 + 0.5) / k as f32) < m).count();
            assert!((below as f64 / k as f64 - cdf_m).abs() < 1e-3, "{below} {cdf_m}");
        }
    }

    #[test]
    fn degenerate_configurations_are_refused() {
        let ray = Ray::new(Vec3::ZERO, Vec3::X, 0.0);
        // On the line of the ray.
        assert!(Equiangular::new(&ray, Vec3::new(2.0, 0.0, 0.0), 0.0, 4.0).is_none());
        // Empty interval.
        assert!(Equiangular::new(&ray, Vec3::new(2.0, 1.0, 0.0), 1.0, 1.0).is_none());
        // Far away, tiny interval: no angle.
        assert!(Equiangular::new(&ray, Vec3::new(0.0, 1e6, 0.0), 0.0, 1e-3).is_none());
        // Samples stay finite and in range near (not at) the line.
        let e = Equiangular::new(&ray, Vec3::new(2.0, 1e-4, 0.0), 0.0, 4.0).unwrap();
        for i in 0..100 {
            let t = e.sample(i as f32 / 100.0);
            assert!((0.0..=4.0).contains(&t) && e.pdf(t).is_finite() && e.pdf(t) > 0.0);
        }
    }
}
