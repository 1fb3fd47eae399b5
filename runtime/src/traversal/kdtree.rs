//! A kd-tree over the occupied blocks of a field in voxel space, traversed
//! with world-space planes (the frustum-buffer path).
//!
//! A frustum mapping bends straight world rays into curves in voxel space,
//! but it maps planes to planes. Each voxel coordinate is a ratio of two
//! affine functions of the world point, `v_a(X) = (A_a . X) / (B_a . X)`
//! with `X = (x, y, z, 1)` ([`AxisRows`]; for perspective z and for x, y the
//! rows of the projective world-to-voxel matrix `M`, for uniform z the
//! camera-depth rows). The voxel plane `v_a = c` is the world plane
//! `h = A_a - c B_a` (the rows of `M^T pi` for `pi = e_a - c e_w`), and with
//! the rows oriented so that `B_a . X > 0` inside the volume, `v_a >= c`
//! exactly where `h . X >= 0`. Along the straight world ray
//! `X(t) = (o + t d, 1)`, `h . X(t) = n0 + n1 t` is linear: the crossing is
//! `t = -n0 / n1`, found in f64 with no curved marching.
//!
//! Invariants:
//! * The tree is built once per field from the block grid; planes are sent
//!   to world space during traversal, at the ray's time, so one tree serves
//!   every time sample of a motion-blurred mapping.
//! * Each split plane's `t` is computed once per visit and used as the exit
//!   of the near child and the entry of the far child; children are visited
//!   front to back, so cell intervals are contiguous and `t` never
//!   decreases: no gaps, no overlaps.
//! * The volume's box is the intersection of its six half-spaces in world
//!   space, for rays in any direction, starting anywhere, including behind
//!   the camera apex (where `B . X < 0`: no point there satisfies both
//!   half-spaces of an axis, so the clip rejects it without special cases).
//! * Depth is capped at [`MAX_DEPTH`] (a node at the cap becomes a leaf with
//!   its largest block majorant: conservative), so the traversal stack is a
//!   fixed array.

use std::ops::ControlFlow;

use glam::{DVec3, DVec4};

use super::{BlockGrid, Ray};
use crate::field::mapping::{bracket, lerp_mat};
use crate::field::{Box3i, Mapping, ZDistribution};

/// Largest tree depth.
pub const MAX_DEPTH: usize = 48;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Node {
    /// Majorant (0 = empty).
    Leaf(f64),
    /// Split on `axis` at voxel coordinate `pos`; children below / above.
    Split { axis: u8, pos: f64, lo: u32, hi: u32 },
}

/// A kd-tree over a block grid.
#[derive(Debug, Clone, PartialEq)]
pub struct KdTree {
    nodes: Vec<Node>,
    lo: [f64; 3],
    hi: [f64; 3],
    depth: usize,
}

/// Per-axis numerator and denominator rows of the world-to-voxel map at one
/// time: `v_a = (A_a . X) / (B_a . X)`, oriented so `B_a . X > 0` inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisRows {
    pub a: [DVec4; 3],
    pub b: [DVec4; 3],
}

