//! The voxel field model: dense, sparse and MAC fields of f16 / f32 / f64
//! storage, scalar or 3-vector, with Field3D's index conventions.
//!
//! # Index spaces (Field3D conventions)
//!
//! * **Voxel space** is continuous; integer voxel `i` covers `[i, i + 1)` and
//!   has its centre at `i + 0.5`.
//! * The **extents** ([`Box3i`], inclusive min/max) are the voxel range that
//!   local space `[0, 1]^3` spans: `voxel = local * res + extents.min` with
//!   `res = extents.max - extents.min + 1`. Mappings ([`mapping`]) place local
//!   space in the world.
//! * The **data window** (inclusive) is the voxel range that holds values. It
//!   may be smaller or larger than the extents. Lookups outside it clamp to its
//!   edge (clamp-to-edge), as Field3D's interpolators do.
//!
//! # Storage
//!
//! A closed set of storage types behind enums, so the hot sampling paths are a
//! `match` plus monomorphized generic code, never a virtual call:
//! [`FieldData`] is dense, sparse or MAC; each holds its voxels in one of the
//! three precisions ([`Voxels`], [`sparse::SparseStore`]). Vector fields
//! interleave their three components per voxel (x, y, z), as Field3D does.
//!
//! # Invariants
//!
//! * A [`Field`] is immutable once built; [`Field::new`] validates the data
//!   against the data window and computes the per-block statistics
//!   ([`BlockStats`]) once.
//! * Sampling returns `f32` whatever the storage; exact values are available
//!   as `f64` through [`Field::voxel_f64`] (used for sums and round trips).

// Index loops over the three axes read better than iterator chains here.
#![allow(clippy::needless_range_loop)]

pub mod coarse;
pub mod dense;
pub mod mac;
pub mod mapping;
pub mod sparse;
pub mod stats;

use std::fmt;

use glam::Vec3;
use half::f16;
use serde::Serialize;

pub use dense::DenseField;
pub use mac::MacField;
pub use mapping::{FrustumMapping, Mapping, MappingAt, MatrixMapping, ZDistribution};
pub use sparse::{SparseField, SparseStore};
pub use stats::BlockStats;

/// Largest number of voxels (per component) one field may hold: 2^34, about
/// 17 G voxels. A header asking for more is rejected before any allocation.
pub const MAX_VOXELS: u64 = 1 << 34;

/// Largest number of bytes of voxel storage one field may allocate (32 GiB).
pub const MAX_FIELD_BYTES: u64 = 32 << 30;

/// An error building a field from values that do not fit together.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError(pub String);

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FieldError {}

fn err<T>(msg: impl Into<String>) -> Result<T, FieldError> {
    Err(FieldError(msg.into()))
}

/// Storage precision of a field's components.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F16,
    F32,
    F64,
}

impl Precision {
    /// Bits per component (Field3D's `bits_per_component`).
    pub fn bits(self) -> u32 {
        match self {
            Precision::F16 => 16,
            Precision::F32 => 32,
            Precision::F64 => 64,
        }
    }

    /// Bytes per component.
    pub fn bytes(self) -> usize {
        self.bits() as usize / 8
    }

    /// The precision with `bits` bits per component, if there is one.
    pub fn from_bits(bits: i64) -> Option<Precision> {
        match bits {
            16 => Some(Precision::F16),
            32 => Some(Precision::F32),
            64 => Some(Precision::F64),
            _ => None,
        }
    }

    /// Field3D's name of the component type.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F16 => "half",
            Precision::F32 => "float",
            Precision::F64 => "double",
        }
    }
}

/// The storage layout of a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldKind {
    Dense,
    Sparse,
    Mac,
}

impl FieldKind {
    /// Field3D's class name.
    pub fn class_name(self) -> &'static str {
        match self {
            FieldKind::Dense => "DenseField",
            FieldKind::Sparse => "SparseField",
            FieldKind::Mac => "MACField",
        }
    }
}

/// How a field is reconstructed between voxel centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Interp {
    /// Trilinear between voxel centres (the default).
    #[default]
    Linear,
    /// The value of the voxel containing the point.
    Nearest,
}

/// An inclusive integer box, as Field3D's `Box3i` (extents, data window).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub struct Box3i {
    pub min: [i32; 3],
    pub max: [i32; 3],
}

