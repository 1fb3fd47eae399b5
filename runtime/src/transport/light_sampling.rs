//! Light sampling at a vertex and the MIS weights that pair it with
//! BSDF and phase sampling: picking a light by power, sampling it (the
//! media light included), the shadow ray's transmittance (and, for the
//! multiple-scattering approximation, every octave's from the same ray),
//! and the weights of emission that a sampled ray reaches.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use super::{Counters, Prev, march, ms, transmittance};
use crate::build::Scene;
use crate::build::ms_octaves::{MAX_OCTAVES, Octaves};
use crate::geometry::Ray;
use crate::light_select::LightSelect;
use crate::lights::LightSample;
use crate::math::{Rgb, power_heuristic};
use crate::media::volume::ray as ray_context;
use crate::media::{MajorantSegment, MediumCoefficients, coefficients_dir};
use crate::media_light::MediaLight;
use crate::sampler::Sampler;
use crate::settings::{Method, ShadowMethod, Strategy};

/// The strategy whose weights apply to emitters hit from vertex `pv`.
pub(super) fn prev_strategy(strategy: Strategy, pv: &Prev) -> Strategy {
    if pv.light_only { Strategy::LightOnly } else { strategy }
}

/// MIS weight of a light sample (light pdf `pl`, BSDF/phase pdf `pb`).
pub(super) fn nee_weight(strategy: Strategy, is_delta: bool, pl: f32, pb: f32) -> f32 {
    match strategy {
        _ if is_delta => 1.0,
        Strategy::Mis => power_heuristic(pl, pb),
        Strategy::LightOnly => 1.0,
        Strategy::BsdfOnly => 0.0,
    }
}

/// MIS weight of a light reached by a BSDF/phase-sampled ray.
pub(super) fn hit_weight(strategy: Strategy, pb: f32, pl: f32) -> f32 {
    match strategy {
        Strategy::Mis => power_heuristic(pb, pl),
        // Lights that light sampling can reach get weight 0; a light it
        // cannot reach (pdf 0) keeps weight 1.
        Strategy::LightOnly => {
            if pl > 0.0 {
                0.0
            } else {
                1.0
            }
        }
        Strategy::BsdfOnly => 1.0,
    }
}

/// Chooses a light from `table` ([`crate::light_select`]) and samples it
/// ([`sample_light`]): `(sample, BSDF pdf scale, selection pdf, light
/// index)`.
pub(super) fn pick_light(
    scene: &Scene,
    table: &LightSelect,
    p: Vec3,
    time: f32,
    sampler: &mut Sampler,
    ctr: &mut Counters,
) -> Option<(LightSample, f32, f32, u32)> {
    let u = sampler.get1();
    let u2 = sampler.get2();
    let (i, sel) = table.sample(u)?;
    let (ls, scale) = sample_light(scene, i, p, u2, time, sampler, ctr)?;
    Some((ls, scale, sel, i as u32))
}

/// A sample of light `li` seen from `p`, and the factor by which the
/// BSDF or phase pdf of its direction is scaled in its MIS weight: 1, but
/// for the media light `mu(x)` at the sampled point, which makes that pdf
/// the ray side's density in the light's measure ([`crate::media_light`]).
/// The media light's sample evaluates the media's emission at the point
/// (one medium evaluation; its third number is hashed).
pub(super) fn sample_light(
    scene: &Scene,
    li: usize,
    p: Vec3,
    u: [f32; 2],
    time: f32,
    sampler: &mut Sampler,
    ctr: &mut Counters,
) -> Option<(LightSample, f32)> {
    let light = &scene.lights[li];
    let crate::lights::Light::Media(m) = light else {
        return Some((light.sample_li(p, u)?, 1.0));
    };
    let x = m.sample(p, [u[0], u[1], sampler.hashed()])?;
    let q = m.lookup(p, x);
    let v = x - p;
    let d2 = v.length_squared();
    let dist = d2.sqrt();
    let pdf = q.density * d2;
    if !(q.density > 0.0 && dist > 0.0 && pdf.is_finite() && pdf > 0.0) {
        return None;
    }
    let wi = v / dist;
    ctr.medium_evals += 1;
    // Seen along the ray from x toward p, as a flight through x sees it;
    // the shadow ray to p is the calling ray.
    let _shadow = ray_context::scope(ray_context::current().continued(ray_context::shadow_kind(), p));
    let li = coefficients_dir(&scene.media, x, -wi, time).emission;
    if !(li.max_element() > 0.0) {
        return None;
    }
    Some((LightSample { wi, dist, li, pdf, is_delta: false }, q.mu))
}

/// The MIS weight of emission gathered at points `x` of a ray leaving
/// vertex `p` in a sampled direction of pdf `pdf_dir`, against the media
/// light's sample of `x` at that vertex: the power heuristic of the ray's
/// density `pdf_dir mu(x)` against the light's `P(light) q(x) r^2` (both
/// over `r^2` in the volume measure; [`crate::media_light`]), 1 where the
/// light cannot reach.
#[derive(Copy, Clone)]
pub struct EmissionMis<'a> {
    light: &'a MediaLight,
    p: Vec3,
    pdf_dir: f32,
    sel_pdf: f32,
    strategy: Strategy,
}

