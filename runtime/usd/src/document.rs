//! The scene document a stage becomes: TOML tables in the scene file's
//! schema (`nimbus_runtime::scene_file`), and where each came from, so that
//! an error the scene build finds in a table names the prim it came from.
//!
//! Numbers are written as `f32` values widened to `f64`: the TOML text
//! then reads back as exactly the `f32` the stage's value rounds to, so a
//! stage and a TOML file that say the same numbers build the same scene
//! bit for bit.

use std::path::Path;

use glam::DVec3;
use nimbus_runtime::scene_file::SceneError;
use openusd::usd::Prim;
use toml::{Table, Value};

use crate::read::Reader;

/// The document being built and the origin of each array entry.
#[derive(Default)]
pub(crate) struct Document {
    pub(crate) render: Table,
    pub(crate) output: Table,
    pub(crate) camera: Option<Table>,
    pub(crate) lights: Vec<(String, Table)>,
    pub(crate) surfaces: Vec<(String, Table)>,
    pub(crate) volumes: Vec<(String, Table)>,
}

impl Document {
    /// The TOML text, and for each `[[array]]` entry in text order the
    /// prim it came from.
    pub(crate) fn finish(self) -> (String, Vec<Origin>) {
        let mut doc = Table::new();
        if !self.render.is_empty() {
            doc.insert("render".into(), Value::Table(self.render));
        }
        if !self.output.is_empty() {
            doc.insert("output".into(), Value::Table(self.output));
        }
        if let Some(c) = self.camera {
            doc.insert("camera".into(), Value::Table(c));
        }
        let mut origins = Vec::new();
        for (array, entries) in
            [("lights", self.lights), ("surfaces", self.surfaces), ("volumes", self.volumes)]
        {
            if entries.is_empty() {
                continue;
            }
            let mut list = Vec::new();
            for (i, (prim, t)) in entries.into_iter().enumerate() {
                origins.push(Origin { array, index: i, prim });
                list.push(Value::Table(t));
            }
            doc.insert(array.into(), Value::Array(list));
        }
        (toml::to_string(&doc).expect("a TOML table of plain values serialises"), origins)
    }
}

/// Where a `[[array]]` entry of the document came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Origin {
    pub array: &'static str,
    pub index: usize,
    pub prim: String,
}

/// Rewrites an error the scene build found in the document (its line is
/// one of the generated text's) to name the stage and the prim the
/// offending table came from.
pub(crate) fn explain(stage: &Path, text: &str, origins: &[Origin], e: SceneError) -> SceneError {
    let from_stage = e.file.as_path() == stage;
    let Some(line) = e.line.filter(|_| from_stage) else {
        return e;
    };
    // The entry is the last `[[array]]` header at or above the line,
    // counted among the headers of that array.
    let mut found: Option<(&str, usize)> = None;
    let mut counts = std::collections::HashMap::<&str, usize>::new();
    for l in text.lines().take(line) {
        let l = l.trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|r| r.strip_suffix("]]")) {
            let n = counts.entry(name).or_default();
            found = Some((name, *n));
            *n += 1;
        } else if l.starts_with('[') && !l.contains('=') {
            let name = l.trim_matches(['[', ']']);
            if !name.contains('.') {
                found = None;
            }
        }
    }
    let origin = found.and_then(|(a, i)| origins.iter().find(|o| o.array == a && o.index == i));
    let what = match (origin, &e.key) {
        (Some(o), Some(k)) => format!("prim {} ([[{}]] key `{k}`): ", o.prim, o.array),
        (Some(o), None) => format!("prim {} ([[{}]]): ", o.prim, o.array),
        (None, Some(k)) => format!("key `{k}`: "),
        (None, None) => String::new(),
    };
    SceneError { file: e.file, line: None, key: None, message: format!("{what}{}", e.message) }
}

/// An attribute's value as a TOML value (a shader parameter, a `[render]`
/// setting): numbers, bools, strings and tokens, 3-vectors, and asset
/// paths resolved to files; anything else is an error naming the
/// attribute and `what` it was to be.
pub(crate) fn toml_value(
    r: &Reader,
    prim: &Prim,
    name: &str,
    what: &str,
) -> Result<Option<Value>, SceneError> {
    use openusd::sdf::Value as V;
    let Some(v) = r.value(prim, name)? else { return Ok(None) };
    Ok(Some(match v {
        V::Float(x) => num(x.into()),
        V::Double(x) => num(x),
        V::Half(x) => num(f32::from(x).into()),
        V::Int(i) => Value::Integer(i.into()),
        V::Int64(i) => Value::Integer(i),
        V::Bool(b) => Value::Boolean(b),
        V::String(s) => Value::String(s),
        V::Token(s) => Value::String(s.as_str().to_string()),
        V::Vec3f(p) => Value::Array(vec![num(p.x.into()), num(p.y.into()), num(p.z.into())]),
        V::Vec3d(p) => vec3(DVec3::new(p.x, p.y, p.z)),
        V::AssetPath(_) => match r.asset(prim, name)? {
            Some(p) => path(&p),
            None => return Ok(None),
        },
        other => {
            return Err(r.error(
                format!("{}.{name}", prim.path()),
                format!("{} cannot be {what}", crate::read::value_kind(&other)),
            ));
        }
    }))
}

pub(crate) fn num(v: f64) -> Value {
    Value::Float(f64::from(v as f32))
}

pub(crate) fn vec3(v: DVec3) -> Value {
    Value::Array(vec![num(v.x), num(v.y), num(v.z)])
}

pub(crate) fn text(s: impl Into<String>) -> Value {
    Value::String(s.into())
}

pub(crate) fn path(p: &Path) -> Value {
    Value::String(p.to_string_lossy().into_owned())
}

/// A table from `(key, value)` pairs.
pub(crate) fn table<const N: usize>(entries: [(&str, Value); N]) -> Table {
    entries.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
}