impl Box3i {
    pub fn new(min: [i32; 3], max: [i32; 3]) -> Box3i {
        Box3i { min, max }
    }

    /// The box `[0, res - 1]` per axis.
    pub fn from_res(res: [u32; 3]) -> Box3i {
        Box3i { min: [0; 3], max: [res[0] as i32 - 1, res[1] as i32 - 1, res[2] as i32 - 1] }
    }

    /// Voxels per axis, or an error when max < min or the size overflows.
    pub fn size(&self) -> Result<[u64; 3], FieldError> {
        let mut s = [0u64; 3];
        for a in 0..3 {
            let n = i64::from(self.max[a]) - i64::from(self.min[a]) + 1;
            if n <= 0 {
                return err(format!("empty box: max {:?} is below min {:?} on axis {a}", self.max, self.min));
            }
            // Offsets inside the box must fit an i32 (index arithmetic), and
            // MAC grids add one face past max.
            if n > i64::from(i32::MAX) || self.max[a] == i32::MAX {
                return err(format!("box {:?}..{:?} is too large on axis {a}", self.min, self.max));
            }
            s[a] = n as u64;
        }
        Ok(s)
    }

    /// Number of voxels in the box, checked against [`MAX_VOXELS`].
    pub fn voxel_count(&self) -> Result<u64, FieldError> {
        let s = self.size()?;
        let n = s[0].checked_mul(s[1]).and_then(|v| v.checked_mul(s[2])).filter(|&n| n <= MAX_VOXELS);
        match n {
            Some(n) => Ok(n),
            None => err(format!("box {:?}..{:?} holds more than {MAX_VOXELS} voxels", self.min, self.max)),
        }
    }

    /// Whether voxel `ijk` lies in the box.
    pub fn contains(&self, ijk: [i32; 3]) -> bool {
        (0..3).all(|a| ijk[a] >= self.min[a] && ijk[a] <= self.max[a])
    }
}

/// One storage component type: f16, f32 or f64.
///
/// Conversion through f64 is exact for all three, so copying values between
/// fields of the same precision through this trait is bit-exact.
pub trait Scalar: Copy + Send + Sync + PartialEq + fmt::Debug + 'static {
    const PRECISION: Precision;
    fn to_f32(self) -> f32;
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Self;
    /// The raw bits, widened to u64 (for bit-exact comparisons and files).
    fn to_bits_u64(self) -> u64;
    fn from_bits_u64(bits: u64) -> Self;
}

impl Scalar for f16 {
    const PRECISION: Precision = Precision::F16;
    fn to_f32(self) -> f32 {
        f16::to_f32(self)
    }
    fn to_f64(self) -> f64 {
        f16::to_f64(self)
    }
    fn from_f64(v: f64) -> Self {
        f16::from_f64(v)
    }
    fn to_bits_u64(self) -> u64 {
        u64::from(self.to_bits())
    }
    fn from_bits_u64(bits: u64) -> Self {
        f16::from_bits(bits as u16)
    }
}

