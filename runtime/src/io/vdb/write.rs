//! OpenVDB `.vdb` writer: file format 224 (what OpenVDB 10 writes), read
//! back by this module's own reader and by OpenVDB.
//!
//! Written from OpenVDB's sources (`io/Archive.cc` `writeHeader` /
//! `writeGrid`, `io/Compression.h` `writeCompressedValues`, `tree/*Node.h`
//! `writeTopology` / `writeBuffers`, `math/Maps.h`); no OpenVDB code is used.
//!
//! # What is written
//!
//! ```text
//! header   i64 magic, u32 file version 224, u32 library 10, u32 0,
//!          u8 has-grid-offsets 1, 36-byte UUID text, file metadata (empty),
//!          i32 grid count
//! per grid descriptor (unique name, grid type, "" instance parent),
//!          i64 grid / block / end positions, then at the grid position:
//!          u32 compression flags, grid metadata, transform, topology; at
//!          the block position: the leaf buffers
//! ```
//!
//! - **One grid per field.** The grid name is the field's attribute, or its
//!   name when the attribute is empty (a Field3D field `fire:density`
//!   becomes grid `density`). The reader names both the field and its
//!   attribute after the grid, so a round trip keeps the attribute; the
//!   field name, when it differs, is kept in the grid metadata item
//!   `nimbus_field_name` (which the reader hands back as field metadata).
//!   Repeated grid names get OpenVDB's unique suffix (`\x1e1`, `\x1e2`, ...).
//! - **Grid types**: scalar f16 / f32 -> `Tree_float_5_4_3`, f64 ->
//!   `Tree_double_5_4_3`; vectors -> `Tree_vec3s_5_4_3` / `Tree_vec3d_5_4_3`;
//!   with the `_HalfFloat` suffix when saved as half ([`WriteOptions::half`];
//!   by default exactly the f16 fields). Values are written at the grid's
//!   precision, so every f16, f32 and f64 value reads back bit for bit.
//! - **Metadata**, sorted by name as OpenVDB's `MetaMap`: the field's own
//!   metadata, then (overriding it) `class` ("fog volume" for scalars,
//!   "unknown" for vectors, unless the field's metadata has a `class`),
//!   `vector_type` for vectors ("invariant", OpenVDB's default, unless the
//!   field's metadata has one), `file_compression`, `is_saved_as_half_float`,
//!   `name`, and the statistics OpenVDB adds on write: `file_bbox_min` /
//!   `file_bbox_max` (inclusive active index bounds; the inverted box
//!   `i32::MAX..i32::MIN` for an empty grid, as OpenVDB), `file_voxel_count`
//!   and `file_mem_bytes` (an estimate of OpenVDB's in-core size).
//! - **Transform**: the exact inverse of the reader's `import::mapping` (see
//!   [`index_to_world`]): VDB index coordinate `i` is the field's voxel
//!   centre `i + 0.5`. `ScaleMap` / `UniformScaleMap` /
//!   `ScaleTranslateMap` / `UniformScaleTranslateMap` when the 3x3 part is
//!   exactly diagonal (as OpenVDB's `simplify`), `AffineMap` otherwise.
//!   Frustum and time-sampled (moving) mappings are refused.
//! - **Tree** (see `write/tree.rs`): background = the sparse field's empty
//!   value when all its blocks share one, else 0; only 8^3 leaves holding a
//!   voxel that differs from the background are written, no tiles.
//! - **Compression**: zip (zlib level 6, deterministic) or none, with
//!   OpenVDB's active-mask compression by default.
//! - **UUID**: derived from a hash of every other byte of the file, so the
//!   same fields give the same bytes on every run.
//!
//! # What reads back
//!
//! Field voxel indices are VDB index coordinates, so every voxel of the data
//! window reads back with the same bits, and world positions map to the
//! same voxel-space points (up to rounding of the composed matrices). VDB
//! has no clamp-to-edge: outside the written voxels a grid holds its
//! background, while the field clamps lookups to its data window's edge. So
//! `sample_world` agrees everywhere when the data window's border voxels
//! hold the background (the usual sparse simulation field), and inside the
//! box of the border voxels' centres otherwise.

mod tree;

