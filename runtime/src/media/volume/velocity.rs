//! Velocity motion blur of shaded volumes (issue 27): a vector grid of the
//! volume's own file moves every bound field over the camera's shutter.
//!
//! # Convention (Eulerian, first order, as Arnold and Cycles)
//!
//! At scene time `t` (a ray's time, uniform in `[camera] shutter`; time 0
//! is the frame's own) the volume's content at `x` is its time-0 content
//! at `x' = x - velocity_scale * v(x) * t`, where `v` is the velocity grid
//! sampled trilinearly at `x` itself (world units per unit of scene time,
//! the vector in world space). Every bound field is sampled at `x'` (with
//! its own mapping at time `t`, so a moving container keeps its motion:
//! the velocity grid is sampled through *its* mapping at `t` and the
//! vector is taken as world-space at that time, then the fields are read
//! at `x'` through theirs); the clip by the volume's bounds and region is
//! applied at `x'` as well (the region clips the content, so it moves with
//! it). The shader's `P` stays `x`: procedural patterns of `P` do not move
//! (as in Cycles, where velocity offsets the attribute lookups only). The
//! velocity is read once per shading point, before the other fields; at
//! `t == 0` it is not read at all.
//!
//! A volume placed by a `transform` (object-to-world `T(t)`, composed
//! onto every field's mapping) has its grid's vectors in the *file's*
//! world space: they are mapped by the linear part of `T(0)`
//! ([`VelocityOptions::linear`]), so the blur follows the transformed
//! direction and length. A time-sampled transform's other times are not
//! used for the vectors (its motion moves the container, as a moving
//! mapping does, on top of the velocity); `max|v|` below is of the mapped
//! vectors (bounded by the map's norm).
//!
//! A Houdini cache stores `vel` in units per *second*; with a shutter in
//! frames, `velocity_scale = 1 / fps` (e.g. `shutter = [-0.25, 0.25]` and
//! `velocity_scale = 0.041667` at 24 fps: a centred 180-degree shutter).
//!
//! For a moving container the content's bounds are taken over the whole
//! shutter ([`world_bounds_over`]), and the occupancy grid's growth is
//! measured with the mapping's world-to-voxel map at every time of it.
//!
//! # Majorants stay bounds
//!
//! A point moves by at most `D = |velocity_scale| * max|v| * max(|open|,
//! |close|)` world units (`max|v|` from the grid's per-block magnitude
//! bounds; trilinear interpolation of vectors cannot exceed the largest
//! magnitude of its corners, and lookups outside the grid clamp to it). The
//! volume's bounds grow by `D` on every side, and the driver field's
//! occupancy grid by `ceil(D_a / block)` blocks per voxel axis `a`, where
//! `D_a` is `D` times the largest norm of row `a` of the world-to-voxel
//! map over the shutter (sampled at [`MAP_TIMES`] times and the mapping's
//! own samples, widened by [`REACH_SLACK`]); each grown block's bound is
//! the largest of the original blocks within that radius
//! ([`crate::traversal::BlockGrid::dilated`]). A frustum-mapped driver (or
//! a grown grid above [`MAX_DILATED_BLOCKS`]) falls back to one bounded
//! segment over the grown bounds with the field's global bound: correct,
//! slower. Procedural majorant grids never need growing: velocity needs a
//! file, and a volume with a file has bound fields.
//!
//! # Cost when unused
//!
//! Without `velocity`, with `velocity_scale = 0`, a zero-width shutter or
//! a grid that is zero everywhere, [`Velocity::load`] gives `None` and the
//! volume is exactly the unblurred one (same bounds, majorants and
//! evaluation: bit-identical pixels). A zero-width shutter at a non-zero
//! time is an instant, not a blur: it renders the fields unmoved.

// `!(x > 0.0)` is deliberate: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::sync::Arc;

use glam::{DVec3, Vec3};

use super::bind::VoxelMap;
use crate::field::{Field, Interp, Mapping};
use crate::geometry::Aabb;
use crate::io::VolumeFile;
use crate::media::MediumRegion;
use crate::traversal::{Bounded, GridTraversal, Shape, Traversal};

/// Times over the shutter at which the world-to-voxel map's row norms are
/// measured for a moving driver mapping.
pub const MAP_TIMES: u32 = 65;
/// Relative widening of the voxel reach (rounding, and the row norms of
/// a moving mapping between the measured times).
pub const REACH_SLACK: f64 = 1.05;
/// Largest grown occupancy grid, in blocks (64 MiB of majorants).
pub const MAX_DILATED_BLOCKS: u64 = 1 << 23;
/// Largest work of the grown grid's box max (block visits).
const MAX_DILATE_WORK: u64 = 1 << 30;

