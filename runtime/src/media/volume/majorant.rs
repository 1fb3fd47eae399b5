//! Majorants of shaded volumes: upper bounds of the extinction along rays,
//! built once per volume so that empty space costs no shader call.
//!
//! Two kinds:
//!
//! - **Field-driven** ([`FieldMajorant`]): the *driver* field (the field
//!   bound to `density` if any, else the first bound field) is walked with
//!   the existing traversal (`crate::traversal`: grid DDA, kd-tree for
//!   frustum buffers), whose segments carry an upper bound `m` of the
//!   field. The field bound becomes an extinction bound through a table
//!   `f(m)`, made by evaluating the shader with the driver field's value at
//!   levels `m_k = k M / K` (`M` the field's global bound, `K` =
//!   [`LEVELS`]) and every other bound field at its global bound, taking
//!   the largest result over [`probe_points`] (the centre of the volume
//!   and `CELL_SAMPLES` stratified jittered points over it), so a shader whose
//!   extinction varies with position (noise breakup) is bounded by what
//!   those points show rather than by one point's luck. **Assumption**
//!   (documented for TDs): the extinction is non-decreasing in the bound
//!   field values and does not grow with position beyond what the probe
//!   points show; the driver field's support contains the extinction's
//!   support. A shader that breaks this (e.g. multiplies density by a
//!   noise whose peaks the probes miss) has samples above their majorant,
//!   which the integrator counts and reports; the user knob
//!   `majorant_scale` (default 1) multiplies every majorant to fix it.
//!   The table is a running maximum over the levels (so it is monotone even
//!   where the shader is not), and a segment uses the level at or above its
//!   `m`.
//! - **Procedural** ([`GridMajorant`]): volumes without fields get a coarse
//!   grid ([`GRID_RES`]^3 cells) over their region's bounding box; each
//!   cell holds the largest `max_c sigma_t,c` of [`CELL_SAMPLES`] jittered
//!   stratified shader evaluations in the cell times a safety factor
//!   (default [`DEFAULT_SAFETY`], times `majorant_scale`). Rays walk it with
//!   the grid DDA. A cell where every evaluation gave zero extinction is
//!   empty; features thinner than the sampling are missed there (the price
//!   of a bound by sampling; raise the safety factor or use fields for
//!   such shaders).
//!
//! Either way the segments have `sigma_ctrl = 0` and `residual_maj =
//! RATIO_TRACKING_FACTOR * sigma_maj`: transmittance is plain ratio
//! tracking with a majorant 1.5 times the free-flight one. Ratio tracking with
//! majorant `mu` has `E[T^2] = exp(-int (2 sigma - sigma^2 / mu))`, so a
//! larger `mu` lowers the variance of shadow-ray transmittance (at `mu =
//! sigma` the estimator is as noisy as a binary one); a factor above 1
//! trades more shadow-ray shader calls for that, as in production
//! renderers that ratio-track against a loose majorant. Measured once on cloud64
//! (multiple scattering, 64 spp, one seed): 27.5M shader calls instead of
//! 16.5M, RMSE 0.0588 instead of 0.0609 (within noise of each other).
//! Measured again (issue 7; cloud64 multiple scattering, 64 spp, every
//! fourth pixel, analog free flights): factor 2 gives RMSE 0.0583 for
//! 6.9M shader calls; factor 4 0.0557 for 12.3M (efficiency 1/(RMSE^2
//! calls) 0.62x of factor 2's); a majorant floor at the global 20
//! (Mitsuba's choice) 0.0585 for 7.8M; even averaging 8 shadow estimates
//! (shadow noise nearly gone) only reaches 0.0542 for 42M. Shadow-ray
//! noise is a small part of the error. Measured again once the majorants
//! were bounded from the voxels at 4^3 (issue 15; cloud64 at 16 spp, two
//! seeds, efficiency 1/(RMSE^2 CPU seconds)): factor 1 gives 91-92 with
//! multiple scattering and 6255-6447 with single, 1.5 89-93 and
//! 6808-7082, 2 83-84 and 6904-7131. So the factor is 1.5: 10% more
//! efficient than 2 with multiple scattering, within noise of it with
//! single.

// `!(x > 0.0)` is deliberate: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::ops::ControlFlow;

use glam::Vec3;

