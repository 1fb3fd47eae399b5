//! Participating media: the closed set of medium kinds (homogeneous here,
//! shaded volumes in [`volume`]), their majorant segments and coefficients
//! (phase functions are in [`crate::phase`]).
//!
//! The seam to volume transport (pbrt-v4 style): a medium only knows how to
//! produce, for a ray and `[tmin, tmax]`, a sequence of
//! [`MajorantSegment`]s, and coefficients ([`MediumCoefficients`]) at a
//! point; the integrator only knows how to consume segments (delta tracking
//! for distances, residual ratio tracking for transmittance). Heterogeneous,
//! shaded and voxel media become new [`Medium`] variants with the same two
//! methods.
//!
//! Segment invariants: segments of one medium are disjoint and ascending in
//! `t`; on `[t0, t1]`, `sigma_maj >= max_c sigma_t,c(x)` (a scalar bound over
//! all channels, so one free-flight distance serves every channel), and
//! `residual_maj >= |sigma_t,c(x) - sigma_ctrl,c|` for every channel, where
//! `sigma_ctrl` is a control extinction whose transmittance is computed in
//! closed form. A homogeneous medium has `sigma_ctrl = sigma_t` and
//! `residual_maj = 0`, so its transmittance is exact and free.
//!
//! Media are bounded regions (a box or a sphere) with index-matched,
//! invisible boundaries; overlapping media add their coefficients.
//!
//! Units: coefficients in 1/scene unit; `emission` is emitted radiance per
//! unit length (the weight of OSL's `emission()` in a volume, as in Cycles).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod volume;

use std::ops::ControlFlow;

use glam::Vec3;

use crate::geometry::{Aabb, Ray};
use crate::math::{Rgb, average};
use volume::ray::RayContext;

/// Most phase lobes a point can carry (overlapping media add lobes).
pub const MAX_LOBES: usize = 4;

pub use crate::phase::{Phase, hg_eval, hg_sample};

/// One scattering lobe: scattering coefficient and phase function
/// ([`crate::phase`]).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Lobe {
    pub sigma_s: Rgb,
    pub phase: Phase,
}

impl Lobe {
    /// An HG lobe.
    pub fn hg(sigma_s: Rgb, g: f32) -> Lobe {
        Lobe { sigma_s, phase: Phase::Hg { g } }
    }
}

/// The multiple-scattering approximation's controls (Wrenninge, Kulla,
/// Lundqvist 2013; docs/architecture.md, "The multiple-scattering
/// approximation"): octave `i` of `octaves` scales the shadow ray's
/// extinction by `attenuation^i` and the anisotropy by `eccentricity^i`,
/// and contributes `contribution^i`. `octaves == 1` is single scattering.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MsParams {
    pub octaves: u32,
    pub attenuation: f32,
    pub contribution: f32,
    pub eccentricity: f32,
}

impl Default for MsParams {
    /// The seed's defaults: N = 8, a = b = c = 1/2.
    fn default() -> Self {
        MsParams { octaves: 8, attenuation: 0.5, contribution: 0.5, eccentricity: 0.5 }
    }
}

/// Coefficients at a point.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct MediumCoefficients {
    pub sigma_a: Rgb,
    /// Emitted radiance per unit length.
    pub emission: Rgb,
    pub lobes: [Lobe; MAX_LOBES],
    pub lobe_count: usize,
    /// The multiple-scattering controls of the medium that scatters most
    /// here (by mean sigma_s, when media overlap).
    pub ms: MsParams,
}

impl MediumCoefficients {
    pub fn sigma_s(&self) -> Rgb {
        self.lobes[..self.lobe_count].iter().fold(Rgb::ZERO, |a, l| a + l.sigma_s)
    }

    pub fn sigma_t(&self) -> Rgb {
        self.sigma_a + self.sigma_s()
    }

