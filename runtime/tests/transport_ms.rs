//! The multiple-scattering approximation (module docs of
//! `nimbus_runtime::transport::ms`):
//! - with one octave it is exactly single scattering (same seed:
//!   bit-identical samples);
//! - with the defaults it is energy-bounded: never brighter than the
//!   brute-force multiple scattering it imitates (thin, thick, absorbing
//!   and conservative slabs; cloud64 against Mitsuba's brute force), and
//!   never darker than single scattering;
//! - it stays finite at the numerical extremes;
//! - the multi-octave ratio tracking is unbiased for every octave, and its
//!   single-octave path is the plain transmittance estimator bit for bit.
//!
//! Confidence: the energy bound is one-sided at 3 combined standard errors
//! (a correct approximation that sat exactly at brute force would fail
//! with probability 0.13% per channel; the measured ones sit well below).
//! Seeds are fixed, so every test is deterministic.

use crate::cloud64_common;
use crate::transport_common;
use transport_common::*;

use std::sync::Arc;

use glam::Vec3;
use nimbus_lang::ir::Literal;
use nimbus_runtime::build::Scene;
use nimbus_runtime::build::ms_octaves::{MAX_OCTAVES, Octaves};
use nimbus_runtime::geometry::{Aabb, Ray};
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::volume::ray::RayContext;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion, MsParams};
use nimbus_runtime::sampler::Sampler;
use nimbus_runtime::settings::{Method, MsMode, RenderSettings, Strategy};
use nimbus_runtime::transport::Walker;
use nimbus_runtime::transport::{Counters, transmittance};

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

/// Single scattering: one volume bounce, light sampling only.
fn single_settings(method: Method) -> RenderSettings {
    RenderSettings { max_volume_bounces: 1, strategy: Strategy::LightOnly, ..settings(method) }
}

fn brute_settings(method: Method) -> RenderSettings {
    RenderSettings { max_volume_bounces: 1000, rr_depth: 8, ..settings(method) }
}

fn approx_settings(method: Method, ms: MsMode) -> RenderSettings {
    RenderSettings { ms, ..settings(method) }
}

/// ms = camera with N = 1 against plain single scattering (one volume
/// bounce, light sampling only): identical samples, bit for bit, for
/// tracking and marching, with equiangular sampling on and off.
#[test]
fn one_octave_is_single_scattering() {
    let ms = MsParams { octaves: 1, ..Default::default() };
    for method in [Method::Tracking, Method::Decoupled] {
        for equiangular in [true, false] {
            let m = || vec![slab(2.0, Rgb::new(0.9, 0.8, 0.7), 0.6, 1.0, ms)];
            let approx = scene(
                RenderSettings { equiangular, ..approx_settings(method, MsMode::Camera) },
                lights(),
                m(),
            );
            let single = scene(RenderSettings { equiangular, ..single_settings(method) }, lights(), m());
            let a = samples(&approx, view(), 512, 4);
            let b = samples(&single, view(), 512, 4);
            assert!(a.iter().any(|s| s.l.max_element() > 0.0));
            for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                assert_eq!(x.l, y.l, "{method:?} equiangular={equiangular}: sample {i}");
            }
        }
    }
}

