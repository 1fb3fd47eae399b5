//! The transport stage: a camera ray of a built [`Scene`] becomes a
//! [`PathSample`] for the film.
//!
//! Unidirectional volumetric path tracer with next-event estimation and
//! multiple importance sampling (power heuristic) between light sampling
//! and BSDF/phase sampling.
//!
//! Transport in media consumes [`MajorantSegment`]s and
//! [`coefficients_at`] only, by one of two methods
//! ([`crate::settings::Method`]):
//! - [`tracking`] (default, unbiased): spectral delta tracking for free
//!   flights, residual ratio tracking for transmittance;
//! - [`march`]: decoupled ray marching, one jittered table per ray reused
//!   for the distance sample, emission and every light sample (biased by
//!   the step).
//!
//! Shadow rays use ratio tracking or marching
//! ([`crate::settings::ShadowMethod`]; default: the method's own).
//!
//! Single scattering from point, spot and area lights along every ray
//! through media is estimated by [`equiangular`] sampling combined with
//! distance sampling when `equiangular` is on: under tracking the two
//! share each light by a weight (the flight's collisions take dense
//! media), under marching by one-sample MIS, with free-flight vertices
//! then sampling only distant lights and the sky. The
//! multiple-scattering approximation ([`ms`]) applies to the first one or
//! two medium scattering vertices ([`crate::settings::MsMode`], [`MsRole`]):
//! they use light sampling alone (weight 1), the path ends at the last of
//! them, and only that last vertex sums the octaves. An earlier vertex
//! (`camera_indirect`'s first) takes plain single scattering, since the
//! path's continuation already carries its higher orders; summing octaves
//! there too counted them twice (cloud64 was 12% above brute force).
//!
//! MIS weights use directional pdfs only; a BSDF/phase-sampled ray that
//! reaches a light carries the media's transmittance in its throughput, a
//! light sample carries the shadow-ray transmittance; both are unbiased, so
//! the combination is too.
//!
//! [`Strategy`] selects MIS (the default) or one strategy alone; the single
//! strategies exist so tests can check each estimator against the others.
//!
//! Emitting media are a light ([`crate::media_light`], when
//! `media_lights` is on): surface and medium vertices sample points of
//! their emission through a light tree over emitting cells, with a
//! shadow ray to each, MIS-weighted ([`EmissionMis`]) against the
//! emission their next ray gathers. A tracked ray gathers emission inside
//! the emitting cells by a ratio estimator ([`track_emission`]) and
//! elsewhere at its flight's collisions; a marched ray from its table.
//!
//! Light selection goes by power ([`crate::light_select`]): the ray
//! estimator picks among the local lights, every vertex among all lights
//! (under marching a medium vertex behind the ray estimator skips the
//! local ones it picks). Emissive surfaces
//! that are not lights are found by BSDF sampling only; surfaces of area
//! lights are black (they do not reflect).
//!
//! AOVs partition the beauty by the first scattering event of the path:
//! `emission` (no scattering: visible lights, sky, emissive media seen
//! directly), `surfaces` (first event on a surface), `volume_direct` (first
//! event in a medium, light arriving at that event, by NEE or an emitter
//! hit by the next ray) and `volume_indirect` (first event in a medium,
//! later events). Their sum is the beauty.
//!
//! Sampler dimensions per vertex: the ray leaving it (after
//! [`Sampler::start_vertex`]) draws the march jitter (decoupled), the ray
//! estimator of local lights, the emission estimator (scenes with a media
//! light), then the free flight; the event ending that
//! ray (after [`Sampler::start_event`]) draws light sampling, phase/BSDF
//! sampling and Russian roulette from its own dimensions, so their
//! stratification does not depend on how many collisions came before.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod equiangular;
mod light_sampling;
pub mod march;
pub mod ms;
pub mod tracking;

pub use tracking::transmittance;

use glam::Vec3;

use crate::build::{Material, Scene};
use crate::geometry::{Ray, offset_origin};
use crate::math::{INV_PI, Rgb, average, from_local, power_heuristic, sample_cosine_hemisphere};
use crate::media::volume::ray as ray_context;
use crate::media::{MajorantSegment, MediumCoefficients, coefficients_dir, merged_segments};
use crate::sampler::{EV_LOBE, EV_PHASE, EV_RR, Sampler};
use crate::settings::{AlphaMethod, Method, Strategy};
use equiangular::Equiangular;
use march::MarchTable;
use tracking::{Flight, FlightTrace};

