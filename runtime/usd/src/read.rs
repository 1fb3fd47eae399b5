//! Reading a composed stage: typed attribute values at the frame's time,
//! world transforms in Nimbus's Y-up world, resolved asset paths, and the
//! errors and warnings that name a prim and an attribute.
//!
//! Invariants: every value read goes through [`Reader`], so a missing or
//! mistyped attribute is an error naming `</prim/path>.attribute`, and the
//! up-axis conversion is applied in exactly one place ([`Reader::world`]).

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3};
use nimbus_runtime::scene_file::SceneError;
use openusd::sdf::Value;
use openusd::usd::{Prim, Stage, TimeCode};
use openusd::{gf, sdf};

/// A stage open at one time, with what reading it has found to report.
pub(crate) struct Reader {
    pub(crate) stage: Stage,
    /// The stage file, named by every error.
    pub(crate) file: PathBuf,
    /// The time code values are read at; `None` reads default values.
    pub(crate) time: Option<f64>,
    /// Stage world to Nimbus world: identity for a Y-up stage, -90 degrees
    /// about X for a Z-up one (so the stage's +Z becomes Nimbus's +Y).
    pub(crate) up: DMat4,
    pub(crate) warnings: RefCell<Vec<String>>,
}

impl Reader {
    /// An error naming `path` (a prim or property path) on the stage.
    pub(crate) fn error(&self, path: impl std::fmt::Display, message: impl Into<String>) -> SceneError {
        SceneError {
            file: self.file.clone(),
            line: None,
            key: Some(path.to_string()),
            message: message.into(),
        }
    }

    /// Reports what the stage says that Nimbus does not render (once per
    /// message).
    pub(crate) fn warn(&self, path: impl std::fmt::Display, message: impl std::fmt::Display) {
        let line = format!("{path}: {message}");
        let mut w = self.warnings.borrow_mut();
        if !w.contains(&line) {
            w.push(line);
        }
    }

    /// A composed attribute value at the reader's time (the default value
    /// when no time is set or nothing is time-sampled), `None` when
    /// unauthored (schema fallbacks are the callers' defaults).
    pub(crate) fn value(&self, prim: &Prim, name: &str) -> Result<Option<Value>, SceneError> {
        let attr = prim.attribute(name);
        let got = match self.time {
            Some(t) => attr.get_at::<Value>(TimeCode::new(t)),
            None => attr.get::<Value>(),
        };
        got.map_err(|e| self.error(attr.path(), format!("cannot read: {e}")))
    }

    /// Whether the attribute has an opinion (default or time samples).
    pub(crate) fn authored(&self, prim: &Prim, name: &str) -> bool {
        let attr = prim.attribute(name);
        matches!(attr.get::<Value>(), Ok(Some(_))) || attr.num_time_samples().is_ok_and(|n| n > 0)
    }

    fn mistyped<T>(&self, prim: &Prim, name: &str, want: &str, got: &Value) -> Result<T, SceneError> {
        Err(self
            .error(format!("{}.{name}", prim.path()), format!("expected {want}, found {}", value_kind(got))))
    }

