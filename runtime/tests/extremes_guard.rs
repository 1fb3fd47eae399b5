//! A shader producing NaN, infinite and negative coefficients, rendered
//! next to a well-behaved one: the guard sets the bad components to 0 and
//! counts them *per volume*, the render summary names the bad volume (its
//! place, its name and its shader's name) with its count, the image stays
//! finite, and the other volume's pixels keep their analytic value.
//!
//! The scene: two boxes side by side in a unit sky, seen from far away
//! through a 3-degree field of view (every chord through a box is within
//! 3e-4 of its 1.5 depth). Left: a clean absorber (sigma_a 0.5). Right:
//! `bad`, whose absorption is (-1, 0.5, exp(1000) = +Inf): the guard keeps
//! only the green 0.5. So both boxes have closed-form transmittances:
//! exp(-0.75) in every channel on the left, (1, exp(-0.75), 1) on the right.
//! Tolerance: 4.5 standard errors of the pixel (from the film's own error
//! estimate) plus 1e-3 relative for the chord spread.

use crate::render_common;

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use glam::Vec3;
use nimbus_runtime::build::Scene;
use nimbus_runtime::geometry::Aabb;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::media::{Medium, MediumRegion};
use nimbus_runtime::render::{Silent, render, summary};
use nimbus_runtime::settings::Strategy;
use nimbus_runtime::sky::Sky;
use render_common::*;

const GOOD: &str = "volume good(float k = 0.5) { Ci = absorption() * k; }";
const BAD: &str = "volume bad(float k = 1000.0) { Ci = absorption() * color(-1.0, 0.5, exp(k)); }";

fn shaded(file: &str, src: &str, min: Vec3, max: Vec3) -> Medium {
    let m = compile::compile_source(file, src).unwrap();
    let opts = VolumeOptions {
        name: file.into(),
        region: Some(MediumRegion::Box(Aabb::new(min, max))),
        ..VolumeOptions::default()
    };
    Medium::Shaded(Arc::new(ShadedVolume::new(&m, &[], None, &opts).unwrap()))
}

fn two_boxes(threads: usize) -> Scene {
    let (w, h) = (20, 8);
    let mut st = settings(w, h, Strategy::Mis);
    st.spp = 16;
    st.threads = threads;
    st.tile_size = 4;
    let half = Vec3::new(0.6, 0.6, 0.75);
    let media = vec![
        shaded("good.osl", GOOD, Vec3::new(-1.25, 0.0, 0.0) - half, Vec3::new(-1.25, 0.0, 0.0) + half),
        shaded("bad.osl", BAD, Vec3::new(1.25, 0.0, 0.0) - half, Vec3::new(1.25, 0.0, 0.0) + half),
    ];
    // 5 units across at distance 100: fov 2 atan(2.5 / 100).
    let fov = 2.0 * (2.5f32 / 100.0).atan().to_degrees();
    scene(
        st,
        camera(Vec3::Z * 100.0, Vec3::ZERO, fov, w, h),
        vec![],
        vec![Light::Sky(Sky::constant(Rgb::ONE))],
        media,
    )
}

#[test]
fn a_bad_shader_is_guarded_counted_and_named_and_the_other_volume_is_unaffected() {
    let cancel = AtomicBool::new(false);
    let sc = two_boxes(2);
    let (film, stats) = render(&sc, &Silent, &cancel).unwrap();

    // Finite everywhere, nothing dropped.
    assert_eq!(stats.nan_samples, 0);
    for (name, ch) in film.channels() {
        assert!(ch.iter().all(|v| v.is_finite()), "channel {name} has a non-finite value");
    }

    // Per-volume counters: only the bad volume is guarded, three components
    // per evaluation: sigma_a's negative red and infinite blue, and the
    // closure's emission blue, 0 * Inf = NaN (as in OSL, the weight scales
    // every coefficient of the closure).
    assert_eq!(stats.volumes.len(), 2, "{:?}", stats.volumes);
    let (good, bad) = (&stats.volumes[0], &stats.volumes[1]);
    assert_eq!((good.index, good.name.as_str(), good.shader.as_str()), (0, "good.osl", "good"));
    assert_eq!((bad.index, bad.name.as_str(), bad.shader.as_str()), (1, "bad.osl", "bad"));
    assert!(good.stats.evals > 0 && bad.stats.evals > 0, "{:?}", stats.volumes);
    assert_eq!(good.stats.guarded, 0);
    assert!(!good.has_problems());
    // Extinction-only evaluations (transmittance) compute no emission,
    // so they guard two components.
    let full = bad.stats.evals - bad.stats.extinction_evals;
    assert_eq!(bad.stats.guarded, 3 * full + 2 * bad.stats.extinction_evals, "{:?}", bad.stats);
    assert_eq!(stats.shaders.guarded, bad.stats.guarded, "the total is the sum of the volumes");

    // The summary names the bad volume with its count, and only it.
    let text = summary(&stats, &[]);
    let line = text.lines().find(|l| l.contains("volume 2")).unwrap_or_else(|| panic!("{text}"));
    assert!(
        line.contains("\"bad.osl\"")
            && line.contains("shader bad")
            && line.contains(&format!("{} guarded coefficients", bad.stats.guarded)),
        "{line}"
    );
    assert!(!text.contains("volume 1 "), "the clean volume is not reported:\n{text}");

    // Both boxes keep their closed-form transmittance (pixel columns 3-6
    // see the left box, 13-16 the right one; rows 2-5 are inside both).
    let t = (-0.75f32).exp();
    for y in 2..6 {
        for (xs, want) in [(3..7, Rgb::splat(t)), (13..17, Rgb::new(1.0, t, 1.0))] {
            for x in xs {
                let (m, e) = (film.rgb(x, y), film.error_rgb(x, y));
                for c in 0..3 {
                    let d = (m[c] - want[c]).abs();
                    assert!(
                        d <= 4.5 * e[c] + 1e-3 * want[c],
                        "pixel ({x}, {y}) channel {c}: {} vs {}",
                        m[c],
                        want[c]
                    );
                }
            }
        }
    }

    // Deterministic at any thread count: the same image and the same counts.
    let (film1, stats1) = render(&two_boxes(1), &Silent, &cancel).unwrap();
    assert_eq!(film1.channels(), film.channels());
    let counts =
        |s: &nimbus_runtime::render::RenderStats| s.volumes.iter().map(|v| v.stats).collect::<Vec<_>>();
    assert_eq!(counts(&stats1), counts(&stats));
}
