//! Each light's estimate by light sampling agrees with brute-force
//! BSDF/phase sampling of the same scene (and with MIS), within statistical
//! error; delta lights, which BSDF sampling cannot find, are checked against
//! closed forms. The skydome's sampling distribution is checked against its
//! texture.
//!
//! Confidence: `assert_agree` allows 4.5 combined standard errors per
//! channel (false-alarm probability about 1e-5 per comparison for the
//! near-normal means of >= 2048 paths).

use crate::render_common;
use render_common::*;

use glam::Vec3;
use nimbus_runtime::build::{Material, Scene};
use nimbus_runtime::geometry::Aabb;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::{INV_PI, PI, Rgb, luminance};
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion};
use nimbus_runtime::settings::Strategy;
use nimbus_runtime::shapes::Shape;
use nimbus_runtime::sky::{Sky, SkyTexture};

fn sky_texture() -> SkyTexture {
    // 16x8 lat-long with a bright blob and a coloured gradient.
    let (w, h) = (16, 8);
    let mut t = Vec::new();
    for r in 0..h {
        for c in 0..w {
            let base = Rgb::new(0.1 + 0.05 * c as f32, 0.2, 0.3 + 0.1 * r as f32);
            t.push(if r == 2 && c == 5 { Rgb::new(40.0, 30.0, 20.0) } else { base });
        }
    }
    SkyTexture::new(w, h, t)
}

fn test_lights() -> Vec<(&'static str, Light)> {
    vec![
        (
            "quad",
            Light::Quad {
                corner: Vec3::new(-1.5, 1.2, -0.5),
                edge1: Vec3::X,
                edge2: Vec3::Z,
                radiance: Rgb::new(2.0, 1.0, 0.5),
                two_sided: false,
            },
        ),
        (
            "disk",
            Light::Disk {
                center: Vec3::new(0.8, 1.2, 0.0),
                normal: Vec3::new(-0.5, -1.0, 0.0).normalize(),
                radius: 0.5,
                radiance: Rgb::new(1.0, 2.0, 3.0),
                two_sided: false,
            },
        ),
        (
            "sphere",
            Light::Sphere {
                center: Vec3::new(-0.6, 1.0, 0.3),
                radius: 0.3,
                radiance: Rgb::new(3.0, 2.0, 1.0),
            },
        ),
        (
            "sun disk",
            Light::distant(Vec3::new(0.3, 1.0, 0.2).normalize(), Rgb::new(3.0, 2.0, 1.0), 20f32.to_radians()),
        ),
        ("constant sky", Light::Sky(Sky::constant(Rgb::new(0.3, 0.5, 0.8)))),
        (
            "textured sky",
            Light::Sky(Sky {
                radiance: Rgb::ONE,
                intensity: 0.5,
                rotation: 0.7,
                texture: Some(sky_texture()),
            }),
        ),
    ]
}

fn surface_scene(light: Light, strategy: Strategy) -> Scene {
    let mut st = settings(8, 8, strategy);
    st.max_surface_bounces = 1;
    scene(
        st,
        camera(Vec3::new(0.0, 3.0, 3.0), Vec3::ZERO, 10.0, 8, 8),
        vec![(
            Shape::Plane { point: Vec3::ZERO, normal: Vec3::Y },
            Material::Diffuse { albedo: Rgb::new(0.8, 0.6, 0.4) },
        )],
        vec![light],
        vec![],
    )
}

fn fog() -> Medium {
    Medium::Homogeneous(HomogeneousMedium {
        region: MediumRegion::Box(Aabb::new(Vec3::splat(-0.5), Vec3::splat(0.5))),
        sigma_a: Rgb::splat(0.2),
        sigma_s: Rgb::new(0.8, 1.0, 1.2),
        g: 0.3,
        emission: Rgb::ZERO,
        ms: Default::default(),
    })
}

fn volume_scene(light: Light, strategy: Strategy) -> Scene {
    let mut st = settings(8, 8, strategy);
    st.max_volume_bounces = 1;
    scene(st, camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 10.0, 8, 8), vec![], vec![light], vec![fog()])
}

