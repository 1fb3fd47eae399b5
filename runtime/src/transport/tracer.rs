//! The path tracer ([`Tracer`], as pbrt-v4's integrator): one camera path
//! as a loop over its rays, each ray a leg ([`Tracer::start_leg`]), its
//! free flight with the estimators along it ([`Tracer::fly`]), and the
//! event that ends it: a medium scattering vertex
//! ([`Tracer::medium_vertex`]), a surface ([`Tracer::surface_vertex`]) or
//! an escape. The module docs of [`crate::transport`] say what each step
//! estimates and which sampler dimensions it draws.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::ops::ControlFlow;

use glam::Vec3;

use super::emission::end_emission;
use super::light_sampling::ShadowRay;
use super::march::{MarchTable, Steps};
use super::mis::{EmissionMis, nee_weight};
use super::ms;
use super::path::{Counters, FirstEvent, Flight, MsRole, Path, PathSample, Prev, Walker};
use super::ray_direct::{RayDraws, SHARE_KEEP, eq_share};
use super::tracking::{FlightTrace, Segments};
use crate::build::groups::MAX_LIGHT_GROUPS;
use crate::build::{Material, Scene};
use crate::geometry::{Ray, offset_origin};
use crate::lights::LightSample;
use crate::math::{INV_PI, Rgb, average, from_local, sample_cosine_hemisphere};
use crate::media::volume::ray::{self as ray_context, RayContext};
use crate::media::{MajorantSegment, MediumCoefficients, merged_segments};
use crate::media_light::RayEmission;
use crate::sampler::{AUX_BASE, EV_LOBE, EV_PHASE, EV_RR, Sampler};
use crate::settings::{AlphaMethod, Method, Strategy};
use crate::shapes::Hit;

/// Per-thread scratch buffers, reused by every path of the thread.
#[derive(Default)]
pub struct Scratch {
    /// Segments of shadow rays and of lazily walked flights.
    shadow_segs: Vec<MajorantSegment>,
    ray: RayBuffers,
}

/// The buffers of the path's current ray.
#[derive(Default)]
struct RayBuffers {
    /// The ray's merged segments, where marching needs them all.
    segs: Vec<MajorantSegment>,
    table: MarchTable,
    trace: FlightTrace,
    /// Emission samples along the ray ([`Walker::track_emission`]).
    emission: RayEmission,
}

/// Traces camera paths through a built [`Scene`] with one path's sampler,
/// a thread's scratch buffers and its work counters.
pub struct Tracer<'a> {
    walk: Walker<'a>,
    bufs: &'a mut RayBuffers,
}

/// What a path knows of its current ray before the free flight: what ends
/// it, and which estimators run along it.
struct Leg<'s> {
    hit: Option<Hit>,
    /// The distance to `hit` (infinite where the ray escapes).
    t_end: f32,
    /// The weight of emission gathered along the ray against the previous
    /// vertex's sample of the media light.
    emis: Option<EmissionMis<'s>>,
    /// The ray's segments are in the buffers' list (decoupled marching).
    listed: bool,
    /// The ray is marched (decoupled, and through media).
    decoupled: bool,
    /// The camera ray's alpha is the flight's (AlphaMethod::Path).
    path_alpha: bool,
    /// The emissive surface ending the ray was already seen through a
    /// ratio-tracked transmittance.
    end_smooth: bool,
    /// The ray estimator of local lights runs along this ray.
    ray_nee: bool,
    /// Its numbers, drawn before a tracked flight.
    tracked_draws: Option<RayDraws>,
    /// The ratio estimator of emission runs along this tracked ray, with
    /// this number.
    emission_u: Option<f32>,
}

/// A light sample at a medium vertex: the sample, the scale of its phase
/// pdf in the MIS weight, its selection pdf, its light and the share of
/// the light this vertex carries.
type VertexLight = ((LightSample, f32), f32, u32, f32);

