//! The data a path carries and the estimators share: the result of a
//! camera path ([`PathSample`]) and its accumulator by first event
//! ([`Accum`]), the path's state between vertices ([`Path`]), the previous
//! vertex for MIS ([`Prev`]), how a free flight ended ([`Flight`]), the
//! work counters, and the [`Walker`] every estimator along a ray walks
//! with.
//!
//! This module imports no other module of the transport stage: every one
//! of them may import it.

use glam::Vec3;

use crate::build::Scene;
use crate::build::groups::MAX_LIGHT_GROUPS;
use crate::geometry::Ray;
use crate::math::Rgb;
use crate::media::volume::ray::RayContext;
use crate::media::{MajorantSegment, MediumCoefficients};
use crate::sampler::Sampler;

/// The result of one camera path.
#[derive(Copy, Clone, Debug, PartialEq)]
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
    /// The beauty by light group ([`crate::build::groups`]; all in group 0
    /// when the scene names none): their sum is `l` up to float addition
    /// order.
    pub groups: [Rgb; MAX_LIGHT_GROUPS],
    /// With [`Scene::depth_aovs`] ([`crate::transport::depth`]): the
    /// distance to the first surface along the camera ray (infinite
    /// without one), where the camera ray's transmittance falls to 0.5,
    /// and the opacity of the media in front of the first surface.
    pub depth: f32,
    pub volume_depth: f32,
    pub opacity: f32,
}

impl Default for PathSample {
    fn default() -> PathSample {
        PathSample {
            l: Rgb::ZERO,
            alpha: 0.0,
            surfaces: Rgb::ZERO,
            volume_direct: Rgb::ZERO,
            volume_indirect: Rgb::ZERO,
            emission: Rgb::ZERO,
            groups: [Rgb::ZERO; MAX_LIGHT_GROUPS],
            depth: f32::INFINITY,
            volume_depth: f32::INFINITY,
            opacity: 0.0,
        }
    }
}

impl PathSample {
    pub fn is_finite(&self) -> bool {
        self.groups.iter().all(|g| g.is_finite())
            && self.l.is_finite()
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

/// What every estimator that walks a ray through the media works with:
/// the scene, the path's sampler, the work counters, and a scratch list
/// of segments (for shadow rays and lazily walked flights).
pub struct Walker<'a> {
    pub scene: &'a Scene,
    pub sampler: &'a mut Sampler,
    pub segs: &'a mut Vec<MajorantSegment>,
    pub ctr: &'a mut Counters,
    /// The light groups of the last media light sample's emission
    /// ([`Walker::sample_light`]).
    pub(crate) media_attr: Attr,
}

impl<'a> Walker<'a> {
    pub fn new(
        scene: &'a Scene,
        sampler: &'a mut Sampler,
        segs: &'a mut Vec<MajorantSegment>,
        ctr: &'a mut Counters,
    ) -> Walker<'a> {
        Walker { scene, sampler, segs, ctr, media_attr: Attr::One(0) }
    }

    /// The light group(s) of a sample of light `li` just taken (the media
    /// light's from its sample's point).
    pub(crate) fn light_attr(&self, li: usize) -> Attr {
        match self.scene.lights.get(li) {
            Some(crate::lights::Light::Media(_)) => self.media_attr,
            _ => Attr::One(self.scene.light_groups.light(li)),
        }
    }
}

/// The scattering event that began the path's contribution (the AOVs:
/// module docs of [`crate::transport`]).
#[derive(Copy, Clone, PartialEq, Eq)]
pub(crate) enum FirstEvent {
    None,
    Surface,
    Volume,
}

/// The path's sample so far, and what its next contributions are filed
/// under.
pub(crate) struct Accum {
    pub(crate) out: PathSample,
    pub(crate) first: FirstEvent,
    /// Scattering events so far.
    pub(crate) vertex: u32,
}

/// Which light group a contribution is filed under: one group, or split
/// among groups by per-channel fractions that sum to 1 (emission where
/// emitting media of different groups overlap; [`crate::build::groups`]).
#[derive(Copy, Clone, Debug)]
pub(crate) enum Attr {
    One(u16),
    Split([Rgb; MAX_LIGHT_GROUPS]),
}

impl Attr {
    /// Adds `c` to the groups `groups` as this attribution files it.
    #[inline]
    pub(crate) fn file(&self, groups: &mut [Rgb; MAX_LIGHT_GROUPS], c: Rgb) {
        match self {
            Attr::One(g) => groups[*g as usize] += c,
            Attr::Split(f) => {
                for (g, f) in groups.iter_mut().zip(f) {
                    if *f != Rgb::ZERO {
                        *g += c * *f;
                    }
                }
            }
        }
    }
}

impl Accum {
    /// Adds contribution `c`, from the light(s) `attr` names.
    pub(crate) fn add(&mut self, c: Rgb, attr: &Attr) {
        attr.file(&mut self.out.groups, c);
        self.add_total(c);
    }

