//! Perspective camera: pinhole or thin lens, with a shutter interval.
//!
//! Raster conventions (as `reference/cloud64/README.md`): raster point
//! `(u, v)` lies in `[0, W] x [0, H]`, `v = 0` is the top row. In camera
//! space the camera looks down -Z with +Y up and +X right; the ray through
//! `(u, v)` has camera-space direction
//! `normalize(((2u/W - 1) t, (1 - 2v/H) t H/W, -1))` with
//! `t = tan(fov_x / 2)`: the field of view is horizontal and pixels are
//! square. Camera space maps to world by the look-at frame
//! (`forward = normalize(look_at - position)`, `right = forward x up`).
//!
//! Thin lens: with `aperture_radius > 0` the origin is a uniform point on a
//! lens disk of that radius and every ray through raster point (u, v) meets
//! the pinhole ray at the plane `focus_distance` in front of the camera
//! (measured along the view axis), so that plane is sharp.
//!
//! Each ray carries a time uniform in `[shutter_open, shutter_close]`.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use crate::geometry::Ray;
use crate::math::sample_concentric_disk;

#[derive(Clone, Debug)]
pub struct Camera {
    pub position: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    tan_half_fov: f32,
    pub width: u32,
    pub height: u32,
    pub aperture_radius: f32,
    pub focus_distance: f32,
    pub shutter: [f32; 2],
}

/// Why a camera cannot be built.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraError {
    /// `look_at` equals `position`.
    ZeroViewDirection,
    /// `up` is zero or parallel to the view direction.
    UpParallelToView,
    /// fov outside (0, 180) degrees.
    BadFov(f32),
    BadAperture(f32),
    BadFocusDistance(f32),
    BadShutter([f32; 2]),
    ZeroResolution,
}

impl std::fmt::Display for CameraError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CameraError::ZeroViewDirection => write!(f, "degenerate camera: look_at equals position"),
            CameraError::UpParallelToView => {
                write!(f, "degenerate camera: up is zero or parallel to the view direction")
            }
            CameraError::BadFov(v) => write!(f, "fov must be in (0, 180) degrees, got {v}"),
            CameraError::BadAperture(v) => write!(f, "aperture_radius must be >= 0 and finite, got {v}"),
            CameraError::BadFocusDistance(v) => write!(f, "focus_distance must be > 0 and finite, got {v}"),
            CameraError::BadShutter(s) => {
                write!(f, "shutter must be [open, close] with open <= close, got [{}, {}]", s[0], s[1])
            }
            CameraError::ZeroResolution => write!(f, "image resolution must be at least 1x1"),
        }
    }
}

/// One camera sample's random numbers.
#[derive(Copy, Clone, Debug)]
pub struct CameraSample {
    /// Raster position in `[0, W] x [0, H]`.
    pub raster: [f32; 2],
    pub lens: [f32; 2],
    /// In [0, 1): fraction of the shutter interval.
    pub time: f32,
}

