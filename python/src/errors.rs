//! `nimbus.ShaderError`, `nimbus.SceneError` and their located
//! `nimbus.Diagnostic`s. `str()` of either error is the diagnostic text as
//! the CLI prints it; `.diagnostics` lists each problem with its place.

use nimbus_lang::diagnostics::{Diagnostic as LangDiagnostic, Severity};
use nimbus_lang::span::SourceMap;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyList;

create_exception!(
    nimbus,
    ShaderError,
    PyException,
    "A shader or group that does not compile or link (``Shader.compile``,
``Shader.shade`` of a group).

``str()`` is the diagnostic text ``nimbus check`` prints; ``diagnostics``
is a list of ``nimbus.Diagnostic``, one per problem, with its place."
);
create_exception!(
    nimbus,
    SceneError,
    PyException,
    "A scene that does not load (``nimbus.render``, ``nimbus.scene_info``).

``str()`` is the message ``nimbus render`` prints; ``diagnostics`` is a
list with one ``nimbus.Diagnostic``: the scene file, the line (None for a
scene dict) and the message, naming the key."
);

/// One problem found in a shader or scene: where, what and how bad.
///
/// Attributes
/// ----------
/// file : str | None
///     The file (or the name given to source text).
/// line : int | None
///     The 1-based line, None when not known.
/// col : int | None
///     The 1-based column, None when not known.
/// message : str
///     What is wrong.
/// severity : str
///     ``"error"`` or ``"warning"``.
#[pyclass(module = "nimbus", frozen, get_all)]
#[derive(Clone)]
pub struct Diagnostic {
    /// The file (or the name given to source text), None when not known.
    pub file: Option<String>,
    /// The 1-based line, None when not known.
    pub line: Option<usize>,
    /// The 1-based column, None when not known.
    pub col: Option<usize>,
    /// What is wrong.
    pub message: String,
    /// ``"error"`` or ``"warning"``.
    pub severity: String,
}

#[pymethods]
impl Diagnostic {
    fn __repr__(&self) -> String {
        let place = match (&self.file, self.line, self.col) {
            (Some(f), Some(l), Some(c)) => format!("{f}:{l}:{c}"),
            (Some(f), Some(l), None) => format!("{f}:{l}"),
            (Some(f), _, _) => f.clone(),
            _ => "?".into(),
        };
        format!("<nimbus.Diagnostic {} at {place}: {}>", self.severity, self.message)
    }
}

fn severity(s: Severity) -> String {
    match s {
        Severity::Error => "error".into(),
        Severity::Warning => "warning".into(),
    }
}

/// A raised error of type `T` with `.diagnostics`.
fn raise<T: pyo3::PyTypeInfo>(py: Python<'_>, text: String, diags: Vec<Diagnostic>) -> PyErr {
    let err = PyErr::new::<T, _>(text);
    let list = PyList::new(py, diags).and_then(|l| err.value(py).setattr("diagnostics", l));
    match list {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// `ShaderError` from a compile's diagnostics (their rendered text, errors
/// and warnings alike).
pub fn shader_error(py: Python<'_>, sm: &SourceMap, diags: &[LangDiagnostic]) -> PyErr {
    let text = nimbus_lang::report::render(diags, sm, false);
    let list = diags
        .iter()
        .map(|d| {
            let loc = sm.location(d.primary_span().lo).filter(|_| !d.primary_span().is_dummy());
            Diagnostic {
                file: loc.map(|(id, _, _)| sm.file(id).name.clone()),
                line: loc.map(|l| l.1),
                col: loc.map(|l| l.2),
                message: d.message.clone(),
                severity: severity(d.severity),
            }
        })
        .collect();
    raise::<ShaderError>(py, text.trim_end().to_string(), list)
}

/// `ShaderError` for a failure without a located diagnostic.
pub fn shader_failure(py: Python<'_>, file: &str, message: &str) -> PyErr {
    let d = Diagnostic {
        file: Some(file.to_string()),
        line: None,
        col: None,
        message: message.trim_start_matches("error: ").to_string(),
        severity: "error".into(),
    };
    raise::<ShaderError>(py, message.to_string(), vec![d])
}

/// `SceneError` from the scene loader's error. `from_dict`: the scene was
/// a dict, so its line numbers (of the generated TOML) are dropped.
pub fn scene_error(py: Python<'_>, e: &nimbus_runtime::scene_file::SceneError, from_dict: bool) -> PyErr {
    let mut e = e.clone();
    if from_dict {
        e.line = None;
    }
    let message = match &e.key {
        Some(k) => format!("key `{k}`: {}", e.message),
        None => e.message.clone(),
    };
    let d = Diagnostic {
        file: Some(e.file.display().to_string()),
        line: e.line,
        col: None,
        message,
        severity: "error".into(),
    };
    raise::<SceneError>(py, e.to_string(), vec![d])
}
