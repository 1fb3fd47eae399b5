//! A small sphere light inside a dense chromatic medium (the regime of
//! `examples/dense_sphere.toml`, where Nimbus's mean was reported above
//! Mitsuba's): single scattering along fixed rays against the transport
//! integral computed here in f64, for each of the integrator's
//! direct-lighting estimators, and the light's interior never reached,
//! with no peer renderer at test time.
//!
//! The reference ([`sphere_single_scatter`]) integrates, along the ray,
//! `T(t) sigma_s integral over the light's cone of p(w) L T(s(w)) dw`
//! (`s(w)` the distance from the point to the sphere's near surface along
//! `w`), plus `L T(t_hit)` when the ray itself meets the light. The ray
//! integral is over the equiangular variable around the light's centre
//! (the `1/r^2` peak becomes smooth), in Gauss-Legendre panels; the cone's
//! polar integral over `u = (1 - cos theta) / (1 - cos theta_max)`,
//! substituted as `u = 1 - (1 - v)^2` to make the rim's square root
//! smooth, by Gauss-Legendre; the azimuth by the midpoint rule (periodic:
//! spectrally accurate).
//! [`the_reference_converges_and_tends_to_a_point_light`] checks it.
//!
//! Confidence: a Nimbus mean of 2^17 paths (2^16 for marching, 2^19 for
//! distance sampling alone, whose dense case is the noisiest) must lie
//! within 4.5 standard errors (plus 1e-5 relative for f32 rounding) of
//! the reference per channel, and within 4%: a false alarm has
//! probability ~1e-5 per comparison for these near-normal means. The
//! standard errors are 0.15-0.3% of the means (0.5% in the dense case, 1.6%
//! for distance sampling alone there at 2^19 paths, so that the 4% bound
//! sits at 2.5 of them; marching 0.35-1%), so a bias of
//! about 1% near the light fails. (At 2^20 paths over four seeds the ray
//! that meets the light agrees with the reference to 0.03 +- 0.06%.)
//! Measured on the candidate faults of the report: shadow rays ending at
//! the light's centre rather than its surface (tracking through the
//! light's interior) fail every estimator by 19%; a pdf_li inconsistent
//! with sample_li (area instead of cone pdf for points outside) fails
//! every MIS estimator by 30%. Shadow rays stopping 1% short of the light
//! (100 times `shadow_setup`'s margin) pass: they miss an optical depth of
//! 0.01 dist sigma_t near the light, 0.4% here, below the test's reach
//! and, at the real margin of 1e-4, 0.004%.

use crate::transport_common;
use transport_common::*;

use glam::Vec3;
use nimbus_runtime::build::Scene;
use nimbus_runtime::geometry::Ray;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::settings::{Method, RenderSettings, Strategy};

/// The medium of `dense_sphere.toml`'s core, per channel: grey extinction,
/// albedo (0.95, 0.8, 0.6), HG g = 0.3.
const ALBEDO: [f32; 3] = [0.95, 0.8, 0.6];
const G: f32 = 0.3;
const RADIUS: f32 = 0.08;
/// The rays' length in the medium (from x = 1 - T_MAX to the cube's face).
const T_MAX: f32 = 1.3;
const LE: Rgb = Rgb::new(30.0, 27.0, 22.0);

fn hg(g: f64, cos: f64) -> f64 {
    (1.0 - g * g) / (4.0 * std::f64::consts::PI * (1.0 + g * g - 2.0 * g * cos).powf(1.5))
}