/// What the scene asks for: the vector grid's name in the volume's file,
/// the scale and the camera's shutter.
#[derive(Clone, Debug, PartialEq)]
pub struct VelocityOptions {
    /// The grid (Field3D `name:attribute`, attribute or name; VDB grid name).
    pub grid: String,
    /// Multiplies the velocities (finite; negative reverses them).
    pub scale: f32,
    /// `[open, close]` of the camera.
    pub shutter: [f32; 2],
    /// The linear part of the volume's object-to-world transform (at time
    /// 0), which maps the grid's vectors (file space) to world space;
    /// `None` without a transform.
    pub linear: Option<glam::DMat3>,
}

/// A volume's velocity field, ready to displace lookups (module docs).
#[derive(Debug)]
pub struct Velocity {
    pub field: Arc<Field>,
    pub scale: f32,
    /// The field's world-to-voxel map when static.
    static_map: Option<VoxelMap>,
    /// The file-to-world map of the vectors ([`VelocityOptions::linear`]).
    linear: Option<glam::Mat3>,
    /// Upper bound of `|v|` over the grid (world-space vectors).
    pub max_speed: f64,
    /// Largest displacement over the shutter, world units.
    pub reach: f64,
    /// The unblurred volume's bounds and region, checked at `x'`.
    pub(super) content: Aabb,
    pub(super) region: Option<MediumRegion>,
}

/// The index of vector grid `grid` in `file`, or an error naming the file
/// and its fields (missing), or the grid and its kind (not a vector grid).
pub fn find_grid(file: &VolumeFile, grid: &str) -> Result<usize, String> {
    let i = file.find(grid).map_err(|e| e.to_string())?;
    let d = &file.fields()[i];
    if d.components != 3 {
        return Err(format!(
            "{}: field '{}' has {} component(s); a velocity must be a vector grid \
             (VDB Tree_vec3s, Field3D vector layer)",
            file.path().display(),
            d.full_name(),
            d.components
        ));
    }
    Ok(i)
}

/// An upper bound of the operator norm of `l` (`|l v| <= bound * |v|`):
/// the square root of the infinity norm of `l^T l`, which bounds its
/// largest eigenvalue (exact for rotations and axis scales), widened by a
/// relative 1e-6 for rounding (of this and of the f32 product per lookup).
fn norm_bound(l: glam::DMat3) -> f64 {
    let g = l.transpose() * l;
    let rows = [g.row(0), g.row(1), g.row(2)];
    let inf = rows.iter().map(|r| r.abs().element_sum()).fold(0.0, f64::max);
    inf.sqrt() * (1.0 + 1e-6)
}

