//! Equiangular sampling with one-sample MIS: unbiased against the
//! analytic single-scattering integral (quadrature) and against distance
//! sampling, for every local light type, and of lower variance near the
//! light.

mod transport_common;
use transport_common::*;

use glam::Vec3;
use nimbus_runtime::geometry::Ray;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::scene::{Method, RenderSettings};

const SIGMA_A: Rgb = Rgb::new(0.2, 0.4, 0.1);
const SIGMA_S: Rgb = Rgb::new(0.8, 0.5, 1.2);
const G: f32 = 0.3;

fn single(method: Method, equiangular: bool) -> RenderSettings {
    RenderSettings { max_volume_bounces: 1, equiangular, ..settings(method) }
}

/// The ray starts inside a unit cube of medium and leaves it at t = 1.9;
/// a point light sits at distance `d` from it.
fn setup(d: f32, method: Method, equiangular: bool) -> (nimbus_runtime::scene::Scene, Ray, Vec3) {
    let x_l = Vec3::new(0.1, d, 0.0);
    let sc = scene(
        single(method, equiangular),
        vec![Light::Point { position: x_l, intensity: Rgb::ONE }],
        vec![homogeneous(cube(1.0), SIGMA_A, SIGMA_S, G)],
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

/// With the light 0.03 from the ray the integrand has a 1/r^2 spike that
/// distance sampling hits rarely: the per-sample variance of the
/// equiangular MIS estimator is at least 10x lower (measured ratio is far
/// larger; sample variances of 16384 paths are accurate to a few percent
/// for the MIS estimator and underestimate the heavy-tailed distance one,
/// so the check is conservative).
#[test]
fn equiangular_variance_is_lower_near_the_light() {
    let (eq_scene, ray, _) = setup(0.03, Method::Tracking, true);
    let (dist_scene, _, _) = setup(0.03, Method::Tracking, false);
    let a = ray_stats(&eq_scene, ray, 16384, 2);
    let b = ray_stats(&dist_scene, ray, 16384, 3);
    for c in 0..3 {
        assert!(a.var[c] * 10.0 < b.var[c], "channel {c}: equiangular {} vs distance {}", a.var[c], b.var[c]);
    }
    println!("variance equiangular {} distance {}", a.var, b.var);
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
