//! Sparse fields: the data window is cut into cubic blocks of `2^order`
//! voxels per side (default order 4, 16^3, as Field3D's `SparseField`).
//!
//! Invariants:
//! * Blocks tile the data window from its min corner: block `b` covers
//!   voxels `data_window.min + b * 2^order ..` (the last block on an axis may
//!   hang over the data window's max; those voxels are stored but never read,
//!   since lookups clamp to the data window first).
//! * Block index `bi + bj * bx + bk * bx * by` (x fastest), voxel index in a
//!   block `(k << 2*order) + (j << order) + i`, components interleaved: the
//!   same orders as Field3D's files, so reading and writing is a copy.
//! * Every block has an empty value (one per component). An unallocated block
//!   reads as its empty value everywhere and costs only that value plus one
//!   `None` slot: no voxel array is allocated.

use glam::Vec3;
use half::f16;

use super::{Box3i, FieldError, Interp, Precision, Scalar, reconstruct, widen};

/// Default block order (16^3 blocks).
pub const DEFAULT_ORDER: u32 = 4;
/// Largest accepted block order (128^3 blocks).
pub const MAX_ORDER: u32 = 7;

/// The blocks of a sparse field in one precision.
#[derive(Debug, Clone)]
pub struct SparseBlocks<T> {
    /// Empty value per block, `components` values each.
    empty: Vec<T>,
    /// Voxels of allocated blocks (`block_voxels * components` values).
    blocks: Vec<Option<Box<[T]>>>,
}

impl<T: Scalar> SparseBlocks<T> {
    pub fn empty_values(&self) -> &[T] {
        &self.empty
    }

    /// The voxels of block `index`, if allocated.
    pub fn block(&self, index: usize) -> Option<&[T]> {
        self.blocks.get(index).and_then(|b| b.as_deref())
    }
}

/// Sparse blocks in one of the three precisions.
#[derive(Debug, Clone)]
pub enum SparseStore {
    F16(SparseBlocks<f16>),
    F32(SparseBlocks<f32>),
    F64(SparseBlocks<f64>),
}

macro_rules! with_store {
    ($store:expr, $s:ident => $body:expr) => {
        match $store {
            SparseStore::F16($s) => $body,
            SparseStore::F32($s) => $body,
            SparseStore::F64($s) => $body,
        }
    };
}

/// A sparse scalar or 3-vector field.
#[derive(Debug, Clone)]
pub struct SparseField {
    extents: Box3i,
    data_window: Box3i,
    components: usize,
    order: u32,
    block_res: [u32; 3],
    store: SparseStore,
}

impl SparseField {
    /// A field with every block unallocated and empty value 0.
    ///
    /// Checks the block count against the caps before allocating the block
    /// table (which costs one slot per block).
    pub fn new(
        extents: Box3i,
        data_window: Box3i,
        components: usize,
        precision: Precision,
        order: u32,
    ) -> Result<SparseField, FieldError> {
        extents.size()?;
        if components != 1 && components != 3 {
            return Err(FieldError(format!("a field has 1 or 3 components, not {components}")));
        }
        if order == 0 || order > MAX_ORDER {
            return Err(FieldError(format!("sparse block order {order} is outside 1..={MAX_ORDER}")));
        }
        data_window.voxel_count()?;
        let size = data_window.size()?;
        let bs = 1u64 << order;
        let res = size.map(|s| s.div_ceil(bs));
        let nblocks = res[0] * res[1] * res[2];
        super::check_alloc(nblocks, 24 + components * precision.bytes())?;
        let block_res = res.map(|r| r as u32);
        let n = nblocks as usize;
        fn make<T: Scalar>(n: usize, c: usize) -> SparseBlocks<T> {
            SparseBlocks { empty: vec![T::from_f64(0.0); n * c], blocks: vec![None; n] }
        }
        let store = match precision {
            Precision::F16 => SparseStore::F16(make(n, components)),
            Precision::F32 => SparseStore::F32(make(n, components)),
            Precision::F64 => SparseStore::F64(make(n, components)),
        };
        Ok(SparseField { extents, data_window, components, order, block_res, store })
    }