/// Gauss-Legendre nodes and weights on [0, 1] (Newton's iteration on
/// the Legendre polynomial from Chebyshev guesses, to f64 precision).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    use std::f64::consts::PI;
    (0..n)
        .map(|i| {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                // P_n(x) and P_n'(x) by the three-term recurrence.
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let k = k as f64;
                    (p0, p1) = (p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k);
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            (0.5 * (1.0 - x), 1.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// Quadrature of [`sphere_single_scatter`]: Gauss-Legendre panels along
/// the ray (panels x nodes), Gauss-Legendre nodes in the cone's polar
/// variable, midpoint cells in its azimuth.
#[derive(Copy, Clone)]
struct Cells {
    panels: usize,
    t: usize,
    polar: usize,
    azimuth: usize,
}

const CELLS: Cells = Cells { panels: 8, t: 24, polar: 24, azimuth: 24 };

/// Radiance along `ray` (origin inside an unbounded homogeneous medium of
/// grey extinction `sigma_t`, scattering `sigma_s`, HG `g`) from a sphere
/// light (centre `c`, radius `r`, radiance `le` outward) up to `t_max` or
/// the light: single scattering, plus the light itself seen through the
/// medium when the ray meets it.
#[allow(clippy::too_many_arguments)]
fn sphere_single_scatter(
    ray: &Ray,
    c: Vec3,
    r: f64,
    le: Rgb,
    sigma_t: f64,
    sigma_s: Rgb,
    g: f64,
    t_max: f64,
    cells: Cells,
) -> Rgb {
    use std::f64::consts::PI;
    let (o, d, c) = (ray.o.as_dvec3(), ray.d.as_dvec3().normalize(), c.as_dvec3());
    let v = c - o;
    let delta = v.dot(d);
    let dd = (v - delta * d).length();
    // Where the ray meets the sphere, if it does.
    let t_hit = if dd < r { Some(delta - (r * r - dd * dd).sqrt()) } else { None };
    let t1 = t_hit.map_or(t_max, |t| t.min(t_max));
    let (ta, tb) = ((-delta).atan2(dd), (t1 - delta).atan2(dd));
    let (gl_t, gl_polar) = (gauss_legendre(cells.t), gauss_legendre(cells.polar));
    let panel = (tb - ta) / cells.panels as f64;
    let mut ss = 0.0;
    for (k, &(x, wx)) in (0..cells.panels).flat_map(|k| gl_t.iter().map(move |n| (k, n))) {
        let th = ta + (k as f64 + x) * panel;
        let t = delta + dd * th.tan();
        // dt = (D^2 + (t - delta)^2) / D dtheta.
        let dt = (dd * dd + (t - delta).powi(2)) / dd * panel * wx;
        let p = o + d * t;
        let to_c = c - p;
        let dist = to_c.length();
        let wc = to_c / dist;
        let sin2 = r * r / (dist * dist);
        let omc = sin2 / (1.0 + (1.0 - sin2).sqrt());
        let (e1, e2) = wc.any_orthonormal_pair();
        let mut inner = 0.0;
        for &(vv, wv) in &gl_polar {
            // u = 1 - (1 - v)^2 makes the rim's square root smooth in v.
            let u = 1.0 - (1.0 - vv) * (1.0 - vv);
            let x = u * omc;
            let (cos_t, sin_t) = (1.0 - x, (x * (2.0 - x)).sqrt());
            // Distance to the near surface along this direction.
            let s = dist * cos_t - (r * r - dist * dist * sin_t * sin_t).max(0.0).sqrt();
            let mut ring = 0.0;
            for j in 0..cells.azimuth {
                let phi = 2.0 * PI * (j as f64 + 0.5) / cells.azimuth as f64;
                let w = wc * cos_t + (e1 * phi.cos() + e2 * phi.sin()) * sin_t;
                ring += hg(g, d.dot(w));
            }
            inner += ring * (-sigma_t * s).exp() * 2.0 * (1.0 - vv) * wv;
        }
        // dw = omc du dphi.
        inner *= omc * 2.0 * PI / cells.azimuth as f64;
        ss += (-sigma_t * t).exp() * inner * dt;
    }
    let seen = t_hit.filter(|&t| t <= t_max).map_or(0.0, |t| (-sigma_t * t).exp());
    let ch = |k: usize| (le[k] as f64 * (sigma_s[k] as f64 * ss + seen)) as f32;
    Rgb::new(ch(0), ch(1), ch(2))
}

/// The medium fills the cube [-1, 1]^3 (every ray and shadow ray of the
/// cases stays inside it, so it is unbounded for the reference).
fn setup(sigma_t: f32, c: Vec3, st: RenderSettings) -> Scene {
    let sigma_s = Rgb::from_array(ALBEDO.map(|a| a * sigma_t));
    scene(
        RenderSettings { max_volume_bounces: 1, ..st },
        vec![Light::Sphere { center: c, radius: RADIUS, radiance: LE }],
        vec![homogeneous(cube(1.0), Rgb::splat(sigma_t) - sigma_s, sigma_s, G)],
    )
}

/// The cases: (name, sigma_t, light centre, ray). The ray runs along +x
/// from x = -0.3 to the cube's face at x = 1 (t = [`T_MAX`]), passing the light
/// at the given distance from its centre (inside the sphere: it meets the
/// light).
fn cases() -> Vec<(&'static str, f32, Vec3, Ray)> {
    let ray = |y: f32| Ray::new(Vec3::new(1.0 - T_MAX, y, 0.0), Vec3::X, 0.0);
    vec![
        // The medium just outside the light, lit by it (0.04 from its surface).
        ("grazing, sigma_t 4", 4.0, Vec3::new(0.1, 0.12, 0.0), ray(0.0)),
        // The distance of dense_sphere.toml's light from its dense voxels.
        ("0.34 from the centre, sigma_t 2", 2.0, Vec3::new(0.1, 0.34, 0.0), ray(0.0)),
        // Dense: optical depth 2.4 from the ray to the light's surface.
        ("dense, sigma_t 30", 30.0, Vec3::new(0.1, 0.16, 0.0), ray(0.0)),
        // The ray meets the light: its radiance through the medium plus the
        // light scattered in front of it (the light's own pixels). Thinner:
        // the light is seen through the medium by a pass-or-collide free
        // flight, whose relative variance (1 - T) / T grows fast.
        ("meets the light, sigma_t 1", 1.0, Vec3::new(0.1, 0.03, 0.0), ray(0.0)),
    ]
}

/// The reference of a case (light centre `c`) with `cells`.
fn reference(sigma_t: f32, c: Vec3, ray: &Ray, cells: Cells) -> Rgb {
    let sigma_s = Rgb::from_array(ALBEDO.map(|a| a * sigma_t));
    sphere_single_scatter(ray, c, RADIUS as f64, LE, sigma_t as f64, sigma_s, G as f64, T_MAX as f64, cells)
}

fn check(label: &str, st: RenderSettings, n: u32) {
    for (k, (name, sigma_t, c, ray)) in cases().into_iter().enumerate() {
        let want = reference(sigma_t, c, &ray, CELLS);
        let e = ray_stats(&setup(sigma_t, c, st.clone()), ray, n, 100 + k as u64);
        println!("{label} / {name}: {} ± {} want {want}", e.mean, e.stderr);
        assert_near(&format!("{label} / {name}"), e, want, 0.04);
    }
}

/// The reference is right: it has converged (twice the cells in every
/// variable change it by < 1e-6 relative in each case), and a sphere of
/// radius 1e-4 gives the point light of intensity `L pi r^2`
/// (transport_common's closed form, itself accurate to ~1e-6) to 1e-5,
/// once the point light's transmittance is raised by `exp(2 sigma_t r /
/// 3)`: the sphere's shadow rays end on its near cap, on average `2r/3`
/// before its centre (the mean of `sqrt(r^2 - rho^2)` over the projected
/// disk), an effect of 1.3e-4 here that the comparison would otherwise
/// blur.
#[test]
fn the_reference_converges_and_tends_to_a_point_light() {
    let fine =
        Cells { panels: 2 * CELLS.panels, t: CELLS.t, polar: 2 * CELLS.polar, azimuth: 2 * CELLS.azimuth };
    for (name, sigma_t, c, ray) in cases() {
        let (a, b) = (reference(sigma_t, c, &ray, CELLS), reference(sigma_t, c, &ray, fine));
        for ch in 0..3 {
            assert!(((a[ch] - b[ch]) / b[ch]).abs() < 1e-6, "{name}: channel {ch}: {} vs {}", a[ch], b[ch]);
        }
    }
    let (r, sigma_t) = (1e-4f64, 2.0f32);
    let c = Vec3::new(0.1, 0.3, 0.0);
    let ray = Ray::new(Vec3::new(-0.9, 0.0, 0.0), Vec3::X, 0.0);
    let sigma_s = Rgb::from_array(ALBEDO.map(|a| a * sigma_t));
    let sphere = sphere_single_scatter(&ray, c, r, LE, sigma_t as f64, sigma_s, G as f64, 1.9, CELLS);
    let i = LE * (std::f64::consts::PI * r * r * (2.0 * sigma_t as f64 * r / 3.0).exp()) as f32;
    let point = point_single_scatter(&ray, c, i, Rgb::splat(sigma_t), sigma_s, G, 0.0, 1.9);
    for ch in 0..3 {
        assert!(
            ((sphere[ch] - point[ch]) / point[ch]).abs() < 1e-5,
            "channel {ch}: {} vs {}",
            sphere[ch],
            point[ch]
        );
    }
}

/// The default estimator: equiangular sampling toward the light with
/// one-sample MIS against distance sampling, and light/phase MIS.
#[test]
fn equiangular_mis_matches_the_integral() {
    check(
        "tracking, equiangular, MIS",
        RenderSettings { equiangular: true, ..settings(Method::Tracking) },
        1 << 17,
    );
}

/// Without equiangular sampling: next-event estimation at free-flight
/// collisions, MIS against phase sampling.
#[test]
fn distance_sampling_mis_matches_the_integral() {
    check(
        "tracking, distance, MIS",
        RenderSettings { equiangular: false, ..settings(Method::Tracking) },
        1 << 19,
    );
}

/// Light sampling alone (emitters hit by phase-sampled rays count 0).
#[test]
fn light_sampling_alone_matches_the_integral() {
    check(
        "tracking, equiangular, light only",
        RenderSettings { equiangular: true, strategy: Strategy::LightOnly, ..settings(Method::Tracking) },
        1 << 17,
    );
}

/// Decoupled marching is exact in a homogeneous medium (its table holds
/// the exact transmittance), so it too must match.
#[test]
fn decoupled_marching_matches_the_integral() {
    check(
        "decoupled, equiangular, MIS",
        RenderSettings { equiangular: true, ..settings(Method::Decoupled) },
        1 << 16,
    );
}

/// Nothing reaches the medium inside the light: camera, scattered and
/// shadow rays all stop at its surface. The same paths (single and
/// multiple scattering, rays that pass the light and rays that meet it)
/// give bit-identical results with and without an emissive, absorbing
/// medium filling the sphere (to 0.999 of its radius, so that the
/// surface's f32 rounding cannot leave a sliver of it on the outside).
#[test]
fn nothing_reaches_the_medium_inside_the_light() {
    let (sigma_t, c) = (4.0, Vec3::new(0.1, 0.12, 0.0));
    let inner = nimbus_runtime::media::Medium::Homogeneous(nimbus_runtime::media::HomogeneousMedium {
        region: nimbus_runtime::media::MediumRegion::Sphere { center: c, radius: 0.999 * RADIUS },
        sigma_a: Rgb::splat(50.0),
        sigma_s: Rgb::splat(5.0),
        g: 0.0,
        emission: Rgb::splat(100.0),
        ms: Default::default(),
    });
    for bounces in [1, 8] {
        let st = RenderSettings { max_volume_bounces: bounces, ..settings(Method::Tracking) };
        let plain = setup(sigma_t, c, st.clone());
        let mut filled = setup(sigma_t, c, st);
        filled.media.push(inner.clone());
        for y in [0.0, 0.1] {
            let ray = Ray::new(Vec3::new(1.0 - T_MAX, y, 0.0), Vec3::X, 0.0);
            let (a, b) = (samples(&plain, ray, 4096, 7), samples(&filled, ray, 4096, 7));
            let differ = a.iter().zip(&b).filter(|(x, y)| x.l != y.l).count();
            assert_eq!(differ, 0, "{bounces} bounces, ray at y = {y}: {differ} of 4096 paths changed");
        }
    }
}