impl AxisRows {
    /// The rows of `mapping` at `time` for a field with `extents`; `None`
    /// when the map is not finite there.
    pub fn resolve(mapping: &Mapping, time: f64, extents: Box3i) -> Option<AxisRows> {
        let size = extents.size().ok()?;
        let org = extents.min.map(f64::from);
        let res = size.map(|s| s as f64);
        let at = mapping.at(time, extents);
        let mut rows = match mapping {
            Mapping::Null | Mapping::Matrix(_) => {
                let m = at.world_to_voxel_matrix()?;
                AxisRows { a: [m.row(0), m.row(1), m.row(2)], b: [m.row(3); 3] }
            }
            Mapping::Frustum(f) => {
                let s = f.samples();
                let (i, j, w) = bracket(|k| s[k].0, s.len(), time);
                let ws2ss = lerp_mat(&s[i].1, &s[j].1, w).inverse();
                let sw = ws2ss.row(3);
                let ax = |k: usize| (ws2ss.row(k) + sw) * (0.5 * res[k]) + sw * org[k];
                let (az, bz) = match f.z_distribution() {
                    ZDistribution::Perspective => (ws2ss.row(2) * res[2] + sw * org[2], sw),
                    ZDistribution::Uniform => {
                        let ws2cs = lerp_mat(&s[i].2, &s[j].2, w).inverse();
                        let p = f.planes();
                        let near = p[i].0 * (1.0 - w) + p[j].0 * w;
                        let far = p[i].1 * (1.0 - w) + p[j].1 * w;
                        let k = res[2] / (far - near);
                        let cw = ws2cs.row(3);
                        (ws2cs.row(2) * -k + cw * (org[2] - k * near), cw)
                    }
                };
                AxisRows { a: [ax(0), ax(1), az], b: [sw, sw, bz] }
            }
        };
        // Orient by the sign of each denominator at the volume's centre.
        let centre = DVec3::from_array([0, 1, 2].map(|a| org[a] + 0.5 * res[a]));
        let xc = at.voxel_to_world(centre).extend(1.0);
        for a in 0..3 {
            let w = rows.b[a].dot(xc);
            if !w.is_finite() || w == 0.0 {
                return None;
            }
            if w < 0.0 {
                rows.a[a] = -rows.a[a];
                rows.b[a] = -rows.b[a];
            }
        }
        let finite = rows.a.iter().chain(rows.b.iter()).all(|r| r.is_finite());
        finite.then_some(rows)
    }

    /// The world plane of voxel plane `v_axis = c`, positive where
    /// `v_axis > c`.
    #[inline]
    pub fn plane(&self, axis: usize, c: f64) -> DVec4 {
        self.a[axis] - self.b[axis] * c
    }
}

/// `(n0, n1)` with `plane . X(t) = n0 + n1 t`.
#[inline]
fn line_coeffs(h: DVec4, o: DVec3, d: DVec3) -> (f64, f64) {
    (h.truncate().dot(o) + h.w, h.truncate().dot(d))
}

