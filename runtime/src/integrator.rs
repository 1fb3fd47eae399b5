//! Unidirectional volumetric path tracer with next-event estimation and
//! multiple importance sampling (power heuristic) between light sampling
//! and BSDF/phase sampling.
//!
//! Transport in media consumes [`MajorantSegment`]s only:
//! - Free flight: delta tracking with the segment's *scalar* majorant `mu`
//!   (>= every channel's sigma_t). At a tentative collision the event is
//!   chosen with channel-independent probabilities
//!   `P_a = avg(sigma_a)/mu`, `P_s = avg(sigma_s)/mu`, `P_n = 1 - P_a - P_s`,
//!   and the throughput is reweighted per channel by
//!   `sigma_x,c / (mu P_x)` (spectral tracking, Kutz et al. 2017). This is
//!   unbiased for chromatic media in every channel, and reduces to analog
//!   delta tracking (weights 1) for grey media. Emission per unit length is
//!   collected at every tentative collision as `beta * emission / mu`
//!   (pbrt-v4), which is unbiased because collisions have density `mu`
//!   against the majorant transmittance.
//! - Transmittance of shadow rays: residual ratio tracking: the control
//!   extinction `sigma_ctrl` in closed form times ratio tracking on the
//!   residual (Novak et al. 2014); exact for homogeneous media.
//!
//! MIS weights use directional pdfs only; a BSDF/phase-sampled ray that
//! reaches a light carries the media's transmittance in its throughput, a
//! light sample carries the shadow-ray transmittance; both are unbiased, so
//! the combination is too.
//!
//! [`Strategy`] selects MIS (the default) or one strategy alone; the single
//! strategies exist so tests can check each estimator against the others.
//!
//! Light selection is uniform over the scene's lights. Emissive surfaces
//! that are not lights are found by BSDF sampling only; surfaces of area
//! lights are black (they do not reflect).
//!
//! AOVs partition the beauty by the first scattering event of the path:
//! `emission` (no scattering: visible lights, sky, emissive media seen
//! directly), `surfaces` (first event on a surface), `volume_direct` (first
//! event in a medium, light arriving at that event, by NEE or an emitter
//! hit by the next ray) and `volume_indirect` (first event in a medium,
//! later events). Their sum is the beauty.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use crate::geometry::{Ray, offset_origin};
use crate::math::{INV_PI, Rgb, average, from_local, power_heuristic, sample_cosine_hemisphere};
use crate::media::{MajorantSegment, MediumCoefficients, coefficients_at, merged_segments};
use crate::sampler::Sampler;
use crate::scene::{Material, Scene, Strategy};

/// The result of one camera path.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct PathSample {
    pub l: Rgb,
    /// 1 - camera transmittance (1 when a surface is hit).
    pub alpha: f32,
    pub surfaces: Rgb,
    pub volume_direct: Rgb,
    pub volume_indirect: Rgb,
    pub emission: Rgb,
}

impl PathSample {
    pub fn is_finite(&self) -> bool {
        self.l.is_finite()
            && self.alpha.is_finite()
            && self.surfaces.is_finite()
            && self.volume_direct.is_finite()
            && self.volume_indirect.is_finite()
            && self.emission.is_finite()
    }
}

/// Work counters, summed over threads for the render summary.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub camera_rays: u64,
    pub indirect_rays: u64,
    pub shadow_rays: u64,
    /// Medium coefficient evaluations (shader evaluations once volumes are
    /// shaded).
    pub medium_evals: u64,
    /// Tentative collisions where sigma_t exceeded the majorant.
    pub majorant_violations: u64,
}

impl Counters {
    pub fn add(&mut self, o: &Counters) {
        self.camera_rays += o.camera_rays;
        self.indirect_rays += o.indirect_rays;
        self.shadow_rays += o.shadow_rays;
        self.medium_evals += o.medium_evals;
        self.majorant_violations += o.majorant_violations;
    }
}

/// Per-thread scratch buffers.
#[derive(Default)]
pub struct Scratch {
    segs: Vec<MajorantSegment>,
    shadow_segs: Vec<MajorantSegment>,
}

#[derive(Copy, Clone, PartialEq, Eq)]
enum FirstEvent {
    None,
    Surface,
    Volume,
}

