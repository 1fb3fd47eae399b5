//! Emitting media as a light (`runtime/src/media_light.rs`): a glowing
//! sphere over a Lambertian plane against the irradiance integrated here
//! over the sphere's cone of directions, with a homogeneous sphere and
//! with a shaded one; the variance next-event estimation saves; and an
//! emitter inside scattering smoke against brute-force path tracing.
//!
//! The scene of issue 16: a purely absorbing sphere (radius 0.4, centre
//! 0.6 above the plane, sigma_a 2, emission 5 per unit length) over a
//! plane of albedo 0.5. Rays start just above the plane and look straight
//! down, so the radiance they see is `albedo / pi E(y)`, with
//! `E(y) = integral over the cone of Le / sigma_a (1 - exp(-sigma_a l(w))) cos(w)`,
//! `l(w)` the chord through the sphere: nothing else reaches the plane
//! (the light leaving it goes up and escapes, or into the sphere, which
//! scatters nothing).
//!
//! Confidence: means of 2^15 paths within 4.5 standard errors (plus 1e-5
//! relative) and 2% of the reference per channel: a false alarm has
//! probability ~1e-5 per comparison for these near-normal means.

use crate::transport_common;
use transport_common::*;

use std::sync::Arc;

use glam::Vec3;
use nimbus_runtime::build::{Material, Scene};
use nimbus_runtime::geometry::{Aabb, Ray};
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion, MsParams};
use nimbus_runtime::settings::{Method, RenderSettings, Strategy};
use nimbus_runtime::shapes::Shape;

const CENTER: Vec3 = Vec3::new(0.0, 0.6, 0.0);
const RADIUS: f32 = 0.4;
const SIGMA_A: f32 = 2.0;
const LE: f32 = 5.0;
const ALBEDO: f32 = 0.5;

fn sphere() -> MediumRegion {
    MediumRegion::Sphere { center: CENTER, radius: RADIUS }
}

fn homogeneous_sphere() -> Medium {
    Medium::Homogeneous(HomogeneousMedium {
        region: sphere(),
        sigma_a: Rgb::splat(SIGMA_A),
        sigma_s: Rgb::ZERO,
        g: 0.0,
        emission: Rgb::splat(LE),
        ms: MsParams::default(),
    })
}

/// The same sphere through a shader (JIT, procedural majorants, the
/// probes reading the shader's own values).
fn shaded_sphere() -> Medium {
    let src = "volume glow(float le = 5.0, float sa = 2.0) { Ci = absorption() * sa + emission() * le; }";
    let module = compile::compile_source("glow.osl", src).unwrap();
    let opts = VolumeOptions { name: "glow".into(), region: Some(sphere()), ..VolumeOptions::default() };
    Medium::Shaded(Arc::new(ShadedVolume::new(&module, &[], None, &opts).unwrap()))
}

fn plane_scene(media: Vec<Medium>, media_lights: bool) -> Scene {
    let st = RenderSettings { media_lights, ..settings(Method::Tracking) };
    let plane = (
        Shape::Plane { point: Vec3::ZERO, normal: Vec3::Y },
        Material::Diffuse { albedo: Rgb::splat(ALBEDO) },
    );
    Scene::new(st, camera(), vec![plane], vec![], media)
}

/// The radiance the plane sends up at `(x, 0, z)`: `albedo / pi E`, the
/// cone integral over the impact parameter `b = R sin psi` (so the chord
/// `2 R cos psi` is smooth) and the azimuth, by the midpoint rule in f64.
fn plane_radiance(x: f32, z: f32) -> f64 {
    let p = Vec3::new(x, 0.0, z).as_dvec3();
    let c = CENTER.as_dvec3();
    let v = c - p;
    let d = v.length();
    let r = RADIUS as f64;
    let axis = v / d;
    let e1 = axis.cross(glam::DVec3::X).normalize();
    let e2 = axis.cross(e1);
    let (n_psi, n_phi) = (1500, 256);
    let mut e = 0.0f64;
    for i in 0..n_psi {
        let psi = (i as f64 + 0.5) / n_psi as f64 * std::f64::consts::FRAC_PI_2;
        let sin_a = r * psi.sin() / d;
        let cos_a = (1.0 - sin_a * sin_a).sqrt();
        // d alpha / d psi = R cos psi / (d cos alpha).
        let dalpha = r * psi.cos() / (d * cos_a) * std::f64::consts::FRAC_PI_2 / n_psi as f64;
        let chord = 2.0 * r * psi.cos();
        let li = LE as f64 / SIGMA_A as f64 * -(-(SIGMA_A as f64) * chord).exp_m1();
        for j in 0..n_phi {
            let phi = (j as f64 + 0.5) / n_phi as f64 * std::f64::consts::TAU;
            let w = axis * cos_a + (e1 * phi.cos() + e2 * phi.sin()) * sin_a;
            let cos_n = w.y.max(0.0);
            e += li * cos_n * sin_a * dalpha * std::f64::consts::TAU / n_phi as f64;
        }
    }
    ALBEDO as f64 / std::f64::consts::PI * e
}

