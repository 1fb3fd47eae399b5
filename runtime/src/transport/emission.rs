//! Emission the path gathers outside its free flights' collisions: from
//! what ends a ray (an emissive surface, or the infinite lights where it
//! escapes), MIS-weighted against light sampling at the previous vertex,
//! and inside the emitting cells of the media light by a ratio estimator
//! ([`Walker::track_emission`]).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use super::mis::{EmissionMis, hit_weight, prev_strategy};
use super::path::{Path, Prev, Walker, emission_attr};
use crate::build::groups::MAX_LIGHT_GROUPS;
use crate::build::{Material, Scene};
use crate::geometry::Ray;
use crate::math::Rgb;
use crate::media::coefficients_dir;
use crate::media_light::RayEmission;
use crate::shapes::Hit;

/// The radiance emitted towards the ray's origin by what ends `ray`: the
/// emissive surface `hit`, or the infinite lights where it escapes, MIS
/// weighted against light sampling at the previous vertex `prev`. Zero
/// for a non-emissive surface. Each light's term is also added to `per`
/// under its light group (an emissive surface that is not a light: group
/// 0).
pub(crate) fn end_emission(
    scene: &Scene,
    ray: &Ray,
    hit: Option<&Hit>,
    prev: Option<&Prev>,
    per: &mut [Rgb; MAX_LIGHT_GROUPS],
) -> Rgb {
    let s = &scene.settings;
    let groups = &scene.light_groups;
    match hit {
        None => {
            let mut sum = Rgb::ZERO;
            for &li in &scene.infinite_lights {
                let light = &scene.lights[li as usize];
                let le = light.le_escaped(ray.d);
                if le.max_element() > 0.0 {
                    let w = match prev {
                        None => 1.0,
                        Some(pv) => hit_weight(
                            prev_strategy(s.strategy, pv),
                            pv.pdf,
                            light.pdf_li(pv.p, ray.d, Vec3::ZERO, Vec3::ZERO)
                                * scene.select_pdf(li, pv.ray_nee),
                        ),
                    };
                    sum += le * w;
                    per[groups.light(li as usize) as usize] += le * w;
                }
            }
            sum
        }
        Some(h) => {
            let info = &scene.prims[h.prim as usize];
            let Material::Emissive { radiance, two_sided } = info.material else {
                return Rgb::ZERO;
            };
            let wo = -ray.d;
            let le = match info.light {
                Some(l) => scene.lights[l as usize].l_surface(h.n, wo),
                None if two_sided || h.n.dot(wo) > 0.0 => radiance,
                None => Rgb::ZERO,
            };
            if !(le.max_element() > 0.0) {
                return Rgb::ZERO;
            }
            let w = match (prev, info.light) {
                (Some(pv), Some(l)) => hit_weight(
                    prev_strategy(s.strategy, pv),
                    pv.pdf,
                    scene.lights[l as usize].pdf_li(pv.p, ray.d, h.p, h.n) * scene.select_pdf(l, pv.ray_nee),
                ),
                _ => 1.0,
            };
            per[info.light.map_or(0, |l| groups.light(l as usize)) as usize] += le * w;
            le * w
        }
    }
}

impl Walker<'_> {
    /// Emission along the path's tracked ray inside the emitting cells of
    /// the media light (where its flight's collisions no longer gather
    /// it), up to `t_end` (the surface it meets): a ratio estimator, `n`
    /// stratified distances from `along` (4 on camera rays, which see the
    /// flame itself, 1 after), one ratio-tracking walk for the
    /// transmittance to all of them ([`Walker::transmittance_to`]), each
    /// adding `beta T(t) Le(t) / (n pdf(t))`. A flight gathers emission
    /// only at its tentative collisions, a few per unit optical depth,
    /// until it scatters: in a flame that made the emission a rare, bright
    /// sample (fire.toml's flame was 25% relative error at 16 spp). `u` is
    /// drawn before the flight; weighted by `emis` against the media
    /// light's samples like the collisions' emission. `beta`: the
    /// throughput before the flight.
    pub(crate) fn track_emission(
        &mut self,
        path: &mut Path,
        along: &mut RayEmission,
        t_end: f32,
        beta: Rgb,
        u: f32,
        emis: Option<&EmissionMis>,
    ) {
        const MAX_N: usize = 4;
        let scene = self.scene;
        let Some(ml) = scene.media_light.as_deref() else {
            return;
        };
        let ray = &path.ray;
        if !ml.along(ray, 0.0, t_end, along) {
            return;
        }
        let n = if path.acc.vertex == 0 { MAX_N } else { 1 };
        let mut picks = [(0.0f32, 0.0f32); MAX_N];
        let mut m = 0;
        for k in 0..n {
            let uk = (u + k as f32) / n as f32;
            let Some(t) = along.sample(uk) else {
                continue;
            };
            let pdf = along.pdf(t);
            if pdf > 0.0 && pdf.is_finite() && t < t_end {
                picks[m] = (t, pdf);
                m += 1;
            }
        }
        let picks = &mut picks[..m];
        picks.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut ts = [0.0f32; MAX_N];
        for (d, p) in ts.iter_mut().zip(picks.iter()) {
            *d = p.0;
        }
        let mut tr = [Rgb::ZERO; MAX_N];
        self.transmittance_to(ray, &path.ctx, &ts[..m], &mut tr[..m]);
        for (&(t, pdf), &tr) in picks.iter().zip(&tr) {
            if tr == Rgb::ZERO {
                continue;
            }
            let x = ray.at(t);
            self.ctr.medium_evals += 1;
            let le = coefficients_dir(&scene.media, x, ray.d, ray.time, &path.ctx).emission;
            if le == Rgb::ZERO {
                continue;
            }
            let w = emis.map_or(1.0, |e| e.weight(x));
            let attr = emission_attr(scene, x, ray.d, ray.time, &path.ctx, self.ctr);
            path.acc.add(beta * tr * le * (w / (n as f32 * pdf)), &attr);
        }
    }
}
