//! The depth and opacity AOVs (issue 30, `[output] depth = true`,
//! `nimbus_runtime::transport::depth`) against a homogeneous slab: along a
//! ray at angle `theta` to the slab's normal, entering it at distance `e
//! = z0 / cos(theta)` and crossing `L = d / cos(theta)` of it, the
//! transmittance falls to 0.5 at `e + ln(2) / sigma_t` (when that is
//! inside) and the opacity is `1 - exp(-sigma_t L)`. The march is exact
//! for constant extinction, so the tolerance is f32 rounding: 1e-5
//! relative. A chromatic slab's reference is solved in f64.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use glam::Vec3;
use nimbus_runtime::build::{Material, Overrides, Scene, parse};
use nimbus_runtime::geometry::{Aabb, Ray};
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::MediumRegion;
use nimbus_runtime::render::{Silent, render};
use nimbus_runtime::settings::Method;
use nimbus_runtime::shapes::Shape;

use crate::transport_common::{camera, homogeneous, samples, settings};

const Z0: f32 = 2.0;
const D: f32 = 1.0;
/// The camera of `transport_common` sits at z = 5: the slab spans z in
/// [5 - Z0 - D, 5 - Z0].
const CAM_Z: f32 = 5.0;

fn slab_scene(sigma_a: Rgb, sigma_s: Rgb, plane_at: Option<f32>, depth: bool) -> Scene {
    let region = MediumRegion::Box(Aabb::new(
        Vec3::new(-100.0, -100.0, CAM_Z - Z0 - D),
        Vec3::new(100.0, 100.0, CAM_Z - Z0),
    ));
    let surfaces = plane_at
        .map(|z| {
            vec![(
                Shape::Plane { point: Vec3::new(0.0, 0.0, z), normal: Vec3::Z },
                Material::Diffuse { albedo: Rgb::splat(0.5) },
            )]
        })
        .unwrap_or_default();
    let st = settings(Method::Tracking);
    let mut s = Scene::new(st, camera(), surfaces, vec![], vec![homogeneous(region, sigma_a, sigma_s, 0.0)]);
    s.depth_aovs = depth;
    s
}

fn ray(theta_deg: f32) -> Ray {
    let t = theta_deg.to_radians();
    Ray::new(Vec3::new(0.0, 0.0, CAM_Z), Vec3::new(t.sin(), 0.0, -t.cos()), 0.0)
}

fn close(a: f32, b: f64, what: &str) {
    let err = (a as f64 - b).abs() / b.abs().max(1e-12);
    assert!(err < 1e-5, "{what}: {a} vs {b} ({err:e} relative)");
}

#[test]
fn a_grey_slab_has_its_analytic_half_depth_and_opacity() {
    // sigma_t = 2: ln(2)/2 = 0.347 < d = 1.
    let scene = slab_scene(Rgb::splat(0.5), Rgb::splat(1.5), None, true);
    for theta in [0.0f32, 10.0, 25.0, 40.0] {
        let s = samples(&scene, ray(theta), 1, 0)[0];
        let c = (theta as f64).to_radians().cos();
        let (e, l) = (Z0 as f64 / c, D as f64 / c);
        close(s.volume_depth, e + std::f64::consts::LN_2 / 2.0, &format!("volume_depth at {theta} deg"));
        close(s.opacity, 1.0 - (-2.0 * l).exp(), &format!("opacity at {theta} deg"));
        assert_eq!(s.depth, f32::INFINITY, "no surface");
    }
}

#[test]
fn a_chromatic_slab_uses_the_mean_transmittance() {
    let sigma = [1.0f64, 2.0, 4.0];
    let scene = slab_scene(Rgb::ZERO, Rgb::new(1.0, 2.0, 4.0), None, true);
    let s = samples(&scene, ray(0.0), 1, 0)[0];
    let tr = |x: f64| sigma.iter().map(|k| (-k * x).exp()).sum::<f64>() / 3.0;
    let (mut lo, mut hi) = (0.0, D as f64);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if tr(m) > 0.5 { lo = m } else { hi = m }
    }
    close(s.volume_depth, Z0 as f64 + lo, "chromatic volume_depth");
    close(s.opacity, 1.0 - tr(D as f64), "chromatic opacity");
}