    pub(crate) fn f64(&self, prim: &Prim, name: &str) -> Result<Option<f64>, SceneError> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::Float(v)) => Some(f64::from(v)),
            Some(Value::Double(v)) => Some(v),
            Some(Value::Half(v)) => Some(f64::from(f32::from(v))),
            Some(Value::Int(v)) => Some(f64::from(v)),
            Some(v) => return self.mistyped(prim, name, "a number", &v),
        })
        .and_then(|v| match v {
            Some(x) if !x.is_finite() => {
                Err(self.error(format!("{}.{name}", prim.path()), format!("must be finite, got {x}")))
            }
            v => Ok(v),
        })
    }

    pub(crate) fn f32_or(&self, prim: &Prim, name: &str, fallback: f32) -> Result<f32, SceneError> {
        Ok(self.f64(prim, name)?.map_or(fallback, |v| v as f32))
    }

    pub(crate) fn int(&self, prim: &Prim, name: &str) -> Result<Option<i64>, SceneError> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::Int(v)) => Some(i64::from(v)),
            Some(Value::Int64(v)) => Some(v),
            Some(Value::Uint(v)) => Some(i64::from(v)),
            Some(v) => return self.mistyped(prim, name, "an integer", &v),
        })
    }

    pub(crate) fn bool_or(&self, prim: &Prim, name: &str, fallback: bool) -> Result<bool, SceneError> {
        Ok(match self.value(prim, name)? {
            None => fallback,
            Some(Value::Bool(v)) => v,
            Some(Value::Int(v)) => v != 0,
            Some(v) => return self.mistyped(prim, name, "a bool", &v),
        })
    }

    /// A token or string value.
    pub(crate) fn token(&self, prim: &Prim, name: &str) -> Result<Option<String>, SceneError> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::Token(t)) => Some(t.as_str().to_string()),
            Some(Value::String(s)) => Some(s),
            Some(v) => return self.mistyped(prim, name, "a token or string", &v),
        })
    }

    /// A 3-vector (any precision) as `f64`s.
    pub(crate) fn vec3(&self, prim: &Prim, name: &str) -> Result<Option<DVec3>, SceneError> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(v) => match vec3_of(&v) {
                Some(x) => Some(x),
                None => return self.mistyped(prim, name, "a 3-vector or colour", &v),
            },
        })
    }

    /// An array of 3-vectors (points, colours).
    pub(crate) fn vec3_array(&self, prim: &Prim, name: &str) -> Result<Option<Vec<DVec3>>, SceneError> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::Vec3fVec(v)) => {
                Some(v.iter().map(|p| DVec3::new(p.x.into(), p.y.into(), p.z.into())).collect())
            }
            Some(Value::Vec3dVec(v)) => Some(v.iter().map(|p| DVec3::new(p.x, p.y, p.z)).collect()),
            Some(v) => return self.mistyped(prim, name, "an array of 3-vectors", &v),
        })
    }

    pub(crate) fn int_array(&self, prim: &Prim, name: &str) -> Result<Option<Vec<i64>>, SceneError> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::IntVec(v)) => Some(v.iter().map(|&i| i64::from(i)).collect()),
            Some(v) => return self.mistyped(prim, name, "an int array", &v),
        })
    }

    /// An asset path attribute, resolved (against the layer that authored
    /// it) to a file that must exist. The error names the attribute and,
    /// for a time-sampled path, the time.
    pub(crate) fn asset(&self, prim: &Prim, name: &str) -> Result<Option<PathBuf>, SceneError> {
        let key = format!("{}.{name}", prim.path());
        let a = match self.value(prim, name)? {
            None => return Ok(None),
            Some(Value::AssetPath(a)) => a,
            Some(v) => return self.mistyped(prim, name, "an asset path (@file@)", &v),
        };
        let at = self.time.map_or(String::new(), |t| format!(" at time {t}"));
        if a.authored_path.is_empty() {
            return Err(self.error(key, format!("the asset path is empty{at}")));
        }
        let resolved = match a.resolved_path().filter(|p| !p.is_empty()) {
            Some(p) => PathBuf::from(p),
            None => self.anchor(prim, name, &a.authored_path),
        };
        if resolved.is_file() {
            Ok(Some(resolved))
        } else {
            Err(self.error(key, format!("asset not found{at}: @{}@", a.authored_path)))
        }
    }

    /// A relative asset path anchored to the folder of the layer that
    /// authored the attribute's strongest opinion (openusd leaves
    /// time-sampled asset paths unresolved).
    fn anchor(&self, prim: &Prim, name: &str, authored: &str) -> PathBuf {
        let p = Path::new(authored);
        if p.is_absolute() {
            return p.to_path_buf();
        }
        let layer =
            prim.attribute(name).property_stack().ok().and_then(|s| s.first().map(|(l, _)| PathBuf::from(l)));
        let dir = layer
            .as_deref()
            .and_then(Path::parent)
            .filter(|d| d.is_dir())
            .or(self.file.parent())
            .map(Path::to_path_buf)
            .unwrap_or_default();
        dir.join(p)
    }

    /// The prim's local-to-world transform at `time` (a time code) in Nimbus's
    /// world: the stage's up axis converted, column-vector convention.
    pub(crate) fn world_at(&self, prim: &Prim, time: Option<f64>) -> Result<DMat4, SceneError> {
        use openusd::schemas::geom::Xformable;
        let mut m = DMat4::IDENTITY;
        for p in ancestors(prim.path()) {
            let x = AnyXformable(self.stage.prim(p.clone()));
            let local = x
                .local_to_parent_transform(TimeCode::new(time.unwrap_or(0.0)))
                .map_err(|e| self.error(&p, format!("cannot compose its transform: {e}")))?;
            m = glam_of(&local) * m;
            if x.resets_xform_stack().unwrap_or(false) {
                break;
            }
        }
        let m = self.up * m;
        if !m.is_finite() {
            return Err(self.error(prim.path(), "its transform is not finite"));
        }
        Ok(m)
    }

    /// The prim's world transform at the reader's time.
    pub(crate) fn world(&self, prim: &Prim) -> Result<DMat4, SceneError> {
        self.world_at(prim, self.time)
    }

    /// The times (absolute time codes) at which the transforms of the prim
    /// and its ancestors are sampled, in increasing order.
    pub(crate) fn xform_sample_times(&self, prim: &Prim) -> Vec<f64> {
        let mut times = Vec::new();
        for p in ancestors(prim.path()) {
            let q = self.stage.prim(p);
            for name in q.property_names().unwrap_or_default() {
                if name.as_str().starts_with("xformOp:") {
                    times.extend(q.attribute(name.as_str()).time_sample_times().unwrap_or_default());
                }
            }
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        times
    }
}