#[test]
fn surface_light_sampling_matches_bsdf_sampling() {
    for (i, (name, l)) in test_lights().into_iter().enumerate() {
        let raster = [4.0, 4.0];
        let light = estimate(&surface_scene(l.clone(), Strategy::LightOnly), raster, 2048, 100 + i as u64);
        let bsdf = estimate(&surface_scene(l.clone(), Strategy::BsdfOnly), raster, 16384, 200 + i as u64);
        let mis = estimate(&surface_scene(l, Strategy::Mis), raster, 2048, 300 + i as u64);
        assert_agree(&format!("{name}: light vs bsdf"), light, bsdf);
        assert_agree(&format!("{name}: mis vs bsdf"), mis, bsdf);
    }
}

#[test]
fn volume_light_sampling_matches_phase_sampling() {
    for (i, (name, l)) in test_lights().into_iter().enumerate() {
        let raster = [4.0, 4.0];
        let light = estimate(&volume_scene(l.clone(), Strategy::LightOnly), raster, 2048, 400 + i as u64);
        let phase = estimate(&volume_scene(l.clone(), Strategy::BsdfOnly), raster, 16384, 500 + i as u64);
        let mis = estimate(&volume_scene(l, Strategy::Mis), raster, 2048, 600 + i as u64);
        assert_agree(&format!("{name}: light vs phase"), light, phase);
        assert_agree(&format!("{name}: mis vs phase"), mis, phase);
    }
}

/// Point and spot lights over a Lambertian plane: radiance
/// albedo/pi * I cos / r^2 (times the spot profile), exact per sample.
#[test]
fn point_and_spot_over_plane() {
    let albedo = Rgb::splat(0.5);
    let i = Rgb::new(4.0, 2.0, 1.0);
    let lp = Vec3::new(0.0, 2.0, 0.0);
    // Camera looking straight down at the origin through a narrow pixel.
    let mk = |l: Light| {
        let mut st = settings(1, 1, Strategy::Mis);
        st.max_surface_bounces = 1;
        scene(
            st,
            nimbus_runtime::camera::Camera::new(
                Vec3::new(0.0, 5.0, 0.0),
                Vec3::ZERO,
                Vec3::Z,
                0.01,
                1,
                1,
                0.0,
                1.0,
                [0.0; 2],
            )
            .unwrap(),
            vec![(Shape::Plane { point: Vec3::ZERO, normal: Vec3::Y }, Material::Diffuse { albedo })],
            vec![l],
            vec![],
        )
    };
    let want = albedo * INV_PI * i / 4.0;
    let e = estimate(&mk(Light::Point { position: lp, intensity: i }), [0.5, 0.5], 16, 1);
    assert!((e.mean - want).abs().max_element() < 1e-3 * want.max_element(), "point {} vs {want}", e.mean);
    // Spot aimed down: full intensity in its inner cone.
    let spot = Light::Spot {
        position: lp,
        direction: -Vec3::Y,
        intensity: i,
        cos_outer: 30f32.to_radians().cos(),
        cos_inner: 20f32.to_radians().cos(),
    };
    let e = estimate(&mk(spot), [0.5, 0.5], 16, 1);
    assert!((e.mean - want).abs().max_element() < 1e-3 * want.max_element(), "spot {} vs {want}", e.mean);
    // Spot aimed away: nothing.
    let spot = Light::Spot {
        position: lp,
        direction: Vec3::X,
        intensity: i,
        cos_outer: 30f32.to_radians().cos(),
        cos_inner: 20f32.to_radians().cos(),
    };
    assert_eq!(estimate(&mk(spot), [0.5, 0.5], 16, 1).mean, Rgb::ZERO);
}