use std::collections::BTreeMap;
use std::path::Path;

use glam::{DMat4, DVec3};
use half::f16;

use super::compression::{COMPRESS_ACTIVE_MASK, COMPRESS_ZIP};
use super::{MetaValue, NAME_SEP};
use crate::field::mapping::to_imath;
use crate::field::{Field, FieldData, Mapping, MetaValue as FieldMeta, Precision};
use crate::io::FileError;

const MAGIC: i64 = 0x5644_4220;
/// The file format written (OpenVDB 6..12 write 224); its own constant, not
/// the reader's newest accepted version, so reading a newer format one day
/// does not change what is written.
const FILE_VERSION: u32 = 224;
/// The library version written in the header (OpenVDB 10.0 writes format 224).
const LIBRARY_VERSION: (u32, u32) = (10, 0);
const UUID_LEN: usize = 36;
/// Header bytes before the UUID: magic, three versions, grid-offsets flag.
const UUID_AT: usize = 8 + 4 + 4 + 4 + 1;

/// The codec of node values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WriteCodec {
    /// Raw values.
    None,
    /// zlib (`COMPRESS_ZIP`), what OpenVDB writes when built without blosc.
    #[default]
    Zip,
}

/// How [`encode_with`] / [`write_with`] write a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteOptions {
    pub codec: WriteCodec,
    /// OpenVDB's `COMPRESS_ACTIVE_MASK`: store only the active values of a
    /// node (its inactive ones are the background). On by default.
    pub active_mask: bool,
    /// Save values as half floats: `None` for the f16 fields only, `Some(true)`
    /// for every field (f32 and f64 values are rounded), `Some(false)` for
    /// none (f16 values are written exactly as f32).
    pub half: Option<bool>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { codec: WriteCodec::Zip, active_mask: true, half: None }
    }
}

impl WriteOptions {
    fn compression(&self) -> u32 {
        let zip = if self.codec == WriteCodec::Zip { COMPRESS_ZIP } else { 0 };
        let mask = if self.active_mask { COMPRESS_ACTIVE_MASK } else { 0 };
        zip | mask
    }
}

/// Encodes `fields` as an OpenVDB file in memory, with [`WriteOptions::default`].
pub fn encode(fields: &[&Field]) -> Result<Vec<u8>, FileError> {
    encode_with(fields, &WriteOptions::default())
}

/// Encodes `fields` as an OpenVDB file in memory.
pub fn encode_with(fields: &[&Field], options: &WriteOptions) -> Result<Vec<u8>, FileError> {
    encode_for(Path::new("<memory>"), fields, options)
}

/// Writes `fields` to `path` as an OpenVDB file, with [`WriteOptions::default`].
pub fn write(path: impl AsRef<Path>, fields: &[&Field]) -> Result<(), FileError> {
    write_with(path, fields, &WriteOptions::default())
}

/// Writes `fields` to `path` as an OpenVDB file: into a temporary file in the
/// same folder, then renamed, so nothing half-written ever has the final name.
pub fn write_with(
    path: impl AsRef<Path>,
    fields: &[&Field],
    options: &WriteOptions,
) -> Result<(), FileError> {
    let path = path.as_ref();
    let bytes = encode_for(path, fields, options)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    let result = std::fs::write(&tmp, &bytes)
        .map_err(|e| format!("cannot write {}: {e}", tmp.display()))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| format!("cannot rename into place: {e}")));
    if let Err(m) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(FileError::new(path, None, m));
    }
    Ok(())
}

/// The element type of a grid's values in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Elem {
    F16,
    F32,
    F64,
}

impl Elem {
    fn bytes(self) -> usize {
        match self {
            Elem::F16 => 2,
            Elem::F32 => 4,
            Elem::F64 => 8,
        }
    }
}

/// Everything fixed about one grid before its tree is written.
pub(super) struct GridPlan<'a> {
    pub field: &'a Field,
    /// Components per voxel (1 or 3).
    pub nc: usize,
    /// Full-precision element type (background, root tiles).
    pub full: Elem,
    pub half: bool,
    /// The background, one value per component, at the stored precision.
    pub background: Vec<f64>,
    pub compression: u32,
}