    /// Adds another medium's coefficients (overlap). Lobes with the same
    /// phase function merge. Lobes beyond [`MAX_LOBES`] merge into the
    /// last one: two HG lobes into the sigma_s-weighted mean g, others into
    /// the heavier lobe's phase function (documented approximation, as
    /// `nimbus_lang::closure`'s; never reached by fewer than 5 overlaps).
    pub fn add(&mut self, o: &MediumCoefficients) {
        if average(o.sigma_s()) > average(self.sigma_s()) {
            self.ms = o.ms;
        }
        self.sigma_a += o.sigma_a;
        self.emission += o.emission;
        for l in &o.lobes[..o.lobe_count] {
            if let Some(m) = self.lobes[..self.lobe_count].iter_mut().find(|m| m.phase == l.phase) {
                m.sigma_s += l.sigma_s;
            } else if self.lobe_count < MAX_LOBES {
                self.lobes[self.lobe_count] = *l;
                self.lobe_count += 1;
            } else {
                let m = &mut self.lobes[MAX_LOBES - 1];
                let (wa, wb) = (average(m.sigma_s), average(l.sigma_s));
                match (m.phase, l.phase) {
                    (Phase::Hg { g: ga }, Phase::Hg { g: gb }) if wa + wb > 0.0 => {
                        m.phase = Phase::Hg { g: (wa * ga + wb * gb) / (wa + wb) };
                    }
                    _ if wb > wa => m.phase = l.phase,
                    _ => {}
                }
                m.sigma_s += l.sigma_s;
            }
        }
    }

    /// The phase function of the mixture, per channel:
    /// `f_c(w) = sum_k sigma_s,k,c p_k(w) / sigma_s,c`, and the pdf of
    /// [`Self::sample_phase`] at `w`. `d` is the incoming propagation
    /// direction.
    pub fn phase_eval(&self, d: Vec3, w: Vec3) -> (Rgb, f32) {
        let cos = d.dot(w);
        let s = self.sigma_s();
        let sa = average(s);
        let (mut f, mut pdf) = (Rgb::ZERO, 0.0);
        for l in &self.lobes[..self.lobe_count] {
            let p = l.phase.eval_dirs(d, w, cos);
            f += l.sigma_s * p;
            if sa > 0.0 {
                pdf += average(l.sigma_s) / sa * p;
            }
        }
        let f = Rgb::new(
            if s.x > 0.0 { f.x / s.x } else { 0.0 },
            if s.y > 0.0 { f.y / s.y } else { 0.0 },
            if s.z > 0.0 { f.z / s.z } else { 0.0 },
        );
        (f, pdf)
    }

    /// Picks a lobe with probability proportional to its mean sigma_s, then
    /// samples it; returns `(direction, f, pdf)` as [`Self::phase_eval`].
    pub fn sample_phase(&self, d: Vec3, u_lobe: f32, u: [f32; 2]) -> Option<(Vec3, Rgb, f32)> {
        let total = average(self.sigma_s());
        if !(total > 0.0) || self.lobe_count == 0 {
            return None;
        }
        let mut acc = 0.0;
        let mut k = self.lobe_count - 1;
        for (i, l) in self.lobes[..self.lobe_count].iter().enumerate() {
            acc += average(l.sigma_s) / total;
            if u_lobe < acc {
                k = i;
                break;
            }
        }
        let w = self.lobes[k].phase.sample_dir(d, u);
        let (f, pdf) = self.phase_eval(d, w);
        if pdf > 0.0 { Some((w, f, pdf)) } else { None }
    }
}

/// A span of a ray with bounds on the extinction (see the module docs).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MajorantSegment {
    pub t0: f32,
    pub t1: f32,
    /// Scalar majorant of sigma_t over all channels.
    pub sigma_maj: f32,
    /// Control extinction, integrated in closed form by transmittance
    /// estimators.
    pub sigma_ctrl: Rgb,
    /// Bound on `|sigma_t,c - sigma_ctrl,c|`.
    pub residual_maj: f32,
}

/// Where a bounded medium lives.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum MediumRegion {
    Box(Aabb),
    Sphere { center: Vec3, radius: f32 },
}

impl MediumRegion {
    pub fn contains(&self, p: Vec3) -> bool {
        match *self {
            MediumRegion::Box(b) => b.contains(p),
            MediumRegion::Sphere { center, radius } => (p - center).length_squared() <= radius * radius,
        }
    }

