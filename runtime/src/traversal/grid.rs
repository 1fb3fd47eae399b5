//! The block occupancy grid of a field and its 3D DDA (Amanatides-Woo).
//!
//! The grid is the field's block statistics ([`BlockStats`]) reduced to one
//! majorant per block: `scale * max(upper bound of the magnitude, 0)`, zero
//! meaning empty. For sparse fields the blocks are the field's own (from the
//! statistics); dense fields get a finer occupancy grid of 4^3 blocks read
//! from their voxels once ([`BlockGrid::dense`]), since the statistics'
//! 16^3 blocks are too coarse to skip much of a typical cloud; MAC fields use
//! the statistics' 16^3 blocks.
//!
//! Geometry (voxel space): block `b` on axis `a` spans
//! `[origin + b * size, min(origin + (b + 1) * size, hi)]`, where `hi` is the
//! data window's max + 1 (the last block may hang over the data window; its
//! overhang is outside the volume).
//!
//! The DDA computes every boundary crossing directly from the boundary's
//! coordinate (`t = (x_b - o) / d`), never by accumulating `t_delta`, so `t`
//! carries no drift over long walks; each crossing's `t` is the exit of one
//! cell and the entry of the next, and `t` never decreases.

use std::ops::ControlFlow;

use glam::DVec3;

use super::TraversalError;
use crate::field::{BlockStats, Field, FieldData};

/// Block order of the occupancy grid of dense fields (4^3 voxels).
pub const DENSE_ORDER: u32 = 2;

/// One majorant per block of a field, with the blocks' voxel-space layout.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockGrid {
    /// Voxel coordinate of block (0, 0, 0)'s min corner.
    pub origin: [f64; 3],
    /// Block side in voxels.
    pub size: f64,
    /// Blocks per axis.
    pub res: [u32; 3],
    /// The volume's max corner in voxel space (data window max + 1).
    pub hi: [f64; 3],
    /// Majorant per block, x fastest; 0 = empty.
    pub majorant: Vec<f64>,
}

impl BlockGrid {
    /// The grid of `field`, majorants scaled by `scale`: the sparse field's
    /// own blocks (from its statistics); for dense fields a finer grid of
    /// [`DENSE_ORDER`] blocks ([`BlockGrid::dense`]); for MAC fields the
    /// statistics' blocks.
    pub fn from_field(field: &Field, scale: f64) -> Result<BlockGrid, TraversalError> {
        if let FieldData::Dense(_) = field.data() {
            return Self::dense(field, scale, DENSE_ORDER);
        }
        Self::from_stats(field, scale)
    }

    /// An occupancy grid of `2^order`-voxel blocks read from the voxels of
    /// any field: a block's bound is the largest magnitude of the voxels of
    /// the block grown by one voxel on every side (trilinear and nearest
    /// sampling anywhere in the block read only those), clamped to the data
    /// window as lookups are, widened by a relative 1e-6 for f32 rounding.
    pub fn dense(field: &Field, scale: f64, order: u32) -> Result<BlockGrid, TraversalError> {
        Self::from_voxels(field, scale, order, None)
    }

    /// A grid of `2^order`-voxel blocks finer than the field's own
    /// (sparse fields, whose 8^3 or 16^3 blocks bound a cloud's edge
    /// loosely: cloud64 had 17 null collisions per real one), bounded as
    /// [`Self::dense`] does from the voxels, but reading voxels only
    /// where the field's statistics say a block can be non-empty: a fine
    /// block whose grown voxel range lies in blocks of the statistics'
    /// grid with bound 0 is empty without a read.
    pub fn refined(field: &Field, scale: f64, order: u32) -> Result<BlockGrid, TraversalError> {
        let coarse = Self::from_stats(field, 1.0)?;
        Self::from_voxels(field, scale, order, Some(&coarse))
    }

