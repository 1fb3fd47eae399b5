//! The numerical-extremes suite on homogeneous media: each row is a scene
//! at an extreme (sigma_t from 1e-6 to 1e6, albedo 0 and exactly 1, g from
//! -0.999 to 0.999, scene scales from 1e-3 to 1e5, cameras inside volumes,
//! emission of 1e6) with its analytic answer and a tolerance.
//!
//! Every row asserts that no path sample is NaN or infinite (the shared
//! `estimate` helper checks each one) and that the pixel's estimate
//! matches the analytic value within 4.5 standard errors (a false alarm
//! has probability ~1e-5 per channel) *and* within the row's relative
//! tolerance. Rows with a deterministic answer (transmittance of a pure
//! absorber seen against a constant sky is exp(-sigma_t d) exactly, in
//! expectation and with spectral tracking weights) use a tight tolerance.
//!
//! Adding a case is adding a row to [`rows`]. Shaded media: every row runs
//! again with its medium replaced by a constant-coefficient shader (the
//! same analytic answer), plus shaded rows with a closed-form profile.

use crate::render_common;
use render_common::*;

use glam::Vec3;
use nimbus_runtime::build::Scene;
use nimbus_runtime::geometry::Aabb;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::{INV_4PI, Rgb};
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumRegion};
use nimbus_runtime::settings::Strategy;

use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::sky::Sky;

/// One case: a scene, the pixel to estimate, how many paths, the answer and
/// the relative tolerance.
struct Row {
    name: String,
    scene: Scene,
    paths: u32,
    want: Rgb,
    rel: f32,
    /// Absolute slack, for rows whose sample standard error can be 0 by
    /// chance: a pure absorber with optical depth tau terminates a path
    /// with probability p = 1 - exp(-tau) and leaves it at weight 1
    /// otherwise, so the estimate is binomial and `n` paths may see no
    /// termination; then `abs = 4.5 sqrt(p (1 - p) / n)` (the model's
    /// standard error) replaces the sample's.
    abs: f32,
}

fn binomial_slack(tau: f32, n: u32) -> f32 {
    let p = 1.0 - (-tau).exp();
    4.5 * (p * (1.0 - p) / n as f32).sqrt()
}

const W: u32 = 8;

fn medium(region: MediumRegion, sigma_a: f32, sigma_s: f32, g: f32, emission: f32) -> Medium {
    Medium::Homogeneous(HomogeneousMedium {
        region,
        sigma_a: Rgb::splat(sigma_a),
        sigma_s: Rgb::splat(sigma_s),
        g,
        emission: Rgb::splat(emission),
        ms: Default::default(),
    })
}

/// A slab `z in [-d, 0]`, laterally 200 d wide, seen along -z from z = 2 d
/// through a 2-degree field of view (path lengths within 0.02% of d).
fn slab_scene(d: f32, m: impl Fn(MediumRegion) -> Medium, lights: Vec<Light>, bounces: u32) -> Scene {
    let mut st = settings(W, W, Strategy::Mis);
    st.max_volume_bounces = bounces;
    st.rr_depth = 1000;
    let region = MediumRegion::Box(Aabb::new(
        Vec3::new(-100.0 * d, -100.0 * d, -d),
        Vec3::new(100.0 * d, 100.0 * d, 0.0),
    ));
    scene(st, camera(Vec3::Z * 2.0 * d, Vec3::ZERO, 2.0, W, W), vec![], lights, vec![m(region)])
}

/// A sphere of radius `r` at the origin in a constant sky `l`, camera at
/// `cam` looking at the origin.
fn sphere_scene(r: f32, cam: Vec3, look: Vec3, l: f32, sigma_a: f32, sigma_s: f32, g: f32) -> Scene {
    let mut st = settings(W, W, Strategy::Mis);
    st.max_volume_bounces = 100000;
    let region = MediumRegion::Sphere { center: Vec3::ZERO, radius: r };
    scene(
        st,
        camera(cam, look, 2.0, W, W),
        vec![],
        vec![Light::Sky(Sky::constant(Rgb::splat(l)))],
        vec![medium(region, sigma_a, sigma_s, g, 0.0)],
    )
}

fn hg(g: f32, cos: f32) -> f32 {
    (1.0 - g * g) * INV_4PI / (1.0 + g * g - 2.0 * g * cos).powf(1.5)
}

