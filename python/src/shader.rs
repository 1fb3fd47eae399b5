//! `nimbus.Shader`: a compiled `.osl` file, OSL source text, or `.group`
//! file, evaluated at points as `nimbus shade` evaluates it
//! (`nimbus::shade`).
//!
//! Parameter values go through the CLI's own parsers: each value becomes
//! the text `--param NAME=TEXT` would take (numbers printed with the
//! shortest round-trip form, sequences comma-joined), so a value means the
//! same in both. A group is relinked per `shade` call with that call's
//! values and fields; a shader compiles once, and its JIT code per call.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nimbus::shade::{self, FieldSource, LoadError, OutValue, ParamInfo};
use nimbus_lang::parser::FrontEndOptions;
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::convert;
use crate::errors;
use crate::volume::{VolumeFile, field_from_spec};

/// What was compiled.
enum Source {
    /// A `.osl` file or source text, compiled once.
    Module(shade::Shader),
    /// A `.group` file, linked per evaluation.
    Group(PathBuf),
}

/// A compiled OSL shader or shader group, evaluated at points as
/// ``nimbus shade`` evaluates it.
///
/// Made by ``Shader.compile`` (from a ``.osl`` file, OSL source text or a
/// ``.group`` file); ``shade`` evaluates it at an array of points and
/// returns its outputs and its closure ``Ci`` as numpy arrays, bit for bit
/// the values ``nimbus shade --json`` prints.
///
/// Attributes
/// ----------
/// name : str
///     The shader's file path, or the name given to source text.
/// params : list[dict]
///     The parameters (see the ``params`` property).
///
/// Example
/// -------
/// >>> sh = nimbus.Shader.compile("shaders/lib/fog_box.osl")
/// >>> out = sh.shade(numpy.zeros((4, 3), numpy.float32))
/// >>> out["sigma_a"].shape
/// (4, 3)
#[pyclass(module = "nimbus", frozen)]
pub struct Shader {
    source: Source,
    /// Names the shader in messages: the path or the source's name.
    name: String,
    opts: FrontEndOptions,
    infos: Vec<ParamInfo>,
}

/// `compile`'s argument as a file: a path-like object, or a string naming
/// a `.osl`/`.group` file on one line. Anything else is source text.
fn as_file(v: &Bound<'_, PyAny>) -> PyResult<Option<PathBuf>> {
    if v.is_instance_of::<PyString>() {
        let s: String = v.extract()?;
        let t = s.trim();
        let named = !t.contains('\n') && (t.ends_with(".osl") || t.ends_with(".group"));
        return Ok(named.then(|| PathBuf::from(t)));
    }
    if v.hasattr("__fspath__")? {
        return Ok(Some(v.extract()?));
    }
    Err(PyTypeError::new_err(format!(
        "path_or_source: expected a path or OSL source text, got {}",
        v.get_type().name()?
    )))
}

/// Collects a compile's diagnostics; raises them when there are errors.
fn load<T>(
    py: Python<'_>,
    name: &str,
    f: impl FnOnce(&mut shade::Report) -> Result<T, LoadError>,
) -> PyResult<T> {
    let mut reported = None;
    let r = f(&mut |sm, diags| reported = Some((sm.clone(), diags.to_vec())));
    match r {
        Ok(t) => Ok(t),
        Err(LoadError::Usage(m)) => Err(PyValueError::new_err(m)),
        Err(LoadError::Failed(m)) => Err(errors::shader_failure(py, name, &m)),
        Err(LoadError::Diagnostics) => match reported {
            Some((sm, diags)) => Err(errors::shader_error(py, &sm, &diags)),
            None => Err(errors::shader_failure(py, name, "the shader does not compile")),
        },
    }
}

fn param_dict<'py>(py: Python<'py>, p: &ParamInfo, group: bool) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &p.name)?;
    d.set_item("type", p.ty.to_string())?;
    d.set_item("default", p.default.as_ref().map(|l| convert::literal(py, l)).transpose()?)?;
    d.set_item("output", p.is_output)?;
    let md = PyDict::new(py);
    for (k, v) in &p.metadata {
        md.set_item(k, convert::literal(py, v)?)?;
    }
    d.set_item("metadata", md)?;
    if group {
        d.set_item("connected", p.connected)?;
    }
    Ok(d)
}

