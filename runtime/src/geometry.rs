//! Rays and bounding boxes.
//!
//! A [`Ray`] is `o + t d` with `d` unit length (every constructor in the
//! renderer normalises), so `t` is a distance in scene units; `time` is the
//! instant in the camera's shutter interval the ray lives at (motion blur).

use glam::Vec3;

/// Relative offset used to push secondary ray origins off surfaces.
pub const SHADOW_EPSILON: f32 = 1e-4;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Ray {
    pub o: Vec3,
    /// Unit direction.
    pub d: Vec3,
    pub time: f32,
}

impl Ray {
    pub fn new(o: Vec3, d: Vec3, time: f32) -> Ray {
        Ray { o, d, time }
    }

    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Origin offset along the geometric normal `n`, on the side of `w`, scaled to
/// the magnitude of `p` so it stays above f32 rounding error far from the
/// origin.
pub fn offset_origin(p: Vec3, n: Vec3, w: Vec3) -> Vec3 {
    let scale = SHADOW_EPSILON * (1.0 + p.abs().max_element());
    if n.dot(w) >= 0.0 { p + n * scale } else { p - n * scale }
}

/// Axis-aligned box; `min > max` on some axis means empty.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };

    pub fn new(a: Vec3, b: Vec3) -> Aabb {
        Aabb { min: a.min(b), max: a.max(b) }
    }

    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    pub fn grow(&self, p: Vec3) -> Aabb {
        Aabb { min: self.min.min(p), max: self.max.max(p) }
    }

    pub fn centroid(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    pub fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let d = self.max - self.min;
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }

    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Slab test: the parametric interval of `ray` inside the box, clipped to
    /// `[tmin, tmax]`, or `None`. `inv_d` is `1 / ray.d` (infinities allowed).
    pub fn intersect(&self, o: Vec3, inv_d: Vec3, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let t0 = (self.min - o) * inv_d;
        let t1 = (self.max - o) * inv_d;
        // NaN arises for 0 * inf when the origin lies on a slab plane with a
        // parallel ray; `min`/`max` of glam ignore a NaN operand, treating
        // the slab as unbounded, which is the conservative answer.
        let tn = t0.min(t1).max_element().max(tmin);
        let tf = t0.max(t1).min_element().min(tmax);
        // Widen by a few ulps so rays grazing a face are not lost (Ize 2013).
        let tf = tf * (1.0 + 2.0 * 1.2e-7);
        if tn <= tf { Some((tn, tf)) } else { None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slab_interval() {
        let b = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let (t0, t1) = b
            .intersect(Vec3::new(0.0, 0.0, -5.0), Vec3::new(f32::INFINITY, f32::INFINITY, 1.0), 0.0, 100.0)
            .unwrap();
        assert!((t0 - 4.0).abs() < 1e-5 && (t1 - 6.0).abs() < 1e-5);
        assert!(
            b.intersect(Vec3::new(3.0, 0.0, -5.0), Vec3::new(f32::INFINITY, f32::INFINITY, 1.0), 0.0, 100.0)
                .is_none()
        );
    }
}