fn rows() -> Vec<Row> {
    let mut rows = Vec::new();
    // Transmittance of a pure absorber against a unit sky: optical depth
    // 0.7 at every sigma_t (this is also the scale sweep: d = 0.7 / sigma_t
    // runs from 7e5 to 7e-7 units), and a unit-thick slab where the answer
    // underflows to 0 at 1e6.
    for sigma in [1e-6f32, 1e-3, 1.0, 1e3, 1e6] {
        let sky = || vec![Light::Sky(Sky::constant(Rgb::ONE))];
        let d = 0.7 / sigma;
        rows.push(Row {
            name: format!("absorber sigma_t={sigma:e} tau=0.7"),
            scene: slab_scene(d, |r| medium(r, sigma, 0.0, 0.0, 0.0), sky(), 64),
            paths: 256,
            want: Rgb::splat((-0.7f32).exp()),
            rel: 2e-3,
            // The estimate is the fraction of 256 free flights that pass;
            // the flights' distances are stratified, so that count is
            // within one path of 256 exp(-0.7), not exact.
            abs: 1.0 / 256.0,
        });
        rows.push(Row {
            name: format!("absorber sigma_t={sigma:e} d=1"),
            scene: slab_scene(1.0, |r| medium(r, sigma, 0.0, 0.0, 0.0), sky(), 64),
            paths: 256,
            want: Rgb::splat((-sigma).exp()),
            rel: 2e-3,
            abs: binomial_slack(sigma, 256),
        });
    }
    // Single scattering of a slab (optical depth 0.2) under a distant light
    // of irradiance E from (0, 0.6, 0.8): one scattering event only
    // (max_volume_bounces = 1, and phase sampling cannot reach a delta
    // light), so L = E p(-0.8) sigma_s (1 - exp(-sigma_t d (1 + 1/0.8))) /
    // (sigma_t (1 + 1/0.8)). Swept over sigma_t (scale) and g.
    for (sigma, g) in [(1e-4f32, 0.3f32), (1.0, 0.3), (1e4, 0.3), (1.0, -0.999), (1.0, 0.0), (1.0, 0.999)] {
        let d = 0.2 / sigma;
        let to_light = Vec3::new(0.0, 0.6, 0.8);
        let e = 2.0;
        let k = 1.0 + 1.0 / 0.8;
        let want = e * hg(g, -0.8) * sigma * (1.0 - (-sigma * d * k).exp()) / (sigma * k);
        rows.push(Row {
            name: format!("single scattering sigma_s={sigma:e} g={g}"),
            scene: slab_scene(
                d,
                |r| medium(r, 0.0, sigma, g, 0.0),
                vec![Light::distant(to_light, Rgb::splat(e), 0.0)],
                1,
            ),
            paths: 16384,
            want: Rgb::splat(want),
            rel: 0.1,
            abs: 0.0,
        });
    }
    // White furnace: albedo exactly 1 in a uniform sky gives the sky's
    // radiance whatever the density, anisotropy or scale.
    for (sigma, g) in [(1e-6f32, 0.0f32), (1e-2, 0.0), (3.0, 0.0), (10.0, 0.0), (3.0, -0.999), (3.0, 0.999)] {
        rows.push(Row {
            name: format!("furnace sigma_s={sigma:e} g={g}"),
            scene: sphere_scene(1.0, Vec3::Z * 4.0, Vec3::ZERO, 0.7, 0.0, sigma, g),
            paths: 16384,
            want: Rgb::splat(0.7),
            rel: 0.03,
            // In a thin furnace only ~2% of paths scatter, and the sample
            // standard error of so skewed a distribution is unreliable:
            // over six seeds at sigma_s = 1e-2 the error stayed within
            // 6e-5 while the estimated standard error ranged from 3.5e-6
            // to 4.7e-5. A slack of 2e-4 (0.03%) covers that.
            abs: if sigma < 1.0 { 2e-4 } else { 0.0 },
        });
    }
    for s in [1e-3f32, 1e5] {
        rows.push(Row {
            name: format!("furnace at scale {s:e}"),
            scene: sphere_scene(s, Vec3::Z * 4.0 * s, Vec3::ZERO, 0.7, 0.0, 3.0 / s, 0.5),
            paths: 16384,
            want: Rgb::splat(0.7),
            rel: 0.03,
            abs: 0.0,
        });
    }
    // Albedo 0: the sphere only absorbs; through its centre the chord is
    // 2 r.
    rows.push(Row {
        name: "albedo 0 sphere".into(),
        scene: sphere_scene(1.0, Vec3::Z * 4.0, Vec3::ZERO, 0.7, 1.5, 0.0, 0.0),
        paths: 65536,
        want: Rgb::splat(0.7 * (-3.0f32).exp()),
        // Binomial (a path is absorbed or not): the standard error is
        // sqrt((1 - p) / (p n)) = 1.7% of the answer.
        rel: 0.1,
        abs: 0.0,
    });
    // Cameras inside volumes: at the centre of an absorbing sphere (one
    // radius of absorber to the sky) and inside a white furnace.
    rows.push(Row {
        name: "camera inside an absorber".into(),
        scene: sphere_scene(1.0, Vec3::ZERO, Vec3::new(0.3, 0.2, -1.0), 0.7, 2.0, 0.0, 0.0),
        paths: 65536,
        want: Rgb::splat(0.7 * (-2.0f32).exp()),
        // Binomial: standard error 1% of the answer.
        rel: 0.06,
        abs: 0.0,
    });
    rows.push(Row {
        name: "camera inside a white furnace".into(),
        scene: sphere_scene(1.0, Vec3::new(0.2, 0.0, 0.1), Vec3::new(1.0, 0.0, 0.0), 0.7, 0.0, 4.0, 0.3),
        paths: 16384,
        want: Rgb::splat(0.7),
        rel: 0.03,
        abs: 0.0,
    });
    // Very bright emission: 1e6 per unit length in an absorbing slab,
    // L = (emission / sigma_a)(1 - exp(-sigma_a d)), no overflow.
    // Optical depth 1 (emission is collected at tentative collisions, so
    // an optically thin emitter is noisy, not wrong).
    for (em, sigma) in [(1e6f32, 1.0f32), (1e6, 1e-3), (1e6, 1e3)] {
        rows.push(Row {
            name: format!("emission {em:e} sigma_a={sigma:e}"),
            scene: slab_scene(1.0 / sigma, |r| medium(r, sigma, 0.0, 0.0, em), vec![], 64),
            paths: 4096,
            want: Rgb::splat(em / sigma * (1.0 - (-1.0f32).exp())),
            rel: 0.08,
            abs: 0.0,
        });
    }
    rows
}

