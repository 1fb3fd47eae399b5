//! The transport stage: a camera ray of a built [`Scene`](crate::build::Scene) becomes a
//! [`PathSample`] for the film.
//!
//! Unidirectional volumetric path tracer with next-event estimation and
//! multiple importance sampling (power heuristic) between light sampling
//! and BSDF/phase sampling.
//!
//! Transport in media consumes [`MajorantSegment`](crate::media::MajorantSegment)s and
//! [`coefficients_at`](crate::media::coefficients_at) only, by one of two methods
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
//! two medium scattering vertices ([`crate::settings::MsMode`], `MsRole`):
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
//! [`Strategy`](crate::settings::Strategy) selects MIS (the default) or one strategy alone; the single
//! strategies exist so tests can check each estimator against the others.
//!
//! Emitting media are a light ([`crate::media_light`], when
//! `media_lights` is on): surface and medium vertices sample points of
//! their emission through a light tree over emitting cells, with a
//! shadow ray to each, MIS-weighted ([`EmissionMis`]) against the
//! emission their next ray gathers. A tracked ray gathers emission inside
//! the emitting cells by a ratio estimator ([`Walker::track_emission`]) and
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
//! Light groups ([`crate::build::groups`]) partition the beauty by what
//! emitted the light: every contribution is added with its attribution
//! (`path::Attr`): a light sample, MS octave or ray-estimator sample by
//! the light sampled (the media light's by the volumes emitting at its
//! point), an escape by each infinite light's own MIS-weighted term, an
//! emissive surface by its light (group 0 for one that is not a light),
//! and media emission (collisions, the ratio estimator, the march table)
//! by the emitting volume's group, split per point by each volume's own
//! emission where volumes of different groups overlap. The per-group sums
//! are `PathSample::groups`; their sum is `l` up to float addition order.
//!
//! The code: a [`Tracer`] (the scene, the path's sampler, the thread's
//! scratch buffers and counters) traces a path as a loop over its rays
//! (`tracer`); the estimators along a ray are methods of the [`Walker`]
//! they share, one module each (`tracking`, `march`, `ms`,
//! `light_sampling`, `ray_direct`, `emission`), with the MIS weights in
//! `mis` and the data a path carries in `path`, which imports no other
//! module of the stage. The ray's type and differentials (the calling
//! ray of shader evaluations, [`crate::media::volume::ray`]) travel with
//! the path ([`RayContext`](crate::media::volume::ray::RayContext)) and
//! are passed to every medium lookup. Nothing here imports this file
//! back: it only declares the modules and re-exports the stage's API.
//!
//! Sampler dimensions per vertex: the ray leaving it (after
//! [`Sampler::start_vertex`](crate::sampler::Sampler::start_vertex)) draws the march jitter (decoupled), the ray
//! estimator of local lights, the emission estimator (scenes with a media
//! light), then the free flight; the event ending that
//! ray (after [`Sampler::start_event`](crate::sampler::Sampler::start_event)) draws light sampling, phase/BSDF
//! sampling and Russian roulette from its own dimensions, so their
//! stratification does not depend on how many collisions came before.

pub mod depth;
mod emission;
pub mod equiangular;
mod light_sampling;
pub mod march;
mod mis;
pub mod ms;
mod path;
mod ray_direct;
mod tracer;
pub mod tracking;

pub use mis::EmissionMis;
pub use path::{Counters, PathSample, Walker};
pub use tracer::{Scratch, Tracer};
pub use tracking::{FlightTrace, transmittance};
