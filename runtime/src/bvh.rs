//! One bounding volume hierarchy over all bounded surface primitives,
//! built with the binned surface area heuristic (12 bins per axis, Wald
//! 2007) and flattened depth-first (a node's left child follows it).
//!
//! Invariants: every bounded primitive index appears in exactly one leaf;
//! node bounds enclose their primitives. Unbounded shapes (infinite planes)
//! are kept in a separate list and tested on every ray.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use crate::geometry::{Aabb, Ray};
use crate::shapes::Shape;

const BINS: usize = 12;
const MAX_LEAF: usize = 4;
const MEDIAN_DEPTH: u32 = 40;
const STACK: usize = 128;

#[derive(Clone, Debug)]
struct Node {
    bounds: Aabb,
    /// Leaf: first index into `order`; interior: index of the right child.
    offset: u32,
    /// Primitive count for a leaf, 0 for interior nodes.
    count: u32,
    axis: u8,
}

#[derive(Clone, Debug, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
    unbounded: Vec<u32>,
}

impl Bvh {
    pub fn build(shapes: &[Shape]) -> Bvh {
        let mut bvh = Bvh::default();
        let mut items: Vec<(u32, Aabb, Vec3)> = Vec::new();
        for (i, s) in shapes.iter().enumerate() {
            match s.bounds() {
                Some(b) => items.push((i as u32, b, b.centroid())),
                None => bvh.unbounded.push(i as u32),
            }
        }
        if !items.is_empty() {
            bvh.build_rec(&mut items, 0);
        }
        bvh
    }