impl GridPlan<'_> {
    /// Element type of node values.
    pub fn stored(&self) -> Elem {
        if self.half { Elem::F16 } else { self.full }
    }

    /// `v` rounded to the precision node values are stored at (exact for
    /// values of the field's own precision unless saving f32/f64 as half).
    pub fn round(&self, v: f64) -> f64 {
        match self.stored() {
            Elem::F16 => f16::from_f64(v).to_f64(),
            Elem::F32 => f64::from(v as f32),
            Elem::F64 => v,
        }
    }

    /// Whether `v` (rounded) is bit-equal to the background component `c`.
    pub fn is_background(&self, v: f64, c: usize) -> bool {
        v.to_bits() == self.background[c].to_bits()
    }
}

/// Appends values in a given element type, little-endian.
pub(super) fn put_values(out: &mut Vec<u8>, vals: &[f64], elem: Elem) {
    out.reserve(vals.len() * elem.bytes());
    for &v in vals {
        match elem {
            Elem::F16 => out.extend_from_slice(&f16::from_f64(v).to_bits().to_le_bytes()),
            Elem::F32 => out.extend_from_slice(&(v as f32).to_le_bytes()),
            Elem::F64 => out.extend_from_slice(&v.to_le_bytes()),
        }
    }
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_i64(out: &mut Vec<u8>, v: i64) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// OpenVDB's `writeString`: a u32 byte count and the bytes.
fn put_string(out: &mut Vec<u8>, s: &str) {
    put_u32(out, s.len() as u32);
    out.extend_from_slice(s.as_bytes());
}

fn put_f64s(out: &mut Vec<u8>, v: &[f64]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// `MetaMap::writeMeta`: count, then name, type name, byte count and value.
fn put_meta(out: &mut Vec<u8>, meta: &BTreeMap<String, MetaValue>) {
    put_u32(out, meta.len() as u32);
    for (name, v) in meta {
        let mut b = Vec::new();
        let type_name = match v {
            MetaValue::String(s) => {
                b.extend_from_slice(s.as_bytes());
                "string"
            }
            MetaValue::Bool(x) => {
                b.push(u8::from(*x));
                "bool"
            }
            MetaValue::Int32(x) => {
                b.extend_from_slice(&x.to_le_bytes());
                "int32"
            }
            MetaValue::Int64(x) => {
                b.extend_from_slice(&x.to_le_bytes());
                "int64"
            }
            MetaValue::Float(x) => {
                b.extend_from_slice(&x.to_le_bytes());
                "float"
            }
            MetaValue::Double(x) => {
                b.extend_from_slice(&x.to_le_bytes());
                "double"
            }
            MetaValue::Vec3i(v) => {
                v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
                "vec3i"
            }
            MetaValue::Vec3s(v) => {
                v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
                "vec3s"
            }
            MetaValue::Vec3d(v) => {
                v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
                "vec3d"
            }
            // Never built by this writer (field metadata has no such type).
            MetaValue::Other { .. } => continue,
        };
        put_string(out, name);
        put_string(out, type_name);
        put_u32(out, b.len() as u32);
        out.extend_from_slice(&b);
    }
}

/// The metadata count is written first, so drop what `put_meta` would skip.
fn writable(meta: BTreeMap<String, MetaValue>) -> BTreeMap<String, MetaValue> {
    meta.into_iter().filter(|(_, v)| !matches!(v, MetaValue::Other { .. })).collect()
}

/// OpenVDB's `compressionToString`.
fn compression_name(flags: u32) -> &'static str {
    match (flags & COMPRESS_ZIP != 0, flags & COMPRESS_ACTIVE_MASK != 0) {
        (false, false) => "none",
        (true, false) => "zip",
        (false, true) => "active values",
        (true, true) => "zip + active values",
    }
}

fn label(f: &Field) -> String {
    format!("{}:{}", f.name, f.attribute)
}

fn encode_for(path: &Path, fields: &[&Field], options: &WriteOptions) -> Result<Vec<u8>, FileError> {
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC.to_le_bytes());
    put_u32(&mut out, FILE_VERSION);
    put_u32(&mut out, LIBRARY_VERSION.0);
    put_u32(&mut out, LIBRARY_VERSION.1);
    out.push(1); // has grid offsets
    debug_assert_eq!(out.len(), UUID_AT);
    out.extend_from_slice(&[b'0'; UUID_LEN]); // patched below
    put_meta(&mut out, &BTreeMap::new());
    let count = i32::try_from(fields.len())
        .map_err(|_| FileError::new(path, None, format!("{} grids are too many", fields.len())))?;
    out.extend_from_slice(&count.to_le_bytes());
    let mut used: Vec<String> = Vec::new();
    for f in fields {
        let err = |m: String| FileError::new(path, Some(&label(f)), m);
        let base = if f.attribute.is_empty() { f.name.clone() } else { f.attribute.clone() };
        if base.is_empty() {
            return Err(err("a grid needs a name: the field's name and attribute are both empty".into()));
        }
        if base.contains(NAME_SEP) {
            return Err(err("grid names cannot contain the byte 0x1e (OpenVDB's name separator)".into()));
        }
        // OpenVDB's Archive::write: a repeated name gets "\x1e<n>".
        let mut unique = base.clone();
        let mut n = 1;
        while used.contains(&unique) {
            unique = format!("{base}{NAME_SEP}{n}");
            n += 1;
        }
        used.push(unique.clone());
        write_grid(&mut out, f, &base, &unique, options).map_err(err)?;
    }
    let uuid = uuid_of(&out);
    out[UUID_AT..UUID_AT + UUID_LEN].copy_from_slice(uuid.as_bytes());
    Ok(out)
}

