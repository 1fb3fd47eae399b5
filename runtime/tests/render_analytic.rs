//! Analytic known-answer tests of the integrator frame.

use crate::render_common;
use render_common::*;

use glam::Vec3;
use nimbus_runtime::build::Material;
use nimbus_runtime::geometry::{Aabb, Ray};
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::{INV_PI, Rgb};
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion};
use nimbus_runtime::sampler::Sampler;
use nimbus_runtime::settings::Strategy;
use nimbus_runtime::shapes::Shape;
use nimbus_runtime::sky::Sky;
use nimbus_runtime::transport::{Counters, transmittance};

fn slab(sigma_a: Rgb, sigma_s: Rgb, d: f32) -> Medium {
    Medium::Homogeneous(HomogeneousMedium {
        region: MediumRegion::Box(Aabb::new(Vec3::new(-10.0, -10.0, -d), Vec3::new(10.0, 10.0, 0.0))),
        sigma_a,
        sigma_s,
        g: 0.0,
        emission: Rgb::ZERO,
        ms: Default::default(),
    })
}

/// Shadow-ray transmittance through a homogeneous slab is exp(-sigma_t d)
/// exactly (closed form via the control extinction), per channel.
#[test]
fn slab_transmittance_is_exponential() {
    let sigma_a = Rgb::new(0.2, 0.5, 1.0);
    let sigma_s = Rgb::new(0.3, 0.1, 0.0);
    let d = 1.7;
    let sc = scene(
        settings(4, 4, Strategy::Mis),
        camera(Vec3::Z * 5.0, Vec3::ZERO, 30.0, 4, 4),
        vec![],
        vec![],
        vec![slab(sigma_a, sigma_s, d)],
    );
    let ray = Ray::new(Vec3::new(0.3, -0.2, 3.0), Vec3::new(0.0, 0.0, -1.0), 0.0);
    let mut s = Sampler::new(0, 0, 0, 0);
    let tr = transmittance(&sc, &ray, f32::INFINITY, &mut s, &mut Vec::new(), &mut Counters::default());
    let want = (-(sigma_a + sigma_s) * d).exp();
    assert!((tr - want).abs().max_element() < 1e-5, "{tr} vs {want}");
    // Oblique: path length d / cos.
    let dir = Vec3::new(0.6, 0.0, -0.8);
    let tr = transmittance(
        &sc,
        &Ray::new(Vec3::new(0.0, 0.0, 1.0), dir, 0.0),
        f32::INFINITY,
        &mut s,
        &mut Vec::new(),
        &mut Counters::default(),
    );
    let want = (-(sigma_a + sigma_s) * d / 0.8).exp();
    assert!((tr - want).abs().max_element() < 1e-5, "{tr} vs {want}");
}

/// The camera sees a constant sky L through a purely absorbing, chromatic
/// slab: radiance L exp(-sigma_a d) per channel. This exercises free-flight
/// sampling with a scalar majorant and spectral-tracking weights (the red
/// channel has 1/4 of the majorant), not the closed form. 4096 paths; the
/// estimate must lie within 4.5 standard errors and 3%.
#[test]
fn chromatic_absorber_attenuates_sky() {
    let sigma_a = Rgb::new(0.5, 1.0, 2.0);
    let d = 0.8;
    let l = Rgb::new(1.0, 2.0, 3.0);
    let mut st = settings(8, 8, Strategy::Mis);
    st.rr_depth = 1000;
    let sc = scene(
        st,
        camera(Vec3::Z * 3.0, Vec3::ZERO, 5.0, 8, 8),
        vec![],
        vec![Light::Sky(Sky::constant(l))],
        vec![slab(sigma_a, Rgb::ZERO, d)],
    );
    let e = estimate(&sc, [4.0, 4.0], 4096, 3);
    // The ray is nearly axial (fov 5 degrees): path length d / cos within
    // 0.01% of d.
    assert_near("absorber", e, l * (-sigma_a * d).exp(), 0.03);
}

/// A Lambertian plane under a delta distant light of irradiance E has
/// radiance albedo E cos / pi, with nothing else in the scene (the bounce
/// escapes to black). Direct lighting is the only term and NEE of a delta
/// light has no variance, so the match is to f32 precision.
#[test]
fn diffuse_plane_under_distant_light() {
    let albedo = Rgb::new(0.2, 0.5, 0.9);
    let e = Rgb::new(3.0, 2.0, 1.0);
    let to_light = Vec3::new(0.0, 0.5, 0.75f32.sqrt());
    let sc = scene(
        settings(8, 8, Strategy::Mis),
        camera(Vec3::new(0.3, 4.0, 1.0), Vec3::ZERO, 10.0, 8, 8),
        vec![(Shape::Plane { point: Vec3::ZERO, normal: Vec3::Y }, Material::Diffuse { albedo })],
        vec![Light::distant(to_light, e, 0.0)],
        vec![],
    );
    let est = estimate(&sc, [4.0, 4.0], 64, 1);
    let want = albedo * e * 0.5 * INV_PI;
    assert!((est.mean - want).abs().max_element() < 1e-5 * want.max_element(), "{} vs {want}", est.mean);
}