use crate::field::{Box3i, Mapping};
use crate::geometry::Aabb;
use crate::math::{Rgb, mix64};
use crate::media::MajorantSegment;
use crate::traversal::{self, BlockGrid, GridTraversal, Traversal, TraversalOptions};

/// Levels of the field-bound -> extinction-bound table.
pub const LEVELS: usize = 256;
/// Cells per axis of a procedural volume's majorant grid.
pub const GRID_RES: u32 = 16;
/// Jittered evaluations per cell of the procedural grid (3^3 strata), and
/// probe points of the field-driven table besides the centre.
pub const CELL_SAMPLES: u32 = STRATA * STRATA * STRATA;
/// `residual_maj / sigma_maj` of shaded segments (see the module docs).
pub const RATIO_TRACKING_FACTOR: f32 = 1.5;
/// Default safety factor of the procedural grid.
pub const DEFAULT_SAFETY: f32 = 1.5;
/// Strata per axis of every jittered point set here (`CELL_SAMPLES` =
/// `STRATA`^3).
const STRATA: u32 = 3;

/// Point `s` (< `CELL_SAMPLES`) of cell `cell` of a `cells`^3 grid over
/// `bounds`: jittered within the `s`-th of the cell's `STRATA`^3 strata by
/// the hash `h` (16 bits an axis).
fn stratum_point(bounds: Aabb, cells: u32, cell: [u32; 3], s: u32, h: u64) -> Vec3 {
    let st = [s % STRATA, (s / STRATA) % STRATA, s / (STRATA * STRATA)];
    let size = bounds.max - bounds.min;
    Vec3::from_array(std::array::from_fn(|a| {
        let jit = ((h >> (16 * a)) & 0xffff) as f32 / 65536.0;
        let f = (cell[a] as f32 + (st[a] as f32 + jit) / STRATA as f32) / cells as f32;
        bounds.min[a] + size[a] * f
    }))
}

/// Where the field-driven table evaluates the shader: the centre of
/// `bounds`, then `CELL_SAMPLES` stratified jittered points over it (a
/// fixed hash, so loading is deterministic).
pub fn probe_points(bounds: Aabb) -> Vec<Vec3> {
    let mut out = vec![bounds.centroid()];
    out.extend((0..CELL_SAMPLES).map(|s| stratum_point(bounds, 1, [0; 3], s, mix64(0x9e37 + u64::from(s)))));
    out
}

/// Largest occupancy grid [`occupancy_order`] builds, in blocks (32 MiB
/// of majorants).
pub const MAX_OCCUPANCY_BLOCKS: u64 = 1 << 22;

/// The block order of a driver field's occupancy grid: 4^3 voxels where
/// the grid stays within [`MAX_OCCUPANCY_BLOCKS`], else 8^3, else `None`
/// (the field's own blocks). The field's own 8^3 or 16^3 blocks bound a
/// cloud loosely: on cloud64 (multiple scattering) free flights made 9.5
/// null collisions per real one with them, 2.5 with 8^3 blocks bounded
/// from the voxels and 1.3 with 4^3 (2^3: 0.8, but the DDA's extra steps
/// cost more than the evaluations they save), and a camera path's medium
/// evaluations fell from 15.4 to 5.5.
pub fn occupancy_order(field: &crate::field::Field) -> Option<u32> {
    let size = field.data_window().size().ok()?;
    (2..=3).find(|&order| {
        let bs = 1u64 << order;
        size.iter().map(|&s| s.div_ceil(bs)).product::<u64>() <= MAX_OCCUPANCY_BLOCKS
    })
}

/// A field traversal and its bound-to-extinction table.
#[derive(Debug, Clone)]
pub struct FieldMajorant {
    pub traversal: Traversal,
    /// Global bound `M` of the driver field.
    pub field_max: f64,
    /// `table[k]` bounds the extinction for driver values in
    /// `[0, k M / LEVELS]` (already times `majorant_scale`).
    pub table: Vec<f32>,
}