impl KdTree {
    /// Builds the tree over `grid`'s occupied blocks. A node whose blocks
    /// are all occupied with majorants within `merge_ratio` of each other is
    /// one leaf; empty slabs are cut off first so empty space ends in few
    /// large empty leaves.
    pub fn build(grid: &BlockGrid, merge_ratio: f64) -> KdTree {
        let mut t = KdTree { nodes: Vec::new(), lo: grid.origin, hi: grid.hi, depth: 0 };
        t.build_node(grid, merge_ratio, [0; 3], grid.res, 0);
        t
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Depth of the deepest leaf (root = 0).
    pub fn depth(&self) -> usize {
        self.depth
    }

    fn build_node(&mut self, g: &BlockGrid, ratio: f64, lo: [u32; 3], hi: [u32; 3], depth: usize) -> u32 {
        self.depth = self.depth.max(depth);
        let id = self.nodes.len() as u32;
        self.nodes.push(Node::Leaf(0.0));
        let (mut count, mut mn, mut mx) = (0u64, f64::INFINITY, 0.0f64);
        let (mut blo, mut bhi) = (hi, lo);
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                for i in lo[0]..hi[0] {
                    let m = g.majorant[g.index([i, j, k])];
                    if m > 0.0 {
                        count += 1;
                        mn = mn.min(m);
                        mx = mx.max(m);
                        let b = [i, j, k];
                        for a in 0..3 {
                            blo[a] = blo[a].min(b[a]);
                            bhi[a] = bhi[a].max(b[a] + 1);
                        }
                    }
                }
            }
        }
        if count == 0 {
            return id;
        }
        let vol: u64 = (0..3).map(|a| u64::from(hi[a] - lo[a])).product();
        if (count == vol && mx <= ratio * mn) || vol == 1 || depth >= MAX_DEPTH {
            self.nodes[id as usize] = Node::Leaf(mx);
            return id;
        }
        // Cut the widest empty slab, else halve the longest axis.
        let mut best: Option<(u32, usize, u32)> = None;
        for a in 0..3 {
            for (gap, k) in [(blo[a] - lo[a], blo[a]), (hi[a] - bhi[a], bhi[a])] {
                if gap > 0 && best.is_none_or(|b| gap > b.0) {
                    best = Some((gap, a, k));
                }
            }
        }
        let (axis, k) = match best {
            Some((_, a, k)) => (a, k),
            None => {
                let a = (0..3).max_by_key(|&a| (hi[a] - lo[a], std::cmp::Reverse(a))).unwrap_or(0);
                (a, lo[a] + (hi[a] - lo[a]) / 2)
            }
        };
        let (mut hi_lo, mut lo_hi) = (hi, lo);
        hi_lo[axis] = k;
        lo_hi[axis] = k;
        let c0 = self.build_node(g, ratio, lo, hi_lo, depth + 1);
        let c1 = self.build_node(g, ratio, lo_hi, hi, depth + 1);
        self.nodes[id as usize] = Node::Split { axis: axis as u8, pos: g.boundary(axis, k), lo: c0, hi: c1 };
        id
    }

    /// Walks `ray` over `[tmin, tmax]` with the planes `rows`, calling
    /// `cell(t0, t1, majorant)` for each leaf interval in order (empty leaves
    /// with majorant 0).
    pub fn walk(
        &self,
        rows: &AxisRows,
        ray: &Ray,
        tmin: f64,
        tmax: f64,
        cell: &mut dyn FnMut(f64, f64, f64) -> ControlFlow<()>,
    ) {
        let (o, d) = (ray.origin, ray.dir);
        let (mut t0, mut t1) = (tmin, tmax);
        for a in 0..3 {
            // v_a >= lo (plane positive) and v_a <= hi (negated plane
            // positive).
            for h in [rows.plane(a, self.lo[a]), -rows.plane(a, self.hi[a])] {
                let (n0, n1) = line_coeffs(h, o, d);
                if n1 == 0.0 {
                    if n0 < 0.0 || n0.is_nan() {
                        return;
                    }
                } else {
                    let t = -n0 / n1;
                    if n1 > 0.0 {
                        t0 = t0.max(t);
                    } else {
                        t1 = t1.min(t);
                    }
                }
            }
        }
        if t0.partial_cmp(&t1) != Some(std::cmp::Ordering::Less) {
            return;
        }
        let mut stack = [(0u32, 0.0f64, 0.0f64); MAX_DEPTH + 2];
        let mut sp = 0usize;
        let mut node = 0u32;
        loop {
            match self.nodes[node as usize] {
                Node::Leaf(m) => {
                    if cell(t0, t1, m).is_break() || sp == 0 {
                        return;
                    }
                    sp -= 1;
                    (node, t0, t1) = stack[sp];
                }
                Node::Split { axis, pos, lo, hi } => {
                    let (n0, n1) = line_coeffs(rows.plane(axis as usize, pos), o, d);
                    let ts = if n1 != 0.0 { -n0 / n1 } else { f64::NAN };
                    if ts > t0 && ts < t1 {
                        // Increasing plane value: below the plane first.
                        let (first, second) = if n1 > 0.0 { (lo, hi) } else { (hi, lo) };
                        stack[sp] = (second, ts, t1);
                        sp += 1;
                        node = first;
                        t1 = ts;
                    } else {
                        // The interval lies on one side (up to a touch at an
                        // end): the side of its midpoint.
                        let tm = 0.5 * (t0 + t1);
                        node = if n0 + n1 * tm >= 0.0 { hi } else { lo };
                    }
                }
            }
        }
    }
}