/// The per-point outputs as arrays (see `Shader.shade`).
fn result_dict<'py>(py: Python<'py>, samples: &[shade::Sample]) -> PyResult<Bound<'py, PyDict>> {
    let n = samples.len();
    let out = PyDict::new(py);
    if let Some(first) = samples.first() {
        for (k, (name, v0)) in first.outputs.iter().enumerate() {
            let vals = samples.iter().map(|s| &s.outputs[k].1);
            let arr = match v0 {
                OutValue::Int(_) => {
                    let v: Vec<i32> = vals.map(|v| if let OutValue::Int(i) = v { *i } else { 0 }).collect();
                    convert::array(py, v, &[n])?
                }
                OutValue::Float(_) => {
                    let v: Vec<f32> =
                        vals.map(|v| if let OutValue::Float(f) = v { *f } else { 0.0 }).collect();
                    convert::array(py, v, &[n])?
                }
                OutValue::Triple(_) => {
                    let v: Vec<f32> =
                        vals.flat_map(|v| if let OutValue::Triple(t) = v { *t } else { [0.0; 3] }).collect();
                    convert::array(py, v, &[n, 3])?
                }
                OutValue::Matrix(_) => {
                    let v: Vec<f32> =
                        vals.flat_map(|v| if let OutValue::Matrix(m) = v { *m } else { [0.0; 16] }).collect();
                    convert::array(py, v, &[n, 4, 4])?
                }
                // Strings, arrays and closures: a list of N Python values
                // (from the same JSON `nimbus shade --json` prints).
                _ => {
                    let json = py.import("json")?;
                    let items = vals
                        .map(|v| json.call_method1("loads", (v.to_json().to_string(),)))
                        .collect::<PyResult<Vec<_>>>()?;
                    PyList::new(py, items)?.into_any()
                }
            };
            out.set_item(name, arr)?;
        }
    }
    let l = samples.iter().map(|s| shade::lobes(&s.ci).len()).max().unwrap_or(0);
    let mut sigma_a = Vec::with_capacity(n * 3);
    let mut emission = Vec::with_capacity(n * 3);
    let mut sigma_s = vec![0f32; n * l * 3];
    let mut g = vec![0f32; n * l];
    for (i, s) in samples.iter().enumerate() {
        sigma_a.extend(s.ci.sigma_a);
        emission.extend(s.ci.emission);
        for (j, lobe) in shade::lobes(&s.ci).iter().enumerate() {
            sigma_s[(i * l + j) * 3..(i * l + j) * 3 + 3].copy_from_slice(&lobe.sigma_s);
            g[i * l + j] = lobe.g;
        }
    }
    out.set_item("sigma_a", convert::array(py, sigma_a, &[n, 3])?)?;
    out.set_item("emission", convert::array(py, emission, &[n, 3])?)?;
    out.set_item("sigma_s", convert::array(py, sigma_s, &[n, l, 3])?)?;
    out.set_item("g", convert::array(py, g, &[n, l])?)?;
    Ok(out)
}

/// The points of `P`: an (N, 3) array of finite numbers.
fn points(p: &Bound<'_, PyAny>) -> PyResult<Vec<[f32; 3]>> {
    let a = convert::as_array(p, "P")?;
    use numpy::PyUntypedArrayMethods;
    let shape = a.shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "P: expected an (N, 3) array of points, got shape {shape:?}"
        )));
    }
    let v = convert::f64_values(&a, "P", true)?;
    let mut out = Vec::with_capacity(shape[0]);
    for (i, c) in v.chunks(3).enumerate() {
        let q = [c[0] as f32, c[1] as f32, c[2] as f32];
        if !q.iter().all(|x| x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "P[{i}] = ({}, {}, {}): coordinates must be finite",
                c[0], c[1], c[2]
            )));
        }
        out.push(q);
    }
    Ok(out)
}

/// `params` as `--param` arguments.
fn param_args(params: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    if let Some(d) = params {
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| PyTypeError::new_err("params: keys must be strings"))?;
            out.push(format!("{k}={}", convert::param_text(&v, &format!("params[{k:?}]"))?));
        }
    }
    Ok(out)
}

/// One `fields` entry as a field source.
fn field_source(name: &str, v: &Bound<'_, PyAny>) -> PyResult<FieldSource> {
    let find = |vf: &VolumeFile, grid: &str| -> PyResult<FieldSource> {
        let i = vf.file.find(grid).map_err(|e| PyValueError::new_err(format!("fields[{name:?}]: {e}")))?;
        Ok(FieldSource::File(vf.file.clone(), i))
    };
    if let Ok(vf) = v.cast::<VolumeFile>() {
        return find(vf.get(), name);
    }
    if let Ok(t) = v.cast::<PyTuple>()
        && t.len() == 2
        && let Ok(vf) = t.get_item(0)?.cast::<VolumeFile>()
    {
        let grid: String = t.get_item(1)?.extract()?;
        return find(vf.get(), &grid);
    }
    let f = field_from_spec(name, v, &format!("fields[{name:?}]"))?;
    Ok(FieldSource::Field(Arc::new(f)))
}

