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

use super::mis::EmissionMis;
use super::path::{Counters, Flight, Path, Walker, emission_attr};
use crate::build::Scene;
use crate::geometry::Ray;
use crate::math::{Rgb, average};
use crate::media::volume::ray::RayContext;
use crate::media::{MajorantSegment, coefficients_dir, for_each_segment, sigma_t_dir};
use crate::media_light::MediaLight;
use crate::sampler::Sampler;

/// Relative slack before a sample counts as above its majorant (f32
/// rounding of sums of coefficients).
pub(super) const VIOLATION_SLACK: f32 = 1e-5;

/// Where a free flight finds its segments: a list made already, or the
/// media up to `t_end`, walked as the flight goes into the walker's
/// scratch list (it stops at its real collision, so the rest of the ray
/// is never traversed).
pub(crate) enum Segments<'a> {
    List(&'a [MajorantSegment]),
    Walk { t_end: f32 },
}

/// What a free flight saw, for the ray estimator of local lights
/// ([`super::ray_direct`]): where its occupied segments began, where it
/// stopped (its collision, or the end of its segments), and the
/// throughput after each null collision that changed it. `beta(t)` read
/// from it (the throughput before the flight, or the last entry before
/// `t`), times the indicator `t < end`, is an unbiased estimate of the
/// camera transmittance to `t` per channel: ratio tracking's identity.
/// It also keeps the majorant of each segment it entered, `(t1, mu)` in
/// order: a deterministic function of `t` that both of the ray's
/// estimators of local lights can read for their weights.
#[derive(Default)]
pub struct FlightTrace {
    pub(crate) start: f32,
    pub(crate) end: f32,
    pub(crate) nulls: Vec<(f32, Rgb)>,
    majorants: Vec<(f32, f32)>,
}

impl FlightTrace {
    fn clear(&mut self) {
        self.start = f32::INFINITY;
        self.end = f32::NEG_INFINITY;
        self.nulls.clear();
        self.majorants.clear();
    }

    /// The majorant at `t`, for `t` inside a segment the flight entered
    /// (0 elsewhere).
    pub(crate) fn majorant_at(&self, t: f32) -> f32 {
        let i = self.majorants.partition_point(|&(t1, _)| t1 < t);
        self.majorants.get(i).map_or(0.0, |&(_, mu)| mu)
    }

    /// The throughput at `t` of a flight that began with `beta0` (for `t`
    /// before [`Self::end`]).
    pub(crate) fn beta_at(&self, beta0: Rgb, t: f32) -> Rgb {
        let i = self.nulls.partition_point(|&(tn, _)| tn < t);
        if i == 0 { beta0 } else { self.nulls[i - 1].1 }
    }
}

