//! The ray estimator of local lights (module docs of [`super::equiangular`]):
//! single scattering of one point, spot or area light, chosen by power,
//! along the path's ray, by equiangular sampling on a tracked flight's
//! extent ([`Walker::ray_direct_tracked`]) or by one-sample MIS with the
//! march table's distance sampling ([`Walker::ray_direct_marched`]).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use super::equiangular::{self, Equiangular};
use super::light_sampling::ShadowRay;
use super::march::MarchTable;
use super::mis::nee_weight;
use super::ms;
use super::path::{MsRole, Path, Walker};
use super::tracking::FlightTrace;
use crate::build::Scene;
use crate::geometry::Ray;
use crate::math::{Rgb, power_heuristic};
use crate::media::{MediumCoefficients, coefficients_dir};
use crate::sampler::Sampler;

/// The ray estimator's numbers under tracking, drawn before the flight.
#[derive(Copy, Clone)]
pub(crate) struct RayDraws {
    u_light: f32,
    pub(crate) u_aim: [f32; 2],
    u_t: f32,
    u_li: [f32; 2],
}

impl RayDraws {
    pub(crate) fn new(sampler: &mut Sampler) -> RayDraws {
        let u_light = sampler.get1();
        let u_aim = sampler.get2();
        let u_t = sampler.get1();
        RayDraws { u_light, u_aim, u_t, u_li: sampler.get2() }
    }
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
pub(crate) fn eq_share(scene: &Scene, ray: &Ray, aim: Vec3, li: usize, mu: f32, t: f32) -> f32 {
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
pub(crate) const SHARE_KEEP: f32 = 0.25;

/// The ray estimator's light: its index, selection pdf, aim point and
/// the numbers of its light sample.
struct LocalSample {
    li: usize,
    sel_pdf: f32,
    aim: Vec3,
    u_li: [f32; 2],
}

/// A point of the path's ray where the ray estimator scatters light: the
/// point, its coefficients, and its weight (the throughput times the
/// camera transmittance over the distance pdf).
struct RayPoint {
    p: Vec3,
    c: MediumCoefficients,
    w: Rgb,
}

impl Walker<'_> {
    /// Single scattering of one local light, chosen by power, along the
    /// path's tracked ray whose free flight left `trace` (module docs of
    /// [`equiangular`]): one equiangular sample on the flight's extent up
    /// to its collision, weighted by the flight's throughput there, added
    /// into the path's sample. `beta`: the throughput before the flight.
    pub(crate) fn ray_direct_tracked(
        &mut self,
        path: &mut Path,
        beta: Rgb,
        trace: &FlightTrace,
        role: MsRole,
        d: RayDraws,
    ) {
        let scene = self.scene;
        let ray = &path.ray;
        let (ta, tb) = (trace.start, trace.end);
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
        let w = eq_share(scene, ray, aim, li, trace.majorant_at(t), t);
        let keep = (w / SHARE_KEEP).min(1.0);
        if !(self.sampler.hashed() < keep) {
            return;
        }
        let beta_t = trace.beta_at(beta, t);
        let p = ray.at(t);
        self.ctr.medium_evals += 1;
        let c = coefficients_dir(&scene.media, p, ray.d, ray.time, &path.ctx);
        let light = LocalSample { li, sel_pdf, aim, u_li: d.u_li };
        let at = RayPoint { p, c, w: beta_t * (w / (keep * pdf_t)) };
        self.scatter_local(path, &at, light, role);
    }

    /// Single scattering of one local light, chosen by power, along the
    /// path's ray under decoupled marching, `table` its march (module docs
    /// of [`equiangular`]): equiangular and the table's distance sampling
    /// by one-sample MIS, the camera transmittance from the table. Added
    /// into the path's sample with its throughput.
    pub(crate) fn ray_direct_marched(&mut self, path: &mut Path, table: &MarchTable, role: MsRole) {
        let scene = self.scene;
        let sampler = &mut *self.sampler;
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
        let Some((ta, tb)) = table.extent() else {
            return;
        };
        let ray = &path.ray;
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
        let at = RayPoint { p: ray.at(t), c, w: path.beta * tr_cam / pdf_t };
        self.scatter_local(path, &at, light, role);
    }

    /// Light from `light` scattered toward the path ray's origin at `at`,
    /// added into the path's sample with `at`'s weight.
    fn scatter_local(&mut self, path: &mut Path, at: &RayPoint, light: LocalSample, role: MsRole) {
        let scene = self.scene;
        let s = &scene.settings;
        let (p, c, w) = (at.p, &at.c, at.w);
        let ray = &path.ray;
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
        let shadow = ShadowRay { ray: Ray::new(p, ls.wi, ray.time), dist: ls.dist, light: li as u32 };
        if let Some(oct) = if role == MsRole::Octaves { ms::octaves_for(scene, &c.ms) } else { None } {
            let k = self.ms_shadow(&shadow, &path.ctx, &oct, c, ray.d);
            path.acc.add_medium(w * sigma_s * k * ls.li / light_pdf, scene.light_groups.light(li));
            return;
        }
        let (f, pdf_phase) = c.phase_eval(ray.d, ls.wi);
        if !(f.max_element() > 0.0) {
            return;
        }
        let tr = self.shadow_transmittance(&shadow, &path.ctx);
        if !(tr.max_element() > 0.0) {
            return;
        }
        let mis = if role != MsRole::None {
            1.0
        } else {
            nee_weight(s.strategy, ls.is_delta, light_pdf, pdf_phase)
        };
        path.acc.add_medium(w * sigma_s * f * ls.li * tr * (mis / light_pdf), scene.light_groups.light(li));
    }
}
