//! Scene files (TOML) and the built, render-ready [`Scene`].
//!
//! Parsing is two-stage: serde deserialises the file into the `*Def` types
//! (every table `deny_unknown_fields`, every value [`Spanned`] so later
//! checks can name the line), then [`build`] validates values, resolves
//! paths relative to the scene file, loads meshes and textures and builds
//! the BVH. Every error is a [`SceneError`] naming the file, the line and
//! the key.
//!
//! Format (all keys optional unless marked; colours are a number or an
//! `[r, g, b]` array; vectors are `[x, y, z]`):
//!
//! ```toml
//! [render]
//! resolution = [320, 240]    # width, height
//! spp = 16                   # 1..=65536
//! seed = 0
//! threads = 0                # 0 = all cores
//! method = "tracking"        # tracking (unbiased) | decoupled (ray marching, biased by step)
//! march_step = 0.05          # decoupled: step in world units (default: 1/64 of each ray's occupied extent)
//! march_step_voxels = 0.5    # decoupled: step in voxels of the driver field (finest volume's; not with march_step)
//! shadow = "march"           # march | ratio (shadow transmittance; default march for decoupled, ratio for tracking)
//! shadow_step = 0.1          # marched shadow rays: step in world units (default: 1/32 of the occupied extent)
//! equiangular = true         # equiangular sampling toward point/spot/area lights, MIS with distance sampling
//! media_lights = true        # emitting media are a light: next-event estimation toward their emission
//! ms = "off"                 # off | camera | camera_indirect (multiple-scattering approximation)
//! alpha = "path"             # path (default; free: from the camera path) | ratio (smooth: a transmittance estimate per camera ray)
//! strategy = "mis"           # mis | light | bsdf (direct-lighting estimators)
//! max_surface_bounces = 8
//! max_volume_bounces = 64
//! rr_depth = 3               # Russian roulette from this many events on
//! tile_size = 16
//! quality = "draft"          # preset: preview | draft | production | reference (see `quality`)
//! target_error = 0.02        # adaptive: stop pixels at this relative error (see `adaptive`)
//! min_spp = 16               # adaptive: first pass
//! max_spp = 1024             # adaptive / time limit: cap (adaptive default: spp)
//! time_limit = 60            # seconds: progressive whole passes until time runs out
//!
//! [output]
//! exr = "out.exr"            # beauty RGBA + AOVs
//! png = "out.png"            # sRGB quick look
//! half = false               # f16 EXR channels
//!
//! [camera]                   # required
//! position = [0, 1, 5]
//! look_at = [0, 0, 0]
//! up = [0, 1, 0]
//! fov = 40                   # horizontal, degrees
//! aperture_radius = 0.0      # > 0: thin lens
//! focus_distance = 5.0
//! shutter = [0.0, 0.0]
//!
//! [[lights]]                 # type = point | spot | distant | quad | disk | sphere | sky
//! type = "point"
//! position = [0, 2, 0]
//! intensity = 10             # point/spot: W/sr; see `lights` for all units
//!
//! [[surfaces]]               # type = sphere | quad | disk | plane | mesh
//! type = "plane"
//! point = [0, 0, 0]
//! normal = [0, 1, 0]
//! albedo = 0.5               # Lambertian; or emission = <colour> (emissive)
//!
//! [[volumes]]                # type = homogeneous
//! shape = "box"              # box (min, max) | sphere (center, radius)
//! min = [-1, 0, -1]
//! max = [1, 1, 1]
//! sigma_a = 0.1
//! sigma_s = 0.5
//! g = 0.3
//! emission = 0.0
//! ms_octaves = 8             # multiple-scattering approximation controls (N, a, b, c)
//! ms_attenuation = 0.5
//! ms_contribution = 0.5
//! ms_eccentricity = 0.5
//! ```
//!
//! Shaded volumes (see [`crate::volume`]):
//!
//! ```toml
//! [[volumes]]                # type = "shaded" (implied by `shader`)
//! shader = "root_volume"     # library shader name, or a path to a .osl file
//! file = "smoke.vdb"         # optional; its fields bind to params by name
//! params = { density_scale = 20.0, anisotropy = 0.5 }   # instance values
//! majorant_scale = 1.0       # multiplies the majorants
//! # shape/min/max/center/radius: required without `file`; clip with it
//! ```
//!
//! or, instead of `shader`, `group = "file.group"` (a shader group, see
//! `nimbus_lang::group`; its fields bind by name the same way).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::Deserialize;
use toml::Spanned;

use crate::bvh::Bvh;
use crate::camera::Camera;
use crate::geometry::{Aabb, Ray};
use crate::light_select::LightSelect;
use crate::lights::Light;
use crate::math::Rgb;
use crate::media::{HomogeneousMedium, Medium, MediumRegion, MsParams};
use crate::sampler::MAX_SPP;
use crate::shapes::{Hit, Shape};
use crate::sky::{Sky, SkyTexture};

/// An error in a scene file: file, 1-based line (when known), key and what
/// is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub key: Option<String>,
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        write!(f, ": ")?;
        if let Some(k) = &self.key {
            write!(f, "key `{k}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for SceneError {}

/// Volume integration methods.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Method {
    /// Delta tracking for distances, residual ratio tracking for
    /// transmittance (unbiased).
    Tracking,
    /// Decoupled ray marching (Kulla & Fajardo 2012): one jittered march
    /// per ray, distances sampled from the table (biased by the step).
    Decoupled,
}

/// How camera rays that see no surface estimate their alpha, `1 -
/// transmittance` (decoupled marching always reads it from its table).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum AlphaMethod {
    /// A ratio-tracking transmittance estimate of the whole camera ray:
    /// smooth, but it walks the ray to its end (in dense media more shader
    /// calls than the rest of the path: 58% of cloud64_ms's preview).
    Ratio,
    /// The camera path's own free flight: its weight where it escapes, 0
    /// where it collides. Unbiased and free, but one binary estimate per
    /// sample in grey media, so noisy at few samples.
    Path,
}

/// How shadow rays estimate media transmittance.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ShadowMethod {
    /// Residual ratio tracking (unbiased).
    Ratio,
    /// Jittered ray marching with `shadow_step` (biased by the step).
    March,
}

/// Where the multiple-scattering approximation (DESIGN §7) applies.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum MsMode {
    /// Plain transport (single and brute-force multiple scattering).
    Off,
    /// On the shadow rays of the first medium scattering vertex; the path
    /// ends there (direct lighting only).
    Camera,
    /// On the shadow rays of the first two medium scattering vertices (one
    /// indirect bounce); the path ends at the second.
    CameraIndirect,
}

impl MsMode {
    /// How many medium scattering vertices use the approximation (0: off).
    pub fn depth(self) -> u32 {
        match self {
            MsMode::Off => 0,
            MsMode::Camera => 1,
            MsMode::CameraIndirect => 2,
        }
    }
}

/// Which direct-lighting estimators the integrator combines.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// Light sampling and BSDF/phase sampling, power-heuristic MIS.
    Mis,
    /// Light sampling only (emitters hit by scattered rays count only when
    /// light sampling cannot reach them).
    LightOnly,
    /// BSDF/phase sampling only (brute force; delta lights are invisible).
    BsdfOnly,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub seed: u64,
    /// 0 = all cores.
    pub threads: usize,
    pub method: Method,
    /// Decoupled marching step in world units; `None`: 1/64 of each ray's
    /// occupied extent.
    pub march_step: Option<f32>,
    /// Shadow-ray transmittance estimator; `None`: ratio tracking with
    /// `Tracking`, marching with `Decoupled`.
    pub shadow: Option<ShadowMethod>,
    /// Marched shadow-ray step in world units; `None`: 1/32 of the shadow
    /// ray's occupied extent.
    pub shadow_step: Option<f32>,
    /// Equiangular sampling toward point, spot and area lights, combined
    /// with distance sampling by one-sample MIS (no effect without such
    /// lights).
    pub equiangular: bool,
    /// Emitting media become a light ([`crate::media_light`]): shading
    /// points sample their emission by next-event estimation, and rays
    /// gather it by a track-length estimator. Off, only the free flights'
    /// collisions find it.
    pub media_lights: bool,
    pub ms: MsMode,
    pub alpha: AlphaMethod,
    pub strategy: Strategy,
    pub max_surface_bounces: u32,
    pub max_volume_bounces: u32,
    pub rr_depth: u32,
    pub tile_size: u32,
    pub exr: Option<PathBuf>,
    pub png: Option<PathBuf>,
    pub half: bool,
    /// The preset these settings started from, if any.
    pub quality: Option<crate::quality::Quality>,
    /// Adaptive sampling and time limits.
    pub sampling: crate::adaptive::Sampling,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 320,
            height: 240,
            spp: 16,
            seed: 0,
            threads: 0,
            method: Method::Tracking,
            march_step: None,
            shadow: None,
            shadow_step: None,
            equiangular: true,
            media_lights: true,
            ms: MsMode::Off,
            // The beauty does not need the ratio-tracked alpha, which
            // walks every camera ray to its end (41% of a dense scene's
            // render time); compositing can ask for it.
            alpha: AlphaMethod::Path,
            strategy: Strategy::Mis,
            max_surface_bounces: 8,
            max_volume_bounces: 64,
            rr_depth: 3,
            tile_size: 16,
            exr: None,
            png: None,
            half: false,
            quality: None,
            sampling: crate::adaptive::Sampling::default(),
        }
    }
}

