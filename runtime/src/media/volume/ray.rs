//! What a shader evaluation knows of the ray that asked for it: its type
//! (OSL's `raytype()`) and its differentials (the seeds of `Dx`, `Dy`,
//! `Dz`; `nimbus_lang::deriv`).
//!
//! The integrator makes the calling ray's [`RayContext`] when it starts a
//! path vertex's ray or a shadow ray and passes it with every medium
//! lookup (`coefficients_dir(media, p, dir, time, ray)`); [`fill_globals`]
//! writes it into `ShaderGlobals` at the evaluations of shaders that read
//! it. Lookups outside a render pass [`RayContext::NONE`].
//!
//! # The footprint
//!
//! A camera ray's pixel has the angular size `spread = 2 tan(fov_x / 2) /
//! width` (at the image centre). At distance `t` along the ray its
//! footprint is `w = spread * t`; `dPdx = w * right` and `dPdy = w * up`
//! (the camera's axes: one pixel step right and up), and `dPdz = w * dir`
//! (a footprint-sized step along the ray, so a voxel-like cell of side
//! `w`). A secondary ray (a shadow ray or a scattered ray) continues the
//! camera cone: `w = spread * (L + t)` with `L` the path length from the
//! camera to the ray's origin, in a frame perpendicular to the ray. This
//! is the camera footprint grown by path length, without the widening a
//! diffuse or phase-function bounce really causes (a renderer choice; OSL
//! leaves it to the renderer). Outside a render (tools, majorant builds)
//! the context is empty: no ray type, zero differentials.

use glam::Vec3;
use nimbus_lang::builtins::ray_type_bit;
use nimbus_lang::globals::ShaderGlobals;

/// The calling ray (see the module docs).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RayContext {
    /// Ray type bits (`nimbus_lang::builtins::RAY_TYPES`).
    pub kind: i32,
    pub origin: Vec3,
    /// Path length from the camera to `origin`.
    pub path_length: f32,
    /// Footprint growth per unit distance (radians per pixel).
    pub spread: f32,
    /// The camera's right and up axes for camera rays; zero for others
    /// (a frame around the direction is used).
    pub right: Vec3,
    pub up: Vec3,
}

impl RayContext {
    pub const NONE: RayContext = RayContext {
        kind: 0,
        origin: Vec3::ZERO,
        path_length: 0.0,
        spread: 0.0,
        right: Vec3::ZERO,
        up: Vec3::ZERO,
    };

    /// A camera ray from `origin`.
    pub fn camera(origin: Vec3, spread: f32, right: Vec3, up: Vec3) -> RayContext {
        RayContext { kind: CAMERA, origin, path_length: 0.0, spread, right, up }
    }

    /// A ray of type bits `kind` leaving `origin`, continuing this ray's
    /// path (its footprint keeps growing with the path length).
    pub fn continued(&self, kind: i32, origin: Vec3) -> RayContext {
        RayContext {
            kind,
            origin,
            path_length: self.path_length + (origin - self.origin).length(),
            spread: self.spread,
            right: Vec3::ZERO,
            up: Vec3::ZERO,
        }
    }
}

/// Ray types the integrator gives the rays it starts.
pub fn shadow_kind() -> i32 {
    SHADOW
}
/// A ray leaving a medium scattering event.
pub fn volume_scatter_kind() -> i32 {
    VOLUME_SCATTER
}
/// A ray leaving a diffuse surface.
pub fn diffuse_kind() -> i32 {
    DIFFUSE
}

// The ray kinds' bits, looked up once at compile time (every shadow ray
// makes a context, so no name lookup per ray).
const CAMERA: i32 = ray_type_bit("camera");
const SHADOW: i32 = ray_type_bit("shadow");
const VOLUME_SCATTER: i32 = ray_type_bit("volume_scatter") | ray_type_bit("indirect");
const DIFFUSE: i32 = ray_type_bit("diffuse") | ray_type_bit("reflection") | ray_type_bit("indirect");

/// Whether `module` reads `dPdx`, `dPdy`, `dPdz` or the ray type (the
/// derivative pass and `raytype()` lower to these globals).
pub fn reads_ray(module: &nimbus_lang::ir::Module) -> bool {
    use nimbus_lang::ir::{Expression, Global};
    module.functions.iter().any(|(_, f)| {
        f.expressions.iter().any(|(_, e)| {
            matches!(e, Expression::Global(Global::DPdx | Global::DPdy | Global::DPdz | Global::RayType))
        })
    })
}

/// `dPdx`, `dPdy`, `dPdz` at `p` seen along unit `dir` (module docs).
pub fn footprint(c: &RayContext, p: Vec3, dir: Vec3) -> [Vec3; 3] {
    let w = c.spread * (c.path_length + (p - c.origin).length());
    let (r, u) = if c.right != Vec3::ZERO {
        (c.right, c.up)
    } else if dir.is_normalized() {
        dir.any_orthonormal_pair()
    } else {
        (Vec3::ZERO, Vec3::ZERO)
    };
    [r * w, u * w, dir * w]
}

/// Writes the calling ray `c`'s type and differentials at `p` into `g`.
#[inline]
pub fn fill_globals(g: &mut ShaderGlobals, c: &RayContext, p: Vec3, dir: Vec3) {
    let [dx, dy, dz] = footprint(c, p, dir);
    (g.dPdx, g.dPdy, g.dPdz, g.raytype) = (dx.to_array(), dy.to_array(), dz.to_array(), c.kind);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_footprint_grows_with_distance_and_path_length() {
        let c = RayContext::camera(Vec3::ZERO, 0.01, Vec3::X, Vec3::Y);
        let [dx, dy, dz] = footprint(&c, Vec3::new(0.0, 0.0, -10.0), Vec3::NEG_Z);
        assert!(
            dx.abs_diff_eq(Vec3::new(0.1, 0.0, 0.0), 1e-6) && dy.abs_diff_eq(Vec3::new(0.0, 0.1, 0.0), 1e-6)
        );
        assert!(dz.abs_diff_eq(Vec3::new(0.0, 0.0, -0.1), 1e-6));
        // A shadow ray from the point at distance 10: 10 + 2 further on.
        let s = c.continued(shadow_kind(), Vec3::new(0.0, 0.0, -10.0));
        let [dx, dy, _] = footprint(&s, Vec3::new(0.0, 2.0, -10.0), Vec3::Y);
        assert!((dx.length() - 0.12).abs() < 1e-6 && (dy.length() - 0.12).abs() < 1e-6);
        assert!(dx.dot(Vec3::Y).abs() < 1e-6 && dy.dot(Vec3::Y).abs() < 1e-6);
        assert_eq!(s.kind, 2);
    }
}
