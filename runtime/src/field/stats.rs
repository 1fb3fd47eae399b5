//! Per-block value bounds for traversal and majorants, computed once when a
//! field is built.
//!
//! The data window is cut into blocks of `2^order` voxels per side (the
//! sparse field's own blocks; 16^3 for dense and MAC fields). For each block
//! the stats hold, per channel, a lower and an upper bound of the value that
//! *sampling* (trilinear or nearest) can return at any point inside the
//! block's voxel-space region. Because trilinear sampling near a block's face
//! reads the neighbouring block's first layer of voxels, the bounds cover the
//! block's own voxels plus the outer layer (shell) of all 26 neighbours:
//! conservative, and tight for smooth data.
//!
//! Channels: a scalar field has one (its value). A vector field has four:
//! x, y, z and the length. The length's upper bound is the largest voxel
//! length (a convex combination of vectors is no longer than the longest);
//! its lower bound is the distance from the origin to the box of component
//! bounds (the only safe bound, since interpolation can cancel vectors).
//! For MAC fields, whose components are not co-located, the length bounds
//! both come from the component box.
//!
//! Bounds are widened by a few ulps so that f32 rounding in the sampler can
//! never step outside them.

use super::{FieldData, Scalar, sparse::SparseStore};

/// Bounds per block and channel.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockStats {
    order: u32,
    res: [u32; 3],
    origin: [i32; 3],
    channels: usize,
    /// `min[block * channels + channel]`.
    min: Vec<f32>,
    max: Vec<f32>,
}

/// A running lower/upper bound over `N` channels.
#[derive(Clone, Copy)]
struct Range<const N: usize> {
    lo: [f64; N],
    hi: [f64; N],
}

impl<const N: usize> Range<N> {
    const EMPTY: Self = Range { lo: [f64::INFINITY; N], hi: [f64::NEG_INFINITY; N] };
    #[inline]
    fn add(&mut self, v: &[f64; N]) {
        for c in 0..N {
            // NaN voxels are ignored rather than poisoning the bounds.
            if v[c] < self.lo[c] {
                self.lo[c] = v[c];
            }
            if v[c] > self.hi[c] {
                self.hi[c] = v[c];
            }
        }
    }
    fn union(&mut self, o: &Self) {
        for c in 0..N {
            self.lo[c] = self.lo[c].min(o.lo[c]);
            self.hi[c] = self.hi[c].max(o.hi[c]);
        }
    }
}

/// Interior and shell ranges of one block, per channel (value channels, and
/// for vectors the voxel length as channel 3).
struct BlockScan<const N: usize> {
    interior: Vec<Range<N>>,
    shell: Vec<Range<N>>,
}

const DENSE_ORDER: u32 = 4;

impl BlockStats {
    /// Computes the stats of `data`.
    pub fn compute(data: &FieldData) -> BlockStats {
        match data {
            FieldData::Dense(d) => {
                let dw = d.data_window;
                let c = d.components();
                let get = |ijk: [i32; 3], out: &mut [f64; 4]| {
                    for (k, o) in out.iter_mut().enumerate().take(c) {
                        *o = d.voxel_f64(ijk, k);
                    }
                };
                Self::from_accessor(dw, DENSE_ORDER, c, false, get, |_| None)
            }
            FieldData::Sparse(s) => {
                let dw = s.data_window();
                let c = s.components();
                let get = |ijk: [i32; 3], out: &mut [f64; 4]| {
                    for (k, o) in out.iter_mut().enumerate().take(c) {
                        *o = s.voxel_f64(ijk, k);
                    }
                };
                // Unallocated blocks are constant: their empty value.
                let constant = |b: usize| -> Option<[f64; 4]> {
                    if s.is_allocated(b) {
                        return None;
                    }
                    let mut v = [0.0; 4];
                    fn fill<T: Scalar>(e: &[T], b: usize, c: usize, v: &mut [f64; 4]) {
                        for k in 0..c {
                            v[k] = e[b * c + k].to_f64();
                        }
                    }
                    match s.store() {
                        SparseStore::F16(x) => fill(x.empty_values(), b, c, &mut v),
                        SparseStore::F32(x) => fill(x.empty_values(), b, c, &mut v),
                        SparseStore::F64(x) => fill(x.empty_values(), b, c, &mut v),
                    }
                    Some(v)
                };
                Self::from_accessor(dw, s.order(), c, false, get, constant)
            }
            FieldData::Mac(m) => {
                // A cell reads both of its faces on each axis: report the
                // low faces and the high faces as two samples of the cell.
                let get = |ijk: [i32; 3], out: &mut [f64; 4]| {
                    for (c, o) in out.iter_mut().enumerate().take(3) {
                        *o = m.face_f64(c, ijk);
                    }
                };
                let get_hi = |ijk: [i32; 3], out: &mut [f64; 4]| {
                    for (c, o) in out.iter_mut().enumerate().take(3) {
                        let mut up = ijk;
                        up[c] += 1;
                        *o = m.face_f64(c, up);
                    }
                };
                Self::scan(m.data_window, DENSE_ORDER, 3, true, get, Some(get_hi), |_| None)
            }
        }
    }

