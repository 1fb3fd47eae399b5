//! The page's controls: one per instance parameter of the scene's
//! shaders, from the parameters' `[[ min, max, help ]]` metadata, and the
//! validation of the values the page posts.
//!
//! A control is an input parameter of a `shader =` volume, or of a layer
//! of a `group =` volume that no connection feeds; parameters a field of
//! the volume file binds by name are left out (the field wins over an
//! instance value). Types with a control: `int`, `float` (a slider when
//! both `min` and `max` are given, a number box otherwise), the triples
//! (three number boxes) and `string`. Matrices, arrays and structs have
//! none. Ids are `VOLUME:KEY`, KEY as the scene's `params` key (`name`,
//! or `layer.name` in a group).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use nimbus_lang::group::{LibraryResolver, ParamValue, ShaderGroup, ShaderRequest};
use nimbus_lang::ir::{Literal, Module};
use nimbus_lang::types::BaseType;
use serde_json::{Value, json};

/// Longest string value accepted.
const MAX_STRING: usize = 4096;

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Kind {
    Float,
    Int,
    /// color, point, vector or normal.
    Triple(&'static str),
    Str,
}

#[derive(Clone, Debug)]
pub struct Control {
    pub id: String,
    pub volume: usize,
    pub key: String,
    pub kind: Kind,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub help: String,
    /// The value in effect (`null`: a default computed by the shader).
    pub value: Value,
}

impl Control {
    pub fn to_json(&self) -> Value {
        let ty = match self.kind {
            Kind::Float => "float",
            Kind::Int => "int",
            Kind::Triple(t) => t,
            Kind::Str => "string",
        };
        json!({
            "id": self.id, "volume": self.volume, "key": self.key, "type": ty,
            "min": self.min, "max": self.max, "help": self.help, "value": self.value,
        })
    }

    /// `v` as the TOML value to put in `params`, if valid.
    fn check(&self, v: &Value) -> Result<toml::Value, String> {
        let range = |x: f64| -> Result<(), String> {
            if self.min.is_some_and(|m| x < m) || self.max.is_some_and(|m| x > m) {
                return Err(format!(
                    "`{}`: {x} is outside [{}, {}]",
                    self.id,
                    self.min.map_or("-inf".into(), |m| m.to_string()),
                    self.max.map_or("inf".into(), |m| m.to_string())
                ));
            }
            Ok(())
        };
        let number = |v: &Value| -> Result<f64, String> {
            match v.as_f64() {
                Some(x) if x.is_finite() && x.abs() <= f32::MAX as f64 => Ok(x),
                _ => Err(format!("`{}`: expected a finite number, got {v}", self.id)),
            }
        };
        match self.kind {
            Kind::Float => {
                let x = number(v)?;
                range(x)?;
                Ok(toml::Value::Float(x as f32 as f64))
            }
            Kind::Int => {
                let Some(i) = v.as_i64().filter(|i| i32::try_from(*i).is_ok()) else {
                    return Err(format!("`{}`: expected a 32-bit integer, got {v}", self.id));
                };
                range(i as f64)?;
                Ok(toml::Value::Integer(i))
            }
            Kind::Triple(_) => {
                let xs: Vec<f64> = match v {
                    Value::Array(a) if a.len() == 3 => a.iter().map(number).collect::<Result<_, _>>()?,
                    Value::Number(_) => vec![number(v)?; 3],
                    _ => return Err(format!("`{}`: expected 3 numbers, got {v}", self.id)),
                };
                for &x in &xs {
                    range(x)?;
                }
                Ok(toml::Value::Array(xs.into_iter().map(|x| toml::Value::Float(x as f32 as f64)).collect()))
            }
            Kind::Str => match v {
                Value::String(s) if s.len() <= MAX_STRING && !s.contains('\0') => {
                    Ok(toml::Value::String(s.clone()))
                }
                _ => Err(format!("`{}`: expected a string of at most {MAX_STRING} bytes", self.id)),
            },
        }
    }
}

/// A value set from the page: volume `volume`'s `params` key `key`
/// (`name`, or `layer.name` in a group) is `value`.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub volume: usize,
    pub key: String,
    pub value: toml::Value,
}

