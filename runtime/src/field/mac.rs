//! MAC (staggered) vector fields: u, v and w live on the faces of the cells,
//! as in Field3D's `MACField`.
//!
//! Conventions: for a data window of `nx * ny * nz` cells, `u` has
//! `(nx + 1) * ny * nz` samples, the sample `(i, j, k)` of `u` sitting at
//! voxel-space position `(i, j + 0.5, k + 0.5)` with `i` running from
//! `data_window.min.x` to `data_window.max.x + 1` (the cell's low and high x
//! faces). `v` and `w` likewise on y and z. Each array is stored x fastest.
//! Sampling reconstructs each component on its own grid; the value of a cell
//! (its centre) is the mean of its two faces.

use glam::Vec3;

use super::{Box3i, FieldError, Interp, Precision, Scalar, Voxels, reconstruct};
use crate::with_voxels;

/// A staggered 3-vector field.
#[derive(Debug, Clone)]
pub struct MacField {
    pub extents: Box3i,
    pub data_window: Box3i,
    /// Cells per axis.
    size: [usize; 3],
    comps: [Voxels; 3],
}

impl MacField {
    /// Samples per axis of face component `c` for a data window of `size`
    /// cells.
    pub fn face_res(size: [u64; 3], c: usize) -> [u64; 3] {
        let mut r = size;
        r[c] += 1;
        r
    }

    /// Number of samples of component `c`, checked against the caps.
    pub fn face_count(data_window: Box3i, c: usize) -> Result<u64, FieldError> {
        data_window.voxel_count()?;
        let r = Self::face_res(data_window.size()?, c);
        let n = r[0]
            .checked_mul(r[1])
            .and_then(|v| v.checked_mul(r[2]))
            .ok_or_else(|| FieldError("MAC face count overflows".into()))?;
        Ok(n)
    }

    pub fn zeros(extents: Box3i, data_window: Box3i, precision: Precision) -> Result<MacField, FieldError> {
        let mk = |c| Voxels::zeros(precision, Self::face_count(data_window, c)?);
        Self::from_components(extents, data_window, [mk(0)?, mk(1)?, mk(2)?])
    }

    pub fn from_components(
        extents: Box3i,
        data_window: Box3i,
        comps: [Voxels; 3],
    ) -> Result<MacField, FieldError> {
        extents.size()?;
        let p = comps[0].precision();
        for (c, v) in comps.iter().enumerate() {
            let n = Self::face_count(data_window, c)?;
            if v.len() as u64 != n {
                return Err(FieldError(format!(
                    "MAC component {} needs {n} values, got {}",
                    ["u", "v", "w"][c],
                    v.len()
                )));
            }
            if v.precision() != p {
                return Err(FieldError("MAC components differ in precision".into()));
            }
        }
        let s = data_window.size()?;
        Ok(MacField { extents, data_window, size: s.map(|v| v as usize), comps })
    }

    pub fn precision(&self) -> Precision {
        self.comps[0].precision()
    }

    /// The face samples of component `c` (0 = u, 1 = v, 2 = w).
    pub fn component(&self, c: usize) -> &Voxels {
        &self.comps[c]
    }

    pub fn memory_bytes(&self) -> usize {
        self.comps.iter().map(Voxels::bytes).sum::<usize>() + std::mem::size_of::<MacField>()
    }

    /// Index of face sample `ijk` of component `c` (ijk already clamped to
    /// the component's range).
    #[inline]
    fn face_index(&self, c: usize, ijk: [i32; 3]) -> usize {
        let mut r = self.size;
        r[c] += 1;
        let i = (ijk[0] - self.data_window.min[0]) as usize;
        let j = (ijk[1] - self.data_window.min[1]) as usize;
        let k = (ijk[2] - self.data_window.min[2]) as usize;
        (k * r[1] + j) * r[0] + i
    }

    /// Inclusive sample range of component `c`.
    fn face_range(&self, c: usize) -> ([i32; 3], [i32; 3]) {
        let mut hi = self.data_window.max;
        hi[c] += 1;
        (self.data_window.min, hi)
    }

    /// Face sample `ijk` of component `c` (clamped), exact.
    pub fn face_f64(&self, c: usize, ijk: [i32; 3]) -> f64 {
        let (lo, hi) = self.face_range(c);
        let ijk = [0, 1, 2].map(|a| ijk[a].clamp(lo[a], hi[a]));
        self.comps[c].get_f64(self.face_index(c, ijk))
    }

    /// Sets face sample `ijk` of component `c`.
    pub fn set_face(&mut self, c: usize, ijk: [i32; 3], value: f64) -> Result<(), FieldError> {
        let (lo, hi) = self.face_range(c.min(2));
        if c > 2 || (0..3).any(|a| ijk[a] < lo[a] || ijk[a] > hi[a]) {
            return Err(FieldError(format!("face {ijk:?} of component {c} is outside the MAC grid")));
        }
        let idx = self.face_index(c, ijk);
        self.comps[c].set_f64(idx, value);
        Ok(())
    }

    /// Component `c` at the centre of cell `ijk` (clamped): the mean of the
    /// cell's two faces on axis `c`.
    pub fn cell_f64(&self, ijk: [i32; 3], c: usize) -> f64 {
        let c = c.min(2);
        let dw = &self.data_window;
        let ijk = [0, 1, 2].map(|a| ijk[a].clamp(dw.min[a], dw.max[a]));
        let mut hi = ijk;
        hi[c] += 1;
        0.5 * (self.face_f64(c, ijk) + self.face_f64(c, hi))
    }

    /// Samples at voxel-space `p`, each component on its staggered grid.
    pub fn sample(&self, p: Vec3, interp: Interp) -> [f32; 3] {
        let mut out = [0.0f32; 3];
        for (c, o) in out.iter_mut().enumerate() {
            *o = with_voxels!(&self.comps[c], v => self.sample_comp(c, v, p, interp));
        }
        out
    }

    fn sample_comp<T: Scalar>(&self, c: usize, v: &[T], p: Vec3, interp: Interp) -> f32 {
        let (lo, hi) = self.face_range(c);
        let mut offset = [0.5f32; 3];
        offset[c] = 0.0;
        reconstruct::<1>(p, offset, lo, hi, interp, |i, j, k, out| {
            out[0] = v[self.face_index(c, [i, j, k])].to_f32();
        })[0]
    }
}
