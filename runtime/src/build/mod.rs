//! The build stage: a scene file's definitions ([`crate::scene_file`])
//! become the render-ready [`Scene`]: settings, camera, shapes in a BVH,
//! lights with their power-based selection, media (homogeneous and shaded
//! volumes, their fields loaded and bound) and the prepared
//! multiple-scattering tables ([`ms_octaves`]).
//!
//! [`build`] validates values, resolves paths relative to the scene file,
//! loads meshes, textures and volume files. Every error is a
//! [`SceneError`] naming the file, the line and the key. Lights are built
//! in [`lights`], surfaces in [`surfaces`], volumes in [`volumes`].

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod groups;
mod lights;
pub mod ms_octaves;
mod surfaces;
mod volume_file;
mod volumes;

pub use groups::LightGroups;
pub use surfaces::load_obj;

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::bvh::Bvh;
use crate::camera::Camera;
use crate::geometry::{Aabb, Ray};
use crate::light_select::LightSelect;
use crate::lights::Light;
use crate::math::Rgb;
use crate::media::Medium;
use crate::sampler::MAX_SPP;
use crate::scene_file::checks::{finite3, int_in, one_of, positive};
use crate::scene_file::{self, FileDef, SceneError, Source};
use crate::settings::{
    AlphaMethod, Crop, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE, Method, MsMode, RenderSettings, ShadowMethod,
    Strategy,
};
use crate::shapes::{Hit, Shape};
use lights::build_light;
use surfaces::build_surface;
use volumes::{build_volume, voxel_size};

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
    /// [`MsParams`] (prepared at load; [`crate::transport::ms`]).
    pub ms_octaves: Vec<ms_octaves::Octaves>,
    /// Light selection by power ([`crate::light_select`]): over every
    /// light, and over the local lights (the ray estimator).
    pub select_all: LightSelect,
    pub select_local: LightSelect,
    /// Identifies the image this scene renders ([`render_id`]): crops
    /// merge only with crops of the same id.
    pub render_id: u64,
    /// The light groups ([`groups`]; none unless the file names one).
    pub light_groups: LightGroups,
    /// `[output] depth`: the camera ray's depth and opacity AOVs
    /// ([`crate::transport::depth`]).
    pub depth_aovs: bool,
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
        let ms_octaves = ms_octaves::prepare(&media);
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
            render_id: 0,
            light_groups: LightGroups::default(),
            depth_aovs: false,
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
    pub quality: Option<crate::settings::quality::Quality>,
    /// `--target-error`, `--min-spp`, `--max-spp`, `--time-limit`.
    pub target_error: Option<f32>,
    pub min_spp: Option<u32>,
    pub max_spp: Option<u32>,
    pub time_limit: Option<f32>,
    /// Load every volume file's fields at a coarse level
    /// (`crate::io::coarse`): a fixed level, or per field the level
    /// whose voxels are about a pixel. `None`: as stored.
    pub field_level: Option<crate::io::coarse::LevelChoice>,
    /// Without `resolution`: scale the file's resolution down (keeping the
    /// aspect) so that its longer side is at most this.
    pub max_side: Option<u32>,
    /// `--frame`: replaces `[render] frame`.
    pub frame: Option<i64>,
    /// `--crop`: render only this window (checked against the resolution).
    pub crop: Option<Crop>,
    /// `--denoise`: replaces `[output] denoise` when set.
    pub denoise: bool,
}

