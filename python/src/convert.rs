//! Conversions between Python values and the crate's: scene dicts to TOML,
//! parameter values to the CLI's `--param` text, IR literals to Python,
//! and numpy arrays both ways.

use nimbus_lang::ir::Literal;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A Python value as TOML (`what` names it in errors): dicts with string
/// keys, lists and tuples, str, bool, int, float and path-like objects.
pub fn to_toml(v: &Bound<'_, PyAny>, what: &str) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 =
            v.extract().map_err(|_| PyValueError::new_err(format!("{what}: integer out of range")))?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err(format!("{what}: keys must be strings, got {k:?}")))?;
            let sub = format!("{what}.{k}");
            t.insert(k, to_toml(&x, &sub)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            a.push(to_toml(&x?, &format!("{what}.{i}"))?);
        }
        return Ok(toml::Value::Array(a));
    }
    let py = v.py();
    if v.hasattr("__fspath__")? {
        let p = py.import("os")?.call_method1("fspath", (v,))?;
        return to_toml(&p, what);
    }
    // numpy scalars and arrays: through their Python equivalents.
    if v.hasattr("tolist")? {
        return to_toml(&v.call_method0("tolist")?, what);
    }
    Err(PyTypeError::new_err(format!(
        "{what}: cannot put a {} in a scene (expected dict, list, str, bool, int or float)",
        v.get_type().name()?
    )))
}

/// A parameter value as the text `--param NAME=TEXT` takes: numbers as
/// Rust prints them (shortest round trip), sequences comma-joined, strings
/// as they are.
pub fn param_text(v: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    if v.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!("{what}: expected a number or string, got a bool")));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract()?;
        return Ok(i.to_string());
    }
    if v.is_instance_of::<PyFloat>() {
        let f: f64 = v.extract()?;
        return Ok(f.to_string());
    }
    if v.is_instance_of::<PyString>() {
        return v.extract();
    }
    if v.hasattr("tolist")? {
        return param_text(&v.call_method0("tolist")?, what);
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut parts = Vec::new();
        for x in v.try_iter()? {
            parts.push(param_text(&x?, what)?);
        }
        return Ok(parts.join(","));
    }
    Err(PyTypeError::new_err(format!(
        "{what}: expected a number, a sequence of numbers or a string, got {}",
        v.get_type().name()?
    )))
}

/// An IR literal as a Python value: int, float, a tuple for triples and
/// matrices (16 floats), str, a list for arrays, `None` for a closure.
pub fn literal<'py>(py: Python<'py>, l: &Literal) -> PyResult<Bound<'py, PyAny>> {
    Ok(match l {
        Literal::Int(i) => i.into_pyobject(py)?.into_any(),
        Literal::Float(f) => (*f as f64).into_pyobject(py)?.into_any(),
        Literal::Triple(t) => PyTuple::new(py, t.map(f64::from))?.into_any(),
        Literal::Matrix(m) => PyTuple::new(py, m.map(f64::from))?.into_any(),
        Literal::String(s) => s.into_pyobject(py)?.into_any(),
        Literal::NullClosure => py.None().into_bound(py),
        Literal::Aggregate(a) => {
            let items = a.iter().map(|x| literal(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
    })
}

/// The dtype kind (`f`, `i`, `u`, ...) and name of an array.
pub fn dtype_of(a: &Bound<'_, PyUntypedArray>) -> PyResult<(u8, String)> {
    use numpy::PyArrayDescrMethods;
    let d = a.dtype();
    Ok((d.kind(), d.str()?.to_string()))
}

/// `v` as a numpy array (any array-like), with its shape and dtype kind.
pub fn as_array<'py>(v: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    let py = v.py();
    let np = py.import("numpy")?;
    let a = np
        .call_method1("asarray", (v,))
        .map_err(|e| PyTypeError::new_err(format!("{what}: not an array: {e}")))?;
    a.cast_into::<PyUntypedArray>().map_err(|_| PyTypeError::new_err(format!("{what}: not an array")))
}

/// The array's values as f64 in C order, after checking its dtype is a
/// real number type (`ints`: integers too).
pub fn f64_values(a: &Bound<'_, PyUntypedArray>, what: &str, ints: bool) -> PyResult<Vec<f64>> {
    let (kind, name) = dtype_of(a)?;
    let ok = kind == b'f' || (ints && (kind == b'i' || kind == b'u'));
    if !ok {
        let expect =
            if ints { "a float or integer array" } else { "a float array (float16, float32 or float64)" };
        return Err(PyTypeError::new_err(format!("{what}: expected {expect}, got dtype {name}")));
    }
    let py = a.py();
    let c = py.import("numpy")?.call_method1("ascontiguousarray", (a, "float64"))?;
    let r: PyReadonlyArrayDyn<f64> = c.extract()?;
    Ok(r.as_array().iter().copied().collect())
}

/// A new array of `shape` over `data` (C order).
pub fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, data).reshape(shape.to_vec())?.into_any())
}
