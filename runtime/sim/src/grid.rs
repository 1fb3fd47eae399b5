//! Storage of the solver: cell-centred and face-centred (MAC) arrays, the
//! active box, trilinear sampling and deterministic parallel loops.
//!
//! Conventions (grid units: one cell = 1):
//! - A cell array has `n` elements per axis; element `(i, j, k)` sits at
//!   `(i + 0.5, j + 0.5, k + 0.5)`. The face array of axis `a` has one more
//!   element along `a`, and its element `(i, j, k)` sits on the cell's low
//!   face: offset 0 along `a`, 0.5 along the others.
//! - Index `i + n0 * (j + n1 * k)`: x fastest, z slowest, so a z slice is a
//!   contiguous run and loops parallelise over z slices with disjoint writes.
//! - Sampling clamps to the array's edge (open boundaries read the edge value,
//!   which the active box keeps at zero).
//!
//! Determinism: every parallel loop writes each element from one task and
//! reads only inputs that no task writes; reductions ([`sum_slices`]) sum
//! per-slice partials in slice order, so results do not depend on the number
//! of threads.

use rayon::prelude::*;

/// A box of cells `lo..hi` per axis (half-open).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct CellBox {
    pub lo: [usize; 3],
    pub hi: [usize; 3],
}

impl CellBox {
    pub fn new(lo: [usize; 3], hi: [usize; 3]) -> CellBox {
        CellBox { lo, hi }
    }

    pub fn size(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| self.hi[a].saturating_sub(self.lo[a]))
    }

    pub fn cells(&self) -> usize {
        self.size().iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.cells() == 0
    }

    /// The smallest box holding both.
    pub fn union(&self, o: &CellBox) -> CellBox {
        if self.is_empty() {
            return *o;
        }
        if o.is_empty() {
            return *self;
        }
        CellBox {
            lo: [0, 1, 2].map(|a| self.lo[a].min(o.lo[a])),
            hi: [0, 1, 2].map(|a| self.hi[a].max(o.hi[a])),
        }
    }

    /// Grown by `margin` cells, then rounded out to multiples of `align`
    /// and clipped to `0..n` (a multiple of `align`, so the result stays
    /// aligned).
    pub fn grown_aligned(&self, margin: usize, align: usize, n: [usize; 3]) -> CellBox {
        let lo = [0, 1, 2].map(|a| (self.lo[a].saturating_sub(margin) / align) * align);
        let hi = [0, 1, 2].map(|a| ((self.hi[a] + margin).div_ceil(align) * align).min(n[a]));
        CellBox { lo, hi }
    }
}

/// A scalar array on cells or on the faces of one axis.
#[derive(Clone, Debug)]
pub struct Array3 {
    pub n: [usize; 3],
    /// Position of element (0, 0, 0) in grid units.
    pub offset: [f32; 3],
    pub data: Vec<f32>,
}

impl Array3 {
    /// A cell array of `n` cells, zero.
    pub fn cells(n: [usize; 3]) -> Array3 {
        Array3 { n, offset: [0.5; 3], data: vec![0.0; n[0] * n[1] * n[2]] }
    }

    /// The face array of `axis` for `n` cells, zero.
    pub fn faces(n: [usize; 3], axis: usize) -> Array3 {
        let mut m = n;
        m[axis] += 1;
        let mut offset = [0.5; 3];
        offset[axis] = 0.0;
        Array3 { n: m, offset, data: vec![0.0; m[0] * m[1] * m[2]] }
    }

    #[inline]
    pub fn idx(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }

    #[inline]
    pub fn at(&self, i: usize, j: usize, k: usize) -> f32 {
        self.data[self.idx(i, j, k)]
    }

    /// Elements per z slice.
    pub fn slice_len(&self) -> usize {
        self.n[0] * self.n[1]
    }

    pub fn fill(&mut self, v: f32) {
        self.data.iter_mut().for_each(|x| *x = v);
    }