#[test]
fn a_thin_slab_reports_the_surface_behind_it_or_infinity() {
    // sigma_t d = 0.5 < ln 2: the media never halve the light.
    let thin = |plane| slab_scene(Rgb::splat(0.25), Rgb::splat(0.25), plane, true);
    let s = samples(&thin(None), ray(10.0), 1, 0)[0];
    assert_eq!((s.depth, s.volume_depth), (f32::INFINITY, f32::INFINITY));
    let c = 10f64.to_radians().cos();
    close(s.opacity, 1.0 - (-0.5 / c).exp(), "thin opacity");
    // A plane 10 units in front of the camera: the surface is opaque.
    let s = samples(&thin(Some(CAM_Z - 10.0)), ray(10.0), 1, 0)[0];
    close(s.depth, 10.0 / c, "surface depth");
    assert_eq!(s.volume_depth, s.depth, "transmittance falls to 0 at the surface");
    close(s.opacity, 1.0 - (-0.5 / c).exp(), "the media's opacity in front of the surface");
}

#[test]
fn depth_aovs_change_no_other_sample() {
    let on = slab_scene(Rgb::splat(0.5), Rgb::splat(1.5), Some(-8.0), true);
    let off = slab_scene(Rgb::splat(0.5), Rgb::splat(1.5), Some(-8.0), false);
    let (a, b) = (samples(&on, ray(5.0), 64, 3), samples(&off, ray(5.0), 64, 3));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.l, x.alpha, x.groups), (y.l, y.alpha, y.groups));
    }
}

const IMAGE: &str = r#"
[render]
resolution = [12, 8]
spp = 32
alpha = "ratio"
[output]
depth = true
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
fov = 30
[[lights]]
type = "sky"
radiance = 0.5
[[volumes]]
shape = "box"
min = [-100, -100, 2]
max = [100, 100, 3]
sigma_s = 0.6
"#;

#[test]
fn the_image_writes_the_channels_and_opacity_agrees_with_alpha() {
    let film = |text: &str| {
        let scene =
            parse(Path::new("depth.toml"), text, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
        render(&scene, &Silent, &AtomicBool::new(false)).unwrap().0
    };
    let on = film(IMAGE).channels();
    let off = film(&IMAGE.replace("depth = true", "depth = false")).channels();
    let names: Vec<&str> = on.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(&names[20..], &["depth", "volume_depth", "opacity"]);
    assert_eq!(off.len(), 20);
    for (a, b) in off.iter().zip(&on) {
        assert!(a.1.iter().zip(&b.1).all(|(x, y)| x.to_bits() == y.to_bits()), "{}", a.0);
    }
    let get = |n: &str| &on.iter().find(|c| c.0 == n).unwrap().1;
    // sigma_t d = 0.6 < ln 2: no half depth, no surface.
    assert!(get("volume_depth").iter().all(|v| v.is_infinite()));
    assert!(get("depth").iter().all(|v| v.is_infinite()));
    // The nearest ray of a pixel is within the camera's half fov of the axis.
    let (alpha, opacity) = (get("A"), get("opacity"));
    let n = alpha.len() as f64;
    let ma = alpha.iter().map(|&v| v as f64).sum::<f64>() / n;
    let mo = opacity.iter().map(|&v| v as f64).sum::<f64>() / n;
    let axis = 1.0 - (-0.6f64).exp();
    assert!(mo >= axis - 1e-6 && mo < axis + 0.02, "opacity {mo} vs {axis} on the axis");
    eprintln!("mean alpha (ratio) {ma}, mean opacity {mo}");
    // Residual ratio tracking is exact in a homogeneous medium (its control
    // is the medium itself): alpha and opacity agree up to rounding.
    assert!((ma - mo).abs() < 1e-6, "alpha {ma} vs opacity {mo}");
}

#[test]
fn a_bad_depth_key_is_refused_naming_it() {
    let e = parse(Path::new("d.toml"), &IMAGE.replace("depth = true", "depth = 3"), &Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("depth"), "{e}");
}