pub use light_sampling::EmissionMis;
use light_sampling::{
    hit_weight, ms_shadow, nee_weight, pick_light, prev_strategy, sample_light, shadow_transmittance,
};

/// The result of one camera path.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct PathSample {
    pub l: Rgb,
    /// An unbiased estimate of 1 - camera transmittance (1 when a surface
    /// is hit), by [`crate::settings::AlphaMethod`]; decoupled marching reads
    /// it from its table.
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
    /// Free-flight tentative collisions that were real (a scattering
    /// event) and null: their ratio tells how tight the majorants are.
    pub real_collisions: u64,
    pub null_collisions: u64,
}

impl Counters {
    pub fn add(&mut self, o: &Counters) {
        self.camera_rays += o.camera_rays;
        self.indirect_rays += o.indirect_rays;
        self.shadow_rays += o.shadow_rays;
        self.medium_evals += o.medium_evals;
        self.majorant_violations += o.majorant_violations;
        self.real_collisions += o.real_collisions;
        self.null_collisions += o.null_collisions;
    }
}

/// Per-thread scratch buffers.
#[derive(Default)]
pub struct Scratch {
    segs: Vec<MajorantSegment>,
    shadow_segs: Vec<MajorantSegment>,
    table: MarchTable,
    trace: FlightTrace,
    /// Emission samples along a ray ([`track_emission`]).
    ray_emission: crate::media_light::RayEmission,
}

#[derive(Copy, Clone, PartialEq, Eq)]
enum FirstEvent {
    None,
    Surface,
    Volume,
}

pub(crate) struct Accum {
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

    /// Adds light scattered at a medium point of the current ray (the ray
    /// estimator of local lights): filed as a scattering event at vertex
    /// `vertex + 1` would be.
    fn add_medium(&mut self, c: Rgb) {
        self.out.l += c;
        match self.first {
            FirstEvent::None => self.out.volume_direct += c,
            FirstEvent::Surface => self.out.surfaces += c,
            FirstEvent::Volume => self.out.volume_indirect += c,
        }
    }
}

/// What the multiple-scattering approximation does at a medium scattering
/// vertex (module docs).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum MsRole {
    /// Plain transport: MIS between light and phase sampling.
    None,
    /// Before the last approximated vertex: single scattering by light
    /// sampling alone; the path goes on.
    LightOnly,
    /// The last approximated vertex: every octave from one shadow ray; the
    /// path ends here.
    Octaves,
}

impl MsRole {
    /// The role of the `bounce`-th medium scattering vertex (from 1) when
    /// the approximation covers the first `ms_depth` of them.
    fn of(bounce: u32, ms_depth: u32) -> MsRole {
        match bounce {
            b if b > ms_depth => MsRole::None,
            b if b == ms_depth => MsRole::Octaves,
            _ => MsRole::LightOnly,
        }
    }
}

