//! Import of a decoded VDB grid into the field model's [`SparseField`], and
//! the [`FormatReader`] that `io::open("x.vdb")` uses.
//!
//! Conventions (why the numbers below are what they are):
//! - Field voxel indices are VDB index coordinates, unchanged. VDB puts voxel
//!   `i`'s centre at index coordinate `i`; the field model at voxel-space
//!   `i + 0.5`. So the field's voxel space is VDB index space shifted by
//!   +0.5, and `local -> world` is `A * T(extents.min - 0.5) * S(res)` with
//!   `A` the VDB index-to-world matrix.
//! - Sparse blocks are 8^3 (order 3), the size of a VDB leaf, and the data
//!   window is aligned to 8, so a leaf is exactly one block and copies
//!   bit-exactly (half grids are stored as f16, float as f32, double as f64).
//! - The data window is the grid's active bounds (OpenVDB's `file_bbox_min/max`
//!   metadata, equal to the active voxel and tile bounds of the tree) aligned
//!   out to leaves and padded by one block of background on every side, so
//!   that the field model's clamp-to-edge lookups outside the window return
//!   the background, as VDB does. Values outside the window (inactive leaves
//!   or tiles beyond the active bounds) are not imported.
//! - Unallocated blocks hold the background; VDB tiles become unallocated
//!   blocks whose empty value is the tile value.
//! - `NonlinearFrustumMap` becomes a Field3D-style frustum mapping with the
//!   *uniform* z distribution (VDB frustum depth is linear in index z), camera
//!   at the frustum's apex; taper 1 (no apex) becomes a matrix mapping.
//!   Tapers above 1 (far face smaller than the near face) are rejected.

use std::path::Path;

use glam::{DMat4, DVec3, DVec4};

use super::{Grid, GridInfo, GridTree, Map, MetaValue, Transform, Tree, VdbFile, VdbValue};
use crate::field::mapping::from_imath;
use crate::field::{
    Box3i, Field, FieldData, FieldKind, FrustumMapping, Mapping, MatrixMapping, MetaValue as FieldMeta,
    Metadata, Precision, SparseField, ZDistribution,
};
use crate::io::{FieldDesc, FileError, FormatReader};

/// Sparse block order of imported grids: 8^3 blocks, one per VDB leaf.
pub const BLOCK_ORDER: u32 = 3;
const LEAF: i32 = 8;

/// Opens a `.vdb` file for [`crate::io::VolumeFile`]: the directory lists
/// every float, double, vec3s and vec3d grid (other grid types are left out).
pub fn open(path: &Path) -> Result<Box<dyn FormatReader>, FileError> {
    Ok(Box::new(VdbReader::open(path)?))
}

fn file_error(e: super::VdbError) -> FileError {
    let mut msg = String::new();
    if let Some(o) = e.offset {
        msg.push_str(&format!("at byte {o}: "));
    }
    msg.push_str(&e.message);
    FileError { path: e.path, field: e.grid, message: msg }
}

/// A `.vdb` file behind the volume-file interface.
pub struct VdbReader {
    file: VdbFile,
    /// Index into `file.grids` of each listed field.
    grids: Vec<usize>,
    fields: Vec<FieldDesc>,
}

impl VdbReader {
    pub fn open(path: &Path) -> Result<VdbReader, FileError> {
        Self::from_file(VdbFile::open(path).map_err(file_error)?)
    }

    pub fn from_file(file: VdbFile) -> Result<VdbReader, FileError> {
        let mut grids = Vec::new();
        let mut fields = Vec::new();
        for (i, info) in file.grids.iter().enumerate() {
            let Some(vt) = info.value_type else { continue };
            let bounds = match info.stored_index_bounds() {
                Some(b) => Some(b),
                // Files from other writers may lack the bounds metadata: then
                // the directory has to read the grid to know its window.
                None => file.load(&info.unique_name).map_err(file_error)?.tree.active_bounds(),
            };
            let window = data_window(bounds);
            let mapping = mapping(&info.transform, window)
                .map_err(|m| FileError::new(file.path(), Some(&info.unique_name), m))?;
            fields.push(FieldDesc {
                name: info.unique_name.clone(),
                attribute: info.unique_name.clone(),
                kind: FieldKind::Sparse,
                components: vt.components(),
                precision: precision(info),
                extents: window,
                data_window: window,
                mapping,
                active_voxels: info.stored_active_voxel_count().unwrap_or(0),
                block_order: Some(BLOCK_ORDER),
                metadata: metadata(info),
            });
            grids.push(i);
        }
        Ok(VdbReader { file, grids, fields })
    }
}

impl FormatReader for VdbReader {
    fn fields(&self) -> &[FieldDesc] {
        &self.fields
    }

    fn load(&self, index: usize) -> Result<Field, FileError> {
        let (Some(&gi), Some(desc)) = (self.grids.get(index), self.fields.get(index)) else {
            return Err(FileError::new(self.file.path(), None, format!("field index {index} out of range")));
        };
        let grid = self.file.load(&self.file.grids[gi].unique_name).map_err(file_error)?;
        let err = |m: String| FileError::new(self.file.path(), Some(&desc.name), m);
        let data = import_tree(&grid, desc.data_window).map_err(err)?;
        Ok(Field::new(
            desc.name.clone(),
            desc.attribute.clone(),
            desc.mapping.clone(),
            FieldData::Sparse(data),
        )
        .with_metadata(desc.metadata.clone()))
    }