impl FieldMajorant {
    /// Extinction bound for a segment whose field bound is `m`.
    pub fn bound(&self, m: f64) -> f32 {
        if !(m > 0.0) {
            return if m.is_nan() { f32::INFINITY } else { 0.0 };
        }
        if !(self.field_max > 0.0) {
            return 0.0;
        }
        let x = m / self.field_max * LEVELS as f64;
        if x <= LEVELS as f64 {
            self.table[(x.ceil() as usize).min(LEVELS)]
        } else {
            // Above the global bound (cannot happen with one field's own
            // statistics): extrapolate linearly, the natural guess.
            (self.table[LEVELS] as f64 * x / LEVELS as f64) as f32
        }
    }

    /// Calls `f` with each segment of `ray` in `[tmin, tmax]` in order,
    /// until it breaks.
    pub fn walk(
        &self,
        ray: &traversal::Ray,
        tmin: f64,
        tmax: f64,
        f: &mut dyn FnMut(MajorantSegment) -> ControlFlow<()>,
    ) {
        walk_shaded(&self.traversal, ray, tmin, tmax, |m| self.bound(m), f);
    }
}

/// A coarse majorant grid over a procedural volume's bounding box.
#[derive(Debug, Clone)]
pub struct GridMajorant {
    pub traversal: Traversal,
}

impl GridMajorant {
    /// Builds the grid over `bounds`; `sigma_t_max(p)` is the shader's
    /// `max_c sigma_t,c` at world point `p`.
    pub fn build(
        bounds: Aabb,
        safety: f32,
        mut sigma_t_max: impl FnMut(Vec3) -> f32,
    ) -> Result<GridMajorant, String> {
        let n = GRID_RES;
        let mut majorant = Vec::with_capacity((n * n * n) as usize);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let mut m = 0.0f32;
                    for s in 0..CELL_SAMPLES {
                        let h = mix64(((k * n + j) * n + i) as u64 * 64 + s as u64);
                        let v = sigma_t_max(stratum_point(bounds, n, [i, j, k], s, h));
                        m = if v.is_nan() { f32::INFINITY } else { m.max(v) };
                    }
                    majorant.push(if m > 0.0 { f64::from(m) * f64::from(safety) } else { 0.0 });
                }
            }
        }
        if majorant.iter().any(|m| m.is_infinite()) {
            return Err("the shader's extinction is not finite somewhere in the volume".into());
        }
        let grid = BlockGrid { origin: [0.0; 3], size: 1.0, res: [n; 3], hi: [n as f64; 3], majorant };
        let mapping = Mapping::world_box(bounds.min.as_dvec3(), bounds.max.as_dvec3()).map_err(|e| e.0)?;
        let traversal = Traversal::Grid(GridTraversal::new(
            grid,
            mapping,
            Box3i::from_res([n; 3]),
            TraversalOptions::default().merge_ratio,
        ));
        Ok(GridMajorant { traversal })
    }

    /// As [`FieldMajorant::walk`].
    pub fn walk(
        &self,
        ray: &traversal::Ray,
        tmin: f64,
        tmax: f64,
        f: &mut dyn FnMut(MajorantSegment) -> ControlFlow<()>,
    ) {
        walk_shaded(&self.traversal, ray, tmin, tmax, |m| m as f32, f);
    }
}

/// Calls `f` with the shaded segment of each non-empty traversal segment,
/// whose extinction bound `bound` gives from the traversal's majorant.
fn walk_shaded(
    traversal: &Traversal,
    ray: &traversal::Ray,
    tmin: f64,
    tmax: f64,
    bound: impl Fn(f64) -> f32,
    f: &mut dyn FnMut(MajorantSegment) -> ControlFlow<()>,
) {
    traversal.walk(ray, tmin, tmax, &mut |s| match segment(s.t0 as f32, s.t1 as f32, bound(s.majorant)) {
        Some(seg) => f(seg),
        None => ControlFlow::Continue(()),
    });
}

/// A shaded segment (see the module docs), unless it is empty.
fn segment(t0: f32, t1: f32, maj: f32) -> Option<MajorantSegment> {
    (t1 > t0 && maj > 0.0).then_some(MajorantSegment {
        t0,
        t1,
        sigma_maj: maj,
        sigma_ctrl: Rgb::ZERO,
        residual_maj: RATIO_TRACKING_FACTOR * maj,
    })
}

/// The traversal ray of a renderer ray.
pub fn traversal_ray(ray: &crate::geometry::Ray) -> traversal::Ray {
    traversal::Ray::new(ray.o.as_dvec3(), ray.d.as_dvec3(), f64::from(ray.time))
}