#[pymethods]
impl Shader {
    /// Compiles a ``.osl`` file, OSL source text, or a ``.group`` file.
    ///
    /// A shader compiles once (its JIT code is made per ``shade`` call); a
    /// group is linked once here, so that its errors raise now, and
    /// relinked per ``shade`` call with that call's values and fields.
    ///
    /// Parameters
    /// ----------
    /// path_or_source : str | os.PathLike
    ///     A path-like object, or a one-line string ending in ``.osl`` or
    ///     ``.group``: the file to compile. Any other string is OSL source
    ///     text.
    /// include : list[str | os.PathLike], optional
    ///     Extra ``#include`` folders, searched before the shader library
    ///     (``nimbus check -I``).
    /// name : str, optional
    ///     The file name source text is given in messages and
    ///     diagnostics (default ``"<source>"``).
    ///
    /// Returns
    /// -------
    /// Shader
    ///     The compiled shader or linked group.
    ///
    /// Raises
    /// ------
    /// FileNotFoundError
    ///     The named file does not exist.
    /// ShaderError
    ///     It does not compile or link; ``.diagnostics`` locates each
    ///     problem, and ``str()`` is the text ``nimbus check`` prints.
    /// TypeError
    ///     ``path_or_source`` is neither a path nor a string.
    ///
    /// Example
    /// -------
    /// >>> sh = nimbus.Shader.compile("volume v(float k = 1) { Ci = k * emission(); }")
    /// >>> [p["name"] for p in sh.params]
    /// ['k']
    #[staticmethod]
    #[pyo3(signature = (path_or_source, *, include=None, name=None))]
    fn compile(
        py: Python<'_>,
        path_or_source: &Bound<'_, PyAny>,
        include: Option<Vec<PathBuf>>,
        name: Option<String>,
    ) -> PyResult<Shader> {
        let opts = nimbus::compile::front_end_options(&include.unwrap_or_default());
        let file = as_file(path_or_source)?;
        if let Some(p) = &file
            && !p.is_file()
        {
            return Err(PyFileNotFoundError::new_err(format!("shader file not found: {}", p.display())));
        }
        match file {
            Some(p) if nimbus::compile::is_group_file(&p) => {
                let name = p.display().to_string();
                // Link once, so that errors raise here.
                load(py, &name, |report| shade::load_group(&p, &opts, &[], &[], report))?;
                let infos =
                    shade::group_params(&p, &opts).map_err(|e| errors::shader_failure(py, &name, &e))?;
                Ok(Shader { source: Source::Group(p), name, opts, infos })
            }
            Some(p) => {
                let name = p.display().to_string();
                let sh = load(py, &name, |report| shade::load_shader(&p, &opts, &[], report))?;
                let infos = shade::shader_params(&sh.module);
                Ok(Shader { source: Source::Module(sh), name, opts, infos })
            }
            None => {
                let text: String = path_or_source.extract()?;
                let name = name.unwrap_or_else(|| "<source>".into());
                let sh = load(py, &name, |report| shade::load_source(&name, &text, &opts, &[], report))?;
                let infos = shade::shader_params(&sh.module);
                Ok(Shader { source: Source::Module(sh), name, opts, infos })
            }
        }
    }