/// Surface materials.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Material {
    Diffuse { albedo: Rgb },
    Emissive { radiance: Rgb, two_sided: bool },
}

/// What a primitive is made of, parallel to `Scene::shapes`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PrimInfo {
    pub material: Material,
    /// The area light this primitive is the surface of.
    pub light: Option<u32>,
}

impl PrimInfo {
    /// An area light's surface or emissive geometry: a path ends there.
    pub fn is_emissive(&self) -> bool {
        matches!(self.material, Material::Emissive { .. })
    }
}

/// A render-ready scene.
#[derive(Clone, Debug)]
pub struct Scene {
    pub settings: RenderSettings,
    pub camera: Camera,
    pub shapes: Vec<Shape>,
    pub prims: Vec<PrimInfo>,
    pub bvh: Bvh,
    pub lights: Vec<Light>,
    /// Indices of lights visible to escaping rays.
    pub infinite_lights: Vec<u32>,
    /// Per light, the primitive that is its surface (area lights).
    pub light_prims: Vec<Option<u32>>,
    pub media: Vec<Medium>,
    /// The emission of the media ([`crate::media_light`]) when some medium
    /// emits and [`RenderSettings::media_lights`] is on: rays gather
    /// emission with it, and, unless the strategy is BSDF sampling alone,
    /// it is also the last of `lights` (as [`Light::Media`]).
    pub media_light: Option<std::sync::Arc<crate::media_light::MediaLight>>,
    /// Some light is local (point, spot, area): the ray estimator of
    /// equiangular sampling has work to do. Computed at load.
    pub has_local_lights: bool,
    /// The multiple-scattering octave tables of the media, one per distinct
    /// [`MsParams`] (prepared at load; [`crate::integrator::ms`]).
    pub ms_octaves: Vec<crate::integrator::ms::Octaves>,
    /// Light selection by power ([`crate::light_select`]): over every
    /// light, and over the local lights (the ray estimator).
    pub select_all: LightSelect,
    pub select_local: LightSelect,
}

impl Scene {
    /// Assembles a scene from parts (used by [`build`] and by tests that
    /// construct scenes in code). Area lights get their emitting surface
    /// added as a primitive; emitting media become one more light, last
    /// ([`RenderSettings::media_lights`], [`Scene::media_light`]).
    pub fn new(
        settings: RenderSettings,
        camera: Camera,
        surfaces: Vec<(Shape, Material)>,
        mut lights: Vec<Light>,
        media: Vec<Medium>,
    ) -> Scene {
        let media_light = settings
            .media_lights
            .then(|| crate::media_light::MediaLight::build(&media, camera.shutter))
            .flatten();
        // Light sampling is what the light is for.
        if let Some(m) = media_light.as_ref().filter(|_| settings.strategy != Strategy::BsdfOnly) {
            lights.push(Light::Media(m.clone()));
        }
        let mut shapes = Vec::new();
        let mut prims = Vec::new();
        for (s, m) in surfaces {
            shapes.push(s);
            prims.push(PrimInfo { material: m, light: None });
        }
        let mut infinite_lights = Vec::new();
        let mut light_prims = Vec::new();
        for (i, l) in lights.iter().enumerate() {
            let shape = match *l {
                Light::Quad { corner, edge1, edge2, .. } => Some(Shape::Quad { corner, edge1, edge2 }),
                Light::Disk { center, normal, radius, .. } => Some(Shape::Disk { center, normal, radius }),
                Light::Sphere { center, radius, .. } => Some(Shape::Sphere { center, radius }),
                _ => None,
            };
            light_prims.push(shape.as_ref().map(|_| shapes.len() as u32));
            if let Some(s) = shape {
                shapes.push(s);
                prims.push(PrimInfo {
                    material: Material::Emissive { radiance: Rgb::ZERO, two_sided: false },
                    light: Some(i as u32),
                });
            }
            if l.is_infinite() {
                infinite_lights.push(i as u32);
            }
        }
        let bvh = Bvh::build(&shapes);
        let has_local_lights = lights.iter().any(|l| l.is_local());
        let ms_octaves = crate::integrator::ms::prepare(&media);
        let radius = scene_radius(&shapes, &media);
        let power: Vec<f32> = lights.iter().map(|l| crate::light_select::light_power(l, radius)).collect();
        let select_all = LightSelect::new(&power, |_| true);
        let select_local = LightSelect::new(&power, |i| lights[i].is_local());
        Scene {
            settings,
            camera,
            shapes,
            prims,
            bvh,
            lights,
            infinite_lights,
            light_prims,
            media,
            media_light,
            has_local_lights,
            ms_octaves,
            select_all,
            select_local,
        }
    }

    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        self.bvh.intersect(&self.shapes, ray, tmin, tmax).map(|(t, n, prim)| Hit { t, p: ray.at(t), n, prim })
    }

    /// Whether a surface other than primitive `skip` blocks `ray` in
    /// `(tmin, tmax)`.
    pub fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32, skip: Option<u32>) -> bool {
        self.bvh.occluded(&self.shapes, ray, tmin, tmax, skip)
    }
}

/// Radius of the bounding sphere of the scene's media and bounded
/// surfaces (1 for a scene with neither): the disk over which lights at
/// infinity are given a power.
fn scene_radius(shapes: &[Shape], media: &[Medium]) -> f32 {
    let mut b = Aabb::EMPTY;
    for s in shapes {
        if let Some(sb) = s.bounds() {
            b = b.union(&sb);
        }
    }
    for m in media {
        b = b.union(&m.bounds());
    }
    let r = 0.5 * (b.max - b.min).length();
    if r.is_finite() && r > 0.0 { r } else { 1.0 }
}

// ---------------------------------------------------------------- file types

type S<T> = Spanned<T>;

/// A colour: one number (grey) or `[r, g, b]`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Color(pub Rgb);

