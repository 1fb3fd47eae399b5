//! `nimbus.open_volume`, `nimbus.VolumeFile` and `nimbus.write_f3d`.
//!
//! Arrays are indexed `[k, j, i]` (z, y, x), shape `(nz, ny, nx)` for a
//! scalar field and `(nz, ny, nx, 3)` for a vector one, over the field's
//! data window: a C-order array is then Field3D's own voxel order
//! (`nimbus::volume`). Voxel `(i, j, k)` of a field with a world box
//! `(min, max)` is centred at `min + (ijk + 0.5) * (max - min) / n`.
//!
//! A field spec (for `write_f3d` and `Shader.shade`'s `fields`) is a
//! tuple `(array, box)` or a dict with `data` (the array: float16,
//! float32 or float64, stored at that precision), one of `box` (`(min,
//! max)` world corners) or `matrix` (local-to-world, 16 numbers in Imath
//! order: what `VolumeFile.fields` reports as `mapping.local_to_world`),
//! and optionally `sparse` (default False) and `block_order` (default 4,
//! 16^3 blocks).

use std::path::PathBuf;
use std::sync::Arc;

use nimbus_runtime::field::mapping::from_imath;
use nimbus_runtime::field::{Box3i, Field, Mapping, MatrixMapping, Precision, Voxels};
use numpy::PyUntypedArrayMethods;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::convert;

/// An opened volume file (.f3d, .vdb, or .raw with its .json sidecar).
///
/// Opening reads the file's directory of fields; voxels load on
/// ``load``. Made by ``nimbus.open_volume``; a ``VolumeFile`` (or
/// ``(VolumeFile, grid)``) can be bound to a group's parameters in
/// ``Shader.shade(fields=...)``.
///
/// Attributes
/// ----------
/// path : str
///     The file's path.
/// fields : list[dict]
///     One dict per field, as ``nimbus info --json`` reports it.
///
/// Example
/// -------
/// >>> vf = nimbus.open_volume("examples/data/smoke.f3d")
/// >>> [(f["name"], f["attribute"]) for f in vf.fields]
/// [('smoke', 'density')]
/// >>> density, info = vf.load("density")
/// >>> density.shape, density.dtype
/// ((48, 64, 48), dtype('float16'))
#[pyclass(module = "nimbus", frozen)]
pub struct VolumeFile {
    pub file: Arc<nimbus_runtime::io::VolumeFile>,
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl VolumeFile {
    /// One dict per field, exactly what ``nimbus info --json`` reports:
    /// its name, attribute, type, precision, windows, mapping
    /// (``mapping.local_to_world``), sizes and so on.
    #[getter]
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = nimbus::volume::info_json(&self.file).map_err(PyValueError::new_err)?;
        json_loads(py, &text)
    }

    /// The file's path.
    #[getter]
    fn path(&self) -> String {
        self.file.path().display().to_string()
    }

    /// Loads one field's voxels.
    ///
    /// Parameters
    /// ----------
    /// name : str
    ///     The field as ``name:attribute``, or its attribute or name alone
    ///     when that is unambiguous.
    ///
    /// Returns
    /// -------
    /// tuple[numpy.ndarray, dict]
    ///     The voxels over the field's data window, indexed ``[k, j, i]``
    ///     (z, y, x): shape (nz, ny, nx) for a scalar field, (nz, ny, nx,
    ///     3) for a vector one, in the stored precision (float16, float32
    ///     or float64); and the field's ``fields`` entry.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     No such field, or an ambiguous name.
    /// OSError
    ///     The voxels could not be read.
    ///
    /// Example
    /// -------
    /// >>> density, info = nimbus.open_volume("examples/data/smoke.f3d").load("density")
    /// >>> density.shape
    /// (48, 64, 48)
    fn load<'py>(&self, py: Python<'py>, name: &str) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let i = self.file.find(name).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let file = self.file.clone();
        let (field, values) = py
            .detach(move || {
                let f = file.load_index(i)?;
                let v = nimbus::volume::voxels(&f);
                Ok::<_, nimbus_runtime::io::FileError>((f, v))
            })
            .map_err(|e| PyOSError::new_err(e.to_string()))?;
        let s = field.data_window().size().map_err(|e| PyValueError::new_err(e.0))?;
        let mut shape = vec![s[2] as usize, s[1] as usize, s[0] as usize];
        if field.components() == 3 {
            shape.push(3);
        }
        let arr = match field.precision() {
            Precision::F16 => {
                convert::array(py, values.iter().map(|&x| half::f16::from_f64(x)).collect(), &shape)?
            }
            Precision::F32 => convert::array(py, values.iter().map(|&x| x as f32).collect(), &shape)?,
            Precision::F64 => convert::array(py, values, &shape)?,
        };
        let infos = self.fields(py)?;
        Ok((arr, infos.get_item(i)?))
    }

    fn __repr__(&self) -> String {
        format!("<nimbus.VolumeFile {} ({} fields)>", self.file.path().display(), self.file.fields().len())
    }
}

