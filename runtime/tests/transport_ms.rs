//! The multiple-scattering approximation: with one octave it is exactly
//! single scattering (same seed: bit-identical samples); with the
//! defaults (a = b = c = 1/2) it stays below the brute-force multiple
//! scattering it imitates on a homogeneous slab, and its error against
//! brute force is reported.

mod transport_common;
use transport_common::*;

use glam::Vec3;
use nimbus_runtime::geometry::{Aabb, Ray};
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion, MsParams};
use nimbus_runtime::scene::{Method, MsMode, RenderSettings, Strategy};

/// A slab of thickness `d` under the sun, seen from above at an angle.
fn slab(sigma_t: f32, albedo: Rgb, g: f32, d: f32, ms: MsParams) -> Medium {
    Medium::Homogeneous(HomogeneousMedium {
        region: MediumRegion::Box(Aabb::new(Vec3::new(-50.0, -d, -50.0), Vec3::new(50.0, 0.0, 50.0))),
        sigma_a: (Rgb::ONE - albedo) * sigma_t,
        sigma_s: albedo * sigma_t,
        g,
        emission: Rgb::ZERO,
        ms,
    })
}

fn lights() -> Vec<Light> {
    vec![
        Light::distant(Vec3::new(0.3, 1.0, 0.2).normalize(), Rgb::splat(3.0), 0.0),
        Light::Point { position: Vec3::new(0.5, 0.5, 0.0), intensity: Rgb::splat(0.5) },
    ]
}

fn view() -> Ray {
    Ray::new(Vec3::new(0.0, 2.0, 2.0), Vec3::new(0.0, -1.0, -1.0).normalize(), 0.0)
}

/// ms = camera with N = 1 against plain single scattering (one volume
/// bounce, light sampling only): identical samples, bit for bit, for
/// tracking and marching, with equiangular sampling on and off.
#[test]
fn one_octave_is_single_scattering() {
    let ms = MsParams { octaves: 1, ..Default::default() };
    for method in [Method::Tracking, Method::Decoupled] {
        for equiangular in [true, false] {
            let base = RenderSettings { equiangular, ..settings(method) };
            let approx = scene(
                RenderSettings { ms: MsMode::Camera, ..base.clone() },
                lights(),
                vec![slab(2.0, Rgb::new(0.9, 0.8, 0.7), 0.6, 1.0, ms)],
            );
            let single = scene(
                RenderSettings { max_volume_bounces: 1, strategy: Strategy::LightOnly, ..base },
                lights(),
                vec![slab(2.0, Rgb::new(0.9, 0.8, 0.7), 0.6, 1.0, ms)],
            );
            let a = samples(&approx, view(), 512, 4);
            let b = samples(&single, view(), 512, 4);
            assert!(a.iter().any(|s| s.l.max_element() > 0.0));
            for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                assert_eq!(x.l, y.l, "{method:?} equiangular={equiangular}: sample {i}");
            }
        }
    }
}

/// Defaults (N = 8, a = b = c = 1/2) on thick slabs (optical depth 10 and
/// 40, albedo 0.9 and 0.99, g 0 and 0.7): the approximation is never
/// brighter than brute-force multiple scattering (one-sided test at 4.5
/// standard errors) and adds energy over single scattering. The relative
/// error against brute force is printed (run with --nocapture).
#[test]
fn defaults_are_energy_bounded_on_thick_slabs() {
    for (tau, albedo, g) in [(10.0, 0.9, 0.0), (40.0, 0.99, 0.7), (10.0, 0.99, 0.7)] {
        let m = || vec![slab(tau, Rgb::splat(albedo), g, 1.0, MsParams::default())];
        let brute = scene(
            RenderSettings { max_volume_bounces: 1000, rr_depth: 8, ..settings(Method::Tracking) },
            lights(),
            m(),
        );
        let approx =
            scene(RenderSettings { ms: MsMode::Camera, ..settings(Method::Tracking) }, lights(), m());
        let single = scene(
            RenderSettings {
                max_volume_bounces: 1,
                strategy: Strategy::LightOnly,
                ..settings(Method::Tracking)
            },
            lights(),
            m(),
        );
        let b = ray_stats(&brute, view(), 8192, 5);
        let a = ray_stats(&approx, view(), 8192, 6);
        let s = ray_stats(&single, view(), 8192, 7);
        for c in 0..3 {
            let se = (a.stderr[c].powi(2) + b.stderr[c].powi(2)).sqrt();
            assert!(
                a.mean[c] <= b.mean[c] + 4.5 * se,
                "tau {tau} albedo {albedo} g {g}: approximation {} brighter than brute force {}",
                a.mean[c],
                b.mean[c]
            );
            assert!(
                a.mean[c] > s.mean[c],
                "approximation {} not above single scattering {}",
                a.mean[c],
                s.mean[c]
            );
        }
        println!(
            "tau {tau} albedo {albedo} g {g}: single {:.5} approx {:.5} brute {:.5} (approx error {:+.1}%)",
            s.mean.x,
            a.mean.x,
            b.mean.x,
            100.0 * (a.mean.x / b.mean.x - 1.0)
        );
    }
}

/// camera_indirect adds the second vertex's approximated direct light: it
/// is brighter than camera alone. (It can exceed brute force: both
/// vertices' octaves stand for all higher orders, so orders beyond the
/// second count twice; the figures are printed.)
#[test]
fn camera_indirect_adds_a_bounce() {
    let m = || vec![slab(10.0, Rgb::splat(0.9), 0.3, 1.0, MsParams::default())];
    let mk = |ms| scene(RenderSettings { ms, ..settings(Method::Tracking) }, lights(), m());
    let cam = ray_stats(&mk(MsMode::Camera), view(), 8192, 8);
    let ind = ray_stats(&mk(MsMode::CameraIndirect), view(), 8192, 9);
    let brute = ray_stats(
        &scene(RenderSettings { max_volume_bounces: 1000, ..settings(Method::Tracking) }, lights(), m()),
        view(),
        8192,
        10,
    );
    let se = (cam.stderr.x.powi(2) + ind.stderr.x.powi(2)).sqrt();
    assert!(ind.mean.x > cam.mean.x + 3.0 * se, "{} vs {}", ind.mean.x, cam.mean.x);
    println!("camera {:.5} camera_indirect {:.5} brute force {:.5}", cam.mean.x, ind.mean.x, brute.mean.x);
}
