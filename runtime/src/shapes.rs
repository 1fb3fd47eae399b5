//! Surface shapes and their ray intersection.
//!
//! Every intersector returns the nearest `t` in the open interval
//! `(tmin, tmax)` and the unit *geometric* normal as the shape defines it
//! (sphere: outward; quad: `normalize(edge1 x edge2)`; disk: its `normal`;
//! triangle: `normalize((v1 - v0) x (v2 - v0))`; plane: its `normal`).
//! Shading is two-sided: the integrator flips the normal to the side of the
//! incoming ray. Infinite planes are unbounded and stay out of the BVH.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use crate::geometry::{Aabb, Ray};

#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Sphere {
        center: Vec3,
        radius: f32,
    },
    /// Parallelogram `corner + a edge1 + b edge2`, a, b in [0, 1].
    Quad {
        corner: Vec3,
        edge1: Vec3,
        edge2: Vec3,
    },
    Disk {
        center: Vec3,
        normal: Vec3,
        radius: f32,
    },
    Triangle {
        v: [Vec3; 3],
    },
    /// Infinite plane through `point` with unit `normal`.
    Plane {
        point: Vec3,
        normal: Vec3,
    },
}

/// A ray-shape hit.
#[derive(Copy, Clone, Debug)]
pub struct Hit {
    pub t: f32,
    pub p: Vec3,
    /// Unit geometric normal (see module docs).
    pub n: Vec3,
    /// Index of the primitive in the scene's primitive list.
    pub prim: u32,
}

impl Shape {
    /// Bounds, or `None` when unbounded.
    pub fn bounds(&self) -> Option<Aabb> {
        match *self {
            Shape::Sphere { center, radius } => {
                Some(Aabb::new(center - Vec3::splat(radius), center + Vec3::splat(radius)))
            }
            Shape::Quad { corner, edge1, edge2 } => {
                Some(Aabb::new(corner, corner + edge1).grow(corner + edge2).grow(corner + edge1 + edge2))
            }
            Shape::Disk { center, normal, radius } => {
                // Extent of a disk along axis i is r * sqrt(1 - n_i^2).
                let e = Vec3::ONE - normal * normal;
                let e = Vec3::new(e.x.max(0.0).sqrt(), e.y.max(0.0).sqrt(), e.z.max(0.0).sqrt()) * radius;
                Some(Aabb::new(center - e, center + e))
            }
            Shape::Triangle { v } => Some(Aabb::new(v[0], v[1]).grow(v[2])),
            Shape::Plane { .. } => None,
        }
    }

    /// Surface area (infinite for planes).
    pub fn area(&self) -> f32 {
        match *self {
            Shape::Sphere { radius, .. } => 4.0 * std::f32::consts::PI * radius * radius,
            Shape::Quad { edge1, edge2, .. } => edge1.cross(edge2).length(),
            Shape::Disk { radius, .. } => std::f32::consts::PI * radius * radius,
            Shape::Triangle { v } => 0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length(),
            Shape::Plane { .. } => f32::INFINITY,
        }
    }

