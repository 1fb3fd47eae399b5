//! `UsdVolVolume` prims as shaded `[[volumes]]`.
//!
//! - **Fields.** Each `field:<name>` relationship targets an
//!   `OpenVDBAsset` or `Field3DAsset`: its `filePath` (resolved at the
//!   frame's time, so a time-sampled path is a sequence), `fieldName` (the
//!   grid, or Field3D layer; default `<name>`), `fieldIndex` (0 only) and
//!   `fieldDataType` (checked against the grid). The shader parameter
//!   `<name>` reads the grid `fieldName`, as a scene file's fields bind by
//!   name. All of a volume's fields come from one file.
//! - **Shading.** The material bound to the volume (a direct
//!   `material:binding`, here or on an ancestor, `material:binding:full`
//!   first) supplies the shader through its `outputs:nimbus:volume` or
//!   else `outputs:volume`, connected to a `Shader` prim that names a
//!   Nimbus shader by `info:id` (a library shader, e.g. `root_volume`) or
//!   by `info:sourceAsset` (an `.osl` file, or a `.group` shader group).
//!   The shader's `inputs:<param>` values are its instance parameters (a
//!   group's `inputs:<layer>:<param>` is `<layer>.<param>`). Without a
//!   material the volume is `root_volume` on its `density` field.
//! - **Motion.** A `vel`, `v` or `velocity` field (3 components) is the
//!   velocity blur's grid, in scene units per second:
//!   `velocity_scale = 1 / timeCodesPerSecond`, the camera's shutter being
//!   in time codes. The prim's transform is the volume's `transform`,
//!   sampled over the shutter where it is animated.

use std::path::PathBuf;

use glam::DMat4;
use nimbus_runtime::io::VolumeFile;
use nimbus_runtime::scene_file::SceneError;
use openusd::sdf;
use openusd::usd::Prim;
use toml::{Table, Value};

use crate::document::{num, path, table, text, toml_value};
use crate::read::{Reader, targets, type_name};

/// Velocity grids by name, first match wins.
const VELOCITY_NAMES: &[&str] = &["vel", "velocity", "v"];

/// One `field:<name>` of a volume, resolved.
struct FieldRef {
    /// The relationship's name: the shader parameter it binds.
    name: String,
    asset: sdf::Path,
    file: PathBuf,
    /// The grid's name in the file.
    grid: String,
    components: usize,
}

pub(crate) fn volume(r: &Reader, prim: &Prim, shutter: [f64; 2], tcps: f64) -> Result<Table, SceneError> {
    let fields = fields(r, prim)?;
    let Some(first) = fields.first() else {
        return Err(r.error(prim.path(), "the volume has no `field:` relationships"));
    };
    if let Some(other) = fields.iter().find(|f| f.file != first.file) {
        return Err(r.error(
            format!("{}.filePath", other.asset),
            format!(
                "its fields come from several files ({} and {}); Nimbus reads a volume's fields from one file",
                first.file.display(),
                other.file.display()
            ),
        ));
    }
    let mut t = shading(r, prim)?;
    t.insert("file".into(), path(&first.file));
    let renamed: Table =
        fields.iter().filter(|f| f.grid != f.name).map(|f| (f.name.clone(), text(f.grid.clone()))).collect();
    if !renamed.is_empty() {
        t.insert("fields".into(), Value::Table(renamed));
    }
    let moving = shutter[1] > shutter[0];
    if moving
        && let Some(v) =
            VELOCITY_NAMES.iter().find_map(|n| fields.iter().find(|f| f.name == *n && f.components == 3))
    {
        t.insert("velocity".into(), text(v.grid.clone()));
        t.insert("velocity_scale".into(), num(1.0 / tcps));
    }
    if let Some(x) = transform(r, prim, shutter)? {
        t.insert("transform".into(), x);
    }
    Ok(t)
}

fn fields(r: &Reader, prim: &Prim) -> Result<Vec<FieldRef>, SceneError> {
    let mut out = Vec::new();
    let mut names: Vec<String> = prim
        .property_names()
        .map_err(|e| r.error(prim.path(), format!("cannot list its properties: {e}")))?
        .iter()
        .filter_map(|n| n.as_str().strip_prefix("field:").map(str::to_string))
        .collect();
    names.sort();
    let mut files: Vec<(PathBuf, VolumeFile)> = Vec::new();
    for name in names {
        let rel = format!("field:{name}");
        let key = format!("{}.{rel}", prim.path());
        let asset = match targets(r, prim, &rel)?.as_slice() {
            [one] => one.clone(),
            [] => continue,
            many => return Err(r.error(key, format!("targets {} prims; a field names one", many.len()))),
        };
        let a = r.stage.prim(asset.clone());
        let kind = type_name(&a);
        if !matches!(kind.as_str(), "OpenVDBAsset" | "Field3DAsset") {
            return Err(r.error(
                key,
                format!("targets {asset}, a `{kind}` prim; a field is an OpenVDBAsset or Field3DAsset"),
            ));
        }
        let Some(file) = r.asset(&a, "filePath")? else {
            return Err(r.error(format!("{asset}.filePath"), "the field names no file (filePath)"));
        };
        let grid = r.token(&a, "fieldName")?.unwrap_or_else(|| name.clone());
        if let Some(i) = r.int(&a, "fieldIndex")?.filter(|&i| i != 0) {
            return Err(r.error(
                format!("{asset}.fieldIndex"),
                format!("Nimbus reads the first grid of a name (fieldIndex 0), not {i}"),
            ));
        }
        if !files.iter().any(|(p, _)| *p == file) {
            let f = VolumeFile::open(&file).map_err(|e| {
                r.error(format!("{asset}.filePath"), format!("cannot open the volume file: {e}"))
            })?;
            files.push((file.clone(), f));
        }
        let vf = &files.iter().find(|(p, _)| *p == file).expect("opened above").1;
        let desc = vf.find(&grid).map(|i| &vf.fields()[i]).map_err(|_| {
            let have: Vec<String> = vf.fields().iter().map(|d| d.attribute.clone()).collect();
            r.error(
                format!("{asset}.fieldName"),
                format!("{} has no field `{grid}` (it has: {})", file.display(), have.join(", ")),
            )
        })?;
        if let Some(dt) = r.token(&a, "fieldDataType")? {
            let want = match dt.as_str() {
                "half" | "float" | "double" | "int" | "uint" | "int64" | "mask" | "bool" => 1,
                "half3" | "float3" | "double3" | "int3" | "vector3f" | "vector3d" | "vector3h" => 3,
                other => {
                    return Err(r.error(
                        format!("{asset}.fieldDataType"),
                        format!("unknown field data type `{other}`"),
                    ));
                }
            };
            if want != desc.components {
                return Err(r.error(
                    format!("{asset}.fieldDataType"),
                    format!(
                        "says `{dt}` ({want} component{}), but `{grid}` in {} has {}",
                        if want == 1 { "" } else { "s" },
                        file.display(),
                        desc.components
                    ),
                ));
            }
        }
        out.push(FieldRef { name, asset, file, grid: desc.attribute.clone(), components: desc.components });
    }
    Ok(out)
}