struct Accum {
    out: PathSample,
    first: FirstEvent,
    /// Scattering events so far.
    vertex: u32,
}

impl Accum {
    fn add(&mut self, c: Rgb) {
        self.out.l += c;
        match (self.first, self.vertex) {
            (FirstEvent::None, _) => self.out.emission += c,
            (FirstEvent::Surface, _) => self.out.surfaces += c,
            (FirstEvent::Volume, 1) => self.out.volume_direct += c,
            (FirstEvent::Volume, _) => self.out.volume_indirect += c,
        }
    }
}

/// The previous scattering vertex, for MIS on emitters hit by its ray.
#[derive(Copy, Clone)]
struct Prev {
    p: Vec3,
    pdf: f32,
}

/// Estimates the radiance along camera ray `ray`.
pub fn trace_path(
    scene: &Scene,
    ray: Ray,
    sampler: &mut Sampler,
    scratch: &mut Scratch,
    ctr: &mut Counters,
) -> PathSample {
    let s = &scene.settings;
    let nee = s.strategy != Strategy::BsdfOnly;
    let mut acc = Accum { out: PathSample::default(), first: FirstEvent::None, vertex: 0 };
    let mut beta = Rgb::ONE;
    let mut ray = ray;
    let mut prev: Option<Prev> = None;
    let (mut surface_bounces, mut volume_bounces) = (0u32, 0u32);
    ctr.camera_rays += 1;
    loop {
        sampler.start_vertex(acc.vertex);
        let hit = scene.intersect(&ray, 0.0, f32::INFINITY);
        let t_end = hit.map_or(f32::INFINITY, |h| h.t);
        if acc.vertex == 0 {
            acc.out.alpha = if hit.is_some() {
                1.0
            } else {
                // Own dimensions, so vertex 0's free flight is unaffected.
                sampler.set_dimension(crate::sampler::AUX_BASE);
                let tr = transmittance(scene, &ray, t_end, sampler, &mut scratch.shadow_segs, ctr);
                sampler.start_vertex(0);
                1.0 - average(tr)
            };
        }

        // Free flight through the media up to the surface.
        merged_segments(&scene.media, &ray, 0.0, t_end, &mut scratch.segs);
        let mut scatter: Option<(Vec3, MediumCoefficients)> = None;
        'segments: for seg in &scratch.segs {
            let mu = seg.sigma_maj;
            if !(mu > 0.0) {
                continue;
            }
            let mut t = seg.t0;
            loop {
                t -= (1.0 - sampler.get1()).ln() / mu;
                if !(t < seg.t1) {
                    break;
                }
                let p = ray.at(t);
                let c = coefficients_at(&scene.media, p, ray.time);
                ctr.medium_evals += 1;
                if c.emission != Rgb::ZERO {
                    let e = beta * c.emission / mu;
                    acc.add(e);
                }
                let sigma_s = c.sigma_s();
                let sigma_t = c.sigma_a + sigma_s;
                if sigma_t.max_element() > mu * (1.0 + 1e-5) {
                    ctr.majorant_violations += 1;
                }
                let p_a = (average(c.sigma_a) / mu).max(0.0);
                let p_s = (average(sigma_s) / mu).max(0.0);
                let p_n = (1.0 - p_a - p_s).max(0.0);
                let xi = sampler.get1() * (p_a + p_s + p_n);
                if xi < p_a {
                    return acc.out;
                } else if xi < p_a + p_s {
                    beta *= sigma_s / (mu * p_s);
                    scatter = Some((p, c));
                    break 'segments;
                } else {
                    if !(p_n > 0.0) {
                        return acc.out;
                    }
                    beta *= (Rgb::splat(mu) - sigma_t) / (mu * p_n);
                    if beta.max_element() <= 0.0 {
                        return acc.out;
                    }
                }
            }
        }

        if let Some((p, c)) = scatter {
            if volume_bounces >= s.max_volume_bounces {
                return acc.out;
            }
            volume_bounces += 1;
            if acc.first == FirstEvent::None {
                acc.first = FirstEvent::Volume;
            }
            acc.vertex += 1;
            // Next-event estimation with the phase function.
            if let Some((ls, sel_pdf, li)) = pick_light(scene, p, sampler).filter(|_| nee) {
                let (f, pdf_phase) = c.phase_eval(ray.d, ls.wi);
                if f.max_element() > 0.0 && ls.li.max_element() > 0.0 {
                    let shadow = Ray::new(p, ls.wi, ray.time);
                    let tr = shadow_transmittance(scene, &shadow, ls.dist, li, sampler, scratch, ctr);
                    if tr.max_element() > 0.0 {
                        let light_pdf = ls.pdf * sel_pdf;
                        let w = nee_weight(s.strategy, ls.is_delta, light_pdf, pdf_phase);
                        acc.add(beta * f * ls.li * tr * (w / light_pdf));
                    }
                }
            } else {
                sampler.get2();
            }
            let u_lobe = sampler.get1();
            let Some((w, f, pdf)) = c.sample_phase(ray.d, u_lobe, sampler.get2()) else {
                return acc.out;
            };
            beta *= f / pdf;
            prev = Some(Prev { p, pdf });
            ray = Ray::new(p, w, ray.time);
        } else {
            let Some(h) = hit else {
                // Escaped: infinite lights.
                for &li in &scene.infinite_lights {
                    let light = &scene.lights[li as usize];
                    let le = light.le_escaped(ray.d);
                    if le.max_element() > 0.0 {
                        let w = match prev {
                            None => 1.0,
                            Some(pv) => hit_weight(
                                s.strategy,
                                pv.pdf,
                                light.pdf_li(pv.p, ray.d, Vec3::ZERO, Vec3::ZERO) * scene.light_select_pdf(),
                            ),
                        };
                        acc.add(beta * le * w);
                    }
                }
                return acc.out;
            };
            let info = &scene.prims[h.prim as usize];
            let wo = -ray.d;
            match info.material {
                Material::Emissive { radiance, two_sided } => {
                    let le = match info.light {
                        Some(l) => scene.lights[l as usize].l_surface(h.n, wo),
                        None if two_sided || h.n.dot(wo) > 0.0 => radiance,
                        None => Rgb::ZERO,
                    };
                    if le.max_element() > 0.0 {
                        let w = match (prev, info.light) {
                            (Some(pv), Some(l)) => hit_weight(
                                s.strategy,
                                pv.pdf,
                                scene.lights[l as usize].pdf_li(pv.p, ray.d, h.p, h.n)
                                    * scene.light_select_pdf(),
                            ),
                            _ => 1.0,
                        };
                        acc.add(beta * le * w);
                    }
                    return acc.out;
                }
                Material::Diffuse { albedo } => {
                    if surface_bounces >= s.max_surface_bounces {
                        return acc.out;
                    }
                    surface_bounces += 1;
                    if acc.first == FirstEvent::None {
                        acc.first = FirstEvent::Surface;
                    }
                    acc.vertex += 1;
                    let n = if h.n.dot(wo) >= 0.0 { h.n } else { -h.n };
                    if let Some((ls, sel_pdf, li)) = pick_light(scene, h.p, sampler).filter(|_| nee) {
                        let cos = n.dot(ls.wi);
                        if cos > 0.0 && ls.li.max_element() > 0.0 {
                            let shadow = Ray::new(offset_origin(h.p, n, ls.wi), ls.wi, ray.time);
                            let tr = shadow_transmittance(scene, &shadow, ls.dist, li, sampler, scratch, ctr);
                            if tr.max_element() > 0.0 {
                                let light_pdf = ls.pdf * sel_pdf;
                                let pdf_bsdf = cos * INV_PI;
                                let w = nee_weight(s.strategy, ls.is_delta, light_pdf, pdf_bsdf);
                                acc.add(beta * albedo * INV_PI * cos * ls.li * tr * (w / light_pdf));
                            }
                        }
                    } else {
                        sampler.get2();
                    }
                    sampler.get1();
                    let local = sample_cosine_hemisphere(sampler.get2());
                    let w = from_local(n, local).normalize();
                    let cos = n.dot(w);
                    if !(cos > 0.0) {
                        return acc.out;
                    }
                    // f cos / pdf = (albedo / pi) cos / (cos / pi) = albedo.
                    beta *= albedo;
                    prev = Some(Prev { p: h.p, pdf: cos * INV_PI });
                    ray = Ray::new(offset_origin(h.p, n, w), w, ray.time);
                }
            }
        }
        ctr.indirect_rays += 1;

        // Russian roulette on the throughput, after a few events.
        if acc.vertex >= s.rr_depth {
            let q = (1.0 - beta.max_element()).max(0.05);
            if sampler.get1() < q {
                return acc.out;
            }
            beta /= 1.0 - q;
        }
        if beta.max_element() <= 0.0 {
            return acc.out;
        }
    }
}