fn plan<'a>(f: &'a Field, options: &WriteOptions) -> Result<GridPlan<'a>, String> {
    let (nc, empty) = match f.data() {
        FieldData::Mac(_) => {
            return Err("MAC fields are not written to .vdb (resample it to a dense or sparse field)".into());
        }
        FieldData::Dense(d) => (d.components(), None),
        FieldData::Sparse(s) => (s.components(), Some(s)),
    };
    let full = if f.precision() == Precision::F64 { Elem::F64 } else { Elem::F32 };
    let half = options.half.unwrap_or(f.precision() == Precision::F16);
    let mut p =
        GridPlan { field: f, nc, full, half, background: vec![0.0; nc], compression: options.compression() };
    // A sparse field whose blocks all share one empty value keeps it as the
    // background, so its empty blocks need no leaves.
    if let Some(s) = empty
        && let Some(bg) = tree::common_empty_value(s, &p)
    {
        p.background = bg;
    }
    Ok(p)
}

fn grid_type(p: &GridPlan) -> String {
    let base = match (p.nc, p.full) {
        (1, Elem::F64) => "Tree_double_5_4_3",
        (1, _) => "Tree_float_5_4_3",
        (_, Elem::F64) => "Tree_vec3d_5_4_3",
        (_, _) => "Tree_vec3s_5_4_3",
    };
    if p.half { format!("{base}{}", super::HALF_SUFFIX) } else { base.to_owned() }
}

fn write_grid(
    out: &mut Vec<u8>,
    f: &Field,
    base: &str,
    unique: &str,
    options: &WriteOptions,
) -> Result<(), String> {
    let p = plan(f, options)?;
    let transform = index_to_world(&f.mapping, f.extents())?;
    // The tree first: the metadata holds its statistics.
    let tree = tree::build(&p)?;
    put_string(out, unique);
    put_string(out, &grid_type(&p));
    put_string(out, ""); // no instance parent
    let offsets_at = out.len();
    put_i64(out, 0);
    put_i64(out, 0);
    put_i64(out, 0);
    let grid_pos = out.len();
    put_u32(out, p.compression);
    put_meta(out, &grid_metadata(&p, base, &tree.stats));
    put_transform(out, &transform);
    out.extend_from_slice(&tree.topology);
    let block_pos = out.len();
    out.extend_from_slice(&tree.buffers);
    let end_pos = out.len();
    for (k, pos) in [grid_pos, block_pos, end_pos].into_iter().enumerate() {
        let at = offsets_at + 8 * k;
        out[at..at + 8].copy_from_slice(&(pos as i64).to_le_bytes());
    }
    Ok(())
}