    /// Flat index of the stencil's low corner, the strides to its
    /// neighbours and the weights, at `p` (grid units), clamped to the array.
    #[inline(always)]
    fn stencil(&self, p: [f32; 3]) -> (usize, [usize; 3], [f32; 3]) {
        let mut base = [0usize; 3];
        let mut w = [0.0f32; 3];
        for a in 0..3 {
            let max = (self.n[a] - 1) as f32;
            let x = (p[a] - self.offset[a]).clamp(0.0, max);
            // `x` is in [0, n - 1], so truncation is the floor (and no libm
            // call); the last element takes weight 1 at index n - 2.
            let b = (x as usize).min(self.n[a].saturating_sub(2));
            base[a] = b;
            w[a] = x - b as f32;
        }
        let stride = [
            usize::from(self.n[0] > 1),
            if self.n[1] > 1 { self.n[0] } else { 0 },
            if self.n[2] > 1 { self.n[0] * self.n[1] } else { 0 },
        ];
        (self.idx(base[0], base[1], base[2]), stride, w)
    }

    #[inline(always)]
    fn corners(&self, i0: usize, s: [usize; 3]) -> [f32; 8] {
        let d = &self.data;
        [
            d[i0],
            d[i0 + s[0]],
            d[i0 + s[1]],
            d[i0 + s[1] + s[0]],
            d[i0 + s[2]],
            d[i0 + s[2] + s[0]],
            d[i0 + s[2] + s[1]],
            d[i0 + s[2] + s[1] + s[0]],
        ]
    }

    #[inline(always)]
    fn lerp8(c: &[f32; 8], w: [f32; 3]) -> f32 {
        let x0 = c[0] + (c[1] - c[0]) * w[0];
        let x1 = c[2] + (c[3] - c[2]) * w[0];
        let x2 = c[4] + (c[5] - c[4]) * w[0];
        let x3 = c[6] + (c[7] - c[6]) * w[0];
        let y0 = x0 + (x1 - x0) * w[1];
        let y1 = x2 + (x3 - x2) * w[1];
        y0 + (y1 - y0) * w[2]
    }

    /// Trilinear value at `p` (grid units).
    #[inline]
    pub fn sample(&self, p: [f32; 3]) -> f32 {
        let (i0, s, w) = self.stencil(p);
        Array3::lerp8(&self.corners(i0, s), w)
    }

    /// Trilinear value at `p` and the minimum and maximum of its 8 stencil
    /// values (MacCormack's clamp).
    #[inline]
    pub fn sample_bounds(&self, p: [f32; 3]) -> (f32, f32, f32) {
        let (i0, s, w) = self.stencil(p);
        let c = self.corners(i0, s);
        let (mut lo, mut hi) = (c[0], c[0]);
        for &x in &c[1..] {
            lo = lo.min(x);
            hi = hi.max(x);
        }
        (Array3::lerp8(&c, w), lo, hi)
    }
}

/// The three face arrays of a MAC velocity field, in world units per second.
#[derive(Clone, Debug)]
pub struct Velocity {
    pub c: [Array3; 3],
}

impl Velocity {
    pub fn new(n: [usize; 3]) -> Velocity {
        Velocity { c: [Array3::faces(n, 0), Array3::faces(n, 1), Array3::faces(n, 2)] }
    }

    /// Velocity at `p` (grid units), world units per second.
    #[inline]
    pub fn sample(&self, p: [f32; 3]) -> [f32; 3] {
        [self.c[0].sample(p), self.c[1].sample(p), self.c[2].sample(p)]
    }

    /// The net outflow of cell `(i, j, k)` (world units per second; its
    /// divergence times the cell size).
    #[inline]
    pub fn outflow(&self, i: usize, j: usize, k: usize) -> f32 {
        let [u, v, w] = &self.c;
        u.at(i + 1, j, k) - u.at(i, j, k) + v.at(i, j + 1, k) - v.at(i, j, k) + w.at(i, j, k + 1)
            - w.at(i, j, k)
    }

    /// The velocity at cell `(i, j, k)`'s centre: the mean of its faces.
    #[inline]
    pub fn at_cell(&self, i: usize, j: usize, k: usize) -> [f32; 3] {
        let [u, v, w] = &self.c;
        [
            0.5 * (u.at(i, j, k) + u.at(i + 1, j, k)),
            0.5 * (v.at(i, j, k) + v.at(i, j + 1, k)),
            0.5 * (w.at(i, j, k) + w.at(i, j, k + 1)),
        ]
    }
}