    pub fn extents(&self) -> Box3i {
        self.extents
    }

    pub fn data_window(&self) -> Box3i {
        self.data_window
    }

    pub fn components(&self) -> usize {
        self.components
    }

    pub fn order(&self) -> u32 {
        self.order
    }

    /// Voxels per block side.
    pub fn block_size(&self) -> u32 {
        1 << self.order
    }

    /// Voxels per block.
    pub fn block_voxels(&self) -> usize {
        1 << (3 * self.order)
    }

    /// Blocks per axis.
    pub fn block_res(&self) -> [u32; 3] {
        self.block_res
    }

    pub fn block_count(&self) -> usize {
        self.block_res.iter().map(|&r| r as usize).product()
    }

    pub fn precision(&self) -> Precision {
        match &self.store {
            SparseStore::F16(_) => Precision::F16,
            SparseStore::F32(_) => Precision::F32,
            SparseStore::F64(_) => Precision::F64,
        }
    }

    pub fn store(&self) -> &SparseStore {
        &self.store
    }

    /// Flat index of block `b` (x fastest), if `b` is inside the block grid.
    pub fn block_index(&self, b: [u32; 3]) -> Option<usize> {
        if (0..3).any(|a| b[a] >= self.block_res[a]) {
            return None;
        }
        let r = self.block_res.map(|v| v as usize);
        Some((b[2] as usize * r[1] + b[1] as usize) * r[0] + b[0] as usize)
    }

    fn checked_block(&self, b: [u32; 3]) -> Result<usize, FieldError> {
        self.block_index(b)
            .ok_or_else(|| FieldError(format!("block {b:?} is outside the block grid {:?}", self.block_res)))
    }

    pub fn is_allocated(&self, index: usize) -> bool {
        with_store!(&self.store, s => s.blocks.get(index).is_some_and(|b| b.is_some()))
    }

    pub fn allocated_blocks(&self) -> usize {
        with_store!(&self.store, s => s.blocks.iter().filter(|b| b.is_some()).count())
    }

    /// Sets block `b`'s empty value (`components` values).
    pub fn set_empty_value(&mut self, b: [u32; 3], value: &[f64]) -> Result<(), FieldError> {
        let idx = self.checked_block(b)?;
        let c = self.components;
        if value.len() != c {
            return Err(FieldError(format!("empty value has {} components, the field {c}", value.len())));
        }
        with_store!(&mut self.store, s => {
            for (k, v) in value.iter().enumerate() {
                s.empty[idx * c + k] = Scalar::from_f64(*v);
            }
        });
        Ok(())
    }

    /// Allocates block `b` with the given voxels (`block_voxels() *
    /// components` values in block order). Values of the field's own
    /// precision are copied bit-exactly; others are rounded.
    pub fn set_block<T: Scalar>(&mut self, b: [u32; 3], values: &[T]) -> Result<(), FieldError> {
        let idx = self.checked_block(b)?;
        self.set_block_index(idx, values)
    }

    /// As [`SparseField::set_block`], by flat block index.
    pub fn set_block_index<T: Scalar>(&mut self, idx: usize, values: &[T]) -> Result<(), FieldError> {
        let need = self.block_voxels() * self.components;
        if values.len() != need {
            return Err(FieldError(format!("block {idx} needs {need} values, got {}", values.len())));
        }
        if idx >= self.block_count() {
            return Err(FieldError(format!(
                "block index {idx} is outside the {} blocks",
                self.block_count()
            )));
        }
        with_store!(&mut self.store, s => {
            s.blocks[idx] = Some(values.iter().map(|v| Scalar::from_f64(v.to_f64())).collect());
        });
        Ok(())
    }

    /// Sets the empty value of block `idx` from raw values of any precision.
    pub fn set_empty_index<T: Scalar>(&mut self, idx: usize, value: &[T]) -> Result<(), FieldError> {
        if idx >= self.block_count() || value.len() != self.components {
            return Err(FieldError(format!(
                "bad empty value for block {idx}: {} components for a {}-component field",
                value.len(),
                self.components
            )));
        }
        let c = self.components;
        with_store!(&mut self.store, s => {
            for (k, v) in value.iter().enumerate() {
                s.empty[idx * c + k] = Scalar::from_f64(v.to_f64());
            }
        });
        Ok(())
    }

