//! Decoupled ray marching (`method = "decoupled"`; Kulla & Fajardo 2012;
//! docs/architecture.md, "Decoupled ray marching").
//!
//! A ray's occupied segments are marched once with step `h` and one
//! jittered offset per ray: inside a segment `[t0, t1]` the step
//! boundaries are `t0, t0 + u h, t0 + (u + 1) h, ...` and each step takes
//! the coefficients at its midpoint (piecewise-constant media). The table
//! holds, per step, the coefficients, sigma_t and the transmittance `T_k`
//! at its start, so that
//! - transmittance at any `t` is `T_k exp(-sigma_t,k (t - t_k))` (exact
//!   inside the piecewise-constant medium);
//! - the scattering-distance density is `p(t) = avg_c(sigma_s,c T_c(t)) / W`
//!   with `W` its integral: the mean channel's target, sampled exactly by
//!   picking a step by its mass, a channel by its share and an
//!   exponential inside the step; chromatic throughput is weighted per
//!   channel by `sigma_s,c T_c / (P p)`;
//! - emission along the ray is integrated in closed form per step;
//! - every light sample along the ray reuses the table.
//!
//! Invariants: steps are ascending and disjoint, cover exactly the
//! segments with `sigma_maj > 0` (empty space is skipped), `cdf` is
//! non-decreasing and ends at `W`. The estimate is biased by the step
//! (midpoint sampling of the coefficients) and converges as `h -> 0`; for
//! homogeneous media it is exact at any step.
//!
//! Default steps: `march_step` unset takes 1/64 of the ray's occupied
//! extent, `shadow_step` unset 1/32 of the shadow ray's. A ray never takes
//! more than [`MAX_STEPS`] steps (the step grows instead), which bounds the
//! table's memory whatever the settings.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::mis::EmissionMis;
use super::path::{Attr, Flight, Path, Walker, emission_attr};
use crate::build::groups::MAX_LIGHT_GROUPS;
use crate::geometry::Ray;
use crate::math::{Rgb, average, exp_integral};
use crate::media::volume::ray::RayContext;
use crate::media::{MajorantSegment, MediumCoefficients, coefficients_dir, merged_segments, sigma_t_dir};
use crate::sampler::Sampler;

/// Most steps one marched ray takes.
pub const MAX_STEPS: usize = 1 << 14;
/// Steps per occupied extent when no step is set (camera/indirect rays).
pub const AUTO_STEPS: f32 = 64.0;
/// Steps per occupied extent when no step is set (shadow rays).
pub const AUTO_SHADOW_STEPS: f32 = 32.0;

fn exp_integral_rgb(s: Rgb, dt: f32) -> Rgb {
    Rgb::new(exp_integral(s.x, dt), exp_integral(s.y, dt), exp_integral(s.z, dt))
}

/// The step of a march and its jitter: `step` if set (else from the
/// occupied extent, module docs), and `u` in [0, 1), the offset of the
/// first step boundary in steps.
#[derive(Copy, Clone, Debug)]
pub struct Steps {
    pub step: Option<f32>,
    pub u: f32,
}

/// One step of the table.
#[derive(Copy, Clone, Debug)]
pub struct Step {
    pub t0: f32,
    pub t1: f32,
    pub c: MediumCoefficients,
    pub sigma_t: Rgb,
    /// Transmittance from the ray origin to `t0`.
    pub tr0: Rgb,
    /// Per-channel scattering mass `sigma_s,c T0_c int exp(-sigma_t,c x)`.
    pub mass: Rgb,
    /// Running sum of `avg(mass)` up to and including this step.
    pub cdf: f32,
}

/// The march of one ray (see the module docs).
#[derive(Default, Debug)]
pub struct MarchTable {
    pub steps: Vec<Step>,
    /// `W`: the integral of the mean channel's `sigma_s T`.
    pub total: f32,
    /// Transmittance over the whole marched range.
    pub tr_end: Rgb,
    /// `integral T(t) emission(t) dt` over the marched range.
    pub emission: Rgb,
    /// `emission` by light group, when the media's emission is split
    /// among groups ([`crate::build::LightGroups::media_uniform`] `None`;
    /// otherwise all of it is that group's).
    pub emission_groups: [Rgb; MAX_LIGHT_GROUPS],
}