    /// [`Self::dense`]'s bounds; with `coarse`, blocks whose grown voxel
    /// range lies only in `coarse` blocks of bound 0 are empty unread.
    fn from_voxels(
        field: &Field,
        scale: f64,
        order: u32,
        coarse: Option<&BlockGrid>,
    ) -> Result<BlockGrid, TraversalError> {
        if order > 7 {
            return Err(TraversalError(format!("occupancy block order {order} is above 7")));
        }
        let dw = field.data_window();
        let size = dw.size().map_err(|e| TraversalError(e.0))?;
        let bs = 1i64 << order;
        let res = size.map(|s| s.div_ceil(bs as u64) as u32);
        let comps = field.components();
        let n = res.iter().map(|&r| r as usize).product::<usize>();
        let mut majorant = Vec::with_capacity(n);
        for bk in 0..res[2] {
            for bj in 0..res[1] {
                for bi in 0..res[0] {
                    let b = [bi, bj, bk];
                    // The block grown by one voxel, clamped to the data window.
                    let lo = [0, 1, 2]
                        .map(|a| (dw.min[a] as i64 + i64::from(b[a]) * bs - 1).max(dw.min[a] as i64));
                    let hi = [0, 1, 2]
                        .map(|a| (dw.min[a] as i64 + (i64::from(b[a]) + 1) * bs).min(dw.max[a] as i64));
                    if coarse.is_some_and(|c| !c.any_live(lo, hi)) {
                        majorant.push(0.0);
                        continue;
                    }
                    let (mut m, mut nan) = (0.0f64, false);
                    for k in lo[2]..=hi[2] {
                        for j in lo[1]..=hi[1] {
                            for i in lo[0]..=hi[0] {
                                let ijk = [i as i32, j as i32, k as i32];
                                let v = if comps == 1 {
                                    field.voxel_f64(ijk, 0)
                                } else {
                                    (0..comps).map(|c| field.voxel_f64(ijk, c).powi(2)).sum::<f64>().sqrt()
                                };
                                nan |= v.is_nan();
                                m = m.max(v);
                            }
                        }
                    }
                    majorant.push(if nan {
                        f64::INFINITY
                    } else if m > 0.0 {
                        (m * (1.0 + 1e-6) + f64::from(f32::MIN_POSITIVE)) * scale
                    } else {
                        0.0
                    });
                }
            }
        }
        let origin = dw.min.map(f64::from);
        let hi = [0, 1, 2].map(|a| f64::from(dw.max[a]) + 1.0);
        Ok(BlockGrid { origin, size: bs as f64, res, hi, majorant })
    }

    /// Whether any block of this grid over voxel range `lo..=hi` (clamped
    /// to the grid) has a non-zero bound.
    fn any_live(&self, lo: [i64; 3], hi: [i64; 3]) -> bool {
        let block = |a: usize, v: i64| -> u32 {
            let b = ((v as f64 - self.origin[a]) / self.size).floor();
            b.clamp(0.0, f64::from(self.res[a] - 1)) as u32
        };
        let (c0, c1) = ([0, 1, 2].map(|a| block(a, lo[a])), [0, 1, 2].map(|a| block(a, hi[a])));
        (c0[2]..=c1[2]).any(|k| {
            (c0[1]..=c1[1]).any(|j| (c0[0]..=c1[0]).any(|i| self.majorant[self.index([i, j, k])] != 0.0))
        })
    }