impl<'de> Deserialize<'de> for Color {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Color, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Color;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "a number or an [r, g, b] array")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Color, E> {
                Ok(Color(Rgb::splat(v as f32)))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Color, E> {
                Ok(Color(Rgb::splat(v as f32)))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Color, E> {
                Ok(Color(Rgb::splat(v as f32)))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Color, A::Error> {
                let mut c = [0.0f32; 3];
                for (i, x) in c.iter_mut().enumerate() {
                    *x =
                        a.next_element::<f32>()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                if a.next_element::<f32>()?.is_some() {
                    return Err(serde::de::Error::invalid_length(4, &self));
                }
                Ok(Color(Rgb::from_array(c)))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct FileDef {
    render: Option<RenderDef>,
    output: Option<OutputDef>,
    camera: Option<S<CameraDef>>,
    #[serde(default)]
    lights: Vec<S<LightDef>>,
    #[serde(default)]
    surfaces: Vec<S<SurfaceDef>>,
    #[serde(default)]
    volumes: Vec<S<VolumeDef>>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RenderDef {
    resolution: Option<S<[i64; 2]>>,
    spp: Option<S<i64>>,
    seed: Option<S<i64>>,
    threads: Option<S<i64>>,
    method: Option<S<String>>,
    march_step: Option<S<f32>>,
    march_step_voxels: Option<S<f32>>,
    shadow: Option<S<String>>,
    shadow_step: Option<S<f32>>,
    equiangular: Option<bool>,
    media_lights: Option<bool>,
    ms: Option<S<String>>,
    alpha: Option<S<String>>,
    strategy: Option<S<String>>,
    max_surface_bounces: Option<S<i64>>,
    max_volume_bounces: Option<S<i64>>,
    rr_depth: Option<S<i64>>,
    tile_size: Option<S<i64>>,
    quality: Option<S<String>>,
    target_error: Option<S<f32>>,
    min_spp: Option<S<i64>>,
    max_spp: Option<S<i64>>,
    time_limit: Option<S<f32>>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct OutputDef {
    exr: Option<S<String>>,
    png: Option<S<String>>,
    half: Option<bool>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct CameraDef {
    position: S<[f32; 3]>,
    look_at: S<[f32; 3]>,
    up: Option<S<[f32; 3]>>,
    fov: Option<S<f32>>,
    aperture_radius: Option<S<f32>>,
    focus_distance: Option<S<f32>>,
    shutter: Option<S<[f32; 2]>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct LightDef {
    #[serde(rename = "type")]
    kind: S<String>,
    position: Option<S<[f32; 3]>>,
    intensity: Option<S<Color>>,
    direction: Option<S<[f32; 3]>>,
    cone_angle: Option<S<f32>>,
    falloff: Option<S<f32>>,
    irradiance: Option<S<Color>>,
    angular_diameter: Option<S<f32>>,
    radiance: Option<S<Color>>,
    corner: Option<S<[f32; 3]>>,
    edge1: Option<S<[f32; 3]>>,
    edge2: Option<S<[f32; 3]>>,
    center: Option<S<[f32; 3]>>,
    normal: Option<S<[f32; 3]>>,
    radius: Option<S<f32>>,
    two_sided: Option<S<bool>>,
    texture: Option<S<String>>,
    rotation: Option<S<f32>>,
    scale: Option<S<f32>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct SurfaceDef {
    #[serde(rename = "type")]
    kind: S<String>,
    center: Option<S<[f32; 3]>>,
    radius: Option<S<f32>>,
    corner: Option<S<[f32; 3]>>,
    edge1: Option<S<[f32; 3]>>,
    edge2: Option<S<[f32; 3]>>,
    point: Option<S<[f32; 3]>>,
    normal: Option<S<[f32; 3]>>,
    file: Option<S<String>>,
    translate: Option<S<[f32; 3]>>,
    scale: Option<S<f32>>,
    albedo: Option<S<Color>>,
    emission: Option<S<Color>>,
    two_sided: Option<S<bool>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct VolumeDef {
    #[serde(rename = "type")]
    kind: Option<S<String>>,
    shape: Option<S<String>>,
    min: Option<S<[f32; 3]>>,
    max: Option<S<[f32; 3]>>,
    center: Option<S<[f32; 3]>>,
    radius: Option<S<f32>>,
    sigma_a: Option<S<Color>>,
    sigma_s: Option<S<Color>>,
    g: Option<S<f32>>,
    emission: Option<S<Color>>,
    ms_octaves: Option<S<i64>>,
    ms_attenuation: Option<S<f32>>,
    ms_contribution: Option<S<f32>>,
    ms_eccentricity: Option<S<f32>>,
    /// A library shader name or a path to a `.osl` file.
    shader: Option<S<String>>,
    /// Reserved: a shader group file (wired by the group linker).
    group: Option<S<String>>,
    /// Instance parameter values.
    params: Option<S<toml::Table>>,
    /// A volume file whose fields bind to shader parameters by name.
    file: Option<S<String>>,
    /// Multiplies the shaded volume's majorants.
    majorant_scale: Option<S<f32>>,
}

// ---------------------------------------------------------------- loading

/// Overrides from the command line, applied on top of the file.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub spp: Option<u32>,
    pub resolution: Option<(u32, u32)>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    /// Replaces `[output] exr` (or `png` when it ends in `.png`).
    pub output: Option<PathBuf>,
    /// `key.path=value` (array elements by index: `lights.0.intensity=5`);
    /// the value is TOML, or a bare string.
    pub set: Vec<String>,
    /// `--quality`: applied after the file's keys (see `quality`).
    pub quality: Option<crate::quality::Quality>,
    /// `--target-error`, `--min-spp`, `--max-spp`, `--time-limit`.
    pub target_error: Option<f32>,
    pub min_spp: Option<u32>,
    pub max_spp: Option<u32>,
    pub time_limit: Option<f32>,
    /// Load every volume file's fields at a coarse level
    /// (`crate::field::coarse`): a fixed level, or per field the level
    /// whose voxels are about a pixel. `None`: as stored.
    pub field_level: Option<crate::field::coarse::LevelChoice>,
    /// Without `resolution`: scale the file's resolution down (keeping the
    /// aspect) so that its longer side is at most this.
    pub max_side: Option<u32>,
}

impl Overrides {
    fn apply_sampling(&self, s: &mut crate::adaptive::Sampling) {
        if let Some(v) = self.target_error {
            s.target_error = Some(v);
        }
        if let Some(v) = self.min_spp {
            s.min_spp = v.clamp(1, MAX_SPP);
        }
        if let Some(v) = self.max_spp {
            s.max_spp = Some(v.clamp(1, MAX_SPP));
        }
        if let Some(v) = self.time_limit {
            s.time_limit = Some(v);
        }
    }
}

struct Ctx<'a> {
    file: &'a Path,
    text: &'a str,
    dir: PathBuf,
    /// Spans refer to re-serialised text after `--set`: no line numbers.
    overridden: bool,
    /// The field level policy, set once the camera is known.
    levels: std::cell::Cell<Option<crate::field::coarse::LevelPolicy>>,
}

impl Ctx<'_> {
    fn line_of(&self, offset: usize) -> Option<usize> {
        if self.overridden {
            return None;
        }
        Some(self.text[..offset.min(self.text.len())].bytes().filter(|&b| b == b'\n').count() + 1)
    }

    fn err<T>(
        &self,
        span: std::ops::Range<usize>,
        key: &str,
        message: impl Into<String>,
    ) -> Result<T, SceneError> {
        Err(SceneError {
            file: self.file.to_path_buf(),
            line: self.line_of(span.start),
            key: Some(key.to_string()),
            message: message.into(),
        })
    }

    fn path(&self, p: &S<String>, key: &str) -> Result<PathBuf, SceneError> {
        let path = self.dir.join(p.get_ref());
        if !path.is_file() {
            return self.err(p.span(), key, format!("file not found: {}", path.display()));
        }
        Ok(path)
    }
}

/// Loads and builds a scene file.
pub fn load(path: &Path, ov: &Overrides) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError {
        file: path.to_path_buf(),
        line: None,
        key: None,
        message: format!("cannot read scene file: {e}"),
    })?;
    parse(path, &text, ov)
}

/// Parses scene text as if read from `path` (paths resolve next to it).
pub fn parse(path: &Path, text: &str, ov: &Overrides) -> Result<Scene, SceneError> {
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut ctx = Ctx { file: path, text, dir, overridden: false, levels: Default::default() };
    let def: FileDef = toml::from_str(text).map_err(|e| toml_error(&ctx, &e))?;
    if ov.set.is_empty() {
        return build(&ctx, def, ov);
    }
    // Apply `--set` to the document, then re-parse it: the original text
    // was valid (errors there name their lines), so anything that fails now
    // is due to an override and is reported by key.
    let mut doc: toml::Table = toml::from_str(text).map_err(|e| toml_error(&ctx, &e))?;
    for s in &ov.set {
        apply_set(&mut doc, s).map_err(|m| SceneError {
            file: path.to_path_buf(),
            line: None,
            key: Some(s.clone()),
            message: m,
        })?;
    }
    let new_text = toml::to_string(&doc).map_err(|e| SceneError {
        file: path.to_path_buf(),
        line: None,
        key: None,
        message: format!("cannot apply --set overrides: {e}"),
    })?;
    ctx.text = &new_text;
    ctx.overridden = true;
    let def: FileDef = toml::from_str(&new_text).map_err(|e| {
        let mut err = toml_error(&ctx, &e);
        err.message = format!("{} (after --set overrides)", err.message);
        err
    })?;
    build(&ctx, def, ov)
}

fn toml_error(ctx: &Ctx, e: &toml::de::Error) -> SceneError {
    let (line, key) = match e.span() {
        Some(sp) => {
            let line = ctx.line_of(sp.start);
            // The key is what precedes `=` on the offending line.
            let start = ctx.text[..sp.start.min(ctx.text.len())].rfind('\n').map_or(0, |i| i + 1);
            let end = ctx.text[start..].find('\n').map_or(ctx.text.len(), |i| start + i);
            let l = &ctx.text[start..end];
            let key = l
                .split_once('=')
                .map(|(k, _)| k.trim().to_string())
                .filter(|k| !k.is_empty() && !k.starts_with('['));
            (line, key)
        }
        None => (None, None),
    };
    SceneError { file: ctx.file.to_path_buf(), line, key, message: e.message().trim().to_string() }
}

fn apply_set(doc: &mut toml::Table, s: &str) -> Result<(), String> {
    let (path, value) = s.split_once('=').ok_or("expected key.path=value")?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t.remove("v").ok_or("no value")?,
        Err(_) => toml::Value::String(value.to_string()),
    };
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err("empty key in path".into());
    }
    // Work on the document as a value, then put it back.
    let mut root = toml::Value::Table(std::mem::take(doc));
    let mut cur = &mut root;
    for (i, k) in keys.iter().enumerate() {
        let last = i + 1 == keys.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(k.to_string(), value);
                    break;
                }
                t.entry(k.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = k.parse().map_err(|_| format!("`{k}` is not an array index"))?;
                let len = a.len();
                let slot = a.get_mut(idx).ok_or(format!("index {idx} out of range (array has {len})"))?;
                if last {
                    *slot = value;
                    break;
                }
                slot
            }
            _ => return Err(format!("`{k}`: parent is not a table or array")),
        };
    }
    match root {
        toml::Value::Table(t) => {
            *doc = t;
            Ok(())
        }
        _ => Err("document root must stay a table".into()),
    }
}

/// The value named by string key `key`, one of `options`; otherwise an
/// error `unknown WHAT `x` (expected a, b or c)`.
fn one_of<T: Copy>(
    ctx: &Ctx,
    v: &S<String>,
    key: &str,
    what: &str,
    options: &[(&str, T)],
) -> Result<T, SceneError> {
    let name = v.get_ref().as_str();
    if let Some(&(_, t)) = options.iter().find(|(n, _)| *n == name) {
        return Ok(t);
    }
    let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
    let expected = match names.split_last() {
        Some((last, [])) => last.to_string(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    };
    ctx.err(v.span(), key, format!("unknown {what} `{name}` (expected {expected})"))
}

fn int_in(ctx: &Ctx, v: &S<i64>, key: &str, lo: i64, hi: i64) -> Result<i64, SceneError> {
    let x = *v.get_ref();
    if x < lo || x > hi {
        return ctx.err(v.span(), key, format!("must be between {lo} and {hi}, got {x}"));
    }
    Ok(x)
}

fn finite3(ctx: &Ctx, v: &S<[f32; 3]>, key: &str) -> Result<Vec3, SceneError> {
    let a = Vec3::from_array(*v.get_ref());
    if !a.is_finite() {
        return ctx.err(v.span(), key, "must be finite");
    }
    Ok(a)
}

fn unit3(ctx: &Ctx, v: &S<[f32; 3]>, key: &str) -> Result<Vec3, SceneError> {
    let a = finite3(ctx, v, key)?;
    if !(a.length_squared() > 0.0) {
        return ctx.err(v.span(), key, "must be a non-zero vector");
    }
    Ok(a.normalize())
}

fn color(ctx: &Ctx, v: &Option<S<Color>>, key: &str, default: Rgb) -> Result<Rgb, SceneError> {
    match v {
        None => Ok(default),
        Some(c) => {
            let x = c.get_ref().0;
            if !x.is_finite() || x.min_element() < 0.0 {
                return ctx.err(c.span(), key, "must be finite and non-negative");
            }
            Ok(x)
        }
    }
}

fn positive(ctx: &Ctx, v: &S<f32>, key: &str) -> Result<f32, SceneError> {
    let x = *v.get_ref();
    if !(x > 0.0 && x.is_finite()) {
        return ctx.err(v.span(), key, format!("must be positive, got {x}"));
    }
    Ok(x)
}

/// Rejects keys that exist in the file format but do not apply to `kind`.
fn only(
    ctx: &Ctx,
    kind: &str,
    given: &[(&str, Option<std::ops::Range<usize>>)],
    allowed: &[&str],
) -> Result<(), SceneError> {
    for (k, sp) in given {
        if let Some(sp) = sp
            && !allowed.contains(k)
        {
            return ctx.err(
                sp.clone(),
                k,
                format!("does not apply to a {kind} (allowed: {})", allowed.join(", ")),
            );
        }
    }
    Ok(())
}

macro_rules! given {
    ($d:expr, $($f:ident),*) => {
        [$((stringify!($f), $d.$f.as_ref().map(|v| v.span()))),*]
    };
}

fn build(ctx: &Ctx, def: FileDef, ov: &Overrides) -> Result<Scene, SceneError> {
    let mut st = RenderSettings::default();
    if let Some(r) = &def.render {
        if let Some(q) = &r.quality {
            let Some(q) = crate::quality::Quality::parse(q.get_ref()) else {
                return ctx.err(
                    q.span(),
                    "quality",
                    format!(
                        "unknown quality `{}` (expected {})",
                        q.get_ref(),
                        crate::quality::Quality::names()
                    ),
                );
            };
            q.apply(&mut st);
        }
        if let Some(v) = &r.target_error {
            st.sampling.target_error = Some(positive(ctx, v, "target_error")?);
        }
        if let Some(v) = &r.min_spp {
            st.sampling.min_spp = int_in(ctx, v, "min_spp", 1, MAX_SPP as i64)? as u32;
        }
        if let Some(v) = &r.max_spp {
            st.sampling.max_spp = Some(int_in(ctx, v, "max_spp", 1, MAX_SPP as i64)? as u32);
        }
        if let Some(v) = &r.time_limit {
            st.sampling.time_limit = Some(positive(ctx, v, "time_limit")?);
        }
        if let Some(res) = &r.resolution {
            let [w, h] = *res.get_ref();
            if w < 1 || h < 1 || w > 65536 || h > 65536 {
                return ctx.err(
                    res.span(),
                    "resolution",
                    format!("image size must be between 1x1 and 65536x65536, got {w}x{h}"),
                );
            }
            if w * h > 1 << 28 {
                return ctx.err(res.span(), "resolution", format!("{w}x{h} exceeds 2^28 pixels"));
            }
            (st.width, st.height) = (w as u32, h as u32);
        }
        if let Some(v) = &r.spp {
            st.spp = int_in(ctx, v, "spp", 1, MAX_SPP as i64)? as u32;
        }
        if let Some(v) = &r.seed {
            st.seed = *v.get_ref() as u64;
        }
        if let Some(v) = &r.threads {
            st.threads = int_in(ctx, v, "threads", 0, 4096)? as usize;
        }
        if let Some(m) = &r.method {
            st.method = one_of(
                ctx,
                m,
                "method",
                "method",
                &[("tracking", Method::Tracking), ("decoupled", Method::Decoupled)],
            )?;
        }
        if let Some(v) = &r.march_step {
            st.march_step = Some(positive(ctx, v, "march_step")?);
        }
        if let Some(v) = &r.march_step_voxels {
            if r.march_step.is_some() {
                return ctx.err(
                    v.span(),
                    "march_step_voxels",
                    "give march_step (world units) or march_step_voxels (voxels), not both",
                );
            }
            positive(ctx, v, "march_step_voxels")?;
        }
        if let Some(v) = &r.shadow_step {
            st.shadow_step = Some(positive(ctx, v, "shadow_step")?);
        }
        if let Some(m) = &r.shadow {
            st.shadow = Some(one_of(
                ctx,
                m,
                "shadow",
                "shadow method",
                &[("ratio", ShadowMethod::Ratio), ("march", ShadowMethod::March)],
            )?);
        }
        if let Some(v) = r.equiangular {
            st.equiangular = v;
        }
        if let Some(v) = r.media_lights {
            st.media_lights = v;
        }
        if let Some(m) = &r.ms {
            st.ms = one_of(
                ctx,
                m,
                "ms",
                "ms mode",
                &[
                    ("off", MsMode::Off),
                    ("camera", MsMode::Camera),
                    ("camera_indirect", MsMode::CameraIndirect),
                ],
            )?;
        }
        if let Some(m) = &r.alpha {
            st.alpha = one_of(
                ctx,
                m,
                "alpha",
                "alpha method",
                &[("ratio", AlphaMethod::Ratio), ("path", AlphaMethod::Path)],
            )?;
        }
        if let Some(m) = &r.strategy {
            st.strategy = one_of(
                ctx,
                m,
                "strategy",
                "strategy",
                &[("mis", Strategy::Mis), ("light", Strategy::LightOnly), ("bsdf", Strategy::BsdfOnly)],
            )?;
        }
        if st.ms != MsMode::Off
            && st.strategy == Strategy::BsdfOnly
            && let Some(m) = &r.ms
        {
            return ctx.err(
                m.span(),
                "ms",
                "the multiple-scattering approximation works on light samples; it needs strategy mis or light",
            );
        }
        if let Some(v) = &r.max_surface_bounces {
            st.max_surface_bounces = int_in(ctx, v, "max_surface_bounces", 0, 100000)? as u32;
        }
        if let Some(v) = &r.max_volume_bounces {
            st.max_volume_bounces = int_in(ctx, v, "max_volume_bounces", 0, 100000)? as u32;
        }
        if let Some(v) = &r.rr_depth {
            st.rr_depth = int_in(ctx, v, "rr_depth", 0, 100000)? as u32;
        }
        if let Some(v) = &r.tile_size {
            st.tile_size = int_in(ctx, v, "tile_size", 1, 4096)? as u32;
        }
    }
    if let Some(o) = &def.output {
        // Output paths need not exist; they resolve next to the scene.
        st.exr = o.exr.as_ref().map(|p| ctx.dir.join(p.get_ref()));
        st.png = o.png.as_ref().map(|p| ctx.dir.join(p.get_ref()));
        st.half = o.half.unwrap_or(false);
    }
    // Command-line overrides (validated by the caller for range).
    if let Some(q) = ov.quality {
        q.apply(&mut st);
    }
    ov.apply_sampling(&mut st.sampling);
    if let Some(v) = ov.spp {
        st.spp = v.clamp(1, MAX_SPP);
    }
    if let Some((w, h)) = ov.resolution {
        (st.width, st.height) = (w.max(1), h.max(1));
    } else if let Some(m) = ov.max_side.filter(|&m| m > 0 && st.width.max(st.height) > m) {
        let scale = f64::from(m) / f64::from(st.width.max(st.height));
        let fit = |n: u32| ((f64::from(n) * scale).round() as u32).clamp(1, m);
        (st.width, st.height) = (fit(st.width), fit(st.height));
    }
    if let Some(v) = ov.seed {
        st.seed = v;
    }
    if let Some(v) = ov.threads {
        st.threads = v;
    }
    if let Some(p) = &ov.output {
        if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
            st.png = Some(p.clone());
        } else {
            st.exr = Some(p.clone());
        }
    }

    let Some(cam) = &def.camera else {
        return Err(SceneError {
            file: ctx.file.to_path_buf(),
            line: None,
            key: Some("camera".into()),
            message: "missing [camera] table".into(),
        });
    };
    let c = cam.get_ref();
    let position = finite3(ctx, &c.position, "position")?;
    let look_at = finite3(ctx, &c.look_at, "look_at")?;
    let up = match &c.up {
        Some(u) => finite3(ctx, u, "up")?,
        None => Vec3::Y,
    };
    let camera = Camera::new(
        position,
        look_at,
        up,
        c.fov.as_ref().map_or(40.0, |v| *v.get_ref()),
        st.width,
        st.height,
        c.aperture_radius.as_ref().map_or(0.0, |v| *v.get_ref()),
        c.focus_distance.as_ref().map_or((look_at - position).length().max(1e-6), |v| *v.get_ref()),
        c.shutter.as_ref().map_or([0.0, 0.0], |v| *v.get_ref()),
    )
    .or_else(|e| {
        use crate::camera::CameraError as E;
        let (span, key) = match e {
            E::ZeroViewDirection => (c.look_at.span(), "look_at"),
            E::UpParallelToView => (c.up.as_ref().map_or(cam.span(), |u| u.span()), "up"),
            E::BadFov(_) => (c.fov.as_ref().map_or(cam.span(), |u| u.span()), "fov"),
            E::BadAperture(_) => {
                (c.aperture_radius.as_ref().map_or(cam.span(), |u| u.span()), "aperture_radius")
            }
            E::BadFocusDistance(_) => {
                (c.focus_distance.as_ref().map_or(cam.span(), |u| u.span()), "focus_distance")
            }
            E::BadShutter(_) => (c.shutter.as_ref().map_or(cam.span(), |u| u.span()), "shutter"),
            E::ZeroResolution => (cam.span(), "resolution"),
        };
        ctx.err(span, key, e.to_string())
    })?;

    let mut lights = Vec::new();
    for l in &def.lights {
        lights.push(build_light(ctx, l)?);
    }
    let mut surfaces = Vec::new();
    for s in &def.surfaces {
        build_surface(ctx, s, &mut surfaces)?;
    }
    let fov = c.fov.as_ref().map_or(40.0, |v| *v.get_ref());
    ctx.levels.set(ov.field_level.map(|choice| crate::field::coarse::LevelPolicy {
        choice,
        eye: position.as_dvec3(),
        pixel_tan: 2.0 * (f64::from(fov).to_radians() * 0.5).tan() / f64::from(st.width),
    }));
    let mut media = Vec::new();
    for v in &def.volumes {
        media.push(build_volume(ctx, v)?);
    }
    if let Some(k) = def.render.as_ref().and_then(|r| r.march_step_voxels.as_ref()) {
        // The finest driver voxel governs, so that no volume is marched
        // coarser than k of its own voxels (one volume: exactly its own).
        let voxel = media
            .iter()
            .filter_map(|m| match m {
                Medium::Shaded(v) => v.driver().map(|b| voxel_size(&b.field)),
                _ => None,
            })
            .filter(|v| *v > 0.0 && v.is_finite())
            .min_by(f64::total_cmp);
        let Some(voxel) = voxel else {
            return ctx.err(
                k.span(),
                "march_step_voxels",
                "no volume with a field to measure voxels by (use march_step, in world units)",
            );
        };
        st.march_step = Some((f64::from(*k.get_ref()) * voxel) as f32);
    }
    Ok(Scene::new(st, camera, surfaces, lights, media))
}

/// World length of a voxel of `field`: the shortest world-space edge of
/// the voxel at the centre of its data window at time 0 (uniform for
/// matrix mappings; frustum voxels vary, and the centre's is the
/// representative one).
fn voxel_size(field: &crate::field::Field) -> f64 {
    let dw = field.data_window();
    let m = field.mapping_at(0.0);
    let c = glam::DVec3::from_array(std::array::from_fn(|a| 0.5 * f64::from(dw.min[a] + dw.max[a])));
    let p = m.voxel_to_world(c);
    [glam::DVec3::X, glam::DVec3::Y, glam::DVec3::Z]
        .iter()
        .map(|&e| (m.voxel_to_world(c + e) - p).length())
        .fold(f64::INFINITY, f64::min)
}

fn build_light(ctx: &Ctx, sl: &S<LightDef>) -> Result<Light, SceneError> {
    let l = sl.get_ref();
    let kind = l.kind.get_ref().as_str();
    let g = given!(
        l,
        position,
        intensity,
        direction,
        cone_angle,
        falloff,
        irradiance,
        angular_diameter,
        radiance,
        corner,
        edge1,
        edge2,
        center,
        normal,
        radius,
        two_sided,
        texture,
        rotation,
        scale
    );
    let what = format!("a {kind} light");
    Ok(match kind {
        "point" => {
            only(ctx, "point light", &g, &["position", "intensity"])?;
            Light::Point {
                position: finite3(ctx, ctx.req_s(&l.position, sl, "position", &what)?, "position")?,
                intensity: color(ctx, &l.intensity, "intensity", Rgb::ONE)?,
            }
        }
        "spot" => {
            only(ctx, "spot light", &g, &["position", "intensity", "direction", "cone_angle", "falloff"])?;
            let cone = l.cone_angle.as_ref().map_or(Ok(30.0), |v| positive(ctx, v, "cone_angle"))?;
            if cone >= 180.0 {
                return ctx.err(
                    l.cone_angle.as_ref().map_or(sl.span(), |v| v.span()),
                    "cone_angle",
                    "must be below 180 degrees",
                );
            }
            let falloff = l.falloff.as_ref().map_or(0.0, |v| *v.get_ref());
            if !(0.0..=cone).contains(&falloff) {
                return ctx.err(
                    l.falloff.as_ref().map_or(sl.span(), |v| v.span()),
                    "falloff",
                    format!("must be between 0 and cone_angle ({cone}), got {falloff}"),
                );
            }
            Light::Spot {
                position: finite3(ctx, ctx.req_s(&l.position, sl, "position", &what)?, "position")?,
                direction: unit3(ctx, ctx.req_s(&l.direction, sl, "direction", &what)?, "direction")?,
                intensity: color(ctx, &l.intensity, "intensity", Rgb::ONE)?,
                cos_outer: cone.to_radians().cos(),
                cos_inner: (cone - falloff).to_radians().cos(),
            }
        }
        "distant" => {
            only(ctx, "distant light", &g, &["direction", "irradiance", "angular_diameter"])?;
            let dia = l.angular_diameter.as_ref().map_or(0.0, |v| *v.get_ref());
            if !(0.0..180.0).contains(&dia) {
                return ctx.err(
                    l.angular_diameter.as_ref().map_or(sl.span(), |v| v.span()),
                    "angular_diameter",
                    format!("must be in [0, 180) degrees, got {dia}"),
                );
            }
            Light::distant(
                unit3(ctx, ctx.req_s(&l.direction, sl, "direction", &what)?, "direction")?,
                color(ctx, &l.irradiance, "irradiance", Rgb::ONE)?,
                dia.to_radians(),
            )
        }
        "quad" => {
            only(ctx, "quad light", &g, &["corner", "edge1", "edge2", "radiance", "two_sided"])?;
            let e1 = finite3(ctx, ctx.req_s(&l.edge1, sl, "edge1", &what)?, "edge1")?;
            let e2 = finite3(ctx, ctx.req_s(&l.edge2, sl, "edge2", &what)?, "edge2")?;
            if !(e1.cross(e2).length() > 0.0) {
                return ctx.err(
                    l.edge2.as_ref().map_or(sl.span(), |v| v.span()),
                    "edge2",
                    "quad has zero area (edges parallel or zero)",
                );
            }
            Light::Quad {
                corner: finite3(ctx, ctx.req_s(&l.corner, sl, "corner", &what)?, "corner")?,
                edge1: e1,
                edge2: e2,
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
                two_sided: l.two_sided.as_ref().is_some_and(|v| *v.get_ref()),
            }
        }
        "disk" => {
            only(ctx, "disk light", &g, &["center", "normal", "radius", "radiance", "two_sided"])?;
            Light::Disk {
                center: finite3(ctx, ctx.req_s(&l.center, sl, "center", &what)?, "center")?,
                normal: unit3(ctx, ctx.req_s(&l.normal, sl, "normal", &what)?, "normal")?,
                radius: positive(ctx, ctx.req_s(&l.radius, sl, "radius", &what)?, "radius")?,
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
                two_sided: l.two_sided.as_ref().is_some_and(|v| *v.get_ref()),
            }
        }
        "sphere" => {
            only(ctx, "sphere light", &g, &["center", "radius", "radiance"])?;
            Light::Sphere {
                center: finite3(ctx, ctx.req_s(&l.center, sl, "center", &what)?, "center")?,
                radius: positive(ctx, ctx.req_s(&l.radius, sl, "radius", &what)?, "radius")?,
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
            }
        }
        "sky" => {
            only(ctx, "sky", &g, &["radiance", "texture", "rotation", "scale"])?;
            let texture = match &l.texture {
                Some(t) => {
                    let p = ctx.path(t, "texture")?;
                    Some(SkyTexture::load_exr(&p).or_else(|m| ctx.err(t.span(), "texture", m))?)
                }
                None => None,
            };
            let intensity = l.scale.as_ref().map_or(1.0, |v| *v.get_ref());
            if !(intensity >= 0.0 && intensity.is_finite()) {
                return ctx.err(
                    l.scale.as_ref().map_or(sl.span(), |v| v.span()),
                    "scale",
                    "must be finite and non-negative",
                );
            }
            Light::Sky(Sky {
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
                intensity,
                rotation: l.rotation.as_ref().map_or(0.0, |v| v.get_ref().to_radians()),
                texture,
            })
        }
        other => {
            return ctx.err(
                l.kind.span(),
                "type",
                format!(
                    "unknown light type `{other}` (expected point, spot, distant, quad, disk, sphere or sky)"
                ),
            );
        }
    })
}

impl Ctx<'_> {
    fn req_s<'b, T>(
        &self,
        v: &'b Option<S<T>>,
        table: &S<impl Sized>,
        key: &str,
        what: &str,
    ) -> Result<&'b S<T>, SceneError> {
        match v {
            Some(v) => Ok(v),
            None => self.err(table.span(), key, format!("missing for {what}")),
        }
    }
}