/// The world bounds of `field`'s data window over `shutter`: at time 0
/// for a static mapping; for a moving one the union over the shutter's
/// ends, [`MAP_TIMES`] times between and the mapping's own samples inside
/// it (exact for matrix mappings, whose corners move linearly between
/// samples). The unblurred volume takes its bounds at time 0 only, which
/// clips a moving container at other times; under blur the content check
/// at the displaced point uses these.
pub fn world_bounds_over(field: &Field, shutter: [f32; 2]) -> ([f64; 3], [f64; 3]) {
    if field.mapping.time_samples() <= 1 {
        return field.world_bounds(0.0);
    }
    let (a, b) = (f64::from(shutter[0]), f64::from(shutter[1]));
    let mut times: Vec<f64> =
        (0..MAP_TIMES).map(|i| a + (b - a) * f64::from(i) / f64::from(MAP_TIMES - 1)).collect();
    if let Mapping::Matrix(m) = &field.mapping {
        times.extend(m.samples().iter().map(|s| s.0).filter(|t| (a..=b).contains(t)));
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for t in times {
        let (l, h) = field.world_bounds(t);
        for k in 0..3 {
            lo[k] = lo[k].min(l[k]);
            hi[k] = hi[k].max(h[k]);
        }
    }
    (lo, hi)
}

impl Velocity {
    /// Validates and loads the velocity grid of `opts` from `file`; `None`
    /// when nothing moves over the shutter (module docs). Errors (no file,
    /// missing or scalar grid, non-finite scale or velocities) are
    /// reported whatever the shutter.
    pub fn load(file: Option<&VolumeFile>, opts: &VelocityOptions) -> Result<Option<Velocity>, String> {
        if !opts.scale.is_finite() {
            return Err(format!("velocity_scale must be finite, got {}", opts.scale));
        }
        let Some(file) = file else {
            return Err(format!("velocity '{}' needs a volume file (`file`) to read it from", opts.grid));
        };
        let i = find_grid(file, &opts.grid)?;
        let field = file.load_index(i).map_err(|e| e.to_string())?;
        let max_speed = super::field_max(&field) * opts.linear.map_or(1.0, norm_bound);
        if !max_speed.is_finite() {
            return Err(format!(
                "{}: velocity '{}' holds NaN or infinite values",
                file.path().display(),
                field.name
            ));
        }
        let [open, close] = opts.shutter;
        if !(open.is_finite() && close.is_finite()) {
            return Err(format!("the shutter [{open}, {close}] is not finite"));
        }
        let reach = f64::from(opts.scale.abs()) * max_speed * f64::from(open.abs().max(close.abs()));
        if !reach.is_finite() {
            return Err(format!("velocity '{}': the displacement over the shutter is not finite", opts.grid));
        }
        // Normalises -0.0 too: nothing moves.
        if open == close || !(reach > 0.0) {
            return Ok(None);
        }
        let static_map = (field.mapping.time_samples() <= 1)
            .then(|| VoxelMap::new(field.mapping.at(0.0, field.extents())));
        Ok(Some(Velocity {
            field,
            scale: opts.scale,
            linear: opts.linear.map(|l| l.as_mat3()),
            static_map,
            max_speed,
            reach,
            content: Aabb::new(Vec3::ZERO, Vec3::ZERO),
            region: None,
        }))
    }

    /// `x' = p - scale * v(p) * time`; `cache` holds a moving mapping's
    /// map at the last time seen (a ray has one time).
    #[inline]
    pub fn displaced(&self, p: Vec3, time: f32, cache: &mut Option<(f32, VoxelMap)>) -> Vec3 {
        let map = match &self.static_map {
            Some(m) => m,
            None => {
                let f = &self.field;
                super::bind::map_at_cached(cache, time, || VoxelMap::new(f.mapping_at(f64::from(time))))
            }
        };
        let v = Vec3::from_array(self.field.sample(map.apply(p), Interp::Linear));
        let v = match &self.linear {
            Some(l) => *l * v,
            None => v,
        };
        p - v * (self.scale * time)
    }

    /// Whether the unblurred volume holds `q` (its bounds and region).
    #[inline]
    pub fn holds(&self, q: Vec3) -> bool {
        self.content.contains(q) && self.region.is_none_or(|r| r.contains(q))
    }

    /// `b` grown by the reach on every side.
    pub fn grow(&self, b: Aabb) -> Aabb {
        // Rounded outward: the f32 box must contain every x' + D.
        let d = (self.reach * (1.0 + 1e-6)) as f32 * (1.0 + 1e-6);
        Aabb::new(b.min - Vec3::splat(d), b.max + Vec3::splat(d))
    }

    /// The driver's traversal grown by the reach (module docs): `field`
    /// is the driver, `field_max` its global bound, `bounds` the grown
    /// world bounds, `shutter` the camera's.
    pub fn grow_traversal(
        &self,
        t: Traversal,
        field: &Field,
        field_max: f64,
        bounds: Aabb,
        shutter: [f32; 2],
    ) -> Result<Traversal, String> {
        if let Traversal::Grid(g) = &t
            && let Some(r) = self.block_reach(&g.mapping, field, g.grid.size, shutter)
        {
            let n: u64 = (0..3).map(|a| u64::from(g.grid.res[a]) + 2 * u64::from(r[a])).product();
            let work = n.saturating_mul(3 + 2 * u64::from(r.iter().copied().max().unwrap_or(0)));
            if work <= MAX_DILATE_WORK
                && let Some(grid) = g.grid.dilated(r, MAX_DILATED_BLOCKS)
            {
                return Ok(Traversal::Grid(GridTraversal::new(
                    grid,
                    g.mapping.clone(),
                    g.extents,
                    g.merge_ratio,
                )));
            }
        }
        let shape = Shape::Box { min: bounds.min.as_dvec3(), max: bounds.max.as_dvec3() };
        Bounded::new(shape, field_max).map(Traversal::Bounded).map_err(|e| e.0)
    }

    /// Blocks of `size` voxels the reach spans per voxel axis of `mapping`
    /// over the shutter; `None` if the map is not affine or not finite.
    fn block_reach(
        &self,
        mapping: &Mapping,
        field: &Field,
        size: f64,
        shutter: [f32; 2],
    ) -> Option<[u32; 3]> {
        let mut times: Vec<f64> = if mapping.time_samples() <= 1 {
            vec![0.0]
        } else {
            let (a, b) = (f64::from(shutter[0]), f64::from(shutter[1]));
            (0..MAP_TIMES).map(|i| a + (b - a) * f64::from(i) / f64::from(MAP_TIMES - 1)).collect()
        };
        if let Mapping::Matrix(m) = mapping {
            let (a, b) = (f64::from(shutter[0]), f64::from(shutter[1]));
            times.extend(m.samples().iter().map(|s| s.0).filter(|t| (a..=b).contains(t)));
        }
        let mut row = [0.0f64; 3];
        for t in times {
            let w2v = mapping.at(t, field.extents()).world_to_voxel_matrix()?;
            for (a, r) in row.iter_mut().enumerate() {
                let n = DVec3::new(w2v.col(0)[a], w2v.col(1)[a], w2v.col(2)[a]).length();
                *r = r.max(n);
            }
        }
        let mut out = [0u32; 3];
        for a in 0..3 {
            let blocks = (self.reach * row[a] * REACH_SLACK / size).ceil();
            if !(blocks.is_finite() && blocks < f64::from(u32::MAX / 4)) {
                return None;
            }
            out[a] = blocks as u32;
        }
        Some(out)
    }
}
