//! Light sampling at a vertex: picking a light by power, sampling it (the
//! media light included), and the shadow ray's transmittance (and, for
//! the multiple-scattering approximation, every octave's from the same
//! ray). The weights that pair it with BSDF and phase sampling are
//! [`super::mis`]'s.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use super::path::{Walker, emission_attr};
use crate::build::ms_octaves::{MAX_OCTAVES, Octaves};
use crate::geometry::Ray;
use crate::light_select::LightSelect;
use crate::lights::LightSample;
use crate::math::Rgb;
use crate::media::volume::ray::{self as ray_context, RayContext};
use crate::media::{MediumCoefficients, coefficients_dir};
use crate::settings::{Method, ShadowMethod};

/// A shadow ray toward a light sample: from the vertex along the sample's
/// direction, to the sampled distance (infinite for distant lights and the
/// sky), toward light `light` (whose own surface never occludes it).
pub(crate) struct ShadowRay {
    pub(crate) ray: Ray,
    pub(crate) dist: f32,
    pub(crate) light: u32,
}

impl Walker<'_> {
    /// Chooses a light from `table` ([`crate::light_select`]) and samples it
    /// ([`Self::sample_light`]) from `p` on the ray `ctx`: `(sample, BSDF pdf
    /// scale, selection pdf, light index)`.
    pub(crate) fn pick_light(
        &mut self,
        table: &LightSelect,
        p: Vec3,
        time: f32,
        ctx: &RayContext,
    ) -> Option<(LightSample, f32, f32, u32)> {
        let u = self.sampler.get1();
        let u2 = self.sampler.get2();
        let (i, sel) = table.sample(u)?;
        let (ls, scale) = self.sample_light(i, p, u2, time, ctx)?;
        Some((ls, scale, sel, i as u32))
    }

    /// A sample of light `li` seen from `p` (a vertex on the ray `ctx`), and
    /// the factor by which the BSDF or phase pdf of its direction is scaled
    /// in its MIS weight: 1, but for the media light `mu(x)` at the sampled
    /// point, which makes that pdf the ray side's density in the light's
    /// measure ([`crate::media_light`]). The media light's sample evaluates
    /// the media's emission at the point (one medium evaluation; its third
    /// number is hashed).
    pub(crate) fn sample_light(
        &mut self,
        li: usize,
        p: Vec3,
        u: [f32; 2],
        time: f32,
        ctx: &RayContext,
    ) -> Option<(LightSample, f32)> {
        let scene = self.scene;
        let light = &scene.lights[li];
        let crate::lights::Light::Media(m) = light else {
            return Some((light.sample_li(p, u)?, 1.0));
        };
        let x = m.sample(p, [u[0], u[1], self.sampler.hashed()])?;
        let q = m.lookup(p, x);
        let v = x - p;
        let d2 = v.length_squared();
        let dist = d2.sqrt();
        let pdf = q.density * d2;
        if !(q.density > 0.0 && dist > 0.0 && pdf.is_finite() && pdf > 0.0) {
            return None;
        }
        let wi = v / dist;
        self.ctr.medium_evals += 1;
        // Seen along the ray from x toward p, as a flight through x sees it;
        // the shadow ray to p is the calling ray.
        let shadow = ctx.continued(ray_context::shadow_kind(), p);
        let li = coefficients_dir(&scene.media, x, -wi, time, &shadow).emission;
        if !(li.max_element() > 0.0) {
            return None;
        }
        self.media_attr = emission_attr(scene, x, -wi, time, &shadow, self.ctr);
        Some((LightSample { wi, dist, li, pdf, is_delta: false }, q.mu))
    }

    /// Visibility times media transmittance along `shadow`, a shadow ray
    /// from a vertex on the ray `ctx`, by the scene's shadow method. The
    /// light's own surface never occludes (area lights are convex: the
    /// sampled point is the first point of the light along the ray);
    /// relying on a distance epsilon instead fails for grazing samples,
    /// whose sampled distance carries f32 error.
    pub(crate) fn shadow_transmittance(&mut self, shadow: &ShadowRay, ctx: &RayContext) -> Rgb {
        let Some((tmax, method)) = self.shadow_setup(shadow) else {
            return Rgb::ZERO;
        };
        let ray = &shadow.ray;
        let ctx = ctx.continued(ray_context::shadow_kind(), ray.o);
        match method {
            ShadowMethod::Ratio => self.transmittance(ray, &ctx, tmax),
            ShadowMethod::March => {
                let u = self.sampler.hashed();
                let steps = super::march::Steps { step: self.scene.settings.shadow_step, u };
                self.marched_transmittance(ray, &ctx, tmax, steps)
            }
        }
    }

    /// The multiple-scattering approximation through one shadow ray (module
    /// docs of [`super::ms`]): every octave's transmittance from the same
    /// ray, combined with the octaves' phase functions for coefficients `c`
    /// at `shadow.ray.o` (incoming direction `d`). Zero when the light is
    /// occluded.
    pub(crate) fn ms_shadow(
        &mut self,
        shadow: &ShadowRay,
        ctx: &RayContext,
        oct: &Octaves,
        c: &MediumCoefficients,
        d: Vec3,
    ) -> Rgb {
        let Some((tmax, method)) = self.shadow_setup(shadow) else {
            return Rgb::ZERO;
        };
        let ray = &shadow.ray;
        let ctx = ctx.continued(ray_context::shadow_kind(), ray.o);
        let mut tr = [Rgb::ZERO; MAX_OCTAVES];
        match method {
            ShadowMethod::Ratio => self.transmittance_octaves(ray, &ctx, tmax, oct, &mut tr),
            ShadowMethod::March => {
                let u = self.sampler.hashed();
                let steps = super::march::Steps { step: self.scene.settings.shadow_step, u };
                let tau = self.marched_depth(ray, &ctx, tmax, steps);
                for (t, &scale) in tr.iter_mut().zip(&oct.sigma_scale[..oct.n]) {
                    *t = (-tau * scale).exp();
                }
            }
        }
        oct.combine(c, d, ray.d, &tr[..oct.n])
    }

    /// Counts a shadow ray and tests visibility: `(tmax, method)` for the
    /// media's transmittance, or `None` when occluded.
    fn shadow_setup(&mut self, shadow: &ShadowRay) -> Option<(f32, ShadowMethod)> {
        self.ctr.shadow_rays += 1;
        let dist = shadow.dist;
        let tmax = if dist.is_finite() { dist * (1.0 - 1e-4) } else { f32::INFINITY };
        let scene = self.scene;
        if scene.occluded(&shadow.ray, 0.0, tmax, scene.light_prims[shadow.light as usize]) {
            return None;
        }
        let st = &scene.settings;
        let method = st.shadow.unwrap_or(match st.method {
            Method::Tracking => ShadowMethod::Ratio,
            Method::Decoupled => ShadowMethod::March,
        });
        Some((tmax, method))
    }
}