fn grid_metadata(p: &GridPlan, base: &str, s: &tree::Stats) -> BTreeMap<String, MetaValue> {
    let f = p.field;
    let mut m: BTreeMap<String, MetaValue> = f
        .metadata
        .iter()
        .map(|(k, v)| {
            let v = match v {
                FieldMeta::Int(i) => MetaValue::Int32(*i),
                FieldMeta::Float(x) => MetaValue::Float(*x),
                FieldMeta::Str(s) => MetaValue::String(s.clone()),
                FieldMeta::VecInt(v) => MetaValue::Vec3i(*v),
                FieldMeta::VecFloat(v) => MetaValue::Vec3s(*v),
            };
            (k.clone(), v)
        })
        .collect();
    let keep_string = |m: &mut BTreeMap<String, MetaValue>, key: &str, default: &str| {
        if !matches!(m.get(key), Some(MetaValue::String(_))) {
            m.insert(key.into(), MetaValue::String(default.into()));
        }
    };
    if p.nc == 1 {
        keep_string(&mut m, "class", "fog volume");
    } else {
        keep_string(&mut m, "class", "unknown");
        keep_string(&mut m, "vector_type", "invariant");
    }
    let name = if f.name != base { Some(f.name.clone()) } else { None };
    match name {
        Some(n) if !n.is_empty() => m.insert("nimbus_field_name".into(), MetaValue::String(n)),
        _ => m.remove("nimbus_field_name"),
    };
    m.insert("name".into(), MetaValue::String(base.into()));
    m.insert("file_compression".into(), MetaValue::String(compression_name(p.compression).into()));
    m.insert("is_saved_as_half_float".into(), MetaValue::Bool(p.half));
    let (lo, hi) = s.bounds.unwrap_or(([i32::MAX; 3], [i32::MIN; 3]));
    m.insert("file_bbox_min".into(), MetaValue::Vec3i(lo));
    m.insert("file_bbox_max".into(), MetaValue::Vec3i(hi));
    m.insert("file_voxel_count".into(), MetaValue::Int64(s.active_voxels as i64));
    m.insert("file_mem_bytes".into(), MetaValue::Int64(s.mem_bytes as i64));
    writable(m)
}

/// The VDB index-to-world matrix (row-vector convention, `m[row][col]`) of a
/// field: index `i` is voxel-space `i + 0.5`, so `A = local_to_world *
/// scale(1 / res) * translate(0.5 - extents.min)`. The reader's
/// `import::mapping` builds `A * translate(min' - 0.5) * scale(res')` for
/// whatever extents it picks, which maps every voxel centre to the same
/// world point as the original mapping.
pub fn index_to_world(mapping: &Mapping, extents: crate::field::Box3i) -> Result<super::Mat4, String> {
    let size = extents.size().map_err(|e| e.0)?.map(|s| s as f64);
    let min = DVec3::from(extents.min.map(f64::from));
    let l2w = match mapping {
        // World space is voxel space.
        Mapping::Null => DMat4::from_translation(min) * DMat4::from_scale(DVec3::from(size)),
        Mapping::Matrix(m) => {
            let s = m.samples();
            let Some(&(_, first)) = s.first() else {
                return Err("the matrix mapping has no time sample".into());
            };
            // A moving mapping whose samples are all equal is static.
            if s.iter().any(|(_, x)| *x != first) {
                return Err(format!(
                    "time-sampled (moving) mappings are not written to .vdb yet ({} samples)",
                    s.len()
                ));
            }
            first
        }
        Mapping::Frustum(_) => return Err("frustum mappings are not written to .vdb yet".into()),
    };
    let a = l2w * DMat4::from_scale(DVec3::from(size).recip()) * DMat4::from_translation(0.5 - min);
    let flat = to_imath(&a);
    let mut m = [[0.0; 4]; 4];
    for r in 0..4 {
        for c in 0..4 {
            m[r][c] = flat[r * 4 + c];
        }
    }
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("the mapping's index-to-world matrix has a non-finite entry".into());
    }
    if m[0][3] != 0.0 || m[1][3] != 0.0 || m[2][3] != 0.0 || m[3][3] != 1.0 {
        return Err("the mapping is projective, not affine; OpenVDB's linear maps are affine".into());
    }
    Ok(m)
}