fn material(ctx: &Ctx, s: &SurfaceDef) -> Result<Material, SceneError> {
    if s.emission.is_some() {
        if let Some(a) = &s.albedo {
            return ctx.err(
                a.span(),
                "albedo",
                "a surface is either diffuse (albedo) or emissive (emission), not both",
            );
        }
        return Ok(Material::Emissive {
            radiance: color(ctx, &s.emission, "emission", Rgb::ZERO)?,
            two_sided: s.two_sided.as_ref().is_some_and(|v| *v.get_ref()),
        });
    }
    let albedo = color(ctx, &s.albedo, "albedo", Rgb::splat(0.5))?;
    if albedo.max_element() > 1.0 {
        return ctx.err(
            s.albedo.as_ref().map(|a| a.span()).unwrap_or(0..0),
            "albedo",
            "must be at most 1 (energy conservation)",
        );
    }
    Ok(Material::Diffuse { albedo })
}

fn build_surface(ctx: &Ctx, ss: &S<SurfaceDef>, out: &mut Vec<(Shape, Material)>) -> Result<(), SceneError> {
    let s = ss.get_ref();
    let kind = s.kind.get_ref().as_str();
    let g = given!(s, center, radius, corner, edge1, edge2, point, normal, file, translate, scale);
    let what = format!("a {kind} surface");
    let m = material(ctx, s)?;
    if matches!(m, Material::Diffuse { .. })
        && let Some(t) = &s.two_sided
    {
        return ctx.err(t.span(), "two_sided", "applies only to emissive surfaces");
    }
    let shape = match kind {
        "sphere" => {
            only(ctx, "sphere", &g, &["center", "radius"])?;
            Shape::Sphere {
                center: finite3(ctx, ctx.req_s(&s.center, ss, "center", &what)?, "center")?,
                radius: positive(ctx, ctx.req_s(&s.radius, ss, "radius", &what)?, "radius")?,
            }
        }
        "quad" => {
            only(ctx, "quad", &g, &["corner", "edge1", "edge2"])?;
            let e1 = finite3(ctx, ctx.req_s(&s.edge1, ss, "edge1", &what)?, "edge1")?;
            let e2 = finite3(ctx, ctx.req_s(&s.edge2, ss, "edge2", &what)?, "edge2")?;
            if !(e1.cross(e2).length() > 0.0) {
                return ctx.err(
                    s.edge2.as_ref().map_or(ss.span(), |v| v.span()),
                    "edge2",
                    "quad has zero area (edges parallel or zero)",
                );
            }
            Shape::Quad {
                corner: finite3(ctx, ctx.req_s(&s.corner, ss, "corner", &what)?, "corner")?,
                edge1: e1,
                edge2: e2,
            }
        }
        "disk" => {
            only(ctx, "disk", &g, &["center", "normal", "radius"])?;
            Shape::Disk {
                center: finite3(ctx, ctx.req_s(&s.center, ss, "center", &what)?, "center")?,
                normal: unit3(ctx, ctx.req_s(&s.normal, ss, "normal", &what)?, "normal")?,
                radius: positive(ctx, ctx.req_s(&s.radius, ss, "radius", &what)?, "radius")?,
            }
        }
        "plane" => {
            only(ctx, "plane", &g, &["point", "normal"])?;
            Shape::Plane {
                point: finite3(ctx, ctx.req_s(&s.point, ss, "point", &what)?, "point")?,
                normal: unit3(ctx, ctx.req_s(&s.normal, ss, "normal", &what)?, "normal")?,
            }
        }
        "mesh" => {
            only(ctx, "mesh", &g, &["file", "translate", "scale"])?;
            let f = ctx.req_s(&s.file, ss, "file", &what)?;
            let path = ctx.path(f, "file")?;
            let translate = s.translate.as_ref().map_or(Ok(Vec3::ZERO), |v| finite3(ctx, v, "translate"))?;
            let scale = s.scale.as_ref().map_or(Ok(1.0), |v| positive(ctx, v, "scale"))?;
            let tris = load_obj(&path).or_else(|m| ctx.err(f.span(), "file", m))?;
            for t in tris {
                out.push((Shape::Triangle { v: t.map(|p| p * scale + translate) }, m));
            }
            return Ok(());
        }
        other => {
            return ctx.err(
                s.kind.span(),
                "type",
                format!("unknown surface type `{other}` (expected sphere, quad, disk, plane or mesh)"),
            );
        }
    };
    out.push((shape, m));
    Ok(())
}

