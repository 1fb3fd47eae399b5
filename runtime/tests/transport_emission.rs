//! Emission along rays: a uniformly emitting, purely absorbing homogeneous
//! box seen through its depth d gives L = Le / sigma_a (1 - exp(-sigma_a d)),
//! per channel, with each method.

use crate::transport_common;
use transport_common::*;

use glam::Vec3;
use nimbus_runtime::geometry::Ray;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::{HomogeneousMedium, Medium, MsParams};
use nimbus_runtime::settings::{Method, RenderSettings};

fn emitter(sigma_a: Rgb, le: Rgb) -> Medium {
    Medium::Homogeneous(HomogeneousMedium {
        region: cube(0.5),
        sigma_a,
        sigma_s: Rgb::ZERO,
        g: 0.0,
        emission: le,
        ms: MsParams::default(),
    })
}

#[test]
fn emitting_absorbing_box() {
    let sigma_a = Rgb::new(0.5, 2.0, 8.0);
    let le = Rgb::new(1.0, 3.0, 0.5);
    let d = 1.0;
    let want = le / sigma_a * (Rgb::ONE - (-sigma_a * d).exp());
    let ray = Ray::new(Vec3::new(0.1, -0.2, 3.0), -Vec3::Z, 0.0);
    // Tracking: collisions are random; 4.5 standard errors and 5%.
    let sc = scene(settings(Method::Tracking), vec![], vec![emitter(sigma_a, le)]);
    assert_near("tracking", ray_stats(&sc, ray, 16384, 1), want, 0.05);
    // Marching integrates a piecewise-constant medium in closed form, so
    // a homogeneous box is exact at any step (f32 rounding only).
    for step in [None, Some(0.3), Some(0.01), Some(5.0)] {
        let st = RenderSettings { march_step: step, ..settings(Method::Decoupled) };
        let sc = scene(st, vec![], vec![emitter(sigma_a, le)]);
        let e = ray_stats(&sc, ray, 64, 2);
        assert!(
            (e.mean - want).abs().max_element() <= 1e-5 * want.max_element(),
            "decoupled step {step:?}: {} vs {want}",
            e.mean
        );
        // Only the jitter varies between samples: f32 rounding.
        assert!(e.var.max_element() < 1e-10, "decoupled step {step:?}: emission is deterministic");
    }
}

/// Thin (sigma_a 1e-4) and dense (1e5) emitters: L -> Le d and Le / sigma_a.
/// Marching is exact (2%); tracking collects thin-medium emission only at
/// its rare collisions (probability 1e-4 per path, each worth Le / 1e-4),
/// so there it is held to 4.5 standard errors alone.
#[test]
fn thin_and_dense_emitters() {
    let le = Rgb::new(1.0, 2.0, 3.0);
    let ray = Ray::new(Vec3::new(0.0, 0.0, 3.0), -Vec3::Z, 0.0);
    for sa in [1e-4f32, 1e5] {
        // -expm1 in f64: 1 - exp(-1e-4) in f32 keeps only 3 digits.
        let want = le / sa * (-(-sa as f64).exp_m1()) as f32;
        for method in [Method::Tracking, Method::Decoupled] {
            let sc = scene(settings(method), vec![], vec![emitter(Rgb::splat(sa), le)]);
            let e = ray_stats(&sc, ray, 4096, 3);
            let rel = if method == Method::Tracking && sa < 1.0 { 10.0 } else { 0.02 };
            assert_near(&format!("{method:?} sigma_a {sa}"), e, want, rel);
        }
    }
}
