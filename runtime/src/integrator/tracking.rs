//! Unbiased tracking (`method = "tracking"`): spectral delta tracking for
//! free flights and residual ratio tracking for transmittance.
//!
//! - Free flight: delta tracking with the segment's *scalar* majorant `mu`
//!   (>= every channel's sigma_t). A tentative collision is real with the
//!   channel-independent probability `P_r = avg(sigma_t)/mu`, null
//!   otherwise, and the throughput is reweighted per channel by
//!   `sigma_s,c / (mu P_r)` (real: a scattering event) or
//!   `(mu - sigma_t,c) / (mu (1 - P_r))` (null) (spectral tracking, Kutz
//!   et al. 2017). This is unbiased for chromatic media in every channel;
//!   for grey media the null weight is 1 and the real weight the albedo.
//!   A real collision never ends the path by "analog" absorption: the
//!   albedo goes into the throughput and Russian roulette in the path loop
//!   ends paths (after `rr_depth` events). Measured on cloud64 (albedo 0.9,
//!   multiple scattering, 64 spp): RMSE 0.0583 with analog absorption
//!   (`P_a = avg(sigma_a)/mu` ended the path), 0.0495 with this, for 7%
//!   more shader calls; the early, bright events are the ones analog
//!   absorption made noisy. Emission per unit length is
//!   collected at every tentative collision as `beta * emission / mu`
//!   (pbrt-v4), unbiased because collisions have density `mu` against the
//!   majorant transmittance.
//! - Transmittance: the control extinction `sigma_ctrl` in closed form
//!   times ratio tracking on the residual (Novak et al. 2014); exact for
//!   homogeneous media. Russian roulette below 0.1 bounds the cost.
//!
//! Majorant violations (sigma_t above `sigma_maj` at a free-flight
//! collision, or `|sigma_t - sigma_ctrl|` above `residual_maj` in ratio
//! tracking) make the estimate biased; they are counted in
//! [`Counters::majorant_violations`] and printed in the render summary.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::ops::ControlFlow;

use glam::Vec3;

use super::{Accum, Counters};
use crate::geometry::Ray;
use crate::math::{Rgb, average};
use crate::media::{MajorantSegment, MediumCoefficients, coefficients_dir, for_each_segment, sigma_t_dir};
use crate::sampler::Sampler;
use crate::scene::Scene;

/// Relative slack before a sample counts as above its majorant (f32
/// rounding of sums of coefficients).
pub(super) const VIOLATION_SLACK: f32 = 1e-5;

/// How a free flight ended.
pub(super) enum Flight {
    /// A real scattering collision at a point with these coefficients.
    Scatter(Vec3, MediumCoefficients),
    /// The path ended (absorbed, or a zero throughput).
    Absorbed,
    /// No collision before the end of the segments.
    Through,
}

