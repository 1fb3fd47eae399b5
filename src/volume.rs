//! Volume files as tools see them: the description `nimbus info --json`
//! prints, fields built from flat voxel arrays, a field's voxels read back
//! as a flat array, and Field3D and OpenVDB files written atomically.
//!
//! Flat arrays hold the data window x fastest, then y, then z, with the
//! components of a vector voxel interleaved: Field3D's own order, and a C
//! order numpy array of shape `(nz, ny, nx[, 3])`.
//!
//! Invariants:
//! - [`voxels`] returns every stored value exactly (widened to `f64`), so
//!   building a field from it and reading it back is lossless at the
//!   field's precision.
//! - A sparse field built by [`sparse_field`] allocates exactly the blocks
//!   holding a non-zero value; the others read as their empty value 0.
//! - [`write_f3d`] and [`write_vdb`] write to a temporary file in the
//!   target's folder and rename it, so a reader never sees a half-written
//!   file.

use std::path::Path;

use nimbus_runtime::field::sparse::MAX_ORDER;
use nimbus_runtime::field::{Box3i, DenseField, Field, FieldData, Mapping, Precision, SparseField, Voxels};
use nimbus_runtime::info::{FieldInfo, describe};
use nimbus_runtime::io::{VolumeFile, f3d, vdb};

/// What `nimbus info --json` reports for `file`.
pub fn info(file: &VolumeFile) -> Vec<FieldInfo> {
    describe(file)
}

/// [`info`] as the pretty JSON `nimbus info --json` prints.
pub fn info_json(file: &VolumeFile) -> Result<String, String> {
    serde_json::to_string_pretty(&info(file)).map_err(|e| format!("cannot encode JSON: {e}"))
}

/// Every value of the data window, in the module's flat order.
pub fn voxels(field: &Field) -> Vec<f64> {
    let dw = field.data_window();
    let c = field.components();
    let n = dw.voxel_count().unwrap_or(0) as usize;
    let mut out = Vec::with_capacity(n * c);
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                for ci in 0..c {
                    out.push(field.voxel_f64([i, j, k], ci));
                }
            }
        }
    }
    out
}

/// A dense field `(name, attribute)` over `window` (its extents too) from
/// flat `values`.
pub fn dense_field(
    (name, attribute): (&str, &str),
    mapping: Mapping,
    window: Box3i,
    components: usize,
    values: Voxels,
) -> Result<Field, String> {
    let d = DenseField::from_voxels(window, window, components, values).map_err(|e| e.0)?;
    Ok(Field::new(name, attribute, mapping, FieldData::Dense(d)))
}

/// A sparse field `(name, attribute)` over `window` (its extents too) in blocks of `2^order`
/// voxels per side from flat `values` (any precision; stored at
/// `precision`), allocating the blocks that hold a non-zero value.
pub fn sparse_field(
    (name, attribute): (&str, &str),
    mapping: Mapping,
    window: Box3i,
    components: usize,
    precision: Precision,
    order: u32,
    values: &Voxels,
) -> Result<Field, String> {
    if order == 0 || order > MAX_ORDER {
        return Err(format!("sparse block order {order} is outside 1..={MAX_ORDER}"));
    }
    let mut s = SparseField::new(window, window, components, precision, order).map_err(|e| e.0)?;
    let size = window.size().map_err(|e| e.0)?.map(|v| v as usize);
    if values.len() != size[0] * size[1] * size[2] * components {
        return Err(format!(
            "{} values for {}x{}x{} voxels of {components} components",
            values.len(),
            size[0],
            size[1],
            size[2]
        ));
    }
    let bs = 1usize << order;
    let br = s.block_res();
    let mut block = vec![0.0f64; bs * bs * bs * components];
    for bk in 0..br[2] {
        for bj in 0..br[1] {
            for bi in 0..br[0] {
                let mut any = false;
                for (n, chunk) in block.chunks_mut(components).enumerate() {
                    let (i, j, k) = (n & (bs - 1), (n >> order) & (bs - 1), n >> (2 * order));
                    let v = [bi as usize * bs + i, bj as usize * bs + j, bk as usize * bs + k];
                    // Voxels of a block hanging over the window are stored
                    // but never read; keep them zero.
                    let inside = v[0] < size[0] && v[1] < size[1] && v[2] < size[2];
                    for (c, slot) in chunk.iter_mut().enumerate() {
                        *slot = if inside {
                            values.get_f64(((v[2] * size[1] + v[1]) * size[0] + v[0]) * components + c)
                        } else {
                            0.0
                        };
                        any |= *slot != 0.0;
                    }
                }
                if any {
                    // Rounded to the field's precision (exact for values
                    // that came from it).
                    s.set_block([bi, bj, bk], &block).map_err(|e| e.0)?;
                }
            }
        }
    }
    Ok(Field::new(name, attribute, mapping, FieldData::Sparse(s)))
}

/// Writes `bytes` to `path` through a temporary file renamed into place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    let result =
        std::fs::write(&tmp, bytes).map_err(|e| format!("cannot write {}: {e}", tmp.display())).and_then(
            |()| std::fs::rename(&tmp, path).map_err(|e| format!("cannot rename to {}: {e}", path.display())),
        );
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `fields` as a Field3D file (atomically); returns its size.
pub fn write_f3d(path: &Path, fields: &[&Field]) -> Result<usize, String> {
    let bytes = f3d::encode(fields).map_err(|e| format!("{}: {e}", path.display()))?;
    write_atomic(path, &bytes)?;
    Ok(bytes.len())
}

/// Writes `fields` as an OpenVDB file (atomically; one grid per field, see
/// `nimbus_runtime::io::vdb::encode`); returns its size.
pub fn write_vdb(path: &Path, fields: &[&Field]) -> Result<usize, String> {
    let bytes = vdb::encode(fields).map_err(|e| format!("{}: {e}", path.display()))?;
    write_atomic(path, &bytes)?;
    Ok(bytes.len())
}