/// Triangles of every model in an OBJ file (faces triangulated).
pub fn load_obj(path: &Path) -> Result<Vec<[Vec3; 3]>, String> {
    let opts =
        tobj::LoadOptions { triangulate: true, single_index: false, ignore_points: true, ignore_lines: true };
    let (models, _) =
        tobj::load_obj(path, &opts).map_err(|e| format!("{}: cannot read OBJ: {e}", path.display()))?;
    let mut tris = Vec::new();
    for m in &models {
        let pos = &m.mesh.positions;
        let idx = &m.mesh.indices;
        if idx.len() % 3 != 0 {
            return Err(format!(
                "{}: model `{}` has a face index count not divisible by 3",
                path.display(),
                m.name
            ));
        }
        for f in idx.chunks_exact(3) {
            let mut v = [Vec3::ZERO; 3];
            for (k, &i) in f.iter().enumerate() {
                let i = i as usize * 3;
                if i + 2 >= pos.len() {
                    return Err(format!(
                        "{}: model `{}` has a vertex index out of range",
                        path.display(),
                        m.name
                    ));
                }
                v[k] = Vec3::new(pos[i], pos[i + 1], pos[i + 2]);
            }
            if v.iter().all(|p| p.is_finite()) && (v[1] - v[0]).cross(v[2] - v[0]).length_squared() > 0.0 {
                tris.push(v);
            }
        }
    }
    if tris.is_empty() {
        return Err(format!("{}: OBJ file has no triangles", path.display()));
    }
    Ok(tris)
}