    fn bytes_read(&self) -> Option<u64> {
        Some(self.file.bytes_read())
    }
}

fn precision(info: &GridInfo) -> Precision {
    match info.value_type {
        _ if info.saved_as_half => Precision::F16,
        Some(super::ValueType::Double | super::ValueType::Vec3d) => Precision::F64,
        _ => Precision::F32,
    }
}

fn metadata(info: &GridInfo) -> Metadata {
    let mut m = Metadata::new();
    for (k, v) in &info.metadata.0 {
        let fv = match v {
            MetaValue::String(s) => FieldMeta::Str(s.clone()),
            MetaValue::Bool(b) => FieldMeta::Int(i32::from(*b)),
            MetaValue::Int32(i) => FieldMeta::Int(*i),
            MetaValue::Int64(i) => match i32::try_from(*i) {
                Ok(i) => FieldMeta::Int(i),
                Err(_) => FieldMeta::Str(i.to_string()),
            },
            MetaValue::Float(f) => FieldMeta::Float(*f),
            MetaValue::Double(f) => FieldMeta::Float(*f as f32),
            MetaValue::Vec3i(v) => FieldMeta::VecInt(*v),
            MetaValue::Vec3s(v) => FieldMeta::VecFloat(*v),
            MetaValue::Vec3d(v) => FieldMeta::VecFloat(v.map(|x| x as f32)),
            MetaValue::Other { .. } => continue,
        };
        m.insert(k.clone(), fv);
    }
    m
}

/// The field's data window for active index bounds (see the module docs).
pub fn data_window(bounds: Option<([i32; 3], [i32; 3])>) -> Box3i {
    match bounds {
        Some((lo, hi)) if (0..3).all(|a| lo[a] <= hi[a]) => Box3i::new(
            lo.map(|v| (v & !(LEAF - 1)).saturating_sub(LEAF)),
            hi.map(|v| (v | (LEAF - 1)).saturating_add(LEAF)),
        ),
        // No active voxels: one block of background.
        _ => Box3i::new([0; 3], [LEAF - 1; 3]),
    }
}

/// The field mapping equivalent to a VDB transform for a field with `extents`.
pub fn mapping(t: &Transform, extents: Box3i) -> Result<Mapping, String> {
    let size = extents.size().map_err(|e| e.0)?.map(|s| s as f64);
    let min = DVec3::from(extents.min.map(f64::from)) - DVec3::splat(0.5);
    // local -> VDB index space.
    let local_to_index = DMat4::from_translation(min) * DMat4::from_scale(DVec3::from(size));
    let glam_of = |m: &super::Mat4| {
        let mut a = [0.0; 16];
        for r in 0..4 {
            for c in 0..4 {
                a[r * 4 + c] = m[r][c];
            }
        }
        from_imath(&a)
    };
    match &t.map {
        Map::Linear(m) => {
            let l2w = glam_of(m) * local_to_index;
            Ok(Mapping::Matrix(MatrixMapping::fixed(l2w).map_err(|e| e.0)?))
        }
        Map::Frustum { bbox_min, bbox_max, taper, depth, second } => {
            let a2 = glam_of(second);
            // OpenVDB scales y by the x extent too (square pixels); the y
            // extent only sets where the box ends.
            let (lx, lz) = (bbox_max[0] - bbox_min[0], bbox_max[2] - bbox_min[2]);
            let xo = 0.5 * (bbox_max[0] + bbox_min[0]);
            let yo = 0.5 * (bbox_max[1] + bbox_min[1]);
            let gamma = (1.0 / taper - 1.0) / depth;
            if gamma == 0.0 {
                // No taper: index -> ((x - xo) / lx, (y - yo) / lx, (z - zmin) depth / lz), affine.
                let f = DMat4::from_scale(DVec3::new(1.0 / lx, 1.0 / lx, depth / lz))
                    * DMat4::from_translation(DVec3::new(-xo, -yo, -bbox_min[2]));
                let l2w = a2 * f * local_to_index;
                return Ok(Mapping::Matrix(MatrixMapping::fixed(l2w).map_err(|e| e.0)?));
            }
            if gamma < 0.0 {
                return Err(format!(
                    "frustum taper {taper} > 1 (far face smaller than near) is not supported"
                ));
            }
            // Frustum space F (before the second map): X = (x - xo) s, Y = (y - yo) s,
            // Z = (z - zmin) depth / lz with s = (gamma Z + 1) / lx. Camera at the
            // apex Z = -1/gamma looking down -Z: C = (X, Y, -(Z + 1/gamma)), so the
            // camera depth is d = gamma Z + 1 over gamma = -C.z.
            let cam_to_f = DMat4::from_cols(
                DVec4::new(1.0, 0.0, 0.0, 0.0),
                DVec4::new(0.0, 1.0, 0.0, 0.0),
                DVec4::new(0.0, 0.0, -1.0, 0.0),
                DVec4::new(0.0, 0.0, -1.0 / gamma, 1.0),
            );
            let cs2ws = a2 * cam_to_f;
            // Index x = xo + X lx / (gamma d); local x = (x - min.x) / res.x with
            // min the extents' corner in index space; screen = 2 local - 1.
            let ax = 2.0 * (xo - min.x) / size[0] - 1.0;
            let ay = 2.0 * (yo - min.y) / size[1] - 1.0;
            let bx = 2.0 * lx / (size[0] * gamma);
            let by = 2.0 * lx / (size[1] * gamma);
            // Depth of the extents' near and far faces.
            let depth_at = |z: f64| (z - bbox_min[2]) * depth / lz + 1.0 / gamma;
            let (near, far) = (depth_at(min.z), depth_at(min.z + size[2]));
            if near <= 0.0 {
                return Err(format!("frustum extents reach behind the frustum apex (near depth {near})"));
            }
            let k = 1.0 / near - 1.0 / far;
            // Homogeneous camera -> screen (w = d = -C.z); screen z is 0 at
            // depth near and 1 at depth far.
            let cam_to_ss = DMat4::from_cols(
                DVec4::new(bx, 0.0, 0.0, 0.0),
                DVec4::new(0.0, by, 0.0, 0.0),
                DVec4::new(-ax, -ay, -1.0 / (near * k), -1.0),
                DVec4::new(0.0, 0.0, -1.0 / k, 0.0),
            );
            let ss2ws = cs2ws * cam_to_ss.inverse();
            let f =
                FrustumMapping::new(vec![(0.0, ss2ws, cs2ws)], ZDistribution::Uniform).map_err(|e| e.0)?;
            Ok(Mapping::Frustum(f))
        }
    }
}

