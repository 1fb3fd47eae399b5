//! Equiangular sampling with one-sample MIS: unbiased against the
//! analytic single-scattering integral (quadrature) and against distance
//! sampling, for every local light type, and of lower variance near the
//! light.

use crate::transport_common;
use transport_common::*;

use glam::Vec3;
use nimbus_runtime::geometry::Ray;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::{Rgb, average};
use nimbus_runtime::settings::{Method, RenderSettings};
use nimbus_runtime::transport::Counters;

const SIGMA_A: Rgb = Rgb::new(0.2, 0.4, 0.1);
const SIGMA_S: Rgb = Rgb::new(0.8, 0.5, 1.2);
const G: f32 = 0.3;

fn single(method: Method, equiangular: bool) -> RenderSettings {
    RenderSettings { max_volume_bounces: 1, equiangular, ..settings(method) }
}

/// The ray starts inside a unit cube of medium and leaves it at t = 1.9;
/// a point light sits at distance `d` from it.
fn setup(d: f32, method: Method, equiangular: bool) -> (nimbus_runtime::build::Scene, Ray, Vec3) {
    setup_scaled(d, method, equiangular, 1.0)
}

/// [`setup`] with the medium's coefficients scaled by `k`.
fn setup_scaled(
    d: f32,
    method: Method,
    equiangular: bool,
    k: f32,
) -> (nimbus_runtime::build::Scene, Ray, Vec3) {
    let x_l = Vec3::new(0.1, d, 0.0);
    let sc = scene(
        single(method, equiangular),
        vec![Light::Point { position: x_l, intensity: Rgb::ONE }],
        vec![homogeneous(cube(1.0), SIGMA_A * k, SIGMA_S * k, G)],
    );
    (sc, Ray::new(Vec3::new(-0.9, 0.0, 0.0), Vec3::X, 0.0), x_l)
}

/// Equiangular MIS (tracking and decoupled marching, which is exact in a
/// homogeneous medium) and distance sampling alone all match the
/// quadrature of the single-scattering integral within 4.5 standard
/// errors and 2%, per channel of a chromatic medium.
#[test]
fn point_light_single_scattering_is_unbiased() {
    let (_, ray, x_l) = setup(0.3, Method::Tracking, true);
    let want = point_single_scatter(&ray, x_l, Rgb::ONE, SIGMA_A + SIGMA_S, SIGMA_S, G, 0.0, 1.9);
    for (method, eq, n) in
        [(Method::Tracking, true, 8192), (Method::Decoupled, true, 8192), (Method::Tracking, false, 32768)]
    {
        let (sc, ray, _) = setup(0.3, method, eq);
        let e = ray_stats(&sc, ray, n, 1);
        assert_near(&format!("{method:?} equiangular={eq}"), e, want, 0.02);
    }
}

/// Per-sample variance and work (medium evaluations plus shadow rays) per
/// path of equiangular MIS and of distance sampling alone, with the light
/// 0.03 from the ray and the medium's coefficients scaled by `k`.
fn variance_and_work(k: f32, n: u32) -> [(Stats, f64); 2] {
    [true, false].map(|eq| {
        let (sc, ray, _) = setup_scaled(0.03, Method::Tracking, eq, k);
        let mut ctr = Counters::default();
        let st = stats(&samples_counted(&sc, ray, n, if eq { 2 } else { 3 }, &mut ctr));
        (st, (ctr.medium_evals + ctr.shadow_rays) as f64 / n as f64)
    })
}

/// With the light 0.03 from the ray the integrand has a 1/r^2 spike that
/// distance sampling hits rarely. In a thin medium (optical depth 0.5-0.8
/// along the ray) the per-sample variance of the equiangular estimator is
/// at least 15x lower (measured 28x; 79x at a third of the density); at
/// optical depth 1.7-2.5 at least 5x (measured 7x: there the flight's
/// pass-or-collide estimate of the camera transmittance, which spares
/// heterogeneous media a ratio-tracking walk per sample, costs variance
/// that an exact homogeneous transmittance would not). Sample variances
/// of 16384 paths are accurate to a few percent for the equiangular
/// estimator and underestimate the heavy-tailed distance one, so the
/// checks are conservative.
#[test]
fn equiangular_variance_is_lower_near_the_light() {
    for (k, gain) in [(0.3, 15.0), (1.0, 5.0)] {
        let [(a, _), (b, _)] = variance_and_work(k, 16384);
        println!("k {k}: variance equiangular {} distance {}", a.var, b.var);
        for c in 0..3 {
            assert!(
                a.var[c] * gain < b.var[c],
                "k {k} channel {c}: equiangular {} vs distance {}",
                a.var[c],
                b.var[c]
            );
        }
    }
}