/// Defaults (N = 8, a = b = c = 1/2) on slabs from optically thin (tau
/// 0.02) to thick (tau 100), absorbing (albedo 0.5) to conservative
/// (albedo 1), isotropic and forward scattering: single scattering <=
/// approximation <= brute force, each one-sided at 3 combined standard
/// errors, per channel, for `ms = "camera"` and `"camera_indirect"`. The
/// figures are printed with --nocapture.
#[test]
fn defaults_are_energy_bounded_on_slabs() {
    let cases: [(f32, f32, f32, u32); 8] = [
        (0.02, 0.9, 0.0, 65536),
        (10.0, 0.2, 0.0, 4096),
        (0.1, 1.0, 0.5, 65536),
        (1.0, 0.5, 0.3, 4096),
        (10.0, 0.5, 0.0, 4096),
        (10.0, 0.9, 0.0, 4096),
        (10.0, 1.0, 0.7, 2048),
        (100.0, 0.9, 0.3, 2048),
    ];
    for (k, &(tau, albedo, g, n)) in cases.iter().enumerate() {
        let m = || vec![slab(tau, Rgb::splat(albedo), g, 1.0, MsParams::default())];
        let seed = 100 + 4 * k as u64;
        let b = ray_stats(&scene(brute_settings(Method::Tracking), lights(), m()), view(), n, seed);
        let s = ray_stats(&scene(single_settings(Method::Tracking), lights(), m()), view(), n, seed + 1);
        for (j, mode) in [MsMode::Camera, MsMode::CameraIndirect].into_iter().enumerate() {
            let a = ray_stats(
                &scene(approx_settings(Method::Tracking, mode), lights(), m()),
                view(),
                n,
                seed + 2 + j as u64,
            );
            for c in 0..3 {
                let se = (a.stderr[c].powi(2) + b.stderr[c].powi(2)).sqrt();
                assert!(
                    a.mean[c] - 3.0 * se <= b.mean[c],
                    "{mode:?} tau {tau} albedo {albedo} g {g}: approximation {} brighter than brute force {} (se {se})",
                    a.mean[c],
                    b.mean[c]
                );
                let se = (a.stderr[c].powi(2) + s.stderr[c].powi(2)).sqrt();
                assert!(
                    a.mean[c] + 3.0 * se >= s.mean[c],
                    "{mode:?} tau {tau} albedo {albedo} g {g}: approximation {} below single scattering {} (se {se})",
                    a.mean[c],
                    s.mean[c]
                );
            }
            println!(
                "{mode:?} tau {tau} albedo {albedo} g {g}: single {:.5} approx {:.5} (se {:.5}) brute {:.5} (se {:.5}): \
                 approx captures {:.0}% of the light beyond single scattering",
                s.mean.x,
                a.mean.x,
                a.stderr.x,
                b.mean.x,
                b.stderr.x,
                100.0 * (a.mean.x - s.mean.x) / (b.mean.x - s.mean.x)
            );
        }
    }
}

/// In an optically thin slab the approximation converges to single
/// scattering (the seed's sum tended to 2x): at tau = 1e-3 it is within
/// 0.5% of it (the light scattered more than once is O(tau log tau)).
#[test]
fn thin_medium_converges_to_single_scattering() {
    let m = || vec![slab(1e-3, Rgb::splat(0.9), 0.3, 1.0, MsParams::default())];
    for method in [Method::Tracking, Method::Decoupled] {
        let a = ray_stats(&scene(approx_settings(method, MsMode::Camera), lights(), m()), view(), 1024, 31);
        let s = ray_stats(&scene(single_settings(method), lights(), m()), view(), 1024, 31);
        for c in 0..3 {
            assert!(a.mean[c] >= s.mean[c] && a.mean[c] <= 1.005 * s.mean[c], "{method:?}: {a:?} vs {s:?}");
        }
    }
}

/// camera_indirect adds the second vertex's approximated direct light: it
/// is brighter than camera alone (by more than 3 combined standard errors)
/// and, since only its last vertex sums the octaves, still no brighter
/// than brute force (one-sided, 3 standard errors).
#[test]
fn camera_indirect_adds_a_bounce() {
    let m = || vec![slab(10.0, Rgb::splat(0.9), 0.3, 1.0, MsParams::default())];
    let mk = |ms| scene(RenderSettings { ms, ..settings(Method::Tracking) }, lights(), m());
    let cam = ray_stats(&mk(MsMode::Camera), view(), 4096, 8);
    let ind = ray_stats(&mk(MsMode::CameraIndirect), view(), 4096, 9);
    let brute = ray_stats(&scene(brute_settings(Method::Tracking), lights(), m()), view(), 4096, 10);
    let se = (cam.stderr.x.powi(2) + ind.stderr.x.powi(2)).sqrt();
    assert!(ind.mean.x > cam.mean.x + 3.0 * se, "{} vs {}", ind.mean.x, cam.mean.x);
    let se = (brute.stderr.x.powi(2) + ind.stderr.x.powi(2)).sqrt();
    assert!(ind.mean.x - 3.0 * se <= brute.mean.x, "{} vs brute force {}", ind.mean.x, brute.mean.x);
    println!("camera {:.5} camera_indirect {:.5} brute force {:.5}", cam.mean.x, ind.mean.x, brute.mean.x);
}