/// Step boundaries of `seg` for step `h` and jitter `u` in [0, 1): calls
/// `f(a, b)` for each step.
fn for_steps(seg: &MajorantSegment, h: f32, u: f32, mut f: impl FnMut(f32, f32)) {
    let mut a = seg.t0;
    let mut b = (seg.t0 + u * h).min(seg.t1);
    let mut k = 0.0f32;
    loop {
        if b > a {
            f(a, b);
        }
        if !(b < seg.t1) {
            break;
        }
        a = b;
        k += 1.0;
        // From the jittered origin, not by accumulation, so rounding does
        // not drift over thousands of steps.
        b = (seg.t0 + (u + k) * h).min(seg.t1);
        if !(b > a) {
            b = seg.t1;
        }
    }
}

/// The step for `segs`: `step` if set, else the occupied extent over
/// `auto`, never giving more than [`MAX_STEPS`] steps.
fn choose_step(segs: &[MajorantSegment], step: Option<f32>, auto: f32) -> Option<f32> {
    let occupied: f32 = segs.iter().filter(|s| s.sigma_maj > 0.0).map(|s| s.t1 - s.t0).sum();
    if !(occupied > 0.0) || !occupied.is_finite() {
        return None;
    }
    let h = step.unwrap_or(occupied / auto);
    let min_h = occupied / (MAX_STEPS as f32 - 2.0 * segs.len() as f32).max(1.0);
    Some(h.max(min_h))
}

impl MarchTable {
    /// Marches `ray` (calling ray `ctx`) over `segs` (its merged segments)
    /// by `steps`; each step's emission is weighted by `emis` at its
    /// midpoint (against the media light's samples). Uses the walker's
    /// scene and counters.
    pub fn build(
        &mut self,
        w: &mut Walker,
        ray: &Ray,
        ctx: &RayContext,
        segs: &[MajorantSegment],
        steps: Steps,
        emis: Option<&EmissionMis>,
    ) {
        let (scene, ctr) = (w.scene, &mut *w.ctr);
        let Steps { step, u } = steps;
        self.steps.clear();
        self.total = 0.0;
        self.tr_end = Rgb::ONE;
        self.emission = Rgb::ZERO;
        let uniform = scene.light_groups.media_uniform();
        if uniform.is_none() {
            self.emission_groups = [Rgb::ZERO; MAX_LIGHT_GROUPS];
        }
        let Some(h) = choose_step(segs, step, AUTO_STEPS) else {
            return;
        };
        let mut tr = Rgb::ONE;
        let mut cdf = 0.0f32;
        let mut emission = Rgb::ZERO;
        for seg in segs.iter().filter(|s| s.sigma_maj > 0.0) {
            for_steps(seg, h, u, |a, b| {
                let mid = ray.at(0.5 * (a + b));
                let c = coefficients_dir(&scene.media, mid, ray.d, ray.time, ctx);
                ctr.medium_evals += 1;
                let sigma_t = c.sigma_t();
                let dt = b - a;
                let integ = exp_integral_rgb(sigma_t, dt);
                let mass = c.sigma_s() * tr * integ;
                cdf += average(mass);
                if c.emission != Rgb::ZERO {
                    let e = c.emission * tr * integ * emis.map_or(1.0, |e| e.weight(mid));
                    emission += e;
                    if uniform.is_none() {
                        emission_attr(scene, mid, ray.d, ray.time, ctx, ctr)
                            .file(&mut self.emission_groups, e);
                    }
                }
                self.steps.push(Step { t0: a, t1: b, c, sigma_t, tr0: tr, mass, cdf });
                tr *= (-sigma_t * dt).exp();
            });
        }
        self.total = cdf;
        self.tr_end = tr;
        self.emission = emission;
    }