    /// The parameters, one dict each: ``name`` (``layer.name`` in a
    /// group), ``type`` (the OSL type, e.g. ``"float"``, ``"color"``),
    /// ``default`` (None when computed), ``output`` (bool), ``metadata``
    /// (a dict of the ``[[ ... ]]`` metadata), and for groups
    /// ``connected`` (bool).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let group = matches!(self.source, Source::Group(_));
        let items = self.infos.iter().map(|p| param_dict(py, p, group)).collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }

    /// The shader's file path, or the name given to source text.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Evaluates the shader at each point, as ``nimbus shade`` does.
    ///
    /// The values are bit for bit those ``nimbus shade --json`` prints for
    /// the same points, parameters and fields. The evaluation runs with
    /// the GIL released; the shader's ``printf``/``warning`` messages go to
    /// ``sys.stderr``.
    ///
    /// Parameters
    /// ----------
    /// P : numpy.typing.ArrayLike
    ///     (N, 3) points (float or integer), all finite.
    /// params : dict[str, object], optional
    ///     Parameter values by name (``layer.name`` in a group), as
    ///     ``--param NAME=VALUE``: int, float, a sequence of three numbers
    ///     for a triple (or one number), str, sequences for arrays.
    /// fields : dict[str, object], optional
    ///     Groups only: fields bound to the parameters of that name (as
    ///     ``--field``): a ``VolumeFile`` (its grid of that name), a
    ///     ``(VolumeFile, grid)`` tuple, or a field spec (``(array, box)``
    ///     or a dict with ``data`` and ``box`` or ``matrix``; see
    ///     ``write_f3d``). A field no parameter reads warns.
    /// time : float, default 0.0
    ///     The shutter time of every sample (``--time``).
    /// interp : bool, default False
    ///     Run the reference interpreter instead of the JIT (``--interp``).
    ///
    /// Returns
    /// -------
    /// dict[str, numpy.ndarray | list]
    ///     Each output parameter (N values; (N, 3) for triples, (N, 4, 4)
    ///     for matrices, a list for strings and arrays); ``sigma_a`` and
    ///     ``emission`` (N, 3) float32; the lobes as ``sigma_s`` (N, L, 3)
    ///     and ``g`` (N, L), L the most lobes of any point (zeros past a
    ///     point's own).
    ///
    /// Raises
    /// ------
    /// TypeError
    ///     A wrong type (``P`` not numeric, a bool parameter, ...).
    /// ValueError
    ///     A wrong shape, a non-finite point or time, an unknown
    ///     parameter, or fields given to a plain shader.
    /// ShaderError
    ///     A group that does not link with these values and fields.
    /// RuntimeError
    ///     The evaluation failed (e.g. a shader ``error()``).
    ///
    /// Example
    /// -------
    /// >>> out = sh.shade([[0, 0, 0], [0.5, 0, 0]], params={"k": 2.0})
    /// >>> out["emission"].shape
    /// (2, 3)
    #[pyo3(signature = (P, *, params=None, fields=None, time=0.0, interp=false))]
    #[allow(non_snake_case)]
    fn shade<'py>(
        &self,
        py: Python<'py>,
        P: &Bound<'py, PyAny>,
        params: Option<&Bound<'py, PyDict>>,
        fields: Option<&Bound<'py, PyDict>>,
        time: f64,
        interp: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let pts = points(P)?;
        if !time.is_finite() {
            return Err(PyValueError::new_err(format!("time: must be finite, got {time}")));
        }
        let args = param_args(params)?;
        let mut offered = Vec::new();
        if let Some(f) = fields {
            for (k, v) in f.iter() {
                let k: String =
                    k.extract().map_err(|_| PyTypeError::new_err("fields: keys must be strings"))?;
                let src = field_source(&k, &v)?;
                offered.push((k, src));
            }
        }
        let relinked;
        let sh = match &self.source {
            Source::Module(sh) => {
                if !offered.is_empty() {
                    return Err(PyValueError::new_err(shade::FIELDS_NEED_GROUP.replace("--field", "fields")));
                }
                if args.is_empty() {
                    sh
                } else {
                    let p = shade::parse_params(entry(&sh.module)?, &args).map_err(PyValueError::new_err)?;
                    relinked = shade::Shader {
                        sm: sh.sm.clone(),
                        module: sh.module.clone(),
                        params: p,
                        bound: Vec::new(),
                        unused_fields: Vec::new(),
                    };
                    &relinked
                }
            }
            Source::Group(path) => {
                let values = shade::parse_group_values(&args).map_err(PyValueError::new_err)?;
                relinked = load(py, &self.name, |report| {
                    shade::load_group(Path::new(path), &self.opts, &values, &offered, report)
                })?;
                for f in &relinked.unused_fields {
                    let msg =
                        std::ffi::CString::new(format!("fields[{f:?}]: no parameter of the group reads it"))
                            .unwrap_or_default();
                    PyErr::warn(py, &py.get_type::<pyo3::exceptions::PyUserWarning>(), &msg, 1)?;
                }
                &relinked
            }
        };
        let name = self.name.clone();
        let ev = py.detach(|| shade::evaluate(sh, &name, &pts, time as f32, interp)).map_err(|e| {
            PyRuntimeError::new_err(e.messages.iter().chain(&e.lines).cloned().collect::<Vec<_>>().join("\n"))
        })?;
        if !ev.messages.is_empty() {
            let sys = py.import("sys")?;
            let stderr = sys.getattr("stderr")?;
            for m in &ev.messages {
                stderr.call_method1("write", (format!("{m}\n"),))?;
            }
        }
        result_dict(py, &ev.samples)
    }

    fn __repr__(&self) -> String {
        format!("<nimbus.Shader {}>", self.name)
    }
}

fn entry(m: &nimbus_lang::ir::Module) -> PyResult<&nimbus_lang::ir::Function> {
    m.shader
        .filter(|h| h.index() < m.functions.len())
        .map(|h| &m.functions[h])
        .ok_or_else(|| PyRuntimeError::new_err("the module has no shader"))
}