fn build_volume(ctx: &Ctx, sv: &S<VolumeDef>) -> Result<Medium, SceneError> {
    let v = sv.get_ref();
    if let (Some(_), Some(g)) = (&v.shader, &v.group) {
        return ctx.err(g.span(), "group", "give either `shader` or `group`, not both");
    }
    let shaded = v.shader.is_some() || v.group.is_some();
    if let Some(k) = &v.kind {
        let expected = if shaded { "shaded" } else { "homogeneous" };
        if k.get_ref() != expected {
            return ctx.err(
                k.span(),
                "type",
                format!(
                    "unknown volume type `{}` (expected {expected}{})",
                    k.get_ref(),
                    if shaded { ", since `shader` is given" } else { ", or give `shader`" }
                ),
            );
        }
    }
    if !shaded {
        only(ctx, "homogeneous volume", &given!(v, file, params, majorant_scale), &[])?;
    } else {
        only(
            ctx,
            "shaded volume",
            &given!(
                v,
                sigma_a,
                sigma_s,
                g,
                emission,
                ms_octaves,
                ms_attenuation,
                ms_contribution,
                ms_eccentricity
            ),
            &[],
        )?;
    }
    let has_shape =
        [v.min.is_some(), v.max.is_some(), v.center.is_some(), v.radius.is_some(), v.shape.is_some()];
    let region = if !shaded || has_shape.contains(&true) { Some(volume_region(ctx, sv)?) } else { None };
    if shaded {
        return build_shaded_volume(ctx, sv, region).map(Medium::Shaded);
    }
    let region = region.expect("homogeneous volumes always have a region");
    let g = v.g.as_ref().map_or(0.0, |x| *x.get_ref());
    if !(g > -1.0 && g < 1.0) {
        return ctx.err(
            v.g.as_ref().map_or(sv.span(), |x| x.span()),
            "g",
            format!("must be in (-1, 1), got {g}"),
        );
    }
    Ok(Medium::Homogeneous(HomogeneousMedium {
        region,
        sigma_a: color(ctx, &v.sigma_a, "sigma_a", Rgb::ZERO)?,
        sigma_s: color(ctx, &v.sigma_s, "sigma_s", Rgb::ZERO)?,
        g,
        emission: color(ctx, &v.emission, "emission", Rgb::ZERO)?,
        ms: ms_params(ctx, v)?,
    }))
}