/// cloud64 (albedo 0.9, g 0.5, sun and sky), every 8th pixel in x and y,
/// with the root shader's defaults: the mean is at most Mitsuba's
/// brute-force mean over the same pixels (2048 spp; its noise is
/// negligible), one-sided at 3 standard errors of our mean (from the
/// per-pixel sample variances), and above single scattering (Mitsuba's d2
/// reference) by more than 3 standard errors.
fn cloud64_bound(mode: MsMode, spp: u32) {
    use cloud64_common::*;
    use nimbus_runtime::film::Film;
    use nimbus_runtime::render::render_pixel;
    use nimbus_runtime::transport::Scratch;
    let mut s = load_scene("cloud64_ms.toml", spp, 3);
    s.settings.ms = mode;
    let px = lattice(8, 3);
    let mut film = Film::new(s.settings.width, s.settings.height);
    let (mut scratch, mut ctr) = (Scratch::default(), Counters::default());
    let (mut sum, mut var) = (0.0f64, 0.0f64);
    for &(x, y) in &px {
        assert_eq!(render_pixel(&s, x, y, film.pixel_mut(x, y), &mut scratch, &mut ctr), 0);
        let p = film.pixel(x, y);
        for c in 0..3 {
            sum += film.rgb(x, y)[c] as f64;
            var += p.variance_of_mean(c).unwrap();
        }
    }
    let k = (3 * px.len()) as f64;
    let (m, se) = (sum / k, var.sqrt() / k);
    let sub = |file: &str| {
        let (w, _, r) = reference_image(file);
        let v: Vec<[f32; 3]> = px.iter().map(|&(x, y)| r[y as usize * w + x as usize]).collect();
        mean_rgb(&v)
    };
    let (brute, single) = (sub("ref_a0.9_d64.exr"), sub("ref_a0.9_d2.exr"));
    println!(
        "cloud64 {mode:?} {spp} spp: mean {m:.5} (se {se:.5}), brute force {brute:.5} ({:+.1}%), single {single:.5}",
        100.0 * (m / brute - 1.0)
    );
    assert!(m - 3.0 * se <= brute, "{mode:?}: approximation {m} brighter than brute force {brute} (se {se})");
    assert!(
        m - 3.0 * se > single,
        "{mode:?}: approximation {m} not above single scattering {single} (se {se})"
    );
    assert_eq!(ctr.majorant_violations, 0);
}

#[test]
fn cloud64_camera_is_energy_bounded_against_brute_force() {
    cloud64_bound(MsMode::Camera, 32);
}

/// The second vertex's octaves only (module docs of the integrator): the
/// first vertex's higher orders are the path's continuation.
#[test]
fn cloud64_camera_indirect_is_energy_bounded_against_brute_force() {
    cloud64_bound(MsMode::CameraIndirect, 16);
}