    /// The interval of `ray` inside the region, clipped to `[tmin, tmax]`.
    pub fn clip(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        match *self {
            MediumRegion::Box(b) => b.intersect(ray.o, ray.d.recip(), tmin, tmax),
            MediumRegion::Sphere { center, radius } => {
                let f = ray.o - center;
                let b = -f.dot(ray.d);
                let l = f + b * ray.d;
                let disc = radius * radius - l.length_squared();
                if disc < 0.0 {
                    return None;
                }
                let h = disc.sqrt();
                let (t0, t1) = ((b - h).max(tmin), (b + h).min(tmax));
                if t0 < t1 { Some((t0, t1)) } else { None }
            }
        }
    }
}

/// A medium of constant coefficients inside a region.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HomogeneousMedium {
    pub region: MediumRegion,
    pub sigma_a: Rgb,
    pub sigma_s: Rgb,
    pub g: f32,
    pub emission: Rgb,
    pub ms: MsParams,
}

/// The closed set of medium kinds.
#[derive(Clone, Debug, PartialEq)]
pub enum Medium {
    Homogeneous(HomogeneousMedium),
    /// A shaded heterogeneous volume ([`crate::media::volume`]); shared, since
    /// it owns compiled code and fields.
    Shaded(std::sync::Arc<crate::media::volume::ShadedVolume>),
}

impl Medium {
    /// The box the medium lives in: its region's, or a shaded volume's.
    pub fn bounds(&self) -> Aabb {
        match self {
            Medium::Homogeneous(h) => match h.region {
                MediumRegion::Box(b) => b,
                MediumRegion::Sphere { center, radius } => {
                    Aabb::new(center - Vec3::splat(radius), center + Vec3::splat(radius))
                }
            },
            Medium::Shaded(v) => v.bounds(),
        }
    }

    /// Appends this medium's segments of `ray` within `[tmin, tmax]`.
    pub fn segments(&self, ray: &Ray, tmin: f32, tmax: f32, out: &mut Vec<MajorantSegment>) {
        match self {
            Medium::Homogeneous(m) => {
                if let Some((t0, t1)) = m.region.clip(ray, tmin, tmax) {
                    let sigma_t = m.sigma_a + m.sigma_s;
                    out.push(MajorantSegment {
                        t0,
                        t1,
                        sigma_maj: sigma_t.max_element(),
                        sigma_ctrl: sigma_t,
                        residual_maj: 0.0,
                    });
                }
            }
            Medium::Shaded(v) => v.segments(ray, tmin, tmax, out),
        }
    }

    /// Adds this medium's coefficients at `p` (time `time`) into `acc`.
    /// Shaded volumes see `I` = (0, 0, -1); use
    /// [`Self::add_coefficients_dir`] to give them the ray direction.
    pub fn add_coefficients(&self, p: Vec3, time: f32, acc: &mut MediumCoefficients) {
        self.add_coefficients_dir(p, Vec3::NEG_Z, time, &RayContext::NONE, acc)
    }

    /// Adds this medium's coefficients at `p`, seen along unit direction
    /// `dir` (a shader's `I`) at time `time` by the calling ray `ray`, into
    /// `acc`.
    pub fn add_coefficients_dir(
        &self,
        p: Vec3,
        dir: Vec3,
        time: f32,
        ray: &RayContext,
        acc: &mut MediumCoefficients,
    ) {
        if let Some(c) = self.coefficients_dir(p, dir, time, ray) {
            acc.add(&c);
        }
    }

    /// This medium's coefficients at `p`, seen along unit direction `dir`
    /// at time `time` by the calling ray `ray` (its type and differentials,
    /// [`volume::ray`]); `None` outside it.
    #[inline]
    pub fn coefficients_dir(
        &self,
        p: Vec3,
        dir: Vec3,
        time: f32,
        ray: &RayContext,
    ) -> Option<MediumCoefficients> {
        match self {
            Medium::Shaded(v) => v.coefficients(p, dir, time, ray),
            Medium::Homogeneous(m) => m.region.contains(p).then(|| {
                let mut c = MediumCoefficients {
                    sigma_a: m.sigma_a,
                    emission: m.emission,
                    ms: m.ms,
                    ..Default::default()
                };
                c.lobes[0] = Lobe::hg(m.sigma_s, m.g);
                c.lobe_count = 1;
                c
            }),
        }
    }

