//! Helpers shared by the transport tests (included with `mod`).
#![allow(dead_code)]

use glam::Vec3;
use nimbus_runtime::build::Scene;
use nimbus_runtime::camera::Camera;
use nimbus_runtime::geometry::{Aabb, Ray};
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion, MsParams};
use nimbus_runtime::sampler::Sampler;
use nimbus_runtime::settings::{Method, RenderSettings};
use nimbus_runtime::transport::{Counters, PathSample, Scratch, Tracer};
use nimbus_tests::Moments;

/// Mean, standard error of the mean and per-sample variance per channel.
#[derive(Debug, Clone, Copy)]
pub struct Stats {
    pub mean: Rgb,
    pub stderr: Rgb,
    pub var: Rgb,
}

pub fn camera() -> Camera {
    Camera::new(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 30.0, 8, 8, 0.0, 1.0, [0.0, 0.0]).unwrap()
}

pub fn scene(st: RenderSettings, lights: Vec<Light>, media: Vec<Medium>) -> Scene {
    Scene::new(st, camera(), vec![], lights, media)
}

pub fn settings(method: Method) -> RenderSettings {
    RenderSettings { width: 8, height: 8, method, ..RenderSettings::default() }
}

pub fn homogeneous(region: MediumRegion, sigma_a: Rgb, sigma_s: Rgb, g: f32) -> Medium {
    Medium::Homogeneous(HomogeneousMedium {
        region,
        sigma_a,
        sigma_s,
        g,
        emission: Rgb::ZERO,
        ms: MsParams::default(),
    })
}

pub fn cube(h: f32) -> MediumRegion {
    MediumRegion::Box(Aabb::new(Vec3::splat(-h), Vec3::splat(h)))
}

/// Traces `n` paths along the fixed `ray` (sample indices 0..n of pixel
/// (0, 0) with `seed`), returning every sample.
pub fn samples(scene: &Scene, ray: Ray, n: u32, seed: u64) -> Vec<PathSample> {
    samples_counted(scene, ray, n, seed, &mut Counters::default())
}

/// [`samples`], adding the work done into `ctr`.
pub fn samples_counted(scene: &Scene, ray: Ray, n: u32, seed: u64, ctr: &mut Counters) -> Vec<PathSample> {
    let mut scratch = Scratch::default();
    (0..n)
        .map(|i| {
            let mut s = Sampler::new(seed, 0, 0, i);
            s.set_dimension(6);
            Tracer::new(scene, &mut s, &mut scratch, ctr).trace_path(ray)
        })
        .collect()
}

pub fn stats(v: &[PathSample]) -> Stats {
    let mut m = Moments::<3>::new();
    for s in v {
        assert!(s.is_finite(), "non-finite sample {s:?}");
        m.add(s.l.to_array().map(f64::from));
    }
    let rgb = |x: [f64; 3]| Rgb::new(x[0] as f32, x[1] as f32, x[2] as f32);
    Stats { mean: rgb(m.mean()), var: rgb(m.variance()), stderr: rgb(m.std_error()) }
}

pub fn ray_stats(scene: &Scene, ray: Ray, n: u32, seed: u64) -> Stats {
    stats(&samples(scene, ray, n, seed))
}

/// `|e - want| <= 4.5 stderr + 1e-5 |want|` (f32 rounding; a false alarm has probability ~1e-5 per
/// channel for near-normal means) and within `rel` of `want`.
pub fn assert_near(what: &str, e: Stats, want: Rgb, rel: f32) {
    for c in 0..3 {
        let d = (e.mean[c] - want[c]).abs();
        assert!(
            d <= 4.5 * e.stderr[c] + 1e-5 * want[c].abs() + 1e-9,
            "{what}: channel {c}: {} vs {} (stderr {})",
            e.mean[c],
            want[c],
            e.stderr[c]
        );
        assert!(
            d <= rel * want[c].abs() + 1e-9,
            "{what}: channel {c}: {} vs {} (rel {rel})",
            e.mean[c],
            want[c]
        );
    }
}

/// Two independent estimates agree within 4.5 combined standard errors.
pub fn assert_agree(what: &str, a: Stats, b: Stats) {
    for c in 0..3 {
        let se = (a.stderr[c].powi(2) + b.stderr[c].powi(2)).sqrt();
        let d = (a.mean[c] - b.mean[c]).abs();
        assert!(d <= 4.5 * se + 1e-7, "{what}: channel {c}: {} vs {} (stderr {se})", a.mean[c], b.mean[c]);
    }
}

/// Single scattering of an isotropic point light of intensity `i` at
/// `x_l` inside an infinite homogeneous medium, seen along `ray` from
/// `t = t0` to `t1` (both inside the medium, the ray origin too): the
/// integral of `T(t) sigma_s p(cos) I / r^2 T(r)` by the midpoint rule
/// with `cells` cells in the equiangular variable (exact to ~1e-6 for a
/// smooth integrand even when the light is close to the ray).
#[allow(clippy::too_many_arguments)]
pub fn point_single_scatter(
    ray: &Ray,
    x_l: Vec3,
    i: Rgb,
    sigma_t: Rgb,
    sigma_s: Rgb,
    g: f32,
    t0: f32,
    t1: f32,
) -> Rgb {
    let v = x_l - ray.o;
    let delta = v.dot(ray.d) as f64;
    let d = (v - delta as f32 * ray.d).length() as f64;
    let (ta, tb) = (((t0 as f64) - delta).atan2(d), ((t1 as f64) - delta).atan2(d));
    let cells = 200_000;
    let mut acc = [0.0f64; 3];
    for k in 0..cells {
        let th = ta + (k as f64 + 0.5) * (tb - ta) / cells as f64;
        let t = delta + d * th.tan();
        // dt = D / cos^2 dtheta; r^2 = D^2 / cos^2.
        let r2 = d * d + (t - delta) * (t - delta);
        let dt_dth = r2 / d;
        let p = ray.at(t as f32);
        let wi = (x_l - p).normalize();
        let cos = ray.d.dot(wi) as f64;
        let ph = (1.0 - (g as f64).powi(2))
            / (4.0 * std::f64::consts::PI * (1.0 + (g as f64).powi(2) - 2.0 * g as f64 * cos).powf(1.5));
        for c in 0..3 {
            let st = sigma_t[c] as f64;
            let f = (-st * t).exp() * sigma_s[c] as f64 * ph * i[c] as f64 / r2 * (-st * r2.sqrt()).exp();
            acc[c] += f * dt_dth * (tb - ta) / cells as f64;
        }
    }
    Rgb::new(acc[0] as f32, acc[1] as f32, acc[2] as f32)
}