    fn build_rec(&mut self, items: &mut [(u32, Aabb, Vec3)], depth: u32) -> usize {
        let bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.union(&it.1));
        let node = self.nodes.len();
        self.nodes.push(Node { bounds, offset: 0, count: 0, axis: 0 });
        let make_leaf = |bvh: &mut Bvh, items: &[(u32, Aabb, Vec3)]| {
            bvh.nodes[node].offset = bvh.order.len() as u32;
            bvh.nodes[node].count = items.len() as u32;
            bvh.order.extend(items.iter().map(|it| it.0));
        };
        if items.len() <= MAX_LEAF {
            make_leaf(self, items);
            return node;
        }
        let cb = items.iter().fold(Aabb::EMPTY, |b, it| b.grow(it.2));
        let ext = cb.max - cb.min;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        if !(ext[axis] > 0.0) || depth >= MEDIAN_DEPTH {
            // All centroids coincide (SAH cannot separate them), or the tree
            // is deep: split at the median, which bounds the depth by
            // MEDIAN_DEPTH + log2(n) < STACK.
            let mid = items.len() / 2;
            self.nodes[node].axis = axis as u8;
            let (l, r) = items.split_at_mut(mid);
            self.build_rec(l, depth + 1);
            let right = self.build_rec(r, depth + 1);
            self.nodes[node].offset = right as u32;
            return node;
        }
        let bin_of = |c: Vec3| (((c[axis] - cb.min[axis]) / ext[axis] * BINS as f32) as usize).min(BINS - 1);
        let mut bins = [(Aabb::EMPTY, 0usize); BINS];
        for it in items.iter() {
            let b = &mut bins[bin_of(it.2)];
            b.0 = b.0.union(&it.1);
            b.1 += 1;
        }
        // Cost of splitting after bin i, by sweeping from both ends.
        let mut best = (f32::INFINITY, 0usize);
        for split in 0..BINS - 1 {
            let (mut bl, mut nl, mut br, mut nr) = (Aabb::EMPTY, 0, Aabb::EMPTY, 0);
            for b in &bins[..=split] {
                bl = bl.union(&b.0);
                nl += b.1;
            }
            for b in &bins[split + 1..] {
                br = br.union(&b.0);
                nr += b.1;
            }
            let cost = bl.surface_area() * nl as f32 + br.surface_area() * nr as f32;
            if nl > 0 && nr > 0 && cost < best.0 {
                best = (cost, split);
            }
        }
        let leaf_cost = bounds.surface_area() * items.len() as f32;
        if best.0 >= leaf_cost && items.len() <= 16 {
            make_leaf(self, items);
            return node;
        }
        let mut mid = 0;
        for i in 0..items.len() {
            if bin_of(items[i].2) <= best.1 {
                items.swap(i, mid);
                mid += 1;
            }
        }
        if mid == 0 || mid == items.len() {
            mid = items.len() / 2;
        }
        self.nodes[node].axis = axis as u8;
        let (l, r) = items.split_at_mut(mid);
        self.build_rec(l, depth + 1);
        let right = self.build_rec(r, depth + 1);
        self.nodes[node].offset = right as u32;
        node
    }

    /// Nearest hit in `(tmin, tmax)`: `(t, normal, primitive index)`.
    pub fn intersect(
        &self,
        shapes: &[Shape],
        ray: &Ray,
        tmin: f32,
        mut tmax: f32,
    ) -> Option<(f32, Vec3, u32)> {
        let mut best = None;
        for &i in &self.unbounded {
            if let Some((t, n)) = shapes[i as usize].intersect(ray, tmin, tmax) {
                tmax = t;
                best = Some((t, n, i));
            }
        }
        self.traverse(ray, tmin, tmax, |i, tmax| {
            if let Some((t, n)) = shapes[i as usize].intersect(ray, tmin, *tmax) {
                *tmax = t;
                best = Some((t, n, i));
            }
            false
        });
        best
    }

    /// Whether anything but primitive `skip` is hit in `(tmin, tmax)`.
    pub fn occluded(&self, shapes: &[Shape], ray: &Ray, tmin: f32, tmax: f32, skip: Option<u32>) -> bool {
        if self
            .unbounded
            .iter()
            .any(|&i| Some(i) != skip && shapes[i as usize].intersect(ray, tmin, tmax).is_some())
        {
            return true;
        }
        let mut hit = false;
        self.traverse(ray, tmin, tmax, |i, tmax| {
            hit = Some(i) != skip && shapes[i as usize].intersect(ray, tmin, *tmax).is_some();
            hit
        });
        hit
    }

    /// Visits leaves front to back; `visit(prim, &mut tmax)` may shrink
    /// `tmax` and returns true to stop.
    fn traverse(&self, ray: &Ray, tmin: f32, mut tmax: f32, mut visit: impl FnMut(u32, &mut f32) -> bool) {
        if self.nodes.is_empty() {
            return;
        }
        let inv_d = ray.d.recip();
        let neg = [inv_d.x < 0.0, inv_d.y < 0.0, inv_d.z < 0.0];
        let mut stack = [0usize; STACK];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let ni = stack[sp];
            let node = &self.nodes[ni];
            if node.bounds.intersect(ray.o, inv_d, tmin, tmax).is_none() {
                continue;
            }
            if node.count > 0 {
                let s = node.offset as usize;
                for &p in &self.order[s..s + node.count as usize] {
                    if visit(p, &mut tmax) {
                        return;
                    }
                }
            } else {
                // Push the far child first so the near one is popped first.
                let (near, far) = if neg[node.axis as usize] {
                    (node.offset as usize, ni + 1)
                } else {
                    (ni + 1, node.offset as usize)
                };
                stack[sp] = far;
                stack[sp + 1] = near;
                sp += 2;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The BVH agrees with brute force over many random rays.
    #[test]
    fn matches_brute_force() {
        let mut shapes = Vec::new();
        let mut h = 12345u64;
        let mut rnd = || {
            h = crate::math::mix64(h);
            (h >> 40) as f32 / (1u64 << 24) as f32
        };
        for _ in 0..200 {
            let c = Vec3::new(rnd() * 10.0 - 5.0, rnd() * 10.0 - 5.0, rnd() * 10.0 - 5.0);
            if rnd() < 0.5 {
                shapes.push(Shape::Sphere { center: c, radius: 0.1 + rnd() * 0.5 });
            } else {
                shapes.push(Shape::Triangle {
                    v: [c, c + Vec3::new(rnd(), rnd(), rnd()), c + Vec3::new(rnd(), -rnd(), rnd())],
                });
            }
        }
        shapes.push(Shape::Plane { point: Vec3::new(0.0, -6.0, 0.0), normal: Vec3::Y });
        let bvh = Bvh::build(&shapes);
        for _ in 0..2000 {
            let o = Vec3::new(rnd() * 16.0 - 8.0, rnd() * 16.0 - 8.0, rnd() * 16.0 - 8.0);
            let d = crate::math::sample_uniform_sphere([rnd(), rnd()]);
            let ray = Ray::new(o, d, 0.0);
            let mut want: Option<(f32, u32)> = None;
            for (i, s) in shapes.iter().enumerate() {
                if let Some((t, _)) = s.intersect(&ray, 0.0, f32::INFINITY)
                    && want.is_none_or(|w| t < w.0)
                {
                    want = Some((t, i as u32));
                }
            }
            let got = bvh.intersect(&shapes, &ray, 0.0, f32::INFINITY).map(|h| (h.0, h.2));
            assert_eq!(got, want);
            assert_eq!(bvh.occluded(&shapes, &ray, 0.0, f32::INFINITY, None), want.is_some());
            if let Some(w) = want {
                // Skipping the nearest primitive still finds any other.
                let other = shapes
                    .iter()
                    .enumerate()
                    .any(|(i, s)| i as u32 != w.1 && s.intersect(&ray, 0.0, f32::INFINITY).is_some());
                assert_eq!(bvh.occluded(&shapes, &ray, 0.0, f32::INFINITY, Some(w.1)), other);
            }
        }
    }
}