/// Where a free flight finds its segments: a list made already, or the
/// media, walked as the flight goes (it stops at its real collision, so
/// the rest of the ray is never traversed).
pub(super) enum Segments<'a> {
    List(&'a [MajorantSegment]),
    Walk { t_end: f32, scratch: &'a mut Vec<MajorantSegment> },
}

/// Delta-tracks `ray` through its segments, updating `beta` and adding
/// emission into `acc`.
pub(super) fn free_flight(
    scene: &Scene,
    ray: &Ray,
    segs: Segments,
    sampler: &mut Sampler,
    beta: &mut Rgb,
    acc: &mut Accum,
    ctr: &mut Counters,
) -> Flight {
    // The first tentative collision's two numbers come from the sequence
    // (stratified where it matters: is the first thing along the ray hit
    // or not); later ones from the cheap hashed stream.
    let mut first = true;
    let next = |sampler: &mut Sampler, first: bool| if first { sampler.get1() } else { sampler.hashed() };
    let mut end = Flight::Through;
    let mut visit = |seg: &MajorantSegment| -> ControlFlow<()> {
        let mu = seg.sigma_maj;
        if !(mu > 0.0) {
            return ControlFlow::Continue(());
        }
        let mut t = seg.t0;
        loop {
            t -= (1.0 - next(sampler, first)).ln() / mu;
            if !(t < seg.t1) {
                return ControlFlow::Continue(());
            }
            let p = ray.at(t);
            let c = coefficients_dir(&scene.media, p, ray.d, ray.time);
            ctr.medium_evals += 1;
            if c.emission != Rgb::ZERO {
                acc.add(*beta * c.emission / mu);
            }
            let sigma_s = c.sigma_s();
            let sigma_t = c.sigma_a + sigma_s;
            if sigma_t.max_element() > mu * (1.0 + VIOLATION_SLACK) {
                ctr.majorant_violations += 1;
            }
            // Real or null collision; a real one always scatters, with
            // the albedo in the weight (absorption is left to Russian
            // roulette in the path loop).
            let p_real = (average(sigma_t) / mu).clamp(0.0, 1.0);
            let u_real = next(sampler, first);
            first = false;
            if u_real < p_real {
                ctr.real_collisions += 1;
                *beta *= sigma_s / (mu * p_real);
                end = if beta.max_element() > 0.0 { Flight::Scatter(p, c) } else { Flight::Absorbed };
                return ControlFlow::Break(());
            }
            ctr.null_collisions += 1;
            if !(p_real < 1.0) {
                end = Flight::Absorbed;
                return ControlFlow::Break(());
            }
            *beta *= (Rgb::splat(mu) - sigma_t) / (mu * (1.0 - p_real));
            if beta.max_element() <= 0.0 {
                end = Flight::Absorbed;
                return ControlFlow::Break(());
            }
        }
    };
    match segs {
        Segments::List(list) => {
            for seg in list {
                if visit(seg).is_break() {
                    break;
                }
            }
        }
        Segments::Walk { t_end, scratch } => {
            let _ = for_each_segment(&scene.media, ray, 0.0, t_end, scratch, visit);
        }
    }
    end
}

/// Unbiased transmittance estimate of the media along `ray` on `[0, tmax]`
/// (residual ratio tracking; see the module docs). Segments are walked as
/// the estimate goes, so Russian roulette ends the traversal too.
pub fn transmittance(
    scene: &Scene,
    ray: &Ray,
    tmax: f32,
    sampler: &mut Sampler,
    segs: &mut Vec<MajorantSegment>,
    ctr: &mut Counters,
) -> Rgb {
    let mut tr = Rgb::ONE;
    let _ = for_each_segment(&scene.media, ray, 0.0, tmax, segs, |seg| {
        let ctrl = seg.sigma_ctrl;
        tr *= (-ctrl * (seg.t1 - seg.t0)).exp();
        let mu = seg.residual_maj;
        if mu > 0.0 {
            let mut t = seg.t0;
            loop {
                t -= (1.0 - sampler.hashed()).ln() / mu;
                if !(t < seg.t1) {
                    break;
                }
                let sigma_t = sigma_t_dir(&scene.media, ray.at(t), ray.d, ray.time);
                ctr.medium_evals += 1;
                let residual = sigma_t - ctrl;
                if residual.abs().max_element() > mu * (1.0 + VIOLATION_SLACK) {
                    ctr.majorant_violations += 1;
                }
                tr *= Rgb::ONE - residual / mu;
                // Russian roulette once the estimate is small keeps the
                // cost bounded without bias.
                let m = tr.max_element();
                if m < 0.1 {
                    let q = 1.0 - m.max(0.0) / 0.1;
                    if sampler.hashed() < q {
                        tr = Rgb::ZERO;
                        return ControlFlow::Break(());
                    }
                    tr /= 1.0 - q;
                }
            }
        }
        if tr.max_element() <= 0.0 {
            tr = Rgb::ZERO;
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    });
    tr
}

/// A distance pdf for the distance-sampling half of equiangular MIS under
/// tracking: piecewise exponential over the ray's segments with rate
/// `avg(sigma_ctrl) + residual_maj / 2` (the exact analog density
/// `sigma_t T` for a grey homogeneous medium), normalised over the
/// segments. Its pdf can be evaluated anywhere, which free-flight
/// sampling's cannot in heterogeneous media.
pub(super) struct ExpDistance<'a> {
    segs: &'a [MajorantSegment],
    /// `1 - exp(-R_total)`, the normalisation.
    mass: f32,
}

impl<'a> ExpDistance<'a> {
    fn rate(s: &MajorantSegment) -> f32 {
        let r = average(s.sigma_ctrl) + 0.5 * s.residual_maj;
        if r > 0.0 { r } else { s.sigma_maj.max(0.0) }
    }

    pub(super) fn new(segs: &'a [MajorantSegment]) -> Option<ExpDistance<'a>> {
        let r_total: f32 = segs.iter().map(|s| Self::rate(s) * (s.t1 - s.t0)).sum();
        let mass = -(-r_total).exp_m1();
        if mass > 0.0 && mass.is_finite() { Some(ExpDistance { segs, mass }) } else { None }
    }

    /// The range of `t` with a non-zero pdf.
    pub(super) fn extent(&self) -> (f32, f32) {
        (self.segs[0].t0, self.segs[self.segs.len() - 1].t1)
    }

    pub(super) fn sample(&self, u: f32) -> Option<f32> {
        // Optical depth at which the CDF reaches u.
        let target = -(-u * self.mass).ln_1p();
        let mut r_acc = 0.0;
        for s in self.segs {
            let r = Self::rate(s);
            let dr = r * (s.t1 - s.t0);
            if r > 0.0 && r_acc + dr >= target {
                let t = s.t0 + (target - r_acc) / r;
                return Some(t.clamp(s.t0, s.t1));
            }
            r_acc += dr;
        }
        // Rounding at u -> 1: the end of the last sampled segment.
        self.segs.iter().rev().find(|s| Self::rate(s) > 0.0).map(|s| s.t1)
    }

    pub(super) fn pdf(&self, t: f32) -> f32 {
        let mut r_acc = 0.0;
        for s in self.segs {
            let r = Self::rate(s);
            if t < s.t0 {
                return 0.0;
            }
            if t <= s.t1 {
                return r * (-(r_acc + r * (t - s.t0))).exp() / self.mass;
            }
            r_acc += r * (s.t1 - s.t0);
        }
        0.0
    }
}