    /// The extinction at `p` (zero outside), equal to the `sigma_t()` of
    /// [`Self::coefficients_dir`] without building the coefficients.
    #[inline]
    pub fn sigma_t_dir(&self, p: Vec3, dir: Vec3, time: f32, ray: &RayContext) -> Rgb {
        match self {
            Medium::Shaded(v) => v.sigma_t(p, dir, time, ray),
            Medium::Homogeneous(m) if m.region.contains(p) => m.sigma_a + (Rgb::ZERO + m.sigma_s),
            Medium::Homogeneous(_) => Rgb::ZERO,
        }
    }
}

/// Calls `f` with the merged segments of `media` along `ray` within
/// `[tmin, tmax]` in order (those of [`merged_segments`]), until it
/// breaks. With one medium the segments are produced as `f` consumes
/// them, so an estimator that stops early (a free flight's real collision,
/// Russian roulette in a shadow ray) walks no further; with several they
/// are merged into `scratch` first.
pub fn for_each_segment(
    media: &[Medium],
    ray: &Ray,
    tmin: f32,
    tmax: f32,
    scratch: &mut Vec<MajorantSegment>,
    mut f: impl FnMut(&MajorantSegment) -> ControlFlow<()>,
) -> ControlFlow<()> {
    if let [m] = media {
        let mut flow = ControlFlow::Continue(());
        let mut g = |s: MajorantSegment| {
            if s.t1 > s.t0 {
                flow = f(&s);
            }
            flow
        };
        match m {
            Medium::Shaded(v) => v.walk_segments(ray, tmin, tmax, &mut g),
            Medium::Homogeneous(_) => {
                scratch.clear();
                m.segments(ray, tmin, tmax, scratch);
                for s in scratch.iter() {
                    if g(*s).is_break() {
                        break;
                    }
                }
            }
        }
        return flow;
    }
    merged_segments(media, ray, tmin, tmax, scratch);
    for s in scratch.iter() {
        f(s)?;
    }
    ControlFlow::Continue(())
}

/// Merges the segments of every medium along `ray` into disjoint ascending
/// segments whose bounds are the sums over the overlapping media.
pub fn merged_segments(media: &[Medium], ray: &Ray, tmin: f32, tmax: f32, out: &mut Vec<MajorantSegment>) {
    out.clear();
    if let [m] = media {
        // One medium (the common case): its segments are already disjoint
        // and ascending, so they need no merge and no scratch buffer (this
        // runs for every camera, indirect and shadow ray).
        m.segments(ray, tmin, tmax, out);
        out.retain(|s| s.t1 > s.t0);
        return;
    }
    if media.is_empty() {
        return;
    }
    let mut raw = Vec::new();
    for m in media {
        m.segments(ray, tmin, tmax, &mut raw);
    }
    raw.retain(|s| s.t1 > s.t0);
    if raw.len() <= 1 {
        out.extend(raw);
        return;
    }
    let mut cuts: Vec<f32> = raw.iter().flat_map(|s| [s.t0, s.t1]).collect();
    cuts.sort_by(f32::total_cmp);
    cuts.dedup();
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mid = 0.5 * (a + b);
        let mut seg =
            MajorantSegment { t0: a, t1: b, sigma_maj: 0.0, sigma_ctrl: Rgb::ZERO, residual_maj: 0.0 };
        let mut any = false;
        for s in raw.iter().filter(|s| s.t0 <= mid && mid < s.t1) {
            seg.sigma_maj += s.sigma_maj;
            seg.sigma_ctrl += s.sigma_ctrl;
            seg.residual_maj += s.residual_maj;
            any = true;
        }
        if any {
            out.push(seg);
        }
    }
}

/// Sum of the coefficients of every medium at `p` (shaded volumes see
/// `I` = (0, 0, -1); see [`coefficients_dir`]).
pub fn coefficients_at(media: &[Medium], p: Vec3, time: f32) -> MediumCoefficients {
    coefficients_dir(media, p, Vec3::NEG_Z, time, &RayContext::NONE)
}

/// Sum of the coefficients of every medium at `p` seen along unit
/// direction `dir` (the ray's direction: a shader's `I`) by the calling
/// ray `ray`.
#[inline]
pub fn coefficients_dir(
    media: &[Medium],
    p: Vec3,
    dir: Vec3,
    time: f32,
    ray: &RayContext,
) -> MediumCoefficients {
    if let [m] = media {
        // One medium (the common case): its coefficients as they are.
        return m.coefficients_dir(p, dir, time, ray).unwrap_or_default();
    }
    let mut c = MediumCoefficients::default();
    for m in media {
        m.add_coefficients_dir(p, dir, time, ray, &mut c);
    }
    c
}