/// A ray just above the plane at `(x, z)` looking down.
fn down(x: f32, z: f32) -> Ray {
    Ray::new(Vec3::new(x, 0.05, z), -Vec3::Y, 0.0)
}

const POINTS: [(f32, f32); 3] = [(0.0, 0.0), (0.5, 0.0), (0.3, -0.9)];

/// The reference itself: directly below the sphere it lies under the
/// cone's solid angle times the radiance along the axis (the largest),
/// and far away it tends to a point source whose intensity is the
/// emitted radiance integrated over the sphere's projected disk
/// (`integral Le / sigma_a (1 - exp(-sigma_a 2 sqrt(R^2 - b^2))) 2 pi b db`,
/// computed here by an independent quadrature).
#[test]
fn the_reference_converges() {
    use std::f64::consts::PI;
    let (r, sa, le) = (RADIUS as f64, SIGMA_A as f64, LE as f64);
    let below = plane_radiance(0.0, 0.0);
    let d = CENTER.y as f64;
    let omega = 2.0 * PI * (1.0 - (1.0 - (r / d).powi(2)).sqrt());
    let l_axis = le / sa * -(-sa * 2.0 * r).exp_m1();
    assert!(below > 0.5 * ALBEDO as f64 / PI * l_axis * omega, "{below}");
    assert!(below < ALBEDO as f64 / PI * l_axis * omega, "{below}");
    let n = 200_000;
    let intensity: f64 = (0..n)
        .map(|i| {
            let b = (i as f64 + 0.5) / n as f64 * r;
            let chord = 2.0 * (r * r - b * b).sqrt();
            le / sa * -(-sa * chord).exp_m1() * 2.0 * PI * b * r / n as f64
        })
        .sum();
    let far = 40.0f32;
    let dist2 = (far as f64).powi(2) + d * d;
    let want = ALBEDO as f64 / PI * intensity * (d / dist2.sqrt()) / dist2;
    let got = plane_radiance(far, 0.0);
    assert!((got / want - 1.0).abs() < 2e-3, "far point: {got} vs {want}");
}

fn check_unbiased(name: &str, medium: fn() -> Medium) {
    let sc = plane_scene(vec![medium()], true);
    assert!(sc.media_light.is_some(), "{name}: the emitting sphere is a light");
    for (k, &(x, z)) in POINTS.iter().enumerate() {
        let want = plane_radiance(x, z) as f32;
        let e = ray_stats(&sc, down(x, z), 1 << 15, 11 + k as u64);
        assert_near(&format!("{name} at ({x}, {z})"), e, Rgb::splat(want), 0.02);
    }
}

#[test]
fn homogeneous_glowing_sphere_lights_the_plane() {
    check_unbiased("homogeneous", homogeneous_sphere);
}

#[test]
fn shaded_glowing_sphere_lights_the_plane() {
    check_unbiased("shaded", shaded_sphere);
}

/// The variance of 16-spp pixel estimates over `m` pixels (independent
/// seeds, each its own 16 samples of the sequence, as a render takes
/// them), and their mean: per channel 0.
fn variance_at_16spp(sc: &Scene, ray: Ray, m: u32, seed: u64) -> (f64, f64) {
    let means: Vec<f64> = (0..m)
        .map(|k| {
            let v = samples(sc, ray, 16, seed * 100_003 + u64::from(k));
            v.iter().map(|s| f64::from(s.l.x)).sum::<f64>() / 16.0
        })
        .collect();
    let mean = means.iter().sum::<f64>() / f64::from(m);
    let var = means.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / f64::from(m - 1);
    (var, mean)
}