/// Runs every row, collecting the failures (one failing row does not hide
/// the others).
fn check(rows: Vec<Row>) {
    let mut failures = Vec::new();
    for (i, row) in rows.into_iter().enumerate() {
        let name = row.name.clone();
        // The row is moved in and dropped with the closure: nothing is
        // observed after a panic.
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
            let e = estimate(&row.scene, [W as f32 / 2.0, W as f32 / 2.0], row.paths, 11 + i as u64);
            for c in 0..3 {
                let (m, want) = (e.mean[c], row.want[c]);
                let d = (m - want).abs();
                assert!(
                    d <= 4.5 * e.stderr[c] + row.abs + 1e-6 * want.abs().max(1.0),
                    "channel {c}: {m} vs {want} (stderr {}, slack {})",
                    e.stderr[c],
                    row.abs
                );
                assert!(
                    d <= row.rel * want.abs() + row.abs,
                    "channel {c}: {m} vs {want} (rel tol {})",
                    row.rel
                );
            }
        }));
        if let Err(p) = r {
            let msg = p.downcast_ref::<String>().cloned().unwrap_or_else(|| "panic".into());
            failures.push(format!("{name}: {msg}"));
        }
    }
    assert!(failures.is_empty(), "{} rows failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn every_extreme_row_is_finite_and_matches_its_analytic_value() {
    check(rows());
}

/// A shader outputting constant coefficients, the shaded twin of a
/// homogeneous medium (same region, coefficients as instance values).
const CONSTANT: &str = "volume constant(float sa = 0, float ss = 0, float g = 0, float le = 0) {\n\
    Ci = absorption() * sa + henyey_greenstein(g) * ss + emission() * le;\n}";

fn shaded_twin(module: &nimbus_lang::ir::Module, h: &HomogeneousMedium) -> Medium {
    use nimbus_lang::ir::Literal;
    // The rows are grey; the shader's float parameters take channel 0.
    let inst = vec![
        ("sa".to_string(), Literal::Float(h.sigma_a[0])),
        ("ss".to_string(), Literal::Float(h.sigma_s[0])),
        ("g".to_string(), Literal::Float(h.g)),
        ("le".to_string(), Literal::Float(h.emission[0])),
    ];
    let opts =
        VolumeOptions { name: "constant.osl".into(), region: Some(h.region), ..VolumeOptions::default() };
    Medium::Shaded(std::sync::Arc::new(ShadedVolume::new(module, &inst, None, &opts).unwrap()))
}