    /// The grid of the field's block statistics.
    pub fn from_stats(field: &Field, scale: f64) -> Result<BlockGrid, TraversalError> {
        let stats: &BlockStats = field.stats();
        let dw = field.data_window();
        let res = stats.res();
        if res.contains(&0) {
            return Err(TraversalError(format!("field '{}' has an empty block grid {res:?}", field.name)));
        }
        let mut majorant = Vec::with_capacity(stats.block_count());
        for b in 0..stats.block_count() {
            let (_, hi) = stats.magnitude_range(b);
            // The statistics widen every upper bound by f32::MIN_POSITIVE
            // (so f32 rounding in the sampler stays inside): a bound at or
            // below it means the true maximum is <= 0, an empty block.
            // NaN bounds (a NaN-only block) are treated as unbounded rather
            // than empty, so nothing is silently lost.
            let m = if hi.is_nan() {
                f64::INFINITY
            } else if hi <= f32::MIN_POSITIVE {
                0.0
            } else {
                f64::from(hi) * scale
            };
            majorant.push(m);
        }
        let origin = stats.origin().map(f64::from);
        let hi = [0, 1, 2].map(|a| f64::from(dw.max[a]) + 1.0);
        Ok(BlockGrid { origin, size: f64::from(1u32 << stats.order()), res, hi, majorant })
    }

    /// This grid grown by `r[a]` blocks on both sides of each axis `a`,
    /// each block's majorant the largest of the original blocks within
    /// `r` of it per axis (a separable box max): a bound of the field
    /// displaced by up to `r[a] * size` voxels along axis `a` (velocity
    /// motion blur, `crate::media::volume::velocity`). The grown grid's
    /// max corner is `hi + r * size`; `None` if it would hold more than
    /// `max_blocks` blocks.
    pub fn dilated(&self, r: [u32; 3], max_blocks: u64) -> Option<BlockGrid> {
        let mut res2 = [0u32; 3];
        for a in 0..3 {
            res2[a] = r[a].checked_mul(2).and_then(|x| x.checked_add(self.res[a]))?;
        }
        if res2.iter().map(|&x| u64::from(x)).product::<u64>() > max_blocks {
            return None;
        }
        // Pad with empty blocks, then a box max per axis in turn.
        let idx = |res: &[u32; 3], b: [usize; 3]| (b[2] * res[1] as usize + b[1]) * res[0] as usize + b[0];
        let mut cur = vec![0.0f64; res2.iter().map(|&x| x as usize).product()];
        for k in 0..self.res[2] as usize {
            for j in 0..self.res[1] as usize {
                for i in 0..self.res[0] as usize {
                    let o = [i + r[0] as usize, j + r[1] as usize, k + r[2] as usize];
                    cur[idx(&res2, o)] = self.majorant[idx(&self.res, [i, j, k])];
                }
            }
        }
        for a in 0..3 {
            if r[a] == 0 {
                continue;
            }
            let ra = r[a] as i64;
            let n = res2[a] as i64;
            let mut next = vec![0.0f64; cur.len()];
            for k in 0..res2[2] as usize {
                for j in 0..res2[1] as usize {
                    for i in 0..res2[0] as usize {
                        let b = [i, j, k];
                        let c = b[a] as i64;
                        let mut m = 0.0f64;
                        for q in (c - ra).max(0)..=(c + ra).min(n - 1) {
                            let mut bq = b;
                            bq[a] = q as usize;
                            // NaN-free by construction (infinite stays infinite).
                            m = m.max(cur[idx(&res2, bq)]);
                        }
                        next[idx(&res2, b)] = m;
                    }
                }
            }
            cur = next;
        }
        let origin = std::array::from_fn(|a| self.origin[a] - f64::from(r[a]) * self.size);
        let hi = std::array::from_fn(|a| self.hi[a] + f64::from(r[a]) * self.size);
        Some(BlockGrid { origin, size: self.size, res: res2, hi, majorant: cur })
    }

    /// Flat index of block `b` (x fastest); `b` must be inside the grid.
    #[inline]
    pub fn index(&self, b: [u32; 3]) -> usize {
        (b[2] as usize * self.res[1] as usize + b[1] as usize) * self.res[0] as usize + b[0] as usize
    }

    /// The voxel coordinate of block boundary `k` on `axis` (`0..=res`).
    #[inline]
    pub fn boundary(&self, axis: usize, k: u32) -> f64 {
        if k >= self.res[axis] { self.hi[axis] } else { self.origin[axis] + f64::from(k) * self.size }
    }