/// Copies a grid's tree into a sparse field over `window`.
pub fn import_tree(grid: &Grid, window: Box3i) -> Result<SparseField, String> {
    let p = precision(&grid.info);
    match &grid.tree {
        GridTree::Float(t) => import(t, window, p),
        GridTree::Double(t) => import(t, window, p),
        GridTree::Vec3s(t) => import(t, window, p),
        GridTree::Vec3d(t) => import(t, window, p),
    }
}

fn import<T: VdbValue>(tree: &Tree<T>, window: Box3i, p: Precision) -> Result<SparseField, String> {
    let nc = T::COMPONENTS;
    let mut f = SparseField::new(window, window, nc, p, BLOCK_ORDER).map_err(|e| e.0)?;
    let res = f.block_res();
    let bg: Vec<f64> = (0..nc).map(|c| tree.background.component(c)).collect();
    for idx in 0..f.block_count() {
        f.set_empty_index(idx, &bg).map_err(|e| e.0)?;
    }
    // Block coordinate of an aligned origin, if inside the window.
    let block_of = |o: [i32; 3]| -> Option<[u32; 3]> {
        let b = [0, 1, 2].map(|a| (i64::from(o[a]) - i64::from(window.min[a])) >> BLOCK_ORDER);
        (0..3).all(|a| b[a] >= 0 && b[a] < i64::from(res[a])).then(|| b.map(|v| v as u32))
    };
    let mut tiles = Vec::new();
    tree.for_each_tile(&mut |o, log2, v, _| {
        if (0..nc).any(|c| v.component(c).to_bits() != bg[c].to_bits()) {
            tiles.push((o, log2, v));
        }
    });
    for (o, log2, v) in tiles {
        let val: Vec<f64> = (0..nc).map(|c| v.component(c)).collect();
        // Clip the tile's blocks to the window.
        let n = 1i64 << (log2 - BLOCK_ORDER);
        let start = [0, 1, 2].map(|a| (i64::from(o[a]) - i64::from(window.min[a])) >> BLOCK_ORDER);
        let lo = [0, 1, 2].map(|a| start[a].max(0));
        let hi = [0, 1, 2].map(|a| (start[a] + n).min(i64::from(res[a])));
        for bk in lo[2]..hi[2] {
            for bj in lo[1]..hi[1] {
                for bi in lo[0]..hi[0] {
                    f.set_empty_value([bi as u32, bj as u32, bk as u32], &val).map_err(|e| e.0)?;
                }
            }
        }
    }
    let mut leaves = Vec::new();
    tree.for_each_leaf(&mut |l| leaves.push(l));
    let mut block = vec![0.0f64; 512 * nc];
    for l in leaves {
        let Some(b) = block_of(l.origin) else { continue };
        // VDB leaf slots are x-major (z fastest); field blocks are x fastest.
        for x in 0..8 {
            for y in 0..8 {
                for z in 0..8 {
                    let v = l.values[(x << 6) | (y << 3) | z];
                    let d = (z << 6) | (y << 3) | x;
                    for c in 0..nc {
                        block[d * nc + c] = v.component(c);
                    }
                }
            }
        }
        f.set_block(b, &block).map_err(|e| e.0)?;
    }
    Ok(f)
}