/// The homogeneous rows with their media replaced by shaded twins. The
/// twins' transmittance is estimated by ratio tracking against a grid
/// majorant (stochastic, where the homogeneous rows' is exact), so their
/// relative tolerance is at least 0.1, with a quarter of the paths; the
/// 4.5-standard-error bound still
/// applies to every row.
fn shaded_rows() -> Vec<Row> {
    let module = compile::compile_source("constant.osl", CONSTANT).unwrap();
    let mut rows = rows();
    for r in &mut rows {
        r.name = format!("shaded {}", r.name);
        r.rel = r.rel.max(0.1);
        // A quarter of the paths keeps the test fast; the 0.1 tolerance is
        // still over 4.5 standard errors of the noisiest (furnace) rows.
        r.paths = (r.paths / 4).max(256);
        for m in &mut r.scene.media {
            let Medium::Homogeneous(h) = m else { panic!("{}: not homogeneous", r.name) };
            *m = shaded_twin(&module, h);
        }
    }
    rows
}

/// Shaded media at the extremes: every homogeneous row again, its medium
/// replaced by a shader producing the same constant coefficients (sigma_t
/// 1e-6..1e6, albedo 0 and 1, g +-0.999, emission 1e6, scales 1e-3..1e5,
/// cameras inside), so the answers, tolerances and confidence are the
/// homogeneous rows' own; plus a shaded profile with a closed form:
/// absorption linear in depth, sigma(z) = k (-z) over the slab z in [-d,
/// 0], optical depth k d^2 / 2 = 0.7, at d = 1e-3, 1 and 1e5 (k from 1.4e6
/// down to 1.4e-10).
#[test]
fn shaded_twins_and_a_linear_profile_match_the_analytic_values() {
    let mut rows = shaded_rows();
    let linear = compile::compile_source(
        "linear.osl",
        "volume linear(float k = 0) { Ci = absorption() * (k * -P[2]); }",
    )
    .unwrap();
    for d in [1e-3f32, 1.0, 1e5] {
        let k = 1.4 / (d * d);
        let mut sc =
            slab_scene(d, |r| medium(r, 0.0, 0.0, 0.0, 0.0), vec![Light::Sky(Sky::constant(Rgb::ONE))], 64);
        let Medium::Homogeneous(h) = &sc.media[0] else { unreachable!() };
        let opts =
            VolumeOptions { name: "linear.osl".into(), region: Some(h.region), ..VolumeOptions::default() };
        let inst = vec![("k".to_string(), nimbus_lang::ir::Literal::Float(k))];
        sc.media[0] =
            Medium::Shaded(std::sync::Arc::new(ShadedVolume::new(&linear, &inst, None, &opts).unwrap()));
        rows.push(Row {
            name: format!("shaded linear absorber d={d:e}"),
            scene: sc,
            paths: 256,
            want: Rgb::splat((-0.7f32).exp()),
            // Ratio tracking against a procedural grid majorant is not
            // deterministic here: binomial-like spread, 4.5 sigma slack.
            rel: 2e-2,
            abs: binomial_slack(0.7, 256),
        });
    }
    check(rows);
}

/// The estimated relative RMSE is a property of the noise, not of the
/// exposure: the same scattering sphere lit by a sky of 0.7, 0.7e-6 and
/// 0.7e6 (every path sample scales exactly, up to f32 rounding) reports
/// the same relative RMSE within 1e-4, and a clearly non-zero one (the
/// film's floor is relative to the image mean; an absolute 1e-3 floor
/// would report the 1e-6 image as nearly noiseless).
#[test]
fn relative_rmse_is_the_same_at_any_brightness() {
    let cancel = std::sync::atomic::AtomicBool::new(false);
    let rmse = |l: f32| {
        let mut sc = sphere_scene(1.0, Vec3::Z * 4.0, Vec3::ZERO, l, 0.5, 1.0, 0.3);
        sc.settings.spp = 16;
        let (film, stats) =
            nimbus_runtime::render::render(&sc, &nimbus_runtime::render::Silent, &cancel).unwrap();
        assert!(film.channels().iter().all(|(_, c)| c.iter().all(|v| v.is_finite())));
        assert_eq!(stats.rel_rmse, film.relative_rmse());
        stats.rel_rmse.unwrap()
    };
    let base = rmse(0.7);
    assert!(base > 0.01, "the scattering sphere is noisy at 16 spp: {base}");
    for l in [0.7e-6f32, 0.7e6] {
        let e = rmse(l);
        assert!((e - base).abs() <= 1e-4 * base, "sky {l:e}: relative RMSE {e} vs {base}");
    }
}