impl Scalar for f32 {
    const PRECISION: Precision = Precision::F32;
    fn to_f32(self) -> f32 {
        self
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_bits_u64(self) -> u64 {
        u64::from(self.to_bits())
    }
    fn from_bits_u64(bits: u64) -> Self {
        f32::from_bits(bits as u32)
    }
}

impl Scalar for f64 {
    const PRECISION: Precision = Precision::F64;
    fn to_f32(self) -> f32 {
        self as f32
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_bits_u64(self) -> u64 {
        self.to_bits()
    }
    fn from_bits_u64(bits: u64) -> Self {
        f64::from_bits(bits)
    }
}

/// A flat array of components in one of the three precisions.
#[derive(Debug, Clone)]
pub enum Voxels {
    F16(Vec<f16>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// Runs `$body` with `$v` bound to the typed `Vec` inside a [`Voxels`].
#[macro_export]
#[doc(hidden)]
macro_rules! with_voxels {
    ($voxels:expr, $v:ident => $body:expr) => {
        match $voxels {
            $crate::field::Voxels::F16($v) => $body,
            $crate::field::Voxels::F32($v) => $body,
            $crate::field::Voxels::F64($v) => $body,
        }
    };
}

impl Voxels {
    /// `n` zeros of the given precision, after checking the byte size.
    pub fn zeros(precision: Precision, n: u64) -> Result<Voxels, FieldError> {
        check_alloc(n, precision.bytes())?;
        let n = n as usize;
        Ok(match precision {
            Precision::F16 => Voxels::F16(vec![f16::ZERO; n]),
            Precision::F32 => Voxels::F32(vec![0.0; n]),
            Precision::F64 => Voxels::F64(vec![0.0; n]),
        })
    }

    pub fn precision(&self) -> Precision {
        match self {
            Voxels::F16(_) => Precision::F16,
            Voxels::F32(_) => Precision::F32,
            Voxels::F64(_) => Precision::F64,
        }
    }

    pub fn len(&self) -> usize {
        with_voxels!(self, v => v.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Component `i` as f64 (exact).
    pub fn get_f64(&self, i: usize) -> f64 {
        with_voxels!(self, v => v[i].to_f64())
    }

    /// Component `i` as raw bits.
    pub fn get_bits(&self, i: usize) -> u64 {
        with_voxels!(self, v => v[i].to_bits_u64())
    }

    /// Sets component `i` from f64 (rounded to the storage precision).
    pub fn set_f64(&mut self, i: usize, x: f64) {
        match self {
            Voxels::F16(v) => v[i] = f16::from_f64(x),
            Voxels::F32(v) => v[i] = x as f32,
            Voxels::F64(v) => v[i] = x,
        }
    }

    /// Bytes of payload.
    pub fn bytes(&self) -> usize {
        self.len() * self.precision().bytes()
    }

    /// Whether the two arrays hold the same precision and the same bits.
    pub fn bit_eq(&self, other: &Voxels) -> bool {
        match (self, other) {
            (Voxels::F16(a), Voxels::F16(b)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            }
            (Voxels::F32(a), Voxels::F32(b)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            }
            (Voxels::F64(a), Voxels::F64(b)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            }
            _ => false,
        }
    }
}

/// Checks that `n` elements of `elem_bytes` bytes stay under the caps.
pub fn check_alloc(n: u64, elem_bytes: usize) -> Result<(), FieldError> {
    let bytes = n.checked_mul(elem_bytes as u64);
    match bytes {
        Some(b) if n <= MAX_VOXELS.saturating_mul(3) && b <= MAX_FIELD_BYTES => Ok(()),
        _ => {
            err(format!("{n} components of {elem_bytes} bytes exceed the {MAX_FIELD_BYTES}-byte field limit"))
        }
    }
}

/// Scalar metadata values, as Field3D stores them (int, float, string, V3i,
/// V3f).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum MetaValue {
    Int(i32),
    Float(f32),
    Str(String),
    VecInt([i32; 3]),
    VecFloat([f32; 3]),
}

/// Named metadata, in a stable (sorted) order.
pub type Metadata = std::collections::BTreeMap<String, MetaValue>;

/// The voxel data of a field, by layout.
#[derive(Debug, Clone)]
pub enum FieldData {
    Dense(DenseField),
    Sparse(SparseField),
    Mac(MacField),
}

/// A named, mapped voxel field with its per-block statistics.
#[derive(Debug, Clone)]
pub struct Field {
    /// Field name (Field3D: partition name; VDB: grid name).
    pub name: String,
    /// Attribute name (Field3D: layer name, e.g. "density").
    pub attribute: String,
    pub mapping: Mapping,
    pub metadata: Metadata,
    data: FieldData,
    stats: BlockStats,
}

impl Field {
    /// Builds a field and computes its block statistics ([`BlockStats`],
    /// blocks of 2^4 voxels per side for dense and MAC fields; the sparse
    /// field's own blocks for sparse fields).
    pub fn new(
        name: impl Into<String>,
        attribute: impl Into<String>,
        mapping: Mapping,
        data: FieldData,
    ) -> Field {
        let stats = BlockStats::compute(&data);
        Field {
            name: name.into(),
            attribute: attribute.into(),
            mapping,
            metadata: Metadata::new(),
            data,
            stats,
        }
    }

    pub fn with_metadata(mut self, metadata: Metadata) -> Field {
        self.metadata = metadata;
        self
    }

    pub fn data(&self) -> &FieldData {
        &self.data
    }

    pub fn stats(&self) -> &BlockStats {
        &self.stats
    }

    pub fn kind(&self) -> FieldKind {
        match &self.data {
            FieldData::Dense(_) => FieldKind::Dense,
            FieldData::Sparse(_) => FieldKind::Sparse,
            FieldData::Mac(_) => FieldKind::Mac,
        }
    }

    pub fn precision(&self) -> Precision {
        match &self.data {
            FieldData::Dense(d) => d.precision(),
            FieldData::Sparse(s) => s.precision(),
            FieldData::Mac(m) => m.precision(),
        }
    }

    /// 1 (scalar) or 3 (vector).
    pub fn components(&self) -> usize {
        match &self.data {
            FieldData::Dense(d) => d.components(),
            FieldData::Sparse(s) => s.components(),
            FieldData::Mac(_) => 3,
        }
    }

    pub fn extents(&self) -> Box3i {
        match &self.data {
            FieldData::Dense(d) => d.extents,
            FieldData::Sparse(s) => s.extents(),
            FieldData::Mac(m) => m.extents,
        }
    }

    pub fn data_window(&self) -> Box3i {
        match &self.data {
            FieldData::Dense(d) => d.data_window,
            FieldData::Sparse(s) => s.data_window(),
            FieldData::Mac(m) => m.data_window,
        }
    }

    /// Voxels holding stored values: the data window for dense and MAC
    /// fields; the voxels of allocated blocks (inside the data window) for
    /// sparse fields, as Field3D and OpenVDB count active voxels.
    pub fn active_voxels(&self) -> u64 {
        match &self.data {
            FieldData::Dense(d) => d.data_window.voxel_count().unwrap_or(0),
            FieldData::Sparse(s) => s.active_voxels(),
            FieldData::Mac(m) => m.data_window.voxel_count().unwrap_or(0),
        }
    }

    /// Bytes this field holds in memory (voxel payload plus per-block
    /// bookkeeping and statistics).
    pub fn memory_bytes(&self) -> usize {
        let data = match &self.data {
            FieldData::Dense(d) => d.memory_bytes(),
            FieldData::Sparse(s) => s.memory_bytes(),
            FieldData::Mac(m) => m.memory_bytes(),
        };
        data + self.stats.memory_bytes() + std::mem::size_of::<Field>()
    }

    /// Component `c` of voxel `ijk` (clamped to the data window) as f64,
    /// exactly as stored. For MAC fields this is the cell-centred average of
    /// the two faces of component `c`.
    pub fn voxel_f64(&self, ijk: [i32; 3], c: usize) -> f64 {
        match &self.data {
            FieldData::Dense(d) => d.voxel_f64(ijk, c),
            FieldData::Sparse(s) => s.voxel_f64(ijk, c),
            FieldData::Mac(m) => m.cell_f64(ijk, c),
        }
    }

    /// Samples at voxel-space point `p`. Returns the components in `[0..n]`
    /// (a scalar field fills all three with its value, so a scalar field
    /// bound to a colour reads as grey).
    pub fn sample(&self, p: Vec3, interp: Interp) -> [f32; 3] {
        match &self.data {
            FieldData::Dense(d) => d.sample(p, interp),
            FieldData::Sparse(s) => s.sample(p, interp),
            FieldData::Mac(m) => m.sample(p, interp),
        }
    }

    /// Samples the first component (the value of a scalar field).
    pub fn sample_scalar(&self, p: Vec3, interp: Interp) -> f32 {
        self.sample(p, interp)[0]
    }

    /// Samples at world-space point `p` at time `time` (mapping resolved per
    /// call; resolve once per ray with [`Mapping::at`] in hot loops).
    pub fn sample_world(&self, p: glam::DVec3, time: f64, interp: Interp) -> [f32; 3] {
        let vs = self.mapping_at(time).world_to_voxel(p);
        self.sample(vs.as_vec3(), interp)
    }

    /// World-space axis-aligned bounds of the data window at `time`: the
    /// bounding box of its eight corners (exact for matrix mappings; for
    /// frustum mappings also exact since the map sends the box's edges to
    /// straight lines and the hull's extreme points are corners).
    pub fn world_bounds(&self, time: f64) -> ([f64; 3], [f64; 3]) {
        let dw = self.data_window();
        self.mapping_at(time).voxel_box_world_bounds(dw)
    }

    /// The mapping resolved at `time` for this field's extents.
    pub fn mapping_at(&self, time: f64) -> MappingAt {
        self.mapping.at(time, self.extents())
    }
}

/// Clamps a voxel coordinate to `[lo, hi]`.
#[inline]
pub(crate) fn clampi(v: i64, lo: i32, hi: i32) -> i32 {
    v.clamp(i64::from(lo), i64::from(hi)) as i32
}

/// Trilinear (or nearest) reconstruction over any voxel accessor.
///
/// `get(i, j, k, out)` writes the `n` components of voxel (i, j, k), which the
/// caller has already clamped into `[lo, hi]`. `offset` shifts the sample
/// grid: voxel i's sample sits at `i + offset` (0.5 for cell centres, 0 on the
/// staggered axis of a MAC component).
#[inline]
pub(crate) fn reconstruct<const N: usize>(
    p: Vec3,
    offset: [f32; 3],
    lo: [i32; 3],
    hi: [i32; 3],
    interp: Interp,
    mut get: impl FnMut(i32, i32, i32, &mut [f32; N]),
) -> [f32; N] {
    let mut out = [0.0f32; N];
    match interp {
        Interp::Nearest => {
            let mut ijk = [0i32; 3];
            for a in 0..3 {
                // The sample nearest to p: round(p - offset).
                let q = (p[a] - offset[a] + 0.5).floor();
                ijk[a] = clampi(float_to_i64(q), lo[a], hi[a]);
            }
            get(ijk[0], ijk[1], ijk[2], &mut out);
        }
        Interp::Linear => {
            let mut i0 = [0i32; 3];
            let mut i1 = [0i32; 3];
            let mut f = [0.0f32; 3];
            for a in 0..3 {
                let q = p[a] - offset[a];
                let (fl, base) = floor_i64(q);
                f[a] = if q.is_finite() { q - fl } else { 0.0 };
                i0[a] = clampi(base, lo[a], hi[a]);
                i1[a] = clampi(base.saturating_add(1), lo[a], hi[a]);
            }
            let mut v = [0.0f32; N];
            for corner in 0..8 {
                let ci = if corner & 1 == 0 { i0[0] } else { i1[0] };
                let cj = if corner & 2 == 0 { i0[1] } else { i1[1] };
                let ck = if corner & 4 == 0 { i0[2] } else { i1[2] };
                let wx = if corner & 1 == 0 { 1.0 - f[0] } else { f[0] };
                let wy = if corner & 2 == 0 { 1.0 - f[1] } else { f[1] };
                let wz = if corner & 4 == 0 { 1.0 - f[2] } else { f[2] };
                let w = wx * wy * wz;
                if w == 0.0 {
                    continue;
                }
                get(ci, cj, ck, &mut v);
                for c in 0..N {
                    out[c] += w * v[c];
                }
            }
        }
    }
    out
}

/// `(floor(q), floor(q) as i64)` without a libm `floorf` call (the
/// baseline x86-64 target has no rounding instruction): exact truncation
/// below 2^23, where floats still have a fraction; NaN, infinities and
/// larger values take `floor` itself, so the result equals
/// `(q.floor(), float_to_i64(q.floor()))` (`-0.0` floors to `+0.0`, an
/// equal value).
#[inline]
pub(crate) fn floor_i64(q: f32) -> (f32, i64) {
    if q.abs() < 8_388_608.0 {
        let t = q as i32;
        let t = t - i32::from(t as f32 > q);
        (t as f32, i64::from(t))
    } else {
        let fl = q.floor();
        (fl, float_to_i64(fl))
    }
}

/// Saturating float-to-int conversion (NaN maps to 0), so that wild sample
/// positions clamp instead of wrapping.
#[inline]
fn float_to_i64(x: f32) -> i64 {
    // `as` saturates and maps NaN to 0 in Rust.
    x as i64
}

/// Spreads a scalar into all three outputs, or passes a vector through.
#[inline]
pub(crate) fn widen(v: &[f32], components: usize) -> [f32; 3] {
    if components == 1 { [v[0]; 3] } else { [v[0], v[1], v[2]] }
}