/// Opens a volume file (.f3d, .vdb, or .raw with its .json sidecar).
///
/// Reads its directory of fields (names, types, windows, mappings); the
/// voxels load with ``VolumeFile.load``.
///
/// Parameters
/// ----------
/// path : str | os.PathLike
///     The volume file.
///
/// Returns
/// -------
/// VolumeFile
///     The opened file.
///
/// Raises
/// ------
/// FileNotFoundError
///     The file does not exist.
/// OSError
///     It is not a volume file Nimbus reads.
///
/// Example
/// -------
/// >>> vf = nimbus.open_volume("examples/data/cloud64_density.vdb")
/// >>> vf.fields[0]["name"]
/// 'density'
#[pyfunction]
pub fn open_volume(py: Python<'_>, path: PathBuf) -> PyResult<VolumeFile> {
    if !path.is_file() {
        return Err(PyFileNotFoundError::new_err(format!("volume file not found: {}", path.display())));
    }
    let f = py.detach(|| nimbus_runtime::io::open(&path)).map_err(|e| PyOSError::new_err(e.to_string()))?;
    Ok(VolumeFile { file: Arc::new(f) })
}

fn triple(v: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; 3]> {
    let a = convert::as_array(v, what)?;
    let x = convert::f64_values(&a, what, true)?;
    match x[..] {
        [a, b, c] if x.iter().all(|v| v.is_finite()) => Ok([a, b, c]),
        _ => Err(PyValueError::new_err(format!("{what}: expected three finite numbers"))),
    }
}