    /// Sets component `c` of voxel `ijk` (inside the data window), allocating
    /// its block (filled with the block's empty value) on first write.
    pub fn set_voxel(&mut self, ijk: [i32; 3], c: usize, value: f64) -> Result<(), FieldError> {
        if !self.data_window.contains(ijk) || c >= self.components {
            return Err(FieldError(format!(
                "voxel {ijk:?} component {c} is outside the data window {:?}..{:?}",
                self.data_window.min, self.data_window.max
            )));
        }
        let (bidx, vidx) = self.locate(ijk);
        let nc = self.components;
        let nv = self.block_voxels();
        with_store!(&mut self.store, s => {
            let empty: Vec<_> = s.empty[bidx * nc..bidx * nc + nc].to_vec();
            let block = s.blocks[bidx].get_or_insert_with(|| {
                (0..nv * nc).map(|i| empty[i % nc]).collect()
            });
            block[vidx * nc + c] = Scalar::from_f64(value);
        });
        Ok(())
    }

    /// Voxels in allocated blocks that lie inside the data window.
    pub fn active_voxels(&self) -> u64 {
        let bs = u64::from(self.block_size());
        let size = match self.data_window.size() {
            Ok(s) => s,
            Err(_) => return 0,
        };
        let mut n = 0u64;
        for bk in 0..self.block_res[2] {
            for bj in 0..self.block_res[1] {
                for bi in 0..self.block_res[0] {
                    let idx = self.block_index([bi, bj, bk]).unwrap_or(usize::MAX);
                    if !self.is_allocated(idx) {
                        continue;
                    }
                    let ext = |b: u32, a: usize| (size[a] - u64::from(b) * bs).min(bs);
                    n += ext(bi, 0) * ext(bj, 1) * ext(bk, 2);
                }
            }
        }
        n
    }

    /// Bytes held: the allocated voxels, the empty values and the block
    /// table.
    pub fn memory_bytes(&self) -> usize {
        let elem = self.precision().bytes();
        let table = with_store!(&self.store, s => {
            s.blocks.len() * std::mem::size_of::<Option<Box<[f16]>>>() + s.empty.len() * elem
        });
        let payload = self.allocated_blocks() * self.block_voxels() * self.components * elem;
        payload + table + std::mem::size_of::<SparseField>()
    }

    /// (block index, voxel index in block) of voxel `ijk` inside the data
    /// window.
    #[inline]
    fn locate(&self, ijk: [i32; 3]) -> (usize, usize) {
        let o = self.order;
        let mask = (1u32 << o) - 1;
        let r = [self.block_res[0] as usize, self.block_res[1] as usize];
        let rel = [
            (ijk[0] - self.data_window.min[0]) as u32,
            (ijk[1] - self.data_window.min[1]) as u32,
            (ijk[2] - self.data_window.min[2]) as u32,
        ];
        let b = rel.map(|v| (v >> o) as usize);
        let bidx = (b[2] * r[1] + b[1]) * r[0] + b[0];
        let v = rel.map(|v| (v & mask) as usize);
        let vidx = (v[2] << (2 * o)) + (v[1] << o) + v[0];
        (bidx, vidx)
    }

    /// Component `c` of voxel `ijk` (clamped to the data window) as f64.
    pub fn voxel_f64(&self, ijk: [i32; 3], c: usize) -> f64 {
        let dw = &self.data_window;
        let ijk = [0, 1, 2].map(|a| ijk[a].clamp(dw.min[a], dw.max[a]));
        let c = c.min(self.components - 1);
        let (b, v) = self.locate(ijk);
        let nc = self.components;
        with_store!(&self.store, s => match &s.blocks[b] {
            Some(block) => block[v * nc + c].to_f64(),
            None => s.empty[b * nc + c].to_f64(),
        })
    }

    /// Samples at voxel-space `p`.
    pub fn sample(&self, p: Vec3, interp: Interp) -> [f32; 3] {
        with_store!(&self.store, s => self.sample_typed(s, p, interp))
    }