/// Writes the transform as OpenVDB would name it after `simplify`.
fn put_transform(out: &mut Vec<u8>, m: &super::Mat4) {
    let diagonal = (0..3).all(|r| (0..3).all(|c| r == c || m[r][c] == 0.0));
    if !diagonal {
        put_string(out, "AffineMap");
        for row in m {
            put_f64s(out, row);
        }
        return;
    }
    let s = [m[0][0], m[1][1], m[2][2]];
    let t = [m[3][0], m[3][1], m[3][2]];
    let uniform = s[0] == s[1] && s[0] == s[2];
    let name = match (t == [0.0; 3], uniform) {
        (true, true) => "UniformScaleMap",
        (true, false) => "ScaleMap",
        (false, true) => "UniformScaleTranslateMap",
        (false, false) => "ScaleTranslateMap",
    };
    put_string(out, name);
    if t != [0.0; 3] {
        put_f64s(out, &t);
    }
    // ScaleMap's serialization: scale, voxel size, 1/scale, 1/scale^2, 1/(2 scale).
    let inv = s.map(|v| 1.0 / v);
    put_f64s(out, &s);
    put_f64s(out, &s.map(f64::abs));
    put_f64s(out, &inv);
    put_f64s(out, &inv.map(|v| v * v));
    put_f64s(out, &inv.map(|v| v / 2.0));
}

/// A deterministic UUID (RFC 9562 version 8, "custom") from a 128-bit hash of
/// every byte of the file but the UUID itself. Not cryptographic: it only has
/// to be stable across runs and differ between different files.
fn uuid_of(file: &[u8]) -> String {
    let mut h = Hash128::new();
    h.update(&file[..UUID_AT]);
    h.update(&file[UUID_AT + UUID_LEN..]);
    let mut b = h.finish();
    b[6] = (b[6] & 0x0f) | 0x80; // version 8
    b[8] = (b[8] & 0x3f) | 0x80; // RFC variant
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!("{}-{}-{}-{}-{}", &hex[0..8], &hex[8..12], &hex[12..16], &hex[16..20], &hex[20..32])
}

/// Two independent 64-bit multiply-rotate lanes over 8-byte words, each
/// finished with SplitMix64's avalanche; a fixed algorithm (unlike std's
/// `DefaultHasher`) so the UUID never changes with the Rust version.
struct Hash128 {
    a: u64,
    b: u64,
    len: u64,
    tail: Vec<u8>,
}

impl Hash128 {
    fn new() -> Self {
        Hash128 { a: 0x243f_6a88_85a3_08d3, b: 0x1319_8a2e_0370_7344, len: 0, tail: Vec::new() }
    }

    fn word(&mut self, w: u64) {
        self.a = (self.a ^ w).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29);
        self.b = (self.b ^ w.rotate_left(32)).wrapping_mul(0xc2b2_ae3d_27d4_eb4f).rotate_left(31);
    }

    fn update(&mut self, mut bytes: &[u8]) {
        self.len += bytes.len() as u64;
        if !self.tail.is_empty() {
            let need = 8 - self.tail.len();
            let take = need.min(bytes.len());
            self.tail.extend_from_slice(&bytes[..take]);
            bytes = &bytes[take..];
            if self.tail.len() < 8 {
                return;
            }
            let mut w = [0u8; 8];
            w.copy_from_slice(&self.tail);
            self.tail.clear();
            self.word(u64::from_le_bytes(w));
        }
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let mut w = [0u8; 8];
            w.copy_from_slice(c);
            self.word(u64::from_le_bytes(w));
        }
        self.tail.extend_from_slice(chunks.remainder());
    }

    fn finish(mut self) -> [u8; 16] {
        let mut w = [0u8; 8];
        w[..self.tail.len()].copy_from_slice(&self.tail);
        self.word(u64::from_le_bytes(w));
        self.word(self.len);
        let mix = |mut z: u64| {
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        };
        let (a, b) = (mix(self.a ^ self.b.rotate_left(17)), mix(self.b ^ self.a));
        let mut out = [0u8; 16];
        out[..8].copy_from_slice(&a.to_le_bytes());
        out[8..].copy_from_slice(&b.to_le_bytes());
        out
    }
}