    /// Adds `c` to the beauty and the AOVs only: the caller files its
    /// parts under their groups ([`Self::add_group`]).
    pub(crate) fn add_total(&mut self, c: Rgb) {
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
    pub(crate) fn add_medium(&mut self, c: Rgb, group: u16) {
        self.out.groups[group as usize] += c;
        self.out.l += c;
        match self.first {
            FirstEvent::None => self.out.volume_direct += c,
            FirstEvent::Surface => self.out.surfaces += c,
            FirstEvent::Volume => self.out.volume_indirect += c,
        }
    }

    /// Adds `scale * total`, whose parts by group are `per` (`total` is
    /// their sum up to float addition order), each scaled by `scale`.
    pub(crate) fn add_parts(&mut self, scale: Rgb, total: Rgb, per: &[Rgb; MAX_LIGHT_GROUPS]) {
        self.add_total(scale * total);
        for (g, p) in self.out.groups.iter_mut().zip(per) {
            if *p != Rgb::ZERO {
                *g += scale * *p;
            }
        }
    }

    /// Counts a scattering event of kind `first` (which files the path's
    /// later contributions if it is the first).
    pub(crate) fn scattered(&mut self, first: FirstEvent) {
        if self.first == FirstEvent::None {
            self.first = first;
        }
        self.vertex += 1;
    }
}

/// What the multiple-scattering approximation does at a medium scattering
/// vertex (module docs of [`crate::transport`]).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(crate) enum MsRole {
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
    pub(crate) fn of(bounce: u32, ms_depth: u32) -> MsRole {
        match bounce {
            b if b > ms_depth => MsRole::None,
            b if b == ms_depth => MsRole::Octaves,
            _ => MsRole::LightOnly,
        }
    }
}

/// The previous scattering vertex, for MIS on emitters hit by its ray.
#[derive(Copy, Clone)]
pub(crate) struct Prev {
    pub(crate) p: Vec3,
    pub(crate) pdf: f32,
    /// The vertex used light sampling alone (multiple-scattering
    /// approximation): emitters its next ray hits get the light-only
    /// weight.
    pub(crate) light_only: bool,
    /// A medium vertex whose incoming ray ran the ray estimator: its
    /// local lights were sampled from [`Scene::select_local`] (all lights
    /// otherwise from [`Scene::select_all`]).
    pub(crate) ray_nee: bool,
}

/// A path between its vertices: the ray it follows with that ray's type
/// and differentials (what shaders evaluated along it see), its
/// throughput, its sample so far, the vertex it left and its bounce
/// counts.
pub(crate) struct Path {
    pub(crate) ray: Ray,
    /// The calling ray of the medium lookups along `ray`.
    pub(crate) ctx: RayContext,
    /// The throughput.
    pub(crate) beta: Rgb,
    pub(crate) acc: Accum,
    pub(crate) prev: Option<Prev>,
    pub(crate) surface_bounces: u32,
    pub(crate) volume_bounces: u32,
}

impl Path {
    /// A path starting along camera ray `ray`.
    pub(crate) fn new(ray: Ray, ctx: RayContext) -> Path {
        Path {
            ray,
            ctx,
            beta: Rgb::ONE,
            acc: Accum { out: PathSample::default(), first: FirstEvent::None, vertex: 0 },
            prev: None,
            surface_bounces: 0,
            volume_bounces: 0,
        }
    }
}

/// How a free flight ended.
pub(crate) enum Flight {
    /// A real scattering collision at distance `t`, the point `ray.at(t)`,
    /// with these coefficients.
    Scatter(Vec3, MediumCoefficients, f32),
    /// The path ended (absorbed, or a zero throughput).
    Absorbed,
    /// No collision before the end of the segments.
    Through,
}

/// The light group(s) of the media's emission at `p` seen along `dir` (on
/// the calling ray `ctx`, as the emission itself was evaluated): the
/// group of every medium when they share one, else each group's share of
/// the emission there, from each medium evaluated alone (counted).
pub(crate) fn emission_attr(
    scene: &Scene,
    p: Vec3,
    dir: Vec3,
    time: f32,
    ctx: &RayContext,
    ctr: &mut Counters,
) -> Attr {
    let groups = &scene.light_groups;
    if let Some(g) = groups.media_uniform() {
        return Attr::One(g);
    }
    let mut e = [Rgb::ZERO; MAX_LIGHT_GROUPS];
    let mut total = Rgb::ZERO;
    for (m, &g) in scene.media.iter().zip(&groups.media) {
        if let Some(c) = m.coefficients_dir(p, dir, time, ctx) {
            ctr.medium_evals += 1;
            e[g as usize] += c.emission;
            total += c.emission;
        }
    }
    let inv = Rgb::select(total.cmpgt(Rgb::ZERO), total.recip(), Rgb::ZERO);
    for f in &mut e {
        *f *= inv;
    }
    Attr::Split(e)
}