/// MIS weight of a light sample (light pdf `pl`, BSDF/phase pdf `pb`).
fn nee_weight(strategy: Strategy, is_delta: bool, pl: f32, pb: f32) -> f32 {
    match strategy {
        _ if is_delta => 1.0,
        Strategy::Mis => power_heuristic(pl, pb),
        Strategy::LightOnly => 1.0,
        Strategy::BsdfOnly => 0.0,
    }
}

/// MIS weight of a light reached by a BSDF/phase-sampled ray.
fn hit_weight(strategy: Strategy, pb: f32, pl: f32) -> f32 {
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

/// Chooses a light uniformly and samples it: `(sample, selection pdf,
/// light index)`.
fn pick_light(
    scene: &Scene,
    p: Vec3,
    sampler: &mut Sampler,
) -> Option<(crate::lights::LightSample, f32, u32)> {
    let n = scene.lights.len();
    let u = sampler.get1();
    if n == 0 {
        return None;
    }
    let i = ((u * n as f32) as usize).min(n - 1);
    let ls = scene.lights[i].sample_li(p, sampler.get2())?;
    Some((ls, 1.0 / n as f32, i as u32))
}

/// Visibility times media transmittance from `ray.o` to distance `dist`
/// (infinite for distant lights and the sky). The light's own surface never
/// occludes (area lights are convex: the sampled point is the first point
/// of the light along the ray); relying on a distance epsilon instead fails
/// for grazing samples, whose sampled distance carries f32 error.
fn shadow_transmittance(
    scene: &Scene,
    ray: &Ray,
    dist: f32,
    light: u32,
    sampler: &mut Sampler,
    scratch: &mut Scratch,
    ctr: &mut Counters,
) -> Rgb {
    ctr.shadow_rays += 1;
    let tmax = if dist.is_finite() { dist * (1.0 - 1e-4) } else { f32::INFINITY };
    if scene.occluded(ray, 0.0, tmax, scene.light_prims[light as usize]) {
        return Rgb::ZERO;
    }
    transmittance(scene, ray, tmax, sampler, &mut scratch.shadow_segs, ctr)
}

/// Unbiased transmittance estimate of the media along `ray` on `[0, tmax]`
/// (residual ratio tracking; see the module docs).
pub fn transmittance(
    scene: &Scene,
    ray: &Ray,
    tmax: f32,
    sampler: &mut Sampler,
    segs: &mut Vec<MajorantSegment>,
    ctr: &mut Counters,
) -> Rgb {
    merged_segments(&scene.media, ray, 0.0, tmax, segs);
    let mut tr = Rgb::ONE;
    for seg in segs.iter() {
        tr *= (-seg.sigma_ctrl * (seg.t1 - seg.t0)).exp();
        let mu = seg.residual_maj;
        if mu > 0.0 {
            let mut t = seg.t0;
            loop {
                t -= (1.0 - sampler.get1()).ln() / mu;
                if !(t < seg.t1) {
                    break;
                }
                let c = coefficients_at(&scene.media, ray.at(t), ray.time);
                ctr.medium_evals += 1;
                tr *= Rgb::ONE - (c.sigma_t() - seg.sigma_ctrl) / mu;
                // Russian roulette once the estimate is small keeps the
                // cost bounded without bias.
                let m = tr.max_element();
                if m < 0.1 {
                    let q = 1.0 - m.max(0.0) / 0.1;
                    if sampler.get1() < q {
                        return Rgb::ZERO;
                    }
                    tr /= 1.0 - q;
                }
            }
        }
        if tr.max_element() <= 0.0 {
            return Rgb::ZERO;
        }
    }
    tr
}

/// The light list's selection probability per light (uniform).
impl Scene {
    pub fn light_select_pdf(&self) -> f32 {
        if self.lights.is_empty() { 0.0 } else { 1.0 / self.lights.len() as f32 }
    }
}
