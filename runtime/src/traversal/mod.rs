//! Traversal of occupied space: for a world-space ray and an interval
//! `[tmin, tmax]`, the ordered world-space segments `(t0, t1, majorant)`
//! where a volume may be non-empty (pbrt-v4's majorant iterator).
//!
//! One interface, a closed set of kinds ([`Traversal`]):
//!
//! * [`Traversal::Grid`]: fields whose world-to-voxel map is affine (null and
//!   matrix mappings, dense or sparse). The ray is transformed to voxel space
//!   (a straight line, same parameter `t`) and a 3D DDA (Amanatides-Woo)
//!   walks the block grid ([`grid::BlockGrid`]).
//! * [`Traversal::Kd`]: frustum-mapped buffers (and, on request, any field).
//!   A kd-tree over the occupied blocks in voxel space; each axis-aligned
//!   split plane is sent to world space at the ray's time and intersected with
//!   the straight world-space ray ([`kdtree`]).
//! * [`Traversal::Bounded`]: homogeneous or procedural volumes bounded by a
//!   box or a sphere: one segment with the declared majorant.
//!
//! # Invariants of the yielded segments
//!
//! * Sorted, `tmin <= t0 < t1 <= tmax`, pairwise disjoint; two segments that
//!   touch share the endpoint bit-for-bit (the shared boundary's `t` is
//!   computed once and used as the exit of one and the entry of the next).
//! * Empty space (unallocated blocks, blocks whose upper bound is `<= 0`,
//!   space outside the data window) yields nothing.
//! * `majorant = scale * upper bound of the field over the segment`, where
//!   the upper bound comes from the per-block statistics
//!   ([`crate::field::BlockStats`]), which bound what trilinear or nearest
//!   sampling can return anywhere in the block. The field's magnitude
//!   channel is used (the value of scalars, the length of vectors). Values
//!   `<= 0` count as empty (density semantics).
//! * The volume of a field is its data window: voxel space
//!   `[dw.min, dw.max + 1]` per axis. Sampling outside clamps to the edge,
//!   but traversal (and the medium) ends at the data window's faces.
//!
//! # Merging
//!
//! Adjacent occupied blocks merge into one segment while the largest and the
//! smallest block majorant of the run stay within
//! [`TraversalOptions::merge_ratio`] of each other; the merged majorant is the
//! largest. Ratio 1 merges only equal majorants; a larger ratio trades extra
//! null collisions (at most `ratio` times as many per unit length) for fewer
//! segments.

pub mod bench;
pub mod grid;
pub mod kdtree;

use std::fmt;
use std::ops::ControlFlow;

use glam::DVec3;

use crate::field::{Field, Mapping};

pub use grid::BlockGrid;
pub use kdtree::KdTree;

/// A world-space ray at one time. `dir` need not be normalized; segment
/// parameters are in units of `dir`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
    pub time: f64,
}

impl Ray {
    pub fn new(origin: DVec3, dir: DVec3, time: f64) -> Ray {
        Ray { origin, dir, time }
    }

    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + self.dir * t
    }
}

/// A piece of the ray where the volume may be non-empty, with an upper bound
/// of the extinction on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub t0: f64,
    pub t1: f64,
    pub majorant: f64,
}

/// Options shared by all field traversals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraversalOptions {
    /// Multiplies the field's upper bound into the majorant (sigma_t =
    /// scale * density). Must be finite and `>= 0`.
    pub scale: f64,
    /// Largest ratio between the largest and the smallest block majorant of
    /// one merged segment (`>= 1`).
    pub merge_ratio: f64,
}

impl Default for TraversalOptions {
    fn default() -> Self {
        TraversalOptions { scale: 1.0, merge_ratio: 1.5 }
    }
}

/// An error building a traversal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraversalError(pub String);

impl fmt::Display for TraversalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TraversalError {}

/// The bounds of a voxel-less volume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Box { min: DVec3, max: DVec3 },
    Sphere { center: DVec3, radius: f64 },
}

/// A homogeneous or procedural volume: a shape and a majorant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounded {
    pub shape: Shape,
    pub majorant: f64,
}

impl Bounded {
    /// Checks the shape (finite, non-empty) and the majorant (finite,
    /// `>= 0`).
    pub fn new(shape: Shape, majorant: f64) -> Result<Bounded, TraversalError> {
        if !(majorant.is_finite() && majorant >= 0.0) {
            return Err(TraversalError(format!("majorant {majorant} must be finite and >= 0")));
        }
        let ok = match shape {
            Shape::Box { min, max } => min.is_finite() && max.is_finite() && max.cmpgt(min).all(),
            Shape::Sphere { center, radius } => center.is_finite() && radius.is_finite() && radius > 0.0,
        };
        if !ok {
            return Err(TraversalError(format!("degenerate or non-finite volume bounds {shape:?}")));
        }
        Ok(Bounded { shape, majorant })
    }