/// Next-event estimation toward the sphere against BSDF sampling alone
/// (the sphere found only by rays that happen to cross it) over the
/// image of the plane the issue measured, 7 x 7 points over
/// [-2.1, 2.1]^2: its relative MSE at 16 spp (the mean over the points of
/// the 16-spp variance over the reference squared) must fall at least
/// 25-fold. Measured: 592x homogeneous, 294x shaded (relative RMSE 12.7%
/// and 17.9% with NEE, 308% without). Printed for the
/// record, with the point below the sphere's centre, where it fills much
/// of the sky and BSDF sampling is good already (26% against NEE's
/// 11%), and a far corner (560% against 14%). NEE's error is the
/// sphere's self-absorption, which its samples do not follow, and in the
/// shaded sphere also the shadow rays' ratio tracking (with marched
/// shadows the shaded sphere's error equals the homogeneous one's).
#[test]
fn nee_lowers_the_variance_25_fold() {
    for (name, medium) in [("homogeneous", homogeneous_sphere as fn() -> Medium), ("shaded", shaded_sphere)] {
        let with = plane_scene(vec![medium()], true);
        let without = plane_scene(vec![medium()], false);
        assert!(without.media_light.is_none());
        let (mut rel_with, mut rel_without) = (0.0, 0.0);
        for i in 0..7 {
            for j in 0..7 {
                let (x, z) = (-2.1 + 0.7 * i as f32, -2.1 + 0.7 * j as f32);
                let seed = 3 + (i * 7 + j) as u64;
                let want = plane_radiance(x, z);
                let (a, _) = variance_at_16spp(&with, down(x, z), 256, seed);
                let (b, _) = variance_at_16spp(&without, down(x, z), 256, seed);
                rel_with += a / (want * want) / 49.0;
                rel_without += b / (want * want) / 49.0;
                if (i, j) == (3, 3) || (i, j) == (0, 0) {
                    let rel = |v: f64| 100.0 * v.sqrt() / want;
                    println!(
                        "{name} at ({x}, {z}): 16 spp relative RMSE {:.1}% with NEE, {:.1}% without",
                        rel(a),
                        rel(b)
                    );
                }
            }
        }
        let ratio = rel_without / rel_with;
        println!(
            "{name}: image relative RMSE at 16 spp {:.1}% with NEE, {:.1}% without: variance {ratio:.0}x lower",
            100.0 * rel_with.sqrt(),
            100.0 * rel_without.sqrt()
        );
        assert!(ratio >= 25.0, "{name}: variance ratio {ratio}");
    }
}

/// Fire inside smoke: an emitting, absorbing sphere inside a scattering
/// box (albedo 0.9, g 0.4), over the plane, seen along rays through the
/// smoke and at the plane: next-event estimation toward the emission
/// (MIS with phase and BSDF sampling) agrees with brute-force path
/// tracing (the emission found by sampled rays alone), under tracking and
/// decoupled marching (the same step both ways, so the same bias).
#[test]
fn emitter_in_smoke_agrees_with_brute_force() {
    let smoke = Medium::Homogeneous(HomogeneousMedium {
        region: MediumRegion::Box(Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.4, 1.0))),
        sigma_a: Rgb::new(0.1, 0.12, 0.15),
        sigma_s: Rgb::new(0.9, 0.8, 0.7),
        g: 0.4,
        emission: Rgb::ZERO,
        ms: MsParams::default(),
    });
    let rays = [
        Ray::new(Vec3::new(0.2, 0.7, 3.0), -Vec3::Z, 0.0),
        Ray::new(Vec3::new(-2.0, 1.2, 2.0), Vec3::new(1.0, -0.6, -1.0).normalize(), 0.0),
        down(0.6, 0.3),
    ];
    for method in [Method::Tracking, Method::Decoupled] {
        let mk = |media_lights: bool, strategy: Strategy| {
            let st = RenderSettings {
                media_lights,
                strategy,
                march_step: Some(0.02),
                max_volume_bounces: 16,
                ..settings(method)
            };
            let plane = (
                Shape::Plane { point: Vec3::ZERO, normal: Vec3::Y },
                Material::Diffuse { albedo: Rgb::splat(ALBEDO) },
            );
            Scene::new(st, camera(), vec![plane], vec![], vec![smoke.clone(), homogeneous_sphere()])
        };
        let nee = mk(true, Strategy::Mis);
        let light_only = mk(true, Strategy::LightOnly);
        let brute = mk(false, Strategy::Mis);
        for (k, ray) in rays.iter().enumerate() {
            let a = ray_stats(&nee, *ray, 1 << 14, 21 + k as u64);
            let l = ray_stats(&light_only, *ray, 1 << 14, 31 + k as u64);
            let b = ray_stats(&brute, *ray, 1 << 16, 41 + k as u64);
            assert_agree(&format!("{method:?} ray {k}: MIS vs brute force"), a, b);
            assert_agree(&format!("{method:?} ray {k}: light sampling vs brute force"), l, b);
        }
    }
}