impl Overrides {
    fn apply_sampling(&self, s: &mut crate::settings::sampling::Sampling) {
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

/// The building context: the file's source (for errors) and what the
/// build has learnt on the way.
struct Ctx {
    src: Source,
    /// The field level policy, set once the camera is known.
    levels: std::cell::Cell<Option<crate::io::coarse::LevelPolicy>>,
    /// The camera's shutter, set once the camera is built (velocity blur
    /// reaches over it).
    shutter: std::cell::Cell<[f32; 2]>,
}

/// A building context reads as its source: `ctx.err(...)`, `ctx.path(...)`.
impl std::ops::Deref for Ctx {
    type Target = Source;
    fn deref(&self) -> &Source {
        &self.src
    }
}

/// Largest frame number accepted (`[render] frame`, `--frame`).
pub const MAX_FRAME: i64 = 1_000_000_000;

/// `c`, when it lies inside the image and the sampling is fixed: adaptive
/// sampling decides by a floor over the whole image, and a time limit by
/// the whole image's speed, so neither gives a crop the whole render's
/// pixels.
fn check_crop(ctx: &Ctx, c: Crop, st: &RenderSettings) -> Result<Crop, SceneError> {
    let err = |message: String| SceneError {
        file: ctx.file.to_path_buf(),
        line: None,
        key: Some("--crop".into()),
        message,
    };
    if !c.fits(st.width, st.height) {
        return Err(err(format!("the crop {c} is outside the {}x{} image", st.width, st.height)));
    }
    if st.sampling.target_error.is_some() || st.sampling.time_limit.is_some() {
        return Err(err(
            "a crop needs a fixed sample count: adaptive sampling and time limits depend on the whole image"
                .into(),
        ));
    }
    Ok(c)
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
    let (mut src, def) = scene_file::read(path, text, &ov.set)?;
    let file_frame = def.render.as_ref().and_then(|r| r.frame.as_ref());
    src.frame = match (ov.frame, file_frame) {
        (Some(f), _) => Some(f),
        (None, Some(f)) => Some(int_in(&src, f, "frame", -MAX_FRAME, MAX_FRAME)?),
        (None, None) => None,
    };
    build(&Ctx { src, levels: Default::default(), shutter: Default::default() }, def, ov)
}

fn build(ctx: &Ctx, def: FileDef, ov: &Overrides) -> Result<Scene, SceneError> {
    let mut st = RenderSettings::default();
    if let Some(r) = &def.render {
        if let Some(q) = &r.quality {
            let Some(q) = crate::settings::quality::Quality::parse(q.get_ref()) else {
                return ctx.err(
                    q.span(),
                    "quality",
                    format!(
                        "unknown quality `{}` (expected {})",
                        q.get_ref(),
                        crate::settings::quality::Quality::names()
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
            let side = MAX_IMAGE_SIDE as i64;
            if w < 1 || h < 1 || w > side || h > side {
                return ctx.err(
                    res.span(),
                    "resolution",
                    format!("image size must be between 1x1 and {side}x{side}, got {w}x{h}"),
                );
            }
            if w * h > MAX_IMAGE_PIXELS as i64 {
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
        st.exr = o.exr.as_ref().map(|p| ctx.output_path(p, "exr")).transpose()?;
        st.png = o.png.as_ref().map(|p| ctx.output_path(p, "png")).transpose()?;
        st.half = o.half.unwrap_or(false);
        st.denoise = o.denoise.unwrap_or(false);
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
        // `-o` takes frame tokens too, resolved in place (not next to the
        // scene): `-o out.$F4.exr` with `--frames`.
        let p =
            scene_file::frames::resolve(&p.to_string_lossy(), ctx.frame).map(PathBuf::from).map_err(|m| {
                SceneError { file: ctx.file.to_path_buf(), line: None, key: Some("-o".into()), message: m }
            })?;
        if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
            st.png = Some(p);
        } else {
            st.exr = Some(p);
        }
    }
    st.frame = ctx.frame;
    st.denoise |= ov.denoise;
    if let Some(c) = ov.crop {
        st.crop = Some(check_crop(ctx, c, &st)?);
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

    ctx.shutter.set(camera.shutter);
    let mut lights = Vec::new();
    for l in &def.lights {
        lights.push(build_light(ctx, l)?);
    }
    let mut surfaces = Vec::new();
    for s in &def.surfaces {
        build_surface(ctx, s, &mut surfaces)?;
    }
    let fov = c.fov.as_ref().map_or(40.0, |v| *v.get_ref());
    ctx.levels.set(ov.field_level.map(|choice| crate::io::coarse::LevelPolicy {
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
    let light_groups = groups::assign(
        ctx,
        &def.lights.iter().map(|l| l.get_ref().group.as_ref()).collect::<Vec<_>>(),
        &def.volumes.iter().map(|v| v.get_ref().light_group.as_ref()).collect::<Vec<_>>(),
    )?;
    let mut scene = Scene::new(st, camera, surfaces, lights, media);
    scene.light_groups = light_groups;
    scene.depth_aovs = def.output.as_ref().and_then(|o| o.depth).unwrap_or(false);
    scene.render_id = render_id(&ctx.text, &scene.settings);
    Ok(scene)
}

/// A hash (FNV-1a) of what decides the image: the scene text as parsed
/// (after `--set`) and the final settings, less what only says where or
/// how fast it is made (the crop, the outputs, the thread count). Two
/// renders with the same id give the same pixels; `nimbus merge` refuses
/// crops whose ids differ.
pub fn render_id(text: &str, st: &RenderSettings) -> u64 {
    let image_settings = RenderSettings {
        crop: None,
        exr: None,
        png: None,
        half: false,
        denoise: false,
        threads: 0,
        ..st.clone()
    };
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes().chain(format!("{image_settings:?}").into_bytes()) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}