    fn from_accessor(
        dw: super::Box3i,
        order: u32,
        comps: usize,
        mac: bool,
        get: impl Fn([i32; 3], &mut [f64; 4]),
        constant: impl Fn(usize) -> Option<[f64; 4]>,
    ) -> BlockStats {
        Self::scan(dw, order, comps, mac, get, None::<fn([i32; 3], &mut [f64; 4])>, constant)
    }

    /// Scans every block; `get2`, when given, reports a second sample per
    /// voxel (the high faces of a MAC cell).
    fn scan(
        dw: super::Box3i,
        order: u32,
        comps: usize,
        mac: bool,
        get: impl Fn([i32; 3], &mut [f64; 4]),
        get2: Option<impl Fn([i32; 3], &mut [f64; 4])>,
        constant: impl Fn(usize) -> Option<[f64; 4]>,
    ) -> BlockStats {
        let size = dw.size().unwrap_or([1, 1, 1]);
        let bs = 1i64 << order;
        let res = size.map(|s| s.div_ceil(bs as u64) as u32);
        let r = res.map(|v| v as usize);
        let nb = r[0] * r[1] * r[2];
        let vector = comps == 3;
        let mut scan = BlockScan::<4> { interior: vec![Range::EMPTY; nb], shell: vec![Range::EMPTY; nb] };
        let mut v = [0.0f64; 4];
        for bk in 0..r[2] {
            for bj in 0..r[1] {
                for bi in 0..r[0] {
                    let b = (bk * r[1] + bj) * r[0] + bi;
                    if let Some(mut e) = constant(b) {
                        if vector {
                            e[3] = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
                        }
                        scan.interior[b].add(&e);
                        scan.shell[b].add(&e);
                        continue;
                    }
                    let lo = [bi, bj, bk].map(|x| x as i64 * bs);
                    let hi = [0, 1, 2].map(|a| (lo[a] + bs).min(size[a] as i64) - 1);
                    let base = dw.min.map(i64::from);
                    for k in lo[2]..=hi[2] {
                        for j in lo[1]..=hi[1] {
                            for i in lo[0]..=hi[0] {
                                let ijk = [(base[0] + i) as i32, (base[1] + j) as i32, (base[2] + k) as i32];
                                let on_shell = i == lo[0]
                                    || i == hi[0]
                                    || j == lo[1]
                                    || j == hi[1]
                                    || k == lo[2]
                                    || k == hi[2];
                                for pass in 0..2 {
                                    match (pass, &get2) {
                                        (0, _) => get(ijk, &mut v),
                                        (_, Some(g)) => g(ijk, &mut v),
                                        (_, None) => break,
                                    }
                                    if vector {
                                        v[3] = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                                    }
                                    scan.interior[b].add(&v);
                                    if on_shell {
                                        scan.shell[b].add(&v);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        let channels = if vector { 4 } else { 1 };
        let mut min = vec![0.0f32; nb * channels];
        let mut max = vec![0.0f32; nb * channels];
        for bk in 0..r[2] {
            for bj in 0..r[1] {
                for bi in 0..r[0] {
                    let b = (bk * r[1] + bj) * r[0] + bi;
                    let mut acc = scan.interior[b];
                    for dk in -1i64..=1 {
                        for dj in -1i64..=1 {
                            for di in -1i64..=1 {
                                let n = [bi as i64 + di, bj as i64 + dj, bk as i64 + dk];
                                if (0..3).any(|a| n[a] < 0 || n[a] >= r[a] as i64) {
                                    continue;
                                }
                                let nb_idx = ((n[2] as usize * r[1]) + n[1] as usize) * r[0] + n[0] as usize;
                                acc.union(&scan.shell[nb_idx]);
                            }
                        }
                    }
                    for c in 0..channels {
                        let (mut lo, mut hi) = (acc.lo[c], acc.hi[c]);
                        if vector && c == 3 {
                            lo = length_lower_bound(&acc);
                            if mac {
                                hi = length_upper_bound(&acc);
                            }
                        }
                        if lo > hi {
                            // Every voxel was NaN: no information.
                            lo = f64::NEG_INFINITY;
                            hi = f64::INFINITY;
                        }
                        min[b * channels + c] = widen_down(lo);
                        max[b * channels + c] = widen_up(hi);
                    }
                }
            }
        }
        BlockStats { order, res, origin: dw.min, channels, min, max }
    }

    /// log2 of the block side in voxels.
    pub fn order(&self) -> u32 {
        self.order
    }

    /// Blocks per axis.
    pub fn res(&self) -> [u32; 3] {
        self.res
    }

    /// Voxel coordinate of block (0, 0, 0)'s min corner (the data window's
    /// min).
    pub fn origin(&self) -> [i32; 3] {
        self.origin
    }

    /// 1 for scalar fields, 4 (x, y, z, length) for vector fields.
    pub fn channels(&self) -> usize {
        self.channels
    }

    pub fn block_count(&self) -> usize {
        self.res.iter().map(|&r| r as usize).product()
    }

    /// Flat index of block `b`, if inside the grid.
    pub fn block_index(&self, b: [u32; 3]) -> Option<usize> {
        if (0..3).any(|a| b[a] >= self.res[a]) {
            return None;
        }
        Some((b[2] as usize * self.res[1] as usize + b[1] as usize) * self.res[0] as usize + b[0] as usize)
    }

    /// The block containing voxel `ijk`, if inside the data window's blocks.
    pub fn block_of_voxel(&self, ijk: [i32; 3]) -> Option<[u32; 3]> {
        let mut b = [0u32; 3];
        for a in 0..3 {
            let rel = i64::from(ijk[a]) - i64::from(self.origin[a]);
            if rel < 0 {
                return None;
            }
            let q = rel >> self.order;
            if q >= i64::from(self.res[a]) {
                return None;
            }
            b[a] = q as u32;
        }
        Some(b)
    }

    /// (lower, upper) bound of `channel` over block `index`.
    pub fn range(&self, index: usize, channel: usize) -> (f32, f32) {
        let i = index * self.channels + channel.min(self.channels - 1);
        (self.min[i], self.max[i])
    }

    /// The magnitude channel: the value for scalars, the length for vectors.
    pub fn magnitude_range(&self, index: usize) -> (f32, f32) {
        self.range(index, self.channels - 1)
    }

    /// Bounds of `channel` over the whole field.
    pub fn global_range(&self, channel: usize) -> (f32, f32) {
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for b in 0..self.block_count() {
            let (l, h) = self.range(b, channel);
            lo = lo.min(l);
            hi = hi.max(h);
        }
        (lo, hi)
    }

    pub fn memory_bytes(&self) -> usize {
        (self.min.len() + self.max.len()) * 4
    }
}

fn length_lower_bound(r: &Range<4>) -> f64 {
    let mut s = 0.0;
    for c in 0..3 {
        let d = if r.lo[c] > 0.0 {
            r.lo[c]
        } else if r.hi[c] < 0.0 {
            -r.hi[c]
        } else {
            0.0
        };
        s += d * d;
    }
    s.sqrt()
}

fn length_upper_bound(r: &Range<4>) -> f64 {
    let mut s = 0.0;
    for c in 0..3 {
        let m = r.lo[c].abs().max(r.hi[c].abs());
        s += m * m;
    }
    s.sqrt()
}

/// `x` rounded to f32 and moved down by a relative 2^-20 (a few ulps).
fn widen_down(x: f64) -> f32 {
    if !x.is_finite() {
        return x as f32;
    }
    (x - x.abs() * 1e-6 - f64::from(f32::MIN_POSITIVE)) as f32
}

fn widen_up(x: f64) -> f32 {
    if !x.is_finite() {
        return x as f32;
    }
    (x + x.abs() * 1e-6 + f64::from(f32::MIN_POSITIVE)) as f32
}