impl Walker<'_> {
    /// Delta-tracks the path's ray through its segments, updating the path's
    /// throughput and adding emission into its sample (weighted by `emis`
    /// against the media light's samples; none inside the emitting cells of
    /// `skip`, whose emission the track-length estimator gathers); records
    /// what it saw into `trace` when given.
    pub(crate) fn free_flight(
        &mut self,
        path: &mut Path,
        segs: Segments,
        emis: Option<&EmissionMis>,
        skip: Option<&MediaLight>,
        mut trace: Option<&mut FlightTrace>,
    ) -> Flight {
        let scene = self.scene;
        let (ray, ctx, beta, acc) = (&path.ray, &path.ctx, &mut path.beta, &mut path.acc);
        let (sampler, ctr) = (&mut *self.sampler, &mut *self.ctr);
        if let Some(tr) = trace.as_deref_mut() {
            tr.clear();
        }
        // The first tentative collision's two numbers come from the sequence
        // (stratified where it matters: is the first thing along the ray hit
        // or not); later ones from the cheap hashed stream.
        let mut first = true;
        let next = |sampler: &mut Sampler, first: bool| if first { sampler.get1() } else { sampler.hashed() };
        let mut end = Flight::Through;
        let mut visit = |seg: &MajorantSegment| -> ControlFlow<()> {
            let mu = seg.sigma_maj;
            if let Some(tr) = trace.as_deref_mut() {
                tr.majorants.push((seg.t1, mu.max(0.0)));
            }
            if !(mu > 0.0) {
                return ControlFlow::Continue(());
            }
            let mut t = seg.t0;
            if let Some(tr) = trace.as_deref_mut() {
                tr.start = tr.start.min(seg.t0);
                tr.end = seg.t1;
            }
            loop {
                t -= (1.0 - next(sampler, first)).ln() / mu;
                if !(t < seg.t1) {
                    return ControlFlow::Continue(());
                }
                let p = ray.at(t);
                let c = coefficients_dir(&scene.media, p, ray.d, ray.time, ctx);
                ctr.medium_evals += 1;
                if c.emission != Rgb::ZERO && !skip.is_some_and(|m| m.covers(p)) {
                    let w = emis.map_or(1.0, |e| e.weight(p));
                    let attr = emission_attr(scene, p, ray.d, ray.time, ctx, ctr);
                    acc.add(*beta * c.emission * (w / mu), &attr);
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
                if let Some(tr) = trace.as_deref_mut() {
                    // Whatever happens here, the flight's throughput changes
                    // at t or the flight ends at t.
                    tr.end = t;
                }
                if u_real < p_real {
                    ctr.real_collisions += 1;
                    *beta *= sigma_s / (mu * p_real);
                    end = if beta.max_element() > 0.0 { Flight::Scatter(p, c, t) } else { Flight::Absorbed };
                    return ControlFlow::Break(());
                }
                ctr.null_collisions += 1;
                if !(p_real < 1.0) {
                    end = Flight::Absorbed;
                    return ControlFlow::Break(());
                }
                let w = (Rgb::splat(mu) - sigma_t) / (mu * (1.0 - p_real));
                *beta *= w;
                if beta.max_element() <= 0.0 {
                    end = Flight::Absorbed;
                    return ControlFlow::Break(());
                }
                if let Some(tr) = trace.as_deref_mut() {
                    tr.end = seg.t1;
                    if w != Rgb::ONE {
                        tr.nulls.push((t, *beta));
                    }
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
            Segments::Walk { t_end } => {
                let _ = for_each_segment(&scene.media, ray, 0.0, t_end, self.segs, visit);
            }
        }
        end
    }
}

/// Unbiased transmittance estimate of the media along `ray` on `[0, tmax]`
/// (residual ratio tracking; see the module docs), for a lookup outside a
/// path (no calling ray: [`RayContext::NONE`]). Segments are walked as the
/// estimate goes, so Russian roulette ends the traversal too.
pub fn transmittance(
    scene: &Scene,
    ray: &Ray,
    tmax: f32,
    sampler: &mut Sampler,
    segs: &mut Vec<MajorantSegment>,
    ctr: &mut Counters,
) -> Rgb {
    Walker::new(scene, sampler, segs, ctr).transmittance(ray, &RayContext::NONE, tmax)
}

/// How much denser than a shadow ray's the tentative collisions of
/// [`Walker::transmittance_to`] are (ratio tracking is unbiased for any
/// rate; a higher one lowers its variance, `E[T^2] / T^2 = exp(int sigma^2
/// / mu)`). Measured on a camera ray through fire.toml's flame (4 emission
/// samples): relative standard deviation per path 0.40 at 1, 0.24 at 3,
/// 0.16 at 8, for 9.5, 12.6 and 20.1 medium evaluations per path.
pub(crate) const EMISSION_WALK_FACTOR: f32 = 6.0;

impl Walker<'_> {
    /// Unbiased transmittance estimate of the media along `ray` (calling
    /// ray `ctx`) on `[0, tmax]` (residual ratio tracking; see the module
    /// docs). Segments are walked as the estimate goes, so Russian roulette
    /// ends the traversal too.
    pub fn transmittance(&mut self, ray: &Ray, ctx: &RayContext, tmax: f32) -> Rgb {
        let mut out = [Rgb::ZERO];
        self.ratio_track(ray, ctx, &[tmax], 1.0, &mut out);
        out[0]
    }

    /// Estimates of the transmittance from `ray.o` to each of the ascending
    /// distances `ts`, into `out`, from one ratio-tracking walk to the last,
    /// its collisions [`EMISSION_WALK_FACTOR`] times as dense as a shadow
    /// ray's.
    pub(crate) fn transmittance_to(&mut self, ray: &Ray, ctx: &RayContext, ts: &[f32], out: &mut [Rgb]) {
        self.ratio_track(ray, ctx, ts, EMISSION_WALK_FACTOR, out);
    }

    /// Residual ratio tracking from `ray.o` to the last of the ascending
    /// distances `ts`, tentative collisions at `factor` times each segment's
    /// residual majorant: `out[i]` is the running estimate where the walk
    /// passes `ts[i]`, an unbiased estimate of the transmittance there (0 for
    /// the distances after Russian roulette ends the walk, which it does once
    /// the estimate is small, bounding the cost without bias).
    fn ratio_track(&mut self, ray: &Ray, ctx: &RayContext, ts: &[f32], factor: f32, out: &mut [Rgb]) {
        let Some(&tmax) = ts.last() else {
            return;
        };
        let scene = self.scene;
        let (sampler, ctr) = (&mut *self.sampler, &mut *self.ctr);
        let mut tr = Rgb::ONE;
        let mut k = 0;
        let _ = for_each_segment(&scene.media, ray, 0.0, tmax, self.segs, |seg| {
            while k < ts.len() && ts[k] <= seg.t0 {
                out[k] = tr;
                k += 1;
            }
            let ctrl = seg.sigma_ctrl;
            let mu = seg.residual_maj * factor;
            let mut t = seg.t0;
            loop {
                let next = if mu > 0.0 { t - (1.0 - sampler.hashed()).ln() / mu } else { f32::INFINITY };
                let stop = next.min(seg.t1);
                while k < ts.len() && ts[k] <= stop {
                    out[k] = tr * (-ctrl * (ts[k] - t)).exp();
                    k += 1;
                }
                if !(next < seg.t1) {
                    tr *= (-ctrl * (seg.t1 - t)).exp();
                    break;
                }
                tr *= (-ctrl * (next - t)).exp();
                t = next;
                let sigma_t = sigma_t_dir(&scene.media, ray.at(t), ray.d, ray.time, ctx);
                ctr.medium_evals += 1;
                let residual = sigma_t - ctrl;
                if residual.abs().max_element() > mu * (1.0 + VIOLATION_SLACK) {
                    ctr.majorant_violations += 1;
                }
                tr *= Rgb::ONE - residual / mu;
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
            if tr.max_element() <= 0.0 {
                tr = Rgb::ZERO;
                return ControlFlow::Break(());
            }
            ControlFlow::Continue(())
        });
        for o in &mut out[k..] {
            *o = tr;
        }
    }
}