    /// Number of occupied blocks.
    pub fn occupied(&self) -> usize {
        self.majorant.iter().filter(|&&m| m > 0.0).count()
    }

    /// Walks the voxel-space line `o + t d` through the grid over
    /// `[tmin, tmax]`, calling `cell(t0, t1, majorant)` for each block in
    /// order (empty blocks included, with majorant 0, so the caller sees
    /// gaps). Stops when `cell` breaks.
    pub fn dda(
        &self,
        o: DVec3,
        d: DVec3,
        tmin: f64,
        tmax: f64,
        mut cell: impl FnMut(f64, f64, f64) -> ControlFlow<()>,
    ) {
        // Clip to the volume's box.
        let (mut t0, mut t1) = (tmin, tmax);
        for a in 0..3 {
            let lo = self.origin[a];
            let hi = self.hi[a];
            if d[a] == 0.0 {
                if o[a] < lo || o[a] > hi {
                    return;
                }
                continue;
            }
            let (mut n, mut f) = ((lo - o[a]) / d[a], (hi - o[a]) / d[a]);
            if n > f {
                std::mem::swap(&mut n, &mut f);
            }
            t0 = t0.max(n);
            t1 = t1.min(f);
        }
        // NaN-safe: also rejects NaN bounds.
        if t0.partial_cmp(&t1) != Some(std::cmp::Ordering::Less) {
            return;
        }
        // Starting cell: the block holding the entry point, clamped into the
        // grid (the entry point lies on a face up to rounding). A cell that
        // rounding puts one step behind only yields a zero-length cell,
        // since exits are clamped to be >= t.
        let p = o + d * t0;
        let mut b = [0i64; 3];
        let mut step = [0i64; 3];
        let mut next = [f64::INFINITY; 3];
        // 1/d per axis: a crossing is (boundary - o) * inv_d, computed
        // once per boundary, so the invariants above hold as with a
        // division (which was a third of a step's cost).
        let inv_d = [0, 1, 2].map(|a| if d[a] != 0.0 { 1.0 / d[a] } else { 0.0 });
        // Index strides per axis, so a step updates the index by one add.
        let stride = [1i64, i64::from(self.res[0]), i64::from(self.res[0]) * i64::from(self.res[1])];
        for a in 0..3 {
            let q = ((p[a] - self.origin[a]) / self.size).floor();
            let mut c = if q.is_finite() { q as i64 } else { 0 };
            c = c.clamp(0, i64::from(self.res[a]) - 1);
            b[a] = c;
            if d[a] > 0.0 {
                step[a] = 1;
                next[a] = (self.boundary(a, (c + 1) as u32) - o[a]) * inv_d[a];
            } else if d[a] < 0.0 {
                step[a] = -1;
                next[a] = (self.boundary(a, c as u32) - o[a]) * inv_d[a];
            }
        }
        let mut idx = b[0] + b[1] * stride[1] + b[2] * stride[2];
        let mut t = t0;
        loop {
            // The axis whose boundary comes first (ties: lowest axis; the
            // others follow as zero-length cells).
            let mut ax = 0;
            if next[1] < next[ax] {
                ax = 1;
            }
            if next[2] < next[ax] {
                ax = 2;
            }
            let exit = next[ax].min(t1).max(t);
            let maj = self.majorant.get(idx as usize).copied().unwrap_or(0.0);
            if cell(t, exit, maj).is_break() || exit >= t1 {
                return;
            }
            t = exit;
            b[ax] += step[ax];
            if b[ax] < 0 || b[ax] >= i64::from(self.res[ax]) {
                return;
            }
            idx += step[ax] * stride[ax];
            let k = if step[ax] > 0 { b[ax] + 1 } else { b[ax] };
            next[ax] = (self.boundary(ax, k as u32) - o[ax]) * inv_d[ax];
        }
    }
}