/// A field from a spec (module docs); `key` is `name:attribute` or an
/// attribute (the partition then takes its name).
pub fn field_from_spec(key: &str, spec: &Bound<'_, PyAny>, what: &str) -> PyResult<Field> {
    let (name, attribute) = key.split_once(':').unwrap_or((key, key));
    let (data, bx, matrix, sparse, order) = if let Ok(t) = spec.cast::<PyTuple>() {
        if t.len() != 2 {
            return Err(PyValueError::new_err(format!("{what}: expected (array, box) or a dict")));
        }
        (t.get_item(0)?, Some(t.get_item(1)?), None, false, 4u32)
    } else if let Ok(d) = spec.cast::<PyDict>() {
        for k in d.keys() {
            let k: String = k.extract()?;
            if !["data", "box", "matrix", "sparse", "block_order"].contains(&k.as_str()) {
                return Err(PyValueError::new_err(format!(
                    "{what}: unknown key `{k}` (expected data, box or matrix, sparse, block_order)"
                )));
            }
        }
        let data = d.get_item("data")?.ok_or_else(|| PyValueError::new_err(format!("{what}: no `data`")))?;
        let sparse = d.get_item("sparse")?.map(|v| v.extract::<bool>()).transpose()?.unwrap_or(false);
        let order = d.get_item("block_order")?.map(|v| v.extract::<u32>()).transpose()?.unwrap_or(4);
        (data, d.get_item("box")?, d.get_item("matrix")?, sparse, order)
    } else {
        return Err(PyTypeError::new_err(format!(
            "{what}: expected (array, box) or a dict with data and box or matrix, got {}",
            spec.get_type().name()?
        )));
    };
    let arr = convert::as_array(&data, &format!("{what} data"))?;
    let shape = arr.shape().to_vec();
    let components = match shape.len() {
        3 => 1,
        4 if shape[3] == 3 => 3,
        _ => {
            return Err(PyValueError::new_err(format!(
                "{what}: data must have shape (nz, ny, nx) or (nz, ny, nx, 3), got {shape:?}"
            )));
        }
    };
    if shape[..3].contains(&0) {
        return Err(PyValueError::new_err(format!("{what}: data is empty (shape {shape:?})")));
    }
    let (kind, dtype) = convert::dtype_of(&arr)?;
    use numpy::PyArrayDescrMethods;
    let precision = match (kind, arr.dtype().itemsize()) {
        (b'f', 2) => Precision::F16,
        (b'f', 4) => Precision::F32,
        (b'f', 8) => Precision::F64,
        _ => {
            return Err(PyTypeError::new_err(format!(
                "{what}: data must be float16, float32 or float64, got dtype {dtype}"
            )));
        }
    };
    let values = convert::f64_values(&arr, &format!("{what} data"), false)?;
    let mapping = match (bx, matrix) {
        (Some(b), None) => {
            let t: Vec<Bound<'_, PyAny>> = match b.try_iter() {
                Ok(it) => it.collect::<PyResult<_>>()?,
                Err(_) => Vec::new(),
            };
            if t.len() != 2 {
                return Err(PyValueError::new_err(format!("{what}: box must be (min, max)")));
            }
            let lo = triple(&t[0], &format!("{what} box min"))?;
            let hi = triple(&t[1], &format!("{what} box max"))?;
            if !(0..3).all(|a| hi[a] > lo[a]) {
                return Err(PyValueError::new_err(format!(
                    "{what}: box max {hi:?} must exceed min {lo:?} on every axis"
                )));
            }
            Mapping::world_box(glam::DVec3::from_array(lo), glam::DVec3::from_array(hi))
                .map_err(|e| PyValueError::new_err(format!("{what}: {}", e.0)))?
        }
        (None, Some(m)) => {
            let a = convert::as_array(&m, &format!("{what} matrix"))?;
            let v = convert::f64_values(&a, &format!("{what} matrix"), true)?;
            let m: [f64; 16] = v.try_into().map_err(|_| {
                PyValueError::new_err(format!("{what}: matrix must hold 16 numbers (Imath order)"))
            })?;
            let mm = MatrixMapping::fixed(from_imath(&m))
                .map_err(|e| PyValueError::new_err(format!("{what}: {}", e.0)))?;
            Mapping::Matrix(mm)
        }
        _ => return Err(PyValueError::new_err(format!("{what}: give exactly one of box and matrix"))),
    };
    let window = Box3i::from_res([shape[2] as u32, shape[1] as u32, shape[0] as u32]);
    let voxels = match precision {
        Precision::F16 => Voxels::F16(values.iter().map(|&x| half::f16::from_f64(x)).collect()),
        Precision::F32 => Voxels::F32(values.iter().map(|&x| x as f32).collect()),
        Precision::F64 => Voxels::F64(values),
    };
    let r = if sparse {
        nimbus::volume::sparse_field(
            (name, attribute),
            mapping,
            window,
            components,
            precision,
            order,
            &voxels,
        )
    } else {
        nimbus::volume::dense_field((name, attribute), mapping, window, components, voxels)
    };
    r.map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// Writes fields to a Field3D file that Nimbus and Field3D read.
///
/// The file is written atomically (never left half-written).
///
/// Parameters
/// ----------
/// path : str | os.PathLike
///     The ``.f3d`` file to write.
/// fields : dict[str, object]
///     ``attribute`` or ``name:attribute`` to a field spec: a tuple
///     ``(array, box)``, or a dict with ``data`` (the array), one of
///     ``box`` (``(min, max)`` world corners) or ``matrix``
///     (local-to-world, 16 numbers in Imath order), and optionally
///     ``sparse`` (bool, default False) and ``block_order`` (int, default
///     4: 16^3 blocks). The array is (nz, ny, nx) or (nz, ny, nx, 3),
///     float16, float32 or float64, stored at that precision.
///
/// Returns
/// -------
/// None
///
/// Raises
/// ------
/// TypeError
///     A spec or dtype of the wrong type.
/// ValueError
///     No fields, a wrong shape, an empty array or a bad box or matrix.
/// OSError
///     The file could not be written.
///
/// Example
/// -------
/// >>> density = numpy.full((8, 8, 8), 0.5, numpy.float32)
/// >>> nimbus.write_f3d("cube.f3d", {"density": (density, ((-1, -1, -1), (1, 1, 1)))})
#[pyfunction]
pub fn write_f3d(py: Python<'_>, path: PathBuf, fields: &Bound<'_, PyDict>) -> PyResult<()> {
    if fields.is_empty() {
        return Err(PyValueError::new_err("fields: nothing to write"));
    }
    let mut built = Vec::new();
    for (k, v) in fields.iter() {
        let k: String = k.extract().map_err(|_| PyTypeError::new_err("fields: keys must be strings"))?;
        built.push(field_from_spec(&k, &v, &format!("fields[{k:?}]"))?);
    }
    py.detach(|| {
        let refs: Vec<&Field> = built.iter().collect();
        nimbus::volume::write_f3d(&path, &refs)
    })
    .map_err(PyOSError::new_err)?;
    Ok(())
}