/// The approximation adds little noise and time over single scattering on
/// cloud64 (the seed's random octave choice with weight 2 made it 5x as
/// noisy): the relative noise (mean per-pixel standard error over the mean
/// pixel) at 16 spp over every 16th pixel is at most 1.5x that of single
/// scattering (cloud64.toml) with the same spp and seed. Cost per sample (medium evaluations) is printed.
#[test]
fn cloud64_noise_is_close_to_single_scattering() {
    use cloud64_common::*;
    use nimbus_runtime::film::Film;
    use nimbus_runtime::render::render_pixel;
    use nimbus_runtime::transport::Scratch;
    let run = |scene: &Scene| {
        let px = lattice(16, 5);
        let mut film = Film::new(scene.settings.width, scene.settings.height);
        let (mut scratch, mut ctr) = (Scratch::default(), Counters::default());
        let t = std::time::Instant::now();
        let (mut se, mut sum) = (0.0f64, 0.0f64);
        for &(x, y) in &px {
            assert_eq!(render_pixel(scene, x, y, film.pixel_mut(x, y), &mut scratch, &mut ctr), 0);
            se += (0..3).map(|c| film.pixel(x, y).variance_of_mean(c).unwrap().sqrt()).sum::<f64>();
            sum += film.rgb(x, y).iter().map(|&v| v as f64).sum::<f64>();
        }
        let samples = (px.len() as u32 * scene.settings.spp) as f64;
        // Relative noise: the mean pixel standard error over the mean pixel.
        (se / sum, ctr.medium_evals as f64 / samples, t.elapsed().as_secs_f64())
    };
    let mut approx = load_scene("cloud64_ms.toml", 16, 7);
    approx.settings.ms = MsMode::Camera;
    let (se_a, ev_a, t_a) = run(&approx);
    let (se_s, ev_s, t_s) = run(&load_scene("cloud64.toml", 16, 7));
    println!(
        "cloud64 16 spp: approximation relative noise {se_a:.5}, {ev_a:.1} evals/sample, {t_a:.2} s; \
         single scattering {se_s:.5}, {ev_s:.1} evals/sample, {t_s:.2} s"
    );
    assert!(se_a <= 1.5 * se_s, "approximation noise {se_a} against single scattering {se_s}");
}

/// No NaN or Inf, and single scattering <= approximation, at g = +-0.99 and
/// sigma_t = 1e-4 and 1e5, chromatic, with tracking and marching.
#[test]
fn extremes_are_finite() {
    for method in [Method::Tracking, Method::Decoupled] {
        for (sigma_t, g) in
            [(1e-4, 0.99), (1e-4, -0.99), (1e5, 0.99), (1e5, -0.99), (3.0, 0.99), (3.0, -0.99)]
        {
            let m = || vec![slab(sigma_t, Rgb::new(1.0, 0.9, 0.5), g, 1.0, MsParams::default())];
            // `stats` asserts every sample finite.
            let a =
                ray_stats(&scene(approx_settings(method, MsMode::Camera), lights(), m()), view(), 256, 41);
            let s = ray_stats(&scene(single_settings(method), lights(), m()), view(), 256, 41);
            for c in 0..3 {
                let se = (a.stderr[c].powi(2) + s.stderr[c].powi(2)).sqrt();
                assert!(a.mean[c] + 3.0 * se >= s.mean[c], "{method:?} {sigma_t} {g}: {a:?} vs {s:?}");
            }
        }
    }
}

/// A shaded fog of constant chromatic extinction in [-1, 1]^3: its
/// procedural majorant has `sigma_ctrl = 0` and a residual majorant of
/// twice `sigma_maj`, so shadow rays really ratio-track (unlike the
/// built-in homogeneous medium, whose transmittance is exact).
fn shaded_fog(sigma_t: Rgb) -> Scene {
    let src = "volume fog(color st = 0) { Ci = absorption() * st; }";
    let m = compile::compile_source("fog.osl", src).unwrap();
    let inst = vec![("st".to_string(), Literal::Triple(sigma_t.to_array()))];
    let region = MediumRegion::Box(Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)));
    let v = ShadedVolume::new(&m, &inst, None, &VolumeOptions { region: Some(region), ..Default::default() })
        .unwrap();
    scene(settings(Method::Tracking), vec![], vec![Medium::Shaded(Arc::new(v))])
}