/// The shader (or group) and its parameters, from the bound material.
fn shading(r: &Reader, prim: &Prim) -> Result<Table, SceneError> {
    let Some(material) = bound_material(r, prim)? else {
        return Ok(table([("shader", text("root_volume"))]));
    };
    let m = r.stage.prim(material.clone());
    let mut source = None;
    for output in ["outputs:nimbus:volume", "outputs:volume"] {
        let attr = m.attribute(output);
        let conns = attr.connections().unwrap_or_default();
        if let Some(c) = conns.first() {
            source = Some(c.prim_path());
            break;
        }
    }
    let Some(shader_path) = source else {
        return Err(r.error(
            format!("{material}.outputs:volume"),
            "the bound material has no volume output connected to a shader",
        ));
    };
    let sh = r.stage.prim(shader_path.clone());
    let id = r.token(&sh, "info:id")?;
    let asset = if r.authored(&sh, "info:sourceAsset") { r.asset(&sh, "info:sourceAsset")? } else { None };
    let mut t = match (asset, id) {
        (Some(file), _) if file.extension().is_some_and(|e| e == "group") => table([("group", path(&file))]),
        (Some(file), _) => table([("shader", path(&file))]),
        (None, Some(id)) => table([("shader", text(id))]),
        (None, None) => {
            return Err(r.error(
                shader_path,
                "the volume shader names no Nimbus shader (info:id or info:sourceAsset)",
            ));
        }
    };
    let mut params = Table::new();
    for name in sh.property_names().unwrap_or_default() {
        let Some(param) = name.as_str().strip_prefix("inputs:") else { continue };
        let attr = sh.attribute(name.as_str());
        if attr.connections().is_ok_and(|c| !c.is_empty()) {
            r.warn(
                attr.path(),
                "is connected to another shader; Nimbus reads shader networks from .group files, so the connection is ignored",
            );
            continue;
        }
        if let Some(v) = toml_value(r, &sh, name.as_str(), "a Nimbus shader parameter")? {
            params.insert(param.replace(':', "."), v);
        }
    }
    if !params.is_empty() {
        t.insert("params".into(), Value::Table(params));
    }
    Ok(t)
}

/// The directly bound material of `prim` or its nearest ancestor with one.
fn bound_material(r: &Reader, prim: &Prim) -> Result<Option<sdf::Path>, SceneError> {
    for path in crate::read::ancestors(prim.path()) {
        let q = r.stage.prim(path);
        for rel in ["material:binding:full", "material:binding"] {
            if let Some(m) = targets(r, &q, rel)?.first() {
                return Ok(Some(m.prim_path()));
            }
        }
    }
    Ok(None)
}

/// The volume's transform: static, or sampled over the shutter when the
/// prim (or an ancestor) is animated. `None` for the identity.
fn transform(r: &Reader, prim: &Prim, shutter: [f64; 2]) -> Result<Option<Value>, SceneError> {
    let flat =
        |m: DMat4| Value::Array(m.transpose().to_cols_array().iter().map(|&x| Value::Float(x)).collect());
    let frame = r.time.unwrap_or(0.0);
    let samples = r.xform_sample_times(prim);
    let moving = shutter[1] > shutter[0] && samples.len() > 1;
    if !moving {
        let m = r.world(prim)?;
        return Ok((!m.abs_diff_eq(DMat4::IDENTITY, 0.0)).then(|| flat(m)));
    }
    let (open, close) = (frame + shutter[0], frame + shutter[1]);
    let mut times = vec![open];
    times.extend(samples.iter().copied().filter(|&t| t > open && t < close));
    times.push(close);
    let mut list = Vec::new();
    for t in times {
        let m = r.world_at(prim, Some(t))?;
        list.push(Value::Table(table([("time", Value::Float(t - frame)), ("matrix", flat(m))])));
    }
    Ok(Some(Value::Array(list)))
}
