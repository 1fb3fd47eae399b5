//! Cycles' and MaterialX's volume closures (issue 17) through shaded
//! volumes: a shader's closures become the coefficients and phase
//! functions of their definitions (JIT, and the interpreter for the Mie
//! header), and a single-scattering render through a Rayleigh and a
//! Draine medium matches an f64 quadrature of the same integral.

use crate::render_common;

use std::sync::Arc;

use glam::Vec3;
use nimbus_lang::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang::ir::Literal;
use nimbus_runtime::geometry::Aabb;
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::volume::ray::RayContext;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::media::{Medium, MediumCoefficients, MediumRegion, Phase};
use nimbus_runtime::phase::{FfCoeffs, mie_fit};
use nimbus_runtime::settings::Strategy;
use render_common::*;

fn unit_box() -> MediumRegion {
    MediumRegion::Box(Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)))
}

fn volume(src: &str, inst: &[(&str, Literal)]) -> ShadedVolume {
    let m = compile::compile_source("t.osl", src).unwrap_or_else(|e| panic!("{e}"));
    let inst: Vec<(String, Literal)> = inst.iter().map(|(n, l)| (n.to_string(), l.clone())).collect();
    ShadedVolume::new(&m, &inst, None, &VolumeOptions { region: Some(unit_box()), ..Default::default() })
        .unwrap()
}

fn coeffs(v: &ShadedVolume) -> MediumCoefficients {
    v.coefficients(Vec3::new(0.1, 0.2, -0.3), Vec3::NEG_Z, 0.0, &RayContext::NONE).expect("inside")
}

#[test]
fn each_closure_gives_its_coefficients_and_phase_function() {
    let v = volume(
        "volume t() { Ci = draine(0.4, 2) * 3 + fournier_forand(0.1, 1.33) * color(1, 2, 3)
                         + rayleigh() * 0.5 + transparent() + henyey_greenstein(0.2); }",
        &[],
    );
    let c = coeffs(&v);
    assert_eq!(c.lobe_count, 4);
    assert_eq!(
        (c.lobes[0].sigma_s, c.lobes[0].phase),
        (Rgb::splat(3.0), Phase::Draine { g: 0.4, alpha: 2.0 })
    );
    assert_eq!(
        (c.lobes[1].sigma_s, c.lobes[1].phase),
        (Rgb::new(1.0, 2.0, 3.0), Phase::FournierForand(FfCoeffs::new(0.1, 1.33)))
    );
    assert_eq!((c.lobes[2].sigma_s, c.lobes[2].phase), (Rgb::splat(0.5), Phase::Rayleigh));
    assert_eq!(c.lobes[3].phase, Phase::Hg { g: 0.2 });
    assert_eq!((c.sigma_a, c.emission), (Rgb::ZERO, Rgb::ZERO));
    // medium_vdf: sigma_t = -ln(transmission_color) / transmission_depth,
    // split by the albedo; an HG lobe of the anisotropy.
    let v = volume(
        "volume t() { Ci = medium_vdf(color(0.9, 0.5, 0.0), 0.5, color(0.2, 0.6, 1.0), -0.3, 1.4, 2); }",
        &[],
    );
    let c = coeffs(&v);
    let st = [0.2f32, 0.6, 1.0].map(|t| -t.ln() / 0.5);
    for (k, a) in [0.9f32, 0.5, 0.0].into_iter().enumerate() {
        assert!((c.sigma_s()[k] - a * st[k]).abs() < 1e-5 * st[k].max(1.0), "{c:?}");
        assert!((c.sigma_t()[k] - st[k]).abs() < 1e-5 * st[k].max(1.0), "{c:?}");
    }
    assert_eq!((c.lobe_count, c.lobes[0].phase), (1, Phase::Hg { g: -0.3 }));
    // Draine's exact special cases take the cheaper forms.
    let v = volume("volume t() { Ci = draine(0.5, 0) + draine(0, 1) * 2; }", &[]);
    let c = coeffs(&v);
    assert_eq!((c.lobes[0].phase, c.lobes[1].phase), (Phase::Hg { g: 0.5 }, Phase::Rayleigh));
}