    /// The step containing `t`, if any.
    pub fn step_at(&self, t: f32) -> Option<&Step> {
        let i = self.steps.partition_point(|s| s.t1 < t);
        self.steps.get(i).filter(|s| s.t0 <= t && t <= s.t1)
    }

    /// Transmittance from the ray origin to `t` (inside or outside the
    /// marched range).
    pub fn transmittance_at(&self, t: f32) -> Rgb {
        let i = self.steps.partition_point(|s| s.t1 < t);
        match self.steps.get(i) {
            None => self.tr_end,
            Some(s) if t < s.t0 => s.tr0,
            Some(s) => s.tr0 * (-s.sigma_t * (t - s.t0)).exp(),
        }
    }

    /// The marched range `(first t0, last t1)`, if any step exists.
    pub fn extent(&self) -> Option<(f32, f32)> {
        Some((self.steps.first()?.t0, self.steps.last()?.t1))
    }

    /// Samples a scattering distance from `p(t)` (module docs): `u` picks
    /// the step and channel, `u2` the place inside it. Returns `(t, pdf)`.
    pub fn sample(&self, u: f32, u2: f32) -> Option<(f32, f32)> {
        if !(self.total > 0.0) {
            return None;
        }
        let target = u * self.total;
        let i = self.steps.partition_point(|s| s.cdf <= target).min(self.steps.len() - 1);
        let s = &self.steps[i];
        let m = s.mass.x + s.mass.y + s.mass.z;
        if !(m > 0.0) {
            return None;
        }
        let prev = if i == 0 { 0.0 } else { self.steps[i - 1].cdf };
        // The remainder of u inside this step chooses the channel.
        let v = (((target - prev) / (s.cdf - prev).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0)) * m;
        let ch = if v < s.mass.x {
            0
        } else if v < s.mass.x + s.mass.y {
            1
        } else {
            2
        };
        let st = s.sigma_t[ch];
        let dt = s.t1 - s.t0;
        let x = if st * dt < 1e-4 {
            u2 * dt
        } else {
            // Inverse CDF of the exponential truncated to the step.
            -(-u2 * -(-st * dt).exp_m1()).ln_1p() / st
        };
        let t = (s.t0 + x).clamp(s.t0, s.t1);
        let pdf = self.pdf_in(s, t);
        if pdf > 0.0 { Some((t, pdf)) } else { None }
    }

    fn pdf_in(&self, s: &Step, t: f32) -> f32 {
        average(s.c.sigma_s() * s.tr0 * (-s.sigma_t * (t - s.t0)).exp()) / self.total
    }

    /// The density of [`Self::sample`] at `t`.
    pub fn pdf(&self, t: f32) -> f32 {
        if !(self.total > 0.0) {
            return 0.0;
        }
        self.step_at(t).map_or(0.0, |s| self.pdf_in(s, t))
    }
}

impl MarchTable {
    /// The free flight of the path's ray from this table (its march): emission
    /// along the whole ray, then a scattering event with probability `1 -
    /// avg(T_end)` at a distance from the table, or passage to the end.
    /// `uniform`: the media's emission group when they share one
    /// ([`crate::build::LightGroups::media_uniform`]).
    pub(crate) fn flight(&self, uniform: Option<u16>, sampler: &mut Sampler, path: &mut Path) -> Flight {
        let (ray, beta, acc) = (&path.ray, &mut path.beta, &mut path.acc);
        if self.emission != Rgb::ZERO {
            match uniform {
                Some(g) => acc.add(*beta * self.emission, &Attr::One(g)),
                None => acc.add_parts(*beta, self.emission, &self.emission_groups),
            }
        }
        let p_s = if self.total > 0.0 { (1.0 - average(self.tr_end)).clamp(0.0, 1.0) } else { 0.0 };
        let xi = sampler.get1();
        if xi < p_s {
            let (u, u2) = (sampler.get1(), sampler.get1());
            let Some((t, pdf)) = self.sample(u, u2) else {
                return Flight::Absorbed;
            };
            let Some(step) = self.step_at(t) else {
                return Flight::Absorbed;
            };
            *beta *= step.c.sigma_s() * self.transmittance_at(t) / (p_s * pdf);
            if !(beta.max_element() > 0.0) {
                return Flight::Absorbed;
            }
            Flight::Scatter(ray.at(t), step.c, t)
        } else {
            *beta *= self.tr_end / (1.0 - p_s);
            if !(beta.max_element() > 0.0) {
                return Flight::Absorbed;
            }
            Flight::Through
        }
    }
}