/// Sum of the extinctions of every medium at `p` seen along unit direction
/// `dir`: what tentative collisions and transmittance need, without
/// building coefficients. With one medium it equals
/// `coefficients_dir(..).sigma_t()` bit for bit.
#[inline]
pub fn sigma_t_dir(media: &[Medium], p: Vec3, dir: Vec3, time: f32, ray: &RayContext) -> Rgb {
    if let [m] = media {
        return m.sigma_t_dir(p, dir, time, ray);
    }
    media.iter().fold(Rgb::ZERO, |a, m| a + m.sigma_t_dir(p, dir, time, ray))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// HG integrates to 1 over the sphere (midpoint rule in cos theta, 20000
    /// cells: error << 1e-3 even for g = 0.9).
    #[test]
    fn hg_integrates_to_one() {
        for g in [-0.7, 0.0, 0.3, 0.9] {
            let n = 20000;
            let s: f64 = (0..n)
                .map(|i| {
                    let c = -1.0 + (i as f64 + 0.5) * 2.0 / n as f64;
                    hg_eval(g, c as f32) as f64 * 2.0 * std::f64::consts::PI * 2.0 / n as f64
                })
                .sum();
            assert!((s - 1.0).abs() < 1e-3, "g={g}: {s}");
        }
    }

    #[test]
    fn hg_sample_pdf_equals_eval() {
        let d = Vec3::new(0.3, -0.5, 0.8).normalize();
        for g in [-0.9, -0.2, 0.0, 0.0005, 0.5, 0.95] {
            for i in 0..64 {
                let u = [(i as f32 + 0.5) / 64.0, ((i * 37) % 64) as f32 / 64.0];
                let (w, pdf) = hg_sample(g, d, u);
                assert!((w.length() - 1.0).abs() < 1e-5);
                assert_eq!(pdf, hg_eval(g, d.dot(w)));
            }
        }
    }

    /// Mean cosine of sampled HG directions is g (the defining moment); 4096
    /// stratified samples give an error well below 0.02.
    #[test]
    fn hg_sampling_has_mean_cosine_g() {
        let d = Vec3::Y;
        for g in [-0.6, 0.0, 0.5, 0.8] {
            let n = 4096;
            let mean: f32 = (0..n)
                .map(|i| {
                    let u =
                        [(i as f32 + 0.5) / n as f32, crate::math::mix64(i as u64) as f32 / u64::MAX as f32];
                    hg_sample(g, d, u).0.dot(d)
                })
                .sum::<f32>()
                / n as f32;
            assert!((mean - g).abs() < 0.02, "g={g}: {mean}");
        }
    }

    #[test]
    fn overlapping_segments_add() {
        let a = Medium::Homogeneous(HomogeneousMedium {
            region: MediumRegion::Box(Aabb::new(Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, 1.0, 1.0))),
            sigma_a: Rgb::splat(1.0),
            sigma_s: Rgb::splat(1.0),
            g: 0.0,
            emission: Rgb::ZERO,
            ms: Default::default(),
        });
        let b = Medium::Homogeneous(HomogeneousMedium {
            region: MediumRegion::Sphere { center: Vec3::new(0.0, 0.0, 1.0), radius: 1.0 },
            sigma_a: Rgb::splat(0.5),
            sigma_s: Rgb::ZERO,
            g: 0.0,
            emission: Rgb::ZERO,
            ms: Default::default(),
        });
        let ray = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z, 0.0);
        let mut out = Vec::new();
        merged_segments(&[a, b], &ray, 0.0, 100.0, &mut out);
        let got: Vec<(f32, f32, f32)> = out.iter().map(|s| (s.t0, s.t1, s.sigma_maj)).collect();
        assert_eq!(got.len(), 3);
        assert!((got[0].0 - 4.0).abs() < 1e-5 && (got[0].1 - 5.0).abs() < 1e-5 && got[0].2 == 2.0);
        assert!((got[1].1 - 6.0).abs() < 1e-5 && got[1].2 == 2.5);
        assert!((got[2].1 - 7.0).abs() < 1e-5 && got[2].2 == 0.5);
    }
}