/// The region of a volume: `shape` box (min, max) or sphere (center, radius).
fn volume_region(ctx: &Ctx, sv: &S<VolumeDef>) -> Result<MediumRegion, SceneError> {
    let v = sv.get_ref();
    let shape = v.shape.as_ref().map_or("box", |s| s.get_ref().as_str());
    let what = format!("a {shape} volume");
    Ok(match shape {
        "box" => {
            only(ctx, "box volume", &given!(v, center, radius), &[])?;
            let lo = finite3(ctx, ctx.req_s(&v.min, sv, "min", &what)?, "min")?;
            let hi = finite3(ctx, ctx.req_s(&v.max, sv, "max", &what)?, "max")?;
            if !(hi.cmpgt(lo).all()) {
                return ctx.err(
                    v.max.as_ref().map_or(sv.span(), |x| x.span()),
                    "max",
                    "must exceed min on every axis",
                );
            }
            MediumRegion::Box(crate::geometry::Aabb::new(lo, hi))
        }
        "sphere" => {
            only(ctx, "sphere volume", &given!(v, min, max), &[])?;
            MediumRegion::Sphere {
                center: finite3(ctx, ctx.req_s(&v.center, sv, "center", &what)?, "center")?,
                radius: positive(ctx, ctx.req_s(&v.radius, sv, "radius", &what)?, "radius")?,
            }
        }
        other => {
            return ctx.err(
                v.shape.as_ref().map_or(sv.span(), |x| x.span()),
                "shape",
                format!("unknown volume shape `{other}` (expected box or sphere)"),
            );
        }
    })
}

/// A TOML instance value as a literal (numbers, booleans as 0/1, strings,
/// arrays of those).
fn toml_literal(v: &toml::Value) -> Result<nimbus_lang::ir::Literal, String> {
    use nimbus_lang::ir::Literal;
    Ok(match v {
        toml::Value::Integer(i) => {
            Literal::Int(i32::try_from(*i).map_err(|_| format!("integer {i} is out of range"))?)
        }
        toml::Value::Float(x) => {
            if !x.is_finite() {
                return Err(format!("{x} is not a finite number"));
            }
            Literal::Float(*x as f32)
        }
        toml::Value::Boolean(b) => Literal::Int(i32::from(*b)),
        toml::Value::String(s) => Literal::String(s.clone()),
        toml::Value::Array(a) => Literal::Aggregate(a.iter().map(toml_literal).collect::<Result<_, _>>()?),
        other => return Err(format!("a {} is not a shader value", other.type_str())),
    })
}

