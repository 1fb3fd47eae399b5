//! The MIS weights that pair light sampling with BSDF and phase sampling
//! (power heuristic, or one strategy alone: [`Strategy`]), the weights of
//! emission that a sampled ray gathers against the media light's samples
//! ([`EmissionMis`]), and the light selection pdf they use.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use super::path::Prev;
use crate::build::Scene;
use crate::math::power_heuristic;
use crate::media_light::MediaLight;
use crate::settings::Strategy;

/// The strategy whose weights apply to emitters hit from vertex `pv`.
pub(crate) fn prev_strategy(strategy: Strategy, pv: &Prev) -> Strategy {
    if pv.light_only { Strategy::LightOnly } else { strategy }
}

/// MIS weight of a light sample (light pdf `pl`, BSDF/phase pdf `pb`).
pub(crate) fn nee_weight(strategy: Strategy, is_delta: bool, pl: f32, pb: f32) -> f32 {
    match strategy {
        _ if is_delta => 1.0,
        Strategy::Mis => power_heuristic(pl, pb),
        Strategy::LightOnly => 1.0,
        Strategy::BsdfOnly => 0.0,
    }
}

/// MIS weight of a light reached by a BSDF/phase-sampled ray.
pub(crate) fn hit_weight(strategy: Strategy, pb: f32, pl: f32) -> f32 {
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
    pub(crate) fn new(scene: &'a Scene, pv: &Prev) -> Option<EmissionMis<'a>> {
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
