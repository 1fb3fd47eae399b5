//! Error estimates, adaptive sampling and time limits, end to end through
//! `render::render`.

use crate::render_common;
use render_common::*;

use std::sync::atomic::AtomicBool;

use glam::Vec3;
use nimbus_runtime::build::Scene;
use nimbus_runtime::film::Film;
use nimbus_runtime::geometry::Aabb;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion};
use nimbus_runtime::render::{RenderStats, Silent, StopReason, render};
use nimbus_runtime::settings::Strategy;
use nimbus_runtime::sky::Sky;

/// A `w x h` view of a unit sky; a scattering slab (albedo 0.8, optical
/// depth 1.6) fills the part of the view with x > `x_min` (world units at
/// the slab; the view is about 2.9 units wide).
fn slab_scene(w: u32, h: u32, x_min: f32) -> Scene {
    let mut st = settings(w, h, Strategy::Mis);
    st.max_volume_bounces = 1000;
    let m = Medium::Homogeneous(HomogeneousMedium {
        region: MediumRegion::Box(Aabb::new(Vec3::new(x_min, -10.0, -1.0), Vec3::new(10.0, 10.0, 0.0))),
        sigma_a: Rgb::splat(0.32),
        sigma_s: Rgb::splat(1.28),
        g: 0.3,
        emission: Rgb::ZERO,
        ms: Default::default(),
    });
    scene(
        st,
        camera(Vec3::Z * 4.0, Vec3::ZERO, 40.0, w, h),
        vec![],
        vec![Light::Sky(Sky::constant(Rgb::new(1.0, 0.8, 0.6)))],
        vec![m],
    )
}

fn run(sc: &Scene) -> (Film, RenderStats) {
    render(sc, &Silent, &AtomicBool::new(false)).unwrap()
}

/// The film's standard-error estimate against the spread of the pixel
/// means across 48 seeds (16 spp, 64 pixels, all looking at the slab).
/// R = sum of empirical variances / sum of estimated variances. Its
/// sampling error is about sqrt(2/47/64) = 2.6%, so for a Monte Carlo
/// estimator R lies in [0.87, 1.13] with ~5 sigma confidence; the Sobol
/// sampler can make the true error smaller than the Monte Carlo estimate
/// (R < 1, a conservative estimate), so the accepted range is [0.5, 1.15]:
/// the estimate never understates the error by more than noise, and
/// overstates it at most twofold.
#[test]
fn variance_estimate_matches_the_spread_across_seeds() {
    let mut sc = slab_scene(8, 8, -10.0);
    sc.settings.spp = 16;
    let seeds = 48;
    let n = 64;
    let (mut s1, mut s2, mut est) = (vec![0.0f64; n], vec![0.0f64; n], vec![0.0f64; n]);
    for seed in 0..seeds {
        sc.settings.seed = 1000 + seed;
        let (film, _) = run(&sc);
        for (i, p) in film.pixels().iter().enumerate() {
            let y = p.luminance();
            s1[i] += y;
            s2[i] += y * y;
            est[i] += p.variance_of_mean(3).unwrap();
        }
    }
    let k = seeds as f64;
    let emp: f64 = (0..n).map(|i| (s2[i] - s1[i] * s1[i] / k) / (k - 1.0)).sum();
    let est: f64 = est.iter().sum::<f64>() / k;
    let r = emp / est;
    assert!(est > 0.0);
    assert!((0.5..=1.15).contains(&r), "empirical / estimated variance = {r}");
}

/// Adaptive sampling on a half-sky, half-slab view: every pixel reaches the
/// target, the sky pixels stop at min_spp, the total cost (image plus
/// decision samples) is well below a uniform render at the count the
/// noisiest pixel needed, the image is the same at 1 and 2 threads, and it
/// agrees with a 2048-spp uniform reference pixel by pixel and on average
/// (the bias test: the summed difference over the slab pixels is within
/// 4.5 of its standard errors).
#[test]
fn adaptive_reaches_the_target_cheaper_and_without_bias() {
    let (w, h) = (8, 4);
    let mut sc = slab_scene(w, h, 0.0);
    sc.settings.sampling.target_error = Some(0.03);
    sc.settings.sampling.min_spp = 16;
    sc.settings.sampling.max_spp = Some(4096);
    sc.settings.threads = 1;
    let (a, st) = run(&sc);
    sc.settings.threads = 2;
    let (a2, _) = run(&sc);
    assert!(a.channels() == a2.channels(), "adaptive image differs between 1 and 2 threads");
    assert_eq!(st.stop, StopReason::Converged);
    assert_eq!(st.converged_pixels, st.pixels, "{st:?}");
    assert_eq!(st.spp_min, 16, "sky pixels have no variance and stop at once");
    assert!(st.spp_max >= 128, "{st:?}");
    let cost = st.samples + st.decision_samples;
    let uniform = st.pixels * st.spp_max as u64;
    assert!((cost as f64) < 0.75 * uniform as f64, "adaptive {cost} vs uniform {uniform}");
    let rmse = a.relative_rmse().unwrap();
    assert!(rmse < 1.5 * 0.03, "estimated relative RMSE {rmse}");

    let mut r = slab_scene(w, h, 0.0);
    r.settings.spp = 2048;
    let (refr, _) = run(&r);
    let (mut sum_d, mut sum_v) = (0.0f64, 0.0f64);
    for y in 0..h {
        for x in 0..w {
            let (pa, pr) = (a.rgb(x, y), refr.rgb(x, y));
            let (ea, er) = (a.error_rgb(x, y), refr.error_rgb(x, y));
            for c in 0..3 {
                let d = (pa[c] - pr[c]) as f64;
                let v = (ea[c] as f64).powi(2) + (er[c] as f64).powi(2);
                assert!(
                    d.abs() <= 4.5 * v.sqrt() + 1e-6,
                    "pixel ({x}, {y}) channel {c}: {} vs {}",
                    pa[c],
                    pr[c]
                );
                sum_d += d;
                sum_v += v;
            }
        }
    }
    assert!(sum_d.abs() <= 4.5 * sum_v.sqrt(), "summed difference {sum_d} vs stderr {}", sum_v.sqrt());
}

/// A time limit renders whole passes: with a limit shorter than any pass
/// the first pass (1 spp) still completes and is exactly the uniform 1-spp
/// image; with time to spare and max_spp = 4 it stops after passes 1, 2, 4
/// with exactly the uniform 4-spp image.
#[test]
fn time_limited_renders_are_whole_uniform_passes() {
    let mut sc = slab_scene(8, 4, 0.0);
    sc.settings.sampling.time_limit = Some(1e-9);
    let (f, st) = run(&sc);
    assert_eq!((st.passes, st.spp_min, st.spp_max, st.stop), (1, 1, 1, StopReason::TimeLimit));
    let mut u = slab_scene(8, 4, 0.0);
    u.settings.spp = 1;
    assert!(f.channels() == run(&u).0.channels());

    sc.settings.sampling.time_limit = Some(1000.0);
    sc.settings.sampling.max_spp = Some(4);
    let (f, st) = run(&sc);
    assert_eq!((st.passes, st.spp_min, st.spp_max, st.stop), (3, 4, 4, StopReason::Done));
    u.settings.spp = 4;
    assert!(f.channels() == run(&u).0.channels());

    // A limit too large for an `Instant` is no limit (not a panic).
    sc.settings.sampling.time_limit = Some(f32::MAX);
    sc.settings.sampling.max_spp = Some(2);
    let (_, st) = run(&sc);
    assert_eq!((st.passes, st.spp_max, st.stop), (2, 2, StopReason::Done));
}