/// Runs `f(k, slice)` for each z slice `k` in `k0..k1` of `a`, in parallel;
/// `slice` is slice `k`'s elements.
pub fn for_slices(a: &mut Array3, k0: usize, k1: usize, f: impl Fn(usize, &mut [f32]) + Sync + Send) {
    let len = a.slice_len();
    a.data[k0 * len..k1 * len].par_chunks_mut(len).enumerate().for_each(|(dk, s)| f(k0 + dk, s));
}

/// `sum over k in k0..k1 of f(k)`, with the per-slice partials computed in
/// parallel and added in slice order (the same result at any thread count).
pub fn sum_slices(k0: usize, k1: usize, f: impl Fn(usize) -> f64 + Sync + Send) -> f64 {
    let parts: Vec<f64> = (k0..k1).into_par_iter().map(f).collect();
    parts.iter().sum()
}

/// `max over k in k0..k1 of f(k)` (order-independent).
pub fn max_slices(k0: usize, k1: usize, f: impl Fn(usize) -> f64 + Sync + Send) -> f64 {
    let parts: Vec<f64> = (k0..k1).into_par_iter().map(f).collect();
    parts.iter().fold(0.0, |a, &b| a.max(b))
}

/// A pointer to an array that parallel tasks write at disjoint indices
/// (red-black Gauss-Seidel updates one colour while reading the other).
#[derive(Copy, Clone)]
pub struct SharedMut(*mut f32, usize);

// SAFETY: users write disjoint indices from different tasks and read only
// indices no task writes in the same pass (see `SharedMut::new`).
unsafe impl Send for SharedMut {}
unsafe impl Sync for SharedMut {}

impl SharedMut {
    /// # Safety
    /// For the lifetime of the copies, tasks must write disjoint indices and
    /// must not read an index another task writes.
    pub unsafe fn new(s: &mut [f32]) -> SharedMut {
        SharedMut(s.as_mut_ptr(), s.len())
    }
    #[inline]
    pub fn get(&self, i: usize) -> f32 {
        assert!(i < self.1);
        // SAFETY: in bounds; no concurrent write to `i` (contract of `new`).
        unsafe { *self.0.add(i) }
    }
    #[inline]
    pub fn set(&self, i: usize, v: f32) {
        assert!(i < self.1);
        // SAFETY: in bounds; only this task writes `i` (contract of `new`).
        unsafe { *self.0.add(i) = v }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trilinear_reproduces_linear_functions() {
        let mut a = Array3::cells([5, 4, 3]);
        for k in 0..3 {
            for j in 0..4 {
                for i in 0..5 {
                    let idx = a.idx(i, j, k);
                    a.data[idx] = 1.0 + 2.0 * (i as f32 + 0.5) - (j as f32 + 0.5) + 0.5 * (k as f32 + 0.5);
                }
            }
        }
        for p in [[1.3, 2.2, 1.7], [0.5, 0.5, 0.5], [4.5, 3.5, 2.5], [2.0, 1.0, 2.0]] {
            let want = 1.0 + 2.0 * p[0] - p[1] + 0.5 * p[2];
            assert!((a.sample(p) - want).abs() < 1e-5, "{p:?}");
        }
        // Clamped outside.
        assert_eq!(a.sample([-3.0, 0.5, 0.5]), a.sample([0.5, 0.5, 0.5]));
        let (_, lo, hi) = a.sample_bounds([1.3, 2.2, 1.7]);
        assert!(lo <= a.sample([1.3, 2.2, 1.7]) && a.sample([1.3, 2.2, 1.7]) <= hi);
    }

    #[test]
    fn aligned_growth_stays_in_the_domain() {
        let b = CellBox::new([20, 0, 30], [40, 10, 33]);
        let g = b.grown_aligned(4, 16, [64, 64, 48]);
        assert_eq!(g, CellBox::new([16, 0, 16], [48, 16, 48]));
    }
}
