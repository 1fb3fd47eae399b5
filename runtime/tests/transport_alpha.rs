//! Camera-ray alpha (`1 - transmittance`) by each estimator
//! ([`AlphaMethod`]): ratio tracking, the camera path's own free flight,
//! and decoupled marching's table, against the closed form
//! `1 - avg_c exp(-sigma_t,c d)` of a box, homogeneous and shaded, grey
//! and chromatic; and the path estimator does no work of its own (fewer
//! shader calls than ratio tracking).
//!
//! Confidence: means within 4.5 standard errors (`assert_near`), so a
//! false alarm has probability about 1e-5 per check; the marched alpha is
//! biased by its step and gets 0.5% on top.

use crate::transport_common;
use transport_common::*;

use std::sync::Arc;

use glam::Vec3;
use nimbus_lang::ir::Literal;
use nimbus_runtime::geometry::Ray;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::Medium;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::settings::{AlphaMethod, Method, RenderSettings};
use nimbus_runtime::transport::{Counters, PathSample};

/// The alpha of every sample as a stats record (all three channels).
fn alpha_stats(v: &[PathSample]) -> Stats {
    let a: Vec<PathSample> =
        v.iter().map(|s| PathSample { l: Rgb::splat(s.alpha), ..PathSample::default() }).collect();
    stats(&a)
}

fn lights() -> Vec<Light> {
    vec![Light::distant(Vec3::new(0.3, 1.0, 0.2).normalize(), Rgb::splat(2.0), 0.0)]
}

/// Through the centre of `cube(0.5)`: one unit of medium.
fn view() -> Ray {
    Ray::new(Vec3::new(0.0, 0.0, 3.0), Vec3::new(0.0, 0.0, -1.0), 0.0)
}

/// The same box as a shaded volume (constant coefficients, so every
/// tracking step calls the shader).
fn shaded_box(sigma_a: Rgb, sigma_s: Rgb) -> Medium {
    let src =
        "volume fog(color sa = 0, color ss = 0) { Ci = absorption() * sa + henyey_greenstein(0.3) * ss; }";
    let m = compile::compile_source("fog.osl", src).unwrap();
    let inst = vec![
        ("sa".to_string(), Literal::Triple(sigma_a.to_array())),
        ("ss".to_string(), Literal::Triple(sigma_s.to_array())),
    ];
    let opts = VolumeOptions { region: Some(cube(0.5)), ..Default::default() };
    Medium::Shaded(Arc::new(ShadedVolume::new(&m, &inst, None, &opts).unwrap()))
}

#[test]
fn every_estimator_matches_the_closed_form() {
    let cases = [
        ("grey", Rgb::splat(0.3), Rgb::splat(0.9)),
        ("chromatic", Rgb::new(0.1, 0.6, 2.0), Rgb::new(0.4, 1.5, 0.2)),
        ("dense", Rgb::splat(2.0), Rgb::splat(6.0)),
    ];
    for (name, sigma_a, sigma_s) in cases {
        let sigma_t = sigma_a + sigma_s;
        let want = 1.0 - (0..3).map(|c| (-sigma_t[c]).exp()).sum::<f32>() / 3.0;
        for (method, alpha, extra) in [
            (Method::Tracking, AlphaMethod::Ratio, 0.0),
            (Method::Tracking, AlphaMethod::Path, 0.0),
            (Method::Decoupled, AlphaMethod::Ratio, 0.005),
        ] {
            for shaded in [false, true] {
                let st = RenderSettings { alpha, max_volume_bounces: 4, ..settings(method) };
                let m = if shaded {
                    shaded_box(sigma_a, sigma_s)
                } else {
                    homogeneous(cube(0.5), sigma_a, sigma_s, 0.3)
                };
                let a = alpha_stats(&samples(&scene(st, lights(), vec![m]), view(), 4096, 17));
                let what = format!("{name} {method:?} {alpha:?} shaded={shaded}");
                // The sample standard error is unreliable for rare
                // events (the path estimator in the dense box escapes
                // about once in 3,000 samples, and 4096 samples can have
                // none): floor it at a binary estimator's, sqrt(p (1 - p) / n).
                let binary = (want * (1.0 - want) / 4096.0).sqrt();
                let tol = extra * want + 4.5 * a.stderr.x.max(binary) + 1e-6;
                assert!(
                    (a.mean.x - want).abs() <= tol,
                    "{what}: alpha {} vs {want} (stderr {})",
                    a.mean.x,
                    a.stderr.x
                );
            }
        }
    }
}

/// The path estimator reuses the camera flight; ratio tracking walks the
/// whole ray again: at least 30% fewer shader calls through one unit of
/// sigma_t = 2 (measured: see the assertion message).
#[test]
fn path_alpha_costs_no_medium_evaluations() {
    let m = || vec![shaded_box(Rgb::splat(0.5), Rgb::splat(1.5))];
    let evals = |alpha| {
        let st = RenderSettings { alpha, max_volume_bounces: 1, ..settings(Method::Tracking) };
        let mut ctr = Counters::default();
        samples_counted(&scene(st, lights(), m()), view(), 2048, 5, &mut ctr);
        ctr.medium_evals
    };
    let (ratio, path) = (evals(AlphaMethod::Ratio), evals(AlphaMethod::Path));
    println!("shader calls: path alpha {path}, ratio alpha {ratio}");
    assert!(path * 10 < ratio * 7, "path alpha {path} shader calls, ratio alpha {ratio}");
}