/// The same with a 0.53 degree sun: a finite cone of radiance E / (pi
/// sin^2 alpha); the estimate is MIS of cone sampling and BSDF sampling, so
/// it is noisy only through the cosine's variation over the cone.
#[test]
fn diffuse_plane_under_sun_disk() {
    let albedo = Rgb::splat(0.7);
    let e = Rgb::splat(10.0);
    let to_light = Vec3::new(0.0, 0.5, 0.75f32.sqrt());
    let sc = scene(
        settings(8, 8, Strategy::Mis),
        camera(Vec3::new(0.3, 4.0, 1.0), Vec3::ZERO, 10.0, 8, 8),
        vec![(Shape::Plane { point: Vec3::ZERO, normal: Vec3::Y }, Material::Diffuse { albedo })],
        vec![Light::distant(to_light, e, 0.53f32.to_radians())],
        vec![],
    );
    let est = estimate(&sc, [4.0, 4.0], 1024, 2);
    assert_near("sun disk", est, albedo * e * 0.5 * INV_PI, 0.005);
}

/// Furnace: a convex Lambertian sphere of albedo 1 under a uniform sky of
/// radiance L reflects exactly L everywhere (it sees only sky). Checked
/// over the whole sphere's image to 1%.
#[test]
fn furnace_diffuse_sphere() {
    let l = Rgb::new(0.5, 1.0, 2.0);
    let sc = scene(
        settings(8, 8, Strategy::Mis),
        camera(Vec3::Z * 4.0, Vec3::ZERO, 20.0, 8, 8),
        vec![(Shape::Sphere { center: Vec3::ZERO, radius: 1.0 }, Material::Diffuse { albedo: Rgb::ONE })],
        vec![Light::Sky(Sky::constant(l))],
        vec![],
    );
    for (i, p) in [[4.0, 4.0], [2.5, 3.0], [5.0, 5.5]].iter().enumerate() {
        let e = estimate(&sc, *p, 2048, 10 + i as u64);
        assert_near("diffuse furnace", e, l, 0.01);
    }
}

/// Furnace: a sphere of albedo-1 homogeneous medium (optical radius 3,
/// anisotropic g = 0.5) under a uniform sky returns the sky radiance: every
/// path ends at the sky with throughput exactly 1 (grey medium, no
/// absorption, weights 1), including dozens of scattering events. 32768
/// paths through the middle (standard error about 0.3%), 1%.
#[test]
fn furnace_scattering_medium() {
    let l = Rgb::splat(0.7);
    let mut st = settings(8, 8, Strategy::Mis);
    st.max_volume_bounces = 100000;
    let sc = scene(
        st,
        camera(Vec3::Z * 4.0, Vec3::ZERO, 10.0, 8, 8),
        vec![],
        vec![Light::Sky(Sky::constant(l))],
        vec![Medium::Homogeneous(HomogeneousMedium {
            region: MediumRegion::Sphere { center: Vec3::ZERO, radius: 1.0 },
            sigma_a: Rgb::ZERO,
            sigma_s: Rgb::splat(3.0),
            g: 0.5,
            emission: Rgb::ZERO,
            ms: Default::default(),
        })],
    );
    let e = estimate(&sc, [4.0, 4.0], 32768, 5);
    assert_near("medium furnace", e, l, 0.01);
}

/// Emission per unit length inside a non-scattering, absorbing slab seen
/// from outside: L = (emission / sigma_a) (1 - exp(-sigma_a d)).
#[test]
fn emissive_absorbing_slab() {
    let sigma_a = Rgb::new(0.5, 1.0, 2.0);
    let em = Rgb::new(1.0, 0.5, 0.25);
    let d = 1.0;
    let m = Medium::Homogeneous(HomogeneousMedium {
        region: MediumRegion::Box(Aabb::new(Vec3::new(-10.0, -10.0, -d), Vec3::new(10.0, 10.0, 0.0))),
        sigma_a,
        sigma_s: Rgb::ZERO,
        g: 0.0,
        emission: em,
        ms: Default::default(),
    });
    let sc = scene(
        settings(8, 8, Strategy::Mis),
        camera(Vec3::Z * 3.0, Vec3::ZERO, 2.0, 8, 8),
        vec![],
        vec![],
        vec![m],
    );
    let e = estimate(&sc, [4.0, 4.0], 4096, 8);
    assert_near("emissive slab", e, em / sigma_a * (Rgb::ONE - (-sigma_a * d).exp()), 0.03);
}