/// The prim at `path` and its ancestors, nearest first, the pseudo-root
/// left out: where transforms, visibility and material bindings inherit
/// from.
pub(crate) fn ancestors(path: &sdf::Path) -> impl Iterator<Item = sdf::Path> {
    std::iter::successors(Some(path.clone()), sdf::Path::parent).take_while(|p| p.as_str() != "/")
}

/// Any prim read as `Xformable` (the trait's readers need only the prim).
struct AnyXformable(Prim);

impl openusd::usd::SchemaBase for AnyXformable {
    const KIND: openusd::usd::SchemaKind = openusd::usd::SchemaKind::ConcreteTyped;
    fn prim(&self) -> &Prim {
        &self.0
    }
}
impl openusd::schemas::geom::Imageable for AnyXformable {}
impl openusd::schemas::geom::Xformable for AnyXformable {}

/// A USD matrix (row vectors, translation in the last row) as glam's
/// column-vector matrix: the same 16 numbers read column by column.
pub(crate) fn glam_of(m: &gf::Matrix4d) -> DMat4 {
    DMat4::from_cols_array(&m.0)
}

fn vec3_of(v: &Value) -> Option<DVec3> {
    Some(match v {
        Value::Vec3f(p) => DVec3::new(p.x.into(), p.y.into(), p.z.into()),
        Value::Vec3d(p) => DVec3::new(p.x, p.y, p.z),
        Value::Vec3h(p) => DVec3::new(f32::from(p.x).into(), f32::from(p.y).into(), f32::from(p.z).into()),
        _ => return None,
    })
}

/// What a value is, for type errors.
pub(crate) fn value_kind(v: &Value) -> String {
    let s = format!("{v:?}");
    let kind = s.split(['(', ' ', '{']).next().unwrap_or("a value");
    format!("a {kind} value")
}

/// A prim's typed schema name, `""` for a typeless `def`.
pub(crate) fn type_name(prim: &Prim) -> String {
    prim.type_name().ok().flatten().map(|t| t.as_str().to_string()).unwrap_or_default()
}

/// Relationship targets, as prim paths.
pub(crate) fn targets(reader: &Reader, prim: &Prim, name: &str) -> Result<Vec<sdf::Path>, SceneError> {
    let rel = prim.relationship(name);
    rel.targets().map_err(|e| reader.error(rel.path(), format!("cannot read the targets: {e}")))
}