    fn sample_typed<T: Scalar>(&self, s: &SparseBlocks<T>, p: Vec3, interp: Interp) -> [f32; 3] {
        let dw = &self.data_window;
        let nc = self.components;
        if nc == 1 {
            if interp == Interp::Linear {
                return [self.linear_scalar(s, p); 3];
            }
            let r = reconstruct::<1>(p, [0.5; 3], dw.min, dw.max, interp, |i, j, k, out| {
                let (b, v) = self.locate([i, j, k]);
                out[0] = match &s.blocks[b] {
                    Some(block) => block[v].to_f32(),
                    None => s.empty[b].to_f32(),
                };
            });
            widen(&r, 1)
        } else {
            reconstruct::<3>(p, [0.5; 3], dw.min, dw.max, interp, |i, j, k, out| {
                let (b, v) = self.locate([i, j, k]);
                let (src, base) = match &s.blocks[b] {
                    Some(block) => (&block[..], v * 3),
                    None => (&s.empty[..], b * 3),
                };
                out[0] = src[base].to_f32();
                out[1] = src[base + 1].to_f32();
                out[2] = src[base + 2].to_f32();
            })
        }
    }

    /// The trilinear value of a scalar field at voxel-space `p`: the
    /// eight voxels' block and in-block offsets from two per axis, then
    /// eight direct reads (no per-corner `locate`). Bit-identical to
    /// [`reconstruct`] (same clamping, corner weights and summation
    /// order).
    #[inline]
    fn linear_scalar<T: Scalar>(&self, s: &SparseBlocks<T>, p: Vec3) -> f32 {
        let dw = &self.data_window;
        let o = self.order;
        let mask = (1u32 << o) - 1;
        let (rx, ry) = (self.block_res[0] as usize, self.block_res[1] as usize);
        // Per axis and voxel (0, 1): the block coordinate times the
        // axis's block stride, the in-block offset times the axis's voxel
        // stride; and the fraction between the voxels.
        let axis = |q: f32, lo: i32, hi: i32, bstride: usize, vshift: u32| -> ([usize; 2], [usize; 2], f32) {
            let (fl, base) = super::floor_i64(q);
            let f = if q.is_finite() { q - fl } else { 0.0 };
            let r0 = (super::clampi(base, lo, hi) - lo) as u32;
            let r1 = (super::clampi(base.saturating_add(1), lo, hi) - lo) as u32;
            (
                [(r0 >> o) as usize * bstride, (r1 >> o) as usize * bstride],
                [((r0 & mask) as usize) << vshift, ((r1 & mask) as usize) << vshift],
                f,
            )
        };
        let (bx, vx, fx) = axis(p.x - 0.5, dw.min[0], dw.max[0], 1, 0);
        let (by, vy, fy) = axis(p.y - 0.5, dw.min[1], dw.max[1], rx, o);
        let (bz, vz, fz) = axis(p.z - 0.5, dw.min[2], dw.max[2], rx * ry, 2 * o);
        let (gx, gy, gz) = ([1.0 - fx, fx], [1.0 - fy, fy], [1.0 - fz, fz]);
        let mut out = 0.0f32;
        // Corners in reconstruct's order (x fastest), unrolled so every
        // index below is a constant.
        let mut corner = |i: usize, j: usize, k: usize| {
            let w = gx[i] * gy[j] * gz[k];
            if w != 0.0 {
                let b = bz[k] + by[j] + bx[i];
                let v = match s.blocks.get(b) {
                    Some(Some(block)) => block.get(vz[k] + vy[j] + vx[i]).map_or(0.0, |v| v.to_f32()),
                    _ => s.empty.get(b).map_or(0.0, |v| v.to_f32()),
                };
                out += w * v;
            }
        };
        corner(0, 0, 0);
        corner(1, 0, 0);
        corner(0, 1, 0);
        corner(1, 1, 0);
        corner(0, 0, 1);
        corner(1, 0, 1);
        corner(0, 1, 1);
        corner(1, 1, 1);
        out
    }
}