/// Validates a posted object of `id: value` against `controls`: all or
/// nothing. Returns one [`Setting`] per entry.
pub fn validate(controls: &[Control], body: &Value) -> Result<Vec<Setting>, String> {
    let Value::Object(m) = body else {
        return Err("expected a JSON object of parameter values".into());
    };
    let mut out = Vec::new();
    for (id, v) in m {
        let Some(c) = controls.iter().find(|c| &c.id == id) else {
            return Err(format!("no parameter `{id}`"));
        };
        out.push(Setting { volume: c.volume, key: c.key.clone(), value: c.check(v)? });
    }
    Ok(out)
}

/// A shader whose parameters get controls: a volume's shader, or a
/// group's layer.
struct Layer {
    /// The `params` key prefix: empty, or `layer.`.
    prefix: String,
    module: Module,
    /// Instance values from the group file.
    values: Vec<(String, ParamValue)>,
    /// Inputs fed by a connection.
    connected: BTreeSet<String>,
}

/// Reads and parses a `.group` file.
pub fn read_group(path: &Path) -> Option<ShaderGroup> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut sm = nimbus_lang::span::SourceMap::new();
    let id = sm.add(path.display().to_string(), text).ok()?;
    let (g, diags) = nimbus_lang::group::parse(&sm, id);
    g.filter(|_| !diags.iter().any(|d| d.is_error()))
}

/// The controls of every volume of the scene `doc` (folder `dir`), with
/// the page's values `set` in effect.
pub fn controls(dir: &Path, doc: &toml::Table, set: &BTreeMap<(usize, String), toml::Value>) -> Vec<Control> {
    let mut out = Vec::new();
    let vols = doc.get("volumes").and_then(|v| v.as_array()).cloned().unwrap_or_default();
    for (i, v) in vols.iter().enumerate() {
        let scene_params = v.get("params").and_then(|p| p.as_table()).cloned().unwrap_or_default();
        let fields =
            v.get("file").and_then(|f| f.as_str()).map(|f| field_names(&dir.join(f))).unwrap_or_default();
        let mut layers: Vec<Layer> = Vec::new();
        if let Some(sh) = v.get("shader").and_then(|s| s.as_str()) {
            use nimbus_runtime::media::volume::compile;
            let m = if compile::is_library_name(sh) {
                compile::compile_library(sh)
            } else {
                compile::compile_path(&dir.join(sh))
            };
            if let Ok(m) = m {
                layers.push(Layer {
                    prefix: String::new(),
                    module: m,
                    values: Vec::new(),
                    connected: BTreeSet::new(),
                });
            }
        } else if let Some(g) = v.get("group").and_then(|s| s.as_str()) {
            let path = dir.join(g);
            let Some(grp) = read_group(&path) else { continue };
            let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
            for l in &grp.layers {
                let mut sm = nimbus_lang::span::SourceMap::new();
                let mut r = LibraryResolver::new(&mut sm, &base);
                let req = ShaderRequest { shader: &l.shader, array_lengths: &[], span: l.span };
                let Ok(m) = r.resolve(&req) else { continue };
                let connected = grp
                    .connections
                    .iter()
                    .filter(|c| c.dst_layer == l.name)
                    .map(|c| c.dst_param.clone())
                    .collect();
                let vals = l.values.iter().map(|iv| (iv.param.clone(), iv.value.clone())).collect();
                layers.push(Layer { prefix: format!("{}.", l.name), module: m, values: vals, connected });
            }
        }
        for Layer { prefix, module: m, values: group_vals, connected } in &layers {
            let Some(h) = m.shader else { continue };
            let f = &m.functions[h];
            for a in &f.arguments {
                if a.is_output
                    || connected.contains(&a.name)
                    || fields.contains(&a.name)
                    || a.ty.array.is_some()
                {
                    continue;
                }
                let kind = match a.ty.base {
                    BaseType::Float => Kind::Float,
                    BaseType::Int => Kind::Int,
                    BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => {
                        Kind::Triple(a.ty.base.name())
                    }
                    BaseType::String => Kind::Str,
                    _ => continue,
                };
                let md = |n: &str| a.metadata.iter().find(|m| m.name == n).map(|m| &m.value);
                let num = |l: Option<&Literal>| match l {
                    Some(Literal::Int(i)) => Some(*i as f64),
                    Some(Literal::Float(x)) => Some(f32_to_f64(*x)),
                    _ => None,
                };
                let help = match md("help") {
                    Some(Literal::String(s)) => s.clone(),
                    _ => String::new(),
                };
                let key = format!("{prefix}{}", a.name);
                let value = set
                    .get(&(i, key.clone()))
                    .or_else(|| scene_params.get(&key))
                    .map(toml_json)
                    .or_else(|| {
                        group_vals.iter().find(|(n, _)| n == &a.name).map(|(_, pv)| param_json(pv, kind))
                    })
                    .or_else(|| a.default_value.as_ref().map(literal_json))
                    .unwrap_or(Value::Null);
                out.push(Control {
                    id: format!("{i}:{key}"),
                    volume: i,
                    key,
                    kind,
                    min: num(md("min")),
                    max: num(md("max")),
                    help,
                    value,
                });
            }
        }
    }
    out
}

