//! The scene file stage: the TOML schema, its parsing and its errors.
//!
//! This stage owns what a scene file *says*; [`crate::build`] turns it into
//! the render-ready [`crate::build::Scene`]. It imports nothing of the
//! stages after it.
//!
//! Parsing is two-stage: serde deserialises the file into the `*Def` types
//! (every table `deny_unknown_fields`, every value [`Spanned`] so later
//! checks can name the line), then `crate::build` validates values, resolves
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
//! quality = "draft"          # preset: preview | draft | production | reference (see `crate::settings::quality`)
//! target_error = 0.02        # adaptive: stop pixels at this relative error (see `crate::film::adaptive`)
//! min_spp = 16               # adaptive: first pass
//! max_spp = 1024             # adaptive / time limit: cap (adaptive default: spp)
//! time_limit = 60            # seconds: progressive whole passes until time runs out
//! frame = 12                 # the frame `$F`, `$F4`, `####` in any path resolve to (see `frames`)
//!
//! [output]
//! exr = "out.exr"            # beauty RGBA + AOVs
//! png = "out.png"            # sRGB quick look
//! half = false               # f16 EXR channels
//! denoise = false            # OIDN-denoised beauty; the noisy one kept as the `noisy` layer (see `output::denoise`)
//! depth = false              # the depth, volume_depth and opacity AOVs (see `crate::transport::depth`)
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
//! group = "key"              # light group (any type, the sky too): EXR layer `light_key` (see `crate::build::groups`)
//!
//! [[surfaces]]               # type = sphere | quad | disk | plane | mesh
//! type = "plane"
//! point = [0, 0, 0]
//! normal = [0, 1, 0]
//! albedo = 0.5               # Lambertian; or emission = <colour> (emissive)
//!
//! [[surfaces]]               # a mesh: an OBJ `file`, or inline `points` + `triangles` (exactly one)
//! type = "mesh"
//! points = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
//! triangles = [[0, 1, 2]]    # 0-based indices into points; zero-area triangles are dropped
//! translate = [0, 0, 0]      # applied as p * scale + translate (file or inline)
//! scale = 1.0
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
//! light_group = "fire"       # light group of its emission (any volume; `group` is a shaded volume's shader group)
//! ```
//!
//! Shaded volumes (see [`crate::media::volume`]):
//!
//! ```toml
//! [[volumes]]                # type = "shaded" (implied by `shader`)
//! shader = "root_volume"     # library shader name, or a path to a .osl file
//! file = "smoke.vdb"         # optional; its fields bind to params by name
//! params = { density_scale = 20.0, anisotropy = 0.5 }   # instance values
//! majorant_scale = 1.0       # multiplies the majorants
//! velocity = "vel"           # velocity motion blur: a vector grid of `file` (VDB Tree_vec3s, Field3D vector layer)
//! velocity_scale = 1.0       # multiplies the velocities (finite; default 1)
//! transform = [1, 0, 0, 2,  0, 1, 0, 0,  0, 0, 1, 0,  0, 0, 0, 1]   # object-to-world of the file's fields
//! fields = { density = "smoke_density" }   # parameter = field of `file` (default: by the same name)
//! # shape/min/max/center/radius: required without `file`; clip with it (in world space)
//! ```
//!
//! `transform` (see `crate::build::volume_file`) needs `file`: 16
//! numbers, a row-major 4x4 matrix in the column-vector convention
//! (`world = M * p`, translation in elements 3, 7, 11; the last row must be
//! `0 0 0 1`; finite and invertible), or time-sampled for transform motion
//! blur, `transform = [{ time = -0.25, matrix = [16 numbers] }, { time =
//! 0.25, matrix = [...] }]`, times strictly increasing in the units of
//! `[camera] shutter` (matrices interpolated element-wise, clamped outside,
//! as field mappings are). Every field's local-to-world becomes `T(t) *
//! M(t)` (over the union of both curves' times); matrix, null and frustum
//! mappings alike. A velocity grid's vectors are mapped by the linear part
//! of `T(0)`. An identity transform is no transform (bit-identical).
//!
//! `fields` binds a parameter (of the shader, or the unconnected
//! parameter name of a group's layers) to a differently named field of
//! `file`, named as `velocity` names its grid (`name:attribute`, the
//! attribute or the name); that parameter then reads no field of its own
//! name. Every field must exist in the file and every key must be a
//! parameter that reads it.
//!
//! Velocity blur (see [`crate::media::volume::velocity`]): over `[camera]
//! shutter`, at a ray's time `t` every bound field is read at
//! `x - velocity_scale * v(x) * t` (Eulerian, first order, as Arnold and
//! Cycles; `v` in world units per unit of scene time, time 0 the frame's
//! own). A Houdini cache's `vel` is in units per second: with a shutter in
//! frames use `velocity_scale = 1/fps`, e.g. `shutter = [-0.25, 0.25]` and
//! `velocity_scale = 0.041667` at 24 fps. A zero-width shutter renders the
//! fields unmoved.
//!
//! or, instead of `shader`, `group = "file.group"` (a shader group, see
//! `nimbus_lang::group`; its fields bind by name the same way).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub(crate) mod checks;
pub mod frames;

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::math::Rgb;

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

