//! The multiple-scattering approximation (Wrenninge, Kulla, Lundqvist 2013;
//! docs/architecture.md, "The multiple-scattering approximation" and its
//! formula), in an energy-bounded, deterministic form.
//!
//! Octave `i < N` of a medium sees the shadow ray's extinction scaled by
//! `a^i` and every lobe's anisotropy scaled by `c^i` (a lobe other than HG
//! becomes the HG lobe of its mean cosine, scaled: `Phase::scaled_anisotropy`
//! says why), and contributes with
//! weight `b^i`. At a scattering point `x` with albedo `alpha = sigma_s /
//! sigma_t` (per channel), for one light sample of radiance `E` along
//! `wi`, the estimate is
//!
//! ```text
//! L = sigma_s E [ p_0 T_0 + sum_{i=1}^{N-1} b^i alpha^i p_i (T_i - T_0) / (1 - a^i) ]
//! ```
//!
//! with `p_i` the phase function with `g c^i` and `T_i` the shadow-ray
//! transmittance with `a^i sigma_t`. Every `T_i` comes from the *same*
//! shadow ray (same light sample, same tentative points of ratio tracking,
//! or the same marched optical depth: `T_i = exp(-a^i tau)`), and the sum
//! over octaves is deterministic, so the noise over single scattering is
//! that of one shadow ray.
//!
//! Deliberate departure from the seed's formula `sum_i b^i p_i T_i` (picked
//! stochastically with `P(i) = b^i / S`, weight `S = sum_j b^j`), for two
//! reasons:
//! - *Energy.* In a thin medium every `T_i -> 1`, so the seed's sum tends
//!   to `S` times single scattering (`S` -> 2 for the defaults) while true
//!   multiple scattering tends to single scattering. Here octave 0 is single
//!   scattering and octave `i >= 1` adds only `T_i - T_0 >= 0` (for `a <= 1`),
//!   the light its thinner medium lets through beyond the direct beam: it
//!   vanishes as the medium thins. Normalised by `1 - a^i` it is still
//!   bounded by the light the beam lost: by convexity of `exp`,
//!   `exp(-a^i tau) <= a^i exp(-tau) + (1 - a^i)`, so `(T_i - T_0) / (1 -
//!   a^i) <= 1 - T_0` (equality in the thin limit, where every octave then
//!   counts the beam's loss `tau` once). `alpha^i` is the energy kept after
//!   `i` further scattering events (each loses `1 - alpha`). With `b <=
//!   1/2`, `sum_{i>=1} b^i alpha^i < 1`, so the added light never exceeds
//!   the light removed from the beam. An octave with `a^i = 1` adds
//!   nothing (`T_i = T_0`). The normalisation and the albedo factor were
//!   chosen by measurement: without `1 / (1 - a^i)` the form is further
//!   below brute force (cloud64 -23% instead of -16.5%); without
//!   `alpha^i` it can exceed brute force in absorbing media. Measured against brute-force transport
//!   (runtime/tests/transport_ms.rs; the cloud64 figures in the report of
//!   the change): below brute force on thin, thick, absorbing and
//!   conservative slabs and on cloud64, where the seed's form was 10%
//!   brighter.
//! - *Noise.* A random octave with weight `S` multiplies the shadow ray's
//!   variance; the deterministic sum adds none.
//!
//! With `N = 1` (or `b = 0`) only octave 0 remains and the integrator takes
//! the plain single-scattering path, bit for bit.
//!
//! Invariants: [`Octaves`] tables are built once per distinct [`MsParams`]
//! at scene load ([`crate::build::ms_octaves::prepare`]); `n <= MAX_OCTAVES`; per-ray buffers are
//! fixed-size arrays (no allocation per ray).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::borrow::Cow;
use std::ops::ControlFlow;

use super::path::Walker;
use super::tracking::VIOLATION_SLACK;
use crate::build::Scene;
use crate::build::ms_octaves::{MAX_OCTAVES, Octaves};
use crate::geometry::Ray;
use crate::math::Rgb;
use crate::media::volume::ray::RayContext;
use crate::media::{MsParams, for_each_segment, sigma_t_dir};

/// The prepared table for `ms` (from [`Scene::ms_octaves`]; built here when
/// the scene was assembled without it), or `None` for single scattering.
pub fn octaves_for<'a>(scene: &'a Scene, ms: &MsParams) -> Option<Cow<'a, Octaves>> {
    let o = match scene.ms_octaves.iter().find(|o| o.params == *ms) {
        Some(o) => Cow::Borrowed(o),
        None => Cow::Owned(Octaves::new(ms)),
    };
    if o.is_single() { None } else { Some(o) }
}

impl Walker<'_> {
    /// Residual ratio tracking of every octave at once along `ray` (calling
    /// ray `ctx`) on `[0, tmax]`, into `out[..oct.n]`: octave 0's tentative points (rate
    /// `residual_maj`) serve every octave, since octave `i`'s residual
    /// `a^i (sigma_t - sigma_ctrl)` is bounded by the same majorant, and its
    /// control part is `exp(-a^i sigma_ctrl len)` in closed form. Each estimate
    /// is unbiased. Russian roulette (one decision for all octaves, on the
    /// largest estimate) keeps the estimates unbiased. With `n = 1` this is
    /// [`Walker::transmittance`] operation for operation, so bit for bit.
    pub fn transmittance_octaves(
        &mut self,
        ray: &Ray,
        ctx: &RayContext,
        tmax: f32,
        oct: &Octaves,
        out: &mut [Rgb],
    ) {
        let scene = self.scene;
        let (sampler, ctr) = (&mut *self.sampler, &mut *self.ctr);
        let n = oct.n;
        let out = &mut out[..n];
        out.fill(Rgb::ONE);
        let mut ctrl = [Rgb::ZERO; MAX_OCTAVES];
        let _ = for_each_segment(&scene.media, ray, 0.0, tmax, self.segs, |seg| {
            for i in 0..n {
                ctrl[i] = seg.sigma_ctrl * oct.sigma_scale[i];
                out[i] *= (-ctrl[i] * (seg.t1 - seg.t0)).exp();
            }
            let mu = seg.residual_maj;
            if mu > 0.0 {
                let mut t = seg.t0;
                loop {
                    t -= (1.0 - sampler.hashed()).ln() / mu;
                    if !(t < seg.t1) {
                        break;
                    }
                    let sigma_t = sigma_t_dir(&scene.media, ray.at(t), ray.d, ray.time, ctx);
                    ctr.medium_evals += 1;
                    let residual0 = sigma_t - ctrl[0];
                    if residual0.abs().max_element() > mu * (1.0 + VIOLATION_SLACK) {
                        ctr.majorant_violations += 1;
                    }
                    out[0] *= Rgb::ONE - residual0 / mu;
                    let mut m = out[0].max_element();
                    for i in 1..n {
                        let residual = sigma_t * oct.sigma_scale[i] - ctrl[i];
                        out[i] *= Rgb::ONE - residual / mu;
                        m = m.max(out[i].max_element());
                    }
                    if m < 0.1 {
                        let q = 1.0 - m.max(0.0) / 0.1;
                        if sampler.hashed() < q {
                            out.fill(Rgb::ZERO);
                            return ControlFlow::Break(());
                        }
                        for x in out.iter_mut() {
                            *x /= 1.0 - q;
                        }
                    }
                }
            }
            if out.iter().all(|x| x.max_element() <= 0.0) {
                out.fill(Rgb::ZERO);
                return ControlFlow::Break(());
            }
            ControlFlow::Continue(())
        });
    }
}