/// `mie_droplets(d)` from `nimbus_phase.h` is the HG + Draine mixture of
/// `phase::mie_fit(d)`, in the JIT (through the volume) and in the
/// interpreter, across the fit's four pieces (1e-5: the language's math
/// library against Rust's).
#[test]
fn the_mie_header_is_the_runtime_fit() {
    let src = "#include \"nimbus_phase.h\"\nvolume t(float d = 10) { Ci = mie_droplets(d) * 2; }";
    let m = compile::compile_source("mie.osl", src).unwrap();
    for d in [0.0f32, 0.05, 0.7, 1.2, 2.0, 4.0, 5.0, 12.0, 30.0] {
        let f = mie_fit(d);
        let near = |a: f32, b: f32| (a - b).abs() <= 1e-5 * b.abs().max(1.0);
        let v = volume(src, &[("d", Literal::Float(d))]);
        let c = coeffs(&v);
        assert_eq!(c.lobe_count, 2, "d {d}");
        let (hg, dr) = (c.lobes[0], c.lobes[1]);
        let Phase::Hg { g } = hg.phase else { panic!("d {d}: {hg:?}") };
        let Phase::Draine { g: gd, alpha } = dr.phase else { panic!("d {d}: {dr:?}") };
        assert!(near(g, f.g_hg) && near(gd, f.g_d) && near(alpha, f.alpha), "d {d}: {c:?} vs {f:?}");
        assert!(near(hg.sigma_s.x, 2.0 * (1.0 - f.w_d)) && near(dr.sigma_s.x, 2.0 * f.w_d), "d {d}: {c:?}");
        let mut ins = ShaderInputs::defaults();
        ins.set(&m, "d", Value::Float(d)).unwrap();
        let r = interp::run_shader(&m, &ins, &Default::default(), &InterpOptions::default()).unwrap();
        let l = &r.ci.lobes;
        assert!(
            near(l[0].g, f.g_hg) && near(l[1].g, f.g_d) && near(l[1].param, f.alpha),
            "d {d}: {:?}",
            r.ci
        );
        assert!(near(l[1].sigma_s[0], 2.0 * f.w_d), "d {d}: {:?}", r.ci);
    }
}

/// Single scattering of a distant light in the unit box, seen along its
/// axis through a 0.05-degree field of view (every ray within 1e-3 of the
/// axis, whose first-order effect on the light's path length averages out
/// over the pixel): `L = int_0^2 sigma_s p(cos) E exp(-sigma_t (t +
/// l(t))) dt`, with `l(t)` the distance to the box along the light and
/// `cos` the cosine between the light's propagation and the camera ray's
/// reversed, by Simpson in f64 with 4000 intervals, against 20,000 paths
/// at 4.5 standard errors (plus 0.2% for the quadrature and pixel
/// footprint).
#[test]
fn single_scattering_through_rayleigh_and_draine_matches_quadrature() {
    let to_light = Vec3::new(0.3, 0.5, -0.8).normalize();
    let e = Rgb::new(2.0, 1.5, 1.0);
    let (ss, sa) = (0.5f32, 0.1f32);
    type Density = Box<dyn Fn(f64) -> f64>;
    let cases: [(&str, Density); 2] = [
        ("rayleigh()", Box::new(|mu: f64| 3.0 / (16.0 * std::f64::consts::PI) * (1.0 + mu * mu))),
        (
            "draine(0.6, 1.5)",
            Box::new(|mu: f64| {
                let (g, a) = (0.6f64, 1.5f64);
                (1.0 - g * g) * (1.0 + a * mu * mu)
                    / (4.0
                        * std::f64::consts::PI
                        * (1.0 + a * (1.0 + 2.0 * g * g) / 3.0)
                        * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
            }),
        ),
    ];
    for (closure, p) in cases {
        let src =
            format!("volume t(float ss = 0, float sa = 0) {{ Ci = {closure} * ss + absorption() * sa; }}");
        let v = volume(&src, &[("ss", Literal::Float(ss)), ("sa", Literal::Float(sa))]);
        let mut st = settings(3, 3, Strategy::Mis);
        st.max_volume_bounces = 1;
        let cam = camera(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, 0.05, 3, 3);
        let lights = vec![Light::distant(to_light, e, 0.0)];
        let sc = scene(st, cam, vec![], lights, vec![Medium::Shaded(Arc::new(v))]);
        let est = estimate(&sc, [1.5, 1.5], 20_000, 5);

        // The camera ray travels along -z; light propagates along
        // -to_light and leaves towards the camera, +z.
        let l = to_light.as_dvec3();
        let mu = (-l).dot(glam::DVec3::Z);
        let exit = |z: f64| {
            let x = glam::DVec3::new(0.0, 0.0, z);
            (0..3)
                .filter(|&i| l[i] != 0.0)
                .map(|i| if l[i] > 0.0 { (1.0 - x[i]) / l[i] } else { (-1.0 - x[i]) / l[i] })
                .fold(f64::INFINITY, f64::min)
        };
        let sigma_t = (ss + sa) as f64;
        let n = 4000;
        let h = 2.0 / n as f64;
        let f = |t: f64| ss as f64 * p(mu) * (-sigma_t * (t + exit(1.0 - t))).exp();
        let mut sum = f(0.0) + f(2.0);
        for i in 1..n {
            sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        let integral = sum * h / 3.0;
        for c in 0..3 {
            let want = (e[c] as f64 * integral) as f32;
            let tol = 4.5 * est.stderr[c] + 2e-3 * want;
            assert!(
                (est.mean[c] - want).abs() <= tol,
                "{closure}, channel {c}: {} vs {want} (tol {tol})",
                est.mean[c]
            );
        }
    }
}