impl<'a> EmissionMis<'a> {
    /// For the ray leaving `pv`, when the scene has a media light.
    pub(super) fn new(scene: &'a Scene, pv: &Prev) -> Option<EmissionMis<'a>> {
        let light = scene.media_light.as_deref()?;
        let li = scene.lights.len().checked_sub(1)?;
        if !matches!(scene.lights[li], crate::lights::Light::Media(_)) {
            return None;
        }
        let sel_pdf = scene.select_pdf(li as u32, pv.ray_nee);
        Some(EmissionMis {
            light,
            p: pv.p,
            pdf_dir: pv.pdf,
            sel_pdf,
            strategy: prev_strategy(scene.settings.strategy, pv),
        })
    }

    /// The weight of emission gathered at `x`.
    pub fn weight(&self, x: Vec3) -> f32 {
        let q = self.light.lookup(self.p, x);
        if !(q.density > 0.0) {
            return 1.0;
        }
        let r2 = (x - self.p).length_squared();
        hit_weight(self.strategy, self.pdf_dir * q.mu, self.sel_pdf * q.density * r2)
    }
}

/// Visibility times media transmittance from `ray.o` to distance `dist`
/// (infinite for distant lights and the sky), by the scene's shadow
/// method. The light's own surface never occludes (area lights are convex:
/// the sampled point is the first point of the light along the ray);
/// relying on a distance epsilon instead fails for grazing samples, whose
/// sampled distance carries f32 error.
pub(super) fn shadow_transmittance(
    scene: &Scene,
    ray: &Ray,
    dist: f32,
    light: u32,
    sampler: &mut Sampler,
    segs: &mut Vec<MajorantSegment>,
    ctr: &mut Counters,
) -> Rgb {
    let Some((tmax, method)) = shadow_setup(scene, ray, dist, light, ctr) else {
        return Rgb::ZERO;
    };
    let _shadow = ray_context::scope(ray_context::current().continued(ray_context::shadow_kind(), ray.o));
    match method {
        ShadowMethod::Ratio => transmittance(scene, ray, tmax, sampler, segs, ctr),
        ShadowMethod::March => {
            let u = sampler.hashed();
            march::marched_transmittance(scene, ray, tmax, scene.settings.shadow_step, u, segs, ctr)
        }
    }
}

/// The multiple-scattering approximation through one shadow ray (module
/// docs of [`ms`]): every octave's transmittance from the same ray, combined
/// with the octaves' phase functions for coefficients `c` at `ray.o`
/// (incoming direction `d`). Zero when the light is occluded.
#[allow(clippy::too_many_arguments)]
pub(super) fn ms_shadow(
    scene: &Scene,
    ray: &Ray,
    dist: f32,
    light: u32,
    oct: &Octaves,
    c: &MediumCoefficients,
    d: Vec3,
    sampler: &mut Sampler,
    segs: &mut Vec<MajorantSegment>,
    ctr: &mut Counters,
) -> Rgb {
    let Some((tmax, method)) = shadow_setup(scene, ray, dist, light, ctr) else {
        return Rgb::ZERO;
    };
    let _shadow = ray_context::scope(ray_context::current().continued(ray_context::shadow_kind(), ray.o));
    let mut tr = [Rgb::ZERO; MAX_OCTAVES];
    match method {
        ShadowMethod::Ratio => ms::transmittance_octaves(scene, ray, tmax, oct, sampler, segs, ctr, &mut tr),
        ShadowMethod::March => {
            let u = sampler.hashed();
            let tau = march::marched_depth(scene, ray, tmax, scene.settings.shadow_step, u, segs, ctr);
            for (t, &scale) in tr.iter_mut().zip(&oct.sigma_scale[..oct.n]) {
                *t = (-tau * scale).exp();
            }
        }
    }
    oct.combine(c, d, ray.d, &tr[..oct.n])
}

/// Counts a shadow ray and tests visibility: `(tmax, method)` for the
/// media's transmittance, or `None` when occluded.
pub(super) fn shadow_setup(
    scene: &Scene,
    ray: &Ray,
    dist: f32,
    light: u32,
    ctr: &mut Counters,
) -> Option<(f32, ShadowMethod)> {
    ctr.shadow_rays += 1;
    let tmax = if dist.is_finite() { dist * (1.0 - 1e-4) } else { f32::INFINITY };
    if scene.occluded(ray, 0.0, tmax, scene.light_prims[light as usize]) {
        return None;
    }
    let st = &scene.settings;
    let method = st.shadow.unwrap_or(match st.method {
        Method::Tracking => ShadowMethod::Ratio,
        Method::Decoupled => ShadowMethod::March,
    });
    Some((tmax, method))
}

impl Scene {
    /// The probability that light sampling at a vertex picked light
    /// `light` (see [`Prev::ray_nee`]).
    pub fn select_pdf(&self, light: u32, ray_nee: bool) -> f32 {
        let i = light as usize;
        if ray_nee && self.lights.get(i).is_some_and(|l| l.is_local()) {
            self.select_local.pdf(i)
        } else {
            self.select_all.pdf(i)
        }
    }
}
