//! USD stage input: a shot's stage (`.usda`, `.usdc`, `.usdz`, `.usd`)
//! translated, one frame at a time, into Nimbus's scene document, the
//! same TOML a scene file holds (`nimbus_runtime::scene_file`), which the
//! scene build then reads as it reads a file.
//!
//! The stage is read with `openusd`, a pure-Rust USD library that composes
//! the stage (sublayers, references, payloads, variants, inherits) as
//! Pixar's does; see `docs/usd.md` for the choice and the whole mapping.
//!
//! What is read ([`translate`]):
//! - `Volume` with its `field:` assets and bound material ([`volumes`]);
//! - `DistantLight`, `SphereLight`, `RectLight`, `DiskLight`, `DomeLight`
//!   ([`lights`], with the UsdLux units);
//! - `Camera` ([`camera`]), the `RenderSettings` and sidecar ([`settings`]);
//! - `Sphere`, `Cube`, `Plane`, `Mesh` ([`surfaces`]);
//! - the stage's `upAxis` (a Z-up stage is turned to Nimbus's Y-up) and
//!   `timeCodesPerSecond`.
//!
//! Invariants:
//! - a stage and a scene file that say the same numbers build the same
//!   scene bit for bit (`document`'s number rule);
//! - every prim is either translated, a container Nimbus walks through
//!   (`Xform`, `Scope`, materials, shaders, field assets, render prims),
//!   or reported once, by path, as not rendered: nothing is dropped
//!   silently;
//! - an error names the stage file and the prim or attribute
//!   (`</World/Cloud/density>.filePath`).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod read;
mod document;
mod lights;
mod camera;
mod volumes;
mod surfaces;
mod settings;

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3};
use nimbus_runtime::scene_file::SceneError;
use openusd::usd::{PrimPredicate, Stage};

pub use document::Origin;
use read::{Reader, type_name};

/// Whether `path` names a USD stage (by its extension).
pub fn is_stage(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "usd" | "usda" | "usdc" | "usdz"))
}

/// A stage as a scene document at one time.
#[derive(Clone, Debug)]
pub struct Translation {
    /// The stage file.
    pub stage: PathBuf,
    /// The scene document (TOML; paths absolute or relative to the stage).
    pub text: String,
    /// Where each `[[lights]]`, `[[surfaces]]` and `[[volumes]]` entry
    /// came from, in document order.
    pub origins: Vec<Origin>,
    /// What the stage says that is not rendered, one line each, naming
    /// the prim.
    pub warnings: Vec<String>,
    /// The stage's authored frame range (`startTimeCode`, `endTimeCode`).
    pub time_range: Option<(f64, f64)>,
    /// The time code the values were read at (`None`: default values).
    pub time: Option<f64>,
    pub meters_per_unit: f64,
    pub up_axis: String,
}

impl Translation {
    /// An error the scene build found in [`Translation::text`], restated
    /// to name the stage's prim instead of the generated text's line.
    pub fn explain(&self, e: SceneError) -> SceneError {
        document::explain(&self.stage, &self.text, &self.origins, e)
    }
}

/// What the translation needs from the command line: the frame (the time
/// code values are read at) and the image size (for the camera's aperture
/// fit), when given.
#[derive(Clone, Copy, Debug, Default)]
pub struct Request {
    pub frame: Option<i64>,
    pub resolution: Option<(u32, u32)>,
}

/// Container and support prims: walked through, never reported.
const WALKED: &[&str] = &[
    "",
    "Xform",
    "Scope",
    "Material",
    "Shader",
    "NodeGraph",
    "OpenVDBAsset",
    "Field3DAsset",
    "RenderSettings",
    "RenderProduct",
    "RenderVar",
    "RenderPass",
    "GeomSubset",
];