/// A `[[volumes]]` table with `shader`: compiles the shader, opens the
/// file (directory only; bound fields load on binding) and builds the
/// volume.
fn build_shaded_volume(
    ctx: &Ctx,
    sv: &S<VolumeDef>,
    region: Option<MediumRegion>,
) -> Result<std::sync::Arc<crate::volume::ShadedVolume>, SceneError> {
    use crate::volume::{ShadedVolume, VolumeOptions, compile};
    let v = sv.get_ref();
    let file = match &v.file {
        Some(f) => {
            let path = ctx.path(f, "file")?;
            let opened = crate::io::open(&path).and_then(|vf| match ctx.levels.get() {
                Some(levels) => crate::field::coarse::coarse_file(vf, |d| levels.level(d)),
                None => Ok(vf),
            });
            match opened {
                Ok(vf) => Some((f, vf)),
                Err(e) => return ctx.err(f.span(), "file", e.to_string()),
            }
        }
        None => None,
    };
    let majorant_scale = match &v.majorant_scale {
        Some(m) => positive(ctx, m, "majorant_scale")?,
        None => 1.0,
    };
    let (sh, name) = match (&v.shader, &v.group) {
        (Some(sh), _) => (sh, sh.get_ref()),
        (None, Some(g)) => (g, g.get_ref()),
        (None, None) => return ctx.err(sv.span(), "shader", "a shaded volume needs `shader` or `group`"),
    };
    let mut ms = None;
    let mut instance = Vec::new();
    let module = if v.group.is_some() {
        let fields = file.as_ref().map_or_else(Vec::new, |(_, f)| group_field_inputs(f));
        let (module, group_ms) = link_group(ctx, sh, v.params.as_ref(), &fields)?;
        ms = Some(group_ms);
        module
    } else {
        if let Some(p) = &v.params {
            for (k, val) in p.get_ref() {
                match toml_literal(val) {
                    Ok(l) => instance.push((k.clone(), l)),
                    Err(e) => return ctx.err(p.span(), "params", format!("`{k}`: {e}")),
                }
            }
        }
        let module = if compile::is_library_name(name) {
            compile::compile_library(name)
        } else {
            let path = ctx.path(sh, "shader")?;
            compile::compile_path(&path)
        };
        match module {
            Ok(m) => m,
            Err(e) => return ctx.err(sh.span(), "shader", e),
        }
    };
    let opts = VolumeOptions { name: name.clone(), region, majorant_scale, ms, ..VolumeOptions::default() };
    match ShadedVolume::new(&module, &instance, file.as_ref().map(|(_, f)| f), &opts) {
        Ok(vol) => Ok(std::sync::Arc::new(vol)),
        Err(e) => {
            // Blame the key the message is about.
            let (span, key) = if e.contains("parameter `") && !e.contains("field '") {
                (v.params.as_ref().map_or(sh.span(), |p| p.span()), "params")
            } else if let Some((f, _)) = &file {
                (f.span(), "file")
            } else {
                (sh.span(), if v.group.is_some() { "group" } else { "shader" })
            };
            ctx.err(span, key, e)
        }
    }
}

/// The fields of a volume file as group inputs, under the names
/// [`crate::volume::ShadedVolume`] binds by: the attribute, and the field
/// name when it differs.
fn group_field_inputs(f: &crate::io::VolumeFile) -> Vec<nimbus_lang::group::FieldInput> {
    let mut out: Vec<nimbus_lang::group::FieldInput> = Vec::new();
    for d in f.fields() {
        for n in [&d.attribute, &d.name] {
            if !out.iter().any(|x| &x.name == n) {
                out.push(nimbus_lang::group::FieldInput { name: n.clone(), components: d.components as u32 });
            }
        }
    }
    out
}

/// Links the `.group` file `g` (relative to the scene) with the scene's
/// `params` (keys `layer.param`) as instance values, binding `fields` by
/// name, optimized. Returns the linked module and the root layer's
/// multiple-scattering controls (its `ms_*` instance values, else the
/// seed's defaults: linking folds them, so the renderer reads them here).
fn link_group(
    ctx: &Ctx,
    g: &S<String>,
    params: Option<&S<toml::Table>>,
    fields: &[nimbus_lang::group::FieldInput],
) -> Result<(nimbus_lang::ir::Module, MsParams), SceneError> {
    use nimbus_lang::group::{self, InstanceValue, LibraryResolver, LinkOptions, ParamValue};
    let path = ctx.path(g, "group")?;
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => return ctx.err(g.span(), "group", format!("cannot read {}: {e}", path.display())),
    };
    let mut sm = nimbus_lang::span::SourceMap::new();
    let id = match sm.add(path.display().to_string(), text) {
        Ok(id) => id,
        Err(e) => return ctx.err(g.span(), "group", e.to_string()),
    };
    let (parsed, diags) = group::parse(&sm, id);
    let Some(mut grp) = parsed.filter(|_| !diags.iter().any(|d| d.is_error())) else {
        return ctx.err(g.span(), "group", nimbus_lang::report::render(&diags, &sm, false));
    };
    if let Some(p) = params {
        for (key, val) in p.get_ref() {
            let Some((layer, param)) = key.split_once('.') else {
                return ctx.err(p.span(), "params", format!("`{key}`: group params are named `layer.param`"));
            };
            let Some(l) = grp.layers.iter_mut().find(|l| l.name == layer) else {
                return ctx.err(p.span(), "params", format!("`{key}`: the group has no layer `{layer}`"));
            };
            let value = match toml_literal(val).map(|lit| literal_scalars(&lit)) {
                Ok(Some(v)) => v,
                Ok(None) => {
                    return ctx.err(p.span(), "params", format!("`{key}`: mixed value types"));
                }
                Err(e) => return ctx.err(p.span(), "params", format!("`{key}`: {e}")),
            };
            l.values.retain(|v| v.param != param);
            l.values.push(InstanceValue {
                param: param.to_string(),
                declared: None,
                value,
                span: nimbus_lang::span::Span::DUMMY,
            });
        }
    }
    let root_ms = grp.layers.last().map(|root| {
        let get = |name: &str| -> Result<Option<f32>, String> {
            Ok(root.values.iter().find(|v| v.param == name).and_then(|v| match &v.value {
                ParamValue::Floats(x) if x.len() == 1 => Some(x[0]),
                ParamValue::Ints(x) if x.len() == 1 => Some(x[0] as f32),
                _ => None,
            }))
        };
        crate::volume::ms_params_from(get)
    });
    let ms = match root_ms.unwrap_or(Ok(MsParams::default())) {
        Ok(ms) => ms,
        Err(e) => return ctx.err(g.span(), "group", e),
    };
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut resolver = LibraryResolver::new(&mut sm, base);
    let opts = LinkOptions { fields: fields.to_vec(), optimize: true };
    match group::link(&grp, &opts, &mut |req| resolver.resolve(req)) {
        Ok(linked) => Ok((linked.module, ms)),
        Err(diags) => ctx.err(g.span(), "group", nimbus_lang::report::render(&diags, &sm, false)),
    }
}

/// The scalars of a TOML-made literal as a group instance value: strings,
/// or numbers (integers only if every number is one, since a group's
/// float param accepts them). `None` when strings and numbers mix.
fn literal_scalars(l: &nimbus_lang::ir::Literal) -> Option<nimbus_lang::group::ParamValue> {
    use nimbus_lang::group::ParamValue;
    use nimbus_lang::ir::Literal;
    #[derive(Default)]
    struct Scalars {
        numbers: Vec<f32>,
        ints: Vec<i32>,
        all_int: bool,
        strings: Vec<String>,
    }
    fn walk(l: &Literal, s: &mut Scalars) {
        match l {
            Literal::Int(i) => {
                s.ints.push(*i);
                s.numbers.push(*i as f32);
            }
            Literal::Float(x) => {
                s.all_int = false;
                s.numbers.push(*x);
            }
            Literal::String(x) => s.strings.push(x.clone()),
            Literal::Aggregate(items) => items.iter().for_each(|i| walk(i, s)),
            Literal::Triple(_) | Literal::Matrix(_) | Literal::NullClosure => s.all_int = false,
        }
    }
    let mut s = Scalars { all_int: true, ..Scalars::default() };
    walk(l, &mut s);
    match (s.numbers.is_empty(), s.strings.is_empty()) {
        (false, true) if s.all_int => Some(ParamValue::Ints(s.ints)),
        (false, true) => Some(ParamValue::Floats(s.numbers)),
        (true, false) => Some(ParamValue::Strings(s.strings)),
        _ => None,
    }
}

/// The multiple-scattering controls of a homogeneous volume: octaves in
/// 1..=64, attenuation, contribution and eccentricity in [0, 1].
fn ms_params(ctx: &Ctx, v: &VolumeDef) -> Result<MsParams, SceneError> {
    let mut ms = MsParams::default();
    if let Some(n) = &v.ms_octaves {
        ms.octaves = int_in(ctx, n, "ms_octaves", 1, 64)? as u32;
    }
    for (key, val, dst) in [
        ("ms_attenuation", &v.ms_attenuation, &mut ms.attenuation),
        ("ms_contribution", &v.ms_contribution, &mut ms.contribution),
        ("ms_eccentricity", &v.ms_eccentricity, &mut ms.eccentricity),
    ] {
        if let Some(x) = val {
            let f = *x.get_ref();
            if !(0.0..=1.0).contains(&f) {
                return ctx.err(x.span(), key, format!("must be in [0, 1], got {f}"));
            }
            *dst = f;
        }
    }
    Ok(ms)
}