/// The f64 with the f32's shortest decimal form (0.8f32 -> 0.8, not
/// 0.800000011920929), as a person wrote it.
fn f32_to_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x as f64)
}

fn field_names(path: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    if let Ok(f) = nimbus_runtime::io::open(path) {
        for d in f.fields() {
            out.insert(d.name.clone());
            out.insert(d.attribute.clone());
        }
    }
    out
}

fn toml_json(v: &toml::Value) -> Value {
    match v {
        toml::Value::Integer(i) => json!(i),
        toml::Value::Float(x) => json!(x),
        toml::Value::Boolean(b) => json!(i32::from(*b)),
        toml::Value::String(s) => json!(s),
        toml::Value::Array(a) => Value::Array(a.iter().map(toml_json).collect()),
        _ => Value::Null,
    }
}

fn param_json(pv: &ParamValue, kind: Kind) -> Value {
    let v = match pv {
        ParamValue::Ints(v) => json!(v),
        ParamValue::Floats(v) => json!(v.iter().map(|&x| f32_to_f64(x)).collect::<Vec<_>>()),
        ParamValue::Strings(v) => json!(v),
    };
    match (kind, v) {
        (Kind::Triple(_), Value::Array(a)) if a.len() == 1 => Value::Array(vec![a[0].clone(); 3]),
        (Kind::Triple(_), v) => v,
        (_, Value::Array(a)) if a.len() == 1 => a[0].clone(),
        (_, v) => v,
    }
}

fn literal_json(l: &Literal) -> Value {
    match l {
        Literal::Int(i) => json!(i),
        Literal::Float(x) => json!(f32_to_f64(*x)),
        Literal::Triple(t) => json!(t.map(f32_to_f64)),
        Literal::String(s) => json!(s),
        _ => Value::Null,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn float(min: Option<f64>, max: Option<f64>) -> Control {
        Control {
            id: "0:x".into(),
            volume: 0,
            key: "x".into(),
            kind: Kind::Float,
            min,
            max,
            help: String::new(),
            value: Value::Null,
        }
    }

    #[test]
    fn values_are_checked_by_type_and_range() {
        let c = [
            float(Some(0.0), Some(1.0)),
            Control { id: "0:n".into(), key: "n".into(), kind: Kind::Int, ..float(Some(1.0), Some(16.0)) },
            Control { id: "0:c".into(), key: "c".into(), kind: Kind::Triple("color"), ..float(None, None) },
        ];
        assert!(validate(&c, &json!({"0:x": 0.5, "0:n": 3, "0:c": [1, 0.5, 0]})).is_ok());
        assert!(validate(&c, &json!({"0:c": 0.25})).is_ok());
        for bad in [
            json!({"0:x": 1.5}),
            json!({"0:x": "0.5"}),
            json!({"0:x": null}),
            json!({"0:n": 2.5}),
            json!({"0:n": 17}),
            json!({"0:n": 1e12}),
            json!({"0:c": [1, 2]}),
            json!({"0:c": [1, 2, "x"]}),
            json!({"1:x": 0.5}),
            json!([1, 2]),
            json!("x"),
        ] {
            assert!(validate(&c, &bad).is_err(), "{bad} accepted");
        }
    }
}