    /// The parameter interval of the ray inside the shape, clipped to
    /// `[tmin, tmax]`.
    pub fn clip(&self, ray: &Ray, tmin: f64, tmax: f64) -> Option<(f64, f64)> {
        let (a, b) = match self.shape {
            Shape::Box { min, max } => {
                let mut t0 = tmin;
                let mut t1 = tmax;
                for ax in 0..3 {
                    let (o, d) = (ray.origin[ax], ray.dir[ax]);
                    if d == 0.0 {
                        if o < min[ax] || o > max[ax] {
                            return None;
                        }
                        continue;
                    }
                    let (mut n, mut f) = ((min[ax] - o) / d, (max[ax] - o) / d);
                    if n > f {
                        std::mem::swap(&mut n, &mut f);
                    }
                    t0 = t0.max(n);
                    t1 = t1.min(f);
                }
                (t0, t1)
            }
            Shape::Sphere { center, radius } => {
                // |o + t d - c|^2 = r^2. The discriminant comes from the
                // perpendicular distance of the centre to the line (exact for
                // far-away origins), and the roots from the stable form
                // q = -(b + sign(b) sqrt(disc)), t = q / a, c / q.
                let oc = ray.origin - center;
                let a = ray.dir.length_squared();
                let half_b = oc.dot(ray.dir);
                let perp = (oc - ray.dir * (half_b / a)).length();
                let h2 = (radius - perp) * (radius + perp);
                if h2 <= 0.0 {
                    return None;
                }
                let l = oc.length();
                let c = (l - radius) * (l + radius);
                let sq = (a * h2).sqrt();
                let q = -(half_b + if half_b >= 0.0 { sq } else { -sq });
                let (mut r0, mut r1) = (q / a, c / q);
                if r0 > r1 {
                    std::mem::swap(&mut r0, &mut r1);
                }
                (r0.max(tmin), r1.min(tmax))
            }
        };
        (a < b).then_some((a, b))
    }
}

/// Everything a volume can be traversed as.
#[derive(Debug, Clone)]
pub enum Traversal {
    Grid(GridTraversal),
    Kd(KdTraversal),
    Bounded(Bounded),
}

/// A DDA over the block grid of an affinely mapped field.
#[derive(Debug, Clone)]
pub struct GridTraversal {
    pub grid: BlockGrid,
    pub mapping: Mapping,
    pub extents: crate::field::Box3i,
    pub merge_ratio: f64,
    /// The world-to-voxel matrix of a mapping without motion, resolved
    /// once (resolving it inverts a matrix: it was 3% of a cloud's render
    /// when done per ray).
    static_w2v: Option<glam::DMat4>,
}

impl GridTraversal {
    pub fn new(grid: BlockGrid, mapping: Mapping, extents: crate::field::Box3i, merge_ratio: f64) -> Self {
        let static_w2v =
            (mapping.time_samples() <= 1).then(|| mapping.at(0.0, extents).world_to_voxel_matrix()).flatten();
        GridTraversal { grid, mapping, extents, merge_ratio, static_w2v }
    }
}

/// A kd-tree over the occupied blocks of a field, traversed with world-space
/// planes.
#[derive(Debug, Clone)]
pub struct KdTraversal {
    pub tree: KdTree,
    pub mapping: Mapping,
    pub extents: crate::field::Box3i,
    pub merge_ratio: f64,
}

fn check_options(o: &TraversalOptions) -> Result<(), TraversalError> {
    if !(o.scale.is_finite() && o.scale >= 0.0) {
        return Err(TraversalError(format!("majorant scale {} must be finite and >= 0", o.scale)));
    }
    if !(o.merge_ratio.is_finite() && o.merge_ratio >= 1.0) {
        return Err(TraversalError(format!("merge ratio {} must be finite and >= 1", o.merge_ratio)));
    }
    Ok(())
}

impl Traversal {
    /// As [`Self::for_field`], with the DDA's occupancy grid made of
    /// `2^order`-voxel blocks ([`BlockGrid::refined`]; dense fields:
    /// [`BlockGrid::dense`]) for tighter majorants. Frustum buffers keep
    /// their kd-tree over the field's own blocks.
    pub fn refined_for_field(
        field: &Field,
        options: &TraversalOptions,
        order: u32,
    ) -> Result<Traversal, TraversalError> {
        match field.mapping {
            Mapping::Frustum(_) => Self::kd_for_field(field, options),
            Mapping::Null | Mapping::Matrix(_) => {
                check_options(options)?;
                let grid = match field.data() {
                    crate::field::FieldData::Dense(_) => BlockGrid::dense(field, options.scale, order)?,
                    _ => BlockGrid::refined(field, options.scale, order)?,
                };
                Ok(Traversal::Grid(GridTraversal::new(
                    grid,
                    field.mapping.clone(),
                    field.extents(),
                    options.merge_ratio,
                )))
            }
        }
    }