/// Single scattering from a point light in a thin homogeneous medium,
/// against a 1D quadrature along the camera ray:
/// L = int T(0,t) sigma_s p(theta) I / r^2 T(x, light) dt.
#[test]
fn point_light_single_scattering_matches_quadrature() {
    let sigma_s = 0.6f32;
    let sigma_a = 0.3f32;
    let g = 0.4f32;
    let i = 5.0f32;
    let lp = Vec3::new(0.2, 0.3, 0.1);
    let m = Medium::Homogeneous(HomogeneousMedium {
        region: MediumRegion::Box(Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0))),
        sigma_a: Rgb::splat(sigma_a),
        sigma_s: Rgb::splat(sigma_s),
        g,
        emission: Rgb::ZERO,
        ms: Default::default(),
    });
    let mut st = settings(1, 1, Strategy::Mis);
    st.max_volume_bounces = 1;
    let cam = nimbus_runtime::camera::Camera::new(
        Vec3::new(0.0, 0.0, 4.0),
        Vec3::ZERO,
        Vec3::Y,
        0.001,
        1,
        1,
        0.0,
        1.0,
        [0.0; 2],
    )
    .unwrap();
    let sc = scene(st, cam, vec![], vec![Light::Point { position: lp, intensity: Rgb::splat(i) }], vec![m]);
    let e = estimate(&sc, [0.5, 0.5], 8192, 77);
    // Quadrature: ray from (0,0,4) along -z enters the box at t=3, leaves at 5.
    let st_ = sigma_a + sigma_s;
    let n = 20000;
    let mut want = 0.0f64;
    for k in 0..n {
        let t = 3.0 + 2.0 * (k as f64 + 0.5) / n as f64;
        let x = Vec3::new(0.0, 0.0, 4.0 - t as f32);
        let to_l = lp - x;
        let r2 = to_l.length_squared();
        let wi = to_l / r2.sqrt();
        // Exit distance of the shadow ray from the unit box is past the
        // light (the light is inside), so transmittance is exp(-st r).
        let tr = (-(st_ as f64) * ((t - 3.0) + r2.sqrt() as f64)).exp();
        let p = nimbus_runtime::media::hg_eval(g, (-Vec3::Z).dot(wi)) as f64;
        want += tr * sigma_s as f64 * p * i as f64 / r2 as f64 * 2.0 / n as f64;
    }
    let want = want as f32;
    assert_near("point single scattering", e, Rgb::splat(want), 0.03);
}

/// The skydome pdf integrates to 1 over the sphere and, divided by the
/// texel luminance times sin(theta_centre)/sin(theta), is constant; sampled
/// directions report the same pdf as `pdf()`.
#[test]
fn sky_pdf_matches_texture() {
    let sky = Sky { radiance: Rgb::ONE, intensity: 2.0, rotation: 1.1, texture: Some(sky_texture()) };
    // Integrate over a fine (theta, phi) grid; 400 x 800 midpoint cells
    // resolve the 16 x 8 texel boundaries to ~0.5%.
    let (nt, np) = (400, 800);
    let mut total = 0.0f64;
    for a in 0..nt {
        let theta = (a as f64 + 0.5) / nt as f64 * std::f64::consts::PI;
        for b in 0..np {
            let phi = (b as f64 + 0.5) / np as f64 * 2.0 * std::f64::consts::PI;
            let w = Vec3::new(
                (theta.sin() * phi.cos()) as f32,
                theta.cos() as f32,
                (theta.sin() * phi.sin()) as f32,
            );
            total += sky.pdf(w) as f64
                * theta.sin()
                * (std::f64::consts::PI / nt as f64)
                * (2.0 * std::f64::consts::PI / np as f64);
        }
    }
    assert!((total - 1.0).abs() < 5e-3, "pdf integrates to {total}");
    // Proportionality: pdf * sin(theta) / luminance(Le) is the same constant
    // for every direction (sin(theta_centre) varies by texel row, so compare
    // within the bright texel's row via sampled directions).
    let mut ratios = Vec::new();
    for k in 0..2000 {
        let u = [((k * 7919) % 2000) as f32 / 2000.0 + 1e-4, (k as f32 + 0.5) / 2000.0];
        let (w, pdf) = sky.sample(u).unwrap();
        let p2 = sky.pdf(w);
        // f32 rounding of theta near the poles: 0.5%.
        assert!((pdf - p2).abs() <= 5e-3 * pdf, "sampled pdf {pdf} vs pdf() {p2}");
        let theta = w.y.clamp(-1.0, 1.0).acos();
        let row = ((theta / PI) * 8.0).floor().min(7.0);
        let sin_c = (PI * (row + 0.5) / 8.0).sin();
        ratios.push(pdf * theta.sin() / (luminance(sky.le(w)) * sin_c));
    }
    let r0 = ratios[0];
    assert!(ratios.iter().all(|r| (r - r0).abs() < 5e-3 * r0), "pdf not proportional to luminance*sin");
}
