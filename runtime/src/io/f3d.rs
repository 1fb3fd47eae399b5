//! Field3D `.f3d` files (HDF5 backend): read and write, with the pure-Rust
//! `hdf5-reader` / `hdf5-writer` crates.
//!
//! # Layout (as Field3D 1.x writes it)
//!
//! ```text
//! /                                   @version_number int[3]
//! /<partition>.<n>/                   @is_field3d_partition "1"
//!     mapping/                        @mapping_type "MatrixFieldMapping" | ...
//!     <layer>/                        @class_type "field3d_layer"
//!                                     @class_name "DenseField" | "SparseField" | "MACField"
//!                                     @version 1, @extents int[6], @data_window int[6],
//!                                     @components int
//!         data                        DenseField: x fastest, components interleaved
//!         metadata/                   one attribute per item (int, float, string, V3i, V3f)
//! ```
//!
//! The partition is the field name (Field3D makes partition groups unique by
//! a `.<n>` suffix, which the reader strips); the layer is the attribute
//! name. Sparse layers add `@block_order`, `@num_blocks`, `@block_res int[3]`,
//! `@bits_per_component`, `@num_occupied_blocks` and the datasets
//! `block_is_allocated_data` (int8 per block), `block_empty_value_data`
//! (components per block) and `data` (`[occupied, voxels_per_block *
//! components]`, blocks in index order). MAC layers add
//! `@bits_per_component` and `u_data`, `v_data`, `w_data`. Half values are
//! stored as int16 bit patterns.
//!
//! Mappings: `NullFieldMapping` (`@NullFieldMapping data`, a string);
//! `MatrixFieldMapping` in the old form `@MatrixFieldMapping data` (16
//! doubles, one static sample) or with time samples `@num_time_samples`,
//! `@time_<i>`, `@matrix_<i>`; `FrustumFieldMapping` with
//! `@z_distribution` ("perspective" / "uniform"), `@num_time_samples`,
//! `@time_<i>`, `@screen_to_world_<i>`, `@camera_to_world_<i>`. Matrices
//! are Imath row-vector matrices, row-major.
//!
//! The writer writes the time-sample form and, for matrix mappings, also the
//! old `MatrixFieldMapping data` attribute (first sample) so that readers
//! predating motion blur still place the field.
//!
//! # Lazy loading and validation
//!
//! [`F3dReader::open`] reads object headers and attributes only (plus the
//! one-byte-per-block allocation table of sparse layers, to count active
//! voxels); voxel datasets are read by [`FormatReader::load`]. All reads go
//! through a byte-counting storage, so [`FormatReader::bytes_read`] reports
//! what was read. Every size is checked (against the caps in
//! [`crate::field`] and against the dataset shapes) before allocating.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::DMat4;
use half::f16;
use hdf5_reader::storage::{FileStorage, Storage, StorageBuffer};
use hdf5_reader::{Datatype, Hdf5File};

use super::{FieldDesc, FileError, FormatReader};
use crate::field::mapping::{from_imath, to_imath};
use crate::field::{
    Box3i, DenseField, Field, FieldData, FieldKind, FrustumMapping, MacField, Mapping, MatrixMapping,
    MetaValue, Metadata, Precision, Scalar, SparseField, SparseStore, Voxels, ZDistribution,
};

/// A storage that counts the bytes it serves.
struct CountingStorage {
    inner: FileStorage,
    read: Arc<AtomicU64>,
}

impl Storage for CountingStorage {
    fn len(&self) -> u64 {
        self.inner.len()
    }

    fn read_range(&self, offset: u64, len: usize) -> hdf5_reader::error::Result<StorageBuffer> {
        self.read.fetch_add(len as u64, Ordering::Relaxed);
        self.inner.read_range(offset, len)
    }
}

/// Where one layer lives and what its header says.
#[derive(Debug, Clone)]
struct LayerInfo {
    /// HDF5 path of the layer group.
    path: String,
    bits: u32,
    block_order: u32,
    occupied: u64,
}

/// An open Field3D file: directory read, voxels on demand.
pub struct F3dReader {
    path: PathBuf,
    file: Hdf5File,
    read: Arc<AtomicU64>,
    fields: Vec<FieldDesc>,
    layers: Vec<LayerInfo>,
}

fn h5<T>(path: &Path, field: Option<&str>, r: hdf5_reader::error::Result<T>) -> Result<T, FileError> {
    r.map_err(|e| FileError::new(path, field, format!("HDF5: {e}")))
}

/// Runs `f`, turning a panic inside the HDF5 crate into an error: a corrupt
/// file must never take the renderer down.
fn guarded<T>(path: &Path, f: impl FnOnce() -> Result<T, FileError>) -> Result<T, FileError> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(_) => Err(FileError::new(path, None, "the HDF5 reader failed on malformed data")),
    }
}