/// The previous scattering vertex, for MIS on emitters hit by its ray.
#[derive(Copy, Clone)]
struct Prev {
    p: Vec3,
    pdf: f32,
    /// The vertex used light sampling alone (multiple-scattering
    /// approximation): emitters its next ray hits get the light-only
    /// weight.
    light_only: bool,
    /// A medium vertex whose incoming ray ran the ray estimator: its
    /// local lights were sampled from [`Scene::select_local`] (all lights
    /// otherwise from [`Scene::select_all`]).
    ray_nee: bool,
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
    let ms_depth = s.ms.depth();
    let has_local = s.equiangular && scene.has_local_lights;
    let mut acc = Accum { out: PathSample::default(), first: FirstEvent::None, vertex: 0 };
    let mut beta = Rgb::ONE;
    let mut ray = ray;
    let mut prev: Option<Prev> = None;
    let (mut surface_bounces, mut volume_bounces) = (0u32, 0u32);
    ctr.camera_rays += 1;
    // The calling ray of the shader evaluations along this path
    // (`volume::ray`): the camera ray, then each scattered ray.
    let (right, up, spread) = scene.camera.pixel_frame();
    let _ray_scope = ray_context::scope(ray_context::RayContext::camera(ray.o, spread, right, up));
    loop {
        sampler.start_vertex(acc.vertex);
        let hit = scene.intersect(&ray, 0.0, f32::INFINITY);
        let t_end = hit.map_or(f32::INFINITY, |h| h.t);
        // Emission gathered along this ray shares the media light with the
        // previous vertex's light sample ([`EmissionMis`]).
        let emis = prev.as_ref().filter(|_| nee).and_then(|pv| EmissionMis::new(scene, pv));
        // The ray's segments as a list where marching needs them all;
        // otherwise the free flight walks them lazily and stops at its
        // collision.
        let want_list = s.method == Method::Decoupled;
        scratch.segs.clear();
        if want_list {
            merged_segments(&scene.media, &ray, 0.0, t_end, &mut scratch.segs);
        }
        let decoupled = s.method == Method::Decoupled && !scratch.segs.is_empty();
        let path_alpha = acc.vertex == 0 && !decoupled && s.alpha == AlphaMethod::Path;
        if path_alpha {
            // Until the flight below escapes.
            acc.out.alpha = 1.0;
        } else if acc.vertex == 0 && !decoupled {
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
        // An emissive surface at the end of the ray is seen through the
        // media with a ratio-tracked transmittance, whatever the free
        // flight does (the flight then only scatters): delta tracking's
        // pass-or-scatter choice made a light seen through haze a coin
        // flip per sample, 30 or 0 in examples/dense_sphere.toml, which
        // dominated its error. The sky keeps the flight's choice: where
        // what scatters is about as bright as what passes (cloud64's sky
        // behind its cloud), that choice is the lower-variance estimate
        // (measured: RMSE 0.0112 against 0.0130 smoothed, for less time).
        let end_smooth = !decoupled && hit.is_some_and(|h| scene.prims[h.prim as usize].is_emissive());
        if end_smooth {
            let le = end_emission(scene, &ray, hit.as_ref(), prev.as_ref());
            if le.max_element() > 0.0 {
                sampler.set_dimension(crate::sampler::AUX_BASE + 1);
                let tr = transmittance(scene, &ray, t_end, sampler, &mut scratch.shadow_segs, ctr);
                sampler.start_vertex(acc.vertex);
                acc.add(beta * tr * le);
            }
        }
        if decoupled {
            let u = sampler.get1();
            scratch.table.build(scene, &ray, &scratch.segs, s.march_step, u, emis.as_ref(), ctr);
            if acc.vertex == 0 {
                acc.out.alpha = if hit.is_some() { 1.0 } else { 1.0 - average(scratch.table.tr_end) };
            }
        }

        // Single scattering of local lights along this ray (module docs of
        // [`equiangular`]): under marching by the ray estimator alone,
        // under tracking shared with the flight's collision. Under
        // tracking the estimator's numbers are drawn here, before the
        // flight's, so that their dimensions do not depend on it.
        let ray_nee = nee
            && has_local
            && volume_bounces < s.max_volume_bounces
            && (!decoupled || !scratch.segs.is_empty())
            && (decoupled || !scene.media.is_empty());
        let role = MsRole::of(volume_bounces + 1, ms_depth);
        let tracked_draws = (ray_nee && !decoupled).then(|| RayDraws::new(sampler));
        // Emission along a tracked ray through emitting cells comes from a
        // ratio estimator ([`track_emission`]); its number is drawn
        // before the flight's, like the ray estimator's.
        let emission_u = (!decoupled && scene.media_light.is_some()).then(|| sampler.get1());
        if ray_nee && decoupled {
            ray_direct(scene, &ray, beta, role, sampler, scratch, ctr, &mut acc);
        }

        // Free flight through the media up to the surface.
        let beta_before = beta;
        let flight = if decoupled {
            decoupled_flight(&scratch.table, &ray, sampler, &mut beta, &mut acc)
        } else {
            let segs = if want_list {
                tracking::Segments::List(&scratch.segs)
            } else {
                tracking::Segments::Walk { t_end, scratch: &mut scratch.shadow_segs }
            };
            let trace = tracked_draws.is_some().then_some(&mut scratch.trace);
            let skip = emission_u.and(scene.media_light.as_deref());
            tracking::free_flight(
                scene,
                &ray,
                segs,
                sampler,
                &mut beta,
                &mut acc,
                emis.as_ref(),
                skip,
                ctr,
                trace,
            )
        };
        if let Some(u) = emission_u {
            track_emission(
                scene,
                &ray,
                t_end,
                beta_before,
                u,
                emis.as_ref(),
                sampler,
                scratch,
                ctr,
                &mut acc,
            );
        }
        if let Some(draws) = tracked_draws {
            ray_direct_tracked(scene, &ray, beta_before, role, draws, sampler, scratch, ctr, &mut acc);
        }

        match flight {
            Flight::Absorbed => return acc.out,
            Flight::Scatter(p, c, t_hit) => {
                if volume_bounces >= s.max_volume_bounces {
                    return acc.out;
                }
                volume_bounces += 1;
                if acc.first == FirstEvent::None {
                    acc.first = FirstEvent::Volume;
                }
                acc.vertex += 1;
                sampler.start_event(acc.vertex);
                let role = MsRole::of(volume_bounces, ms_depth);
                // Next-event estimation with the phase function, over all
                // lights by power. Under tracking a local light's share
                // (`1 - eq_share`) is what the ray estimator left to the
                // collision, sampled toward the same aim point. Under
                // decoupled marching the ray estimator covers local lights
                // alone and a collision that picks one skips it: picking
                // among the other lights alone would give a dim sky every
                // sample, with a shadow ray through the medium each.
                let u_sel = sampler.get1();
                let u_li = sampler.get2();
                let picked = scene.select_all.sample(u_sel).filter(|_| nee).and_then(|(li, sel_pdf)| {
                    let light = &scene.lights[li];
                    let (share, ls) = match tracked_draws {
                        Some(d) if light.is_local() => {
                            let aim = light.aim_point(d.u_aim)?;
                            let mu = scratch.trace.majorant_at(t_hit);
                            let w = 1.0 - eq_share(scene, &ray, aim, li, mu, t_hit);
                            let keep = (w / SHARE_KEEP).min(1.0);
                            if !(sampler.hashed() < keep) {
                                return None;
                            }
                            (w / keep, (light.sample_li_toward(p, aim, u_li)?, 1.0))
                        }
                        _ if ray_nee && light.is_local() => return None,
                        _ => (1.0, sample_light(scene, li, p, u_li, ray.time, sampler, ctr)?),
                    };
                    Some((ls, sel_pdf, li as u32, share))
                });
                if let Some(((ls, pb_scale), sel_pdf, li, share)) = picked {
                    let light_pdf = ls.pdf * sel_pdf / share;
                    // Directional MIS against phase-sampled rays that hit
                    // the light, with the pdf their weights use.
                    let light_pdf_dir = ls.pdf * scene.select_pdf(li, ray_nee);
                    let shadow = Ray::new(p, ls.wi, ray.time);
                    let octaves = if role == MsRole::Octaves { ms::octaves_for(scene, &c.ms) } else { None };
                    if let Some(oct) = octaves {
                        if ls.li.max_element() > 0.0 {
                            let k = ms_shadow(
                                scene,
                                &shadow,
                                ls.dist,
                                li,
                                &oct,
                                &c,
                                ray.d,
                                sampler,
                                &mut scratch.shadow_segs,
                                ctr,
                            );
                            acc.add(beta * k * ls.li / light_pdf);
                        }
                    } else {
                        let (f, pdf_phase) = c.phase_eval(ray.d, ls.wi);
                        if f.max_element() > 0.0 && ls.li.max_element() > 0.0 {
                            let tr = shadow_transmittance(
                                scene,
                                &shadow,
                                ls.dist,
                                li,
                                sampler,
                                &mut scratch.shadow_segs,
                                ctr,
                            );
                            if tr.max_element() > 0.0 {
                                let w = if role != MsRole::None {
                                    1.0
                                } else {
                                    nee_weight(s.strategy, ls.is_delta, light_pdf_dir, pdf_phase * pb_scale)
                                };
                                acc.add(beta * f * ls.li * tr * (w / light_pdf));
                            }
                        }
                    }
                }
                if role == MsRole::Octaves {
                    return acc.out;
                }
                sampler.at_event(EV_LOBE);
                let u_lobe = sampler.get1();
                sampler.at_event(EV_PHASE);
                let Some((w, f, pdf)) = c.sample_phase(ray.d, u_lobe, sampler.get2()) else {
                    return acc.out;
                };
                beta *= f / pdf;
                prev = Some(Prev { p, pdf, light_only: role != MsRole::None, ray_nee });
                ray = Ray::new(p, w, ray.time);
                ray_context::set(ray_context::current().continued(ray_context::volume_scatter_kind(), p));
            }
            Flight::Through => {
                let Some(h) = hit else {
                    if path_alpha {
                        // The flight's weight estimates the transmittance.
                        acc.out.alpha = 1.0 - average(beta);
                    }
                    acc.add(beta * end_emission(scene, &ray, None, prev.as_ref()));
                    return acc.out;
                };
                let info = &scene.prims[h.prim as usize];
                let wo = -ray.d;
                match info.material {
                    Material::Emissive { .. } => {
                        if !end_smooth {
                            acc.add(beta * end_emission(scene, &ray, Some(&h), prev.as_ref()));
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
                        sampler.start_event(acc.vertex);
                        let n = if h.n.dot(wo) >= 0.0 { h.n } else { -h.n };
                        if let Some((ls, pb_scale, sel_pdf, li)) =
                            pick_light(scene, &scene.select_all, h.p, ray.time, sampler, ctr).filter(|_| nee)
                        {
                            let cos = n.dot(ls.wi);
                            if cos > 0.0 && ls.li.max_element() > 0.0 {
                                let shadow = Ray::new(offset_origin(h.p, n, ls.wi), ls.wi, ray.time);
                                let tr = shadow_transmittance(
                                    scene,
                                    &shadow,
                                    ls.dist,
                                    li,
                                    sampler,
                                    &mut scratch.shadow_segs,
                                    ctr,
                                );
                                if tr.max_element() > 0.0 {
                                    let light_pdf = ls.pdf * sel_pdf;
                                    let pdf_bsdf = cos * INV_PI * pb_scale;
                                    let w = nee_weight(s.strategy, ls.is_delta, light_pdf, pdf_bsdf);
                                    acc.add(beta * albedo * INV_PI * cos * ls.li * tr * (w / light_pdf));
                                }
                            }
                        }
                        sampler.at_event(EV_PHASE);
                        let local = sample_cosine_hemisphere(sampler.get2());
                        let w = from_local(n, local).normalize();
                        let cos = n.dot(w);
                        if !(cos > 0.0) {
                            return acc.out;
                        }
                        // f cos / pdf = (albedo / pi) cos / (cos / pi) = albedo.
                        beta *= albedo;
                        prev = Some(Prev { p: h.p, pdf: cos * INV_PI, light_only: false, ray_nee: false });
                        ray = Ray::new(offset_origin(h.p, n, w), w, ray.time);
                        ray_context::set(
                            ray_context::current().continued(ray_context::diffuse_kind(), ray.o),
                        );
                    }
                }
            }
        }
        ctr.indirect_rays += 1;

        // Russian roulette on the throughput, after a few events, only
        // where the throughput has fallen (pbrt-v4): a floor on the kill
        // probability (once 5%) amplifies the survivors of a path that
        // loses nothing by 1/0.95 per event, so in a white furnace of
        // optical radius 10 (some 100 events per path) the weights grew
        // to 100x and the estimate's standard error varied 5x between
        // seeds. Paths that keep their throughput end at the bounce
        // limits or by escaping.
        if acc.vertex >= s.rr_depth {
            let q = 1.0 - beta.max_element();
            if q > 0.0 {
                sampler.at_event(EV_RR);
                if sampler.get1() < q {
                    return acc.out;
                }
                beta /= 1.0 - q;
            }
        }
        if beta.max_element() <= 0.0 {
            return acc.out;
        }
    }
}

/// Free flight from the march table (module docs of [`march`]): emission
/// along the whole ray, then a scattering event with probability
/// `1 - avg(T_end)` at a distance from the table, or passage to the end.
fn decoupled_flight(
    table: &MarchTable,
    ray: &Ray,
    sampler: &mut Sampler,
    beta: &mut Rgb,
    acc: &mut Accum,
) -> Flight {
    if table.emission != Rgb::ZERO {
        acc.add(*beta * table.emission);
    }
    let p_s = if table.total > 0.0 { (1.0 - average(table.tr_end)).clamp(0.0, 1.0) } else { 0.0 };
    let xi = sampler.get1();
    if xi < p_s {
        let (u, u2) = (sampler.get1(), sampler.get1());
        let Some((t, pdf)) = table.sample(u, u2) else {
            return Flight::Absorbed;
        };
        let Some(step) = table.step_at(t) else {
            return Flight::Absorbed;
        };
        *beta *= step.c.sigma_s() * table.transmittance_at(t) / (p_s * pdf);
        if !(beta.max_element() > 0.0) {
            return Flight::Absorbed;
        }
        Flight::Scatter(ray.at(t), step.c, t)
    } else {
        *beta *= table.tr_end / (1.0 - p_s);
        if !(beta.max_element() > 0.0) {
            return Flight::Absorbed;
        }
        Flight::Through
    }
}

/// Emission along a tracked `ray` inside the emitting cells of the media
/// light (where its flight's collisions no longer gather it), up to
/// `t_end` (the surface it meets): a ratio estimator, `n` stratified
/// distances from [`crate::media_light::RayEmission`] (4 on camera rays,
/// which see the flame itself, 1 after), one ratio-tracking walk for the
/// transmittance to all of them ([`tracking::transmittance_to`]), each
/// adding `beta T(t) Le(t) / (n pdf(t))`. A flight gathers emission only
/// at its tentative collisions, a few per unit optical depth, until it
/// scatters: in a flame that made the emission a rare, bright sample
/// (fire.toml's flame was 25% relative error at 16 spp). `u` is drawn
/// before the flight; weighted by `emis` against the media light's
/// samples like the collisions' emission.
#[allow(clippy::too_many_arguments)]
fn track_emission(
    scene: &Scene,
    ray: &Ray,
    t_end: f32,
    beta: Rgb,
    u: f32,
    emis: Option<&EmissionMis>,
    sampler: &mut Sampler,
    scratch: &mut Scratch,
    ctr: &mut Counters,
    acc: &mut Accum,
) {
    const MAX_N: usize = 4;
    let Some(ml) = scene.media_light.as_deref() else {
        return;
    };
    if !ml.along(ray, 0.0, t_end, &mut scratch.ray_emission) {
        return;
    }
    let n = if acc.vertex == 0 { MAX_N } else { 1 };
    let mut picks = [(0.0f32, 0.0f32); MAX_N];
    let mut m = 0;
    for k in 0..n {
        let uk = (u + k as f32) / n as f32;
        let Some(t) = scratch.ray_emission.sample(uk) else {
            continue;
        };
        let pdf = scratch.ray_emission.pdf(t);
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
    tracking::transmittance_to(scene, ray, &ts[..m], sampler, &mut scratch.shadow_segs, ctr, &mut tr[..m]);
    for (&(t, pdf), &tr) in picks.iter().zip(&tr) {
        if tr == Rgb::ZERO {
            continue;
        }
        let x = ray.at(t);
        ctr.medium_evals += 1;
        let le = coefficients_dir(&scene.media, x, ray.d, ray.time).emission;
        if le == Rgb::ZERO {
            continue;
        }
        let w = emis.map_or(1.0, |e| e.weight(x));
        acc.add(beta * tr * le * (w / (n as f32 * pdf)));
    }
}

/// The ray estimator's numbers under tracking, drawn before the flight.
#[derive(Copy, Clone)]
struct RayDraws {
    u_light: f32,
    u_aim: [f32; 2],
    u_t: f32,
    u_li: [f32; 2],
}

impl RayDraws {
    fn new(sampler: &mut Sampler) -> RayDraws {
        let u_light = sampler.get1();
        let u_aim = sampler.get2();
        let u_t = sampler.get1();
        RayDraws { u_light, u_aim, u_t, u_li: sampler.get2() }
    }
}

/// Single scattering of one local light, chosen by power, along a tracked
/// `ray` whose free flight left `trace` (module docs of [`equiangular`]):
/// one equiangular sample on the flight's extent up to its collision,
/// weighted by the flight's throughput there, added into `acc`.
/// `beta`: the throughput before the flight.
#[allow(clippy::too_many_arguments)]
fn ray_direct_tracked(
    scene: &Scene,
    ray: &Ray,
    beta: Rgb,
    role: MsRole,
    d: RayDraws,
    sampler: &mut Sampler,
    scratch: &mut Scratch,
    ctr: &mut Counters,
    acc: &mut Accum,
) {
    let (ta, tb) = (scratch.trace.start, scratch.trace.end);
    if !(tb > ta) {
        return;
    }
    let Some((li, sel_pdf)) = scene.select_local.sample(d.u_light) else {
        return;
    };
    let Some(aim) = scene.lights[li].aim_point(d.u_aim) else {
        return;
    };
    // Uniform where equiangular sampling cannot be evaluated accurately
    // (the aim on the ray's line, or an interval it sees under no angle).
    let (t, pdf_t) = match Equiangular::new(ray, aim, ta, tb) {
        Some(e) => {
            let t = e.sample(d.u_t);
            (t, e.pdf(t))
        }
        None => (ta + d.u_t * (tb - ta), 1.0 / (tb - ta)),
    };
    if !(pdf_t > 0.0 && pdf_t.is_finite() && t < tb) {
        return;
    }
    let w = eq_share(scene, ray, aim, li, scratch.trace.majorant_at(t), t);
    let keep = (w / SHARE_KEEP).min(1.0);
    if !(sampler.hashed() < keep) {
        return;
    }
    let beta_t = scratch.trace.beta_at(beta, t);
    let p = ray.at(t);
    ctr.medium_evals += 1;
    let c = coefficients_dir(&scene.media, p, ray.d, ray.time);
    let light = LocalSample { li, sel_pdf, aim, u_li: d.u_li };
    scatter_local(scene, ray, p, &c, beta_t * (w / (keep * pdf_t)), light, role, sampler, scratch, ctr, acc);
}

/// The share of local light `li`'s single scattering at distance `t` on a
/// tracked `ray` that the ray estimator's equiangular sample carries; the
/// flight's collision carries the rest. The power heuristic of
/// `P_local(l) p_line(t)` ([`equiangular::line_pdf`] toward `aim`)
/// against `P_all(l) mu(t)`, the majorant there standing in for the
/// collision density `sigma_t T` (which has no closed form): a fixed
/// function of `t`, so the pair of weights, summing to 1, keeps both
/// estimators unbiased, and known without a shader call. Thin media leave
/// the light to equiangular sampling (its 1/r^2 peak); dense media to
/// collisions, which land where the camera transmittance is significant.
fn eq_share(scene: &Scene, ray: &Ray, aim: Vec3, li: usize, mu: f32, t: f32) -> f32 {
    let a = scene.select_local.pdf(li) * equiangular::line_pdf(ray, aim, t);
    let b = scene.select_all.pdf(li) * mu;
    if !a.is_finite() {
        1.0
    } else if a > 0.0 {
        power_heuristic(a, b)
    } else {
        0.0
    }
}

/// A share below this is kept with probability `share / SHARE_KEEP`
/// (Russian roulette, weight divided by it): the estimator that carries
/// little of a light mostly skips its shadow ray.
const SHARE_KEEP: f32 = 0.25;

/// Single scattering of one local light, chosen by power, along `ray`
/// under decoupled marching (module docs of [`equiangular`]): equiangular
/// and the march table's distance sampling by one-sample MIS, the camera
/// transmittance from the table. Added into `acc` with throughput `beta`.
#[allow(clippy::too_many_arguments)]
fn ray_direct(
    scene: &Scene,
    ray: &Ray,
    beta: Rgb,
    role: MsRole,
    sampler: &mut Sampler,
    scratch: &mut Scratch,
    ctr: &mut Counters,
    acc: &mut Accum,
) {
    let u_light = sampler.get1();
    let u_aim = sampler.get2();
    let (u_sel, u_t, u_t2) = (sampler.get1(), sampler.get1(), sampler.get1());
    let u_li = sampler.get2();
    let Some((li, sel_pdf)) = scene.select_local.sample(u_light) else {
        return;
    };
    let Some(aim) = scene.lights[li].aim_point(u_aim) else {
        return;
    };
    let table = &scratch.table;
    let Some((ta, tb)) = table.extent() else {
        return;
    };
    let eq = Equiangular::new(ray, aim, ta, tb);
    let c_eq = if eq.is_some() { 0.5 } else { 0.0 };
    let t = match eq {
        Some(e) if u_sel < c_eq => e.sample(u_t),
        _ => match table.sample(u_t, u_t2) {
            Some((t, _)) => t,
            None => return,
        },
    };
    let pdf_t = c_eq * eq.map_or(0.0, |e| e.pdf(t)) + (1.0 - c_eq) * table.pdf(t);
    if !(pdf_t > 0.0 && pdf_t.is_finite()) {
        return;
    }
    let Some(step) = table.step_at(t) else {
        return;
    };
    let (tr_cam, c) = (table.transmittance_at(t), step.c);
    let light = LocalSample { li, sel_pdf, aim, u_li };
    scatter_local(scene, ray, ray.at(t), &c, beta * tr_cam / pdf_t, light, role, sampler, scratch, ctr, acc);
}

/// The ray estimator's light: its index, selection pdf, aim point and
/// the numbers of its light sample.
struct LocalSample {
    li: usize,
    sel_pdf: f32,
    aim: Vec3,
    u_li: [f32; 2],
}

/// Light from `light` scattered toward `ray`'s origin at `p` (on `ray`,
/// coefficients `c`), added into `acc` with weight `w`: the throughput
/// times the camera transmittance over the distance pdf.
#[allow(clippy::too_many_arguments)]
fn scatter_local(
    scene: &Scene,
    ray: &Ray,
    p: Vec3,
    c: &MediumCoefficients,
    w: Rgb,
    light: LocalSample,
    role: MsRole,
    sampler: &mut Sampler,
    scratch: &mut Scratch,
    ctr: &mut Counters,
    acc: &mut Accum,
) {
    let s = &scene.settings;
    let sigma_s = c.sigma_s();
    if !(sigma_s.max_element() > 0.0 && w.max_element() > 0.0) {
        return;
    }
    let li = light.li;
    let Some(ls) = scene.lights[li].sample_li_toward(p, light.aim, light.u_li) else {
        return;
    };
    if !(ls.li.max_element() > 0.0) {
        return;
    }
    let light_pdf = ls.pdf * light.sel_pdf;
    let shadow = Ray::new(p, ls.wi, ray.time);
    if let Some(oct) = if role == MsRole::Octaves { ms::octaves_for(scene, &c.ms) } else { None } {
        let k = ms_shadow(
            scene,
            &shadow,
            ls.dist,
            li as u32,
            &oct,
            c,
            ray.d,
            sampler,
            &mut scratch.shadow_segs,
            ctr,
        );
        acc.add_medium(w * sigma_s * k * ls.li / light_pdf);
        return;
    }
    let (f, pdf_phase) = c.phase_eval(ray.d, ls.wi);
    if !(f.max_element() > 0.0) {
        return;
    }
    let tr = shadow_transmittance(scene, &shadow, ls.dist, li as u32, sampler, &mut scratch.shadow_segs, ctr);
    if !(tr.max_element() > 0.0) {
        return;
    }
    let mis =
        if role != MsRole::None { 1.0 } else { nee_weight(s.strategy, ls.is_delta, light_pdf, pdf_phase) };
    acc.add_medium(w * sigma_s * f * ls.li * tr * (mis / light_pdf));
}

/// The radiance emitted towards the ray's origin by what ends `ray`: the
/// emissive surface `hit`, or the infinite lights where it escapes, MIS
/// weighted against light sampling at the previous vertex `prev`. Zero
/// for a non-emissive surface.
fn end_emission(scene: &Scene, ray: &Ray, hit: Option<&crate::shapes::Hit>, prev: Option<&Prev>) -> Rgb {
    let s = &scene.settings;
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
            le * w
        }
    }
}