impl<'a> Tracer<'a> {
    pub fn new(
        scene: &'a Scene,
        sampler: &'a mut Sampler,
        scratch: &'a mut Scratch,
        ctr: &'a mut Counters,
    ) -> Tracer<'a> {
        Tracer { walk: Walker::new(scene, sampler, &mut scratch.shadow_segs, ctr), bufs: &mut scratch.ray }
    }

    /// Estimates the radiance along camera ray `ray`.
    pub fn trace_path(&mut self, ray: Ray) -> PathSample {
        let scene = self.walk.scene;
        self.walk.ctr.camera_rays += 1;
        // The calling ray of the shader evaluations along this path
        // (`volume::ray`): the camera ray, then each scattered ray.
        let (right, up, spread) = scene.camera.pixel_frame();
        let mut path = Path::new(ray, RayContext::camera(ray.o, spread, right, up));
        if scene.depth_aovs {
            self.walk.camera_depth(&mut path.acc.out, &ray, &path.ctx);
        }
        loop {
            let leg = self.start_leg(&mut path);
            let next = match self.fly(&mut path, &leg) {
                Flight::Absorbed => ControlFlow::Break(()),
                Flight::Scatter(p, c, t) => self.medium_vertex(&mut path, &leg, p, &c, t),
                Flight::Through => self.surface_vertex(&mut path, &leg),
            };
            if next.is_break() || self.roulette(&mut path).is_break() {
                return path.acc.out;
            }
        }
    }

    /// Starts the path's next ray: what it hits, its segments (where
    /// marching needs them), the camera ray's alpha, an emissive surface
    /// seen through the media, the march table, and which estimators run
    /// along it.
    fn start_leg(&mut self, path: &mut Path) -> Leg<'a> {
        let scene = self.walk.scene;
        let s = &scene.settings;
        let nee = s.strategy != Strategy::BsdfOnly;
        self.walk.sampler.start_vertex(path.acc.vertex);
        let ray = path.ray;
        let hit = scene.intersect(&ray, 0.0, f32::INFINITY);
        let t_end = hit.map_or(f32::INFINITY, |h| h.t);
        // Emission gathered along this ray shares the media light with the
        // previous vertex's light sample ([`EmissionMis`]).
        let emis = path.prev.as_ref().filter(|_| nee).and_then(|pv| EmissionMis::new(scene, pv));
        // The ray's segments as a list where marching needs them all;
        // otherwise the free flight walks them lazily and stops at its
        // collision.
        let listed = s.method == Method::Decoupled;
        self.bufs.segs.clear();
        if listed {
            merged_segments(&scene.media, &ray, 0.0, t_end, &mut self.bufs.segs);
        }
        let decoupled = s.method == Method::Decoupled && !self.bufs.segs.is_empty();
        let path_alpha = path.acc.vertex == 0 && !decoupled && s.alpha == AlphaMethod::Path;
        let mut leg = Leg {
            hit,
            t_end,
            emis,
            listed,
            decoupled,
            path_alpha,
            end_smooth: false,
            ray_nee: false,
            tracked_draws: None,
            emission_u: None,
        };
        self.camera_alpha(path, &leg);
        // An emissive surface at the end of the ray is seen through the
        // media with a ratio-tracked transmittance, whatever the free
        // flight does (the flight then only scatters): delta tracking's
        // pass-or-scatter choice made a light seen through haze a coin
        // flip per sample, 30 or 0 in examples/dense_sphere.toml, which
        // dominated its error. The sky keeps the flight's choice: where
        // what scatters is about as bright as what passes (cloud64's sky
        // behind its cloud), that choice is the lower-variance estimate
        // (measured: RMSE 0.0112 against 0.0130 smoothed, for less time).
        leg.end_smooth = !decoupled && hit.is_some_and(|h| scene.prims[h.prim as usize].is_emissive());
        if leg.end_smooth {
            self.smooth_end_emission(path, &leg);
        }
        if decoupled {
            let u = self.walk.sampler.get1();
            let steps = Steps { step: s.march_step, u };
            self.bufs.table.build(&mut self.walk, &ray, &path.ctx, &self.bufs.segs, steps, leg.emis.as_ref());
            if path.acc.vertex == 0 {
                path.acc.out.alpha = if hit.is_some() { 1.0 } else { 1.0 - average(self.bufs.table.tr_end) };
            }
        }
        // Single scattering of local lights along this ray (module docs of
        // [`equiangular`]): under marching by the ray estimator alone,
        // under tracking shared with the flight's collision. Under
        // tracking the estimator's numbers are drawn here, before the
        // flight's, so that their dimensions do not depend on it.
        leg.ray_nee = nee
            && s.equiangular
            && scene.has_local_lights
            && path.volume_bounces < s.max_volume_bounces
            && (!decoupled || !self.bufs.segs.is_empty())
            && (decoupled || !scene.media.is_empty());
        leg.tracked_draws = (leg.ray_nee && !decoupled).then(|| RayDraws::new(self.walk.sampler));
        // Emission along a tracked ray through emitting cells comes from a
        // ratio estimator ([`Walker::track_emission`]); its number is
        // drawn before the flight's, like the ray estimator's.
        leg.emission_u = (!decoupled && scene.media_light.is_some()).then(|| self.walk.sampler.get1());
        leg
    }

    /// The camera ray's alpha where the flight does not estimate it: 1 on
    /// a surface, else one minus a ratio-tracked transmittance from its own
    /// dimensions (so vertex 0's free flight is unaffected). Under
    /// AlphaMethod::Path it is 1 until the flight escapes; a marched ray
    /// reads it from its table.
    fn camera_alpha(&mut self, path: &mut Path, leg: &Leg) {
        if path.acc.vertex != 0 || leg.decoupled {
            return;
        }
        if leg.path_alpha {
            path.acc.out.alpha = 1.0;
            return;
        }
        path.acc.out.alpha = if leg.hit.is_some() {
            1.0
        } else {
            self.walk.sampler.set_dimension(AUX_BASE);
            let tr = self.walk.transmittance(&path.ray, &path.ctx, leg.t_end);
            self.walk.sampler.start_vertex(0);
            1.0 - average(tr)
        };
    }

    /// The emissive surface ending the ray, seen through the media by a
    /// ratio-tracked transmittance from its own dimensions.
    fn smooth_end_emission(&mut self, path: &mut Path, leg: &Leg) {
        let mut per = [Rgb::ZERO; MAX_LIGHT_GROUPS];
        let le = end_emission(self.walk.scene, &path.ray, leg.hit.as_ref(), path.prev.as_ref(), &mut per);
        if le.max_element() > 0.0 {
            self.walk.sampler.set_dimension(AUX_BASE + 1);
            let tr = self.walk.transmittance(&path.ray, &path.ctx, leg.t_end);
            self.walk.sampler.start_vertex(path.acc.vertex);
            path.acc.add_parts(path.beta * tr, le, &per);
        }
    }

    /// The free flight along the path's ray up to what it hits, with the
    /// estimators that run along the ray: the ray estimator of local
    /// lights and the ratio estimator of emission.
    fn fly(&mut self, path: &mut Path, leg: &Leg) -> Flight {
        let scene = self.walk.scene;
        let role = MsRole::of(path.volume_bounces + 1, scene.settings.ms.depth());
        if leg.ray_nee && leg.decoupled {
            self.walk.ray_direct_marched(path, &self.bufs.table, role);
        }
        let beta_before = path.beta;
        let flight = if leg.decoupled {
            self.bufs.table.flight(scene.light_groups.media_uniform(), self.walk.sampler, path)
        } else {
            let segs = if leg.listed {
                Segments::List(&self.bufs.segs)
            } else {
                Segments::Walk { t_end: leg.t_end }
            };
            let trace = leg.tracked_draws.is_some().then_some(&mut self.bufs.trace);
            let skip = leg.emission_u.and(scene.media_light.as_deref());
            self.walk.free_flight(path, segs, leg.emis.as_ref(), skip, trace)
        };
        if let Some(u) = leg.emission_u {
            let (along, emis) = (&mut self.bufs.emission, leg.emis.as_ref());
            self.walk.track_emission(path, along, leg.t_end, beta_before, u, emis);
        }
        if let Some(draws) = leg.tracked_draws {
            self.walk.ray_direct_tracked(path, beta_before, &self.bufs.trace, role, draws);
        }
        flight
    }

    /// A real collision at `p` (coefficients `c`, distance `t_hit` on the
    /// ray): next-event estimation, then the phase-sampled next ray
    /// (unless the multiple-scattering approximation ends the path here).
    fn medium_vertex(
        &mut self,
        path: &mut Path,
        leg: &Leg,
        p: Vec3,
        c: &MediumCoefficients,
        t_hit: f32,
    ) -> ControlFlow<()> {
        let s = &self.walk.scene.settings;
        if path.volume_bounces >= s.max_volume_bounces {
            return ControlFlow::Break(());
        }
        path.volume_bounces += 1;
        path.acc.scattered(FirstEvent::Volume);
        self.walk.sampler.start_event(path.acc.vertex);
        let role = MsRole::of(path.volume_bounces, s.ms.depth());
        self.medium_light(path, leg, p, c, t_hit, role);
        if role == MsRole::Octaves {
            return ControlFlow::Break(());
        }
        let sampler = &mut *self.walk.sampler;
        sampler.at_event(EV_LOBE);
        let u_lobe = sampler.get1();
        sampler.at_event(EV_PHASE);
        let Some((w, f, pdf)) = c.sample_phase(path.ray.d, u_lobe, sampler.get2()) else {
            return ControlFlow::Break(());
        };
        path.beta *= f / pdf;
        path.prev = Some(Prev { p, pdf, light_only: role != MsRole::None, ray_nee: leg.ray_nee });
        path.ray = Ray::new(p, w, path.ray.time);
        path.ctx = path.ctx.continued(ray_context::volume_scatter_kind(), p);
        ControlFlow::Continue(())
    }

    /// Next-event estimation at medium vertex `p` with the phase function,
    /// over all lights by power. Under tracking a local light's share
    /// (one minus `eq_share`) is what the ray estimator left to the
    /// collision, sampled toward the same aim point. Under decoupled
    /// marching the ray estimator covers local lights alone and a
    /// collision that picks one skips it: picking among the other lights
    /// alone would give a dim sky every sample, with a shadow ray through
    /// the medium each.
    fn medium_light(
        &mut self,
        path: &mut Path,
        leg: &Leg,
        p: Vec3,
        c: &MediumCoefficients,
        t_hit: f32,
        role: MsRole,
    ) {
        let scene = self.walk.scene;
        let Some(((ls, pb_scale), sel_pdf, li, share)) = self.pick_medium_light(path, leg, p, t_hit) else {
            return;
        };
        let light_pdf = ls.pdf * sel_pdf / share;
        // Directional MIS against phase-sampled rays that hit the light,
        // with the pdf their weights use.
        let light_pdf_dir = ls.pdf * scene.select_pdf(li, leg.ray_nee);
        let ray = &path.ray;
        let shadow = ShadowRay { ray: Ray::new(p, ls.wi, ray.time), dist: ls.dist, light: li };
        let octaves = if role == MsRole::Octaves { ms::octaves_for(scene, &c.ms) } else { None };
        if let Some(oct) = octaves {
            if ls.li.max_element() > 0.0 {
                let k = self.walk.ms_shadow(&shadow, &path.ctx, &oct, c, ray.d);
                path.acc.add(path.beta * k * ls.li / light_pdf, &self.walk.light_attr(li as usize));
            }
            return;
        }
        let (f, pdf_phase) = c.phase_eval(ray.d, ls.wi);
        if f.max_element() > 0.0 && ls.li.max_element() > 0.0 {
            let tr = self.walk.shadow_transmittance(&shadow, &path.ctx);
            if tr.max_element() > 0.0 {
                let w = if role != MsRole::None {
                    1.0
                } else {
                    nee_weight(scene.settings.strategy, ls.is_delta, light_pdf_dir, pdf_phase * pb_scale)
                };
                path.acc
                    .add(path.beta * f * ls.li * tr * (w / light_pdf), &self.walk.light_attr(li as usize));
            }
        }
    }

    /// The light sample of medium vertex `p` (distance `t_hit` on the
    /// ray), if next-event estimation takes one (see [`Self::medium_light`]).
    fn pick_medium_light(&mut self, path: &Path, leg: &Leg, p: Vec3, t_hit: f32) -> Option<VertexLight> {
        let scene = self.walk.scene;
        let nee = scene.settings.strategy != Strategy::BsdfOnly;
        let u_sel = self.walk.sampler.get1();
        let u_li = self.walk.sampler.get2();
        let (li, sel_pdf) = scene.select_all.sample(u_sel).filter(|_| nee)?;
        let light = &scene.lights[li];
        let (share, ls) = match leg.tracked_draws {
            Some(d) if light.is_local() => {
                let aim = light.aim_point(d.u_aim)?;
                let mu = self.bufs.trace.majorant_at(t_hit);
                let w = 1.0 - eq_share(scene, &path.ray, aim, li, mu, t_hit);
                let keep = (w / SHARE_KEEP).min(1.0);
                if !(self.walk.sampler.hashed() < keep) {
                    return None;
                }
                (w / keep, (light.sample_li_toward(p, aim, u_li)?, 1.0))
            }
            _ if leg.ray_nee && light.is_local() => return None,
            _ => (1.0, self.walk.sample_light(li, p, u_li, path.ray.time, &path.ctx)?),
        };
        Some((ls, sel_pdf, li as u32, share))
    }

    /// The ray passed every medium: it escapes (the sky), ends on an
    /// emitter, or scatters off a diffuse surface (next-event estimation,
    /// then the cosine-sampled next ray).
    fn surface_vertex(&mut self, path: &mut Path, leg: &Leg) -> ControlFlow<()> {
        let scene = self.walk.scene;
        let Some(h) = leg.hit else {
            if leg.path_alpha {
                // The flight's weight estimates the transmittance.
                path.acc.out.alpha = 1.0 - average(path.beta);
            }
            let mut per = [Rgb::ZERO; MAX_LIGHT_GROUPS];
            let le = end_emission(scene, &path.ray, None, path.prev.as_ref(), &mut per);
            path.acc.add_parts(path.beta, le, &per);
            return ControlFlow::Break(());
        };
        match scene.prims[h.prim as usize].material {
            Material::Emissive { .. } => {
                if !leg.end_smooth {
                    let mut per = [Rgb::ZERO; MAX_LIGHT_GROUPS];
                    let le = end_emission(scene, &path.ray, Some(&h), path.prev.as_ref(), &mut per);
                    path.acc.add_parts(path.beta, le, &per);
                }
                ControlFlow::Break(())
            }
            Material::Diffuse { albedo } => self.diffuse_vertex(path, &h, albedo),
        }
    }

    /// A diffuse surface vertex at `h` of albedo `albedo`.
    fn diffuse_vertex(&mut self, path: &mut Path, h: &Hit, albedo: Rgb) -> ControlFlow<()> {
        let scene = self.walk.scene;
        let s = &scene.settings;
        if path.surface_bounces >= s.max_surface_bounces {
            return ControlFlow::Break(());
        }
        path.surface_bounces += 1;
        path.acc.scattered(FirstEvent::Surface);
        self.walk.sampler.start_event(path.acc.vertex);
        let wo = -path.ray.d;
        let n = if h.n.dot(wo) >= 0.0 { h.n } else { -h.n };
        self.surface_light(path, h, n, albedo);
        let sampler = &mut *self.walk.sampler;
        sampler.at_event(EV_PHASE);
        let local = sample_cosine_hemisphere(sampler.get2());
        let w = from_local(n, local).normalize();
        let cos = n.dot(w);
        if !(cos > 0.0) {
            return ControlFlow::Break(());
        }
        // f cos / pdf = (albedo / pi) cos / (cos / pi) = albedo.
        path.beta *= albedo;
        path.prev = Some(Prev { p: h.p, pdf: cos * INV_PI, light_only: false, ray_nee: false });
        path.ray = Ray::new(offset_origin(h.p, n, w), w, path.ray.time);
        path.ctx = path.ctx.continued(ray_context::diffuse_kind(), path.ray.o);
        ControlFlow::Continue(())
    }

    /// Next-event estimation at diffuse surface vertex `h` (normal `n`
    /// facing the incoming ray), over all lights by power. The light is
    /// picked (its numbers drawn) whether or not the strategy uses it.
    fn surface_light(&mut self, path: &mut Path, h: &Hit, n: Vec3, albedo: Rgb) {
        let scene = self.walk.scene;
        let s = &scene.settings;
        let nee = s.strategy != Strategy::BsdfOnly;
        let time = path.ray.time;
        let picked = self.walk.pick_light(&scene.select_all, h.p, time, &path.ctx).filter(|_| nee);
        let Some((ls, pb_scale, sel_pdf, li)) = picked else {
            return;
        };
        let cos = n.dot(ls.wi);
        if !(cos > 0.0 && ls.li.max_element() > 0.0) {
            return;
        }
        let shadow =
            ShadowRay { ray: Ray::new(offset_origin(h.p, n, ls.wi), ls.wi, time), dist: ls.dist, light: li };
        let tr = self.walk.shadow_transmittance(&shadow, &path.ctx);
        if tr.max_element() > 0.0 {
            let light_pdf = ls.pdf * sel_pdf;
            let pdf_bsdf = cos * INV_PI * pb_scale;
            let w = nee_weight(s.strategy, ls.is_delta, light_pdf, pdf_bsdf);
            let attr = self.walk.light_attr(li as usize);
            path.acc.add(path.beta * albedo * INV_PI * cos * ls.li * tr * (w / light_pdf), &attr);
        }
    }

    /// Counts the next ray, then Russian roulette on the throughput, after
    /// a few events, only where the throughput has fallen (pbrt-v4): a
    /// floor on the kill probability (once 5%) amplifies the survivors of
    /// a path that loses nothing by 1/0.95 per event, so in a white
    /// furnace of optical radius 10 (some 100 events per path) the weights
    /// grew to 100x and the estimate's standard error varied 5x between
    /// seeds. Paths that keep their throughput end at the bounce limits or
    /// by escaping.
    fn roulette(&mut self, path: &mut Path) -> ControlFlow<()> {
        self.walk.ctr.indirect_rays += 1;
        if path.acc.vertex >= self.walk.scene.settings.rr_depth {
            let q = 1.0 - path.beta.max_element();
            if q > 0.0 {
                self.walk.sampler.at_event(EV_RR);
                if self.walk.sampler.get1() < q {
                    return ControlFlow::Break(());
                }
                path.beta /= 1.0 - q;
            }
        }
        if path.beta.max_element() <= 0.0 {
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}
