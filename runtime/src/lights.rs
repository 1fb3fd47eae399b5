//! Light sources (pbrt-v4's closed set as one enum).
//!
//! Units (all linear RGB):
//! - point, spot: radiant intensity `I` (W/sr-like); radiance contribution
//!   at distance `r` is `I / r^2` (spot times its cone falloff).
//! - spot: `cone_angle` is the half-angle of the outer edge (degrees),
//!   `falloff` the width of the soft edge inside it (degrees); the profile is
//!   a smoothstep in `cos` between the outer and inner cosines (pbrt-v4).
//! - distant: irradiance `E` on a plane normal to the beam. With an angular
//!   diameter `2 alpha > 0` it is a uniform disk of directions of radiance
//!   `L = E / (pi sin^2 alpha)` (so that `E = integral L cos`), visible to
//!   escaping rays; with 0 it is a delta light.
//! - area (quad, disk, sphere): emitted radiance `L` (W / (m^2 sr)).
//!   Quads and disks emit on the side of their normal (quad normal
//!   `edge1 x edge2`) unless `two_sided`; spheres emit outward.
//! - sky: see [`crate::sky`].
//!
//! Sampling: quads and disks by area, converted to solid angle
//! (`pdf = d^2 / (A |cos theta_l|)`); spheres by the cone of directions they
//! subtend (uniform area when the point is inside); distant disks uniformly
//! in their cone; sky by its luminance distribution.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use crate::math::{
    PI, Rgb, coordinate_system, from_local, one_minus_cos, one_minus_cos_from_sin2, sample_concentric_disk,
    sample_uniform_cone, smoothstep, uniform_cone_pdf,
};
use crate::media_light::MediaLight;
use crate::sky::Sky;
use std::sync::Arc;

#[derive(Clone, Debug)]
pub enum Light {
    Point {
        position: Vec3,
        intensity: Rgb,
    },
    Spot {
        position: Vec3,
        direction: Vec3,
        intensity: Rgb,
        cos_outer: f32,
        cos_inner: f32,
    },
    /// `to_light` is the unit vector towards the light; `cos_max = 1` for a
    /// delta light; `radiance` is `E / (pi sin^2 alpha)` otherwise; `omc`
    /// is `1 - cos_max` computed without cancellation (0 for a delta light).
    Distant {
        to_light: Vec3,
        irradiance: Rgb,
        cos_max: f32,
        omc: f32,
        radiance: Rgb,
    },
    Quad {
        corner: Vec3,
        edge1: Vec3,
        edge2: Vec3,
        radiance: Rgb,
        two_sided: bool,
    },
    Disk {
        center: Vec3,
        normal: Vec3,
        radius: f32,
        radiance: Rgb,
        two_sided: bool,
    },
    Sphere {
        center: Vec3,
        radius: f32,
        radiance: Rgb,
    },
    Sky(Sky),
    /// The emission of the scene's media ([`crate::media_light`]). Its
    /// samples need the media's shaders, so the integrator draws them;
    /// the methods here that would evaluate emission answer "none".
    Media(Arc<MediaLight>),
}

/// A light sample as seen from a reference point.
#[derive(Copy, Clone, Debug)]
pub struct LightSample {
    /// Unit direction from the reference point towards the light.
    pub wi: Vec3,
    /// Distance to the sampled point (infinite for distant lights and sky).
    pub dist: f32,
    /// Incident radiance (or `I / r^2`, `E` for delta lights).
    pub li: Rgb,
    /// Solid-angle pdf (1 for delta lights).
    pub pdf: f32,
    pub is_delta: bool,
}

impl Light {
    /// Builds a distant light from irradiance and angular diameter (radians).
    pub fn distant(to_light: Vec3, irradiance: Rgb, angular_diameter: f32) -> Light {
        let alpha = 0.5 * angular_diameter;
        if alpha <= 0.0 {
            return Light::Distant { to_light, irradiance, cos_max: 1.0, omc: 0.0, radiance: Rgb::ZERO };
        }
        let s = alpha.sin();
        Light::Distant {
            to_light,
            irradiance,
            cos_max: alpha.cos(),
            omc: one_minus_cos(alpha),
            radiance: irradiance / (PI * s * s),
        }
    }