impl Walker<'_> {
    /// Marched transmittance of `ray` (calling ray `ctx`) on `[0, tmax]`:
    /// `exp(-tau)` with `tau` from [`Self::marched_depth`].
    pub(crate) fn marched_transmittance(
        &mut self,
        ray: &Ray,
        ctx: &RayContext,
        tmax: f32,
        steps: Steps,
    ) -> Rgb {
        (-self.marched_depth(ray, ctx, tmax, steps)).exp()
    }

    /// Marched optical depth of `ray` (calling ray `ctx`) on `[0, tmax]`,
    /// per channel: `sum sigma_t(mid_k) dt_k` over the occupied segments,
    /// by `steps`. One march serves every multiple-scattering octave (`T_i
    /// = exp(-a^i tau)`).
    pub(crate) fn marched_depth(&mut self, ray: &Ray, ctx: &RayContext, tmax: f32, steps: Steps) -> Rgb {
        let scene = self.scene;
        let segs = &mut *self.segs;
        merged_segments(&scene.media, ray, 0.0, tmax, segs);
        let Some(h) = choose_step(segs, steps.step, AUTO_SHADOW_STEPS) else {
            return Rgb::ZERO;
        };
        let u = steps.u;
        let mut tau = Rgb::ZERO;
        for seg in segs.iter().filter(|s| s.sigma_maj > 0.0) {
            for_steps(seg, h, u, |a, b| {
                let sigma_t = sigma_t_dir(&scene.media, ray.at(0.5 * (a + b)), ray.d, ray.time, ctx);
                self.ctr.medium_evals += 1;
                tau += sigma_t * (b - a);
            });
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(t0: f32, t1: f32) -> MajorantSegment {
        MajorantSegment { t0, t1, sigma_maj: 1.0, sigma_ctrl: Rgb::ONE, residual_maj: 0.0 }
    }

    /// Steps tile the segment exactly, the first has length u h, the rest
    /// h (but the last).
    #[test]
    fn steps_tile_segments() {
        for u in [0.0, 0.3, 0.999] {
            let mut v = Vec::new();
            for_steps(&seg(1.0, 2.05), 0.1, u, |a, b| v.push((a, b)));
            assert_eq!(v[0].0, 1.0);
            assert_eq!(v.last().unwrap().1, 2.05);
            for w in v.windows(2) {
                assert_eq!(w[0].1, w[1].0);
                assert!(w[0].1 > w[0].0);
            }
            for &(a, b) in &v[1..v.len() - 1] {
                assert!((b - a - 0.1).abs() < 1e-5, "{a} {b}");
            }
        }
    }

    /// Both branches (series below s dt = 1e-4, expm1 above) match the f64
    /// closed form to f32 precision on either side of the switch.
    #[test]
    fn exp_integral_is_accurate_across_the_switch() {
        let dt = 2.0f32;
        for x in [0.5e-4f32, 0.99e-4, 1.01e-4, 1e-3, 1.5] {
            let s = x / dt;
            let exact = -(-(s as f64) * dt as f64).exp_m1() / s as f64;
            let got = exp_integral(s, dt) as f64;
            assert!((got - exact).abs() < 2e-6 * exact, "s dt = {x}: {got} vs {exact}");
        }
    }
}