    /// Nearest hit with `t` in `(tmin, tmax)`: `(t, unit geometric normal)`.
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, Vec3)> {
        match *self {
            Shape::Sphere { center, radius } => {
                // Numerically robust form (Haines et al., Ray Tracing Gems ch. 7).
                let f = ray.o - center;
                let b = -f.dot(ray.d);
                let c = f.length_squared() - radius * radius;
                let l = f + b * ray.d;
                let disc = radius * radius - l.length_squared();
                if disc < 0.0 {
                    return None;
                }
                let q = b + b.signum() * disc.sqrt();
                let (mut t0, mut t1) = if q == 0.0 { (0.0, 0.0) } else { (c / q, q) };
                if t0 > t1 {
                    std::mem::swap(&mut t0, &mut t1);
                }
                let t = if t0 > tmin && t0 < tmax {
                    t0
                } else if t1 > tmin && t1 < tmax {
                    t1
                } else {
                    return None;
                };
                Some((t, ((ray.at(t) - center) / radius).normalize()))
            }
            Shape::Quad { corner, edge1, edge2 } => {
                let n = edge1.cross(edge2);
                let denom = n.dot(ray.d);
                if denom == 0.0 {
                    return None;
                }
                let t = n.dot(corner - ray.o) / denom;
                if !(t > tmin && t < tmax) {
                    return None;
                }
                let rel = ray.at(t) - corner;
                // Barycentric-like coordinates on the parallelogram.
                let w = n / n.length_squared();
                let a = w.dot(rel.cross(edge2));
                let b = w.dot(edge1.cross(rel));
                if (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b) {
                    Some((t, n.normalize()))
                } else {
                    None
                }
            }
            Shape::Disk { center, normal, radius } => {
                let denom = normal.dot(ray.d);
                if denom == 0.0 {
                    return None;
                }
                let t = normal.dot(center - ray.o) / denom;
                if !(t > tmin && t < tmax) || (ray.at(t) - center).length_squared() > radius * radius {
                    return None;
                }
                Some((t, normal))
            }
            Shape::Triangle { v } => {
                // Moller-Trumbore.
                let e1 = v[1] - v[0];
                let e2 = v[2] - v[0];
                let pv = ray.d.cross(e2);
                let det = e1.dot(pv);
                if det == 0.0 || !det.is_finite() {
                    return None;
                }
                let inv = 1.0 / det;
                let tv = ray.o - v[0];
                let a = tv.dot(pv) * inv;
                if !(0.0..=1.0).contains(&a) {
                    return None;
                }
                let qv = tv.cross(e1);
                let b = ray.d.dot(qv) * inv;
                if b < 0.0 || a + b > 1.0 {
                    return None;
                }
                let t = e2.dot(qv) * inv;
                if t > tmin && t < tmax { Some((t, e1.cross(e2).normalize())) } else { None }
            }
            Shape::Plane { point, normal } => {
                let denom = normal.dot(ray.d);
                if denom == 0.0 {
                    return None;
                }
                let t = normal.dot(point - ray.o) / denom;
                if t > tmin && t < tmax { Some((t, normal)) } else { None }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_at_known_distances() {
        let r = Ray::new(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z, 0.0);
        let s = Shape::Sphere { center: Vec3::ZERO, radius: 1.0 };
        let (t, n) = s.intersect(&r, 0.0, 100.0).unwrap();
        assert!((t - 4.0).abs() < 1e-5 && (n - Vec3::Z).length() < 1e-5);
        // From inside, the far side.
        let inside = Ray::new(Vec3::ZERO, Vec3::X, 0.0);
        assert!((s.intersect(&inside, 0.0, 100.0).unwrap().0 - 1.0).abs() < 1e-6);
        let q =
            Shape::Quad { corner: Vec3::new(-1.0, -1.0, 0.0), edge1: Vec3::X * 2.0, edge2: Vec3::Y * 2.0 };
        assert!((q.intersect(&r, 0.0, 100.0).unwrap().0 - 5.0).abs() < 1e-6);
        let miss = Ray::new(Vec3::new(1.5, 0.0, 5.0), -Vec3::Z, 0.0);
        assert!(q.intersect(&miss, 0.0, 100.0).is_none());
        let d = Shape::Disk { center: Vec3::ZERO, normal: Vec3::Z, radius: 1.0 };
        assert!(d.intersect(&r, 0.0, 100.0).is_some() && d.intersect(&miss, 0.0, 100.0).is_none());
        let tri = Shape::Triangle {
            v: [Vec3::new(-1.0, -1.0, 1.0), Vec3::new(1.0, -1.0, 1.0), Vec3::new(0.0, 1.0, 1.0)],
        };
        let (t, n) = tri.intersect(&r, 0.0, 100.0).unwrap();
        assert!((t - 4.0).abs() < 1e-6 && (n - Vec3::Z).length() < 1e-6);
        assert!(tri.intersect(&r, 0.0, 3.9).is_none());
        let p = Shape::Plane { point: Vec3::new(0.0, -2.0, 0.0), normal: Vec3::Y };
        let down = Ray::new(Vec3::ZERO, Vec3::new(0.0, -1.0, 1.0).normalize(), 0.0);
        assert!((p.intersect(&down, 0.0, 100.0).unwrap().0 - 2.0 * 2f32.sqrt()).abs() < 1e-5);
    }
}