    pub fn is_delta(&self) -> bool {
        match self {
            Light::Point { .. } | Light::Spot { .. } => true,
            Light::Distant { omc, .. } => *omc <= 0.0,
            _ => false,
        }
    }

    /// Samples incident light at `p`.
    pub fn sample_li(&self, p: Vec3, u: [f32; 2]) -> Option<LightSample> {
        let ls = match *self {
            Light::Point { position, intensity } => {
                let v = position - p;
                let d2 = v.length_squared();
                let dist = d2.sqrt();
                LightSample { wi: v / dist, dist, li: intensity / d2, pdf: 1.0, is_delta: true }
            }
            Light::Spot { position, direction, intensity, cos_outer, cos_inner } => {
                let v = position - p;
                let d2 = v.length_squared();
                let dist = d2.sqrt();
                let wi = v / dist;
                let f = smoothstep(cos_outer, cos_inner, direction.dot(-wi));
                LightSample { wi, dist, li: intensity * f / d2, pdf: 1.0, is_delta: true }
            }
            Light::Distant { to_light, irradiance, omc, radiance, .. } => {
                if omc <= 0.0 {
                    LightSample {
                        wi: to_light,
                        dist: f32::INFINITY,
                        li: irradiance,
                        pdf: 1.0,
                        is_delta: true,
                    }
                } else {
                    let w = from_local(to_light, sample_uniform_cone(u, omc)).normalize();
                    LightSample {
                        wi: w,
                        dist: f32::INFINITY,
                        li: radiance,
                        pdf: uniform_cone_pdf(omc),
                        is_delta: false,
                    }
                }
            }
            Light::Quad { corner, edge1, edge2, radiance, two_sided } => {
                let q = corner + edge1 * u[0] + edge2 * u[1];
                let n = edge1.cross(edge2);
                let area = n.length();
                self.area_sample(p, q, n / area, area, radiance, two_sided)?
            }
            Light::Disk { center, normal, radius, radiance, two_sided } => {
                let (x, y) = sample_concentric_disk(u);
                let (t, b) = coordinate_system(normal);
                let q = center + (t * x + b * y) * radius;
                self.area_sample(p, q, normal, PI * radius * radius, radiance, two_sided)?
            }
            Light::Sphere { center, radius, radiance } => {
                let v = center - p;
                let d2 = v.length_squared();
                if d2 <= radius * radius * (1.0 + 1e-4) {
                    // Inside (or on) the sphere: uniform area sampling.
                    let n = crate::math::sample_uniform_sphere(u);
                    let q = center + n * radius;
                    let w = q - p;
                    let dist = w.length();
                    let wi = w / dist;
                    let cos_l = n.dot(-wi).abs();
                    let area = 4.0 * PI * radius * radius;
                    // Emits outward only: seen from inside it is black.
                    return Some(LightSample {
                        wi,
                        dist,
                        li: Rgb::ZERO,
                        pdf: dist * dist / (area * cos_l),
                        is_delta: false,
                    })
                    .filter(|s| s.pdf.is_finite() && s.pdf > 0.0);
                }
                let d = d2.sqrt();
                let omc = one_minus_cos_from_sin2(radius * radius / d2);
                let wc = v / d;
                let wi = from_local(wc, sample_uniform_cone(u, omc)).normalize();
                // Distance to the sphere along wi; the tangent distance when
                // rounding makes the ray graze past it.
                let b = wi.dot(v);
                let disc = radius * radius - (v - wi * b).length_squared();
                let dist = if disc > 0.0 { b - disc.sqrt() } else { b };
                LightSample { wi, dist, li: radiance, pdf: uniform_cone_pdf(omc), is_delta: false }
            }
            Light::Sky(ref sky) => {
                let (wi, pdf) = sky.sample(u)?;
                LightSample { wi, dist: f32::INFINITY, li: sky.le(wi), pdf, is_delta: false }
            }
            // Drawn by the integrator (`sample_media_light`).
            Light::Media(_) => return None,
        };
        if ls.pdf.is_finite() && ls.pdf > 0.0 && ls.dist > 0.0 { Some(ls) } else { None }
    }

