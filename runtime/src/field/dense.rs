//! Dense fields: every voxel of the data window stored, x fastest, vector
//! components interleaved (Field3D's `DenseField` memory and file order:
//! `index = ((k - k0) * ny + (j - j0)) * nx + (i - i0)`, times components).

use glam::Vec3;

use super::{Box3i, FieldError, Interp, Precision, Scalar, Voxels, reconstruct, widen};
use crate::with_voxels;

/// A dense scalar or 3-vector field.
#[derive(Debug, Clone)]
pub struct DenseField {
    pub extents: Box3i,
    pub data_window: Box3i,
    components: usize,
    /// Voxels per axis of the data window.
    size: [usize; 3],
    voxels: Voxels,
}

impl DenseField {
    /// A field of zeros.
    pub fn zeros(
        extents: Box3i,
        data_window: Box3i,
        components: usize,
        precision: Precision,
    ) -> Result<DenseField, FieldError> {
        let n = Self::component_count(data_window, components)?;
        Self::from_voxels(extents, data_window, components, Voxels::zeros(precision, n)?)
    }

    /// Number of components a dense field over `data_window` holds.
    pub fn component_count(data_window: Box3i, components: usize) -> Result<u64, FieldError> {
        if components != 1 && components != 3 {
            return Err(FieldError(format!("a field has 1 or 3 components, not {components}")));
        }
        let n = data_window.voxel_count()?;
        Ok(n * components as u64)
    }

    /// A field over existing voxels (x fastest, components interleaved).
    pub fn from_voxels(
        extents: Box3i,
        data_window: Box3i,
        components: usize,
        voxels: Voxels,
    ) -> Result<DenseField, FieldError> {
        extents.size()?;
        let n = Self::component_count(data_window, components)?;
        if voxels.len() as u64 != n {
            return Err(FieldError(format!(
                "dense field over {:?}..{:?} with {components} components needs {n} values, got {}",
                data_window.min,
                data_window.max,
                voxels.len()
            )));
        }
        let s = data_window.size()?;
        Ok(DenseField {
            extents,
            data_window,
            components,
            size: [s[0] as usize, s[1] as usize, s[2] as usize],
            voxels,
        })
    }

    pub fn components(&self) -> usize {
        self.components
    }

    pub fn precision(&self) -> Precision {
        self.voxels.precision()
    }

    pub fn voxels(&self) -> &Voxels {
        &self.voxels
    }

    pub fn memory_bytes(&self) -> usize {
        self.voxels.bytes() + std::mem::size_of::<DenseField>()
    }

    /// Flat index of component 0 of voxel `ijk`, which must be inside the
    /// data window.
    #[inline]
    fn index(&self, ijk: [i32; 3]) -> usize {
        let i = (ijk[0] - self.data_window.min[0]) as usize;
        let j = (ijk[1] - self.data_window.min[1]) as usize;
        let k = (ijk[2] - self.data_window.min[2]) as usize;
        ((k * self.size[1] + j) * self.size[0] + i) * self.components
    }

    #[inline]
    fn clamp(&self, ijk: [i32; 3]) -> [i32; 3] {
        let dw = &self.data_window;
        [
            ijk[0].clamp(dw.min[0], dw.max[0]),
            ijk[1].clamp(dw.min[1], dw.max[1]),
            ijk[2].clamp(dw.min[2], dw.max[2]),
        ]
    }

    /// Component `c` of voxel `ijk` (clamped to the data window).
    pub fn voxel_f64(&self, ijk: [i32; 3], c: usize) -> f64 {
        let idx = self.index(self.clamp(ijk)) + c.min(self.components - 1);
        self.voxels.get_f64(idx)
    }

    /// Sets component `c` of voxel `ijk`; `ijk` must be in the data window.
    pub fn set_voxel(&mut self, ijk: [i32; 3], c: usize, value: f64) -> Result<(), FieldError> {
        if !self.data_window.contains(ijk) || c >= self.components {
            return Err(FieldError(format!(
                "voxel {ijk:?} component {c} is outside the data window {:?}..{:?}",
                self.data_window.min, self.data_window.max
            )));
        }
        let idx = self.index(ijk) + c;
        self.voxels.set_f64(idx, value);
        Ok(())
    }

    /// Samples at voxel-space `p`.
    pub fn sample(&self, p: Vec3, interp: Interp) -> [f32; 3] {
        with_voxels!(&self.voxels, v => self.sample_typed(v, p, interp))
    }

    fn sample_typed<T: Scalar>(&self, v: &[T], p: Vec3, interp: Interp) -> [f32; 3] {
        let dw = &self.data_window;
        if self.components == 1 {
            let r = reconstruct::<1>(p, [0.5; 3], dw.min, dw.max, interp, |i, j, k, out| {
                out[0] = v[self.index([i, j, k])].to_f32();
            });
            widen(&r, 1)
        } else {
            reconstruct::<3>(p, [0.5; 3], dw.min, dw.max, interp, |i, j, k, out| {
                let b = self.index([i, j, k]);
                out[0] = v[b].to_f32();
                out[1] = v[b + 1].to_f32();
                out[2] = v[b + 2].to_f32();
            })
        }
    }
}