// ---------------------------------------------------------------- file types

pub(crate) type S<T> = Spanned<T>;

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
pub(crate) struct FileDef {
    pub(crate) render: Option<RenderDef>,
    pub(crate) output: Option<OutputDef>,
    pub(crate) camera: Option<S<CameraDef>>,
    #[serde(default)]
    pub(crate) lights: Vec<S<LightDef>>,
    #[serde(default)]
    pub(crate) surfaces: Vec<S<SurfaceDef>>,
    #[serde(default)]
    pub(crate) volumes: Vec<S<VolumeDef>>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RenderDef {
    pub(crate) resolution: Option<S<[i64; 2]>>,
    pub(crate) spp: Option<S<i64>>,
    pub(crate) seed: Option<S<i64>>,
    pub(crate) threads: Option<S<i64>>,
    pub(crate) method: Option<S<String>>,
    pub(crate) march_step: Option<S<f32>>,
    pub(crate) march_step_voxels: Option<S<f32>>,
    pub(crate) shadow: Option<S<String>>,
    pub(crate) shadow_step: Option<S<f32>>,
    pub(crate) equiangular: Option<bool>,
    pub(crate) media_lights: Option<bool>,
    pub(crate) ms: Option<S<String>>,
    pub(crate) alpha: Option<S<String>>,
    pub(crate) strategy: Option<S<String>>,
    pub(crate) max_surface_bounces: Option<S<i64>>,
    pub(crate) max_volume_bounces: Option<S<i64>>,
    pub(crate) rr_depth: Option<S<i64>>,
    pub(crate) tile_size: Option<S<i64>>,
    pub(crate) quality: Option<S<String>>,
    pub(crate) target_error: Option<S<f32>>,
    pub(crate) min_spp: Option<S<i64>>,
    pub(crate) max_spp: Option<S<i64>>,
    pub(crate) time_limit: Option<S<f32>>,
    pub(crate) frame: Option<S<i64>>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct OutputDef {
    pub(crate) exr: Option<S<String>>,
    pub(crate) png: Option<S<String>>,
    pub(crate) half: Option<bool>,
    pub(crate) denoise: Option<bool>,
    /// The `depth`, `volume_depth` and `opacity` AOVs.
    pub(crate) depth: Option<bool>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(crate) struct CameraDef {
    pub(crate) position: S<[f32; 3]>,
    pub(crate) look_at: S<[f32; 3]>,
    pub(crate) up: Option<S<[f32; 3]>>,
    pub(crate) fov: Option<S<f32>>,
    pub(crate) aperture_radius: Option<S<f32>>,
    pub(crate) focus_distance: Option<S<f32>>,
    pub(crate) shutter: Option<S<[f32; 2]>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(crate) struct LightDef {
    #[serde(rename = "type")]
    pub(crate) kind: S<String>,
    pub(crate) position: Option<S<[f32; 3]>>,
    pub(crate) intensity: Option<S<Color>>,
    pub(crate) direction: Option<S<[f32; 3]>>,
    pub(crate) cone_angle: Option<S<f32>>,
    pub(crate) falloff: Option<S<f32>>,
    pub(crate) irradiance: Option<S<Color>>,
    pub(crate) angular_diameter: Option<S<f32>>,
    pub(crate) radiance: Option<S<Color>>,
    pub(crate) corner: Option<S<[f32; 3]>>,
    pub(crate) edge1: Option<S<[f32; 3]>>,
    pub(crate) edge2: Option<S<[f32; 3]>>,
    pub(crate) center: Option<S<[f32; 3]>>,
    pub(crate) normal: Option<S<[f32; 3]>>,
    pub(crate) radius: Option<S<f32>>,
    pub(crate) two_sided: Option<S<bool>>,
    pub(crate) texture: Option<S<String>>,
    pub(crate) rotation: Option<S<f32>>,
    pub(crate) scale: Option<S<f32>>,
    /// The light group its contributions are filed under (any type).
    pub(crate) group: Option<S<String>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(crate) struct SurfaceDef {
    #[serde(rename = "type")]
    pub(crate) kind: S<String>,
    pub(crate) center: Option<S<[f32; 3]>>,
    pub(crate) radius: Option<S<f32>>,
    pub(crate) corner: Option<S<[f32; 3]>>,
    pub(crate) edge1: Option<S<[f32; 3]>>,
    pub(crate) edge2: Option<S<[f32; 3]>>,
    pub(crate) point: Option<S<[f32; 3]>>,
    pub(crate) normal: Option<S<[f32; 3]>>,
    pub(crate) file: Option<S<String>>,
    /// An inline mesh's vertices (instead of `file`).
    pub(crate) points: Option<S<Vec<[f32; 3]>>>,
    /// An inline mesh's triangles: 0-based indices into `points`.
    pub(crate) triangles: Option<S<Vec<[i64; 3]>>>,
    pub(crate) translate: Option<S<[f32; 3]>>,
    pub(crate) scale: Option<S<f32>>,
    pub(crate) albedo: Option<S<Color>>,
    pub(crate) emission: Option<S<Color>>,
    pub(crate) two_sided: Option<S<bool>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(crate) struct VolumeDef {
    #[serde(rename = "type")]
    pub(crate) kind: Option<S<String>>,
    pub(crate) shape: Option<S<String>>,
    pub(crate) min: Option<S<[f32; 3]>>,
    pub(crate) max: Option<S<[f32; 3]>>,
    pub(crate) center: Option<S<[f32; 3]>>,
    pub(crate) radius: Option<S<f32>>,
    pub(crate) sigma_a: Option<S<Color>>,
    pub(crate) sigma_s: Option<S<Color>>,
    pub(crate) g: Option<S<f32>>,
    pub(crate) emission: Option<S<Color>>,
    pub(crate) ms_octaves: Option<S<i64>>,
    pub(crate) ms_attenuation: Option<S<f32>>,
    pub(crate) ms_contribution: Option<S<f32>>,
    pub(crate) ms_eccentricity: Option<S<f32>>,
    /// A library shader name or a path to a `.osl` file.
    pub(crate) shader: Option<S<String>>,
    /// Reserved: a shader group file (wired by the group linker).
    pub(crate) group: Option<S<String>>,
    /// Instance parameter values.
    pub(crate) params: Option<S<toml::Table>>,
    /// A volume file whose fields bind to shader parameters by name.
    pub(crate) file: Option<S<String>>,
    /// Multiplies the shaded volume's majorants.
    pub(crate) majorant_scale: Option<S<f32>>,
    /// Velocity motion blur: a vector grid of `file`.
    pub(crate) velocity: Option<S<String>>,
    /// Multiplies the velocities (default 1).
    pub(crate) velocity_scale: Option<S<f32>>,
    /// Object-to-world transform of `file`'s fields: 16 numbers or
    /// `{ time, matrix }` samples (checked in `crate::build`).
    pub(crate) transform: Option<S<toml::Value>>,
    /// Explicit field bindings: parameter name -> field of `file`.
    pub(crate) fields: Option<S<toml::Table>>,
    /// The light group its emission is filed under.
    pub(crate) light_group: Option<S<String>>,
}

/// A scene file's text and where it came from: what an error needs to
/// name its line. After `--set` the text is the re-serialised document.
pub(crate) struct Source {
    pub(crate) file: PathBuf,
    pub(crate) text: String,
    /// The file's folder: paths in the file resolve against it.
    pub(crate) dir: PathBuf,
    /// Spans refer to re-serialised text after `--set`: no line numbers.
    pub(crate) overridden: bool,
    /// The frame paths resolve for ([`frames`]); set by the build once
    /// the command line and `[render] frame` are known.
    pub(crate) frame: Option<i64>,
}

impl Source {
    fn line_of(&self, offset: usize) -> Option<usize> {
        if self.overridden {
            return None;
        }
        Some(self.text[..offset.min(self.text.len())].bytes().filter(|&b| b == b'\n').count() + 1)
    }

    pub(crate) fn err<T>(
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

    /// An input file's path, resolved next to the scene file and for the
    /// frame; it must exist.
    pub(crate) fn path(&self, p: &S<String>, key: &str) -> Result<PathBuf, SceneError> {
        let path = self.output_path(p, key)?;
        if !path.is_file() {
            return match self.frame.filter(|_| frames::has_frame_tokens(p.get_ref())) {
                Some(f) => {
                    self.err(p.span(), key, format!("file not found for frame {f}: {}", path.display()))
                }
                None => self.err(p.span(), key, format!("file not found: {}", path.display())),
            };
        }
        Ok(path)
    }

    /// A path resolved next to the scene file and for the frame, which
    /// need not exist (an output).
    pub(crate) fn output_path(&self, p: &S<String>, key: &str) -> Result<PathBuf, SceneError> {
        match frames::resolve(p.get_ref(), self.frame) {
            Ok(r) => Ok(self.dir.join(r)),
            Err(m) => self.err(p.span(), key, m),
        }
    }
}

/// Parses scene text as if read from `path` (paths resolve next to it),
/// with the `--set` overrides `set` applied: the file's definitions and
/// the source their spans refer to.
pub(crate) fn read(path: &Path, text: &str, set: &[String]) -> Result<(Source, FileDef), SceneError> {
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut ctx =
        Source { file: path.to_path_buf(), text: text.to_string(), dir, overridden: false, frame: None };
    let def: FileDef = toml::from_str(text).map_err(|e| toml_error(&ctx, &e))?;
    if set.is_empty() {
        return Ok((ctx, def));
    }
    // Apply `--set` to the document, then re-parse it: the original text
    // was valid (errors there name their lines), so anything that fails now
    // is due to an override and is reported by key.
    let mut doc: toml::Table = toml::from_str(text).map_err(|e| toml_error(&ctx, &e))?;
    for s in set {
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
    ctx.text = new_text;
    ctx.overridden = true;
    let def: FileDef = toml::from_str(&ctx.text).map_err(|e| {
        let mut err = toml_error(&ctx, &e);
        err.message = format!("{} (after --set overrides)", err.message);
        err
    })?;
    Ok((ctx, def))
}

fn toml_error(ctx: &Source, e: &toml::de::Error) -> SceneError {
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