    fn area_sample(
        &self,
        p: Vec3,
        q: Vec3,
        n: Vec3,
        area: f32,
        radiance: Rgb,
        two_sided: bool,
    ) -> Option<LightSample> {
        let w = q - p;
        let d2 = w.length_squared();
        let dist = d2.sqrt();
        let wi = w / dist;
        let cos_l = n.dot(-wi);
        let emits = cos_l > 0.0 || (two_sided && cos_l < 0.0);
        let pdf = d2 / (area * cos_l.abs());
        if !pdf.is_finite() {
            return None;
        }
        Some(LightSample { wi, dist, li: if emits { radiance } else { Rgb::ZERO }, pdf, is_delta: false })
    }

    /// Solid-angle pdf that [`Self::sample_li`] from `p` produces direction
    /// `wi` hitting the light's surface at `q` with geometric normal `n`
    /// (area lights), or escaping (distant, sky: `q`, `n` unused).
    pub fn pdf_li(&self, p: Vec3, wi: Vec3, q: Vec3, n: Vec3) -> f32 {
        match *self {
            Light::Point { .. } | Light::Spot { .. } => 0.0,
            Light::Distant { to_light, omc, .. } => {
                if in_cone(wi, to_light, omc) {
                    uniform_cone_pdf(omc)
                } else {
                    0.0
                }
            }
            Light::Quad { edge1, edge2, .. } => {
                let area = edge1.cross(edge2).length();
                area_pdf(p, q, n, area)
            }
            Light::Disk { radius, .. } => area_pdf(p, q, n, PI * radius * radius),
            Light::Sphere { center, radius, .. } => {
                let d2 = (center - p).length_squared();
                if d2 <= radius * radius * (1.0 + 1e-4) {
                    area_pdf(p, q, n, 4.0 * PI * radius * radius)
                } else {
                    uniform_cone_pdf(one_minus_cos_from_sin2(radius * radius / d2))
                }
            }
            Light::Sky(ref sky) => sky.pdf(wi),
            Light::Media(_) => 0.0,
        }
    }

    /// Radiance leaving an area light's surface with normal `n` towards `w`
    /// (the direction from the surface to the viewer).
    pub fn l_surface(&self, n: Vec3, w: Vec3) -> Rgb {
        match *self {
            Light::Quad { radiance, two_sided, .. } | Light::Disk { radiance, two_sided, .. } => {
                let c = n.dot(w);
                if c > 0.0 || (two_sided && c < 0.0) { radiance } else { Rgb::ZERO }
            }
            Light::Sphere { radiance, .. } => {
                if n.dot(w) > 0.0 {
                    radiance
                } else {
                    Rgb::ZERO
                }
            }
            _ => Rgb::ZERO,
        }
    }

    /// Radiance seen along an escaping ray with direction `d` (distant disks
    /// and sky; zero for the others).
    pub fn le_escaped(&self, d: Vec3) -> Rgb {
        match self {
            Light::Distant { to_light, omc, radiance, .. } => {
                if in_cone(d, *to_light, *omc) {
                    *radiance
                } else {
                    Rgb::ZERO
                }
            }
            Light::Sky(sky) => sky.le(d),
            _ => Rgb::ZERO,
        }
    }

    /// Whether the light is at a finite place (point, spot, quad, disk,
    /// sphere): the lights equiangular sampling aims at.
    pub fn is_local(&self) -> bool {
        matches!(
            self,
            Light::Point { .. }
                | Light::Spot { .. }
                | Light::Quad { .. }
                | Light::Disk { .. }
                | Light::Sphere { .. }
        )
    }