/// Attribute access with file / field context for errors.
struct Attrs<'a> {
    path: &'a Path,
    field: &'a str,
    attrs: Vec<hdf5_reader::Attribute>,
}

impl Attrs<'_> {
    fn get(&self, name: &str) -> Option<&hdf5_reader::Attribute> {
        self.attrs.iter().find(|a| a.name == name)
    }

    fn err(&self, msg: String) -> FileError {
        FileError::new(self.path, Some(self.field), msg)
    }

    fn string(&self, name: &str) -> Result<String, FileError> {
        let a = self.get(name).ok_or_else(|| self.err(format!("missing attribute '{name}'")))?;
        a.read_string().map_err(|e| self.err(format!("attribute '{name}' is not a string: {e}")))
    }

    fn ints(&self, name: &str, n: usize) -> Result<Vec<i32>, FileError> {
        let a = self.get(name).ok_or_else(|| self.err(format!("missing attribute '{name}'")))?;
        if !matches!(a.datatype, Datatype::FixedPoint { .. }) {
            return Err(self.err(format!("attribute '{name}' is not an integer")));
        }
        let v = a.read_1d::<i32>().map_err(|e| self.err(format!("attribute '{name}': {e}")))?;
        if v.len() != n {
            return Err(self.err(format!("attribute '{name}' has {} values, expected {n}", v.len())));
        }
        Ok(v)
    }

    fn int(&self, name: &str) -> Result<i32, FileError> {
        Ok(self.ints(name, 1)?[0])
    }

    fn doubles(&self, name: &str, n: usize) -> Result<Vec<f64>, FileError> {
        let a = self.get(name).ok_or_else(|| self.err(format!("missing attribute '{name}'")))?;
        if !matches!(a.datatype, Datatype::FloatingPoint { .. }) {
            return Err(self.err(format!("attribute '{name}' is not floating point")));
        }
        let v = a.read_1d::<f64>().map_err(|e| self.err(format!("attribute '{name}': {e}")))?;
        if v.len() != n {
            return Err(self.err(format!("attribute '{name}' has {} values, expected {n}", v.len())));
        }
        Ok(v)
    }

    fn matrix(&self, name: &str) -> Result<DMat4, FileError> {
        let v = self.doubles(name, 16)?;
        let mut a = [0.0; 16];
        a.copy_from_slice(&v);
        if a.iter().any(|x| !x.is_finite()) {
            return Err(self.err(format!("matrix '{name}' has a NaN or infinite entry")));
        }
        Ok(from_imath(&a))
    }

    fn box3i(&self, name: &str) -> Result<Box3i, FileError> {
        let v = self.ints(name, 6)?;
        let b = Box3i::new([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
        b.voxel_count().map_err(|e| self.err(format!("attribute '{name}': {e}")))?;
        Ok(b)
    }
}

/// Strips Field3D's `.<n>` partition suffix.
fn partition_name(group: &str) -> &str {
    match group.rsplit_once('.') {
        Some((stem, n)) if !stem.is_empty() && !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => stem,
        _ => group,
    }
}

impl F3dReader {
    /// Opens `path` and reads its directory.
    pub fn open(path: &Path) -> Result<F3dReader, FileError> {
        guarded(path, || Self::open_inner(path))
    }

    fn open_inner(path: &Path) -> Result<F3dReader, FileError> {
        let inner =
            FileStorage::open(path).map_err(|e| FileError::new(path, None, format!("cannot open: {e}")))?;
        let read = Arc::new(AtomicU64::new(0));
        let storage = Arc::new(CountingStorage { inner, read: read.clone() });
        let file = Hdf5File::from_storage(storage)
            .map_err(|e| FileError::new(path, None, format!("not a Field3D (HDF5) file: {e}")))?;
        let root = h5(path, None, file.root_group())?;
        let mut fields = Vec::new();
        let mut layers = Vec::new();
        let (groups, _) = h5(path, None, root.members())?;
        for part in groups {
            let gname = part.name().to_string();
            let pattrs = Attrs { path, field: &gname, attrs: h5(path, Some(&gname), part.attributes())? };
            if pattrs.get("is_field3d_partition").is_none() {
                // Global metadata and foreign groups are not partitions.
                continue;
            }
            let name = partition_name(&gname).to_string();
            let mapping_group = h5(path, Some(&gname), part.group("mapping"))?;
            let mapping = read_mapping(path, &gname, &mapping_group)?;
            let (layer_groups, _) = h5(path, Some(&gname), part.members())?;
            for layer in layer_groups {
                if layer.name() == "mapping" {
                    continue;
                }
                let lpath = format!("{gname}/{}", layer.name());
                let attrs = Attrs { path, field: &lpath, attrs: h5(path, Some(&lpath), layer.attributes())? };
                if attrs.get("class_type").is_none() {
                    continue;
                }
                let class_type = attrs.string("class_type")?;
                if class_type != "field3d_layer" {
                    continue;
                }
                let (desc, info) = read_layer_header(path, &name, &lpath, &layer, &attrs, &mapping)?;
                fields.push(desc);
                layers.push(info);
            }
        }
        if fields.is_empty() {
            return Err(FileError::new(path, None, "the file holds no Field3D layers"));
        }
        Ok(F3dReader { path: path.to_path_buf(), file, read, fields, layers })
    }
}

fn read_mapping(path: &Path, part: &str, g: &hdf5_reader::group::Group) -> Result<Mapping, FileError> {
    let field = format!("{part}/mapping");
    let a = Attrs { path, field: &field, attrs: h5(path, Some(&field), g.attributes())? };
    let kind = a.string("mapping_type")?;
    let times = |a: &Attrs| -> Result<Option<Vec<f64>>, FileError> {
        if a.get("num_time_samples").is_none() {
            return Ok(None);
        }
        let n = a.int("num_time_samples")?;
        if !(1..=4096).contains(&n) {
            return Err(a.err(format!("num_time_samples {n} is outside 1..=4096")));
        }
        let mut t = Vec::with_capacity(n as usize);
        for i in 0..n {
            let name = format!("time_{i}");
            let at = a.get(&name).ok_or_else(|| a.err(format!("missing attribute '{name}'")))?;
            let v = at.read_as_f64().map_err(|e| a.err(format!("attribute '{name}': {e}")))?;
            t.push(v);
        }
        Ok(Some(t))
    };
    let fe = |e: crate::field::FieldError| a.err(e.0);
    match kind.as_str() {
        "NullFieldMapping" => Ok(Mapping::Null),
        "MatrixFieldMapping" => {
            let samples = match times(&a)? {
                Some(t) => {
                    let mut s = Vec::with_capacity(t.len());
                    for (i, t) in t.into_iter().enumerate() {
                        s.push((t, a.matrix(&format!("matrix_{i}"))?));
                    }
                    s
                }
                None => vec![(0.0, a.matrix("MatrixFieldMapping data")?)],
            };
            Ok(Mapping::Matrix(MatrixMapping::new(samples).map_err(fe)?))
        }
        "FrustumFieldMapping" => {
            let z = match a.get("z_distribution") {
                None => ZDistribution::Perspective,
                Some(at) => match at.read_string().ok().as_deref() {
                    Some("perspective") => ZDistribution::Perspective,
                    Some("uniform") => ZDistribution::Uniform,
                    Some(other) => {
                        return Err(a.err(format!("unknown z_distribution '{other}'")));
                    }
                    None => match at.read_as_f64() {
                        Ok(0.0) => ZDistribution::Perspective,
                        Ok(1.0) => ZDistribution::Uniform,
                        _ => return Err(a.err("unreadable z_distribution".into())),
                    },
                },
            };
            let t = times(&a)?.ok_or_else(|| a.err("missing attribute 'num_time_samples'".into()))?;
            let mut s = Vec::with_capacity(t.len());
            for (i, t) in t.into_iter().enumerate() {
                s.push((
                    t,
                    a.matrix(&format!("screen_to_world_{i}"))?,
                    a.matrix(&format!("camera_to_world_{i}"))?,
                ));
            }
            Ok(Mapping::Frustum(FrustumMapping::new(s, z).map_err(fe)?))
        }
        other => Err(a.err(format!("unknown mapping type '{other}'"))),
    }
}

fn dataset_precision(path: &Path, field: &str, d: &hdf5_reader::Dataset) -> Result<Precision, FileError> {
    match d.dtype() {
        Datatype::FloatingPoint { size: 4, .. } => Ok(Precision::F32),
        Datatype::FloatingPoint { size: 8, .. } => Ok(Precision::F64),
        // Field3D stores half as int16 bit patterns.
        Datatype::FixedPoint { size: 2, .. } => Ok(Precision::F16),
        other => Err(FileError::new(
            path,
            Some(field),
            format!("dataset '{}' has unsupported storage type {other:?}", d.name()),
        )),
    }
}

fn read_metadata(path: &Path, field: &str, layer: &hdf5_reader::group::Group) -> Metadata {
    let mut md = Metadata::new();
    let Ok(g) = layer.group("metadata") else {
        return md;
    };
    let Ok(attrs) = g.attributes() else {
        return md;
    };
    let _ = (path, field);
    for a in attrs {
        let n = a.num_elements().unwrap_or(0);
        let v = match &a.datatype {
            Datatype::String { .. } | Datatype::VarLen { .. } => a.read_string().ok().map(MetaValue::Str),
            Datatype::FixedPoint { .. } => match (n, a.read_1d::<i32>()) {
                (1, Ok(v)) => Some(MetaValue::Int(v[0])),
                (3, Ok(v)) => Some(MetaValue::VecInt([v[0], v[1], v[2]])),
                _ => None,
            },
            Datatype::FloatingPoint { .. } => match (n, a.read_1d::<f32>()) {
                (1, Ok(v)) => Some(MetaValue::Float(v[0])),
                (3, Ok(v)) => Some(MetaValue::VecFloat([v[0], v[1], v[2]])),
                _ => None,
            },
            _ => None,
        };
        // Metadata of other types is skipped: it never changes how a field
        // renders, and refusing the file over it would help no one.
        if let Some(v) = v {
            md.insert(a.name.clone(), v);
        }
    }
    md
}

fn read_layer_header(
    path: &Path,
    name: &str,
    lpath: &str,
    layer: &hdf5_reader::group::Group,
    a: &Attrs,
    mapping: &Mapping,
) -> Result<(FieldDesc, LayerInfo), FileError> {
    let class = a.string("class_name")?;
    let kind = match class.as_str() {
        "DenseField" => FieldKind::Dense,
        "SparseField" => FieldKind::Sparse,
        "MACField" => FieldKind::Mac,
        other => return Err(a.err(format!("unsupported field class '{other}'"))),
    };
    let version = a.int("version")?;
    if version != 1 {
        return Err(a.err(format!("{class} version {version} is not supported")));
    }
    let extents = a.box3i("extents")?;
    let data_window = a.box3i("data_window")?;
    let components = a.int("components")?;
    if components != 1 && components != 3 {
        return Err(a.err(format!("{components} components (expected 1 or 3)")));
    }
    let components = components as usize;
    if kind == FieldKind::Mac && components != 3 {
        return Err(a.err("a MACField has 3 components".into()));
    }
    let bits_attr = |a: &Attrs| -> Result<Precision, FileError> {
        let b = a.int("bits_per_component")?;
        Precision::from_bits(i64::from(b))
            .ok_or_else(|| a.err(format!("bits_per_component {b} is not 16, 32 or 64")))
    };
    let mut info = LayerInfo { path: lpath.to_string(), bits: 0, block_order: 0, occupied: 0 };
    let dw_voxels = data_window.voxel_count().map_err(|e| a.err(e.0))?;
    let (precision, active, order) = match kind {
        FieldKind::Dense => {
            let d = h5(path, Some(lpath), layer.dataset("data"))?;
            (dataset_precision(path, lpath, &d)?, dw_voxels, None)
        }
        FieldKind::Mac => (bits_attr(a)?, dw_voxels, None),
        FieldKind::Sparse => {
            let p = bits_attr(a)?;
            let order = a.int("block_order")?;
            if !(1..=crate::field::sparse::MAX_ORDER as i32).contains(&order) {
                return Err(a.err(format!("block_order {order} is outside 1..=7")));
            }
            let order = order as u32;
            let res = a.ints("block_res", 3)?;
            let size = data_window.size().map_err(|e| a.err(e.0))?;
            let want = size.map(|s| s.div_ceil(1u64 << order));
            if (0..3).any(|i| i64::from(res[i]) != want[i] as i64) {
                return Err(
                    a.err(format!("block_res {res:?} does not tile the data window (expected {want:?})"))
                );
            }
            let nblocks = want[0] * want[1] * want[2];
            let nb_attr = a.int("num_blocks")?;
            if i64::from(nb_attr) != nblocks as i64 {
                return Err(a.err(format!("num_blocks {nb_attr} disagrees with block_res {res:?}")));
            }
            let occupied = a.int("num_occupied_blocks")?;
            if occupied < 0 || occupied as u64 > nblocks {
                return Err(a.err(format!("num_occupied_blocks {occupied} is outside 0..={nblocks}")));
            }
            info.occupied = occupied as u64;
            let alloc = read_allocation(path, lpath, layer, nblocks)?;
            let active = active_voxels(&alloc, want, size, order);
            (p, active, Some(order))
        }
    };
    info.bits = precision.bits();
    info.block_order = order.unwrap_or(0);
    let desc = FieldDesc {
        name: name.to_string(),
        attribute: layer.name().to_string(),
        kind,
        components,
        precision,
        extents,
        data_window,
        mapping: mapping.clone(),
        active_voxels: active,
        block_order: order,
        metadata: read_metadata(path, lpath, layer),
    };
    Ok((desc, info))
}

fn read_allocation(
    path: &Path,
    lpath: &str,
    layer: &hdf5_reader::group::Group,
    nblocks: u64,
) -> Result<Vec<bool>, FileError> {
    let d = h5(path, Some(lpath), layer.dataset("block_is_allocated_data"))?;
    let n = h5(path, Some(lpath), d.num_elements())?;
    if n != nblocks {
        return Err(FileError::new(
            path,
            Some(lpath),
            format!("block_is_allocated_data has {n} entries for {nblocks} blocks"),
        ));
    }
    crate::field::check_alloc(n, 1).map_err(|e| FileError::new(path, Some(lpath), e.0))?;
    let mut v = vec![0i8; n as usize];
    h5(path, Some(lpath), d.read_into(&mut v))?;
    Ok(v.into_iter().map(|b| b != 0).collect())
}

fn active_voxels(alloc: &[bool], res: [u64; 3], size: [u64; 3], order: u32) -> u64 {
    let bs = 1u64 << order;
    let mut n = 0;
    for (idx, _) in alloc.iter().enumerate().filter(|(_, a)| **a) {
        let idx = idx as u64;
        let b = [idx % res[0], (idx / res[0]) % res[1], idx / (res[0] * res[1])];
        let ext = |a: usize| (size[a] - b[a] * bs).min(bs);
        n += ext(0) * ext(1) * ext(2);
    }
    n
}

/// Reads a whole dataset of `n` elements of precision `p` into voxels.
fn read_voxels(
    path: &Path,
    lpath: &str,
    d: &hdf5_reader::Dataset,
    p: Precision,
    n: u64,
) -> Result<Voxels, FileError> {
    let got = h5(path, Some(lpath), d.num_elements())?;
    if got != n {
        return Err(FileError::new(
            path,
            Some(lpath),
            format!("dataset '{}' holds {got} values, expected {n}", d.name()),
        ));
    }
    let dp = dataset_precision(path, lpath, d)?;
    if dp != p {
        return Err(FileError::new(
            path,
            Some(lpath),
            format!("dataset '{}' is {} but the layer says {}", d.name(), dp.name(), p.name()),
        ));
    }
    crate::field::check_alloc(n, p.bytes()).map_err(|e| FileError::new(path, Some(lpath), e.0))?;
    let n = n as usize;
    Ok(match p {
        Precision::F16 => {
            let mut bits = vec![0i16; n];
            h5(path, Some(lpath), d.read_into(&mut bits))?;
            Voxels::F16(bits.into_iter().map(|b| f16::from_bits(b as u16)).collect())
        }
        Precision::F32 => {
            let mut v = vec![0f32; n];
            h5(path, Some(lpath), d.read_into(&mut v))?;
            Voxels::F32(v)
        }
        Precision::F64 => {
            let mut v = vec![0f64; n];
            h5(path, Some(lpath), d.read_into(&mut v))?;
            Voxels::F64(v)
        }
    })
}

impl F3dReader {
    fn load_inner(&self, index: usize) -> Result<Field, FileError> {
        let desc = self
            .fields
            .get(index)
            .ok_or_else(|| FileError::new(&self.path, None, format!("no field {index}")))?;
        let info = &self.layers[index];
        let path = self.path.as_path();
        let lp = info.path.as_str();
        let fe = |e: crate::field::FieldError| FileError::new(path, Some(lp), e.0);
        let layer = h5(path, Some(lp), self.file.group(&format!("/{lp}")))?;
        let p = desc.precision;
        let data = match desc.kind {
            FieldKind::Dense => {
                let d = h5(path, Some(lp), layer.dataset("data"))?;
                let n = DenseField::component_count(desc.data_window, desc.components).map_err(fe)?;
                let v = read_voxels(path, lp, &d, p, n)?;
                FieldData::Dense(
                    DenseField::from_voxels(desc.extents, desc.data_window, desc.components, v)
                        .map_err(fe)?,
                )
            }
            FieldKind::Mac => {
                let mut comps = Vec::with_capacity(3);
                for (c, name) in ["u_data", "v_data", "w_data"].iter().enumerate() {
                    let d = h5(path, Some(lp), layer.dataset(name))?;
                    let n = MacField::face_count(desc.data_window, c).map_err(fe)?;
                    comps.push(read_voxels(path, lp, &d, p, n)?);
                }
                let w = comps.pop();
                let v = comps.pop();
                let u = comps.pop();
                match (u, v, w) {
                    (Some(u), Some(v), Some(w)) => FieldData::Mac(
                        MacField::from_components(desc.extents, desc.data_window, [u, v, w]).map_err(fe)?,
                    ),
                    _ => return Err(FileError::new(path, Some(lp), "missing MAC components")),
                }
            }
            FieldKind::Sparse => FieldData::Sparse(self.load_sparse(desc, info, &layer)?),
        };
        Ok(Field::new(desc.name.clone(), desc.attribute.clone(), desc.mapping.clone(), data)
            .with_metadata(desc.metadata.clone()))
    }

    fn load_sparse(
        &self,
        desc: &FieldDesc,
        info: &LayerInfo,
        layer: &hdf5_reader::group::Group,
    ) -> Result<SparseField, FileError> {
        let path = self.path.as_path();
        let lp = info.path.as_str();
        let fe = |e: crate::field::FieldError| FileError::new(path, Some(lp), e.0);
        let mut sf = SparseField::new(
            desc.extents,
            desc.data_window,
            desc.components,
            desc.precision,
            info.block_order,
        )
        .map_err(fe)?;
        let nblocks = sf.block_count() as u64;
        let c = desc.components as u64;
        let alloc = read_allocation(path, lp, layer, nblocks)?;
        let count = alloc.iter().filter(|a| **a).count() as u64;
        if count != info.occupied {
            return Err(FileError::new(
                path,
                Some(lp),
                format!("{count} blocks are marked allocated but num_occupied_blocks is {}", info.occupied),
            ));
        }
        let ed = h5(path, Some(lp), layer.dataset("block_empty_value_data"))?;
        let empty = read_voxels(path, lp, &ed, desc.precision, nblocks * c)?;
        let per_block = sf.block_voxels() as u64 * c;
        let payload = if count > 0 {
            let dd = h5(path, Some(lp), layer.dataset("data"))?;
            let shape = dd.shape();
            if shape.len() == 2 && (shape[0] != count || shape[1] != per_block) {
                return Err(FileError::new(
                    path,
                    Some(lp),
                    format!("sparse data has shape {shape:?}, expected [{count}, {per_block}]"),
                ));
            }
            let n = count
                .checked_mul(per_block)
                .ok_or_else(|| FileError::new(path, Some(lp), "sparse data size overflows"))?;
            Some(read_voxels(path, lp, &dd, desc.precision, n)?)
        } else {
            None
        };
        fn fill<T: Scalar>(
            sf: &mut SparseField,
            alloc: &[bool],
            empty: &[T],
            payload: Option<&[T]>,
            c: usize,
            per_block: usize,
        ) -> Result<(), crate::field::FieldError> {
            let mut next = 0usize;
            for (b, &a) in alloc.iter().enumerate() {
                sf.set_empty_index(b, &empty[b * c..b * c + c])?;
                if a && let Some(p) = payload {
                    sf.set_block_index(b, &p[next * per_block..(next + 1) * per_block])?;
                    next += 1;
                }
            }
            Ok(())
        }
        let (c, pb) = (desc.components, per_block as usize);
        match (&empty, payload.as_ref()) {
            (Voxels::F16(e), p) => fill(&mut sf, &alloc, e, p.and_then(as_f16), c, pb),
            (Voxels::F32(e), p) => fill(&mut sf, &alloc, e, p.and_then(as_f32), c, pb),
            (Voxels::F64(e), p) => fill(&mut sf, &alloc, e, p.and_then(as_f64), c, pb),
        }
        .map_err(fe)?;
        Ok(sf)
    }
}

fn as_f16(v: &Voxels) -> Option<&[f16]> {
    match v {
        Voxels::F16(x) => Some(x),
        _ => None,
    }
}
fn as_f32(v: &Voxels) -> Option<&[f32]> {
    match v {
        Voxels::F32(x) => Some(x),
        _ => None,
    }
}
fn as_f64(v: &Voxels) -> Option<&[f64]> {
    match v {
        Voxels::F64(x) => Some(x),
        _ => None,
    }
}

impl FormatReader for F3dReader {
    fn fields(&self) -> &[FieldDesc] {
        &self.fields
    }

    fn load(&self, index: usize) -> Result<Field, FileError> {
        guarded(&self.path, || self.load_inner(index))
    }

    fn bytes_read(&self) -> Option<u64> {
        Some(self.read.load(Ordering::Relaxed))
    }
}

// ---------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------

use hdf5_writer::{AttributeBuilder, DatasetBuilder, Hdf5Builder, WriteOptions};

fn werr(path: &Path, field: Option<&str>, e: impl std::fmt::Display) -> FileError {
    FileError::new(path, field, format!("HDF5 write: {e}"))
}

/// Encodes `fields` as a Field3D file in memory. Fields sharing a name and
/// an equal mapping share a partition; a repeated attribute name or a
/// different mapping opens a new partition (`name.1`, ...), as Field3D does.
pub fn encode(fields: &[&Field]) -> Result<Vec<u8>, FileError> {
    encode_for(Path::new("<memory>"), fields)
}

/// Writes `fields` to `path` as a Field3D file.
pub fn write(path: impl AsRef<Path>, fields: &[&Field]) -> Result<(), FileError> {
    let path = path.as_ref();
    let bytes = encode_for(path, fields)?;
    std::fs::write(path, bytes).map_err(|e| FileError::new(path, None, format!("cannot write: {e}")))
}

fn encode_for(path: &Path, fields: &[&Field]) -> Result<Vec<u8>, FileError> {
    if fields.is_empty() {
        return Err(FileError::new(path, None, "nothing to write"));
    }
    let mut b = Hdf5Builder::new().attribute(
        AttributeBuilder::vector("version_number", &[1i32, 7, 3]).map_err(|e| werr(path, None, e))?,
    );
    // (partition group, field name, mapping, layer names)
    let mut parts: Vec<(String, String, Mapping, Vec<String>)> = Vec::new();
    for f in fields {
        if f.name.is_empty() || f.attribute.is_empty() || f.name.contains('/') || f.attribute.contains('/') {
            return Err(FileError::new(
                path,
                Some(&format!("{}:{}", f.name, f.attribute)),
                "field and attribute names must be non-empty and contain no '/'",
            ));
        }
        let slot = parts
            .iter()
            .position(|(_, n, m, layers)| *n == f.name && *m == f.mapping && !layers.contains(&f.attribute));
        let idx = match slot {
            Some(i) => i,
            None => {
                let count = parts.iter().filter(|p| p.1 == f.name).count();
                let group = format!("{}.{count}", f.name);
                b = b.group_attribute(&group, AttributeBuilder::fixed_string("is_field3d_partition", "1"));
                b = write_mapping(path, b, &format!("{group}/mapping"), &f.mapping)?;
                parts.push((group, f.name.clone(), f.mapping.clone(), Vec::new()));
                parts.len() - 1
            }
        };
        parts[idx].3.push(f.attribute.clone());
        let lp = format!("{}/{}", parts[idx].0, f.attribute);
        b = write_layer(path, b, &lp, f)?;
    }
    let plan = b.into_plan().map_err(|e| werr(path, None, e))?;
    plan.encode(WriteOptions::default()).map_err(|e| werr(path, None, e))
}

fn write_mapping(path: &Path, mut b: Hdf5Builder, g: &str, m: &Mapping) -> Result<Hdf5Builder, FileError> {
    let e = |x| werr(path, Some(g), x);
    b = b.group_attribute(g, AttributeBuilder::fixed_string("mapping_type", m.class_name()));
    match m {
        Mapping::Null => {
            b = b.group_attribute(
                g,
                AttributeBuilder::fixed_string("NullFieldMapping data", "NullFieldMapping has no data"),
            );
        }
        Mapping::Matrix(mm) => {
            let s = mm.samples();
            b = b.group_attribute(
                g,
                AttributeBuilder::vector("MatrixFieldMapping data", &to_imath(&s[0].1)).map_err(e)?,
            );
            b = b
                .group_attribute(g, AttributeBuilder::scalar("num_time_samples", s.len() as i32).map_err(e)?);
            for (i, (t, mat)) in s.iter().enumerate() {
                b = b.group_attribute(g, AttributeBuilder::scalar(format!("time_{i}"), *t).map_err(e)?);
                b = b.group_attribute(
                    g,
                    AttributeBuilder::vector(format!("matrix_{i}"), &to_imath(mat)).map_err(e)?,
                );
            }
        }
        Mapping::Frustum(fm) => {
            let s = fm.samples();
            b = b.group_attribute(
                g,
                AttributeBuilder::fixed_string("z_distribution", fm.z_distribution().name()),
            );
            b = b
                .group_attribute(g, AttributeBuilder::scalar("num_time_samples", s.len() as i32).map_err(e)?);
            for (i, (t, ss, cs)) in s.iter().enumerate() {
                b = b.group_attribute(g, AttributeBuilder::scalar(format!("time_{i}"), *t).map_err(e)?);
                b = b.group_attribute(
                    g,
                    AttributeBuilder::vector(format!("screen_to_world_{i}"), &to_imath(ss)).map_err(e)?,
                );
                b = b.group_attribute(
                    g,
                    AttributeBuilder::vector(format!("camera_to_world_{i}"), &to_imath(cs)).map_err(e)?,
                );
            }
        }
    }
    Ok(b)
}

fn box_attr(name: &str, bx: &Box3i) -> hdf5_writer::Result<AttributeBuilder> {
    AttributeBuilder::vector(name, &[bx.min[0], bx.min[1], bx.min[2], bx.max[0], bx.max[1], bx.max[2]])
}

/// A dataset of `values` (half as int16 bit patterns).
fn voxel_dataset(name: &str, shape: Vec<u64>, v: &Voxels) -> hdf5_writer::Result<DatasetBuilder> {
    match v {
        Voxels::F16(x) => {
            let bits: Vec<i16> = x.iter().map(|h| h.to_bits() as i16).collect();
            DatasetBuilder::typed_data(name, shape, &bits)
        }
        Voxels::F32(x) => DatasetBuilder::typed_data(name, shape, x),
        Voxels::F64(x) => DatasetBuilder::typed_data(name, shape, x),
    }
}

fn write_layer(path: &Path, mut b: Hdf5Builder, lp: &str, f: &Field) -> Result<Hdf5Builder, FileError> {
    let e = |x| werr(path, Some(lp), x);
    let attr = |b: Hdf5Builder, a: hdf5_writer::Result<AttributeBuilder>| -> Result<Hdf5Builder, FileError> {
        Ok(b.group_attribute(lp, a.map_err(e)?))
    };
    b = b.group_attribute(lp, AttributeBuilder::fixed_string("class_type", "field3d_layer"));
    b = b.group_attribute(lp, AttributeBuilder::fixed_string("class_name", f.kind().class_name()));
    b = attr(b, AttributeBuilder::vector("version", &[1i32]))?;
    b = attr(b, box_attr("extents", &f.extents()))?;
    b = attr(b, box_attr("data_window", &f.data_window()))?;
    b = attr(b, AttributeBuilder::vector("components", &[f.components() as i32]))?;
    match f.data() {
        FieldData::Dense(d) => {
            let n = d.voxels().len() as u64;
            b = b.dataset(voxel_dataset(&format!("{lp}/data"), vec![n], d.voxels()).map_err(e)?);
        }
        FieldData::Mac(m) => {
            b = attr(b, AttributeBuilder::vector("bits_per_component", &[m.precision().bits() as i32]))?;
            for (c, name) in ["u_data", "v_data", "w_data"].iter().enumerate() {
                let v = m.component(c);
                b = b.dataset(voxel_dataset(&format!("{lp}/{name}"), vec![v.len() as u64], v).map_err(e)?);
            }
        }
        FieldData::Sparse(s) => {
            let res = s.block_res();
            b = attr(b, AttributeBuilder::vector("bits_per_component", &[s.precision().bits() as i32]))?;
            b = attr(b, AttributeBuilder::vector("block_order", &[s.order() as i32]))?;
            b = attr(
                b,
                AttributeBuilder::vector("block_res", &[res[0] as i32, res[1] as i32, res[2] as i32]),
            )?;
            b = attr(b, AttributeBuilder::vector("num_blocks", &[s.block_count() as i32]))?;
            b = attr(b, AttributeBuilder::vector("num_occupied_blocks", &[s.allocated_blocks() as i32]))?;
            let alloc: Vec<i8> = (0..s.block_count()).map(|i| i8::from(s.is_allocated(i))).collect();
            b = b.dataset(
                DatasetBuilder::typed_data(
                    format!("{lp}/block_is_allocated_data"),
                    vec![alloc.len() as u64],
                    &alloc,
                )
                .map_err(e)?,
            );
            let (empty, payload) = sparse_payload(s);
            b = b.dataset(
                voxel_dataset(&format!("{lp}/block_empty_value_data"), vec![empty.len() as u64], &empty)
                    .map_err(e)?,
            );
            let occupied = s.allocated_blocks() as u64;
            if occupied > 0 {
                let per_block = (s.block_voxels() * s.components()) as u64;
                b = b.dataset(
                    voxel_dataset(&format!("{lp}/data"), vec![occupied, per_block], &payload).map_err(e)?,
                );
            }
        }
    }
    let mlp = format!("{lp}/metadata");
    for (k, v) in &f.metadata {
        let a = match v {
            MetaValue::Int(i) => AttributeBuilder::vector(k.as_str(), &[*i]),
            MetaValue::Float(x) => AttributeBuilder::vector(k.as_str(), &[*x]),
            MetaValue::Str(s) => Ok(AttributeBuilder::fixed_string(k.as_str(), s)),
            MetaValue::VecInt(v) => AttributeBuilder::vector(k.as_str(), v),
            MetaValue::VecFloat(v) => AttributeBuilder::vector(k.as_str(), v),
        };
        b = b.group_attribute(&mlp, a.map_err(e)?);
    }
    Ok(b)
}

/// (empty values, concatenated allocated blocks) of a sparse field.
fn sparse_payload(s: &SparseField) -> (Voxels, Voxels) {
    fn go<T: Scalar>(blocks: &crate::field::sparse::SparseBlocks<T>, n: usize) -> (Vec<T>, Vec<T>) {
        let mut payload = Vec::new();
        for i in 0..n {
            if let Some(b) = blocks.block(i) {
                payload.extend_from_slice(b);
            }
        }
        (blocks.empty_values().to_vec(), payload)
    }
    let n = s.block_count();
    match s.store() {
        SparseStore::F16(x) => {
            let (e, p) = go(x, n);
            (Voxels::F16(e), Voxels::F16(p))
        }
        SparseStore::F32(x) => {
            let (e, p) = go(x, n);
            (Voxels::F32(e), Voxels::F32(p))
        }
        SparseStore::F64(x) => {
            let (e, p) = go(x, n);
            (Voxels::F64(e), Voxels::F64(p))
        }
    }
}