impl Camera {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        position: Vec3,
        look_at: Vec3,
        up: Vec3,
        fov_x_degrees: f32,
        width: u32,
        height: u32,
        aperture_radius: f32,
        focus_distance: f32,
        shutter: [f32; 2],
    ) -> Result<Camera, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::ZeroResolution);
        }
        let view = look_at - position;
        if !(view.length_squared() > 0.0) || !view.is_finite() {
            return Err(CameraError::ZeroViewDirection);
        }
        let forward = view.normalize();
        let right = forward.cross(up);
        if !(right.length_squared() > 1e-12 * up.length_squared().max(1e-30)) || !right.is_finite() {
            return Err(CameraError::UpParallelToView);
        }
        let right = right.normalize();
        if !(fov_x_degrees > 0.0 && fov_x_degrees < 180.0) {
            return Err(CameraError::BadFov(fov_x_degrees));
        }
        if !(aperture_radius >= 0.0 && aperture_radius.is_finite()) {
            return Err(CameraError::BadAperture(aperture_radius));
        }
        if !(focus_distance > 0.0 && focus_distance.is_finite()) {
            return Err(CameraError::BadFocusDistance(focus_distance));
        }
        if !(shutter[0] <= shutter[1] && shutter[0].is_finite() && shutter[1].is_finite()) {
            return Err(CameraError::BadShutter(shutter));
        }
        Ok(Camera {
            position,
            right,
            up: right.cross(forward),
            forward,
            tan_half_fov: (0.5 * fov_x_degrees.to_radians()).tan(),
            width,
            height,
            aperture_radius,
            focus_distance,
            shutter,
        })
    }

    /// The ray differentials' frame (`crate::media::volume::ray`): the world-space
    /// right and up axes and the angular size of a pixel at the image
    /// centre, `2 tan(fov_x / 2) / width`.
    pub fn pixel_frame(&self) -> (Vec3, Vec3, f32) {
        (self.right, self.up, 2.0 * self.tan_half_fov / self.width.max(1) as f32)
    }

    /// Camera-space direction (not normalised, z = -1) through a raster point.
    pub fn camera_direction(&self, raster: [f32; 2]) -> Vec3 {
        let (w, h) = (self.width as f32, self.height as f32);
        let t = self.tan_half_fov;
        Vec3::new((2.0 * raster[0] / w - 1.0) * t, (1.0 - 2.0 * raster[1] / h) * t * h / w, -1.0)
    }

    fn to_world(&self, v: Vec3) -> Vec3 {
        self.right * v.x + self.up * v.y - self.forward * v.z
    }

    pub fn generate_ray(&self, s: &CameraSample) -> Ray {
        let dir_c = self.camera_direction(s.raster);
        let time = self.shutter[0] + s.time * (self.shutter[1] - self.shutter[0]);
        if self.aperture_radius == 0.0 {
            return Ray::new(self.position, self.to_world(dir_c).normalize(), time);
        }
        let (lx, ly) = sample_concentric_disk(s.lens);
        let lens = Vec3::new(lx * self.aperture_radius, ly * self.aperture_radius, 0.0);
        // dir_c.z == -1, so the focus plane point is dir_c * focus_distance.
        let focus = dir_c * self.focus_distance;
        let d = self.to_world(focus - lens).normalize();
        Ray::new(self.position + self.to_world(lens), d, time)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud64() -> Camera {
        Camera::new(Vec3::new(0.0, 0.0, 2.5), Vec3::ZERO, Vec3::Y, 30.0, 256, 256, 0.0, 1.0, [0.0, 0.0])
            .unwrap()
    }

    #[test]
    fn matches_cloud64_formula() {
        let c = cloud64();
        let t = 15f32.to_radians().tan();
        for (u, v) in [(0.0, 0.0), (128.0, 128.0), (10.5, 200.25), (256.0, 256.0)] {
            let r = c.generate_ray(&CameraSample { raster: [u, v], lens: [0.5, 0.5], time: 0.0 });
            let want = Vec3::new((2.0 * u / 256.0 - 1.0) * t, (1.0 - 2.0 * v / 256.0) * t, -1.0).normalize();
            assert!((r.d - want).length() < 1e-6, "{u},{v}: {} vs {want}", r.d);
        }
        // Row 0 at the top: v = 0 looks up.
        let top = c.generate_ray(&CameraSample { raster: [128.0, 0.0], lens: [0.0; 2], time: 0.0 });
        assert!(top.d.y > 0.0);
    }

    #[test]
    fn thin_lens_focuses_on_plane() {
        let c = Camera::new(Vec3::ZERO, -Vec3::Z, Vec3::Y, 40.0, 64, 32, 0.2, 3.0, [0.0, 1.0]).unwrap();
        let raster = [20.0, 7.0];
        let pin = c.camera_direction(raster) * 3.0; // world == camera here
        for lens in [[0.1, 0.9], [0.7, 0.3], [0.5, 0.5]] {
            let r = c.generate_ray(&CameraSample { raster, lens, time: 0.25 });
            let t = (-3.0 - r.o.z) / r.d.z;
            assert!((r.at(t) - pin).length() < 1e-5);
            assert_eq!(r.time, 0.25);
        }
    }

    #[test]
    fn degenerate_cameras_are_errors() {
        let e = Camera::new(Vec3::ONE, Vec3::ONE, Vec3::Y, 30.0, 8, 8, 0.0, 1.0, [0.0; 2]).unwrap_err();
        assert_eq!(e, CameraError::ZeroViewDirection);
        let e = Camera::new(Vec3::ZERO, Vec3::Y, Vec3::Y, 30.0, 8, 8, 0.0, 1.0, [0.0; 2]).unwrap_err();
        assert_eq!(e, CameraError::UpParallelToView);
        assert!(Camera::new(Vec3::ZERO, Vec3::X, Vec3::Y, 180.0, 8, 8, 0.0, 1.0, [0.0; 2]).is_err());
    }
}