/// Every octave's ratio-tracked transmittance through the fog (optical
/// depth tau = 2 sigma_t per channel) matches exp(-a^i tau) within 4.5
/// standard errors (8 octaves x 3 channels from one run; a false alarm
/// has probability ~1e-4 in all), and its variance is below that of a
/// binary estimator.
#[test]
fn octave_ratio_tracking_matches_exp_for_every_octave() {
    let st = Rgb::new(0.4, 1.0, 2.0);
    let sc = shaded_fog(st);
    let oct = Octaves::new(&MsParams { octaves: 8, attenuation: 0.5, contribution: 0.5, eccentricity: 0.5 });
    let ray = Ray::new(Vec3::new(0.0, 0.0, -3.0), Vec3::Z, 0.0);
    let n = 4000;
    let (mut sum, mut sum2) = ([[0.0f64; 3]; 8], [[0.0f64; 3]; 8]);
    let (mut segs, mut ctr) = (Vec::new(), Counters::default());
    let mut tr = [Rgb::ZERO; MAX_OCTAVES];
    for k in 0..n {
        let mut smp = Sampler::new(5, 0, 0, k);
        Walker::new(&sc, &mut smp, &mut segs, &mut ctr).transmittance_octaves(
            &ray,
            &RayContext::NONE,
            10.0,
            &oct,
            &mut tr,
        );
        for i in 0..8 {
            for c in 0..3 {
                sum[i][c] += tr[i][c] as f64;
                sum2[i][c] += (tr[i][c] as f64).powi(2);
            }
        }
    }
    assert!(ctr.medium_evals > n as u64, "the fog was not ratio-tracked");
    assert_eq!(ctr.majorant_violations, 0);
    for i in 0..8 {
        for c in 0..3 {
            let want = (-(0.5f64.powi(i as i32)) * 2.0 * st[c] as f64).exp();
            let m = sum[i][c] / n as f64;
            let var = sum2[i][c] / n as f64 - m * m;
            let se = (var / n as f64).sqrt();
            assert!((m - want).abs() <= 4.5 * se + 1e-6, "octave {i} channel {c}: {m} vs {want} (se {se})");
            assert!(var < want * (1.0 - want) + 1e-9, "octave {i} channel {c}: variance {var}");
        }
    }
}

/// With one octave, the multi-octave estimator is the plain transmittance
/// estimator: the same value, bit for bit, on the same random numbers.
#[test]
fn one_octave_ratio_tracking_is_the_transmittance_estimator() {
    let sc = shaded_fog(Rgb::new(0.4, 1.0, 2.0));
    let one = Octaves::new(&MsParams { octaves: 1, ..Default::default() });
    let (mut segs, mut ctr) = (Vec::new(), Counters::default());
    let mut tr = [Rgb::ZERO; MAX_OCTAVES];
    let mut distinct = std::collections::HashSet::new();
    for k in 0..500 {
        let ray =
            Ray::new(Vec3::new(0.0, 0.0, -3.0), Vec3::new(0.1 * (k % 7) as f32, 0.05, 1.0).normalize(), 0.0);
        let mut a = Sampler::new(9, 1, 2, k);
        let mut b = a.clone();
        Walker::new(&sc, &mut a, &mut segs, &mut ctr).transmittance_octaves(
            &ray,
            &RayContext::NONE,
            10.0,
            &one,
            &mut tr,
        );
        let want = transmittance(&sc, &ray, 10.0, &mut b, &mut segs, &mut ctr);
        assert_eq!(tr[0].to_array().map(f32::to_bits), want.to_array().map(f32::to_bits), "ray {k}");
        assert_eq!(a.get1().to_bits(), b.get1().to_bits(), "ray {k}: different random streams");
        distinct.insert(want.x.to_bits());
    }
    assert!(distinct.len() > 10, "the estimates do not vary: the test checks nothing");
}