/// Dense media: the ray enters the cube 0.1 below its top face, and a
/// point light sits 0.05 above that face, 0.2 past the entry, so light
/// reaches the ray through optical depths of about 1.5-4 (coefficients
/// scaled by 10) and 4.5-12 (by 30) near the entry while the rest of the
/// ray is opaque. Equiangular sampling is never worse than distance
/// sampling alone, by variance times work (medium evaluations plus
/// shadow rays) per path: its estimator leaves the dense parts of the
/// ray to the collisions (`eq_share` in [`nimbus_runtime::transport`]).
/// Measured ratios, distance over equiangular: 0.97 and 0.97, equal
/// within the estimates' error. The check allows 10% for that error.
#[test]
fn equiangular_is_not_worse_in_dense_media() {
    let ray = Ray::new(Vec3::new(-1.5, 0.9, 0.0), Vec3::X, 0.0);
    for k in [10.0, 30.0] {
        let [(a, wa), (b, wb)] = [true, false].map(|eq| {
            let sc = scene(
                single(Method::Tracking, eq),
                vec![Light::Point { position: Vec3::new(-0.8, 1.05, 0.0), intensity: Rgb::ONE }],
                vec![homogeneous(cube(1.0), SIGMA_A * k, SIGMA_S * k, G)],
            );
            let mut ctr = Counters::default();
            let n = 1 << 16;
            let st = stats(&samples_counted(&sc, ray, n, if eq { 4 } else { 5 }, &mut ctr));
            (st, (ctr.medium_evals + ctr.shadow_rays) as f64 / n as f64)
        });
        assert_agree(&format!("k {k}"), a, b);
        let ea = average(a.var) as f64 * wa;
        let eb = average(b.var) as f64 * wb;
        println!(
            "k {k}: mean {} equiangular variance {} work {wa:.2}; distance variance {} work {wb:.2}; ratio {:.2}",
            a.mean,
            a.var,
            b.var,
            eb / ea
        );
        assert!(ea <= 1.1 * eb, "k {k}: equiangular {ea} against distance {eb}");
    }
}

/// Spot, quad, disk and sphere lights: equiangular MIS and distance
/// sampling agree (both unbiased), for tracking and marching.
#[test]
fn area_and_spot_lights_agree_with_distance_sampling() {
    let lights = [
        Light::Spot {
            position: Vec3::new(0.0, 0.4, 0.0),
            direction: Vec3::new(0.0, -1.0, 0.0),
            intensity: Rgb::splat(2.0),
            cos_outer: 30f32.to_radians().cos(),
            cos_inner: 20f32.to_radians().cos(),
        },
        Light::Quad {
            corner: Vec3::new(-0.2, 0.3, -0.2),
            edge1: Vec3::new(0.4, 0.0, 0.0),
            edge2: Vec3::new(0.0, 0.0, 0.4),
            radiance: Rgb::splat(3.0),
            two_sided: true,
        },
        Light::Disk {
            center: Vec3::new(0.3, -0.25, 0.0),
            normal: Vec3::Y,
            radius: 0.15,
            radiance: Rgb::splat(4.0),
            two_sided: false,
        },
        Light::Sphere { center: Vec3::new(-0.2, 0.25, 0.1), radius: 0.1, radiance: Rgb::splat(5.0) },
    ];
    let ray = Ray::new(Vec3::new(-0.9, 0.0, 0.0), Vec3::X, 0.0);
    for (k, l) in lights.iter().enumerate() {
        for method in [Method::Tracking, Method::Decoupled] {
            let mk = |eq| {
                scene(
                    RenderSettings { max_volume_bounces: 2, ..single(method, eq) },
                    vec![l.clone()],
                    vec![homogeneous(cube(1.0), SIGMA_A, SIGMA_S, G)],
                )
            };
            let a = ray_stats(&mk(true), ray, 8192, 10 + k as u64);
            let b = ray_stats(&mk(false), ray, 8192, 20 + k as u64);
            assert!(a.mean.min_element() > 0.0, "{}: zero estimate", l.name());
            assert_agree(&format!("{} {method:?}", l.name()), a, b);
        }
    }
}