    /// The point equiangular sampling aims at (docs/architecture.md,
    /// "Equiangular sampling"): the
    /// position of a point or spot light, a uniformly sampled point of a
    /// quad or disk (which [`Self::sample_li_toward`] then uses as the
    /// light sample, so the distance pdf follows that point's 1/r^2), the
    /// centre of a sphere. `None` for distant lights and the sky.
    pub fn aim_point(&self, u: [f32; 2]) -> Option<Vec3> {
        match *self {
            Light::Point { position, .. } | Light::Spot { position, .. } => Some(position),
            Light::Quad { corner, edge1, edge2, .. } => Some(corner + edge1 * u[0] + edge2 * u[1]),
            Light::Disk { center, normal, radius, .. } => {
                let (x, y) = sample_concentric_disk(u);
                let (t, b) = coordinate_system(normal);
                Some(center + (t * x + b * y) * radius)
            }
            Light::Sphere { center, .. } => Some(center),
            Light::Distant { .. } | Light::Sky(_) | Light::Media(_) => None,
        }
    }

    /// A light sample at `p` consistent with [`Self::pdf_li`]: for quads
    /// and disks the point `aim` from [`Self::aim_point`] (area sampling,
    /// exactly the distribution of [`Self::sample_li`]); for the others
    /// [`Self::sample_li`] with `u` (a sphere's cone sampling does not
    /// depend on the aim point).
    pub fn sample_li_toward(&self, p: Vec3, aim: Vec3, u: [f32; 2]) -> Option<LightSample> {
        let ls = match *self {
            Light::Quad { edge1, edge2, radiance, two_sided, .. } => {
                let n = edge1.cross(edge2);
                let area = n.length();
                self.area_sample(p, aim, n / area, area, radiance, two_sided)?
            }
            Light::Disk { normal, radius, radiance, two_sided, .. } => {
                self.area_sample(p, aim, normal, PI * radius * radius, radiance, two_sided)?
            }
            _ => return self.sample_li(p, u),
        };
        if ls.pdf.is_finite() && ls.pdf > 0.0 && ls.dist > 0.0 { Some(ls) } else { None }
    }

    /// Whether escaping rays can see this light.
    pub fn is_infinite(&self) -> bool {
        matches!(self, Light::Sky(_)) || matches!(self, Light::Distant { omc, .. } if *omc > 0.0)
    }

    /// The light's type name as in scene files.
    pub fn name(&self) -> &'static str {
        match self {
            Light::Point { .. } => "point",
            Light::Spot { .. } => "spot",
            Light::Distant { .. } => "distant",
            Light::Quad { .. } => "quad",
            Light::Disk { .. } => "disk",
            Light::Sphere { .. } => "sphere",
            Light::Sky(_) => "sky",
            Light::Media(_) => "media",
        }
    }
}

/// Whether unit `d` lies within the cone around unit `axis` with
/// `omc = 1 - cos(half-angle)` (> 0). Compares sines, which keep their
/// precision for small cones where cosines round to 1.
fn in_cone(d: Vec3, axis: Vec3, omc: f32) -> bool {
    omc > 0.0 && d.dot(axis) > 0.0 && d.cross(axis).length_squared() <= omc * (2.0 - omc)
}

fn area_pdf(p: Vec3, q: Vec3, n: Vec3, area: f32) -> f32 {
    let w = q - p;
    let d2 = w.length_squared();
    let cos_l = n.dot(w).abs() / d2.sqrt();
    if cos_l > 0.0 { d2 / (area * cos_l) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A distant disk delivers irradiance E on a plane normal to its beam:
    /// the Monte Carlo estimate of integral L cos / pdf is exact per sample
    /// up to the cos variation, so 4096 samples give < 0.1% error.
    #[test]
    fn distant_disk_irradiance() {
        let l = Light::distant(Vec3::Y, Rgb::splat(10.0), 0.53f32.to_radians());
        let n = 4096;
        let mut e = 0.0;
        for i in 0..n {
            let u = [(i as f32 + 0.5) / n as f32, ((i * 97) % n) as f32 / n as f32];
            let s = l.sample_li(Vec3::ZERO, u).unwrap();
            e += s.li.x * s.wi.dot(Vec3::Y) / s.pdf;
        }
        e /= n as f32;
        assert!((e - 10.0).abs() < 0.01, "{e}");
    }
}
