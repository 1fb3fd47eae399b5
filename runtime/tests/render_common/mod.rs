//! Shared helpers for the render tests (included with `mod`).
#![allow(dead_code)]

use glam::Vec3;
use nimbus_runtime::build::{Material, Scene};
use nimbus_runtime::camera::{Camera, CameraSample};
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::Medium;
use nimbus_runtime::sampler::Sampler;
use nimbus_runtime::settings::{RenderSettings, Strategy};
use nimbus_runtime::shapes::Shape;
use nimbus_runtime::transport::{Counters, Scratch, Tracer};
use nimbus_tests::Moments;

/// Per-channel mean and standard error of the mean over independent paths.
#[derive(Debug, Clone, Copy)]
pub struct Estimate {
    pub mean: Rgb,
    pub stderr: Rgb,
}

pub fn settings(w: u32, h: u32, strategy: Strategy) -> RenderSettings {
    RenderSettings { width: w, height: h, strategy, ..RenderSettings::default() }
}

pub fn camera(pos: Vec3, at: Vec3, fov: f32, w: u32, h: u32) -> Camera {
    let up = if (at - pos).normalize().dot(Vec3::Y).abs() > 0.99 { Vec3::Z } else { Vec3::Y };
    Camera::new(pos, at, up, fov, w, h, 0.0, 1.0, [0.0, 0.0]).unwrap()
}

pub fn scene(
    st: RenderSettings,
    cam: Camera,
    surfaces: Vec<(Shape, Material)>,
    lights: Vec<Light>,
    media: Vec<Medium>,
) -> Scene {
    Scene::new(st, cam, surfaces, lights, media)
}

/// Traces `n` camera paths through raster point `raster` (jittered over the
/// pixel containing it), sample indices 0..n with `seed`.
pub fn estimate(scene: &Scene, raster: [f32; 2], n: u32, seed: u64) -> Estimate {
    let mut m = Moments::<3>::new();
    let mut scratch = Scratch::default();
    let mut ctr = Counters::default();
    let (px, py) = (raster[0].floor(), raster[1].floor());
    for i in 0..n {
        let mut s = Sampler::new(seed, px as u32, py as u32, i);
        let j = s.get2();
        let lens = s.get2();
        let time = s.get1();
        let ray = scene.camera.generate_ray(&CameraSample { raster: [px + j[0], py + j[1]], lens, time });
        let r = Tracer::new(scene, &mut s, &mut scratch, &mut ctr).trace_path(ray);
        assert!(r.is_finite(), "non-finite sample {r:?}");
        m.add(r.l.to_array().map(f64::from));
    }
    let rgb = |x: [f64; 3]| Rgb::new(x[0] as f32, x[1] as f32, x[2] as f32);
    Estimate { mean: rgb(m.mean()), stderr: rgb(m.std_error()) }
}

/// Asserts two independent estimates agree: |a - b| <= z * sqrt(se_a^2 +
/// se_b^2) per channel (z = 4.5: a false alarm has probability ~1e-5 per
/// channel for near-normal means), and that the estimates are not both
/// trivially zero.
pub fn assert_agree(what: &str, a: Estimate, b: Estimate) {
    for c in 0..3 {
        let se = (a.stderr[c].powi(2) + b.stderr[c].powi(2)).sqrt();
        let d = (a.mean[c] - b.mean[c]).abs();
        assert!(
            d <= 4.5 * se + 1e-6,
            "{what}: channel {c}: {} vs {} (diff {d}, stderr {se})",
            a.mean[c],
            b.mean[c]
        );
    }
    assert!(a.mean.max_element() > 0.0, "{what}: estimate is zero");
}

/// Asserts an estimate matches an exact value within z = 4.5 standard errors
/// and a relative tolerance `rel` (both must hold).
pub fn assert_near(what: &str, e: Estimate, want: Rgb, rel: f32) {
    for c in 0..3 {
        let d = (e.mean[c] - want[c]).abs();
        assert!(
            d <= 4.5 * e.stderr[c] + 1e-6 * want[c].abs().max(1.0),
            "{what}: channel {c}: {} vs {} (stderr {})",
            e.mean[c],
            want[c],
            e.stderr[c]
        );
        assert!(
            d <= rel * want[c].abs() + 1e-7,
            "{what}: channel {c}: {} vs {} (rel tol {rel})",
            e.mean[c],
            want[c]
        );
    }
}