    /// The natural traversal of a field: a DDA for null and matrix mappings,
    /// a kd-tree for frustum mappings. Built once; serves every ray time.
    pub fn for_field(field: &Field, options: &TraversalOptions) -> Result<Traversal, TraversalError> {
        match field.mapping {
            Mapping::Frustum(_) => Self::kd_for_field(field, options),
            Mapping::Null | Mapping::Matrix(_) => {
                check_options(options)?;
                Ok(Traversal::Grid(GridTraversal::new(
                    BlockGrid::from_field(field, options.scale)?,
                    field.mapping.clone(),
                    field.extents(),
                    options.merge_ratio,
                )))
            }
        }
    }

    /// A kd-tree traversal of any field (the frustum path; for matrix
    /// mappings it serves as a cross-check of the DDA).
    pub fn kd_for_field(field: &Field, options: &TraversalOptions) -> Result<Traversal, TraversalError> {
        check_options(options)?;
        let grid = BlockGrid::from_field(field, options.scale)?;
        Ok(Traversal::Kd(KdTraversal {
            tree: KdTree::build(&grid, options.merge_ratio),
            mapping: field.mapping.clone(),
            extents: field.extents(),
            merge_ratio: options.merge_ratio,
        }))
    }

    /// Walks the segments of `ray` in `[tmin, tmax]` in order, calling `f`
    /// for each until it breaks. Rays with a NaN or infinite component, or
    /// an empty interval, yield nothing.
    pub fn walk(&self, ray: &Ray, tmin: f64, tmax: f64, f: &mut dyn FnMut(Segment) -> ControlFlow<()>) {
        let bad = !ray.origin.is_finite() || !ray.dir.is_finite() || tmin.is_nan() || tmax.is_nan();
        if bad || tmin >= tmax || ray.dir == DVec3::ZERO {
            return;
        }
        match self {
            Traversal::Bounded(b) => {
                if b.majorant > 0.0
                    && let Some((t0, t1)) = b.clip(ray, tmin, tmax)
                {
                    let _ = f(Segment { t0, t1, majorant: b.majorant });
                }
            }
            Traversal::Grid(g) => {
                let mut m = Merger::new(g.merge_ratio, f);
                let w2v = match g.static_w2v {
                    Some(m) => Some(m),
                    None => g.mapping.at(ray.time, g.extents).world_to_voxel_matrix(),
                };
                if let Some(w2v) = w2v {
                    let o = w2v.transform_point3(ray.origin);
                    let d = w2v.transform_vector3(ray.dir);
                    g.grid.dda(o, d, tmin, tmax, |t0, t1, maj| m.push(t0, t1, maj));
                }
                m.finish();
            }
            Traversal::Kd(k) => {
                let mut m = Merger::new(k.merge_ratio, f);
                if let Some(planes) = kdtree::AxisRows::resolve(&k.mapping, ray.time, k.extents) {
                    k.tree.walk(&planes, ray, tmin, tmax, &mut |t0, t1, maj| m.push(t0, t1, maj));
                }
                m.finish();
            }
        }
    }

    /// All segments of `ray` in `[tmin, tmax]`.
    pub fn segments(&self, ray: &Ray, tmin: f64, tmax: f64) -> Vec<Segment> {
        let mut out = Vec::new();
        self.walk(ray, tmin, tmax, &mut |s| {
            out.push(s);
            ControlFlow::Continue(())
        });
        out
    }
}

/// Joins touching occupied cells into segments under the ratio rule and
/// forwards them; `push` returns `Break` once the consumer has broken.
struct Merger<'a> {
    ratio: f64,
    cur: Option<(f64, f64, f64, f64)>,
    out: &'a mut dyn FnMut(Segment) -> ControlFlow<()>,
    stopped: bool,
}

impl<'a> Merger<'a> {
    fn new(ratio: f64, out: &'a mut dyn FnMut(Segment) -> ControlFlow<()>) -> Self {
        Merger { ratio, cur: None, out, stopped: false }
    }

    /// Receives a cell `[t0, t1]` with majorant `maj` (0 for empty cells),
    /// in order.
    #[inline]
    fn push(&mut self, t0: f64, t1: f64, maj: f64) -> ControlFlow<()> {
        if self.stopped {
            return ControlFlow::Break(());
        }
        if maj <= 0.0 || t1 <= t0 {
            // An empty cell ends the run; a zero-length one (corner
            // crossing) changes nothing.
            if maj <= 0.0 && t1 > t0 {
                return self.flush();
            }
            return ControlFlow::Continue(());
        }
        if let Some((c0, c1, lo, hi)) = self.cur {
            let (nlo, nhi) = (lo.min(maj), hi.max(maj));
            if c1 == t0 && nhi <= self.ratio * nlo {
                self.cur = Some((c0, t1, nlo, nhi));
                return ControlFlow::Continue(());
            }
            self.flush()?;
        }
        self.cur = Some((t0, t1, maj, maj));
        ControlFlow::Continue(())
    }

    fn flush(&mut self) -> ControlFlow<()> {
        if let Some((t0, t1, _, hi)) = self.cur.take()
            && (self.out)(Segment { t0, t1, majorant: hi }).is_break()
        {
            self.stopped = true;
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }

    fn finish(mut self) {
        if !self.stopped {
            let _ = self.flush();
        }
    }
}