/// Reads the stage at `stage` for `req.frame` (else its `startTimeCode`,
/// when authored, else default values) into a scene document.
pub fn translate(stage: &Path, req: Request) -> Result<Translation, SceneError> {
    let err = |message: String| SceneError { file: stage.to_path_buf(), line: None, key: None, message };
    let name = stage.to_str().ok_or_else(|| err("the stage's path is not UTF-8".into()))?;
    if !stage.is_file() {
        return Err(err("cannot read the stage: no such file".into()));
    }
    let s = Stage::open(name).map_err(|e| {
        let e = format!("{e:#}");
        // openusd 0.6 cannot read asset-valued time samples in text layers.
        let hint = if e.contains("AssetRef") {
            "; openusd 0.6 reads time-sampled asset paths from .usdc but not .usda: save this layer as \
             .usdc (for example `usdcat in.usda -o in.usdc`)"
        } else {
            ""
        };
        err(format!("cannot open the stage: {e}{hint}"))
    })?;
    let meta_f64 = |key: &str| match s.stage_metadata(key) {
        Ok(Some(openusd::sdf::Value::Double(v))) => Some(v),
        Ok(Some(openusd::sdf::Value::Float(v))) => Some(v.into()),
        _ => None,
    };
    let time_range = meta_f64("startTimeCode").map(|a| (a, meta_f64("endTimeCode").unwrap_or(a)));
    let time = req.frame.map(|f| f as f64).or(time_range.map(|r| r.0));
    let up_axis = match s.stage_metadata("upAxis") {
        Ok(Some(openusd::sdf::Value::Token(t))) => t.as_str().to_string(),
        _ => "Y".to_string(),
    };
    let up = match up_axis.as_str() {
        "Y" => DMat4::IDENTITY,
        "Z" => DMat4::from_cols(
            DVec3::X.extend(0.0),
            (-DVec3::Z).extend(0.0),
            DVec3::Y.extend(0.0),
            glam::DVec4::W,
        ),
        other => return Err(err(format!("unknown upAxis `{other}` (expected Y or Z)"))),
    };
    let meters_per_unit = meta_f64("metersPerUnit").unwrap_or(0.01);
    let tcps = meta_f64("timeCodesPerSecond").filter(|&v| v > 0.0).unwrap_or(24.0);
    let r = Reader { stage: s, file: stage.to_path_buf(), time, up, warnings: RefCell::new(Vec::new()) };

    let mut paths = Vec::new();
    r.stage
        .traverse(PrimPredicate::DEFAULT, |p| paths.push(p.clone()))
        .map_err(|e| err(format!("cannot traverse the stage: {e:#}")))?;
    let mut doc = document::Document::default();
    let by_kind = |kinds: &[&str]| {
        paths
            .iter()
            .map(|p| r.stage.prim(p.clone()))
            .filter(|p| kinds.contains(&type_name(p).as_str()))
            .collect::<Vec<_>>()
    };
    let (cameras, settings_prims) = (by_kind(&["Camera"]), by_kind(&["RenderSettings"]));
    let (volume_prims, light_prims, surface_prims) =
        (by_kind(&["Volume"]), by_kind(lights::LIGHT_TYPES), by_kind(surfaces::SURFACE_TYPES));

    let mut chosen = None;
    if let Some(sp) = settings::settings_prim(&r, &settings_prims) {
        chosen = settings::apply(&r, &sp, &mut doc)?;
    }
    settings::sidecar(stage, &mut doc)?;
    if let (None, Some(t)) = (req.frame, time) {
        doc.render.entry("frame").or_insert(toml::Value::Integer(t.round() as i64));
    }
    let camera_prim = match chosen.or_else(|| cameras.first().cloned()) {
        Some(c) => c,
        None => return Err(err("the stage has no Camera (and no RenderSettings naming one)".into())),
    };
    if cameras.len() > 1 && doc.render.is_empty() {
        r.warn(
            camera_prim.path(),
            format!("of {} cameras, this one renders (name one in a RenderSettings prim)", cameras.len()),
        );
    }
    let aspect = match (req.resolution, doc.render.get("resolution")) {
        (Some((w, h)), _) => f64::from(w) / f64::from(h.max(1)),
        (None, Some(toml::Value::Array(a))) if a.len() == 2 => {
            let n = |v: &toml::Value| v.as_integer().unwrap_or(1).max(1) as f64;
            n(&a[0]) / n(&a[1])
        }
        _ => 320.0 / 240.0,
    };
    let (cam, shutter) = camera::camera(&r, &camera_prim, aspect)?;
    doc.camera = Some(cam);
    for p in &light_prims {
        if invisible(&r, p)? {
            continue;
        }
        doc.lights.push((p.path().to_string(), lights::light(&r, p)?));
    }
    for p in &surface_prims {
        if invisible(&r, p)? || !renders(&r, p)? {
            continue;
        }
        for t in surfaces::surfaces(&r, p)? {
            doc.surfaces.push((p.path().to_string(), t));
        }
    }
    for p in &volume_prims {
        if invisible(&r, p)? {
            continue;
        }
        doc.volumes.push((p.path().to_string(), volumes::volume(&r, p, shutter, tcps)?));
    }
    let known: Vec<&str> = WALKED
        .iter()
        .chain(lights::LIGHT_TYPES)
        .chain(surfaces::SURFACE_TYPES)
        .chain(&["Volume", "Camera"])
        .copied()
        .collect();
    for p in &paths {
        let prim = r.stage.prim(p.clone());
        let kind = type_name(&prim);
        if !known.contains(&kind.as_str()) {
            r.warn(p, format!("`{kind}` prims are not rendered by Nimbus"));
        }
    }
    let (text, origins) = doc.finish();
    Ok(Translation {
        stage: stage.to_path_buf(),
        text,
        origins,
        warnings: r.warnings.into_inner(),
        time_range,
        time,
        meters_per_unit,
        up_axis,
    })
}

/// `visibility = "invisible"` on the prim or an ancestor.
fn invisible(r: &Reader, prim: &openusd::usd::Prim) -> Result<bool, SceneError> {
    for path in read::ancestors(prim.path()) {
        if r.token(&r.stage.prim(path), "visibility")?.as_deref() == Some("invisible") {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Whether a gprim's `purpose` is one that renders (`default`, `render`).
fn renders(r: &Reader, prim: &openusd::usd::Prim) -> Result<bool, SceneError> {
    Ok(matches!(r.token(prim, "purpose")?.as_deref(), None | Some("default") | Some("render")))
}
